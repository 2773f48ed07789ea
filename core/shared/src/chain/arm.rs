//! The chain as a [`SerialArm`]: one [`ChainData`] per step shares the placements between FK,
//! J, J̇q̇, RNEA, CRBA and the tool regressor.
use super::{Chain, ChainData};
use crate::spatial::{Placement, Vec3};
use crate::task::{task_point, task_rows};
use crate::{
    ArmTerms, Dynamics, Kinematics, Real, SerialArm, TaskKinematics, ToolKinematics, ToolTerms,
};
use nalgebra::{SMatrix, SVector};

impl<T: Real, const N: usize, const D: usize> Kinematics<T, N, D> for Chain<T, N> {
    fn forward_kinematics(&self, q: &SVector<T, N>) -> SVector<T, D> {
        task_point(&self.forward_kinematics_frame(q))
    }

    fn jacobian(&self, q: &SVector<T, N>) -> SMatrix<T, D, N> {
        task_rows(&self.jacobian6(q))
    }

    fn jacobian_dot_qdot(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, D> {
        task_rows(&self.jacobian_dot_qdot6(q, qd))
    }

    fn task_rotation(&self, q: &SVector<T, N>) -> crate::spatial::Mat3<T> {
        self.forward_kinematics_frame(q).rot
    }

    fn kinematics(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> TaskKinematics<T, N, D> {
        let d = self.data_at(q);
        let j6 = self.jacobian_from(&d.world, &d.tip.pos);
        self.kinematics_on(&d, &j6, qd)
    }
}

impl<T: Real, const N: usize> Chain<T, N> {
    /// X, J, J̇q̇ from a filled workspace and the 6×N Jacobian made from it.
    #[inline]
    fn kinematics_on<const D: usize>(
        &self,
        d: &ChainData<T, N>,
        j6: &SMatrix<T, 6, N>,
        qd: &SVector<T, N>,
    ) -> TaskKinematics<T, N, D> {
        let jdqd = self.jacobian_dot_qdot_on(&d.local, qd, &d.tip);
        TaskKinematics {
            x: task_point(&d.tip),
            jacobian: task_rows(j6),
            jdot_qdot: task_rows(&jdqd),
        }
    }

    /// Φ from the 6×N Jacobian and the tip frame: ω × (R p) = [ω]× R p, ω = J_ω q̇.
    #[inline]
    fn regressor_from<const D: usize>(
        j6: &SMatrix<T, 6, N>,
        tip: &Placement<T>,
        qd: &SVector<T, N>,
    ) -> SMatrix<T, D, 3> {
        let w: Vec3<T> = j6.fixed_rows::<3>(3) * qd;
        let phi = crate::spatial::skew(&w) * tip.rot;
        let mut six = SMatrix::<T, 6, 3>::zeros();
        six.fixed_rows_mut::<3>(0).copy_from(&phi);
        task_rows(&six)
    }
}

impl<T: Real, const N: usize, const D: usize> ToolKinematics<T, N, D> for Chain<T, N> {
    fn tool_regressor(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SMatrix<T, D, 3> {
        let d = self.data_at(q);
        let j6 = self.jacobian_from(&d.world, &d.tip.pos);
        Self::regressor_from(&j6, &d.tip, qd)
    }

    /// One workspace for all three: the model's kinematics and Φ share J; the moved tool's
    /// kinematics shares the joint placements (they do not depend on the tip).
    fn tool_terms(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        p: Option<&SVector<T, 3>>,
    ) -> ToolTerms<T, N, D> {
        let d = self.data_at(q);
        let j6 = self.jacobian_from(&d.world, &d.tip.pos);
        let with_tool = p.map(|p| {
            let moved = <Self as ToolKinematics<T, N, D>>::with_tool(self, p);
            let dm = ChainData {
                tip: moved.tip_placement(&d.world),
                ..d
            };
            let jm = moved.jacobian_from(&dm.world, &dm.tip.pos);
            moved.kinematics_on(&dm, &jm, qd)
        });
        ToolTerms {
            model: self.kinematics_on(&d, &j6, qd),
            regressor: Self::regressor_from(&j6, &d.tip, qd),
            with_tool,
        }
    }

    fn with_tool(&self, p: &SVector<T, 3>) -> Self {
        let tip = *self.tip();
        self.with_tip(crate::spatial::Placement {
            rot: tip.rot,
            pos: tip.pos + tip.rot * p,
        })
    }
}

impl<T: Real, const N: usize> Dynamics<T, N> for Chain<T, N> {
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        self.crba(q)
    }

    fn gravity_vector(&self) -> Vec3<T> {
        self.gravity
    }

    fn gravity(&self, q: &SVector<T, N>) -> SVector<T, N> {
        let z = SVector::zeros();
        self.rnea_on(&self.local_placements(q), &z, &z, true).tau
    }

    fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        self.rnea_on(&self.local_placements(q), qd, &SVector::zeros(), true)
            .tau
    }

    fn potential_energy(&self, q: &SVector<T, N>) -> T {
        let world = self.world_placements(&self.local_placements(q));
        let mut e = T::zero();
        for (l, w) in self.links().iter().zip(&world) {
            // m gᵀ c in the base: the first moment h = m c moved to the base.
            let h0: Vec3<T> = w.rot * l.inertia.h + w.pos * l.inertia.mass;
            e -= self.gravity_vector().dot(&h0);
        }
        e
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.rnea(q, qd, qdd)
    }

    fn state_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Option<crate::StateDynamics<T, N>> {
        self.state_dynamics_on(q, qd)
    }
}

impl<T: Real, const N: usize, const D: usize> SerialArm<T, N, D> for Chain<T, N> {
    fn terms(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> ArmTerms<T, N, D> {
        let local = self.local_placements(q);
        let world = self.world_placements(&local);
        let tip = self.tip_placement(&world);
        let pass = self.rnea_on(&local, qd, &SVector::zeros(), true);
        // The pass's acceleration carries the base's −g; J̇q̇ wants it without: take off −g
        // seen in the last joint's frame.
        let mut a = pass.a_last;
        if N > 0 {
            a.lin += world[N - 1].rot.transpose() * *self.gravity_vector();
        }
        let jdqd = self.tip_bias_from(&pass.v_last, &a, &tip);
        ArmTerms {
            x: task_point(&tip),
            jacobian: task_rows(&self.jacobian_from(&world, &tip.pos)),
            jdot_qdot: task_rows(&jdqd),
            mass: self.crba_world(&world),
            bias: pass.tau,
        }
    }
}

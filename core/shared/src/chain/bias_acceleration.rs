//! J̇q̇: the tip's classical acceleration (linear, angular) at q̈ = 0, from a recursive pass.
use super::Chain;
use crate::spatial::{Motion, Placement};
use crate::Real;
use nalgebra::SVector;

impl<T: Real, const N: usize> Chain<T, N> {
    /// J̇q̇ in base coordinates from the spatial velocity `v` and acceleration `a` (at q̈ = 0,
    /// no gravity) of the last joint frame, and the world placement of the tip.
    #[inline]
    pub fn tip_bias_from(&self, v: &Motion<T>, a: &Motion<T>, tip: &Placement<T>) -> SVector<T, 6> {
        let vt = self.tip().act_inv_motion(v);
        let at = self.tip().act_inv_motion(a);
        // Classical acceleration of the tip point: spatial a plus ω × v.
        let lin = tip.rot * (at.lin + vt.ang.cross(&vt.lin));
        let ang = tip.rot * at.ang;
        SVector::<T, 6>::new(lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])
    }

    /// J̇(q, q̇) q̇.
    pub fn jacobian_dot_qdot6(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, 6> {
        let local = self.local_placements(q);
        let tip = self.tip_placement(&self.world_placements(&local));
        self.jacobian_dot_qdot_on(&local, qd, &tip)
    }

    /// J̇q̇ on given local placements and tip placement: velocities and accelerations at
    /// q̈ = 0, without gravity, propagated from the base.
    #[inline]
    pub fn jacobian_dot_qdot_on(
        &self,
        local: &[Placement<T>; N],
        qd: &SVector<T, N>,
        tip: &Placement<T>,
    ) -> SVector<T, 6> {
        let (mut v, mut a) = (Motion::zero(), Motion::zero());
        for (i, x) in local.iter().enumerate() {
            let vj = self.subspace(i).scale(qd[i]);
            v = x.act_inv_motion(&v).add(&vj);
            a = x.act_inv_motion(&a).add(&v.cross(&vj));
        }
        self.tip_bias_from(&v, &a, tip)
    }
}

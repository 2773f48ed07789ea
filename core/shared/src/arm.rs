use crate::Real;
use nalgebra::{SMatrix, SVector};

/// The task-space kinematics at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskKinematics<T: Real, const N: usize, const D: usize> {
    /// Task coordinates X(q) (see [`task`](crate::task) for what they are for each D).
    pub x: SVector<T, D>,
    /// Jacobian J(q): Ẋ = J q̇.
    pub jacobian: SMatrix<T, D, N>,
    /// J̇(q, q̇) q̇, the task acceleration at q̈ = 0.
    pub jdot_qdot: SVector<T, D>,
}

/// Everything a task-space law needs from the model at one state, evaluated together so that a
/// model can share its work between the terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmTerms<T: Real, const N: usize, const D: usize> {
    /// X(q).
    pub x: SVector<T, D>,
    /// J(q).
    pub jacobian: SMatrix<T, D, N>,
    /// J̇(q, q̇) q̇.
    pub jdot_qdot: SVector<T, D>,
    /// Mass matrix M(q), kg·m².
    pub mass: SMatrix<T, N, N>,
    /// Bias h(q, q̇) = V(q, q̇) + G(q) + F(q̇), N·m.
    pub bias: SVector<T, N>,
}

/// Kinematics that can carry an extra tool offset at the tip: what an online estimate of an
/// unknown tool needs.
///
/// An offset p of the task point, in the tip's own frame, moves it to x + R p, so its velocity
/// gains ω × (R p) = Φ(q, q̇) p: linear in p. [`ToolKinematics::tool_regressor`] is Φ (for a
/// pose, its orientation rows are zero: an offset does not turn the tip);
/// [`ToolKinematics::with_tool`] is the model with p added.
pub trait ToolKinematics<T: Real, const N: usize, const D: usize>:
    Kinematics<T, N, D> + Sized
{
    /// Φ(q, q̇), D × 3: the task velocity's change per metre of tool offset along each axis
    /// of the tip frame (a column is zero where the model cannot carry that offset).
    fn tool_regressor(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SMatrix<T, D, 3>;
    /// This model with its task point moved by `p` in the tip frame.
    fn with_tool(&self, p: &SVector<T, 3>) -> Self;

    /// What a tool estimate needs in one step, together so that a model can share its work
    /// between them: this model's X, J, J̇q̇, its Φ, and, for an offset `p`, the kinematics of
    /// the model with its tip moved by `p`. Equal, bit for bit, to the three calls apart.
    fn tool_terms(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        p: Option<&SVector<T, 3>>,
    ) -> ToolTerms<T, N, D> {
        ToolTerms {
            model: self.kinematics(q, qd),
            regressor: self.tool_regressor(q, qd),
            with_tool: p.map(|p| self.with_tool(p).kinematics(q, qd)),
        }
    }
}

/// The terms of a tool estimate at one state ([`ToolKinematics::tool_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolTerms<T: Real, const N: usize, const D: usize> {
    /// The model's own X, J, J̇q̇.
    pub model: TaskKinematics<T, N, D>,
    /// Φ(q, q̇).
    pub regressor: SMatrix<T, D, 3>,
    /// The kinematics with the tip moved by the offset asked for.
    pub with_tool: Option<TaskKinematics<T, N, D>>,
}

/// Task-space kinematics of an arm with `N` joints and a task of `D` dimensions. A model of
/// the kinematics alone is enough for a Jacobian estimate Ĵ.
pub trait Kinematics<T: Real, const N: usize, const D: usize> {
    /// X(q).
    fn forward_kinematics(&self, q: &SVector<T, N>) -> SVector<T, D>;
    /// J(q) = ∂X/∂q (for a pose, the geometric Jacobian: rows (v, ω)).
    fn jacobian(&self, q: &SVector<T, N>) -> SMatrix<T, D, N>;
    /// J̇(q, q̇) q̇.
    fn jacobian_dot_qdot(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, D>;
    /// The task frame's orientation in the base at q, whatever the task's dimension: where an
    /// IMU on the tool points (a planar arm's frame turns about z).
    fn task_rotation(&self, q: &SVector<T, N>) -> crate::spatial::Mat3<T>;

    /// X, J and J̇q̇ together. Models override this to share their work.
    fn kinematics(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> TaskKinematics<T, N, D> {
        TaskKinematics {
            x: self.forward_kinematics(q),
            jacobian: self.jacobian(q),
            jdot_qdot: self.jacobian_dot_qdot(q, qd),
        }
    }
}

/// Joint-space dynamics M(q) q̈ + V(q, q̇) + G(q) + F(q̇) = τ of an arm with `N` joints.
pub trait Dynamics<T: Real, const N: usize> {
    /// Mass matrix M(q), symmetric positive definite.
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;
    /// Gravity torque G(q).
    fn gravity(&self, q: &SVector<T, N>) -> SVector<T, N>;
    /// Bias h(q, q̇) = V + G + F.
    fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N>;
    /// Potential energy, J, with `gravity` = ∂/∂q of it.
    fn potential_energy(&self, q: &SVector<T, N>) -> T;
    /// The gravitational acceleration in the base, m/s² (what an accelerometer at rest reads,
    /// negated).
    fn gravity_vector(&self) -> crate::spatial::Vec3<T>;

    /// Inverse dynamics τ = M q̈ + h.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.mass_matrix(q) * qdd + self.bias(q, qd)
    }

    /// Kinetic plus potential energy, J.
    fn energy(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T {
        let m = self.mass_matrix(q);
        (qd.transpose() * m * qd)[(0, 0)] * T::lit(0.5) + self.potential_energy(q)
    }

    /// M's Cholesky factor and h at one state, from which q̈ for any τ at that state is one
    /// more solve ([`StateDynamics::acceleration`]): a plant that reports q̈ under the held
    /// torque and then integrates from the same state under a new one factors M once.
    /// `None` when M is not positive definite at this state (a non-finite state, say).
    fn state_dynamics(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> Option<StateDynamics<T, N>> {
        Some(StateDynamics {
            factor: crate::Llt::new(&self.mass_matrix(q))?,
            bias: self.bias(q, qd),
        })
    }

    /// Forward dynamics: q̈ from M q̈ = τ − h by a Cholesky solve (M is never inverted).
    /// `None` when M is not positive definite at this state (a non-finite state, say).
    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        self.state_dynamics(q, qd).map(|s| s.acceleration(tau))
    }
}

/// M's factor and h at one state ([`Dynamics::state_dynamics`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateDynamics<T: Real, const N: usize> {
    /// M = L Lᵀ.
    pub factor: crate::Llt<T, N>,
    /// h(q, q̇).
    pub bias: SVector<T, N>,
}

impl<T: Real, const N: usize> StateDynamics<T, N> {
    /// q̈ = M⁻¹ (τ − h).
    #[inline]
    pub fn acceleration(&self, tau: &SVector<T, N>) -> SVector<T, N> {
        self.factor.solve(&(tau - self.bias))
    }
}

/// A serial arm: its kinematics on a task of `D` dimensions and its dynamics.
pub trait SerialArm<T: Real, const N: usize, const D: usize>:
    Kinematics<T, N, D> + Dynamics<T, N>
{
    /// All terms at once. Models override this to share work between the terms.
    fn terms(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> ArmTerms<T, N, D> {
        let k = self.kinematics(q, qd);
        ArmTerms {
            x: k.x,
            jacobian: k.jacobian,
            jdot_qdot: k.jdot_qdot,
            mass: self.mass_matrix(q),
            bias: self.bias(q, qd),
        }
    }
}

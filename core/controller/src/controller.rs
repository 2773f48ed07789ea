//! Feedback linearisation around a law: τ = M p + h, with guards, limits and flags.
use crate::estimate::{Estimator, EstimatorState, Relaxation};
use crate::{
    ConfigError, ControlLaw, Field, Flags, Gains, GuardedInverse, JacobianModel, Law, LawInput,
    PaperLaw, Reference, StepError,
};
use armloop_shared::{
    Jacobian, JointVector, Kinematics, Measurement, Real, SMatrix, SVector, SerialArm, TaskVector,
    ToolKinematics, ToolTerms,
};

/// One step's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<T: Real, const N: usize> {
    /// Joint torques, N·m; always finite.
    pub tau: JointVector<T, N>,
    /// What happened in the step.
    pub flags: Flags,
    /// Why the step fell back to its defined output, if it did.
    pub error: Option<StepError>,
}

/// The controller's mutable state: the last command and counters of flagged steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState<T: Real, const N: usize, const D: usize> {
    /// The last command issued.
    pub last: Command<T, N>,
    /// Steps taken.
    pub steps: u64,
    /// Steps in which Ĵ was damped.
    pub singular_steps: u64,
    /// Steps in which a torque was clipped.
    pub saturated_steps: u64,
    /// Steps that fell back to the defined output.
    pub fallback_steps: u64,
    /// The online estimate (None until the first step of a controller with an estimator).
    pub estimate: Option<EstimatorState<T, D>>,
}

impl<T: Real, const N: usize, const D: usize> ControllerState<T, N, D> {
    /// A fresh state: zero torque, no steps.
    pub fn new() -> Self {
        Self {
            last: Command {
                tau: SVector::zeros(),
                flags: Flags::empty(),
                error: None,
            },
            steps: 0,
            singular_steps: 0,
            saturated_steps: 0,
            fallback_steps: 0,
            estimate: None,
        }
    }
}

impl<T: Real, const N: usize, const D: usize> Default for ControllerState<T, N, D> {
    fn default() -> Self {
        Self::new()
    }
}

/// A joint-space posture for a redundant arm (N > D), acting in the null space of Ĵ only:
/// z = Kp₀ (q₀ − q) − Kv₀ q̇.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posture<T: Real, const N: usize> {
    /// The preferred joint position q₀, rad.
    pub q0: JointVector<T, N>,
    /// Position gains Kp₀, 1/s².
    pub kp: JointVector<T, N>,
    /// Velocity gains Kv₀, 1/s.
    pub kv: JointVector<T, N>,
}

impl<T: Real, const N: usize> Posture<T, N> {
    /// q₀ finite, gains finite and ≥ 0.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let ok = |v: &JointVector<T, N>| v.iter().all(|g| g.is_finite() && *g >= T::zero());
        if !self.q0.iter().all(|x| x.is_finite()) {
            return Err(ConfigError {
                field: Field::PostureQ0,
                reason: "must be finite",
            });
        }
        if !ok(&self.kp) {
            return Err(ConfigError {
                field: Field::PostureKp,
                reason: "gains must be finite and >= 0",
            });
        }
        if !ok(&self.kv) {
            return Err(ConfigError {
                field: Field::PostureKv,
                reason: "gains must be finite and >= 0",
            });
        }
        Ok(())
    }

    /// z at (q, q̇).
    #[inline]
    pub fn acceleration(&self, q: &JointVector<T, N>, qd: &JointVector<T, N>) -> JointVector<T, N> {
        self.kp.component_mul(&(self.q0 - q)) - self.kv.component_mul(qd)
    }
}

/// Everything a [`Controller`] is made of; [`Controller::try_new`] validates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig<T: Real, A, const N: usize, const D: usize, K = A> {
    /// The dynamics model M(q), h(q, q̇) the controller linearises with.
    pub model: A,
    /// The controller's Ĵ.
    pub jacobian: JacobianModel<T, K>,
    /// The law.
    pub law: Law<T>,
    /// Task-space gains.
    pub gains: Gains<T, D>,
    /// The null-space posture (used only when N > D).
    pub posture: Option<Posture<T, N>>,
    /// The guarded inverse of Ĵ.
    pub inverse: GuardedInverse<T>,
    /// Optional symmetric per-joint torque limits |τ_i| ≤ limit_i, N·m.
    pub torque_limit: Option<JointVector<T, N>>,
    /// Online estimation of the scalar Jacobian error (None: none): it sets λ of the paper
    /// law, and corrects Ĵ for computed torque.
    pub estimator: Option<Estimator<T>>,
    /// What a tool estimate needs of the kinematics model `K` (None: no tool estimate);
    /// [`ControllerConfig::with_tool_kinematics`] sets it where `K` can carry a tool. The
    /// [`ToolKinematics`] bound is there, not on the controller.
    pub tool: Option<ToolModel<T, K, N, D>>,
}

/// The kinematics model's [`ToolKinematics::tool_terms`], taken where `K` implements it, so
/// that a controller whose model cannot carry a tool needs no such bound.
pub struct ToolModel<T: Real, K, const N: usize, const D: usize>(
    #[allow(clippy::type_complexity)]
    fn(&K, &JointVector<T, N>, &JointVector<T, N>, Option<&SVector<T, 3>>) -> ToolTerms<T, N, D>,
);

impl<T: Real, K: ToolKinematics<T, N, D>, const N: usize, const D: usize> ToolModel<T, K, N, D> {
    /// `K`'s tool terms.
    pub fn of() -> Self {
        Self(K::tool_terms)
    }
}

impl<T: Real, K, const N: usize, const D: usize> ToolModel<T, K, N, D> {
    #[inline]
    fn terms(
        &self,
        k: &K,
        q: &JointVector<T, N>,
        qd: &JointVector<T, N>,
        p: Option<&SVector<T, 3>>,
    ) -> ToolTerms<T, N, D> {
        (self.0)(k, q, qd, p)
    }
}

impl<T: Real, K, const N: usize, const D: usize> Clone for ToolModel<T, K, N, D> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T: Real, K, const N: usize, const D: usize> Copy for ToolModel<T, K, N, D> {}

impl<T: Real, K, const N: usize, const D: usize> PartialEq for ToolModel<T, K, N, D> {
    fn eq(&self, other: &Self) -> bool {
        // The same function: one `K` has one `tool_terms`.
        core::ptr::fn_addr_eq(self.0, other.0)
    }
}

impl<T: Real, K, const N: usize, const D: usize> core::fmt::Debug for ToolModel<T, K, N, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("ToolModel")
    }
}

impl<T: Real, A, K, const N: usize, const D: usize> ControllerConfig<T, A, N, D, K> {
    /// A configuration with the default guarded inverse, no posture and no torque limits.
    pub fn new(model: A, jacobian: JacobianModel<T, K>, law: Law<T>, gains: Gains<T, D>) -> Self {
        Self {
            model,
            jacobian,
            law,
            gains,
            posture: None,
            inverse: GuardedInverse::default(),
            torque_limit: None,
            estimator: None,
            tool: None,
        }
    }

    /// With the kinematics model's tool terms, for a tool estimate.
    pub fn with_tool_kinematics(mut self) -> Self
    where
        K: ToolKinematics<T, N, D>,
    {
        self.tool = Some(ToolModel::of());
        self
    }

    /// Checks every value, in the precision `T` it will run in; the error names the field as
    /// the scenario file does.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.gains.validate()?;
        self.jacobian.validate()?;
        self.inverse.validate()?;
        if let Some(p) = &self.posture {
            p.validate()?;
        }
        if let Law::Paper(p) = self.law {
            PaperLaw::with_relaxation(p.relaxation)?;
        }
        let tool = self.estimator.as_ref().is_some_and(|e| e.tool.is_some());
        if tool && (!matches!(self.jacobian, JacobianModel::Parametric(_)) || self.tool.is_none()) {
            return Err(ConfigError {
                field: Field::ControllerToolEstimate,
                reason: "a tool estimate needs the controller's own kinematics model \
                         (jacobian_error.kind = \"parametric\", and a law other than exact)",
            });
        }
        if let Some(limit) = &self.torque_limit {
            if !limit.iter().all(|l| l.is_finite() && *l > T::zero()) {
                return Err(ConfigError {
                    field: Field::ControllerTorqueLimit,
                    reason: "limits must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// A task-space controller on `N` joints and `D` task dimensions: a dynamics model (M, h), a
/// Jacobian estimate from a kinematics model `K`, a law, its gains and, for N > D, a posture.
///
/// Its configuration is private and validated once, in [`Controller::try_new`]: a controller
/// that exists is one that can run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Controller<T: Real, A, const N: usize, const D: usize, K = A> {
    config: ControllerConfig<T, A, N, D, K>,
}

impl<T: Real, A, K, const N: usize, const D: usize> Controller<T, A, N, D, K>
where
    A: SerialArm<T, N, D>,
    K: Kinematics<T, N, D>,
{
    /// Validates `config` (see [`ControllerConfig::validate`]).
    pub fn try_new(config: ControllerConfig<T, A, N, D, K>) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig<T, A, N, D, K> {
        &self.config
    }

    /// One control step: the torque for measurement `m` and reference `r`.
    ///
    /// Time budget: it runs once per control period (1 ms at 1 kHz) and must take a small part
    /// of it (README has the measured figures per arm, on the host and on a Cortex-M4F).
    /// Constant time, no allocation, no panic; the torque is always finite. A non-finite input
    /// gives gravity compensation G(q) (zero torque if q itself is not finite), flagged with
    /// [`Flags::NON_FINITE_INPUT`] and [`Flags::FALLBACK`].
    pub fn step(
        &self,
        state: &mut ControllerState<T, N, D>,
        m: &Measurement<T, N, D>,
        r: &Reference<T, D>,
    ) -> Command<T, N> {
        let bad_input = m.first_non_finite().or_else(|| r.first_non_finite());
        let mut cmd = match bad_input {
            Some(field) => {
                self.fallback(m, Flags::NON_FINITE_INPUT, StepError::NonFiniteInput(field))
            }
            None => self.linearise(state, m, r),
        };
        if let Some(limit) = &self.config.torque_limit {
            let clipped = cmd.tau.zip_map(limit, |t, l| t.max(-l).min(l));
            if clipped != cmd.tau {
                cmd.flags.insert(Flags::SATURATED);
                cmd.tau = clipped;
            }
        }
        state.steps += 1;
        state.singular_steps += u64::from(cmd.flags.contains(Flags::SINGULAR));
        state.saturated_steps += u64::from(cmd.flags.contains(Flags::SATURATED));
        state.fallback_steps += u64::from(cmd.flags.contains(Flags::FALLBACK));
        state.last = cmd;
        cmd
    }

    /// The tool estimate's share of a step, out of line so that a step without one carries
    /// none of its frame: Φ, and Ĵ, Ĵ̇q̇ with the estimated tool where computed torque uses it.
    #[inline(never)]
    #[allow(clippy::type_complexity)]
    fn tool_step(
        &self,
        k: &K,
        tool: &ToolModel<T, K, N, D>,
        e: &Estimator<T>,
        s: &EstimatorState<T, D>,
        m: &Measurement<T, N, D>,
    ) -> (
        SMatrix<T, D, 3>,
        Option<(Jacobian<T, D, N>, TaskVector<T, D>)>,
    ) {
        let p = e
            .tool_estimate(s)
            .filter(|&(_, ok)| ok && matches!(self.config.law, Law::ComputedTorque(_)))
            .map(|(p, _)| p);
        let t = tool.terms(k, &m.q, &m.qd, p.as_ref());
        (t.regressor, t.with_tool.map(|w| (w.jacobian, w.jdot_qdot)))
    }

    #[inline]
    fn linearise(
        &self,
        state: &mut ControllerState<T, N, D>,
        m: &Measurement<T, N, D>,
        r: &Reference<T, D>,
    ) -> Command<T, N> {
        let terms = self.config.model.terms(&m.q, &m.qd);
        let (mut j_hat, mut jdot_qdot_hat) = self.config.jacobian.estimate(&terms, &m.q, &m.qd);
        let mut adapted = false;
        // Ĵ is the learned one this step (tool offset or Broyden).
        let mut learned = false;
        let mut relaxation = None;
        if let Some(e) = &self.config.estimator {
            // The paper law keeps the model's Ĵ, whose error λ's band is argued for; a learned
            // Ĵ serves computed torque only (its stability does not rest on λ).
            let use_learned = matches!(self.config.law, Law::ComputedTorque(_));
            let model_jq = j_hat * m.qd;
            let s = state.estimate.get_or_insert_with(|| e.state());
            // This step's learned Ĵ is what the samples before this one taught (a prediction:
            // this sample then teaches the next step).
            if let Some((c, true)) = e.broyden_estimate(s).filter(|_| use_learned) {
                j_hat += c * j_hat;
                jdot_qdot_hat += c * jdot_qdot_hat;
                learned = true;
            }
            // A tool estimate's terms (out of line: a step without one carries none of its
            // frame): Φ, and Ĵ with the estimated tool once the estimate has converged
            // (computed torque only), from one pass of the controller's own kinematics.
            let tool = match (&self.config.jacobian, &self.config.tool) {
                (JacobianModel::Parametric(k), Some(tool)) if e.tool.is_some() => {
                    Some(self.tool_step(k, tool, e, s, m))
                }
                _ => None,
            };
            if let Some((_, Some(with))) = tool {
                (j_hat, jdot_qdot_hat) = with;
                learned = true;
            }
            // The scalar sample is of the Ĵ the law uses this step (θ̂ then scales it).
            let jq = if learned { j_hat * m.qd } else { model_jq };
            let a = e.observe(s, &m.xd, &jq);
            adapted = a.mode == Relaxation::Adaptive;
            match self.config.law {
                Law::Paper(_) => relaxation = Some(a.lambda),
                Law::ComputedTorque(_) => {
                    if let Some(theta) = a.correction {
                        j_hat *= theta;
                        jdot_qdot_hat *= theta;
                    }
                }
            }
            // Then the learners take this sample, against the model's prediction.
            e.observe_broyden(s, &model_jq, &m.xd);
            if let Some((phi, _)) = &tool {
                e.observe_tool(s, phi, &(m.xd - model_jq));
            }
        }
        let input = LawInput {
            relaxation,
            meas: m,
            reference: r,
            gains: &self.config.gains,
            j_hat: &j_hat,
            jdot_qdot_hat: &jdot_qdot_hat,
            posture: match (&self.config.posture, N > D) {
                (Some(p), true) => p.acceleration(&m.q, &m.qd),
                _ => SVector::zeros(),
            },
        };
        let (p, singular) = self.config.law.acceleration(&input, &self.config.inverse);
        let tau = terms.mass * p + terms.bias;
        if !tau.iter().all(|x| x.is_finite()) {
            return self.fallback(m, Flags::NON_FINITE_OUTPUT, StepError::NonFiniteOutput);
        }
        let mut flags = Flags::empty();
        if singular {
            flags.insert(Flags::SINGULAR);
        }
        if adapted {
            flags.insert(Flags::ADAPTED);
        }
        if learned {
            flags.insert(Flags::LEARNED);
        }
        Command {
            tau,
            flags,
            error: None,
        }
    }

    fn fallback(&self, m: &Measurement<T, N, D>, why: Flags, error: StepError) -> Command<T, N> {
        let q_finite = m.q.iter().all(|x| x.is_finite());
        let g = if q_finite {
            self.config.model.gravity(&m.q)
        } else {
            SVector::zeros()
        };
        let tau = if g.iter().all(|x| x.is_finite()) {
            g
        } else {
            SVector::zeros()
        };
        Command {
            tau,
            flags: why | Flags::FALLBACK,
            error: Some(error),
        }
    }
}

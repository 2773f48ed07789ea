//! Online estimation of the Jacobian error, and the relaxation that follows it.
//!
//! - [`scalar`]: recursive least squares on the paper's scalar error, θ = 1/(1 − k), from the
//!   measured task velocity and the model's Ĵ q̇; forgetting, an excitation test, and its
//!   confidence.
//! - [`relaxation`]: λ = (1 − k̂) g* inside a band that keeps the loop gain in (0, 2) whatever
//!   the estimate, with the conservative λ₀ = 1 − k_max as the fallback.
//! - [`tool`]: recursive least squares on an unknown tool offset, which enters the tip's
//!   velocity linearly; once converged, computed torque's Ĵ is its model's with the tool.
//! - [`broyden`]: a rank-one (Broyden) update of the whole Ĵ, for an error with no structure
//!   the model knows.
pub mod broyden;
pub mod relaxation;
pub mod scalar;
pub mod tool;

pub use broyden::{Broyden, BroydenConfig, BroydenState};
pub use relaxation::{AdaptiveRelaxation, Relaxation};
pub use scalar::{Confidence, ScalarRls, ScalarRlsConfig, ScalarRlsState};
pub use tool::{ToolConfidence, ToolRls, ToolRlsConfig, ToolRlsState};

use crate::ConfigError;
use armloop_shared::{Real, SMatrix, SVector};

/// A recursive-least-squares gain P kept symmetric and each coordinate axis' variance within
/// [`floor`, `top`] (any other direction's within M × `top`): where P_ii > top, row and column i are scaled by √(top / P_ii) (S P S
/// keeps P positive semi-definite and leaves the other directions' information alone). With
/// forgetting an unexcited direction grows by 1/μ an update; this stops it at the prior's
/// variance without rescaling the whole matrix, which would stop the excited directions from
/// forgetting.
#[inline]
pub(crate) fn bound_gain<T: Real, const M: usize>(
    p: SMatrix<T, M, M>,
    top: T,
    floor: T,
) -> SMatrix<T, M, M> {
    let p = (p + p.transpose()) * T::lit(0.5);
    let s = SVector::<T, M>::from_fn(|i, _| {
        if p[(i, i)] > top {
            (top / p[(i, i)]).sqrt()
        } else {
            T::one()
        }
    });
    // s_i s_j in one product, so that (i, j) and (j, i) round alike: P stays symmetric.
    let mut p = SMatrix::<T, M, M>::from_fn(|i, j| p[(i, j)] * (s[i] * s[j]));
    for i in 0..M {
        p[(i, i)] = p[(i, i)].max(floor);
    }
    p
}

/// What the controller learns online: the scalar estimate and the relaxation that follows it,
/// and optionally an unknown tool.
///
/// A tool or Broyden estimator learns a better Ĵ; the controller uses it in computed torque
/// only, where the scalar estimate then measures what is left (its sample is Ẋ against the
/// learned prediction). The paper law keeps the model's Ĵ and takes λ from the scalar
/// estimate of that Ĵ's error: the band's (0, 2) argument is about the model's Ĵ, and a
/// learned Ĵ could be wrong where the motion has not taught it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator<T: Real> {
    /// The estimator of k.
    pub rls: ScalarRls<T>,
    /// λ from it (the paper law).
    pub relaxation: AdaptiveRelaxation<T>,
    /// The estimator of an unknown tool offset (None: none).
    pub tool: Option<ToolRls<T>>,
    /// The Broyden estimator of the whole Ĵ (None: none).
    pub broyden: Option<Broyden<T>>,
}

/// The estimator's state and what it last decided, for `D` task dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorState<T: Real, const D: usize> {
    /// The estimate.
    pub rls: ScalarRlsState<T>,
    /// The λ of the last step.
    pub lambda: T,
    /// Which rule gave it.
    pub mode: Relaxation,
    /// The tool estimate, where there is a tool estimator.
    pub tool: Option<ToolRlsState<T>>,
    /// The Broyden correction, where there is a Broyden estimator.
    pub broyden: Option<BroydenState<T, D>>,
}

/// The tool estimate as reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolReport<T: Real> {
    /// p̂, m, in the tip frame.
    pub offset: [T; 3],
    /// Its standard errors, m.
    pub se: [T; 3],
    /// Whether it has converged (the controller's Ĵ then carries it).
    pub converged: bool,
}

/// What the estimator reports after a step: the estimate, its interval and the λ it chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateReport<T: Real> {
    /// k̂ = 1 − 1/θ̂.
    pub k_hat: T,
    /// The two-standard-error interval of k ([`Confidence::k_interval`]).
    pub k_interval: [T; 2],
    /// Whether it has converged ([`Confidence::converged`]).
    pub converged: bool,
    /// The λ of the last step.
    pub lambda: T,
    /// Which rule gave it.
    pub mode: Relaxation,
    /// Samples it learned from.
    pub updates: u64,
    /// The tool estimate, where there is a tool estimator.
    pub tool: Option<ToolReport<T>>,
    /// The Broyden estimator's relative prediction error √ρ and whether it has converged.
    pub broyden: Option<(T, bool)>,
}

/// One step's use of the estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptation<T: Real> {
    /// λ for the paper law.
    pub lambda: T,
    /// Which rule gave it.
    pub mode: Relaxation,
    /// θ̂ = 1/(1 − k̂) to scale Ĵ by, when the estimate is converged and plausible (computed
    /// torque: the `naive` law with a corrected Ĵ).
    pub correction: Option<T>,
}

impl<T: Real> Estimator<T> {
    /// The estimator and the relaxation, both validated.
    pub fn try_new(
        rls: ScalarRls<T>,
        relaxation: AdaptiveRelaxation<T>,
    ) -> Result<Self, ConfigError> {
        Ok(Self {
            rls,
            relaxation,
            tool: None,
            broyden: None,
        })
    }

    /// The same, with a Broyden estimator of the whole Ĵ (instead of a tool estimator).
    pub fn with_broyden(self, broyden: Broyden<T>) -> Self {
        Self {
            broyden: Some(broyden),
            tool: None,
            ..self
        }
    }

    /// The same, with a tool estimator (instead of a Broyden estimator).
    pub fn with_tool(self, tool: ToolRls<T>) -> Self {
        Self {
            tool: Some(tool),
            broyden: None,
            ..self
        }
    }

    /// The state before the first sample: the prior, λ₀.
    pub fn state<const D: usize>(&self) -> EstimatorState<T, D> {
        EstimatorState {
            rls: ScalarRlsState::new(&self.rls),
            lambda: self.relaxation.fallback(),
            mode: Relaxation::Fallback,
            tool: self.tool.as_ref().map(ToolRlsState::new),
            broyden: self.broyden.as_ref().map(BroydenState::new),
        }
    }

    /// The Broyden correction C learned so far ((I + C) Ĵ) and whether it has converged;
    /// None without a Broyden estimator.
    #[inline]
    pub fn broyden_estimate<const D: usize>(
        &self,
        s: &EstimatorState<T, D>,
    ) -> Option<(SMatrix<T, D, D>, bool)> {
        let (b, bs) = (self.broyden.as_ref()?, s.broyden.as_ref()?);
        Some((bs.correction, b.converged(bs)))
    }

    /// Teaches the Broyden estimator one sample: the model's prediction Ĵ q̇ and Ẋ.
    #[inline]
    pub fn observe_broyden<const D: usize>(
        &self,
        s: &mut EstimatorState<T, D>,
        jq: &SVector<T, D>,
        xd: &SVector<T, D>,
    ) {
        if let (Some(b), Some(bs)) = (self.broyden.as_ref(), s.broyden.as_mut()) {
            b.update(bs, jq, xd);
        }
    }

    /// The tool offset p̂ learned so far and whether it has converged; None without a tool
    /// estimator.
    #[inline]
    pub fn tool_estimate<const D: usize>(
        &self,
        s: &EstimatorState<T, D>,
    ) -> Option<(SVector<T, 3>, bool)> {
        let (t, ts) = (self.tool.as_ref()?, s.tool.as_ref()?);
        Some((ts.offset, t.confidence(ts).converged))
    }

    /// Teaches the tool estimator one sample: Φ(q, q̇) and what the model missed, Ẋ − Ĵ q̇.
    #[inline]
    pub fn observe_tool<const D: usize>(
        &self,
        s: &mut EstimatorState<T, D>,
        phi: &SMatrix<T, D, 3>,
        miss: &SVector<T, D>,
    ) {
        if let (Some(t), Some(ts)) = (self.tool.as_ref(), s.tool.as_mut()) {
            t.update(ts, phi, miss);
        }
    }

    /// The estimate in `s`, its confidence and the last λ.
    ///
    /// ```
    /// use armloop_controller::estimate::{
    ///     AdaptiveRelaxation, Estimator, Relaxation, ScalarRls, ScalarRlsConfig,
    /// };
    /// use armloop_shared::SVector;
    /// let e = Estimator::try_new(
    ///     ScalarRls::try_new(ScalarRlsConfig::<f64>::new()).unwrap(),
    ///     AdaptiveRelaxation::try_new(1.0, 0.9, 0.9).unwrap(),
    /// )
    /// .unwrap();
    /// let mut s = e.state();
    /// let jq = SVector::<f64, 2>::new(0.1, -0.2);
    /// for _ in 0..200 {
    ///     e.observe(&mut s, &(jq * 2.5), &jq); // k = 0.6: Ẋ = Ĵq̇ / (1 − k)
    /// }
    /// let r = e.report(&s);
    /// // Within the prior's pull (P₀ = 10³ against 200 samples of |Ĵq̇|² = 0.05).
    /// assert!((r.k_hat - 0.6).abs() < 1e-4 && r.converged);
    /// assert_eq!((r.mode, r.updates), (Relaxation::Adaptive, 200));
    /// ```
    pub fn report<const D: usize>(&self, s: &EstimatorState<T, D>) -> EstimateReport<T> {
        let c = self.rls.confidence(&s.rls);
        EstimateReport {
            k_hat: self.rls.k_hat(&s.rls),
            k_interval: c.k_interval,
            converged: c.converged,
            lambda: s.lambda,
            mode: s.mode,
            updates: s.rls.updates,
            tool: self.tool.as_ref().zip(s.tool.as_ref()).map(|(t, ts)| {
                let c = t.confidence(ts);
                ToolReport {
                    offset: [ts.offset[0], ts.offset[1], ts.offset[2]],
                    se: c.se,
                    converged: c.converged,
                }
            }),
            broyden: self
                .broyden
                .as_ref()
                .zip(s.broyden.as_ref())
                .map(|(b, bs)| (b.relative_error(bs), b.converged(bs))),
        }
    }

    /// Takes one sample (measured Ẋ, the model's Ĵ q̇) and decides this step's λ and Ĵ
    /// correction. Constant time, no allocation.
    #[inline]
    pub fn observe<const D: usize>(
        &self,
        s: &mut EstimatorState<T, D>,
        xd: &SVector<T, D>,
        jq: &SVector<T, D>,
    ) -> Adaptation<T> {
        self.rls.update(&mut s.rls, xd, jq);
        let k = self.rls.k_hat(&s.rls);
        let c = self.rls.confidence(&s.rls);
        let (lambda, mode) = self.relaxation.lambda(k, &c);
        s.lambda = lambda;
        s.mode = mode;
        Adaptation {
            lambda,
            mode,
            correction: (mode == Relaxation::Adaptive).then_some(s.rls.theta),
        }
    }
}

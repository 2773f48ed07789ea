//! Online estimation of the Jacobian error, and the relaxation that follows it.
//!
//! - [`scalar`]: recursive least squares on the paper's scalar error, θ = 1/(1 − k), from the
//!   measured task velocity and the model's Ĵ q̇; forgetting, an excitation test, and its
//!   confidence.
//! - [`relaxation`]: λ = (1 − k̂) g* inside a band that keeps the loop gain in (0, 2) whatever
//!   the estimate, with the conservative λ₀ = 1 − k_max as the fallback.
pub mod relaxation;
pub mod scalar;

pub use relaxation::{AdaptiveRelaxation, Relaxation};
pub use scalar::{Confidence, ScalarRls, ScalarRlsConfig, ScalarRlsState};

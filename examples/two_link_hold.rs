//! The paper's 2-link arm held in place by the paper's law.
//!
//! The controller is eq. 19 with the paper's Jacobian error Ĵ = (1 − k) J, k = 0.6, and the
//! relaxation λ = 1 − k_max = 0.1 that keeps it stable for every k ≤ 0.9; the plant is the
//! simulated arm of `armloop-plant` (RK4, 2 substeps, 1 kHz). The arm starts at rest on the
//! hold point with no torque applied yet, so the first sample measures it falling: the law
//! catches it and brings it back. After 1 s the example prints the largest and the final
//! position error, and exits with 1 unless the final error is below 0.1 mm.
//!
//! ```text
//! cargo run --example two_link_hold
//! ```
use armloop_controller::{
    Controller, ControllerConfig, ControllerState, Gains, JacobianModel, Law, PaperLaw, Trajectory,
};
use armloop_plant::{Noise, Plant, PlantConfig};
use armloop_shared::{Elbow, SVector, TwoLink};
use std::process::ExitCode;

/// The final position error must be below this, m.
const BOUND: f64 = 1e-4;

/// 1 s at 1 kHz.
const TICKS: u64 = 1000;

fn main() -> ExitCode {
    match run() {
        Ok((worst, last)) if last < BOUND => {
            println!(
                "two_link_hold: held for 1 s; largest error {worst:.2e} m, final error {last:.2e} m"
            );
            ExitCode::SUCCESS
        }
        Ok((worst, last)) => {
            eprintln!(
                "two_link_hold: final error {last:.2e} m (largest {worst:.2e} m) is not below {BOUND:.0e} m"
            );
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("two_link_hold: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Holds the arm for [`TICKS`] samples; returns the largest and the final position error, m.
fn run() -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let arm = TwoLink::<f64>::paper();
    let point = SVector::<f64, 2>::new(0.5, 5.0);
    let q0 = arm
        .inverse_kinematics(&point, Elbow::Up)
        .ok_or("the hold point is out of reach")?;

    let law = Law::Paper(PaperLaw::from_k_max(0.9)?);
    let controller: Controller<f64, TwoLink<f64>, 2, 2> =
        Controller::try_new(ControllerConfig::new(
            arm,
            JacobianModel::Scalar { k: 0.6 },
            law,
            Gains::uniform(100.0, 20.0),
        ))?;
    let mut state = ControllerState::new();
    let reference = Trajectory::Hold { point }.sample(0.0);

    let mut plant: Plant<f64, TwoLink<f64>, 2, 2> =
        Plant::new(arm, PlantConfig::default(), q0, Noise::default());
    let mut worst = 0.0f64;
    for _ in 0..TICKS {
        let m = plant.measure().map_err(|d| d.to_string())?;
        worst = worst.max((point - m.x).norm());
        let command = controller.step(&mut state, &m, &reference);
        plant.advance(&command.tau).map_err(|d| d.to_string())?;
    }
    let last = plant.measure().map_err(|d| d.to_string())?;
    Ok((worst, (point - last.x).norm()))
}

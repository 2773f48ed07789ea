//! The Panda from its URDF under the paper's law, on a 3-D position task.
//!
//! `armloop_urdf::load` reads `robots/panda/panda.urdf` from `panda_link0` to `panda_hand` into
//! a 7-joint `Chain`; the controller believes Ĵ = (1 − k) J with k = 0.5 and runs eq. 19 with
//! λ = 1 − k_max = 0.1, a null-space posture holding the four redundant directions near the
//! ready pose. The hand is moved 5 cm forward and 5 cm down from the ready pose and held there
//! for 1 s on the simulated arm; the example exits with 1 unless the final error is below 1 mm.
//!
//! ```text
//! cargo run --example panda_urdf
//! ```
use armloop_controller::{
    Controller, ControllerConfig, ControllerState, Gains, JacobianModel, Law, PaperLaw, Posture,
    Trajectory,
};
use armloop_plant::{Noise, Plant, PlantConfig};
use armloop_shared::{Chain, Kinematics, SVector};
use armloop_urdf::{Selection, URDF_GRAVITY};
use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(e) if e < 1e-3 => {
            println!("panda_urdf: the hand moved 7.1 cm and held; error after 1 s {e:.2e} m");
            ExitCode::SUCCESS
        }
        Ok(e) => {
            eprintln!("panda_urdf: error after 1 s {e:.2e} m, not below 1 mm");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("panda_urdf: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs 1 s at 1 kHz; returns the final position error of the hand, m.
fn run() -> Result<f64, Box<dyn std::error::Error>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda/panda.urdf");
    let selection = Selection {
        base: "panda_link0".into(),
        tip: "panda_hand".into(),
        ..Selection::default()
    };
    let arm: Chain<f64, 7> =
        armloop_urdf::load(&path, &selection).and_then(|urdf| urdf.chain::<7>(URDF_GRAVITY))?;
    let ready =
        SVector::<f64, 7>::from_column_slice(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let target = Kinematics::<f64, 7, 3>::forward_kinematics(&arm, &ready)
        + SVector::<f64, 3>::new(0.05, 0.0, -0.05);

    let law = Law::Paper(PaperLaw::from_k_max(0.9)?);
    let mut config: ControllerConfig<f64, Chain<f64, 7>, 7, 3> = ControllerConfig::new(
        arm,
        JacobianModel::Scalar { k: 0.5 },
        law,
        Gains::uniform(100.0, 20.0),
    );
    config.posture = Some(Posture {
        q0: ready,
        kp: SVector::repeat(25.0),
        kv: SVector::repeat(10.0),
    });
    let controller = Controller::try_new(config)?;
    let mut state = ControllerState::new();
    let reference = Trajectory::Hold { point: target }.sample(0.0);

    let mut plant: Plant<f64, Chain<f64, 7>, 7, 3> =
        Plant::new(arm, PlantConfig::default(), ready, Noise::default());
    for _ in 0..1000 {
        let m = plant.measure().map_err(|d| d.to_string())?;
        let command = controller.step(&mut state, &m, &reference);
        plant.advance(&command.tau).map_err(|d| d.to_string())?;
    }
    let m = plant.measure().map_err(|d| d.to_string())?;
    Ok((target - m.x).norm())
}

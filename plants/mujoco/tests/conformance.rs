//! armloop's dynamics against an engine nobody here wrote: MuJoCo 3.17's M(q), bias forces and
//! task-frame kinematics against armloop's CRBA, RNEA, FK, J and J̇q̇, on the paper's 2-link
//! arm, the UR5 and the Panda, with friction, armature, damping, limits and contacts off; and a
//! 1 s open-loop run of each on the same torque sequence. Built with the `mujoco` feature
//! (`.ci/run` runs it; README, "MuJoCo", gives the figures).
#![cfg(feature = "mujoco")]
use armloop_mujoco::{Integrator, ModelSource, MujocoArm, MujocoConfig};
use armloop_plant::{Noise, Plant, PlantConfig};
use armloop_rt::plant_loop::Arm;
use armloop_shared::spatial::Placement;
use armloop_shared::{task_error, Dynamics, SVector, SerialArm, TwoLink};
use armloop_urdf::{load, Selection, UrdfArm, URDF_GRAVITY};
use rand::{Rng, SeedableRng};
use std::path::Path;

fn robot(file: &str, base: &str, tip: &str) -> (UrdfArm, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots")
        .join(file);
    let sel = Selection {
        base: base.into(),
        tip: tip.into(),
        tool: None,
        locks: Vec::new(),
    };
    let mut arm = load(&path, &sel).unwrap();
    // MuJoCo's damping is a passive force, not a bias force: both sides without it.
    arm.joints.iter_mut().for_each(|j| j.spec.damping = 0.0);
    (arm, std::fs::read_to_string(&path).unwrap())
}

fn config(source: ModelSource, u: Option<&UrdfArm>, n: usize, gravity: [f64; 3]) -> MujocoConfig {
    let (joints, base, body, site) = match u {
        Some(u) => (
            u.joints.iter().map(|j| j.name.clone()).collect(),
            u.base.clone(),
            u.joints.last().unwrap().links[0].clone(),
            u.tip.placement(),
        ),
        None => (
            vec!["q1".into(), "q2".into()],
            "base".into(),
            "tip".into(),
            Placement::identity(),
        ),
    };
    MujocoConfig {
        source,
        joints,
        base,
        body,
        site,
        timestep: 1e-3,
        substeps: 1,
        integrator: Integrator::ImplicitFast,
        frictionloss: Some(vec![0.0; n]),
        armature: Some(vec![0.0; n]),
        damping: Some(vec![0.0; n]),
        gravity,
        limits: false,
        contact: None,
        qd_limit: 1e3,
    }
}

/// Largest relative errors over 100 random states: M, h, X, Ẋ, Ẍ.
fn compare<A, const N: usize, const D: usize>(
    name: &str,
    chain: &A,
    mj: &mut MujocoArm<N, D>,
) -> [f64; 5]
where
    A: SerialArm<f64, N, D>,
{
    let mut rng = rand::rngs::StdRng::seed_from_u64(20);
    let mut worst = [0.0f64; 5];
    let rel = |a: f64, scale: f64| a / scale.max(1e-300);
    for _ in 0..100 {
        let q = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-2.5..2.5));
        let qd = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-1.5..1.5));
        let qdd = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-3.0..3.0));
        mj.set_state(&q, &qd);
        let (m, h) = mj.dynamics();
        let m_ref = chain.mass_matrix(&q);
        let h_ref = chain.bias(&q, &qd);
        worst[0] = worst[0].max(rel((m - m_ref).norm(), m_ref.norm()));
        worst[1] = worst[1].max(rel((h - h_ref).norm(), h_ref.norm()));
        let (x, xd, xdd) = mj.task_state(&qdd);
        let k = chain.kinematics(&q, &qd);
        let xd_ref = k.jacobian * qd;
        let xdd_ref = k.jacobian * qdd + k.jdot_qdot;
        worst[2] = worst[2].max(rel(task_error(&k.x, &x).norm(), k.x.norm()));
        worst[3] = worst[3].max(rel((xd - xd_ref).norm(), xd_ref.norm()));
        worst[4] = worst[4].max(rel((xdd - xdd_ref).norm(), xdd_ref.norm()));
    }
    eprintln!(
        "{name}: relative error, worst of 100 states: M {:.1e}, h {:.1e}, X {:.1e}, Ẋ {:.1e}, Ẍ {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    worst
}

/// |Δq| at the end of 1 s from rest at `q0` under the same open-loop torque sequence
/// (gravity at q0 plus a chirp), built-in RK4 (10 substeps) against MuJoCo (`integrator`).
fn open_loop<A, const N: usize, const D: usize>(
    chain: A,
    cfg: &MujocoConfig,
    integrator: Integrator,
    q0: SVector<f64, N>,
) -> f64
where
    A: SerialArm<f64, N, D> + Clone,
{
    let cfg = MujocoConfig {
        integrator,
        ..cfg.clone()
    };
    let mut mj = MujocoArm::<N, D>::new(&cfg, 1e-3, &q0, Noise::default()).unwrap();
    let g0 = chain.gravity(&q0);
    // 10 substeps of 0.1 ms rather than the plant's default 2 of 0.5 ms: the reference
    // should be far finer than MuJoCo's 1 ms step, which is what this run measures.
    let fine = PlantConfig {
        substeps: 10,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(chain, fine, q0, Noise::default());
    for k in 0..1000 {
        let t = k as f64 * 1e-3;
        let tau = SVector::<f64, N>::from_fn(|i, _| {
            g0[i] * 0.9 + 0.5 * (6.0 * t * (1.0 + i as f64)).sin()
        });
        Arm::measure(&mut plant).unwrap();
        mj.measure().unwrap();
        Arm::advance(&mut plant, &tau).unwrap();
        mj.advance(&tau).unwrap();
    }
    let a = Arm::measure(&mut plant).unwrap().q;
    let b = mj.measure().unwrap().q;
    (a - b).amax()
}

#[test]
fn the_paper_arm_in_mujoco_has_armlooops_closed_form_dynamics_and_kinematics() {
    let arm = TwoLink::paper();
    let cfg = config(ModelSource::TwoLink(arm), None, 2, [0.0, -arm.g, 0.0]);
    let mut mj = MujocoArm::<2, 2>::new(&cfg, 1e-3, &SVector::zeros(), Noise::default()).unwrap();
    let w = compare("2-link", &arm, &mut mj);
    // The point masses carry 1e-12 kg·m² of rotational inertia in MuJoCo (M: 6e-14 here).
    assert!(w.iter().all(|e| *e < 1e-12), "{w:?}");
    let q0 = SVector::from([0.3, 0.4]);
    let d_fast = open_loop(arm, &cfg, Integrator::ImplicitFast, q0);
    let d_rk4 = open_loop(arm, &cfg, Integrator::Rk4, q0);
    eprintln!("2-link open loop, 1 s: |Δq| implicitfast {d_fast:.2e} rad, rk4 {d_rk4:.2e} rad");
    // Measured: 4e-13 and 7e-4 rad.
    assert!(d_rk4 < 1e-11, "{d_rk4}");
    assert!(d_fast < 2e-3, "{d_fast}");
}

/// One URDF arm on MuJoCo in task dimension D: the dynamics and kinematics at 100 states, and
/// the open-loop runs from `q0`, which end within `bounds` (RK4, implicitfast) rad of armloop's.
fn urdf_arm<const N: usize, const D: usize>(
    file: &str,
    base: &str,
    tip: &str,
    q0: [f64; N],
    bounds: [f64; 2],
) {
    let (u, text) = robot(file, base, tip);
    let chain = u.chain::<N>(URDF_GRAVITY).unwrap();
    let cfg = config(ModelSource::Urdf(text), Some(&u), N, URDF_GRAVITY);
    let q0 = SVector::from(q0);
    let mut mj = MujocoArm::<N, D>::new(&cfg, 1e-3, &q0, Noise::default()).unwrap();
    let name = format!("{file} (D = {D})");
    let w = compare(&name, &chain, &mut mj);
    assert!(w.iter().all(|e| *e < 1e-12), "{name}: {w:?}");
    let d_fast = open_loop::<_, N, D>(chain, &cfg, Integrator::ImplicitFast, q0);
    let d_rk4 = open_loop::<_, N, D>(chain, &cfg, Integrator::Rk4, q0);
    eprintln!("{name} open loop, 1 s: |Δq| implicitfast {d_fast:.2e} rad, rk4 {d_rk4:.2e} rad");
    assert!(d_rk4 < bounds[0], "{d_rk4}");
    assert!(d_fast < bounds[1], "{d_fast}");
}

#[test]
fn the_ur5_urdf_in_mujoco_has_armloops_crba_rnea_and_kinematics() {
    let q0 = [0.0, -1.2, 1.4, -1.6, -1.57, 0.0];
    // Measured: 2e-10 and 3e-3 rad.
    urdf_arm::<6, 6>(
        "ur5/ur5_robot.urdf",
        "base_link",
        "ee_link",
        q0,
        [2e-9, 8e-3],
    );
}

#[test]
fn the_panda_urdf_in_mujoco_has_armloops_crba_rnea_and_kinematics() {
    let q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    // Measured: 2e-9 and 6e-3 rad.
    urdf_arm::<7, 6>(
        "panda/panda.urdf",
        "panda_link0",
        "panda_hand",
        q0,
        [2e-8, 1.5e-2],
    );
    urdf_arm::<7, 3>(
        "panda/panda.urdf",
        "panda_link0",
        "panda_hand",
        q0,
        [2e-8, 1.5e-2],
    );
}

#[test]
fn mujocos_gravity_torque_is_its_bias_at_rest() {
    let (u, text) = robot("panda/panda.urdf", "panda_link0", "panda_hand");
    let chain = u.chain::<7>(URDF_GRAVITY).unwrap();
    let cfg = config(ModelSource::Urdf(text), Some(&u), 7, URDF_GRAVITY);
    let q = SVector::from([0.1, -0.5, 0.2, -2.0, 0.3, 1.2, 0.4]);
    let mj = MujocoArm::<7, 3>::new(&cfg, 1e-3, &q, Noise::default()).unwrap();
    let g = mj.gravity(&q);
    let g_ref = chain.gravity(&q);
    assert!((g - g_ref).norm() < 1e-12 * g_ref.norm(), "{g} vs {g_ref}");
}

#[test]
fn the_joint_torque_sensor_reads_the_links_dynamics_past_armature_damping_and_friction() {
    let (u, text) = robot("panda/panda.urdf", "panda_link0", "panda_hand");
    let chain = u.chain::<7>(URDF_GRAVITY).unwrap();
    let mut cfg = config(ModelSource::Urdf(text), Some(&u), 7, URDF_GRAVITY);
    // The drive side's losses, of the Menagerie Panda's and Gaz et al.'s size.
    cfg.armature = Some(vec![0.1; 7]);
    cfg.damping = Some(vec![1.0; 7]);
    cfg.frictionloss = Some(vec![0.3, 0.6, 0.2, 0.6, 0.3, 0.3, 0.15]);
    let q0 = SVector::from([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let mut mj = MujocoArm::<7, 3>::new(&cfg, 1e-3, &q0, Noise::default()).unwrap();
    let mut worst_link: f64 = 0.0;
    let mut worst_applied: f64 = 0.0;
    let mut applied = SVector::<f64, 7>::zeros();
    for k in 0..500 {
        let m = mj.measure().unwrap();
        // The links' own dynamics (armloop's RNEA on the URDF) at the state MuJoCo reached.
        let link = chain.rnea(&m.q, &m.qd, &m.qdd);
        let scale = link.norm().max(1.0);
        if k > 0 {
            worst_link = worst_link.max((m.tau - link).norm() / scale);
            worst_applied = worst_applied.max((applied - link).norm() / scale);
        }
        let t = k as f64 * 1e-3;
        let wave = SVector::<f64, 7>::from_fn(|i, _| 3.0 * (7.0 * t + i as f64).sin());
        applied = chain.gravity(&m.q) + wave;
        mj.advance(&applied).unwrap();
    }
    eprintln!("τ_J vs RNEA {worst_link:.2e}, applied vs RNEA {worst_applied:.2e}");
    // Measured: 1.9e-15 past the losses, against 0.21 for the torque applied.
    assert!(
        worst_link < 1e-9,
        "τ_J vs the links' RNEA: {worst_link:.2e}"
    );
    assert!(
        worst_applied > 1e-2,
        "the losses are too small to test: {worst_applied:.2e}"
    );
}

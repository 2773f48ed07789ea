//! One conformance suite, run on every arm model: the paper's `TwoLink` in closed form, the
//! chain of the 2-link URDF, the UR5 and the Panda (each on its task spaces).
use armloop_shared::{task_error, Dynamics, SMatrix, SVector, SerialArm, ToolKinematics, TwoLink};
use armloop_urdf::{load, Selection, URDF_GRAVITY};
use rand::{Rng, SeedableRng};
use std::path::Path;

fn robot(file: &str, base: &str, tip: &str, locks: &[(&str, f64)]) -> armloop_urdf::UrdfArm {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots");
    let sel = Selection {
        base: base.into(),
        tip: tip.into(),
        tool: None,
        locks: locks.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
    };
    load(&root.join(file), &sel).unwrap_or_else(|e| panic!("{e}"))
}

/// The Panda's URDF gives every joint 0.003 N·m·s/rad of viscous damping; the conservative
/// checks (energy, Ṁ − 2C) need it off, so the suite runs on the undamped chain and
/// `damping_dissipates` checks the damped one.
fn panda_with(damped: bool) -> armloop_shared::Chain<f64, 7> {
    let mut arm = robot("panda/panda.urdf", "panda_link0", "panda_hand", &[]);
    if !damped {
        arm.joints.iter_mut().for_each(|j| j.spec.damping = 0.0);
    }
    arm.chain::<7>(URDF_GRAVITY).unwrap()
}

fn panda() -> armloop_shared::Chain<f64, 7> {
    panda_with(false)
}

fn ur5() -> armloop_shared::Chain<f64, 6> {
    robot("ur5/ur5_robot.urdf", "base_link", "ee_link", &[])
        .chain::<6>(URDF_GRAVITY)
        .unwrap()
}

fn two_link_chain() -> armloop_shared::Chain<f64, 2> {
    robot("two_link/two_link.urdf", "base", "tip", &[])
        .chain::<2>([0.0, -9.81, 0.0])
        .unwrap()
}

fn random_state<const N: usize>(
    rng: &mut rand::rngs::StdRng,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let q = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-2.5..2.5));
    let qd = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-1.5..1.5));
    (q, qd)
}

/// Every check of the suite on one model; `name` labels the failures.
fn conformance<A, const N: usize, const D: usize>(name: &str, arm: &A)
where
    A: SerialArm<f64, N, D> + ToolKinematics<f64, N, D>,
{
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for _ in 0..40 {
        let (q, qd) = random_state::<N>(&mut rng);
        let m = arm.mass_matrix(&q);
        let scale = m.amax().max(1e-9);
        // M symmetric positive definite.
        assert!(
            (m - m.transpose()).amax() <= 1e-12 * scale,
            "{name}: M not symmetric"
        );
        assert!(
            m.cholesky().is_some(),
            "{name}: M not positive definite at {q:?}"
        );
        // RNEA(q, q̇, q̈) = M q̈ + h, and the forward/inverse round trip.
        let qdd = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-3.0..3.0));
        let tau = arm.inverse_dynamics(&q, &qd, &qdd);
        let direct = m * qdd + arm.bias(&q, &qd);
        assert!(
            (tau - direct).amax() <= 1e-9 * (1.0 + direct.amax()),
            "{name}: RNEA != Mq̈ + h"
        );
        let back = arm.forward_dynamics(&q, &qd, &tau).expect("M is SPD");
        assert!(
            (back - qdd).amax() <= 1e-7,
            "{name}: FD(ID(q̈)) != q̈: {:e}",
            (back - qdd).amax()
        );
        // CRBA's columns against RNEA with unit accelerations.
        let g = arm.gravity(&q);
        for i in 0..N {
            let e = SVector::<f64, N>::from_fn(|r, _| if r == i { 1.0 } else { 0.0 });
            let col = arm.inverse_dynamics(&q, &SVector::zeros(), &e) - g;
            assert!(
                (col - m.column(i)).amax() <= 1e-10 * scale,
                "{name}: CRBA column {i} differs from RNEA"
            );
        }
        // G = ∇ of the potential (central differences).
        let eps = 1e-6;
        for i in 0..N {
            let mut a = q;
            let mut b = q;
            a[i] += eps;
            b[i] -= eps;
            let fd = (arm.potential_energy(&a) - arm.potential_energy(&b)) / (2.0 * eps);
            assert!(
                (fd - g[i]).abs() <= 1e-6 * (1.0 + g.amax()),
                "{name}: G[{i}] {} vs ∇V {fd}",
                g[i]
            );
        }
        // q̇ᵀ (Ṁ − 2C) q̇ = 0 with C q̇ = h − G (Ṁ by central differences along q̇): the energy
        // balance that the skew-symmetry of Ṁ − 2C stands for.
        let h = 1e-6;
        let mdot = (arm.mass_matrix(&(q + qd * h)) - arm.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let cqd = arm.bias(&q, &qd) - g;
        let s = (qd.transpose() * mdot * qd)[(0, 0)] - 2.0 * qd.dot(&cqd);
        assert!(
            s.abs() <= 1e-6 * (1.0 + scale),
            "{name}: q̇ᵀ(Ṁ − 2C)q̇ = {s:e}"
        );
        // J against finite differences of FK (position rows and the orientation's log).
        let k = arm.kinematics(&q, &qd);
        let x = arm.forward_kinematics(&q);
        assert!(
            task_error(&x, &k.x).amax() <= 1e-12,
            "{name}: kinematics().x != FK"
        );
        let jac: SMatrix<f64, D, N> = arm.jacobian(&q);
        assert!(
            (jac - k.jacobian).amax() <= 1e-12,
            "{name}: kinematics().J != J"
        );
        for i in 0..N {
            let mut a = q;
            let mut b = q;
            a[i] += eps;
            b[i] -= eps;
            let fd =
                task_error(&arm.forward_kinematics(&a), &arm.forward_kinematics(&b)) / (2.0 * eps);
            assert!(
                (fd - jac.column(i)).amax() <= 1e-6 * (1.0 + jac.amax()),
                "{name}: J column {i} vs finite differences: {:e}",
                (fd - jac.column(i)).amax()
            );
        }
        // J̇q̇ = d/dt (J q̇) along q + t q̇.
        let jp: SMatrix<f64, D, N> = arm.jacobian(&(q + qd * h));
        let jm: SMatrix<f64, D, N> = arm.jacobian(&(q - qd * h));
        let fd = (jp - jm) * qd / (2.0 * h);
        assert!(
            (fd - k.jdot_qdot).amax() <= 1e-5 * (1.0 + k.jdot_qdot.amax()),
            "{name}: J̇q̇ vs finite differences: {:e}",
            (fd - k.jdot_qdot).amax()
        );
        // terms() agrees with the separate calls.
        let t = arm.terms(&q, &qd);
        assert!((t.mass - m).amax() <= 1e-12 * scale, "{name}: terms().mass");
        assert!(
            (t.bias - arm.bias(&q, &qd)).amax() <= 1e-9 * (1.0 + g.amax()),
            "{name}: terms().bias"
        );
        assert!(
            (t.jdot_qdot - k.jdot_qdot).amax() <= 1e-10 * (1.0 + k.jdot_qdot.amax()),
            "{name}: terms().jdot_qdot"
        );
        assert!(task_error(&t.x, &x).amax() <= 1e-12, "{name}: terms().x");
        // A tool offset p changes the task velocity by Φ p, exactly (a rigid extension),
        // and does not change the dynamics model's joints.
        let p = SVector::<f64, 3>::from_fn(|_, _| rng.random_range(-0.2..0.2));
        let tool = arm.with_tool(&p);
        let dv = (tool.jacobian(&q) - arm.jacobian(&q)) * qd;
        let phi = arm.tool_regressor(&q, &qd);
        assert!(
            (dv - phi * p).amax() <= 1e-12 * (1.0 + dv.amax()),
            "{name}: tool regressor {:e}",
            (dv - phi * p).amax()
        );
        assert!(
            phi.amax() > 0.0 || qd.amax() == 0.0,
            "{name}: a zero regressor while moving"
        );
        assert_eq!(
            arm.with_tool(&SVector::zeros()).jacobian(&q),
            arm.jacobian(&q),
            "{name}: a zero tool"
        );
        // A tool estimate's terms in one pass (a chain's one ChainData) are the three calls
        // apart, bit for bit: sharing the placements changes no number.
        let tt = arm.tool_terms(&q, &qd, Some(&p));
        assert_eq!(
            tt.model,
            arm.kinematics(&q, &qd),
            "{name}: tool_terms().model"
        );
        assert_eq!(tt.regressor, phi, "{name}: tool_terms().regressor");
        assert_eq!(
            tt.with_tool,
            Some(tool.kinematics(&q, &qd)),
            "{name}: tool_terms().with_tool"
        );
        assert_eq!(arm.tool_terms(&q, &qd, None).with_tool, None);
    }
}

/// Energy over 10 s with τ = 0 (RK4, step h); returns the largest relative drift.
fn energy_drift<A: Dynamics<f64, N>, const N: usize>(arm: &A, q0: SVector<f64, N>, h: f64) -> f64 {
    let mut s = armloop_shared::JointState {
        q: q0,
        qd: SVector::from_fn(|i, _| 0.3 * (i as f64 + 1.0).sin()),
    };
    let tau = SVector::zeros();
    let e0 = arm.energy(&s.q, &s.qd);
    let mut worst: f64 = 0.0;
    for _ in 0..(10.0 / h).round() as usize {
        s = armloop_shared::rk4_step(arm, &s, &tau, h).expect("finite");
        worst = worst.max((arm.energy(&s.q, &s.qd) - e0).abs());
    }
    worst / e0.abs().max(1.0)
}

#[test]
fn two_link_closed_form() {
    conformance::<_, 2, 2>("TwoLink", &TwoLink::paper());
}

#[test]
fn two_link_chain_from_urdf() {
    conformance::<_, 2, 2>("two_link.urdf", &two_link_chain());
}

#[test]
fn ur5_position_and_pose() {
    conformance::<_, 6, 3>("UR5 position", &ur5());
    conformance::<_, 6, 6>("UR5 pose", &ur5());
}

#[test]
fn panda_position_and_pose() {
    conformance::<_, 7, 3>("Panda position", &panda());
    conformance::<_, 7, 6>("Panda pose", &panda());
}

/// A 3-joint arm with a prismatic joint in the middle (R-P-R), inertias off-diagonal and
/// centres of mass off the axes: the branches no shipped robot takes.
fn rpr() -> armloop_shared::Chain<f64, 3> {
    use armloop_shared::{FrameSpec, JointKind, JointSpec, Limits};
    let body = |mass: f64, com: [f64; 3]| JointSpec {
        kind: JointKind::Revolute,
        axis: [0.0, 0.0, 1.0],
        origin: FrameSpec::identity(),
        mass,
        com,
        inertia: [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025],
        damping: 0.0,
        limits: Limits::none(),
    };
    let mut j1 = body(3.0, [0.1, 0.02, 0.05]);
    j1.origin = FrameSpec::translation([0.0, 0.0, 0.3]);
    let mut j2 = body(2.0, [0.0, 0.05, 0.2]);
    j2.kind = JointKind::Prismatic;
    let (s, c) = 0.4f64.sin_cos();
    j2.axis = [0.0, s, c];
    j2.origin = FrameSpec {
        rot: [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        pos: [0.3, 0.0, 0.1],
    };
    let mut j3 = body(1.0, [0.05, 0.0, 0.1]);
    j3.axis = [1.0, 0.0, 0.0];
    j3.origin = FrameSpec::translation([0.0, 0.0, 0.4]);
    armloop_shared::Chain::new(
        &[j1, j2, j3],
        &FrameSpec::translation([0.0, 0.1, 0.2]),
        URDF_GRAVITY,
    )
    .unwrap()
}

#[test]
fn a_prismatic_joint_and_skewed_bodies() {
    conformance::<_, 3, 3>("R-P-R", &rpr());
    conformance::<_, 3, 2>("R-P-R planar", &rpr());
}

#[test]
fn the_f32_chain_agrees_with_f64() {
    let (c64, c32) = (panda(), panda().cast::<f32>());
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut worst = [0.0f64; 3];
    for _ in 0..100 {
        let (q, qd) = random_state::<7>(&mut rng);
        let a: armloop_shared::ArmTerms<f64, 7, 6> = c64.terms(&q, &qd);
        let b: armloop_shared::ArmTerms<f32, 7, 6> = c32.terms(&q.cast::<f32>(), &qd.cast::<f32>());
        let rel = |x: &[f64], y: &[f32]| {
            let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            x.iter()
                .zip(y)
                .fold(0.0f64, |m, (u, v)| m.max((u - f64::from(*v)).abs() / scale))
        };
        worst[0] = worst[0].max(rel(a.jacobian.as_slice(), b.jacobian.as_slice()));
        worst[1] = worst[1].max(rel(a.mass.as_slice(), b.mass.as_slice()));
        worst[2] = worst[2].max(rel(a.bias.as_slice(), b.bias.as_slice()));
    }
    println!(
        "Panda f32 vs f64, worst relative difference: J {:.1e}, M {:.1e}, h {:.1e}",
        worst[0], worst[1], worst[2]
    );
    assert!(worst.iter().all(|w| *w < 1e-5), "{worst:?}");
}

#[test]
fn energy_is_conserved_without_torque() {
    // At 1 ms, one RK4 step per control period, and at the plant's default substep (0.5 ms:
    // 8.9e-8 on the Panda, whose free swing is chaotic, so the worst drift moves by a few
    // times with the last bits of the arithmetic; the bound leaves room for that).
    let plant = 1e-3 / f64::from(armloop_plant::PlantConfig::default().substeps);
    for (h, bound) in [(1e-3, 1e-5), (plant, 5e-7)] {
        let drift2 = energy_drift(&two_link_chain(), SVector::<f64, 2>::new(0.3, 1.2), h);
        let drift6 = energy_drift(&ur5(), SVector::<f64, 6>::from_fn(|i, _| 0.2 * i as f64), h);
        let drift7 = energy_drift(
            &panda(),
            SVector::<f64, 7>::from_fn(|i, _| 0.1 * i as f64 - 0.3),
            h,
        );
        println!(
            "relative energy drift over 10 s (RK4, {} ms): 2-link {drift2:.1e}, UR5 {drift6:.1e}, Panda {drift7:.1e}",
            h * 1e3
        );
        for (name, d) in [("2-link", drift2), ("UR5", drift6), ("Panda", drift7)] {
            assert!(d < bound, "{name}: energy drift {d:e} at h = {h}");
        }
    }
}

#[test]
fn damping_dissipates() {
    let arm = panda_with(true);
    assert!(
        arm.links().iter().all(|l| l.damping == 0.003),
        "damping read from <dynamics>"
    );
    let drift = energy_drift(
        &arm,
        SVector::<f64, 7>::from_fn(|i, _| 0.1 * i as f64 - 0.3),
        1e-3,
    );
    assert!(drift > 1e-4, "a damped arm loses energy: {drift:e}");
}

#[test]
fn chain_of_the_two_link_urdf_equals_two_link() {
    let chain = two_link_chain();
    let closed = TwoLink::<f64>::paper();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    for _ in 0..200 {
        let (q, qd) = random_state::<2>(&mut rng);
        let a: armloop_shared::ArmTerms<f64, 2, 2> = chain.terms(&q, &qd);
        let b = closed.terms(&q, &qd);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + y.abs());
        for (u, v) in [
            (a.x.as_slice(), b.x.as_slice()),
            (a.jacobian.as_slice(), b.jacobian.as_slice()),
            (a.jdot_qdot.as_slice(), b.jdot_qdot.as_slice()),
            (a.mass.as_slice(), b.mass.as_slice()),
            (a.bias.as_slice(), b.bias.as_slice()),
        ] {
            for (x, y) in u.iter().zip(v) {
                assert!(close(*x, *y), "chain {x} vs TwoLink {y} at q = {q:?}");
            }
        }
        let g1 = chain.gravity(&q);
        let g2 = closed.gravity(&q);
        assert!((g1 - g2).amax() <= 1e-12 * (1.0 + g2.amax()));
    }
}

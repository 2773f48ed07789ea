//! The 2-link model against finite differences and the structure of Lagrangian dynamics.
use armloop_shared::{Dynamics, Elbow, Kinematics, SMatrix, SVector, SerialArm, TwoLink};

type V2 = SVector<f64, 2>;

fn arm() -> TwoLink<f64> {
    TwoLink::paper()
}

/// A grid over the joint space that avoids nothing: singular configurations included.
fn grid() -> impl Iterator<Item = V2> {
    (0..13).flat_map(|i| {
        (0..13).map(move |j| {
            V2::new(
                -3.0 + 6.0 * f64::from(i) / 12.0,
                -3.1 + 6.2 * f64::from(j) / 12.0,
            )
        })
    })
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let a = arm();
    let h = 1e-6;
    for q in grid() {
        let j = a.jacobian(&q);
        for c in 0..2 {
            let mut dq = V2::zeros();
            dq[c] = h;
            let fd =
                (a.forward_kinematics(&(q + dq)) - a.forward_kinematics(&(q - dq))) / (2.0 * h);
            let err = (j.column(c) - fd).amax();
            assert!(err < 1e-7, "J column {c} at q = {q:?} off by {err}");
        }
    }
}

#[test]
fn jdot_qdot_matches_finite_differences() {
    let a = arm();
    let h = 1e-6;
    let qd = V2::new(0.7, -1.3);
    for q in grid() {
        // d/dt (J(q(t)) q̇) at constant q̇ = J̇ q̇.
        let fd = (a.jacobian(&(q + qd * h)) * qd - a.jacobian(&(q - qd * h)) * qd) / (2.0 * h);
        let err = (a.jacobian_dot_qdot(&q, &qd) - fd).amax();
        assert!(err < 1e-6, "J̇q̇ at q = {q:?} off by {err}");
    }
}

#[test]
fn terms_agree_with_the_individual_methods() {
    let a = arm();
    let qd = V2::new(0.4, 2.0);
    for q in grid() {
        let t = a.terms(&q, &qd);
        assert_eq!(t.x, a.forward_kinematics(&q));
        assert!((t.jacobian - a.jacobian(&q)).amax() < 1e-12);
        assert!((t.mass - a.mass_matrix(&q)).amax() < 1e-12);
        assert!((t.bias - a.bias(&q, &qd)).amax() < 1e-12);
        assert!((t.jdot_qdot - a.jacobian_dot_qdot(&q, &qd)).amax() < 1e-12);
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let a = arm();
    for q in grid() {
        let m = a.mass_matrix(&q);
        assert_eq!(m[(0, 1)], m[(1, 0)]);
        let eig = m.symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "M not positive definite at {q:?}: {eig:?}");
    }
}

#[test]
fn v_is_c_qdot_and_mdot_minus_2c_is_skew() {
    let a = arm();
    let h = 1e-6;
    for q in grid() {
        for qd in [V2::new(1.0, -0.5), V2::new(-2.0, 3.0)] {
            let c = a.coriolis_matrix(&q, &qd);
            let v = a.bias(&q, &qd) - a.gravity(&q);
            assert!((c * qd - v).amax() < 1e-9, "V != C q̇ at {q:?}");
            let mdot: SMatrix<f64, 2, 2> =
                (a.mass_matrix(&(q + qd * h)) - a.mass_matrix(&(q - qd * h))) / (2.0 * h);
            let n = mdot - c * 2.0;
            let asym = (n + n.transpose()).amax();
            assert!(asym < 1e-6, "Ṁ − 2C not skew at {q:?}, {qd:?}: {asym}");
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let a = arm();
    let h = 1e-6;
    for q in grid() {
        let g = a.gravity(&q);
        for c in 0..2 {
            let mut dq = V2::zeros();
            dq[c] = h;
            let fd = (a.potential_energy(&(q + dq)) - a.potential_energy(&(q - dq))) / (2.0 * h);
            assert!((g[c] - fd).abs() < 1e-6, "G[{c}] at {q:?}");
        }
    }
}

#[test]
fn inverse_kinematics_round_trips_with_both_elbows() {
    let a = arm();
    for x in [V2::new(0.5, 5.0), V2::new(-4.2, 1.0), V2::new(3.0, -4.0)] {
        for elbow in [Elbow::Up, Elbow::Down] {
            let q = a.inverse_kinematics(&x, elbow).expect("reachable");
            assert!((a.forward_kinematics(&q) - x).amax() < 1e-12);
            assert_eq!(q[1] > 0.0, elbow == Elbow::Up);
        }
    }
    assert!(a
        .inverse_kinematics(&V2::new(0.0, 6.5), Elbow::Up)
        .is_none());
    assert!(a
        .inverse_kinematics(&V2::new(0.0, 3.5), Elbow::Up)
        .is_none());
}

#[test]
fn workspace_clearance_is_signed_distance_to_the_annulus() {
    let a = arm();
    assert!((a.workspace_clearance(&V2::new(0.0, 5.0)) - 1.0).abs() < 1e-12);
    assert!((a.workspace_clearance(&V2::new(4.5, 0.0)) - 0.5).abs() < 1e-12);
    assert!((a.workspace_clearance(&V2::new(0.0, 6.5)) + 0.5).abs() < 1e-12);
    assert!((a.workspace_clearance(&V2::new(3.0, 0.0)) + 1.0).abs() < 1e-12);
}

#[test]
fn f32_model_agrees_with_f64() {
    let a = arm();
    let b = a.cast::<f32>();
    let qd = V2::new(0.5, -0.8);
    for q in grid() {
        let t = a.terms(&q, &qd);
        let u = b.terms(&q.cast::<f32>(), &qd.cast::<f32>());
        let rel = |x: f64, y: f32| (x - f64::from(y)).abs() / (1.0 + x.abs());
        for (x, y) in t.mass.iter().zip(u.mass.iter()) {
            assert!(rel(*x, *y) < 1e-5);
        }
        for (x, y) in t.bias.iter().zip(u.bias.iter()) {
            assert!(rel(*x, *y) < 1e-5);
        }
    }
}

#[test]
fn a_chain_data_filled_once_holds_what_each_algorithm_would_compute() {
    // Pinocchio's Model/Data split: `update` fills the placements once; the tip, the joint
    // frames and J made from them are those of the standalone calls, to the bit.
    use armloop_shared::{Chain, ChainData, FrameSpec, JointSpec};
    let z = [0.0, 0.0, 1.0];
    let y = [0.0, 1.0, 0.0];
    let joints = [
        JointSpec::revolute(z, FrameSpec::identity(), 2.0, [0.3, 0.0, 0.0]),
        JointSpec::revolute(
            y,
            FrameSpec::translation([0.4, 0.0, 0.1]),
            1.5,
            [0.2, 0.1, 0.0],
        ),
        JointSpec::revolute(
            z,
            FrameSpec::translation([0.3, 0.05, 0.0]),
            1.0,
            [0.1, 0.0, 0.05],
        ),
    ];
    let chain = Chain::<f64, 3>::new(
        &joints,
        &FrameSpec::translation([0.1, 0.0, 0.0]),
        [0.0, 0.0, -9.81],
    )
    .unwrap();
    let q = SVector::<f64, 3>::new(0.3, -0.7, 1.1);
    let mut data = ChainData::default();
    chain.update(&mut data, &q);
    assert_eq!(data.local, chain.local_placements(&q));
    assert_eq!(data.world, chain.world_placements(&data.local));
    assert_eq!(data.tip, chain.forward_kinematics_frame(&q));
    assert_eq!(
        chain.jacobian_from(&data.world, &data.tip.pos),
        chain.jacobian6(&q)
    );
    assert_eq!(chain.data_at(&q), data);
    // A new q refills every placement.
    let q2 = q * 0.5;
    chain.update(&mut data, &q2);
    assert_eq!(data.tip, chain.forward_kinematics_frame(&q2));
    assert_ne!(data.tip, chain.forward_kinematics_frame(&q));
}

//! The stack Cholesky solve against nalgebra's on the mass matrices it serves, and its refusal
//! of what is not positive definite.
use armloop_shared::{cholesky_solve, Chain, Dynamics, FrameSpec, JointSpec, SMatrix, SVector};

fn chain3() -> Chain<f64, 3> {
    let j = |axis| JointSpec {
        inertia: [0.02, 0.001, 0.0, 0.03, 0.002, 0.01],
        ..JointSpec::revolute(
            axis,
            FrameSpec::translation([0.0, 0.0, 0.3]),
            1.5,
            [0.05, 0.0, 0.1],
        )
    };
    Chain::new(
        &[j([0.0, 0.0, 1.0]), j([0.0, 1.0, 0.0]), j([1.0, 0.0, 0.0])],
        &FrameSpec::translation([0.0, 0.0, 0.1]),
        [0.0, 0.0, -9.81],
    )
    .unwrap()
}

#[test]
fn the_solve_matches_nalgebras_cholesky_on_mass_matrices() {
    let arm = chain3();
    let mut worst = 0.0f64;
    for k in 0..50 {
        let q = SVector::<f64, 3>::from_fn(|i, _| (0.37 * (k * 3 + i) as f64).sin() * 2.0);
        let b = SVector::<f64, 3>::from_fn(|i, _| (1.3 * (k + i) as f64).cos() * 5.0);
        let m = arm.mass_matrix(&q);
        let ours = cholesky_solve(&m, &b).expect("M is positive definite");
        let theirs = m.cholesky().unwrap().solve(&b);
        worst = worst.max((ours - theirs).amax() / theirs.amax());
        assert!((m * ours - b).amax() < 1e-12 * b.amax());
    }
    assert!(worst < 1e-13, "relative difference {worst:e}");
}

#[test]
fn the_solve_reads_only_the_lower_triangle() {
    let arm = chain3();
    let q = SVector::<f64, 3>::new(0.3, -0.7, 1.1);
    let b = SVector::<f64, 3>::new(1.0, 2.0, 3.0);
    let m = arm.mass_matrix(&q);
    let mut lower = m;
    lower[(0, 1)] = f64::NAN;
    lower[(0, 2)] = 1e9;
    lower[(1, 2)] = -4.0;
    assert_eq!(cholesky_solve(&m, &b), cholesky_solve(&lower, &b));
}

#[test]
fn a_matrix_that_is_not_positive_definite_gives_none() {
    let b = SVector::<f64, 2>::new(1.0, 1.0);
    let indefinite = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
    assert_eq!(cholesky_solve(&indefinite, &b), None);
    assert_eq!(cholesky_solve(&SMatrix::<f64, 2, 2>::zeros(), &b), None);
    let nan = SMatrix::<f64, 2, 2>::new(f64::NAN, 0.0, 0.0, 1.0);
    assert_eq!(cholesky_solve(&nan, &b), None);
    let spd = SMatrix::<f64, 2, 2>::new(4.0, 1.0, 1.0, 3.0);
    let x = cholesky_solve(&spd, &b).unwrap();
    assert!((spd * x - b).amax() < 1e-15);
}

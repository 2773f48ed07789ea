//! The pose task's rotation maps and error.
use armloop_shared::spatial::Vec3;
use armloop_shared::task::{rotation_exp, rotation_log};
use armloop_shared::{task_error, SVector};

fn rotvecs() -> Vec<Vec3<f64>> {
    let mut v = Vec::new();
    for k in 0..200 {
        let axis = Vec3::new(
            (k as f64 * 0.7).sin(),
            (k as f64 * 1.3).cos(),
            (k as f64 * 0.3).sin() + 0.1,
        )
        .normalize();
        let angle = match k % 5 {
            0 => 1e-9,
            1 => std::f64::consts::PI - 1e-9,
            2 => std::f64::consts::PI * (k as f64 / 200.0),
            3 => 1e-4,
            _ => 3.0,
        };
        v.push(axis * angle);
    }
    v
}

#[test]
fn exp_agrees_with_rodrigues_about_the_axis() {
    for r in rotvecs() {
        let angle = r.norm();
        let axis = r / angle;
        let (s, c) = angle.sin_cos();
        let rod = armloop_shared::spatial::axis_rotation(&axis, s, c);
        assert!((rotation_exp(&r) - rod).amax() < 1e-12, "{r:?}");
    }
}

#[test]
fn log_inverts_exp_near_zero_and_near_pi() {
    for r in rotvecs() {
        let m = rotation_exp(&r);
        assert!((m.transpose() * m - nalgebra::Matrix3::identity()).amax() < 1e-14);
        let back = rotation_log(&m);
        // Near π the rotation vector may come back with the other sign: same rotation.
        let same = (back - r).amax() < 1e-8 || (rotation_exp(&back) - m).amax() < 1e-12;
        assert!(same, "{r:?} -> {back:?}");
        assert!((rotation_exp(&back) - m).amax() < 1e-12);
    }
}

#[test]
fn the_pose_error_is_continuous_where_the_rotation_vector_wraps() {
    // The same orientation written as θ n and as −(2π − θ) n: no error between them.
    let n = Vec3::new(1.0, 0.0, 0.0);
    let theta = std::f64::consts::PI - 1e-6;
    let a = n * theta;
    let b = -n * (2.0 * std::f64::consts::PI - theta);
    let pose = |p: f64, r: Vec3<f64>| SVector::<f64, 6>::new(p, 0.2, 0.3, r[0], r[1], r[2]);
    let e = task_error(&pose(0.5, a), &pose(0.5, b));
    assert!(e.amax() < 1e-9, "{e:?}");
    // A small rotation about z gives the small error about z, and the position part is Xd − X.
    let rz = rotation_log(&(rotation_exp(&Vec3::new(0.0, 0.0, 0.01)) * rotation_exp(&a)));
    let e = task_error(&pose(0.6, rz), &pose(0.5, a));
    assert!(
        (e[0] - 0.1).abs() < 1e-12 && (e[5] - 0.01).abs() < 1e-9 && e[3].abs() < 1e-9,
        "{e:?}"
    );
    // Vector tasks: plain difference.
    let e2 = task_error(
        &SVector::<f64, 3>::new(1.0, 2.0, 3.0),
        &SVector::<f64, 3>::new(0.5, 2.0, 4.0),
    );
    assert_eq!(e2, SVector::<f64, 3>::new(0.5, 0.0, -1.0));
}

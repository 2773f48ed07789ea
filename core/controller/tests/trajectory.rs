//! The references' analytic rates against finite differences of their positions, for vector
//! tasks and for a pose (the slerped orientation: ω = ṡ φ, α = s̈ φ).
use armloop_controller::Trajectory;
use armloop_shared::spatial::Vec3;
use armloop_shared::{task_error, SVector};

/// Checks Ẋd and Ẍd of `t` against central differences of Xd (through the task error, so a
/// pose's orientation differences are rotation vectors) at interior times.
fn rates_match<const D: usize>(name: &str, t: &Trajectory<f64, D>, until: f64) {
    let h = 1e-5;
    for k in 1..40 {
        let time = until * k as f64 / 40.0;
        let (a, b, r) = (t.sample(time - h), t.sample(time + h), t.sample(time));
        let v = task_error(&b.x, &a.x) / (2.0 * h);
        let acc = (b.xd - a.xd) / (2.0 * h);
        assert!(
            (v - r.xd).amax() < 1e-6 * (1.0 + r.xd.amax()),
            "{name} at {time}: Ẋd {:?} vs {:?}",
            r.xd,
            v
        );
        assert!(
            (acc - r.xdd).amax() < 1e-4 * (1.0 + r.xdd.amax()),
            "{name} at {time}: Ẍd {:?} vs {:?}",
            r.xdd,
            acc
        );
    }
}

#[test]
fn every_trajectory_has_its_analytic_rates() {
    let p = |x: f64, y: f64, z: f64| SVector::<f64, 3>::new(x, y, z);
    let circle = Trajectory::Circle {
        center: p(0.4, 0.0, 0.4),
        u: p(0.0, 1.0, 0.0),
        v: p(0.0, 0.0, 1.0),
        radius: 0.1,
        omega: 2.0,
        phase: 0.3,
    };
    rates_match("circle", &circle, 3.0);
    rates_match(
        "quintic",
        &Trajectory::Quintic {
            from: p(0.3, 0.0, 0.5),
            to: p(0.6, 0.2, 0.3),
            duration: 2.0,
        },
        2.0,
    );
    rates_match(
        "line",
        &Trajectory::Line {
            from: p(0.3, 0.0, 0.5),
            to: p(0.6, 0.2, 0.3),
            duration: 2.0,
        },
        2.0,
    );
    // A pose: the orientation turns from Rx(π) by 0.8 rad about a tilted axis.
    let r0 = Vec3::new(std::f64::consts::PI, 0.0, 0.0);
    let turn = armloop_shared::task::rotation_exp(&(Vec3::new(0.2, 0.5, 0.8).normalize() * 0.8));
    let r1 = armloop_shared::task::rotation_log(&(turn * armloop_shared::task::rotation_exp(&r0)));
    let pose = |pos: SVector<f64, 3>, r: Vec3<f64>| {
        SVector::<f64, 6>::new(pos[0], pos[1], pos[2], r[0], r[1], r[2])
    };
    let q = Trajectory::Quintic {
        from: pose(p(0.3, 0.0, 0.5), r0),
        to: pose(p(0.5, 0.1, 0.4), r1),
        duration: 2.0,
    };
    rates_match("pose quintic", &q, 2.0);
    rates_match(
        "pose line",
        &Trajectory::Line {
            from: pose(p(0.3, 0.0, 0.5), r0),
            to: pose(p(0.5, 0.1, 0.4), r1),
            duration: 2.0,
        },
        2.0,
    );
    // It ends where it should.
    let end = q.sample(2.0).x;
    assert!(task_error(&pose(p(0.5, 0.1, 0.4), r1), &end).amax() < 1e-12);
    let mid = q.sample(1.0);
    // Halfway in time is halfway along the geodesic: the angle from the start is 0.4 rad.
    let e = task_error(&mid.x, &q.sample(0.0).x);
    assert!((Vec3::new(e[3], e[4], e[5]).norm() - 0.4).abs() < 1e-12);
}

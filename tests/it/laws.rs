//! Closed-loop behaviour of the laws on the simulated arm.
use armloop_log::summarize;
use armloop_plant::Status;
use armloop_scenario::Scenario;
use armloop_sim::simulate;

/// A scenario from its law-specific lines plus a common reference and start.
fn scenario(controller: &str, error: &str, trajectory: &str, duration: f64) -> Scenario {
    let text = format!(
        "name = \"t\"\nduration = {duration}\n[jacobian_error]\n{error}\n[controller]\n{controller}\n\
         [trajectory]\n{trajectory}\n[start]\noffset = [0.3, -0.3]\n"
    );
    Scenario::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

const CIRCLE: &str =
    "kind = \"circle\"\ncenter = [0.0, 5.0]\nradius = 0.5\nperiod = 6.283185307179586";
const HOLD: &str = "kind = \"hold\"\npoint = [0.5, 5.0]";

fn errors(sc: &Scenario) -> (Vec<f64>, Vec<[f64; 2]>, Status) {
    let run = simulate(sc).expect("runs");
    let t = run.rows.iter().map(|r| r.t).collect();
    let e = run.rows.iter().map(|r| [r.e[0], r.e[1]]).collect();
    (t, e, run.status)
}

/// RMS of |e| for t ≥ t0.
fn tail_rms(t: &[f64], e: &[[f64; 2]], t0: f64) -> f64 {
    let v: Vec<f64> = t
        .iter()
        .zip(e)
        .filter(|(ti, _)| **ti >= t0)
        .map(|(_, e)| e[0] * e[0] + e[1] * e[1])
        .collect();
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn exact_law_gives_the_linear_error_dynamics() {
    // ë + Kv ė + Kp e = 0 from e(0) = e0, ė(0) = 0 (hold reference, arm at rest).
    let (kp, kv) = (100.0f64, 7.0f64);
    let sc = scenario(
        &format!("law = \"exact\"\nkp = [{kp}, {kp}]\nkv = [{kv}, {kv}]"),
        "kind = \"scalar\"\nk = 0.6",
        HOLD,
        2.0,
    );
    let (t, e, status) = errors(&sc);
    assert_eq!(status, Status::Ok);
    let (wn, zeta) = (kp.sqrt(), kv / (2.0 * kp.sqrt()));
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let e0 = e[0];
    let mut worst = 0.0f64;
    for (ti, ei) in t.iter().zip(&e) {
        let s = (-zeta * wn * ti).exp() * ((wd * ti).cos() + zeta * wn / wd * (wd * ti).sin());
        for a in 0..2 {
            worst = worst.max((ei[a] - e0[a] * s).abs());
        }
    }
    // The command is held over each 1 ms period, so the sampled loop lags the continuous one
    // by about half a period: the gap is a fraction of a percent of |e0| = 0.3 m.
    assert!(
        worst < 3e-3,
        "max deviation from the analytic solution {worst} m"
    );
}

#[test]
fn literal_paper_law_is_stable_at_k_0_4_and_the_reflex_stops_it_at_k_0_6() {
    let ctl = "law = \"paper\"\nliteral = true\nkp = [100.0, 100.0]\nkv = [20.0, 20.0]";
    let stable = scenario(ctl, "kind = \"scalar\"\nk = 0.4", CIRCLE, 3.0);
    let (t, e, status) = errors(&stable);
    assert_eq!(status, Status::Ok);
    assert!(tail_rms(&t, &e, 2.0) < 1e-3);

    let unstable = scenario(ctl, "kind = \"scalar\"\nk = 0.6", CIRCLE, 3.0);
    let run = simulate(&unstable).unwrap();
    // g = 1/(1 − 0.6) = 2.5: the acceleration error would grow by 1.5× per sample; the
    // divergence reflex sees the Nyquist-rate growth and the safety layer stops the arm.
    assert_eq!(
        run.status,
        Status::Ok,
        "the run diverged instead of stopping"
    );
    let s = summarize("unstable", &run);
    let stop = s.safe_stop.expect("a safe stop");
    assert!(
        !s.ok && s.status.starts_with("safe stop at t = "),
        "{}",
        s.status
    );
    assert_eq!(stop.cause, Some("divergence reflex"));
    assert!(stop.t < 0.05, "the reflex tripped only at {} s", stop.t);
    // How far the arm went: the tip of this 6 m arm coasts about 0.5 m after the trip (README).
    assert!(stop.moved_m < 1.0 && stop.moved_joint < 0.2, "{stop:?}");
    // After the trip the safe stop holds to the end: the arm comes to rest.
    let last = run.rows.last().unwrap();
    assert!(last.qd.iter().all(|v| v.abs() < 1e-2), "{:?}", last.qd);
    // A stable literal law (k = 0.4) was not touched by the reflex.
    assert!(simulate(&stable)
        .unwrap()
        .rows
        .iter()
        .all(|r| r.flags & (1 << 8) == 0));
    // No record after the blow-up holds a non-finite number.
    assert!(run.rows.iter().all(|r| {
        [&r.q, &r.qd, &r.qdd, &r.x, &r.xd, &r.xdd, &r.tau]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    }));
}

#[test]
fn relaxed_paper_law_tracks_the_circle_about_as_well_as_exact() {
    let gains = "kp = [100.0, 100.0]\nkv = [20.0, 20.0]";
    let exact = scenario(
        &format!("law = \"exact\"\n{gains}"),
        "kind = \"none\"",
        CIRCLE,
        4.0,
    );
    let (t, e, _) = errors(&exact);
    let exact_rms = tail_rms(&t, &e, 1.0);
    let exact_settle = summarize("e", &simulate(&exact).unwrap())
        .norm
        .settling_time
        .unwrap();
    for k in [0.6, 0.8] {
        let sc = scenario(
            &format!("law = \"paper\"\nk_max = 0.9\n{gains}"),
            &format!("kind = \"scalar\"\nk = {k}"),
            CIRCLE,
            4.0,
        );
        let run = simulate(&sc).unwrap();
        assert_eq!(run.status, Status::Ok);
        let (t, e, _) = errors(&sc);
        let rms = tail_rms(&t, &e, 1.0);
        let settle = summarize("p", &run).norm.settling_time.unwrap();
        println!("k = {k}: paper RMS(t ≥ 1 s) {rms:.2e} m, settles {settle:.3} s; exact {exact_rms:.2e} m, {exact_settle:.3} s");
        assert!(rms < 2e-4, "k = {k}: tracking RMS {rms} m");
        assert!(
            (settle - exact_settle).abs() < 0.05,
            "k = {k}: settles at {settle} s vs exact {exact_settle} s"
        );
    }
}

#[test]
fn parametric_error_leaves_naive_with_a_steady_error_that_paper_removes() {
    // The plant's l2 is 5 m, the controller believes 4.5 m (a tool it does not know about):
    // Ĵ is about 10 % short, so k_max = 0.5 (λ = 0.5) bounds it with room to spare. Moderate
    // gains and a 2 rad/s circle, so that the error is the Jacobian's, not drowned by the gains.
    let error = "kind = \"parametric\"\nl2 = 4.5";
    let gains = "kp = [25.0, 25.0]\nkv = [10.0, 10.0]\nk_max = 0.5";
    let fast = "kind = \"circle\"\ncenter = [0.0, 5.0]\nradius = 0.5\nperiod = 3.14159";
    let rms = |law: &str| {
        let sc = scenario(&format!("law = \"{law}\"\n{gains}"), error, fast, 5.0);
        let (t, e, status) = errors(&sc);
        assert_eq!(status, Status::Ok, "{law}");
        tail_rms(&t, &e, 2.0)
    };
    let (rn, rp, re) = (rms("naive"), rms("paper"), rms("exact"));
    println!(
        "parametric l2 4.5 vs 5 m: RMS |e| for t >= 2 s: naive {rn:.3e} m, paper {rp:.3e} m, exact {re:.3e} m"
    );
    assert!(rn > 2e-3, "naive error {rn} m is not a steady error");
    assert!(
        rp < rn / 10.0,
        "paper {rp} m does not remove naive's {rn} m"
    );
    assert!(rp < 5.0 * re, "paper {rp} m is far from exact's {re} m");
}

#[test]
fn f32_controller_agrees_with_f64() {
    let base = "law = \"paper\"\nkp = [100.0, 100.0]\nkv = [20.0, 20.0]";
    let s64 = scenario(base, "kind = \"scalar\"\nk = 0.6", CIRCLE, 3.0);
    let s32 = scenario(
        &format!("{base}\nprecision = \"f32\""),
        "kind = \"scalar\"\nk = 0.6",
        CIRCLE,
        3.0,
    );
    let (a, b) = (simulate(&s64).unwrap(), simulate(&s32).unwrap());
    assert_eq!(a.rows.len(), b.rows.len());
    let mut worst_x = 0.0f64;
    let mut worst_tau = 0.0f64;
    let amax = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (r, s) in a.rows.iter().zip(&b.rows) {
        let dx: Vec<f64> = r.x.iter().zip(&s.x).map(|(a, b)| a - b).collect();
        let dt: Vec<f64> = r.tau.iter().zip(&s.tau).map(|(a, b)| a - b).collect();
        worst_x = worst_x.max(amax(&dx));
        worst_tau = worst_tau.max(amax(&dt) / (1.0 + amax(&r.tau)));
    }
    println!("f32 vs f64: max |ΔX| {worst_x:.2e} m, max relative Δτ {worst_tau:.2e}");
    // f32 has a 6e-8 relative epsilon; through the closed loop over 3 s the positions stay
    // within 0.1 mm and the torques within 0.1 %.
    assert!(worst_x < 1e-4, "positions differ by {worst_x} m");
    assert!(worst_tau < 1e-3, "torques differ by {worst_tau} (relative)");
    assert!(worst_x > 0.0, "the f32 run was not an f32 run");
}

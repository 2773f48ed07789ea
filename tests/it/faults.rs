//! Faults and bad input around the controller step, each written as the reproducer of a
//! finding of issue 8: the re-arm after an outage, bad commands, validation that cannot be
//! skipped, and checks that cost the same for any run length.
use armloop_controller::Flags;
use armloop_log::{summarize, Log};
use armloop_plant::Status;
use armloop_scenario::Scenario;
use armloop_sim::simulate;
use std::path::Path;

fn default_with(extra: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path).unwrap() + "\n" + extra;
    Scenario::parse(&text).unwrap()
}

fn has(r: &armloop_log::Row, f: Flags) -> bool {
    Flags(r.flags).contains(f)
}

fn max_step(log: &Log, from: usize, to: usize) -> f64 {
    (from.max(1)..to)
        .map(|i| {
            log.rows[i]
                .tau
                .iter()
                .zip(&log.rows[i - 1].tau)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_rearm_after_an_outage_is_bumpless() {
    // Issue 8: after a 1.5 s outage on the default circle the first command after the re-arm
    // was applied at once against a reference that had moved on: e ≈ 0.7 m, Kp·e ≈ 70 m/s².
    let sc = default_with("[faults]\noutage = [1.0, 1.5]");
    let log = simulate(&sc).unwrap();
    let s = summarize("outage", &log);
    assert!(s.ok, "{}", s.status);
    let safety = s.safety.unwrap();
    assert_eq!(safety.counts.safe_stops, 1);
    assert_eq!(safety.counts.rearms, 1);
    assert_eq!(safety.counts.longest_miss_run, 1500);
    let rearm = log
        .rows
        .iter()
        .position(|r| has(r, Flags::REARMED))
        .expect("a re-arm");
    // It re-armed 100 accepted commands after the link came back.
    assert!(
        (log.rows[rearm].t - 2.6).abs() < 2e-3,
        "{}",
        log.rows[rearm].t
    );
    // While stopped, the controller held its reference at the measured pose (e = 0).
    let paused: Vec<_> = log.rows.iter().filter(|r| has(r, Flags::PAUSED)).collect();
    assert_eq!(paused.len(), 100);
    assert!(paused.iter().all(|r| r.position_error() < 1e-12));
    // No torque step at the re-arm: the largest change per tick in the 500 ms after it is
    // a small fraction of the rate limit (100 N·m a tick), which never had to act.
    let step = max_step(&log, rearm, rearm + 500);
    assert!(step < 5.0, "torque step {step} N·m after the re-arm");
    assert!(log.rows[rearm..]
        .iter()
        .all(|r| !has(r, Flags::RATE_LIMITED)));
    // And the error stays small while the reference blends back onto the circle.
    let worst = log.rows[rearm..]
        .iter()
        .map(|r| r.position_error())
        .fold(0.0, f64::max);
    assert!(worst < 5e-3, "error after the re-arm {worst} m");
    // The safe stop brings the arm to rest: 0.035 rad at the joints (0.25 m at the tip of
    // this 6 m arm, moving at 0.5 m/s when the link went down).
    let stop = s.safe_stop.unwrap();
    assert!(stop.moved_joint < 0.05 && stop.moved_m < 0.3, "{stop:?}");
    assert_eq!(stop.cause, None, "a stop for misses re-arms by itself");
}

#[test]
fn nan_and_huge_commands_are_rejected_counted_and_never_applied() {
    for (fault, field) in [("nan_commands", "nan"), ("huge_commands", "huge")] {
        let sc = default_with(&format!("[faults]\n{fault} = [1.0, 0.5]"));
        let log = simulate(&sc).unwrap();
        let s = summarize(field, &log);
        assert_eq!(log.status, Status::Ok, "{field}");
        let c = s.safety.unwrap().counts;
        assert_eq!(c.rejected, 500, "{field}");
        assert_eq!(
            c.safe_stops, 1,
            "{field}: 20 rejections in a row stop the arm"
        );
        assert_eq!(c.rearms, 1, "{field}");
        assert!(log.rows.iter().all(|r| r
            .tau
            .iter()
            .zip([1000.0, 1000.0])
            .all(|(t, l)| t.is_finite() && t.abs() <= l)));
        assert!(s.ok, "{field}: {}", s.status);
        assert!(s.norm.rms_last_second < 1e-3, "{field}: tracks again");
    }
}

#[test]
fn the_controller_is_validated_in_the_precision_it_runs_in() {
    // Issue 8: with f32, k = 0.99999999 rounds to 1, Ĵ = 0, and the arm fell 11 m in a run
    // reported "ok".
    let text = |precision: &str| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
        std::fs::read_to_string(path)
            .unwrap()
            .replace("k = 0.6", "k = 0.99999999")
            .replace(
                "law = \"paper\"",
                &format!("law = \"paper\"\nprecision = \"{precision}\""),
            )
            // The smallest λ a scenario may give (issue 18: λ = 1e-300 let the arm fall).
            .replace("k_max = 0.9", "relaxation = 0.001")
    };
    let e = Scenario::parse(&text("f32")).unwrap_err().to_string();
    assert!(
        e.contains("field `jacobian_error.k`") && e.contains("F32"),
        "{e}"
    );
    assert!(Scenario::parse(&text("f64")).is_ok());
}

#[test]
fn durations_rates_and_substeps_have_maxima_checked_at_once() {
    for (from, to, field) in [
        ("duration = 5.0", "duration = 1e12", "duration"),
        ("duration = 5.0", "duration = 1e6", "duration"),
        ("duration = 5.0", "duration = 1e-9", "duration"),
        (
            "control_hz = 1000.0",
            "control_hz = 1e9",
            "rates.control_hz",
        ),
        ("substeps = 10", "substeps = 100000", "rates.substeps"),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
        let text = std::fs::read_to_string(path).unwrap().replace(from, to);
        let e = Scenario::parse(&text).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{field}`")), "{to}: {e}");
    }
    // 24 h, the maximum, validates (the workspace check is analytic, not a walk per tick).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace("duration = 5.0", "duration = 86400.0");
    assert!(Scenario::parse(&text).is_ok());
}

#[test]
fn a_reference_that_leaves_the_workspace_between_ticks_is_refused() {
    // At 5 Hz, 20 samples a turn (the fewest the rate check allows), the samples of this
    // circle straddle its top: the highest are 5.9997 m from the base, inside the 6 m edge,
    // but the circle itself reaches 6.01 m between them. The per-tick walk that this check
    // replaced passed it.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace("control_hz = 1000.0", "control_hz = 5.0")
        .replace("substeps = 10", "substeps = 1000")
        .replace("radius = 0.5", "radius = 1.01")
        .replace(
            "period = 6.283185307179586",
            "period = 4.0\nphase = 0.15707963267948966",
        )
        .replace(
            "name = \"default\"",
            "name = \"default\"\nworkspace_margin = 0.0",
        );
    let e = Scenario::parse(&text).unwrap_err().to_string();
    assert!(
        e.contains("field `trajectory`") && e.contains("workspace edge"),
        "{e}"
    );
}

/// Runs the default scenario in f32 with the reference clock starting at `start` ticks.
fn f32_run_from(start: u64) -> f64 {
    use armloop_scenario::build::{self, ArmModel, Arms, Visit};
    struct From(u64);
    impl Visit for From {
        type Out = f64;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> f64 {
            let mut p = armloop_sim::plant(sc, &arms);
            let mut c = armloop_sim::tracking::<f32, A, N, D>(sc, &arms).unwrap();
            c.set_clock(self.0);
            let mut sq = 0.0;
            let mut n = 0;
            for k in 0..sc.ticks() {
                let m = p.measure().unwrap();
                let (_, out) = c.step(&m, false);
                if k >= sc.ticks() - 1000 {
                    let e = armloop_shared::task_error(&out.reference, &m.x);
                    sq += e.norm_squared();
                    n += 1;
                }
                p.advance(&out.tau).unwrap();
            }
            (sq / n as f64).sqrt()
        }
    }
    let mut sc = default_with("");
    sc.controller.precision = armloop_scenario::Precision::F32;
    sc.start.offset = None; // start on the reference: the tracking error alone
    build::dispatch(&sc, From(start)).unwrap()
}

#[test]
#[ignore = "long; run by .ci/run with --ignored"]
fn an_f32_run_tracks_as_well_after_24_hours_as_in_its_first_minute() {
    // CPU-bound for seconds: not beside the loop processes' tests.
    let _g = crate::ipc::SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // Issue 8: with time kept in T, the ulp of t in f32 passes the 1 ms period after about
    // 4.5 h, and the reference stalls or jumps. Time is now integer ticks, reduced in f64.
    let day = 86_400_000; // 24 h at 1 kHz
    let fresh = f32_run_from(0);
    let late = f32_run_from(day);
    println!("f32 tracking RMS, last second: from t = 0 {fresh:.3e} m, from t = 24 h {late:.3e} m");
    assert!(
        late < 2.0 * fresh + 1e-5,
        "after 24 h: {late:e} m vs {fresh:e} m"
    );
    // What the old clock did: t in f32 at 24 h moves in steps of 7.8 ms, so most ticks repeat
    // the last reference and the rest jump.
    let circle = armloop_scenario::build::trajectory::<f32, 2>(&default_with(""));
    let repeats = (0..1000u64)
        .filter(|k| {
            let t0 = (86_400.0 + *k as f64 * 1e-3) as f32;
            let t1 = (86_400.0 + (*k + 1) as f64 * 1e-3) as f32;
            circle.sample(t0).x == circle.sample(t1).x
        })
        .count();
    assert!(repeats > 800, "{repeats}");
    let steady = (0..1000u64)
        .filter(|k| {
            let a = circle.sample(circle.time_at(day + k, 1e-3)).x;
            let b = circle.sample(circle.time_at(day + k + 1, 1e-3)).x;
            ((a - b).norm() - 0.5e-3).abs() < 1e-5 // 0.5 m/s × 1 ms
        })
        .count();
    assert_eq!(steady, 1000);
}

#[test]
#[ignore = "long; run by .ci/run with --ignored"]
fn an_hour_runs_in_the_memory_of_a_minute() {
    // CPU-bound for seconds: not beside the loop processes' tests.
    let _g = crate::ipc::SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // Issue 8: every log row was kept until the end (about 245 B a tick, 0.9 GB an hour) and
    // `duration = 1e6` aborted on a 152 GB allocation. The log now streams to disk and the
    // summary is accumulated: an hour of ticks (time-compressed: as fast as it computes, one
    // RK4 step a tick, one row in 1 000 written) peaks at the resident size of a minute.
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"),
    )
    .unwrap()
    .replace("substeps = 10", "substeps = 1");
    let run = |seconds: f64| {
        let text = base.replace(
            "duration = 5.0",
            &format!("duration = {seconds}\nlog_every = 1000"),
        );
        let sc = dir.path().join(format!("{seconds}.toml"));
        std::fs::write(&sc, text).unwrap();
        let out = dir.path().join(format!("out-{seconds}"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_armloop"))
            .args(["sim", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["status"], "ok");
        assert!((s["duration"].as_f64().unwrap() - (seconds - 1e-3)).abs() < 1e-6);
        let rows = std::fs::read_to_string(out.join("log.csv"))
            .unwrap()
            .lines()
            .count()
            - 1;
        assert_eq!(rows as f64, (seconds * 1000.0 / 1000.0).ceil());
        // The run's own high-water mark (VmHWM since its exec), which it prints.
        let stdout = String::from_utf8_lossy(&o.stdout);
        let kib = stdout
            .lines()
            .find_map(|l| l.trim().strip_prefix("peak resident memory "))
            .expect("the run prints its peak memory");
        kib.trim_end_matches(" KiB").parse::<u64>().unwrap()
    };
    let minute = run(60.0);
    let hour = run(3600.0);
    println!("peak resident size: 60 s run {minute} KiB, 3600 s run {hour} KiB");
    assert!(
        hour <= minute + minute / 2,
        "{hour} KiB after an hour vs {minute} KiB"
    );
}

#[test]
fn the_references_rates_are_checked() {
    // A circle the loop samples 10 times a turn.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace("period = 6.283185307179586", "period = 0.01");
    let e = Scenario::parse(&text).unwrap_err().to_string();
    assert!(
        e.contains("field `trajectory.period`") && e.contains("20 control periods"),
        "{e}"
    );
    // The Panda's quintic in a tenth of its time needs joints faster than their URDF limits.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/panda-singular.toml");
    let fast = std::fs::read_to_string(&path)
        .unwrap()
        .replace("duration = 3.0", "duration = 0.3");
    assert_ne!(fast, std::fs::read_to_string(&path).unwrap());
    let e = armloop_scenario::Scenario::parse_in(&fast, path.parent().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("field `trajectory`") && e.contains("speed limit"),
        "{e}"
    );
}

#[test]
fn the_controller_takes_only_the_runs_states_in_order() {
    // Issue 8: a fake state with the END flag or seq = u64::MAX stopped the controller.
    use armloop_procs::controller::Refused;
    use armloop_shared::msg::PlantState;
    let state = |seq: u64, token: u64, flags: u32| PlantState {
        seq,
        token,
        flags,
        ..PlantState::default()
    };
    let mut r = Refused::default();
    let token = 0xfeed;
    assert!(r.accept(&state(5000, token, 0), token, None, 1000)); // a controller joining late
    assert!(!r.accept(&state(11, 0xbad, PlantState::END), token, Some(10), 1000));
    assert!(!r.accept(
        &state(u64::MAX, token, PlantState::END),
        token,
        Some(10),
        1000
    ));
    assert!(!r.accept(&state(10, token, 0), token, Some(10), 1000));
    assert!(!r.accept(&state(3, token, 0), token, Some(10), 1000));
    assert!(r.accept(&state(11, token, PlantState::END), token, Some(10), 1000));
    assert!(r.accept(&state(1011, token, 0), token, Some(10), 1000));
    assert!(!r.accept(&state(1012, token, 0), token, Some(10), 1000));
    assert_eq!((r.foreign, r.stale, r.jumped), (1, 2, 2));
}

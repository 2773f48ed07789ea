//! `armloop replay`: a recorded `sim` fed through its controller again is bit-identical, a
//! changed gain gives the diff it should, an outage's ticks are named, and bad input gets one
//! line and exit code 2. (The `run` directories are replayed in tests/it/ipc.rs, beside the runs
//! that make them.)
use crate::common;
use crate::common::armloop;
use armloop_log::LogReader;
use armloop_scenario::Scenario;
use common::shipped;
use std::path::{Path, PathBuf};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `armloop sim` of `sc` into `dir/sim`.
fn sim(dir: &Path, sc: &Path) -> PathBuf {
    let out = dir.join("sim");
    let (code, _, err) = armloop(&["sim", sc.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    out
}

/// `armloop replay src [extra…]` into `dir/<name>`; its replay.json.
fn replay(src: &Path, dir: &Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(name);
    let mut args = vec![
        "replay",
        src.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (code, stdout, err) = armloop(&args);
    assert_eq!(code, 0, "{err}");
    println!("{stdout}");
    json(&out.join("replay.json"))
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect()
}

#[test]
fn a_sim_replays_to_the_bit_for_the_two_link_arm_and_the_panda_in_f32() {
    let dir = tempfile::tempdir().unwrap();
    let noise = "[noise]\nseed = 5\nx = 1e-5\nqdd = 1e-3\n";
    for (name, precision, extra) in [
        ("default.toml", "f64", ""),
        // f32 on a 7-joint chain with sensor noise: the hardest case for a text log.
        ("panda-circle.toml", "f32", noise),
    ] {
        let d = dir.path().join(name);
        std::fs::create_dir_all(&d).unwrap();
        let sc = shipped(&d, name, 1.0, extra);
        let text = std::fs::read_to_string(&sc).unwrap().replace(
            "[controller]\n",
            &format!("[controller]\nprecision = \"{precision}\"\n"),
        );
        std::fs::write(&sc, text).unwrap();
        let src = sim(&d, &sc);
        assert_eq!(json(&src.join("summary.json"))["ok"], true, "{name}");
        let r = replay(&src, &d, "same", &[]);
        assert_eq!(r["identical"], true, "{name}: {r}");
        assert_eq!(r["precision"], precision);
        assert_eq!(r["compared"], 1000, "{name}");
        assert_eq!(r["no_command_ticks"], 0);
        assert_eq!(r["gaps"], 0);
        assert!(r["first_difference"].is_null());
        assert!(r["joints"]
            .as_array()
            .unwrap()
            .iter()
            .all(|j| j["max_abs"] == 0.0));
        // The other precision is another controller: it differs, by rounding only.
        let other = if precision == "f32" { "f64" } else { "f32" };
        let set = format!("controller.precision={other}");
        let r = replay(&src, &d, "other", &["--set", &set]);
        assert_eq!(r["identical"], false, "{name}: {r}");
        for j in r["joints"].as_array().unwrap() {
            assert!(j["max_abs"].as_f64().unwrap() < 1e-2, "{name}: {j}");
        }
    }
}

#[test]
fn the_log_reads_back_every_bit_that_ran() {
    // The shortest round-trip decimals parse back to the rows the simulation made, all of
    // them, with the replay's columns (clock, safe stop, command).
    let sc = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"))
        .unwrap();
    let mut sc = sc;
    sc.duration = 0.5;
    let log = armloop_sim::simulate(&sc).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.csv");
    armloop_log::write_csv(&path, &log).unwrap();
    let mut r = LogReader::open(&path).unwrap();
    assert_eq!((r.n, r.d), (2, 2));
    let mut back = Vec::new();
    while let Some(row) = r.next_row() {
        back.push(row.unwrap());
    }
    assert_eq!(back.len(), log.rows.len());
    for (a, b) in back.iter().zip(&log.rows) {
        // Row's PartialEq compares f64 values; compare bits for the floats that matter.
        assert_eq!(a, b);
        for (x, y) in a.tau.iter().zip(&b.tau) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        assert!(a.command.is_some());
    }
    assert_eq!(back[10].ref_tick, 10);
}

#[test]
fn a_changed_gain_gives_the_diff_from_the_first_tick() {
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default.toml", 1.0, "");
    let src = sim(dir.path(), &sc);
    let r = replay(&src, dir.path(), "kp", &["--set", "controller.kp=120"]);
    assert_eq!(r["identical"], false);
    assert_eq!(r["compared"], 1000);
    let first = &r["first_difference"];
    assert_eq!(first["tick"], 0, "{r}");
    assert_eq!(first["joint"], 1);
    // The report's figures are those of replay.csv's columns.
    let csv = rows(&dir.path().join("kp/replay.csv"));
    assert_eq!(csv.len(), 1000);
    let n = 2;
    for j in 0..n {
        let d: Vec<f64> = csv
            .iter()
            .map(|r| r[3 + 2 * n + j].parse().unwrap())
            .collect();
        let max = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        let jr = &r["joints"][j];
        assert_eq!(jr["max_abs"].as_f64().unwrap(), max);
        assert!((jr["rms"].as_f64().unwrap() - rms).abs() <= 1e-12 * rms.max(1.0));
        assert!(max > 0.1, "kp 100 → 120 moves the torque: {max}");
        // Replayed − recorded is what the columns say.
        for row in &csv {
            let (rec, rep, dt): (f64, f64, f64) = (
                row[3 + j].parse().unwrap(),
                row[3 + n + j].parse().unwrap(),
                row[3 + 2 * n + j].parse().unwrap(),
            );
            assert_eq!(rep - rec, dt);
        }
    }
    // At tick 0 the replayed torque is what a run with kp = 120 commands (same state).
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("kp = ", "kp = 120.0\n# was ");
    std::fs::write(dir.path().join("kp120.toml"), &text).unwrap();
    let other =
        armloop_sim::simulate(&Scenario::load(&dir.path().join("kp120.toml")).unwrap()).unwrap();
    let tau0: Vec<f64> = (0..n).map(|j| csv[0][3 + n + j].parse().unwrap()).collect();
    assert_eq!(tau0, other.rows[0].tau);
    // An unchanged gain set explicitly is still the same controller.
    let r = replay(&src, dir.path(), "kp100", &["--set", "controller.kp=100"]);
    assert_eq!(r["identical"], true, "{r}");
}

#[test]
fn an_outage_is_named_and_the_rest_replays_to_the_bit() {
    // No state reaches the controller for 0.3 s (from 0.5 s): the safety layer holds, then stops the arm,
    // then re-arms after the outage (a blend of the reference).
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(
        dir.path(),
        "default.toml",
        2.0,
        "[faults]\noutage = [0.5, 0.3]\n",
    );
    let src = sim(dir.path(), &sc);
    let r = replay(&src, dir.path(), "outage", &[]);
    assert_eq!(r["identical"], true, "{r}");
    let ranges = r["no_command_ranges"].as_array().unwrap();
    assert_eq!(ranges.len(), 1, "{r}");
    let (a, b) = (
        ranges[0][0].as_u64().unwrap(),
        ranges[0][1].as_u64().unwrap(),
    );
    assert!(
        (499..=501).contains(&a) && (799..=801).contains(&b),
        "{a}–{b}"
    );
    assert_eq!(r["no_command_ticks"].as_u64().unwrap(), b - a + 1);
    // The outage is long enough for the safe stop (20 misses), which the controller is told
    // of, and the re-arm after it: the blend is replayed too.
    let mut reader = csv::Reader::from_path(src.join("log.csv")).unwrap();
    let col = reader
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "safe_stop_in")
        .unwrap();
    let log = rows(&src.join("log.csv"));
    let stopped: Vec<usize> = (0..log.len()).filter(|&i| log[i][col] == "1").collect();
    assert!(
        !stopped.is_empty(),
        "no safe stop reported to the controller"
    );
    assert!(
        *stopped.last().unwrap() + 1 < log.len(),
        "never re-armed before the end"
    );
    // The replay's own view of it: those rows have no recorded torque.
    let csv = rows(&dir.path().join("outage/replay.csv"));
    assert_eq!(csv[a as usize][2], "0");
    assert_eq!(csv[a as usize][3], "");
    assert_eq!(csv[a as usize - 1][2], "1");
}

#[test]
fn an_outage_with_sensors_replays_to_the_bit() {
    // The observer carries state from step to step: the replay must skip the outage's ticks as
    // the sim's controller did, while the sensor chain runs on every one of them.
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(
        dir.path(),
        "default.toml",
        2.0,
        "[faults]\noutage = [0.5, 0.3]\n[sensors]\nencoder = \"smartabs\"\ndelay = 1\n",
    );
    let src = sim(dir.path(), &sc);
    let r = replay(&src, dir.path(), "outage", &[]);
    assert_eq!(r["identical"], true, "{r}");
    assert!(r["no_command_ticks"].as_u64().unwrap() > 250, "{r}");
}

#[test]
fn bad_input_gets_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default.toml", 0.2, "");
    let src = sim(dir.path(), &sc);
    let panda = shipped(dir.path(), "panda-circle.toml", 0.2, "");
    let log = std::fs::read_to_string(src.join("log.csv")).unwrap();
    let corrupt = dir.path().join("corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::copy(src.join("scenario.toml"), corrupt.join("scenario.toml")).unwrap();
    let mut lines: Vec<String> = log.lines().map(String::from).collect();
    lines[5] = lines[5].replacen(',', ",x", 2);
    std::fs::write(corrupt.join("log.csv"), lines.join("\n")).unwrap();
    let old = dir.path().join("old");
    std::fs::create_dir_all(&old).unwrap();
    std::fs::copy(src.join("scenario.toml"), old.join("scenario.toml")).unwrap();
    let cut: Vec<String> = log
        .lines()
        .map(|l| l.split(',').take(21).collect::<Vec<_>>().join(","))
        .collect();
    std::fs::write(old.join("log.csv"), cut.join("\n")).unwrap();
    let (s, p) = (src.to_str().unwrap(), panda.to_str().unwrap());
    let (c, o) = (corrupt.to_str().unwrap(), old.to_str().unwrap());
    let missing = dir.path().join("nothing");
    for (args, needle) in [
        (vec!["replay", c], "line 6: column `q1`"),
        (vec!["replay", o], "no column `tick`"),
        (vec!["replay", s, "--scenario", p], "7 and 6"),
        (
            vec!["replay", s, "--set", "controller.kq=1"],
            "controller.kq",
        ),
        (
            vec!["replay", s, "--set", "controller.kp=1:3:1"],
            "one value",
        ),
        (vec!["replay", s, "--law", "best"], "controller.law"),
        (vec!["replay", missing.to_str().unwrap()], "scenario.toml"),
    ] {
        let out = dir.path().join("out");
        let mut args = args.clone();
        args.extend(["--out", out.to_str().unwrap()]);
        let (code, _, err) = armloop(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
    }
}

#[test]
fn a_replay_recomputes_the_estimate_the_log_carries() {
    // The estimator's columns of a sim's log and of its replay are the same text: the
    // estimate of a `run` (whose log cannot carry it) is read from its replay.
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default-estimator.toml", 0.5, "");
    let src = sim(dir.path(), &sc);
    let report = replay(&src, dir.path(), "replay", &[]);
    assert_eq!(report["identical"], true);
    let cols = |path: &Path| {
        let mut r = csv::Reader::from_path(path).unwrap();
        let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        let at: Vec<usize> = ["k_hat", "k_lo", "k_hi", "lambda"]
            .iter()
            .map(|c| head.iter().position(|h| h == c).unwrap())
            .collect();
        r.records()
            .map(|x| {
                let x = x.unwrap();
                at.iter().map(|i| x[*i].to_string()).collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    let (logged, replayed) = (
        cols(&src.join("log.csv")),
        cols(&dir.path().join("replay/replay.csv")),
    );
    assert_eq!(logged.len(), 500);
    assert!(logged.iter().all(|r| r.iter().all(|x| !x.is_empty())));
    assert_eq!(logged, replayed);
}

#[test]
fn a_change_of_k_mid_run_replays_to_the_bit() {
    // The replay switches to the changed controller where the sim did: by the recorded
    // measurement's time.
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(
        dir.path(),
        "default-estimator.toml",
        1.5,
        "[jacobian_error.change]\nat = 0.7\nk = 0.3\n",
    );
    let src = sim(dir.path(), &sc);
    let report = replay(&src, dir.path(), "replay", &[]);
    assert_eq!(report["identical"], true, "{report}");
    assert_eq!(report["compared"], 1500, "{report}");
    // Without the change the same log does not replay: the change is what ran.
    let plain = dir.path().join("plain.toml");
    let text = std::fs::read_to_string(&sc).unwrap();
    let cut = text.find("[jacobian_error.change]").unwrap();
    std::fs::write(&plain, &text[..cut]).unwrap();
    let other = replay(
        &src,
        dir.path(),
        "plain",
        &["--scenario", plain.to_str().unwrap()],
    );
    assert_eq!(other["identical"], false, "{other}");
}

/// The `tick` cell of line `i` (0: the header) of a log's `lines`.
fn tick_of(lines: &[String], i: usize) -> &str {
    let col = lines[0].split(',').position(|h| h == "tick").unwrap();
    lines[i].split(',').nth(col).unwrap()
}

/// A copy of the sim directory `src` in `dir/name` whose log.csv is `lines` (header first).
fn with_log(src: &Path, dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::copy(src.join("scenario.toml"), d.join("scenario.toml")).unwrap();
    std::fs::write(d.join("log.csv"), lines.join("\n") + "\n").unwrap();
    d
}

/// `armloop replay d --out dir/out`: exit code 2 and one line holding every needle.
fn refused(d: &Path, dir: &Path, needles: &[&str]) {
    let out = dir.join("out");
    let (code, stdout, err) = armloop(&[
        "replay",
        d.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{d:?}: {stdout}{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in {err}");
    }
    assert!(!stdout.contains("bit-identical"), "{stdout}");
}

#[test]
fn replay_refuses_a_log_whose_ticks_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default.toml", 0.2, "");
    let src = sim(dir.path(), &sc);
    let mut lines: Vec<String> = std::fs::read_to_string(src.join("log.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    // Line 6 (tick 4) twice: the copy is line 7.
    assert_eq!(tick_of(&lines, 5), "4");
    let again = lines[5].clone();
    lines.insert(6, again);
    let d = with_log(&src, dir.path(), "repeat", &lines);
    refused(
        &d,
        dir.path(),
        &["log.csv line 7", "column `tick`", "tick 4 repeats"],
    );
}

#[test]
fn replay_refuses_a_log_whose_ticks_go_backwards() {
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default.toml", 0.2, "");
    let src = sim(dir.path(), &sc);
    let mut lines: Vec<String> = std::fs::read_to_string(src.join("log.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    // Ticks 4 and 5 swapped: line 7 holds tick 4 after tick 5.
    assert_eq!((tick_of(&lines, 5), tick_of(&lines, 6)), ("4", "5"));
    lines.swap(5, 6);
    let d = with_log(&src, dir.path(), "back", &lines);
    refused(
        &d,
        dir.path(),
        &["log.csv line 7", "column `tick`", "tick 4 goes back"],
    );
}

#[test]
fn replay_refuses_unstepped_ranges_that_are_inverted_overlap_or_cover_every_tick() {
    let dir = tempfile::tempdir().unwrap();
    let sc = shipped(dir.path(), "default.toml", 0.2, "");
    let src = sim(dir.path(), &sc);
    for (ranges, needle) in [
        ("[[10, 5]]", "[10, 5], is inverted"),
        ("[[3, 9], [8, 12]]", "overlap"),
        // The 200 ticks of the log, and more.
        ("[[0, 1000000]]", "cover every tick of the log (200 rows)"),
        // Every tick there can be.
        ("[[0, 18446744073709551615]]", "beyond any tick a log holds"),
    ] {
        std::fs::write(
            src.join("controller.json"),
            format!("{{\"unstepped\": {ranges}, \"unstepped_overflow\": 0}}"),
        )
        .unwrap();
        refused(&src, dir.path(), &["controller.json", needle]);
    }
}

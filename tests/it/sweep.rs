//! `armloop sweep`: grids and their errors, results equal to single runs, shards merged equal
//! the whole, restarts skip what is done, and the (k, λ) map against the analytic boundary;
//! the output directory held and written safely, `--threads` bounded, a signal obeyed inside
//! a point, and every row read back (a merge, a resume) checked.
use crate::common::armloop;
use armloop_scenario::Base;
use armloop_scenario::Scenario;
use armloop_sim::sweep::{run_point, sweep};
use armloop_sweep::grid::{Axis, Grid, Shard};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn base(duration: f64) -> Scenario {
    let text = std::fs::read_to_string("scenarios/default.toml").unwrap();
    let mut sc = Scenario::parse(&text).unwrap();
    sc.duration = duration;
    sc
}

fn grid(specs: &[&str]) -> Grid {
    Grid::new(specs.iter().map(|s| Axis::parse(s).unwrap()).collect())
}

fn csv(dir: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(dir.join("results.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = r
        .records()
        .map(|x| x.unwrap().iter().map(str::to_string).collect())
        .collect();
    rows.sort_by_key(|r| r[0].parse::<usize>().unwrap());
    rows
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn a_sweep_equals_the_single_runs_at_its_points() {
    let dir = tempfile::tempdir().unwrap();
    let sc = base(0.5);
    let g = grid(&[
        "jacobian_error.k=0.2,0.6",
        "controller.relaxation=0.1:0.5:0.4",
        "controller.law=paper,naive",
    ]);
    let s = sweep(
        &sc,
        Path::new("."),
        g.clone(),
        Shard::ALL,
        2,
        dir.path(),
        None,
    )
    .unwrap();
    assert_eq!((s.points, s.done), (8, 8));
    let rows = csv(dir.path());
    assert_eq!(rows.len(), 8);
    let b = Base::new(&sc, Path::new(".")).unwrap();
    for (i, row) in rows.iter().enumerate() {
        let values = g.point(i);
        let one = b.at(&g.axes, &values).unwrap();
        // The point's scenario is the base with those fields changed, nothing else.
        let mut by_hand = sc.clone();
        by_hand.jacobian_error = one.jacobian_error.clone();
        by_hand.controller.relaxation = one.controller.relaxation;
        by_hand.controller.law = one.controller.law;
        by_hand.dir = one.dir.clone();
        assert_eq!(one, by_hand);
        let mut cells: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        cells.extend(run_point(&one).unwrap().cells());
        assert_eq!(row[1..], cells[..], "point {i}");
    }
}

#[test]
fn a_sweep_of_a_urdf_arm_equals_its_single_runs() {
    // The Panda's pose task: nothing in the sweep is 2-link specific.
    let dir = tempfile::tempdir().unwrap();
    let mut sc = Scenario::load(Path::new("scenarios/panda-circle.toml")).unwrap();
    sc.duration = 0.3;
    let g = grid(&["controller.relaxation=0.1,0.5", "jacobian_error.k=0.2,0.5"]);
    let s = sweep(&sc, &sc.dir, g.clone(), Shard::ALL, 2, dir.path(), None).unwrap();
    assert_eq!((s.points, s.done), (4, 4));
    let rows = csv(dir.path());
    let b = Base::new(&sc, &sc.dir).unwrap();
    for (i, row) in rows.iter().enumerate() {
        let values = g.point(i);
        let one = b.at(&g.axes, &values).unwrap();
        assert_eq!(one.dims(), (7, 6));
        assert_eq!(
            one.controller.relaxation,
            Some([0.1, 0.5][i / 2]),
            "point {i}"
        );
        let mut cells: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        cells.extend(run_point(&one).unwrap().cells());
        assert_eq!(row[1..], cells[..], "point {i}");
        assert_eq!(row[3], "ok", "point {i}: {row:?}");
    }
}

#[test]
fn shards_merge_into_the_whole_and_a_missing_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let sc = base(0.3);
    let g = grid(&[
        "jacobian_error.k=0:0.8:0.2",
        "controller.relaxation=0.1,0.3",
    ]);
    let whole = dir.path().join("whole");
    sweep(&sc, Path::new("."), g.clone(), Shard::ALL, 2, &whole, None).unwrap();
    let shards: Vec<_> = (0..3)
        .map(|i| {
            let d = dir.path().join(format!("s{i}"));
            sweep(
                &sc,
                Path::new("."),
                g.clone(),
                Shard { index: i, count: 3 },
                1,
                &d,
                None,
            )
            .unwrap();
            d
        })
        .collect();
    let merged = dir.path().join("merged");
    let s = armloop_sim::sweep::merge(&shards, None, &merged, None).unwrap();
    assert_eq!((s.points, s.done), (10, 10));
    assert_eq!(csv(&merged), csv(&whole));
    // Two of three shards: the third is named.
    let e = armloop_sim::sweep::merge(&shards[..2], None, &dir.path().join("m2"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("shards missing: 2/3"), "{e}");
    // A shard twice.
    let twice = [shards[0].clone(), shards[0].clone(), shards[1].clone()];
    let e = armloop_sim::sweep::merge(&twice, None, &dir.path().join("m3"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("given twice"), "{e}");
}

#[test]
fn a_restarted_sweep_runs_only_the_points_not_yet_written() {
    let dir = tempfile::tempdir().unwrap();
    let sc = base(0.3);
    let g = grid(&["jacobian_error.k=0:0.5:0.1"]);
    sweep(
        &sc,
        Path::new("."),
        g.clone(),
        Shard::ALL,
        2,
        dir.path(),
        None,
    )
    .unwrap();
    let before = csv(dir.path());
    // Stopped after four points: the last two rows lost (the second of them cut mid-row, as a
    // kill would leave it).
    let text = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept = format!("{}\n{}", lines[..5].join("\n"), &lines[5][..7]);
    std::fs::write(dir.path().join("results.csv"), kept).unwrap();
    let s = sweep(
        &sc,
        Path::new("."),
        g.clone(),
        Shard::ALL,
        2,
        dir.path(),
        None,
    )
    .unwrap();
    assert_eq!(
        s.throughput.as_ref().unwrap().points,
        2,
        "only the two missing points ran"
    );
    assert_eq!(csv(dir.path()).len(), 6);
    let after: Vec<Vec<String>> = csv(dir.path());
    assert_eq!(after, before);
    // Another grid in the same directory is refused.
    let e = sweep(
        &sc,
        Path::new("."),
        grid(&["jacobian_error.k=0,0.1"]),
        Shard::ALL,
        1,
        dir.path(),
        None,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("another sweep"), "{e}");
}

#[test]
fn with_every_reading_late_the_boundary_stays_where_the_theory_puts_it() {
    // With d samples of delay on every reading the acceleration loop is z^{d+1} = 1 − g:
    // stable for g < 2 whatever d (docs/sensors.md). The status alone cannot say so (the
    // reflex misses some of the rate-limited ringing), so the torque noise judges: a stable
    // point moves its torque by millinewton-metres a tick, a ringing one by tens of N·m.
    for delay in [1, 2] {
        let dir = tempfile::tempdir().unwrap();
        let mut sc = base(2.0);
        sc.sensors = Some(
            toml::from_str(&format!(
                "velocity = \"exact\"\nobserver = \"none\"\ndelay = {delay}"
            ))
            .unwrap(),
        );
        let g = grid(&[
            "jacobian_error.k=0:0.9:0.1",
            "controller.relaxation=0.1:1.9:0.2",
        ]);
        sweep(&sc, Path::new("."), g, Shard::ALL, 2, dir.path(), None).unwrap();
        let rows = csv(dir.path());
        assert_eq!(rows.len(), 100);
        let mut wrong = Vec::new();
        for r in &rows {
            let (k, l): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
            let g = l / (1.0 - k);
            if (g - 2.0).abs() < 1e-9 {
                continue;
            }
            let noise: f64 = r[10].parse().unwrap();
            let rings = r[3] != "ok" || noise > 1.0;
            if rings != (g > 2.0) {
                wrong.push((k, l, r[3].clone(), noise));
            }
        }
        // As on the map without delay: at most 2 of 100 off, and only near the boundary.
        assert!(wrong.len() <= 2, "delay {delay}: {wrong:?}");
        for (k, l, ..) in &wrong {
            assert!(
                (l / (1.0 - k) - 2.0).abs() < 0.2,
                "delay {delay}: {wrong:?}"
            );
        }
    }
}

#[test]
fn the_scalar_k_map_agrees_with_the_analytic_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let sc = base(2.0);
    // λ from 0.1 to 1.9 and k from 0 to 0.9: the boundary k = 1 − λ/2 crosses the grid.
    let g = grid(&[
        "jacobian_error.k=0:0.9:0.1",
        "controller.relaxation=0.1:1.9:0.2",
    ]);
    let s = sweep(&sc, Path::new("."), g, Shard::ALL, 2, dir.path(), None).unwrap();
    let b = s.boundary.expect("a (k, λ) grid of the paper's law");
    println!(
        "{} of {} points on the wrong side of k = 1 − λ/2: {:?}",
        b.wrong_side.len(),
        b.points,
        b.wrong_side
    );
    assert_eq!(b.points, 100);
    // Points on the boundary itself (g = 2, |1 − g| = 1) are marginal and counted apart; off
    // it, a disagreement is a point where the sim and the theory part. Allow at most 2 of
    // 100, and only near the boundary (g within 10 % of 2).
    assert!(b.wrong_side.len() <= 2, "{:?}", b.wrong_side);
    assert!(
        b.on_boundary
            .iter()
            .all(|(k, l, _)| (l / (1.0 - k) - 2.0).abs() < 1e-9),
        "{:?}",
        b.on_boundary
    );
    for (k, l, _) in &b.wrong_side {
        let g = l / (1.0 - k);
        assert!(
            (g - 2.0).abs() < 0.2,
            "k = {k}, λ = {l}: g = {g} is far from the boundary"
        );
    }
    let summary = json(&dir.path().join("summary.json"));
    assert_eq!(summary["points"], 100);
    assert!(dir.path().join("map.svg").exists());
    assert!(s.wrote.iter().any(|f| f == "map.svg"), "{:?}", s.wrote);
}

#[test]
fn bad_grids_get_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    for (grid, needle) in [
        ("controller.kpp=1,2", "controller.kpp"),
        ("jacobian_error.k=0.5,1.5", "jacobian_error.k"),
        ("controller.law=paper,fast", "controller.law"),
        ("controller.relaxation=0:1", "start:stop:step"),
        ("jacobian_error.k", "expected path="),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_armloop"))
            .args(["sweep", "scenarios/default.toml", "--grid", grid, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{grid}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{grid}: {err}");
        assert!(err.contains(needle), "{grid}: {err}");
        assert!(
            !out.join("results.csv").exists(),
            "{grid}: ran before validating"
        );
    }
    let o = Command::new(env!("CARGO_BIN_EXE_armloop"))
        .args([
            "sweep",
            "scenarios/default.toml",
            "--grid",
            "jacobian_error.k=0.1",
            "--shard",
            "3/3",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// The header of [`small`]'s results.csv, for the column indices below.
const HEADER: &str = "index,jacobian_error.k,controller.relaxation,status,diverged_at,overshoot,\
                      overshoot_time,settling_time,rms_last_second,max_abs_tau,tau_noise,simulated_s";

/// A finished 2 × 2 sweep in `dir/name`: 4 rows, lines 2–5 of results.csv, put in index
/// order (line n holds point n − 2; the sweep writes them as they finish).
fn small(dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let g = grid(&["jacobian_error.k=0.2,0.6", "controller.relaxation=0.1,0.3"]);
    let s = sweep(&base(0.3), Path::new("."), g, Shard::ALL, 2, &out, None).unwrap();
    assert_eq!(s.done, 4);
    let path = out.join("results.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], HEADER);
    lines[1..].sort_by_key(|l| l.split(',').next().unwrap().parse::<usize>().unwrap());
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    out
}

/// Sets field `column` (0-based) of line `line` (1-based) of `dir/results.csv` to `value`.
fn set_cell(dir: &Path, line: usize, column: usize, value: &str) {
    let path = dir.join("results.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
    cells[column] = value.to_string();
    lines[line - 1] = cells.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
}

/// `armloop sweep merge dir --out out`: its exit code and stderr.
fn merge_cli(dir: &Path, out: &Path) -> (i32, String) {
    let (code, _, err) = armloop(&[
        "sweep",
        "merge",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (code, err)
}

/// A refusal of one line, exit code 2, naming the file, the line and each of `needles`.
fn assert_refused(code: i32, err: &str, line: usize, needles: &[&str]) {
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(&format!("results.csv line {line}")), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in {err}");
    }
}

#[test]
fn merge_refuses_a_row_whose_status_is_not_a_known_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = small(dir.path(), "s");
    set_cell(&d, 3, 3, "pwned");
    let (code, err) = merge_cli(&d, &dir.path().join("m"));
    assert_refused(
        code,
        &err,
        3,
        &["column `status`", "pwned", "ok, diverged, safe stop"],
    );
    assert!(!dir.path().join("m/results.csv").exists());
}

#[test]
fn merge_refuses_a_value_that_is_not_the_grids_at_the_rows_index() {
    let dir = tempfile::tempdir().unwrap();
    // Off the grid, and on the grid but at another point (index 0 is k = 0.2).
    for (i, k) in ["0.25", "0.6"].into_iter().enumerate() {
        let d = small(dir.path(), &format!("s{i}"));
        set_cell(&d, 2, 1, k);
        let (code, err) = merge_cli(&d, &dir.path().join(format!("m{i}")));
        assert_refused(code, &err, 2, &["column `jacobian_error.k`", k, "point 0"]);
    }
}

#[test]
fn merge_refuses_a_metric_that_is_not_a_finite_number() {
    let dir = tempfile::tempdir().unwrap();
    for (i, v) in ["NaN", "inf", "-inf", "1e999", "lots"]
        .into_iter()
        .enumerate()
    {
        let d = small(dir.path(), &format!("s{i}"));
        set_cell(&d, 4, 8, v);
        let (code, err) = merge_cli(&d, &dir.path().join(format!("m{i}")));
        assert_refused(
            code,
            &err,
            4,
            &["column `rms_last_second`", v, "not a finite number"],
        );
    }
}

#[test]
fn merge_refuses_a_row_with_another_field_count_than_the_header() {
    let dir = tempfile::tempdir().unwrap();
    for (i, extra) in [true, false].iter().enumerate() {
        let d = small(dir.path(), &format!("s{i}"));
        let path = d.join("results.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        if *extra {
            lines[2].push_str(",1");
        } else {
            let cut = lines[2].rfind(',').unwrap();
            lines[2].truncate(cut);
        }
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let (code, err) = merge_cli(&d, &dir.path().join(format!("m{i}")));
        let n = if *extra { "13 fields" } else { "11 fields" };
        assert_refused(code, &err, 3, &[n, "the header has 12"]);
    }
}

#[test]
fn a_resumed_sweep_refuses_a_bad_row_already_there_and_leaves_the_file_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = small(dir.path(), "s");
    set_cell(&d, 2, 3, "pwned");
    let before = std::fs::read_to_string(d.join("results.csv")).unwrap();
    let g = grid(&["jacobian_error.k=0.2,0.6", "controller.relaxation=0.1,0.3"]);
    let e = sweep(&base(0.3), Path::new("."), g, Shard::ALL, 2, &d, None).unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    let e = e.to_string();
    assert!(e.contains("results.csv line 2: column `status`"), "{e}");
    assert_eq!(
        std::fs::read_to_string(d.join("results.csv")).unwrap(),
        before
    );
}

#[test]
fn a_sweep_and_a_merge_refuse_an_out_directory_another_run_holds() {
    let dir = tempfile::tempdir().unwrap();
    let d = small(dir.path(), "s");
    let held = dir.path().join("held");
    let _lock = armloop_io::out::OutputLock::acquire(&held).unwrap();
    let g = grid(&["jacobian_error.k=0.2,0.6"]);
    let e = sweep(&base(0.3), Path::new("."), g, Shard::ALL, 1, &held, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("in use by another run"), "{e}");
    assert!(
        !held.join("results.csv").exists(),
        "ran in a held directory"
    );
    let e = armloop_sim::sweep::merge(&[d], None, &held, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("in use by another run"), "{e}");
    assert!(
        !held.join("results.csv").exists(),
        "merged into a held directory"
    );
}

#[test]
fn a_sweep_does_not_write_through_a_link_planted_at_a_report_name() {
    let dir = tempfile::tempdir().unwrap();
    let victim = dir.path().join("victim");
    for name in ["summary.json", "map.svg"] {
        std::fs::write(&victim, "precious").unwrap();
        let out = dir.path().join(format!("o-{name}"));
        std::fs::create_dir_all(&out).unwrap();
        std::os::unix::fs::symlink(&victim, out.join(name)).unwrap();
        let g = grid(&["jacobian_error.k=0.2,0.6", "controller.relaxation=0.1,0.3"]);
        let e = sweep(&base(0.3), Path::new("."), g, Shard::ALL, 2, &out, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("symbolic link"), "{name}: {e}");
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "precious",
            "{name}"
        );
    }
}

#[test]
fn sweep_refuses_more_threads_than_four_per_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = 4 * cpus;
    for threads in [max + 1, 100_000] {
        let (code, _, err) = armloop(&[
            "sweep",
            "scenarios/default.toml",
            "--grid",
            "jacobian_error.k=0.2",
            "--threads",
            &threads.to_string(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{threads}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("--threads {threads}: at most {max}")),
            "{err}"
        );
        assert!(!out.join("results.csv").exists(), "ran before refusing");
    }
}

#[test]
fn a_one_axis_sweep_does_not_say_it_wrote_a_map() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("short.toml");
    let text = std::fs::read_to_string("scenarios/default.toml").unwrap();
    std::fs::write(&sc, text.replace("duration = 5.0", "duration = 0.3")).unwrap();
    let out = dir.path().join("o");
    let (code, stdout, err) = armloop(&[
        "sweep",
        sc.to_str().unwrap(),
        "--grid",
        "jacobian_error.k=0.2,0.6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("results.csv"), "{stdout}");
    assert!(!stdout.contains("map.svg"), "{stdout}");
    assert!(!out.join("map.svg").exists());
    let s = sweep(
        &base(0.3),
        Path::new("."),
        grid(&["jacobian_error.k=0.2,0.6"]),
        Shard::ALL,
        1,
        &dir.path().join("lib"),
        None,
    )
    .unwrap();
    assert_eq!(s.wrote, ["results.csv", "sweep.json", "summary.json"]);
}

#[test]
fn a_sigterm_stops_a_sweep_inside_a_point_and_keeps_only_the_rows_that_finished() {
    // Point 0 is 0.2 s of simulated time, point 1 is 24 h (many minutes of wall time): the
    // signal comes once point 0's row is written, while point 1 runs.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let mut child = Command::new(env!("CARGO_BIN_EXE_armloop"))
        .args([
            "sweep",
            "scenarios/default.toml",
            "--grid",
            "duration=0.2,86400",
            "--threads",
            "2",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let results = out.join("results.csv");
    let first_row = || {
        std::fs::read_to_string(&results)
            .is_ok_and(|t| t.lines().any(|l| l.starts_with("0,")) && t.ends_with('\n'))
    };
    // Generous bounds, not timing: a sweep that does not stop is killed and the test fails.
    let deadline = Instant::now() + Duration::from_secs(60);
    while !first_row() {
        if Instant::now() > deadline || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let _ = child.wait();
            panic!("point 0's row was not written");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    armloop_rt::os::terminate(child.id());
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("a SIGTERM did not stop the sweep (its running point went on)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        !status.success(),
        "an interrupted sweep exits non-zero: {status:?}"
    );
    let text = std::fs::read_to_string(&results).unwrap();
    assert!(text.ends_with('\n'), "{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "the header and point 0 only: {text}");
    assert!(lines.iter().all(|l| l.split(',').count() == 11), "{text}");
    assert!(lines[1].starts_with("0,0.2,"), "{text}");
    // It stopped by itself, writing what finished.
    let summary = json(&out.join("summary.json"));
    assert_eq!(
        (summary["points"].as_u64(), summary["done"].as_u64()),
        (Some(2), Some(1))
    );
}

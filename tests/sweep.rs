//! `armloop sweep`: grids and their errors, results equal to single runs, shards merged equal
//! the whole, restarts skip what is done, and the (k, λ) map against the analytic boundary.
use armloop::sweep::{run_point, sweep, Base};
use armloop::Scenario;
use armloop_sweep::grid::{Axis, Grid, Shard};
use std::path::Path;
use std::process::Command;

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
    let s = sweep(&sc, Path::new("."), g.clone(), Shard::ALL, 2, dir.path()).unwrap();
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
    let s = sweep(&sc, &sc.dir, g.clone(), Shard::ALL, 2, dir.path()).unwrap();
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
    sweep(&sc, Path::new("."), g.clone(), Shard::ALL, 2, &whole).unwrap();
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
            )
            .unwrap();
            d
        })
        .collect();
    let merged = dir.path().join("merged");
    let s = armloop::sweep::merge(&shards, None, &merged).unwrap();
    assert_eq!((s.points, s.done), (10, 10));
    assert_eq!(csv(&merged), csv(&whole));
    // Two of three shards: the third is named.
    let e = armloop::sweep::merge(&shards[..2], None, &dir.path().join("m2")).unwrap_err();
    assert!(e.contains("shards missing: 2/3"), "{e}");
    // A shard twice.
    let twice = [shards[0].clone(), shards[0].clone(), shards[1].clone()];
    let e = armloop::sweep::merge(&twice, None, &dir.path().join("m3")).unwrap_err();
    assert!(e.contains("given twice"), "{e}");
}

#[test]
fn a_restarted_sweep_runs_only_the_points_not_yet_written() {
    let dir = tempfile::tempdir().unwrap();
    let sc = base(0.3);
    let g = grid(&["jacobian_error.k=0:0.5:0.1"]);
    sweep(&sc, Path::new("."), g.clone(), Shard::ALL, 2, dir.path()).unwrap();
    let before = csv(dir.path());
    // Stopped after four points: the last two rows lost (the second of them cut mid-row, as a
    // kill would leave it).
    let text = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept = format!("{}\n{}", lines[..5].join("\n"), &lines[5][..7]);
    std::fs::write(dir.path().join("results.csv"), kept).unwrap();
    let s = sweep(&sc, Path::new("."), g.clone(), Shard::ALL, 2, dir.path()).unwrap();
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
    )
    .err()
    .unwrap();
    assert!(e.contains("another sweep"), "{e}");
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
    let s = sweep(&sc, Path::new("."), g, Shard::ALL, 2, dir.path()).unwrap();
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

//! The `armloop sim` command end to end: outputs, and one clear line for each kind of bad file.
use crate::common::armloop;
use std::path::Path;
use std::process::Command;

const GOOD: &str = r#"
name = "cli"
duration = 1.5
[jacobian_error]
kind = "scalar"
k = 0.6
[controller]
law = "paper"
kp = [100.0, 100.0]
kv = [20.0, 20.0]
[trajectory]
kind = "quintic"
from = [0.0, 5.0]
to = [1.0, 4.8]
duration = 1.0
[start]
offset = [0.1, 0.0]
"#;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn sim_writes_csv_summary_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "good.toml", GOOD);
    let out = dir.path().join("out");
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("cli: ok"), "{stdout}");

    let mut rdr = csv::Reader::from_path(out.join("log.csv")).unwrap();
    let headers = rdr.headers().unwrap().clone();
    for h in [
        "t", "q1", "qdd2", "x1", "xdd2", "xref1", "e1", "e_norm", "tau1", "flags",
    ] {
        assert!(headers.iter().any(|x| x == h), "missing column {h}");
    }
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 1500, "one row per 1 ms tick");
    // Every field a finite number, but the estimator's: empty without one.
    let estimate = armloop_log::ESTIMATE_COLUMNS;
    for r in &rows {
        for (h, f) in headers.iter().zip(r.iter()) {
            if estimate.contains(&h) {
                assert_eq!(f, "", "{h}");
                continue;
            }
            let v: f64 = f.parse().expect("numeric");
            assert!(v.is_finite());
        }
    }

    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "ok");
    assert!((s["norm"]["initial"].as_f64().unwrap() - 0.1).abs() < 1e-9);
    assert!(s["norm"]["settling_time"].as_f64().unwrap() > 0.0);
    assert!(s["max_abs_tau"][0].as_f64().unwrap() > 0.0);

    let svg = std::fs::read_to_string(out.join("error.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline") && svg.contains("|e|"));
}

#[test]
fn the_literal_law_ends_in_the_reflex_safe_stop() {
    let dir = tempfile::tempdir().unwrap();
    let text = GOOD.replace("law = \"paper\"", "law = \"paper\"\nliteral = true");
    let sc = write(dir.path(), "lit.toml", &text);
    let out = dir.path().join("out");
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "not ok: {stderr}");
    assert!(stdout.contains("safe stop at t = "), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ok"], false);
    assert_eq!(s["safe_stop"]["cause"], "divergence reflex");
    assert_eq!(s["safety"]["reflex_trips"], 1);
    assert!(s["safe_stop"]["t"].as_f64().unwrap() < 0.1, "{s}");
    // Every tick after the trip is the safe stop, and the run stays finite to its end.
    assert!(s["flagged_ticks"]["safe_stop"].as_u64().unwrap() > 100);
}

#[test]
fn a_diverging_run_reports_where_and_exits_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    // With the reflex off and the default limits, the rate limit holds the literal law in a
    // bounded limit cycle that never settles.
    let cycle = GOOD.replace("law = \"paper\"", "law = \"paper\"\nliteral = true")
        + "\n[safety]\nreflex = false\n";
    let sc = write(dir.path(), "cycle.toml", &cycle);
    let out = dir.path().join("cycle");
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    // A bounded limit cycle within the tracking bound: not ok, because the torque rings at the
    // rate limit (the arm is not doing what was asked, though it stays near the reference).
    assert_eq!(code, 1, "{stderr}");
    assert!(stdout.contains("ringing: "), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ok"], false);
    assert!(s["ringing"]["rate_limited"].as_f64().unwrap() > 0.5, "{s}");
    assert!(s["norm"]["settling_time"].is_null(), "{s}");
    assert!(s["norm"]["rms_last_second"].as_f64().unwrap() > 1e-3, "{s}");
    assert!(
        s["flagged_ticks"]["rate_limited"].as_u64().unwrap() > 100,
        "{s}"
    );
    // With the reflex off and the limits opened wide, the literal law diverges.
    let text = GOOD.replace("law = \"paper\"", "law = \"paper\"\nliteral = true")
        + "\n[safety]\nreflex = false\ntorque = 1e12\ntorque_rate = 1e15\nvelocity = 1e9\n";
    let sc = write(dir.path(), "div.toml", &text);
    let out = dir.path().join("out");
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "not ok: {stderr}");
    assert!(stdout.contains("diverged at t = "), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ok"], false);
    assert!(s["status"]
        .as_str()
        .unwrap()
        .starts_with("diverged at t = "));
}

#[test]
fn paper_table_covers_every_case_law_and_reading() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stdout, stderr) =
        armloop(&["sim", "--paper", "--out", dir.path().to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let md = std::fs::read_to_string(dir.path().join("paper.md")).unwrap();
    assert!(md.contains("as printed") && md.contains("swapped"));
    // 2 readings × 5 cases, each row with 4 laws.
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| case"))
        .collect();
    assert_eq!(rows.len(), 10, "{stdout}");
    // The literal law (k ≥ 0.6 > 0.5) ends in the reflex's safe stop in every case; the relaxed one
    // in none.
    assert!(rows
        .iter()
        .all(|r| r.trim_end().ends_with("s |") && r.contains("**safe stop** (reflex)")));
    let json: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("paper.json")).unwrap())
            .unwrap();
    assert_eq!(json.len(), 40);
    let diverged = json.iter().filter(|s| s["ok"] == false).count();
    assert_eq!(diverged, 10, "only the literal law diverges");
    // The circle stays far from q2 = 0 or π, and Ĵ = 0.2 J is no nearer a singularity than J:
    // no tick may have used the damped inverse.
    for s in &json {
        assert_eq!(s["flagged_ticks"]["singular"], 0, "{}", s["name"]);
    }
}

/// Each bad file: exit code 2 and a single line on stderr that names the field.
#[test]
fn bad_scenario_files_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown field",
            GOOD.replace("kp = [", "kpp = 1\nkp = ["),
            "kpp",
        ),
        (
            "missing field",
            GOOD.replace("kv = [20.0, 20.0]\n", ""),
            "kv",
        ),
        (
            "k outside [0, 1)",
            GOOD.replace("k = 0.6", "k = 1.2"),
            "jacobian_error.k",
        ),
        (
            "negative gain",
            GOOD.replace("kp = [100.0, 100.0]", "kp = [100.0, -3.0]"),
            "controller.kp",
        ),
        (
            "unreachable path",
            GOOD.replace("to = [1.0, 4.8]", "to = [0.0, 6.5]"),
            "trajectory",
        ),
        (
            "path inside the inner edge",
            GOOD.replace("to = [1.0, 4.8]", "to = [0.0, 4.05]"),
            "trajectory",
        ),
        (
            "unknown law",
            GOOD.replace("law = \"paper\"", "law = \"pid\""),
            "controller.law",
        ),
        (
            "wrong type",
            GOOD.replace("duration = 1.5", "duration = \"long\""),
            "duration",
        ),
        (
            "unknown trajectory field",
            GOOD.replace("duration = 1.0", "duration = 1.0\nspeed = 2"),
            "speed",
        ),
        (
            "relaxation out of range",
            GOOD.replace("law = \"paper\"", "law = \"paper\"\nrelaxation = 2.5"),
            "controller.relaxation",
        ),
        (
            "bad TOML",
            GOOD.replace("[controller]", "[controller"),
            "line",
        ),
        (
            "start out of reach",
            GOOD.replace("offset = [0.1, 0.0]", "offset = [0.0, 2.0]"),
            "start.offset",
        ),
    ];
    for (what, text, field) in cases {
        let sc = write(dir.path(), "bad.toml", &text);
        let (code, _, stderr) =
            armloop(&["sim", &sc, "--out", dir.path().join("o").to_str().unwrap()]);
        assert_eq!(code, 2, "{what}: exit code {code}, stderr {stderr}");
        assert_eq!(
            stderr.trim_end().lines().count(),
            1,
            "{what}: not one line: {stderr}"
        );
        assert!(
            stderr.contains(field),
            "{what}: `{field}` not named in: {stderr}"
        );
        assert!(stderr.starts_with("error: "), "{what}: {stderr}");
    }
    let (code, _, stderr) = armloop(&["sim", "/nonexistent/x.toml"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("cannot read"));
}

#[test]
fn model_prints_the_arm_writes_consts_and_refuses_a_bad_file_with_exit_2() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let panda = root.join("robots/panda/panda.urdf");
    let p = panda.to_str().unwrap();
    let (code, out, err) = armloop(&["model", p, "--base", "panda_link0", "--tip", "panda_hand"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("7 joints from `panda_link0` to `panda_hand`"),
        "{out}"
    );
    assert!(
        out.contains("panda_joint7") && out.contains("M(q = 0)"),
        "{out}"
    );
    // The hand and fingers ride on link 7: it carries more than the link's own 0.735 kg.
    assert!(
        out.contains("panda_hand") && out.contains("panda_leftfinger"),
        "{out}"
    );
    let (code, rust, err) = armloop(&[
        "model",
        p,
        "--base",
        "panda_link0",
        "--tip",
        "panda_hand",
        "--rust",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        rust.contains("pub const JOINTS: [JointSpec<f64>; 7]") && rust.contains("pub const TIP")
    );
    // A bad file: one line naming the element, exit code 2.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(&panda).unwrap().replacen(
        "<mass value=\"4.970684\"/>",
        "<mass value=\"-1\"/>",
        1,
    );
    let bad = write(dir.path(), "bad.urdf", &text);
    let (code, _, err) = armloop(&[
        "model",
        &bad,
        "--base",
        "panda_link0",
        "--tip",
        "panda_hand",
    ]);
    assert_eq!(code, 2);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("<link name=\"panda_link1\">") && err.contains("must be positive"),
        "{err}"
    );
    let (code, _, err) = armloop(&[
        "model",
        p,
        "--base",
        "panda_link0",
        "--tip",
        "nowhere",
        "--rust",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown tip link `nowhere`"), "{err}");
    let (code, _, err) = armloop(&[
        "model",
        p,
        "--base",
        "panda_link0",
        "--tip",
        "panda_hand",
        "--tool",
        "0,0,nan",
    ]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn bad_flags_get_one_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "sc.toml", GOOD);
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["floor", "--period-us", "0"], "--period-us"),
        (&["floor", "--seconds", "nan"], "--seconds"),
        (&["floor", "--seconds", "-1"], "--seconds"),
        (&["floor", "--threshold-us", "0"], "--threshold-us"),
        (
            &[
                "plant",
                &sc,
                "--service",
                "s",
                "--out",
                o,
                "--connect-timeout",
                "inf",
            ],
            "--connect-timeout",
        ),
        (
            &[
                "controller",
                &sc,
                "--service",
                "s",
                "--out",
                o,
                "--plant-timeout",
                "0",
            ],
            "--plant-timeout",
        ),
        (&["bench", "ipc", &sc, "--seconds", "1e9"], "--seconds"),
    ];
    for (args, flag) in cases {
        let (code, _, err) = armloop(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: one line: {err}"
        );
        assert!(
            err.starts_with("error:") && err.contains(flag),
            "{args:?}: {err}"
        );
    }
    // --help still prints its page and succeeds.
    let (code, out, _) = armloop(&["floor", "--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("--period-us"));
}

#[test]
fn the_output_directory_comes_from_a_sanitised_name_and_is_locked() {
    let dir = tempfile::tempdir().unwrap();
    // Issue 8: name = "../../x" or an absolute path wrote outside out/.
    for (name, expect) in [("../../x", "_.._x"), ("/tmp/abs", "_tmp_abs")] {
        let text = GOOD.replace("name = \"cli\"", &format!("name = \"{name}\""));
        let sc = write(dir.path(), "n.toml", &text);
        let out = Command::new(env!("CARGO_BIN_EXE_armloop"))
            .args(["sim", &sc])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            dir.path().join("out").join(expect).join("log.csv").exists(),
            "{name}"
        );
        // The lock is released when the run ends.
        assert!(!dir
            .path()
            .join("out")
            .join(expect)
            .join("armloop.lock")
            .exists());
    }
    // `out/../../x` from the run's directory would be the temp dir's parent's `x`.
    let escaped = dir.path().parent().unwrap().join("x");
    assert!(!escaped.join("log.csv").exists() && !Path::new("/tmp/abs").join("log.csv").exists());

    // Issue 8: two runs writing to the same --out interleaved one file; now the second is
    // refused while the first holds the directory.
    let sc = write(dir.path(), "good.toml", GOOD);
    let held = dir.path().join("held");
    let lock = armloop_io::out::OutputLock::acquire(&held).unwrap();
    let (code, _, stderr) = armloop(&["sim", &sc, "--out", held.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(stderr.contains("in use by another run"), "{stderr}");
    assert!(!held.join("log.csv").exists());
    drop(lock);
    let (code, _, stderr) = armloop(&["sim", &sc, "--out", held.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    // A lock whose holder is gone is taken over.
    std::fs::write(held.join("armloop.lock"), "4000000000\n").unwrap();
    let (code, _, stderr) = armloop(&["sim", &sc, "--out", held.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn degenerate_laws_and_unphysical_values_are_refused_with_exit_2() {
    // Each let the arm fall 10.98 m while `sim` said "ok" (issue 18).
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("k_max = 0.9", "k_max = 0.9999999999", "controller.k_max"),
        (
            "k_max = 0.9",
            "relaxation = 1e-300",
            "controller.relaxation",
        ),
        (
            "kv = [20.0, 20.0]",
            "kv = [20.0, 20.0]\ntorque_limit = [1e-300, 1e-300]",
            "controller.torque_limit",
        ),
        ("m1 = 2.0", "m1 = 1e39", "arm.m1"),
        (
            "k_max = 0.9",
            "k_max = 0.99999999\nprecision = \"f32\"",
            "controller.k_max",
        ),
        ("g = 9.81", "g = 1e300", "arm.g"),
        ("l2 = 5.0", "l2 = 1e30", "arm.l2"),
    ];
    let base = std::fs::read_to_string("scenarios/default.toml").unwrap();
    for (i, (from, to, field)) in cases.iter().enumerate() {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        let sc = write(dir.path(), &format!("{i}.toml"), &text);
        let out = dir.path().join(format!("out{i}"));
        let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{to}: {stdout}{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(field), "{to}: {stderr}");
        assert!(!out.join("summary.json").exists());
    }
}

#[test]
fn an_arm_that_falls_is_not_ok_and_exits_1_without_tracking_figures() {
    let dir = tempfile::tempdir().unwrap();
    // A torque limit too small to hold the arm against gravity: it falls.
    let text = GOOD.replace(
        "kv = [20.0, 20.0]",
        "kv = [20.0, 20.0]\ntorque_limit = [1e-3, 1e-3]",
    );
    let sc = write(dir.path(), "fall.toml", &text);
    let out = dir.path().join("out");
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(stdout.contains("cli: off track at t = "), "{stdout}");
    assert!(
        !stdout.contains("RMS") && !stdout.contains("settling"),
        "{stdout}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ok"], false);
    assert!(s["off_track"]["error"].as_f64().unwrap() > s["off_track"]["bound"].as_f64().unwrap());
    // The same arm with a bound it keeps: ok (the bound decides, not the torque limit).
    let text = text.replace("[start]", "[tracking]\nmax_error = 100.0\n[start]");
    let sc = write(dir.path(), "wide.toml", &text);
    let (code, stdout, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
}

#[test]
fn a_fifo_a_device_and_a_directory_are_refused_as_inputs_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.toml");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let d = dir.path().to_str().unwrap();
    for (path, what) in [
        (fifo.to_str().unwrap(), "a FIFO"),
        ("/dev/zero", "a character device"),
        (d, "a directory"),
    ] {
        for cmd in ["sim", "run"] {
            let (code, _, stderr) = armloop(&[cmd, path, "--out", &format!("{d}/o")]);
            assert_eq!(code, 2, "{cmd} {path}: {stderr}");
            assert_eq!(stderr.lines().count(), 1, "{stderr}");
            assert!(
                stderr.contains(what) && stderr.contains("not a regular file"),
                "{stderr}"
            );
        }
    }
    // A run directory whose log.csv is /dev/zero (an abort on a 4 GiB allocation before), a
    // FIFO, or one endless line.
    let sc = write(dir.path(), "good.toml", GOOD);
    let run = dir.path().join("run");
    let (code, _, stderr) = armloop(&["sim", &sc, "--out", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let log = run.join("log.csv");
    std::fs::remove_file(&log).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &log).unwrap();
    let replay = |expect: &str| {
        let (code, _, stderr) =
            armloop(&["replay", run.to_str().unwrap(), "--out", &format!("{d}/r")]);
        assert_eq!(code, 2, "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(expect), "{stderr}");
    };
    replay("a character device");
    std::fs::remove_file(&log).unwrap();
    assert!(std::process::Command::new("mkfifo")
        .arg(&log)
        .status()
        .unwrap()
        .success());
    replay("a FIFO");
    std::fs::remove_file(&log).unwrap();
    std::fs::write(&log, "t".repeat(1 << 20)).unwrap();
    replay("longer than 65536 bytes");
}

#[test]
fn a_symlink_planted_in_the_output_directory_is_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let victim = dir.path().join("victim");
    std::fs::write(&victim, "precious").unwrap();
    let sc = write(dir.path(), "good.toml", GOOD);
    for name in ["summary.json", "log.csv", "error.svg", "scenario.toml"] {
        let out = dir.path().join(format!("out-{name}"));
        std::fs::create_dir(&out).unwrap();
        std::os::unix::fs::symlink(&victim, out.join(name)).unwrap();
        let (code, _, stderr) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
        assert_ne!(code, 0, "{name}: {stderr}");
        assert!(stderr.contains("symbolic link"), "{name}: {stderr}");
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "precious",
            "{name}"
        );
    }
}

#[test]
fn a_missing_required_argument_is_named_with_exit_code_2() {
    // Issue 19: only clap's first line was printed, which names no argument.
    let (code, out, err) = armloop(&["model", "robots/panda/panda.urdf"]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(
        err.starts_with("error: the following required arguments were not provided"),
        "{err}"
    );
    assert!(err.contains("--base") && err.contains("--tip"), "{err}");
}

#[test]
fn a_misspelt_subcommand_or_flag_prints_clap_s_tip_with_exit_code_2() {
    for (args, similar) in [
        (&["simm"][..], "'sim'"),
        (&["sim", "--paperr"][..], "'--paper'"),
    ] {
        let (code, out, err) = armloop(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
        assert!(
            err.contains("tip:") && err.contains("similar") && err.contains(similar),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn armloop_alone_lists_its_subcommands_and_exits_2() {
    for (args, subcommands) in [
        (&[][..], &["sim", "run", "replay"][..]),
        (&["bench"][..], &["ipc", "rate"][..]),
    ] {
        let (code, out, err) = armloop(args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(out.is_empty(), "{args:?}: the help goes to stderr: {out}");
        for sub in subcommands {
            assert!(
                err.lines()
                    .any(|l| l.trim_start().starts_with(&format!("{sub} "))),
                "{args:?}: `{sub}` not listed in {err}"
            );
        }
    }
}

#[test]
fn a_reader_that_goes_ends_the_output_quietly_without_a_panic() {
    use std::io::BufRead;
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let panda = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda/panda.urdf");
    let args = [
        "model",
        panda.to_str().unwrap(),
        "--base",
        "panda_link0",
        "--tip",
        "panda_hand",
    ];
    // As `armloop model … | head -1`: read one line, close the pipe, wait.
    let mut child = Command::new(env!("CARGO_BIN_EXE_armloop"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(first.contains("7 joints"), "{first}");
    assert!(!err.contains("panicked"), "{err}");
    // The same without the race (the output may all fit in the pipe before it is closed): a
    // reader gone before the first line is written (a socket pair's end, closed, stands for
    // the pipe). The process ends by SIGPIPE (13), as `cat` does, not by println!'s panic.
    let (reader, writer) = std::os::unix::net::UnixStream::pair().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_armloop"))
        .args(args)
        .stdout(Stdio::from(std::os::fd::OwnedFd::from(writer)))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.signal(), Some(13), "{:?}: {err}", out.status);
}

#[test]
fn golden_leaves_only_the_one_file_it_names() {
    // Issue 19: seven `*.log.csv` recordings were left beside the output.
    let dir = tempfile::tempdir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = dir.path().join("vectors.rs");
    let o = Command::new(env!("CARGO_BIN_EXE_armloop"))
        .args(["golden", out.to_str().unwrap()])
        .env("TMPDIR", tmp.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert_eq!(stdout, format!("wrote {}\n", out.display()));
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(dir.path()), ["vectors.rs"]);
    // The recordings' scratch directory (under $TMPDIR) is gone too.
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("const PAPER: [Tick; 200] = ["), "{stdout}");
}

/// Runs the armloop binary with `args` under a pseudo-terminal (util-linux `script`), and
/// returns what the terminal showed. CI has `script` (`.ci/run` fails this test without it);
/// elsewhere a missing `script` skips with a note.
pub(crate) fn on_a_terminal(args: &[&str]) -> Option<String> {
    if Command::new("script").arg("--version").output().is_err() {
        assert!(
            std::env::var_os("CI").is_none(),
            "`script` (util-linux) is missing: the progress-bar tests need a terminal"
        );
        eprintln!("skipped: no `script` (util-linux) to give the binary a terminal");
        return None;
    }
    let mut line = String::from(env!("CARGO_BIN_EXE_armloop"));
    for a in args {
        line.push_str(" '");
        line.push_str(&a.replace('\'', r"'\''"));
        line.push('\'');
    }
    let out = Command::new("script")
        .args(["-qfec", &line, "/dev/null"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{line}: {out:?}");
    Some(String::from_utf8_lossy(&out.stdout).into_owned())
}

#[test]
fn a_long_sim_shows_its_progress_on_a_terminal_and_nothing_when_piped() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"),
    )
    .unwrap();
    let long = write(
        dir.path(),
        "long.toml",
        &text.replacen("duration = ", "duration = 30.0\n# was: ", 1),
    );
    let out_t = dir.path().join("t");
    let shown = on_a_terminal(&["sim", &long, "--out", out_t.to_str().unwrap()]);
    if let Some(shown) = shown {
        assert!(shown.contains("of 30000 ticks"), "{shown}");
    }
    // Piped: only the report.
    let out_p = dir.path().join("p");
    let (code, stdout, err) = armloop(&["sim", &long, "--out", out_p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        !err.contains("ticks") && !stdout.contains("of 30000"),
        "{err}{stdout}"
    );
    // A short one shows no bar on a terminal either.
    let short = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let out_s = dir.path().join("s");
    if let Some(shown) = on_a_terminal(&[
        "sim",
        short.to_str().unwrap(),
        "--out",
        out_s.to_str().unwrap(),
    ]) {
        assert!(!shown.contains(" ticks, "), "{shown}");
    }
}

#[test]
fn a_mujoco_plant_without_the_feature_or_its_fields_on_the_builtin_plant_are_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = vec![(
        format!("{GOOD}[plant]\nkind = \"builtin\"\ntimestep = 0.001\n"),
        "plant.timestep",
    )];
    // This build has no MuJoCo: the scenario is valid, the run cannot be.
    if !cfg!(feature = "mujoco") {
        cases.push((format!("{GOOD}[plant]\nkind = \"mujoco\"\n"), "plant.kind"));
    }
    for (i, (text, field)) in cases.into_iter().enumerate() {
        let sc = write(dir.path(), &format!("p{i}.toml"), &text);
        // `run` too: it builds the plant before it starts a process.
        for cmd in ["sim", "run"] {
            let (code, out, err) =
                armloop(&[cmd, &sc, "--out", dir.path().join("o").to_str().unwrap()]);
            assert_eq!(code, 2, "{cmd}, {field}: {out}{err}");
            assert_eq!(err.lines().count(), 1, "{cmd}: {err}");
            assert!(err.contains(field), "{cmd}: {err}");
        }
    }
}

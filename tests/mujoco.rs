//! The MuJoCo plant end to end (the `mujoco` feature; `.ci/run` runs it): the shipped
//! scenarios, bit identity of sim and replay on it, and one line and exit code 2 for each bad
//! value and for a model MuJoCo refuses.
#![cfg(feature = "mujoco")]
mod common;
use common::armloop;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `scenarios/panda-circle-mujoco.toml` with absolute paths, `duration` s long, with each
/// (from, to) replacement made, written into `dir`.
fn variant(dir: &Path, name: &str, duration: f64, edits: &[(&str, &str)]) -> String {
    let p = common::shipped(dir, name, duration, "");
    let mut text = std::fs::read_to_string(&p).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from} not in {name}");
        text = text.replacen(from, to, 1);
    }
    text = text.replace(
        "model = \"../robots/",
        &format!("model = \"{}/robots/", root().display()),
    );
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn the_shipped_mujoco_scenarios_track_and_run_again_to_the_bit() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["panda-circle-mujoco.toml", "panda-menagerie.toml"] {
        let sc = variant(dir.path(), name, 2.0, &[]);
        let a = dir.path().join(format!("{name}-a"));
        let b = dir.path().join(format!("{name}-b"));
        for out in [&a, &b] {
            let (code, stdout, err) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
            assert_eq!(code, 0, "{name}: {err}");
            // The URDF plant says what it lost; the MJCF one has no meshes to lose.
            let urdf = name == "panda-circle-mujoco.toml";
            assert_eq!(
                stdout.contains("dropped the URDF's 20 mesh"),
                urdf,
                "{stdout}"
            );
        }
        let log = |d: &Path| std::fs::read_to_string(d.join("log.csv")).unwrap();
        assert_eq!(log(&a), log(&b), "{name}: two sims differ");
        // The replay of a MuJoCo run steps the controller on what it was given, to the bit.
        let r_out = dir.path().join(format!("{name}-replay"));
        let (code, out, err) = armloop(&[
            "replay",
            a.to_str().unwrap(),
            "--out",
            r_out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{name}: {out}{err}");
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(r_out.join("replay.json")).unwrap())
                .unwrap();
        assert_eq!(r["identical"], true, "{name}: {r}");
    }
}

#[test]
fn bad_mujoco_values_and_a_refused_model_get_one_line_naming_the_field_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad_model = dir.path().join("bad.xml");
    std::fs::write(
        &bad_model,
        "<mujoco><worldbody><body name=\"panda_link0\"><body name=\"panda_link7\">\
         <joint name=\"j\" type=\"nonsense\"/></body></body></worldbody></mujoco>",
    )
    .unwrap();
    let model_line = format!("kind = \"mujoco\"\nmodel = \"{}\"", bad_model.display());
    let cases: Vec<(&str, String, &str)> =
        vec![
        ("timestep", "kind = \"mujoco\"\ntimestep = -1.0".into(), "plant.timestep"),
        ("substeps", "kind = \"mujoco\"\nsubsteps = 0".into(), "plant.substeps"),
        (
            "timestep and substeps",
            "kind = \"mujoco\"\ntimestep = 0.001\nsubsteps = 2".into(),
            "plant.timestep",
        ),
        ("joints", "kind = \"mujoco\"\njoints = [\"a\"]".into(), "plant.joints"),
        (
            "a joint not in the model",
            "kind = \"mujoco\"\njoints = [\"panda_joint1\", \"panda_joint2\", \"panda_joint3\", \
             \"panda_joint4\", \"panda_joint5\", \"panda_joint6\", \"nope\"]"
                .into(),
            "plant.joints",
        ),
        ("armature", "kind = \"mujoco\"\narmature = -0.1".into(), "plant.armature"),
        ("body", "kind = \"mujoco\"\nbody = \"nope\"".into(), "plant.body"),
        ("base", "kind = \"mujoco\"\nbase = \"nope\"".into(), "plant.base"),
        (
            "contact",
            "kind = \"mujoco\"\n[plant.contact]\npos = [0.4, 0.0, 0.3]\nhalf_size = [0.1, -0.1, 0.1]".into(),
            "plant.contact.half_size",
        ),
        ("damping", "kind = \"mujoco\"\ndamping = [1.0]".into(), "plant.damping"),
        ("integrator", "kind = \"mujoco\"\nintegrator = \"verlet\"".into(), "plant.integrator"),
        ("model refused by MuJoCo", model_line, "plant.model"),
        (
            "a missing model",
            "kind = \"mujoco\"\nmodel = \"/nonexistent/model.xml\"".into(),
            "plant.model",
        ),
    ];
    for (what, plant, field) in cases {
        let sc = variant(
            dir.path(),
            "panda-circle-mujoco.toml",
            1.0,
            &[("kind = \"mujoco\"", &plant)],
        );
        let (code, out, err) =
            armloop(&["sim", &sc, "--out", dir.path().join("o").to_str().unwrap()]);
        assert_eq!(code, 2, "{what}: {out}{err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{what}: {err}");
        assert!(lines[0].contains(field), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
}

#[test]
#[ignore = "spawns the loop processes; .ci/run runs it with --include-ignored"]
fn run_drives_the_mujoco_plant_over_iceoryx2_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let sc = variant(dir.path(), "panda-circle-mujoco.toml", 1.0, &[]);
    let out = dir.path().join("run");
    let (code, stdout, err) = armloop(&["run", &sc, "--no-floor", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{err}");
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    assert_eq!(t["counts"]["ticks"], 1000, "{t}");
    assert_eq!(t["loop_allocations"], 0, "{t}");
    assert!(t["plant_step"]["p50"].as_f64().unwrap() > 0.0, "{t}");
}

#[test]
fn the_table_stops_the_hand_and_the_run_says_it_did_not_track() {
    // scenarios/panda-table-mujoco.toml asks the fingertips 3 cm into a table; MuJoCo's contact
    // holds the 1 cm sphere on its top at 40 cm. Not ok (exit 1), and no safe stop: the
    // safety layer sees nothing unsafe in an arm pressing on a table.
    let dir = tempfile::tempdir().unwrap();
    let sc = variant(dir.path(), "panda-table-mujoco.toml", 4.0, &[]);
    let out = dir.path().join("t");
    let (code, stdout, err) = armloop(&["sim", &sc, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ok"], false, "{s}");
    assert_eq!(s["safety"]["safe_stops"], 0, "{s}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = log.lines().last().unwrap().split(',').collect();
    let z: f64 = last[header.iter().position(|h| *h == "x3").unwrap()]
        .parse()
        .unwrap();
    // The sphere's centre rests a radius above the top (MuJoCo's soft contact lets it sink a
    // little), 4 cm above the reference's 37 cm.
    assert!((z - 0.41).abs() < 2e-3, "z = {z}");
}

#[test]
fn a_sweep_runs_its_points_on_mujoco() {
    let dir = tempfile::tempdir().unwrap();
    let sc = variant(dir.path(), "panda-circle-mujoco.toml", 3.0, &[]);
    let out = dir.path().join("sweep");
    let (code, stdout, err) = armloop(&[
        "sweep",
        &sc,
        "--grid",
        "controller.law=paper,naive",
        "--grid",
        "plant.damping=0,1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "{rows:?}");
    // Each point ran on MuJoCo with its own damping: the paper law's error grows with it.
    let rms = |law: &str, damping: &str| -> f64 {
        let r = rows
            .iter()
            .find(|r| r[col("controller.law")] == law && r[col("plant.damping")] == damping)
            .unwrap();
        assert_eq!(r[col("status")], "ok", "{r:?}");
        r[col("rms_last_second")].parse().unwrap()
    };
    assert!(rms("paper", "1") > 10.0 * rms("paper", "0"), "{text}");
}

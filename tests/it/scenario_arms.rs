//! Scenario files of URDF arms: every new field is checked, and each error names its field.
use armloop_scenario::Scenario;
use std::path::Path;

const PANDA: &str = r#"
name = "t"
duration = 1.0
[arm]
kind = "urdf"
path = "../robots/panda/panda.urdf"
base = "panda_link0"
tip = "panda_hand"
task = "pose"
[controller]
law = "paper"
kp = 100.0
kv = 20.0
[controller.posture]
kp = 25.0
kv = 10.0
[trajectory]
kind = "hold"
point = [0.4, 0.0, 0.45]
orientation = [3.141592653589793, 0.0, 0.0]
[start]
q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"#;

fn parse(text: &str) -> Result<Scenario, String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    Scenario::parse_in(text, &dir).map_err(|e| e.to_string())
}

fn error(text: &str) -> String {
    let e = parse(text).expect_err("must be refused");
    assert!(!e.contains('\n'), "one line: {e}");
    e
}

#[test]
fn the_base_case_is_valid() {
    let sc = parse(PANDA).unwrap();
    assert_eq!(sc.dims(), (7, 6));
}

#[test]
fn lists_are_checked_against_the_shape() {
    let e = error(&PANDA.replace("kp = 100.0", "kp = [100.0, 100.0]"));
    assert!(
        e.contains("field `controller.kp`") && e.contains("needs 6 values, got 2"),
        "{e}"
    );
    let e = error(&PANDA.replace("q = [0.0, -0.785,", "q = [-0.785,"));
    assert!(
        e.contains("field `start.q`") && e.contains("needs 7 values"),
        "{e}"
    );
    let e = error(&PANDA.replace("point = [0.4, 0.0, 0.45]", "point = [0.4, 0.0]"));
    assert!(
        e.contains("field `trajectory.point`") && e.contains("needs 3 coordinates"),
        "{e}"
    );
    let e = error(&PANDA.replace(
        "[controller.posture]",
        "torque_limit = [1.0, 2.0]\n[controller.posture]",
    ));
    assert!(e.contains("field `controller.torque_limit`"), "{e}");
}

#[test]
fn fields_for_another_arm_or_task_are_refused() {
    let position = PANDA.replace("task = \"pose\"", "task = \"position\"");
    let e = error(&position);
    assert!(
        e.contains("field `trajectory.orientation`") && e.contains("pose task"),
        "{e}"
    );
    let e = error(&format!("{PANDA}\n[dynamics_error]\nm1 = 2.0\n"));
    assert!(e.contains("field `dynamics_error.m1`"), "{e}");
    let two_link = "duration = 1.0\n[arm]\ntip = \"x\"\n[controller]\nlaw = \"paper\"\nkp = 1.0\nkv = 1.0\n[trajectory]\nkind = \"hold\"\npoint = [0.0, 5.0]\n";
    let e = error(two_link);
    assert!(e.contains("field `arm.tip`") && e.contains("urdf"), "{e}");
}

#[test]
fn a_non_redundant_arm_takes_no_posture() {
    let ur5 = PANDA
        .replace("../robots/panda/panda.urdf", "../robots/ur5/ur5_robot.urdf")
        .replace("panda_link0", "base_link")
        .replace("panda_hand", "ee_link")
        .replace(
            "q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]",
            "q = [0.0, -1.2, 1.6, -1.9, -1.57, 0.0]",
        );
    let e = error(&ur5);
    assert!(
        e.contains("field `controller.posture`") && e.contains("redundant"),
        "{e}"
    );
}

#[test]
fn the_reference_must_stay_reachable_and_inside_the_limits() {
    let e = error(&PANDA.replace("point = [0.4, 0.0, 0.45]", "point = [1.5, 0.0, 0.45]"));
    assert!(
        e.contains("field `start`") || e.contains("field `trajectory`"),
        "{e}"
    );
    let line = |to: &str| {
        PANDA.replace(
            "kind = \"hold\"\npoint = [0.4, 0.0, 0.45]\norientation",
            &format!("kind = \"quintic\"\nfrom = [0.4, 0.0, 0.45]\nto = {to}\nduration = 1.0\nfrom_orientation"),
        )
    };
    // Out past the reach in 1 s: the arm stretches on the way, so the joint-speed or the
    // singularity check fires before inverse kinematics runs out of reach (a point out of
    // reach from the start is the `start` error above).
    let e = error(&line("[1.2, 0.0, 0.45]"));
    assert!(
        e.contains("field `trajectory`")
            && (e.contains("out of reach")
                || e.contains("singularity")
                || e.contains("speed limit")),
        "{e}"
    );
    // Swinging over to the other side (slowly: 4 s, within the joints' speed limits) folds
    // joint 2 past its limit on the way.
    let over = line("[-0.4, 0.1, 0.45]")
        .replace("duration = 1.0", "duration = 4.0")
        .replace("task = \"pose\"", "task = \"position\"")
        .replace("from_orientation = [3.141592653589793, 0.0, 0.0]\n", "");
    let e = error(&over);
    assert!(
        e.contains("field `trajectory`") && e.contains("outside its limits"),
        "{e}"
    );
    // A move within reach and limits passes.
    assert!(parse(&line("[0.45, 0.1, 0.4]")).is_ok());
}

#[test]
fn a_shape_that_is_not_built_in_is_named() {
    // The UR5 cut at its fourth link: 4 joints on a planar task, (4, 2) is not in the list.
    let four = PANDA
        .replace("../robots/panda/panda.urdf", "../robots/ur5/ur5_robot.urdf")
        .replace("panda_link0", "base_link")
        .replace("panda_hand", "wrist_1_link")
        .replace("task = \"pose\"", "task = \"planar\"")
        .replace("orientation = [3.141592653589793, 0.0, 0.0]\n", "")
        .replace("point = [0.4, 0.0, 0.45]", "point = [0.4, 0.0]")
        .replace(
            "q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]",
            "q = [0.0, -1.2, 1.6, -1.9]",
        );
    let e = error(&four);
    assert!(
        e.contains("field `arm`") && e.contains("not built in"),
        "{e}"
    );
}

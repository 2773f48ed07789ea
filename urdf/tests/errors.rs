//! Every bad URDF gets one line that names the element and the reason.
use armloop_urdf::{parse, Selection};

const GOOD: &str = include_str!("../../robots/two_link/two_link.urdf");

fn sel(base: &str, tip: &str) -> Selection {
    Selection {
        base: base.into(),
        tip: tip.into(),
        tool: None,
        locks: Vec::new(),
    }
}

fn error(text: &str, s: &Selection) -> String {
    let e = parse("arm.urdf", text, s).expect_err("must be refused");
    let line = e.to_string();
    assert!(!line.contains('\n'), "one line: {line}");
    line
}

#[test]
fn the_good_file_reads() {
    let arm = parse("arm.urdf", GOOD, &sel("base", "tip")).unwrap();
    assert_eq!(arm.dof(), 2);
    assert_eq!(arm.joints[1].links, vec!["link2", "tip"]);
    assert_eq!(arm.tip.pos, [5.0, 0.0, 0.0]);
}

#[test]
fn missing_inertial() {
    let text = GOOD.replacen(
        "<inertial>\n      <origin xyz=\"1 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"2\"/>\n      <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>\n    </inertial>",
        "",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<link name=\"link1\">") && e.contains("no <inertial>"),
        "{e}"
    );
}

#[test]
fn floating_and_planar_joints() {
    for kind in ["floating", "planar"] {
        let text = GOOD.replacen(
            "name=\"joint2\" type=\"continuous\"",
            &format!("name=\"joint2\" type=\"{kind}\""),
            1,
        );
        let e = error(&text, &sel("base", "tip"));
        assert!(
            e.contains("<joint name=\"joint2\">") && e.contains(kind),
            "{e}"
        );
    }
}

#[test]
fn closed_loop() {
    let text = GOOD.replacen(
        "<link name=\"tip\"/>",
        "<link name=\"tip\"/>\n  <joint name=\"back\" type=\"fixed\"><parent link=\"base\"/><child link=\"link2\"/></joint>",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<joint name=\"back\">") && e.contains("loop"),
        "{e}"
    );
}

#[test]
fn unknown_link_and_tip_not_below_base() {
    let e = error(GOOD, &sel("base", "hand"));
    assert!(e.contains("unknown tip link `hand`"), "{e}");
    let e = error(GOOD, &sel("nowhere", "tip"));
    assert!(e.contains("unknown base link `nowhere`"), "{e}");
    let e = error(GOOD, &sel("link2", "link1"));
    assert!(
        e.contains("<link name=\"link1\">") && e.contains("not below the base"),
        "{e}"
    );
    let text = GOOD.replacen("<child link=\"link2\"/>", "<child link=\"link9\"/>", 1);
    let e = error(&text, &sel("base", "tip"));
    assert!(e.contains("unknown link `link9`"), "{e}");
}

#[test]
fn mass_not_positive() {
    for m in ["0", "-1"] {
        let text = GOOD.replacen("<mass value=\"1\"/>", &format!("<mass value=\"{m}\"/>"), 1);
        let e = error(&text, &sel("base", "tip"));
        assert!(
            e.contains("<link name=\"link2\">") && e.contains("must be positive"),
            "{e}"
        );
    }
}

#[test]
fn inertia_not_positive_definite() {
    let text = GOOD.replacen(
        "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>",
        "<inertia ixx=\"1\" ixy=\"2\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<link name=\"link1\">") && e.contains("not positive definite"),
        "{e}"
    );
}

#[test]
fn bad_limits_and_not_xml() {
    let text = GOOD.replacen(
        "<limit effort=\"1e6\" velocity=\"1e3\"/>",
        "<limit effort=\"0\" velocity=\"1e3\"/>",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<joint name=\"joint1\">") && e.contains("effort"),
        "{e}"
    );
    let e = error(
        "<robot name=\"x\"><link name=\"a\"></robot>",
        &sel("a", "a"),
    );
    assert!(e.starts_with("arm.urdf: not well-formed XML"), "{e}");
}

#[test]
fn generated_rust_writes_every_float_exactly() {
    let arm = parse("arm.urdf", GOOD, &sel("base", "tip")).unwrap();
    let src = arm.to_rust([0.0, -9.81, 0.0]);
    assert!(src.contains("pub const JOINTS: [JointSpec<f64>; 2]"));
    assert!(src.contains("mass: 2.0,") && src.contains("pos: [5.0, 0.0, 0.0]"));
    assert!(src.contains("lower: f64::NEG_INFINITY"));
    assert!(src.contains("pub const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];"));
}

#[test]
fn a_continuous_joint_may_leave_out_its_limit_and_a_revolute_one_may_not() {
    let text = GOOD.replacen("<limit effort=\"1e6\" velocity=\"1e3\"/>", "", 1);
    let arm = parse("arm.urdf", &text, &sel("base", "tip")).unwrap();
    assert_eq!(arm.joints[0].spec.limits.effort, f64::INFINITY);
    assert_eq!(arm.joints[1].spec.limits.effort, 1e6);
    let revolute = text.replacen(
        "name=\"joint1\" type=\"continuous\"",
        "name=\"joint1\" type=\"revolute\"",
        1,
    );
    let e = error(&revolute, &sel("base", "tip"));
    assert!(
        e.contains("<joint name=\"joint1\">") && e.contains("needs <limit>"),
        "{e}"
    );
}

//! Every bad URDF gets one line that names the element and the reason.
use armloop_urdf::{parse, Selection};

const GOOD: &str = include_str!("../../../robots/two_link/two_link.urdf");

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

#[test]
fn a_link_or_joint_name_given_twice_is_refused_naming_both_lines() {
    let text = GOOD.replacen(
        "<link name=\"tip\"/>",
        "<link name=\"tip\"/>\n  <link name=\"link1\"/>",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<link name=\"link1\">") && e.contains("given twice (first at line 16)"),
        "{e}"
    );
    let text = GOOD.replacen(
        "<link name=\"tip\"/>",
        "<link name=\"tip\"/>\n  <link name=\"x\"/>\n  <joint name=\"joint2\" type=\"fixed\"><parent link=\"tip\"/><child link=\"x\"/></joint>",
        1,
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(
        e.contains("<joint name=\"joint2\">") && e.contains("given twice"),
        "{e}"
    );
}

#[test]
fn numbers_beyond_physical_bounds_are_refused_naming_the_element() {
    let cases = [
        (
            "<mass value=\"1\"/>",
            "<mass value=\"1e308\"/>",
            "link2",
            "mass",
        ),
        (
            "<limit effort=\"1e6\" velocity=\"1e3\"/>",
            "<limit effort=\"1e308\" velocity=\"1e3\"/>",
            "joint1",
            "effort",
        ),
        (
            "<limit effort=\"1e6\" velocity=\"1e3\"/>",
            "<limit effort=\"1e6\" velocity=\"1e308\"/>",
            "joint1",
            "velocity",
        ),
        (
            "<origin xyz=\"1 0 0\" rpy=\"0 0 0\"/>\n    <axis",
            "<origin xyz=\"1e308 0 0\" rpy=\"0 0 0\"/>\n    <axis",
            "joint2",
            "xyz",
        ),
        (
            "<origin xyz=\"1 0 0\" rpy=\"0 0 0\"/>\n    <axis",
            "<origin xyz=\"1 0 0\" rpy=\"0 1e308 0\"/>\n    <axis",
            "joint2",
            "rpy",
        ),
        (
            "<origin xyz=\"1 0 0\" rpy=\"0 0 0\"/>\n    <axis",
            "<origin xyz=\"1 0 0\" rpy=\"0 inf 0\"/>\n    <axis",
            "joint2",
            "finite",
        ),
        (
            "<mass value=\"1\"/>\n      <inertia ixx=\"0\"",
            "<mass value=\"1\"/>\n      <inertia ixx=\"1e300\"",
            "link2",
            "inertia",
        ),
    ];
    for (from, to, name, word) in cases {
        assert!(GOOD.contains(from), "{from}");
        let text = GOOD.replacen(from, to, 1);
        let e = error(&text, &sel("base", "tip"));
        assert!(
            e.contains(&format!("name=\"{name}\"")) && e.contains(word),
            "{to}: {e}"
        );
    }
}

#[test]
fn principal_moments_that_break_the_triangle_inequality_are_refused() {
    let bad = GOOD.replacen(
        "<inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/>\n    </inertial>\n  </link>\n  <joint name=\"joint2\"",
        "<inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"5\"/>\n    </inertial>\n  </link>\n  <joint name=\"joint2\"",
        1,
    );
    assert_ne!(bad, GOOD);
    let e = error(&bad, &sel("base", "tip"));
    assert!(
        e.contains("<link name=\"link1\">") && e.contains("triangle inequality"),
        "{e}"
    );
    // (1, 1, 2) is a thin disc's limit, a body; so is the same tensor rotated.
    let ok = bad.replacen("izz=\"5\"", "izz=\"2\"", 1);
    parse("arm.urdf", &ok, &sel("base", "tip")).unwrap();
}

#[test]
fn fifty_thousand_joints_are_read_and_a_deep_body_does_not_overflow_the_stack() {
    // The reader is linear (benches/urdf_load.rs has the figures); here: it finishes, and the
    // arm of 50 000 joints is read in full.
    let text = armloop_urdf::synthetic::chain(50_000);
    let arm = parse("long.urdf", &text, &sel("l0", "l50000")).unwrap();
    assert_eq!(arm.dof(), 50_000);
    // The same links held by fixed joints below a 2-joint arm: one body of 49 998 links,
    // merged without recursion.
    let fixed = text
        .replace("type=\"revolute\"", "type=\"fixed\"")
        .replacen("type=\"fixed\"", "type=\"revolute\"", 2);
    let arm = parse("long.urdf", &fixed, &sel("l0", "l2")).unwrap();
    assert_eq!(arm.dof(), 2);
    assert_eq!(arm.joints[1].links.len(), 49_999);
    assert!((arm.joints[1].spec.mass - 49_999.0).abs() < 1e-6);
}

#[test]
fn a_hundred_thousand_nested_elements_are_refused_with_one_line() {
    let text = armloop_urdf::synthetic::nested(100_000);
    let e = error(&text, &sel("base", "tip"));
    assert!(e.contains("unknown base link `base`"), "{e}");
}

#[test]
fn a_dtd_with_entities_is_refused() {
    let text = format!(
        "<?xml version=\"1.0\"?><!DOCTYPE r [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;\">]>{}",
        GOOD.trim_start_matches("<?xml version=\"1.0\"?>")
    );
    let e = error(&text, &sel("base", "tip"));
    assert!(e.contains("not well-formed XML"), "{e}");
}

#[test]
fn a_fifo_a_device_and_a_directory_are_refused_as_urdf_files() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("arm.urdf");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for (p, what) in [
        (fifo.as_path(), "a FIFO"),
        (std::path::Path::new("/dev/zero"), "a character device"),
        (dir.path(), "a directory"),
    ] {
        let e = armloop_urdf::load(p, &sel("base", "tip"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(what) && e.contains("not a regular file"), "{e}");
    }
}

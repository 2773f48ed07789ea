//! The model MuJoCo compiles, prepared as text: an MJCF file, a URDF, or the paper's 2-link
//! arm written out as MJCF. Pure text work (no MuJoCo), so that it is tested everywhere.
//!
//! What each kind of input gets:
//!
//! | input | welded joints | task frame | contact scene | dropped |
//! |---|---|---|---|---|
//! | MJCF | `<joint>` removed (the body keeps its pose at q = 0) | a `<site>` in the task body | geoms in the base body, a sphere at the site | `<actuator>`, `<keyframe>`, the `<equality>`s and `<tendon>`s of welded joints |
//! | URDF | `type="fixed"` | a massless link on a fixed joint | a collision box on the base link, a sphere on the task link | every mesh geometry (MuJoCo cannot find `package://` files) |
//! | 2-link | none | a body at the tip | as MJCF | nothing |
//!
//! Every name and value written is escaped ([`escape`]); numbers are written in Rust's
//! shortest round-trip form, so MuJoCo reads back exactly the f64 given. A URDF gets
//! `<mujoco><compiler fusestatic="false" inertiafromgeom="false"/></mujoco>`: its links stay
//! bodies (the task body among them) and no geometry adds mass the URDF does not have.
use crate::config::{Contact, ModelSource, TASK_FRAME};
use crate::error::SourceError;
use armloop_shared::spatial::Placement;
use std::fmt::Write as _;

/// The body or site that carries the task frame in the prepared model.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TaskObject {
    /// A site (MJCF, 2-link).
    Site(String),
    /// A body (URDF: a link on a fixed joint).
    Body(String),
}

/// A model ready for MuJoCo's compiler.
#[derive(Clone, Debug, PartialEq)]
pub struct Prepared {
    /// The XML text.
    pub xml: String,
    /// Where the task frame is.
    pub task: TaskObject,
    /// Geometry elements dropped (URDF meshes MuJoCo cannot load), for the note.
    pub dropped_meshes: usize,
}

/// What the preparation needs besides the text.
#[derive(Clone, Debug)]
pub struct Edits<'a> {
    /// Joints to weld (every joint the chain does not drive).
    pub weld: &'a [String],
    /// The body carrying the task frame.
    pub body: &'a str,
    /// The task frame in that body.
    pub site: &'a Placement<f64>,
    /// The base body (the contact scene is fixed to it).
    pub base: &'a str,
    /// The contact scene.
    pub contact: Option<&'a Contact>,
}

/// Escapes text for an XML attribute value or character data.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Numbers as MJCF and URDF lists (`"0.1 0 -9.81"`), shortest round-trip.
pub(crate) fn numbers(v: &[f64]) -> String {
    let mut s = String::new();
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{x}");
    }
    s
}

/// The unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method: the largest of
/// the four candidates, so no division by a small number).
pub(crate) fn quaternion(p: &Placement<f64>) -> [f64; 4] {
    let r = |i: usize, j: usize| p.rot[(i, j)];
    let t = r(0, 0) + r(1, 1) + r(2, 2);
    let q = if t >= r(0, 0).max(r(1, 1)).max(r(2, 2)) {
        let s = (1.0 + t).sqrt() * 2.0;
        [
            s / 4.0,
            (r(2, 1) - r(1, 2)) / s,
            (r(0, 2) - r(2, 0)) / s,
            (r(1, 0) - r(0, 1)) / s,
        ]
    } else if r(0, 0) >= r(1, 1) && r(0, 0) >= r(2, 2) {
        let s = (1.0 + r(0, 0) - r(1, 1) - r(2, 2)).sqrt() * 2.0;
        [
            (r(2, 1) - r(1, 2)) / s,
            s / 4.0,
            (r(0, 1) + r(1, 0)) / s,
            (r(0, 2) + r(2, 0)) / s,
        ]
    } else if r(1, 1) >= r(2, 2) {
        let s = (1.0 + r(1, 1) - r(0, 0) - r(2, 2)).sqrt() * 2.0;
        [
            (r(0, 2) - r(2, 0)) / s,
            (r(0, 1) + r(1, 0)) / s,
            s / 4.0,
            (r(1, 2) + r(2, 1)) / s,
        ]
    } else {
        let s = (1.0 + r(2, 2) - r(0, 0) - r(1, 1)).sqrt() * 2.0;
        [
            (r(1, 0) - r(0, 1)) / s,
            (r(0, 2) + r(2, 0)) / s,
            (r(1, 2) + r(2, 1)) / s,
            s / 4.0,
        ]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Fixed-axis roll, pitch, yaw of a rotation (R = Rz(y) Ry(p) Rx(r)), as URDF writes them.
pub(crate) fn rpy(p: &Placement<f64>) -> [f64; 3] {
    let r = |i: usize, j: usize| p.rot[(i, j)];
    let pitch = (-r(2, 0)).atan2((r(0, 0) * r(0, 0) + r(1, 0) * r(1, 0)).sqrt());
    if (r(0, 0) * r(0, 0) + r(1, 0) * r(1, 0)).sqrt() < 1e-12 {
        // Gimbal lock: the yaw is taken as 0.
        [r(0, 1).atan2(r(1, 1)) * pitch.signum(), pitch, 0.0]
    } else {
        [r(2, 1).atan2(r(2, 2)), pitch, r(1, 0).atan2(r(0, 0))]
    }
}

/// The mesh geometries (`<visual>` and `<collision>` with a `<mesh>`) a URDF has, which
/// [`prepare`] drops: MuJoCo cannot load `package://` files. 0 for anything else.
pub fn urdf_meshes(source: &ModelSource) -> usize {
    let ModelSource::Urdf(text) = source else {
        return 0;
    };
    let Ok(doc) = roxmltree::Document::parse(text) else {
        return 0;
    };
    doc.descendants()
        .filter(|n| n.has_tag_name("visual") || n.has_tag_name("collision"))
        .filter(|n| {
            n.descendants().any(|g| {
                g.has_tag_name("mesh")
                    && g.parent_element()
                        .is_some_and(|p| p.has_tag_name("geometry"))
            })
        })
        .count()
}

/// Prepares `source` for MuJoCo with `edits`.
pub fn prepare(source: &ModelSource, edits: &Edits<'_>) -> Result<Prepared, SourceError> {
    match source {
        ModelSource::Mjcf(text) => mjcf(text, edits),
        ModelSource::Urdf(text) => urdf(text, edits),
        ModelSource::TwoLink(arm) => {
            let text = crate::two_link::mjcf(arm);
            mjcf(&text, edits)
        }
    }
}

/// The deepest nesting of elements accepted: the writer recurses once per level (a robot's
/// model nests one body per joint; the Panda's MJCF is 14 deep).
pub const MAX_DEPTH: usize = 256;

fn parse(text: &str) -> Result<roxmltree::Document<'_>, SourceError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| SourceError::Xml(e.to_string()))?;
    // Nodes are stored in document order, a parent before its children: one pass.
    let mut depth = vec![0usize; doc.descendants().count() + 1];
    for n in doc.descendants() {
        let d = n.parent().map_or(0, |p| depth[p.id().get() as usize] + 1);
        if d > MAX_DEPTH {
            return Err(SourceError::Xml(format!(
                "elements nested deeper than {MAX_DEPTH}"
            )));
        }
        depth[n.id().get() as usize] = d;
    }
    Ok(doc)
}

/// Writes `node` and its subtree, asking `edit` about every element: drop it, or keep it with
/// extra children appended (already escaped XML) and attributes replaced.
fn write_tree(
    node: roxmltree::Node<'_, '_>,
    out: &mut String,
    edit: &mut dyn FnMut(roxmltree::Node<'_, '_>) -> Edit,
) {
    if node.is_text() {
        out.push_str(&escape(node.text().unwrap_or("")));
        return;
    }
    if !node.is_element() {
        return;
    }
    let e = edit(node);
    if e.drop {
        return;
    }
    let name = node.tag_name().name();
    let _ = write!(out, "<{}", escape(name));
    for a in node.attributes() {
        let value = e
            .replace
            .iter()
            .find(|(k, _)| *k == a.name())
            .map_or(a.value().to_string(), |(_, v)| v.clone());
        let _ = write!(out, " {}=\"{}\"", escape(a.name()), escape(&value));
    }
    out.push('>');
    for c in node.children() {
        write_tree(c, out, edit);
    }
    out.push_str(&e.append);
    let _ = write!(out, "</{}>", escape(name));
}

#[derive(Default)]
struct Edit {
    drop: bool,
    append: String,
    replace: Vec<(&'static str, String)>,
}

impl Edit {
    fn drop() -> Self {
        Self {
            drop: true,
            ..Self::default()
        }
    }
}

fn attr_is(node: roxmltree::Node<'_, '_>, names: &[&str], set: &[String]) -> bool {
    names.iter().any(|a| {
        node.attribute(*a)
            .is_some_and(|v| set.iter().any(|s| s == v))
    })
}

/// The geoms of the contact scene for an MJCF body: the obstacle, in the base body's frame.
fn mjcf_obstacle(c: &Contact) -> String {
    format!(
        "<geom name=\"armloop_obstacle\" type=\"box\" pos=\"{}\" size=\"{}\" friction=\"{} 0.005 0.0001\" density=\"0\"/>",
        numbers(&c.pos),
        numbers(&c.half_size),
        c.friction,
    )
}

fn mjcf(text: &str, edits: &Edits<'_>) -> Result<Prepared, SourceError> {
    let doc = parse(text)?;
    let root = doc.root_element();
    if root.tag_name().name() != "mujoco" {
        return Err(SourceError::Root {
            expected: "mujoco",
            found: root.tag_name().name().to_string(),
        });
    }
    let weld = edits.weld;
    // The tendons that couple welded joints go with them, and what refers to those tendons.
    let mut tendons: Vec<String> = Vec::new();
    for t in root
        .descendants()
        .filter(|n| n.is_element() && n.parent_element().is_some_and(|p| p.has_tag_name("tendon")))
    {
        if t.descendants()
            .any(|j| j.is_element() && attr_is(j, &["joint"], weld))
        {
            if let Some(name) = t.attribute("name") {
                tendons.push(name.to_string());
            }
        }
    }
    let mut found_body = false;
    let mut found_base = false;
    let site = format!(
        "<site name=\"{TASK_FRAME}\" pos=\"{}\" quat=\"{}\"{}/>",
        numbers(edits.site.pos.as_slice()),
        numbers(&quaternion(edits.site)),
        "",
    );
    let tool = edits.contact.map(|c| {
        format!(
            "<geom name=\"armloop_tool\" type=\"sphere\" size=\"{}\" pos=\"{}\" friction=\"{} 0.005 0.0001\" density=\"0\"/>",
            c.tool_radius,
            numbers(edits.site.pos.as_slice()),
            c.friction,
        )
    });
    let mut xml = String::with_capacity(text.len() + 512);
    write_tree(root, &mut xml, &mut |n| {
        let tag = n.tag_name().name();
        let parent = n
            .parent_element()
            .map(|p| p.tag_name().name())
            .unwrap_or("");
        match tag {
            // Torques are applied directly (gear 1); states are set by armloop.
            "actuator" | "keyframe" => Edit::drop(),
            "joint" if parent == "body" && attr_is(n, &["name"], weld) => Edit::drop(),
            "freejoint" => Edit::default(),
            _ if parent == "equality" && attr_is(n, &["joint1", "joint2"], weld) => Edit::drop(),
            _ if parent == "equality" && attr_is(n, &["tendon1", "tendon2"], &tendons) => {
                Edit::drop()
            }
            _ if parent == "tendon" && attr_is(n, &["name"], &tendons) => Edit::drop(),
            "body" => {
                let mut e = Edit::default();
                if n.attribute("name") == Some(edits.body) {
                    found_body = true;
                    e.append.push_str(&site);
                    if let Some(t) = &tool {
                        e.append.push_str(t);
                    }
                }
                if n.attribute("name") == Some(edits.base) {
                    found_base = true;
                    if let Some(c) = edits.contact {
                        e.append.push_str(&mjcf_obstacle(c));
                    }
                }
                e
            }
            _ => Edit::default(),
        }
    });
    if !found_body {
        return Err(SourceError::NoBody {
            field: "body",
            name: edits.body.to_string(),
        });
    }
    if !found_base && edits.base != "world" {
        return Err(SourceError::NoBody {
            field: "base",
            name: edits.base.to_string(),
        });
    }
    if edits.base == "world" {
        if let Some(c) = edits.contact {
            // The world body is <worldbody>: the obstacle goes at its end.
            let at = xml.rfind("</worldbody>").ok_or(SourceError::NoWorldBody)?;
            xml.insert_str(at, &mjcf_obstacle(c));
        }
    }
    Ok(Prepared {
        xml,
        task: TaskObject::Site(TASK_FRAME.to_string()),
        dropped_meshes: 0,
    })
}

fn urdf(text: &str, edits: &Edits<'_>) -> Result<Prepared, SourceError> {
    let doc = parse(text)?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(SourceError::Root {
            expected: "robot",
            found: root.tag_name().name().to_string(),
        });
    }
    if !root
        .children()
        .any(|l| l.has_tag_name("link") && l.attribute("name") == Some(edits.body))
    {
        return Err(SourceError::NoBody {
            field: "body",
            name: edits.body.to_string(),
        });
    }
    let mut dropped = 0;
    let weld = edits.weld;
    let task_link = TASK_FRAME;
    let mut extra = format!(
        "<link name=\"{task_link}\">{}</link>\
         <joint name=\"{task_link}_joint\" type=\"fixed\"><parent link=\"{}\"/><child link=\"{task_link}\"/>\
         <origin xyz=\"{}\" rpy=\"{}\"/></joint>",
        edits.contact.map_or(String::new(), |c| format!(
            "<collision><geometry><sphere radius=\"{}\"/></geometry></collision>",
            c.tool_radius
        )),
        escape(edits.body),
        numbers(edits.site.pos.as_slice()),
        numbers(&rpy(edits.site)),
    );
    if let Some(c) = edits.contact {
        let size: Vec<f64> = c.half_size.iter().map(|h| 2.0 * h).collect();
        let _ = write!(
            extra,
            "<link name=\"armloop_obstacle\"><collision><geometry><box size=\"{}\"/></geometry></collision></link>\
             <joint name=\"armloop_obstacle_joint\" type=\"fixed\"><parent link=\"{}\"/><child link=\"armloop_obstacle\"/>\
             <origin xyz=\"{}\" rpy=\"0 0 0\"/></joint>",
            numbers(&size),
            escape(edits.base),
            numbers(&c.pos),
        );
    }
    extra.push_str(
        "<mujoco><compiler fusestatic=\"false\" inertiafromgeom=\"false\" discardvisual=\"true\"/></mujoco>",
    );
    let mut xml = String::with_capacity(text.len() + 512);
    write_tree(root, &mut xml, &mut |n| {
        let tag = n.tag_name().name();
        match tag {
            "visual" | "collision"
                if n.descendants().any(|g| {
                    g.has_tag_name("mesh")
                        && g.parent_element()
                            .is_some_and(|p| p.has_tag_name("geometry"))
                }) =>
            {
                dropped += 1;
                Edit::drop()
            }
            "joint"
                if n.parent_element().is_some_and(|p| p.has_tag_name("robot"))
                    && attr_is(n, &["name"], weld) =>
            {
                Edit {
                    replace: vec![("type", "fixed".to_string())],
                    ..Edit::default()
                }
            }
            "robot" => Edit {
                append: extra.clone(),
                ..Edit::default()
            },
            _ => Edit::default(),
        }
    });
    Ok(Prepared {
        xml,
        task: TaskObject::Body(task_link.to_string()),
        dropped_meshes: dropped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use armloop_shared::spatial::Placement;

    fn edits<'a>(
        weld: &'a [String],
        site: &'a Placement<f64>,
        c: Option<&'a Contact>,
    ) -> Edits<'a> {
        Edits {
            weld,
            body: "hand\"<&",
            site,
            base: "base",
            contact: c,
        }
    }

    #[test]
    fn names_and_text_that_look_like_markup_are_escaped() {
        assert_eq!(escape(r#"a"<b>&'c"#), "a&quot;&lt;b&gt;&amp;&apos;c");
        let mjcf = r#"<mujoco><worldbody><body name="base"><body name="hand&quot;&lt;&amp;"><joint name="j"/></body></body></worldbody></mujoco>"#;
        let site = Placement::identity();
        let p = prepare(&ModelSource::Mjcf(mjcf.into()), &edits(&[], &site, None)).unwrap();
        // The body's own name is written back escaped, and the result parses again.
        assert!(p.xml.contains("name=\"hand&quot;&lt;&amp;\""), "{}", p.xml);
        let doc = roxmltree::Document::parse(&p.xml).unwrap();
        assert!(doc
            .descendants()
            .any(|n| n.attribute("name") == Some("hand\"<&")));
    }

    #[test]
    fn welded_joints_and_what_couples_them_are_removed_from_an_mjcf() {
        let mjcf = r#"<mujoco><worldbody><body name="base"><body name="hand&quot;&lt;&amp;"><joint name="arm"/>
            <body name="f"><joint name="finger"/></body></body></body></worldbody>
            <tendon><fixed name="split"><joint joint="finger" coef="0.5"/></fixed></tendon>
            <equality><joint joint1="finger" joint2="arm"/><tendon tendon1="split"/></equality>
            <actuator><motor joint="arm"/></actuator><keyframe><key qpos="0 0"/></keyframe></mujoco>"#;
        let weld = vec!["finger".to_string()];
        let site = Placement::identity();
        let p = prepare(&ModelSource::Mjcf(mjcf.into()), &edits(&weld, &site, None)).unwrap();
        let doc = roxmltree::Document::parse(&p.xml).unwrap();
        let names: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("joint") && n.parent_element().unwrap().has_tag_name("body"))
            .filter_map(|n| n.attribute("name"))
            .collect();
        assert_eq!(names, ["arm"]);
        for gone in ["fixed", "actuator", "keyframe", "key", "motor"] {
            assert!(
                !doc.descendants().any(|n| n.has_tag_name(gone)),
                "{gone}: {}",
                p.xml
            );
        }
        assert_eq!(
            doc.descendants()
                .filter(|n| n
                    .parent_element()
                    .is_some_and(|e| e.has_tag_name("equality")))
                .count(),
            0
        );
        assert_eq!(p.task, TaskObject::Site(TASK_FRAME.into()));
    }

    #[test]
    fn a_urdf_loses_its_meshes_and_gains_the_task_link_and_fixed_welds() {
        let urdf = r#"<robot name="r"><link name="base"><visual><geometry><mesh filename="package://a.dae"/></geometry></visual></link>
            <link name="hand&quot;&lt;&amp;"><collision><geometry><mesh filename="b.stl"/></geometry></collision>
            <collision><geometry><box size="1 1 1"/></geometry></collision></link>
            <joint name="finger" type="prismatic"><parent link="base"/><child link="hand&quot;&lt;&amp;"/></joint></robot>"#;
        let weld = vec!["finger".to_string()];
        let site = Placement::identity();
        let c = Contact {
            pos: [0.5, 0.0, 0.1],
            half_size: [0.3, 0.3, 0.05],
            friction: 1.0,
            tool_radius: 0.01,
        };
        let p = prepare(
            &ModelSource::Urdf(urdf.into()),
            &edits(&weld, &site, Some(&c)),
        )
        .unwrap();
        assert_eq!(p.dropped_meshes, 2);
        let doc = roxmltree::Document::parse(&p.xml).unwrap();
        assert!(!doc.descendants().any(|n| n.has_tag_name("mesh")));
        // The box collision stays; the joint is fixed; the task link hangs from the hand.
        assert_eq!(
            doc.descendants().filter(|n| n.has_tag_name("box")).count(),
            2
        );
        let j = doc
            .descendants()
            .find(|n| n.attribute("name") == Some("finger"))
            .unwrap();
        assert_eq!(j.attribute("type"), Some("fixed"));
        let t = doc
            .descendants()
            .find(|n| n.attribute("name") == Some(&*format!("{TASK_FRAME}_joint")))
            .unwrap();
        let parent = t.children().find(|n| n.has_tag_name("parent")).unwrap();
        assert_eq!(parent.attribute("link"), Some("hand\"<&"));
        assert_eq!(p.task, TaskObject::Body(TASK_FRAME.into()));
    }

    #[test]
    fn a_body_that_is_not_in_the_model_is_refused_by_name() {
        let mjcf = r#"<mujoco><worldbody><body name="base"/></worldbody></mujoco>"#;
        let site = Placement::identity();
        let e = prepare(&ModelSource::Mjcf(mjcf.into()), &edits(&[], &site, None)).unwrap_err();
        assert_eq!(
            e,
            SourceError::NoBody {
                field: "body",
                name: "hand\"<&".into()
            }
        );
        let e = prepare(&ModelSource::Urdf(mjcf.into()), &edits(&[], &site, None)).unwrap_err();
        assert!(
            matches!(
                e,
                SourceError::Root {
                    expected: "robot",
                    ..
                }
            ),
            "{e:?}"
        );
    }

    #[test]
    fn a_model_nested_deeper_than_the_limit_is_refused_not_overflowed() {
        let deep = format!(
            "<mujoco><worldbody>{}{}</worldbody></mujoco>",
            "<body>".repeat(100_000),
            "</body>".repeat(100_000)
        );
        let site = Placement::identity();
        let e = prepare(&ModelSource::Mjcf(deep), &edits(&[], &site, None)).unwrap_err();
        assert!(
            matches!(e, SourceError::Xml(ref m) if m.contains("deeper than")),
            "{e:?}"
        );
    }

    #[test]
    fn quaternion_and_rpy_give_back_the_rotation() {
        let p = armloop_shared::spatial::Placement {
            rot: armloop_shared::task::rotation_exp(&armloop_shared::spatial::Vec3::new(
                0.3, -1.2, 2.9,
            )),
            pos: armloop_shared::spatial::Vec3::new(0.1, 0.2, 0.3),
        };
        let [w, x, y, z] = quaternion(&p);
        // R(q) rebuilt.
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            .to_rotation_matrix();
        assert!((r.matrix() - p.rot).amax() < 1e-14);
        let [ro, pi, ya] = rpy(&p);
        let r = nalgebra::Rotation3::from_euler_angles(ro, pi, ya);
        assert!((r.matrix() - p.rot).amax() < 1e-14);
    }
}

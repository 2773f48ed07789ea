//! URDF in, armloop chain out.
//!
//! [`load`] reads a URDF with `urdf-rs`, walks the kinematic path from a base link to a tip
//! link, and builds the [`JointSpec`]s of a [`Chain`]: fixed joints fold into the next joint's
//! origin; every link that hangs below a joint through fixed joints, or through joints that are
//! not part of the arm (locked at a stated position, 0 by default: the Panda's fingers), is
//! merged into that joint's body, so the dynamics carry everything the arm carries. The tip
//! names the task frame only; an optional tool placement follows it.
//!
//! Every bad file gets one [`UrdfError`]: one line that names the element and the reason.
//! [`UrdfArm::to_rust`] writes the chain as Rust `const`s for firmware that cannot parse XML.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

use armloop_shared::spatial::{skew, Inertia, Mat3, Placement, Vec3};
use armloop_shared::{Chain, ChainError, FrameSpec, JointKind, JointSpec, Limits};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// A URDF that cannot be used: the element (`<joint name="j">`, say, with its file and line)
/// and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UrdfError {
    /// `file:line: <element name="…">`, or the file alone.
    pub element: String,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for UrdfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.element, self.reason)
    }
}

impl std::error::Error for UrdfError {}

/// Which links and joints to take, and the tool.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// The base link: the frame the task is expressed in.
    pub base: String,
    /// The tip link: the task frame (before the tool).
    pub tip: String,
    /// The tool: the task frame's placement in the tip link (identity when `None`).
    pub tool: Option<FrameSpec<f64>>,
    /// Joints held at a position: joints that are not part of the arm (default 0), or arm
    /// joints to take out of it.
    pub locks: Vec<(String, f64)>,
}

/// One actuated joint of the arm as read.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmJoint {
    /// The URDF joint's name.
    pub name: String,
    /// The spec, bodies merged.
    pub spec: JointSpec<f64>,
    /// The links merged into its body.
    pub links: Vec<String>,
}

/// A serial arm read from a URDF.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfArm {
    /// The robot's name.
    pub robot: String,
    /// The file it came from.
    pub file: String,
    /// The base link.
    pub base: String,
    /// The tip link.
    pub tip_link: String,
    /// The actuated joints, base to tip.
    pub joints: Vec<ArmJoint>,
    /// The task frame in the last joint's frame (tip link, then the tool).
    pub tip: FrameSpec<f64>,
    /// The tip link's frame in the last joint's frame, before the tool.
    pub tip_link_frame: FrameSpec<f64>,
    /// Joints held fixed, with their positions.
    pub locked: Vec<(String, f64)>,
}

/// Gravity of a URDF arm: −z of the base, 9.81 m/s².
pub const URDF_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// The placement of a URDF `<origin xyz rpy>` (rpy: fixed-axis roll, pitch, yaw, R = Rz Ry Rx).
pub fn pose_placement(xyz: [f64; 3], rpy: [f64; 3]) -> Placement<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let rot = Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    );
    Placement {
        rot,
        pos: Vec3::new(xyz[0], xyz[1], xyz[2]),
    }
}

fn pose_of(p: &urdf_rs::Pose) -> Placement<f64> {
    pose_placement(p.xyz.0, p.rpy.0)
}

/// Line numbers of the file's `<link>` and `<joint>` elements, and whether each link has an
/// `<inertial>`, from the XML itself (urdf-rs fills a missing `<inertial>` with zeros).
struct Positions {
    file: String,
    line: HashMap<(String, String), u32>,
    has_inertial: HashMap<String, bool>,
    has_limit: HashMap<String, bool>,
}

impl Positions {
    fn read(file: &str, text: &str) -> Result<Self, UrdfError> {
        let doc = roxmltree::Document::parse(text).map_err(|e| UrdfError {
            element: file.to_string(),
            reason: format!("not well-formed XML: {e}"),
        })?;
        let mut line = HashMap::new();
        let mut has_inertial = HashMap::new();
        let mut has_limit = HashMap::new();
        for n in doc.root_element().children().filter(|n| n.is_element()) {
            let tag = n.tag_name().name();
            if tag != "link" && tag != "joint" {
                continue;
            }
            let Some(name) = n.attribute("name") else {
                continue;
            };
            let l = doc.text_pos_at(n.range().start).row;
            line.insert((tag.to_string(), name.to_string()), l);
            if tag == "link" {
                let inertial = n.children().any(|c| c.has_tag_name("inertial"));
                has_inertial.insert(name.to_string(), inertial);
            } else {
                let limit = n.children().any(|c| c.has_tag_name("limit"));
                has_limit.insert(name.to_string(), limit);
            }
        }
        Ok(Self {
            file: file.to_string(),
            line,
            has_inertial,
            has_limit,
        })
    }

    fn at(&self, tag: &str, name: &str) -> String {
        match self.line.get(&(tag.to_string(), name.to_string())) {
            Some(l) => format!("{}:{l}: <{tag} name=\"{name}\">", self.file),
            None => format!("{}: <{tag} name=\"{name}\">", self.file),
        }
    }

    fn err(&self, tag: &str, name: &str, reason: impl Into<String>) -> UrdfError {
        UrdfError {
            element: self.at(tag, name),
            reason: reason.into(),
        }
    }
}

/// Reads the arm from a URDF file.
///
/// # Errors
/// One [`UrdfError`] for: a file that cannot be read or parsed, an unknown base or tip link, a
/// tip not below the base, a closed loop (a link with two parent joints), a floating, planar
/// or spherical joint in the arm or in a body merged into it, a moving link without
/// `<inertial>`, a mass that is negative (or not positive on a link that a joint moves), an
/// inertia that is not positive definite (a zero tensor, a point mass, is accepted), a joint
/// axis of zero length, a limit with lower > upper or a velocity or effort limit that is not
/// positive.
pub fn load(path: &Path, sel: &Selection) -> Result<UrdfArm, UrdfError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError {
        element: file.clone(),
        reason: format!("cannot read: {e}"),
    })?;
    parse(&file, &text, sel)
}

/// Reads the arm from URDF text; `file` names it in errors.
pub fn parse(file: &str, text: &str, sel: &Selection) -> Result<UrdfArm, UrdfError> {
    let pos = Positions::read(file, text)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError {
        element: file.to_string(),
        reason: format!(
            "not a valid URDF: {}",
            e.to_string().lines().next().unwrap_or("")
        ),
    })?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(pos.err("joint", &j.name, format!("unknown link `{l}`")));
            }
        }
        if let Some(first) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(pos.err(
                "joint",
                &j.name,
                format!(
                    "closes a loop: link `{}` already has parent joint `{}`",
                    j.child.link, first.name
                ),
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    for (what, name) in [("base", &sel.base), ("tip", &sel.tip)] {
        if !links.contains_key(name.as_str()) {
            return Err(UrdfError {
                element: file.to_string(),
                reason: format!("unknown {what} link `{name}`"),
            });
        }
    }
    // The path from the tip up to the base.
    let mut path = Vec::new();
    let mut at = sel.tip.as_str();
    let mut steps = 0;
    while at != sel.base {
        let Some(j) = parent_joint.get(at) else {
            return Err(pos.err(
                "link",
                &sel.tip,
                format!("the tip is not below the base link `{}`", sel.base),
            ));
        };
        path.push(*j);
        at = j.parent.link.as_str();
        steps += 1;
        if steps > robot.joints.len() {
            return Err(pos.err("link", at, "closed loop in the joint tree"));
        }
    }
    path.reverse();
    let locks: HashMap<&str, f64> = sel.locks.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    for (n, _) in &sel.locks {
        if !robot.joints.iter().any(|j| &j.name == n) {
            return Err(UrdfError {
                element: file.to_string(),
                reason: format!("lock names an unknown joint `{n}`"),
            });
        }
    }
    let actuated = |j: &urdf_rs::Joint| {
        matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        ) && !locks.contains_key(j.name.as_str())
    };
    // The placement of a joint's child link in its parent link at the joint's held position.
    let held = |j: &urdf_rs::Joint| -> Result<Placement<f64>, UrdfError> {
        let origin = pose_of(&j.origin);
        let q = locks.get(j.name.as_str()).copied().unwrap_or(0.0);
        let axis = Vec3::from(j.axis.xyz.0);
        match j.joint_type {
            urdf_rs::JointType::Fixed => Ok(origin),
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let a = unit_axis(&pos, j, axis)?;
                let (s, c) = q.sin_cos();
                Ok(origin.compose(&Placement {
                    rot: armloop_shared::spatial::axis_rotation(&a, s, c),
                    pos: Vec3::zeros(),
                }))
            }
            urdf_rs::JointType::Prismatic => {
                let a = unit_axis(&pos, j, axis)?;
                Ok(origin.compose(&Placement {
                    rot: Mat3::identity(),
                    pos: a * q,
                }))
            }
            _ => Err(pos.err(
                "joint",
                &j.name,
                format!(
                    "a {} joint cannot be part of a serial arm",
                    format!("{:?}", j.joint_type).to_lowercase()
                ),
            )),
        }
    };
    let on_path: std::collections::HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();
    let mut joints: Vec<ArmJoint> = Vec::new();
    let mut acc = Placement::identity(); // from the last actuated joint frame (or base)
    let mut locked = Vec::new();
    for j in &path {
        if actuated(j) {
            let axis = unit_axis(&pos, j, Vec3::from(j.axis.xyz.0))?;
            let origin = acc.compose(&pose_of(&j.origin));
            let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
            let has_limit = pos.has_limit.get(j.name.as_str()).copied().unwrap_or(false);
            let limits = match (continuous, has_limit) {
                // A continuous joint may leave out <limit> (URDF): no limit at all.
                (true, false) => Limits::none(),
                (true, true) => Limits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    ..limit_of(j)
                },
                (false, false) => {
                    return Err(pos.err(
                        "joint",
                        &j.name,
                        "a revolute or prismatic joint needs <limit> (URDF)",
                    ))
                }
                (false, true) => limit_of(j),
            };
            if limits.lower.is_nan() || limits.upper.is_nan() || limits.lower > limits.upper {
                return Err(pos.err("joint", &j.name, "<limit> lower is above upper"));
            }
            if !(limits.velocity > 0.0 && limits.effort > 0.0) {
                return Err(pos.err("joint", &j.name, "<limit> velocity and effort must be > 0"));
            }
            let child = j.child.link.as_str();
            // The body: the child link and everything hanging below it off the path.
            let mut body = Inertia::zero();
            let mut merged = Vec::new();
            collect_body(
                child,
                &Placement::identity(),
                &links,
                &children,
                &on_path,
                &held,
                &actuated,
                &pos,
                &mut body,
                &mut merged,
                &mut locked,
                true,
            )?;
            let (mass, com, ic) = com_form(&body);
            let kind = match j.joint_type {
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Revolute,
            };
            joints.push(ArmJoint {
                name: j.name.clone(),
                spec: JointSpec {
                    kind,
                    axis: [axis[0], axis[1], axis[2]],
                    origin: FrameSpec::from_placement(&origin),
                    mass,
                    com: [com[0], com[1], com[2]],
                    inertia: [
                        ic[(0, 0)],
                        ic[(0, 1)],
                        ic[(0, 2)],
                        ic[(1, 1)],
                        ic[(1, 2)],
                        ic[(2, 2)],
                    ],
                    damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                    limits,
                },
                links: merged,
            });
            acc = Placement::identity();
        } else {
            if locks.contains_key(j.name.as_str()) {
                locked.push((j.name.clone(), locks[j.name.as_str()]));
            }
            acc = acc.compose(&held(j)?);
        }
    }
    if joints.is_empty() {
        return Err(pos.err(
            "link",
            &sel.tip,
            format!("no movable joint between `{}` and the tip", sel.base),
        ));
    }
    let tool = sel.tool.unwrap_or_else(FrameSpec::identity).placement();
    let tip = acc.compose(&tool);
    Ok(UrdfArm {
        robot: robot.name.clone(),
        file: file.to_string(),
        base: sel.base.clone(),
        tip_link: sel.tip.clone(),
        joints,
        tip: FrameSpec::from_placement(&tip),
        tip_link_frame: FrameSpec::from_placement(&acc),
        locked,
    })
}

/// A joint's `<limit>` as read.
fn limit_of(j: &urdf_rs::Joint) -> Limits<f64> {
    Limits {
        lower: j.limit.lower,
        upper: j.limit.upper,
        velocity: j.limit.velocity,
        effort: j.limit.effort,
    }
}

fn unit_axis(pos: &Positions, j: &urdf_rs::Joint, a: Vec3<f64>) -> Result<Vec3<f64>, UrdfError> {
    let n = a.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(pos.err("joint", &j.name, "<axis> has zero length"));
    }
    Ok(a / n)
}

/// (m, c, I_c) of an inertia about a frame's origin.
fn com_form(i: &Inertia<f64>) -> (f64, Vec3<f64>, Mat3<f64>) {
    if i.mass <= 0.0 {
        return (0.0, Vec3::zeros(), i.rot);
    }
    let c = i.h / i.mass;
    let sc = skew(&c);
    let ic = i.rot + sc * sc * i.mass;
    (i.mass, c, (ic + ic.transpose()) * 0.5)
}

fn positive_definite(m: &Mat3<f64>) -> bool {
    let scale = m.amax();
    if scale == 0.0 {
        return true; // a point mass
    }
    m.cholesky().is_some()
}

/// Adds the link `name` (at placement `at` in the body's joint frame) and everything hanging
/// below it off the arm's path into `body`.
#[allow(clippy::too_many_arguments)]
fn collect_body<'a>(
    name: &'a str,
    at: &Placement<f64>,
    links: &HashMap<&'a str, &'a urdf_rs::Link>,
    children: &HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    on_path: &std::collections::HashSet<&str>,
    held: &dyn Fn(&urdf_rs::Joint) -> Result<Placement<f64>, UrdfError>,
    actuated: &dyn Fn(&urdf_rs::Joint) -> bool,
    pos: &Positions,
    body: &mut Inertia<f64>,
    merged: &mut Vec<String>,
    locked: &mut Vec<(String, f64)>,
    moved_directly: bool,
) -> Result<(), UrdfError> {
    let link = links[name];
    let has = pos.has_inertial.get(name).copied().unwrap_or(false);
    if moved_directly && !has {
        return Err(pos.err(
            "link",
            name,
            "has no <inertial>, but a joint of the arm moves it",
        ));
    }
    if has {
        let inl = &link.inertial;
        let m = inl.mass.value;
        if !(m.is_finite() && m >= 0.0) || (moved_directly && m <= 0.0) {
            return Err(pos.err(
                "link",
                name,
                format!("<mass value=\"{m}\"> must be positive"),
            ));
        }
        let t = &inl.inertia;
        let ic = Mat3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        if !ic.iter().all(|x| x.is_finite()) || !positive_definite(&ic) {
            return Err(pos.err("link", name, "<inertia> is not positive definite"));
        }
        let frame = at.compose(&pose_of(&inl.origin));
        let local = Inertia::from_com(m, &Vec3::zeros(), &ic);
        *body = body.add(&frame.act_inertia(&local));
    }
    merged.push(name.to_string());
    for j in children.get(name).map(Vec::as_slice).unwrap_or(&[]) {
        if on_path.contains(j.name.as_str()) && actuated(j) {
            continue; // the next joint of the arm: its own body
        }
        if on_path.contains(j.name.as_str()) {
            // A fixed joint on the path: its child still rides on this body.
        } else if actuated(j) {
            locked.push((j.name.clone(), 0.0));
        }
        let child_at = at.compose(&held(j)?);
        collect_body(
            j.child.link.as_str(),
            &child_at,
            links,
            children,
            on_path,
            held,
            actuated,
            pos,
            body,
            merged,
            locked,
            false,
        )?;
    }
    Ok(())
}

impl UrdfArm {
    /// The number of actuated joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The specs as an array of `N`, or an error naming the joint count.
    pub fn specs<const N: usize>(&self) -> Result<[JointSpec<f64>; N], UrdfError> {
        let v: Vec<JointSpec<f64>> = self.joints.iter().map(|j| j.spec).collect();
        v.try_into().map_err(|_| UrdfError {
            element: self.file.clone(),
            reason: format!(
                "the arm has {} joints between `{}` and `{}`, not {N}",
                self.dof(),
                self.base,
                self.tip_link
            ),
        })
    }

    /// The chain of `N` joints with gravity `gravity` (base frame, m/s²).
    pub fn chain<const N: usize>(&self, gravity: [f64; 3]) -> Result<Chain<f64, N>, UrdfError> {
        Chain::new(&self.specs::<N>()?, &self.tip, gravity).map_err(|e: ChainError| UrdfError {
            element: if e.joint < self.dof() {
                format!(
                    "{}: <joint name=\"{}\">",
                    self.file, self.joints[e.joint].name
                )
            } else {
                self.file.clone()
            },
            reason: format!("{}: {}", e.field, e.reason),
        })
    }

    /// The chain as Rust source: `JOINT_NAMES`, `JOINTS`, `TIP` and `GRAVITY` consts that
    /// `Chain::new(&JOINTS, &TIP, GRAVITY)` builds, every float written so that it parses to
    /// the same bits.
    pub fn to_rust(&self, gravity: [f64; 3]) -> String {
        fn f(x: f64) -> String {
            if x == f64::INFINITY {
                "f64::INFINITY".into()
            } else if x == f64::NEG_INFINITY {
                "f64::NEG_INFINITY".into()
            } else {
                format!("{x:?}")
            }
        }
        let a3 = |a: &[f64; 3]| format!("[{}, {}, {}]", f(a[0]), f(a[1]), f(a[2]));
        let frame = |fr: &FrameSpec<f64>| {
            format!(
                "FrameSpec {{ rot: [{}, {}, {}], pos: {} }}",
                a3(&fr.rot[0]),
                a3(&fr.rot[1]),
                a3(&fr.rot[2]),
                a3(&fr.pos)
            )
        };
        let n = self.dof();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "// Generated by `armloop model {} --base {} --tip {} --rust`: the robot `{}`.\n\
             // Do not edit; regenerate from the URDF.\n\
             use armloop_shared::{{FrameSpec, JointKind, JointSpec, Limits}};\n",
            self.file, self.base, self.tip_link, self.robot
        );
        let names: Vec<String> = self
            .joints
            .iter()
            .map(|j| format!("{:?}", j.name))
            .collect();
        let _ = writeln!(s, "/// The URDF names of the joints.");
        let _ = writeln!(
            s,
            "pub const JOINT_NAMES: [&str; {n}] = [{}];\n",
            names.join(", ")
        );
        let _ = writeln!(s, "/// The joints, base to tip, bodies merged.");
        let _ = writeln!(s, "pub const JOINTS: [JointSpec<f64>; {n}] = [");
        for j in &self.joints {
            let p = &j.spec;
            let _ = writeln!(
                s,
                "    JointSpec {{\n        kind: JointKind::{:?},\n        axis: {},\n        origin: {},\n        mass: {},\n        com: {},\n        inertia: [{}],\n        damping: {},\n        limits: Limits {{ lower: {}, upper: {}, velocity: {}, effort: {} }},\n    }},",
                p.kind,
                a3(&p.axis),
                frame(&p.origin),
                f(p.mass),
                a3(&p.com),
                p.inertia.iter().map(|x| f(*x)).collect::<Vec<_>>().join(", "),
                f(p.damping),
                f(p.limits.lower),
                f(p.limits.upper),
                f(p.limits.velocity),
                f(p.limits.effort),
            );
        }
        let _ = writeln!(s, "];\n");
        let _ = writeln!(s, "/// The task frame in the last joint's frame.");
        let _ = writeln!(s, "pub const TIP: FrameSpec<f64> = {};\n", frame(&self.tip));
        let _ = writeln!(s, "/// Gravity in the base frame, m/s².");
        let _ = writeln!(s, "pub const GRAVITY: [f64; 3] = {};", a3(&gravity));
        s
    }
}

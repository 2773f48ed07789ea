#![doc = include_str!("../README.md")]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

use armloop_shared::spatial::{skew, Inertia, Mat3, Placement, Vec3};
use armloop_shared::{Chain, ChainError, FrameSpec, JointKind, JointSpec, Limits};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::Path;

pub mod synthetic;
pub mod xml;
use xml::{JointType, Where};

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

fn pose_of(p: &xml::Pose) -> Placement<f64> {
    pose_placement(p.xyz, p.rpy)
}

/// Reads the arm from a URDF file: a regular file of at most
/// [`armloop_io::read::URDF`]`.cap` bytes (a FIFO, a device or a directory is refused at once).
///
/// # Errors
/// One [`UrdfError`] for: a file that cannot be read or parsed, an unknown base or tip link, a
/// tip not below the base, a closed loop (a link with two parent joints), a floating, planar
/// or spherical joint in the arm or in a body merged into it, a moving link without
/// `<inertial>`, a mass that is negative (or not positive on a link that a joint moves), an
/// inertia that is not positive definite (a zero tensor, a point mass, is accepted) or breaks
/// the triangle inequality, a joint axis of zero length, a limit with lower > upper or a
/// velocity or effort limit that is not positive, a name given twice, a number beyond the
/// physical bounds of [`xml`].
pub fn load(path: &Path, sel: &Selection) -> Result<UrdfArm, UrdfError> {
    let file = path.display().to_string();
    let text =
        armloop_io::read::read_text(path, armloop_io::read::URDF).map_err(|e| UrdfError {
            element: file.escape_debug().to_string(),
            reason: e.reason(),
        })?;
    parse(&file, &text, sel)
}

/// Reads the arm from URDF text; `file` names it in errors (escaped there, so that the error
/// stays one line whatever the name).
pub fn parse(file: &str, text: &str, sel: &Selection) -> Result<UrdfArm, UrdfError> {
    let w = Where { file, text };
    let robot = xml::read(&w)?;
    let links: HashMap<&str, &xml::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let joint_names: HashSet<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let mut parent_joint: HashMap<&str, &xml::Joint> = HashMap::new();
    let mut children: HashMap<&str, Vec<&xml::Joint>> = HashMap::new();
    for j in &robot.joints {
        for l in [&j.parent, &j.child] {
            if !links.contains_key(l.as_str()) {
                return Err(w.err(
                    "joint",
                    &j.name,
                    j.at,
                    format!("unknown link `{}`", l.escape_debug()),
                ));
            }
        }
        if let Some(first) = parent_joint.insert(j.child.as_str(), j) {
            return Err(w.err(
                "joint",
                &j.name,
                j.at,
                format!(
                    "closes a loop: link `{}` already has parent joint `{}`",
                    j.child.escape_debug(),
                    first.name.escape_debug()
                ),
            ));
        }
        children.entry(j.parent.as_str()).or_default().push(j);
    }
    for (what, name) in [("base", &sel.base), ("tip", &sel.tip)] {
        if !links.contains_key(name.as_str()) {
            return Err(w.file_err(format!("unknown {what} link `{}`", name.escape_debug())));
        }
    }
    let link_at = |name: &str| links.get(name).map_or(0, |l| l.at);
    // The path from the tip up to the base.
    let mut path = Vec::new();
    let mut at = sel.tip.as_str();
    while at != sel.base {
        let Some(j) = parent_joint.get(at) else {
            return Err(w.err(
                "link",
                &sel.tip,
                link_at(&sel.tip),
                format!(
                    "the tip is not below the base link `{}`",
                    sel.base.escape_debug()
                ),
            ));
        };
        path.push(*j);
        at = j.parent.as_str();
        if path.len() > robot.joints.len() {
            return Err(w.err("link", at, link_at(at), "closed loop in the joint tree"));
        }
    }
    path.reverse();
    let locks: HashMap<&str, f64> = sel.locks.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    for (n, _) in &sel.locks {
        if !joint_names.contains(n.as_str()) {
            return Err(w.file_err(format!(
                "lock names an unknown joint `{}`",
                n.escape_debug()
            )));
        }
    }
    let actuated = |j: &xml::Joint| {
        matches!(
            j.kind,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic
        ) && !locks.contains_key(j.name.as_str())
    };
    // The placement of a joint's child link in its parent link at the joint's held position.
    let held = |j: &xml::Joint| -> Result<Placement<f64>, UrdfError> {
        let origin = pose_of(&j.origin);
        let q = locks.get(j.name.as_str()).copied().unwrap_or(0.0);
        let axis = Vec3::from(j.axis);
        match j.kind {
            JointType::Fixed => Ok(origin),
            JointType::Revolute | JointType::Continuous => {
                let a = unit_axis(&w, j, axis)?;
                let (s, c) = q.sin_cos();
                Ok(origin.compose(&Placement {
                    rot: armloop_shared::spatial::axis_rotation(&a, s, c),
                    pos: Vec3::zeros(),
                }))
            }
            JointType::Prismatic => {
                let a = unit_axis(&w, j, axis)?;
                Ok(origin.compose(&Placement {
                    rot: Mat3::identity(),
                    pos: a * q,
                }))
            }
            JointType::Floating | JointType::Planar => Err(w.err(
                "joint",
                &j.name,
                j.at,
                format!("a {} joint cannot be part of a serial arm", j.kind.name()),
            )),
        }
    };
    let on_path: HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();
    let mut joints: Vec<ArmJoint> = Vec::new();
    let mut acc = Placement::identity(); // from the last actuated joint frame (or base)
    let mut locked = Vec::new();
    let tree = Tree {
        w: &w,
        links: &links,
        children: &children,
        on_path: &on_path,
        held: &held,
        actuated: &actuated,
    };
    for j in &path {
        if actuated(j) {
            let axis = unit_axis(&w, j, Vec3::from(j.axis))?;
            let origin = acc.compose(&pose_of(&j.origin));
            let continuous = j.kind == JointType::Continuous;
            let limits = match (continuous, j.limit) {
                // A continuous joint may leave out <limit> (URDF): no limit at all.
                (true, None) => Limits::none(),
                (true, Some(l)) => Limits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    ..limit_of(&l)
                },
                (false, None) => {
                    return Err(w.err(
                        "joint",
                        &j.name,
                        j.at,
                        "a revolute or prismatic joint needs <limit> (URDF)",
                    ))
                }
                (false, Some(l)) => limit_of(&l),
            };
            if limits.lower.is_nan() || limits.upper.is_nan() || limits.lower > limits.upper {
                return Err(w.err("joint", &j.name, j.at, "<limit> lower is above upper"));
            }
            if !(limits.velocity > 0.0 && limits.effort > 0.0) {
                return Err(w.err(
                    "joint",
                    &j.name,
                    j.at,
                    "<limit> velocity and effort must be > 0",
                ));
            }
            // The body: the child link and everything hanging below it off the path.
            let mut body = Inertia::zero();
            let mut merged = Vec::new();
            tree.collect_body(j.child.as_str(), &mut body, &mut merged, &mut locked)?;
            let (mass, com, ic) = com_form(&body);
            let kind = match j.kind {
                JointType::Prismatic => JointKind::Prismatic,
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
                    damping: j.damping,
                    limits,
                },
                links: merged,
            });
            acc = Placement::identity();
        } else {
            if let Some(v) = locks.get(j.name.as_str()) {
                locked.push((j.name.clone(), *v));
            }
            acc = acc.compose(&held(j)?);
        }
    }
    if joints.is_empty() {
        return Err(w.err(
            "link",
            &sel.tip,
            link_at(&sel.tip),
            format!(
                "no movable joint between `{}` and the tip",
                sel.base.escape_debug()
            ),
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
fn limit_of(l: &xml::Limit) -> Limits<f64> {
    Limits {
        lower: l.lower,
        upper: l.upper,
        velocity: l.velocity,
        effort: l.effort,
    }
}

fn unit_axis(w: &Where, j: &xml::Joint, a: Vec3<f64>) -> Result<Vec3<f64>, UrdfError> {
    let n = a.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(w.err("joint", &j.name, j.at, "<axis> has zero length"));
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

/// The link tree below the arm's path, for merging bodies.
struct Tree<'a, 'b> {
    w: &'b Where<'b>,
    links: &'b HashMap<&'a str, &'a xml::Link>,
    children: &'b HashMap<&'a str, Vec<&'a xml::Joint>>,
    on_path: &'b HashSet<&'a str>,
    held: &'b dyn Fn(&xml::Joint) -> Result<Placement<f64>, UrdfError>,
    actuated: &'b dyn Fn(&xml::Joint) -> bool,
}

impl<'a> Tree<'a, '_> {
    /// Adds the link `first` (the child of an arm joint, at the joint's frame) and everything
    /// hanging below it off the arm's path into `body`: depth first, with a stack of its own
    /// (a file of 50 000 nested links must not overflow the thread's stack).
    fn collect_body(
        &self,
        first: &'a str,
        body: &mut Inertia<f64>,
        merged: &mut Vec<String>,
        locked: &mut Vec<(String, f64)>,
    ) -> Result<(), UrdfError> {
        // (link, its placement in the body's frame, moved by the arm's joint itself, the joint
        // it hangs from off the path: held, so reported as locked when it is reached).
        type Entry<'a> = (&'a str, Placement<f64>, bool, Option<&'a xml::Joint>);
        let mut stack: Vec<Entry<'a>> = vec![(first, Placement::identity(), true, None)];
        while let Some((name, at, moved_directly, via)) = stack.pop() {
            if let Some(j) = via {
                locked.push((j.name.clone(), 0.0));
            }
            let link = self.links[name];
            match &link.inertial {
                None if moved_directly => {
                    return Err(self.w.err(
                        "link",
                        name,
                        link.at,
                        "has no <inertial>, but a joint of the arm moves it",
                    ));
                }
                None => {}
                Some(inl) => {
                    let m = inl.mass;
                    if moved_directly && m <= 0.0 {
                        return Err(self.w.err(
                            "link",
                            name,
                            link.at,
                            format!("<mass value=\"{m}\"> must be positive"),
                        ));
                    }
                    let t = &inl.inertia;
                    let ic = Mat3::new(t[0], t[1], t[2], t[1], t[3], t[4], t[2], t[4], t[5]);
                    if !positive_definite(&ic) {
                        return Err(self.w.err(
                            "link",
                            name,
                            link.at,
                            "<inertia> is not positive definite",
                        ));
                    }
                    if !xml::triangle_inequality(&ic) {
                        return Err(self.w.err(
                            "link",
                            name,
                            link.at,
                            "<inertia>: its principal moments break the triangle inequality \
                             (each must be at most the sum of the other two)",
                        ));
                    }
                    let frame = at.compose(&pose_of(&inl.origin));
                    let local = Inertia::from_com(m, &Vec3::zeros(), &ic);
                    *body = body.add(&frame.act_inertia(&local));
                }
            }
            merged.push(name.to_string());
            let below = self.children.get(name).map(Vec::as_slice).unwrap_or(&[]);
            // Reversed onto the stack, so that links are merged in file order.
            for j in below.iter().rev() {
                let on_path = self.on_path.contains(j.name.as_str());
                if on_path && (self.actuated)(j) {
                    continue; // the next joint of the arm: its own body
                }
                let held_off_path = (!on_path && (self.actuated)(j)).then_some(*j);
                // A fixed joint on the path: its child still rides on this body.
                let child_at = at.compose(&(self.held)(j)?);
                stack.push((j.child.as_str(), child_at, false, held_off_path));
            }
        }
        Ok(())
    }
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
            element: self.file.escape_debug().to_string(),
            reason: format!(
                "the arm has {} joints between `{}` and `{}`, not {N}",
                self.dof(),
                self.base.escape_debug(),
                self.tip_link.escape_debug()
            ),
        })
    }

    /// The chain of `N` joints with gravity `gravity` (base frame, m/s²).
    pub fn chain<const N: usize>(&self, gravity: [f64; 3]) -> Result<Chain<f64, N>, UrdfError> {
        Chain::new(&self.specs::<N>()?, &self.tip, gravity).map_err(|e: ChainError| UrdfError {
            element: if e.joint < self.dof() {
                format!(
                    "{}: <joint name=\"{}\">",
                    self.file.escape_debug(),
                    self.joints[e.joint].name.escape_debug()
                )
            } else {
                self.file.escape_debug().to_string()
            },
            reason: format!("{}: {}", e.field, e.reason),
        })
    }

    /// The chain as Rust source: `SOURCE`, `ROBOT`, `BASE`, `TIP_LINK`, `JOINT_NAMES`,
    /// `JOINTS`, `TIP` and `GRAVITY` consts that `Chain::new(&JOINTS, &TIP, GRAVITY)` builds,
    /// every float written so that it parses to the same bits. Every string that came from the
    /// input is an escaped string literal (the output is ASCII); comments are fixed text.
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
        // Every string from the input is a string literal, escaped to ASCII (`\n`, `\"`,
        // `\u{2028}`, …): none can end a literal, and none is ever written into a comment.
        let lit = |text: &str| format!("\"{}\"", text.escape_default());
        let _ = writeln!(
            s,
            "// Generated by `armloop model --rust` from a URDF (SOURCE, ROBOT, BASE and TIP_LINK\n\
             // below say which). Do not edit; regenerate from the URDF.\n\
             use armloop_shared::{{FrameSpec, JointKind, JointSpec, Limits}};\n"
        );
        for (name, doc, value) in [
            (
                "SOURCE",
                "The URDF file this was generated from.",
                &self.file,
            ),
            ("ROBOT", "The URDF's robot name.", &self.robot),
            ("BASE", "The base link (`--base`).", &self.base),
            ("TIP_LINK", "The tip link (`--tip`).", &self.tip_link),
        ] {
            let _ = writeln!(s, "/// {doc}\npub const {name}: &str = {};\n", lit(value));
        }
        let names: Vec<String> = self.joints.iter().map(|j| lit(&j.name)).collect();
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

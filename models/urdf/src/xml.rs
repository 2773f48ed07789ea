//! The URDF elements armloop uses, read from the XML tree in one pass.
//!
//! The reader is linear in the file: roxmltree builds the tree once (without a DTD, so no
//! entity can expand), every `<link>` and `<joint>` is visited once, and a line number is
//! computed only for the element an error names. (urdf-rs, which armloop used before, is
//! quadratic: 20 000 links took 99 s.)
//!
//! Every number is checked where it is read against the bounds below, which no physical arm
//! comes near; an element that breaks one is refused with its name and line.
use crate::UrdfError;
use std::collections::HashMap;

/// Largest mass of one link, kg.
pub const MAX_MASS: f64 = 1e4;
/// Largest entry of a link's inertia tensor, kg·m².
pub const MAX_INERTIA: f64 = 1e4;
/// Largest coordinate of an `<origin xyz>`, m.
pub const MAX_OFFSET: f64 = 100.0;
/// Largest `<origin rpy>` angle, rad (2π, with room for a rounded 6.2832).
pub const MAX_ANGLE: f64 = std::f64::consts::TAU + 1e-4;
/// Largest `<limit effort>`, N·m (or N).
pub const MAX_EFFORT: f64 = 1e6;
/// Largest `<limit velocity>`, rad/s (or m/s).
pub const MAX_VELOCITY: f64 = 1e4;
/// Largest `<limit lower|upper>` magnitude, rad (or m).
pub const MAX_POSITION: f64 = 1e3;
/// Largest `<dynamics damping|friction>`.
pub const MAX_DAMPING: f64 = 1e6;

/// An `<origin>`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// m.
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
}

/// A link's `<inertial>`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// The centre of mass frame.
    pub origin: Pose,
    /// kg.
    pub mass: f64,
    /// ixx, ixy, ixz, iyy, iyz, izz about the centre of mass, kg·m².
    pub inertia: [f64; 6],
}

/// A `<link>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Its name.
    pub name: String,
    /// Its `<inertial>`, if it has one.
    pub inertial: Option<Inertial>,
    /// Byte offset of the element, for its line in errors.
    pub at: usize,
}

/// A joint's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Revolute with limits.
    Revolute,
    /// Revolute without limits.
    Continuous,
    /// Prismatic.
    Prismatic,
    /// Fixed.
    Fixed,
    /// Floating (six degrees of freedom).
    Floating,
    /// Planar (three degrees of freedom).
    Planar,
}

impl JointType {
    /// The URDF name.
    pub fn name(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Continuous => "continuous",
            JointType::Prismatic => "prismatic",
            JointType::Fixed => "fixed",
            JointType::Floating => "floating",
            JointType::Planar => "planar",
        }
    }
}

/// A joint's `<limit>`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Limit {
    /// rad or m.
    pub lower: f64,
    /// rad or m.
    pub upper: f64,
    /// N·m or N.
    pub effort: f64,
    /// rad/s or m/s.
    pub velocity: f64,
}

/// A `<joint>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Its name.
    pub name: String,
    /// Its type.
    pub kind: JointType,
    /// The child link's frame in the parent link's at q = 0.
    pub origin: Pose,
    /// The parent link.
    pub parent: String,
    /// The child link.
    pub child: String,
    /// The axis (not normalised; (1, 0, 0) when absent).
    pub axis: [f64; 3],
    /// Its `<limit>`, if it has one.
    pub limit: Option<Limit>,
    /// `<dynamics damping>`, 0 when absent.
    pub damping: f64,
    /// Byte offset of the element, for its line in errors.
    pub at: usize,
}

/// The robot: its links and joints in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// `<robot name>`.
    pub name: String,
    /// The links.
    pub links: Vec<Link>,
    /// The joints.
    pub joints: Vec<Joint>,
}

/// Names an element in errors: `file:line: <tag name="…">`, every character of the name that
/// could break the line escaped.
pub(crate) struct Where<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Where<'_> {
    /// The 1-based line of byte offset `at` (counted only for an error).
    fn line(&self, at: usize) -> usize {
        let end = at.min(self.text.len());
        1 + self.text.as_bytes()[..end]
            .iter()
            .filter(|b| **b == b'\n')
            .count()
    }

    pub(crate) fn element(&self, tag: &str, name: &str, at: Option<usize>) -> String {
        match at {
            Some(at) => format!(
                "{}:{}: <{tag} name=\"{}\">",
                self.file.escape_debug(),
                self.line(at),
                name.escape_debug()
            ),
            None => format!(
                "{}: <{tag} name=\"{}\">",
                self.file.escape_debug(),
                name.escape_debug()
            ),
        }
    }

    pub(crate) fn err(
        &self,
        tag: &str,
        name: &str,
        at: usize,
        reason: impl Into<String>,
    ) -> UrdfError {
        UrdfError {
            element: self.element(tag, name, Some(at)),
            reason: reason.into(),
        }
    }

    pub(crate) fn file_err(&self, reason: impl Into<String>) -> UrdfError {
        UrdfError {
            element: self.file.escape_debug().to_string(),
            reason: reason.into(),
        }
    }
}

/// Reads `n` numbers from an attribute (absent: `default`).
fn numbers<const K: usize>(
    w: &Where,
    node: roxmltree::Node,
    (tag, name, at): (&str, &str, usize),
    attr: &str,
    default: Option<[f64; K]>,
) -> Result<[f64; K], UrdfError> {
    let el = node.tag_name().name();
    let Some(text) = node.attribute(attr) else {
        return default.ok_or_else(|| w.err(tag, name, at, format!("<{el}> needs `{attr}`")));
    };
    let mut out = [0.0; K];
    let mut it = text.split_ascii_whitespace();
    for v in out.iter_mut() {
        let tok = it
            .next()
            .ok_or_else(|| w.err(tag, name, at, format!("<{el} {attr}> needs {K} numbers")))?;
        *v = tok.parse::<f64>().map_err(|_| {
            w.err(
                tag,
                name,
                at,
                format!("<{el} {attr}> `{}` is not a number", cut(tok)),
            )
        })?;
        if !v.is_finite() {
            return Err(w.err(tag, name, at, format!("<{el} {attr}> must be finite")));
        }
    }
    if it.next().is_some() {
        return Err(w.err(tag, name, at, format!("<{el} {attr}> needs {K} numbers")));
    }
    Ok(out)
}

/// A token from the file, cut and escaped for a one-line error.
fn cut(s: &str) -> String {
    let s: String = s.chars().take(40).collect();
    s.escape_debug().to_string()
}

fn within(
    w: &Where,
    (tag, name, at): (&str, &str, usize),
    what: &str,
    v: &[f64],
    max: f64,
    unit: &str,
) -> Result<(), UrdfError> {
    match v.iter().find(|x| x.abs() > max) {
        Some(x) => Err(w.err(
            tag,
            name,
            at,
            format!("{what} {x} is beyond the physical bound |{what}| <= {max} {unit}"),
        )),
        None => Ok(()),
    }
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn pose(w: &Where, n: Option<roxmltree::Node>, el: (&str, &str, usize)) -> Result<Pose, UrdfError> {
    let Some(n) = n else {
        return Ok(Pose::default());
    };
    let p = Pose {
        xyz: numbers(w, n, el, "xyz", Some([0.0; 3]))?,
        rpy: numbers(w, n, el, "rpy", Some([0.0; 3]))?,
    };
    within(w, el, "<origin xyz>", &p.xyz, MAX_OFFSET, "m")?;
    within(w, el, "<origin rpy>", &p.rpy, MAX_ANGLE, "rad")?;
    Ok(p)
}

/// Whether principal moments (the eigenvalues of a symmetric positive semi-definite tensor)
/// can belong to a rigid body: each at most the sum of the other two.
pub(crate) fn triangle_inequality(ic: &nalgebra::Matrix3<f64>) -> bool {
    let e = ic.symmetric_eigenvalues();
    let (a, b, c) = (e[0], e[1], e[2]);
    let tol = 1e-9 * (a.abs() + b.abs() + c.abs()) + 1e-15;
    a <= b + c + tol && b <= a + c + tol && c <= a + b + tol
}

fn inertial(w: &Where, n: roxmltree::Node, el: (&str, &str, usize)) -> Result<Inertial, UrdfError> {
    let origin = pose(w, child(n, "origin"), el)?;
    let mass =
        child(n, "mass").ok_or_else(|| w.err(el.0, el.1, el.2, "<inertial> needs <mass>"))?;
    let [mass] = numbers(w, mass, el, "value", None)?;
    if !(0.0..=MAX_MASS).contains(&mass) {
        return Err(w.err(
            el.0,
            el.1,
            el.2,
            format!(
                "<mass value=\"{mass}\"> must be positive (or 0 on a link no joint moves) \
                 and at most {MAX_MASS} kg"
            ),
        ));
    }
    let t =
        child(n, "inertia").ok_or_else(|| w.err(el.0, el.1, el.2, "<inertial> needs <inertia>"))?;
    let mut inertia = [0.0; 6];
    for (v, a) in inertia
        .iter_mut()
        .zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"])
    {
        [*v] = numbers(w, t, el, a, None)?;
    }
    within(w, el, "<inertia>", &inertia, MAX_INERTIA, "kg·m²")?;
    Ok(Inertial {
        origin,
        mass,
        inertia,
    })
}

fn joint(w: &Where, n: roxmltree::Node, name: &str, at: usize) -> Result<Joint, UrdfError> {
    let el = ("joint", name, at);
    let kind = match n.attribute("type") {
        Some("revolute") => JointType::Revolute,
        Some("continuous") => JointType::Continuous,
        Some("prismatic") => JointType::Prismatic,
        Some("fixed") => JointType::Fixed,
        Some("floating") => JointType::Floating,
        Some("planar") => JointType::Planar,
        Some(t) => return Err(w.err("joint", name, at, format!("unknown type `{}`", cut(t)))),
        None => return Err(w.err("joint", name, at, "needs a `type`")),
    };
    let link = |tag: &str| -> Result<String, UrdfError> {
        child(n, tag)
            .and_then(|c| c.attribute("link"))
            .map(str::to_string)
            .ok_or_else(|| w.err("joint", name, at, format!("needs <{tag} link=\"…\">")))
    };
    let (parent, child_link) = (link("parent")?, link("child")?);
    let axis = match child(n, "axis") {
        Some(a) => numbers(w, a, el, "xyz", Some([1.0, 0.0, 0.0]))?,
        None => [1.0, 0.0, 0.0],
    };
    let limit = match child(n, "limit") {
        Some(l) => {
            let [lower] = numbers(w, l, el, "lower", Some([0.0]))?;
            let [upper] = numbers(w, l, el, "upper", Some([0.0]))?;
            let [effort] = numbers(w, l, el, "effort", Some([0.0]))?;
            let [velocity] = numbers(w, l, el, "velocity", Some([0.0]))?;
            within(
                w,
                el,
                "<limit> lower/upper",
                &[lower, upper],
                MAX_POSITION,
                "rad or m",
            )?;
            within(w, el, "<limit effort>", &[effort], MAX_EFFORT, "N·m or N")?;
            within(
                w,
                el,
                "<limit velocity>",
                &[velocity],
                MAX_VELOCITY,
                "rad/s or m/s",
            )?;
            Some(Limit {
                lower,
                upper,
                effort,
                velocity,
            })
        }
        None => None,
    };
    let damping = match child(n, "dynamics") {
        Some(d) => {
            let [damping] = numbers(w, d, el, "damping", Some([0.0]))?;
            let [friction] = numbers(w, d, el, "friction", Some([0.0]))?;
            for (what, v) in [("damping", damping), ("friction", friction)] {
                if !(0.0..=MAX_DAMPING).contains(&v) {
                    return Err(w.err(
                        "joint",
                        name,
                        at,
                        format!("<dynamics {what}=\"{v}\"> must be in [0, {MAX_DAMPING}]"),
                    ));
                }
            }
            damping
        }
        None => 0.0,
    };
    Ok(Joint {
        name: name.to_string(),
        kind,
        origin: pose(w, child(n, "origin"), el)?,
        parent,
        child: child_link,
        axis,
        limit,
        damping,
        at,
    })
}

/// Reads the robot from URDF text.
///
/// # Errors
/// Text that is not well-formed XML (or has a DTD), a root other than `<robot>`, a `<link>` or
/// `<joint>` without a name or with a name given twice, and any element or number [`joint`]
/// and [`inertial`] refuse.
pub(crate) fn read(w: &Where) -> Result<Robot, UrdfError> {
    let doc = roxmltree::Document::parse(w.text)
        .map_err(|e| w.file_err(format!("not well-formed XML: {e}")))?;
    let root = doc.root_element();
    if !root.has_tag_name("robot") {
        return Err(w.file_err(format!(
            "not a URDF: the root element is <{}>, not <robot>",
            cut(root.tag_name().name())
        )));
    }
    let mut robot = Robot {
        name: root.attribute("name").unwrap_or("").to_string(),
        links: Vec::new(),
        joints: Vec::new(),
    };
    let mut seen: HashMap<(&str, &str), usize> = HashMap::new();
    for n in root.children().filter(|n| n.is_element()) {
        let tag = n.tag_name().name();
        if tag != "link" && tag != "joint" {
            continue; // materials, transmissions, gazebo: not read
        }
        let at = n.range().start;
        let Some(name) = n.attribute("name") else {
            return Err(UrdfError {
                element: format!("{}:{}: <{tag}>", w.file.escape_debug(), w.line(at)),
                reason: "needs a `name`".into(),
            });
        };
        if let Some(first) = seen.insert((tag, name), at) {
            return Err(w.err(
                tag,
                name,
                at,
                format!("the name is given twice (first at line {})", w.line(first)),
            ));
        }
        if tag == "link" {
            let inertial = match child(n, "inertial") {
                Some(i) => Some(inertial(w, i, ("link", name, at))?),
                None => None,
            };
            robot.links.push(Link {
                name: name.to_string(),
                inertial,
                at,
            });
        } else {
            robot.joints.push(joint(w, n, name, at)?);
        }
    }
    Ok(robot)
}

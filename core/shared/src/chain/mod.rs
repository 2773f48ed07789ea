//! A serial chain built from data: `N` revolute or prismatic joints, each carrying the merged
//! rigid body of its link, and a tip frame.
//!
//! One algorithm per file, on the notation of [`spatial`](crate::spatial), and a workspace
//! ([`ChainData`]) that holds the placements at one q for all of them:
//! [`fk`] (placements and the tip frame), [`jacobian`] (the 6×N geometric Jacobian),
//! [`bias_acceleration`] (J̇q̇), [`rnea`] (inverse dynamics, h and G), [`crba`] (M), and
//! [`forward_dynamics`] (q̈ from τ by a Cholesky solve of M). [`task`](crate::task) maps the
//! tip frame onto a task space of `D` = 2 (planar position), 3 (position) or 6 (pose)
//! dimensions.
//!
//! ```
//! use armloop_shared::{Chain, FrameSpec, JointSpec, Kinematics, SVector};
//! // A 1-joint pendulum of 1 kg at 0.5 m, swinging about z, gravity along −y.
//! let j = JointSpec::revolute([0.0, 0.0, 1.0], FrameSpec::identity(), 1.0, [0.5, 0.0, 0.0]);
//! let chain = Chain::<f64, 1>::new(&[j], &FrameSpec::translation([0.5, 0.0, 0.0]), [0.0, -9.81, 0.0]).unwrap();
//! let x: SVector<f64, 2> = chain.forward_kinematics(&SVector::<f64, 1>::new(0.0));
//! assert!((x[0] - 0.5).abs() < 1e-15);
//! ```
mod arm;
pub mod bias_acceleration;
pub mod crba;
mod data;
pub mod fk;
pub mod forward_dynamics;
pub mod jacobian;
pub mod rnea;

pub use data::ChainData;

use crate::spatial::{Inertia, Mat3, Motion, Placement, Vec3};
use crate::Real;

/// Revolute or prismatic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, rad.
    Revolute,
    /// Translation along the axis, m.
    Prismatic,
}

/// A frame given as plain arrays: rotation (row-major) and translation, so that it can be a
/// `const` in generated code.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameSpec<T> {
    /// Rotation matrix, rows.
    pub rot: [[T; 3]; 3],
    /// Translation, m.
    pub pos: [T; 3],
}

/// Position, velocity and effort limits of a joint (±∞ where there is none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<T> {
    /// Lowest position, rad or m.
    pub lower: T,
    /// Highest position, rad or m.
    pub upper: T,
    /// Speed limit, rad/s or m/s.
    pub velocity: T,
    /// Torque or force limit, N·m or N.
    pub effort: T,
}

/// One joint and the body it moves, as data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpec<T> {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: [T; 3],
    /// Placement of the joint frame in the previous joint's frame (or the base) at q = 0.
    pub origin: FrameSpec<T>,
    /// Mass of the moved body (links attached by fixed or locked joints merged in), kg.
    pub mass: T,
    /// Its centre of mass in the joint frame, m.
    pub com: [T; 3],
    /// Its inertia about the centre of mass, in the joint frame: ixx, ixy, ixz, iyy, iyz, izz.
    pub inertia: [T; 6],
    /// Viscous joint damping, N·m·s/rad.
    pub damping: T,
    /// Limits.
    pub limits: Limits<T>,
}

/// Why a chain cannot be built: the joint (N for the tip or gravity), the field and the rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChainError {
    /// Index of the joint; N for the tip and gravity.
    pub joint: usize,
    /// The field.
    pub field: &'static str,
    /// The rule it breaks.
    pub reason: &'static str,
}

impl core::fmt::Display for ChainError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "joint {}: {}: {}", self.joint, self.field, self.reason)
    }
}

impl core::error::Error for ChainError {}

/// One link of a built chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link<T: Real> {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: Vec3<T>,
    /// Placement in the parent frame at q = 0.
    pub origin: Placement<T>,
    /// Inertia of the moved body about the joint frame's origin.
    pub inertia: Inertia<T>,
    /// Viscous damping.
    pub damping: T,
    /// Limits.
    pub limits: Limits<T>,
}

/// A validated serial chain of `N` joints, its tip frame and gravity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chain<T: Real, const N: usize> {
    links: [Link<T>; N],
    tip: Placement<T>,
    gravity: Vec3<T>,
}

impl<T: Real> FrameSpec<T> {
    /// No rotation, no translation.
    pub fn identity() -> Self {
        let (o, z) = (T::one(), T::zero());
        Self {
            rot: [[o, z, z], [z, o, z], [z, z, o]],
            pos: [z; 3],
        }
    }

    /// A pure translation.
    pub fn translation(pos: [T; 3]) -> Self {
        Self {
            pos,
            ..Self::identity()
        }
    }

    /// As a placement.
    pub fn placement(&self) -> Placement<T> {
        let r = &self.rot;
        Placement {
            rot: Mat3::new(
                r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
            ),
            pos: Vec3::new(self.pos[0], self.pos[1], self.pos[2]),
        }
    }

    /// From a placement.
    pub fn from_placement(p: &Placement<T>) -> Self {
        let m = &p.rot;
        Self {
            rot: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
            pos: [p.pos[0], p.pos[1], p.pos[2]],
        }
    }
}

impl<T: Real> Limits<T> {
    /// No limits.
    pub fn none() -> Self {
        let inf = T::lit(f64::INFINITY);
        Self {
            lower: -inf,
            upper: inf,
            velocity: inf,
            effort: inf,
        }
    }
}

impl<T: Real> JointSpec<T> {
    /// A revolute joint moving a point mass `mass` at `com`, no damping, no limits.
    pub fn revolute(axis: [T; 3], origin: FrameSpec<T>, mass: T, com: [T; 3]) -> Self {
        Self {
            kind: JointKind::Revolute,
            axis,
            origin,
            mass,
            com,
            inertia: [T::zero(); 6],
            damping: T::zero(),
            limits: Limits::none(),
        }
    }

    /// The inertia tensor about the centre of mass.
    pub fn inertia_matrix(&self) -> Mat3<T> {
        let [xx, xy, xz, yy, yz, zz] = self.inertia;
        Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    /// The same spec in another scalar.
    pub fn cast<U: Real>(&self) -> JointSpec<U>
    where
        T: Real,
    {
        let c = |x: T| U::lit(x.to_f64());
        let c3 = |a: [T; 3]| a.map(c);
        JointSpec {
            kind: self.kind,
            axis: c3(self.axis),
            origin: FrameSpec {
                rot: self.origin.rot.map(c3),
                pos: c3(self.origin.pos),
            },
            mass: c(self.mass),
            com: c3(self.com),
            inertia: self.inertia.map(c),
            damping: c(self.damping),
            limits: Limits {
                lower: c(self.limits.lower),
                upper: c(self.limits.upper),
                velocity: c(self.limits.velocity),
                effort: c(self.limits.effort),
            },
        }
    }
}

fn is_rotation<T: Real>(r: &Mat3<T>) -> bool {
    let e = (r.transpose() * r - Mat3::identity()).amax();
    let tol = T::lit(1e-5);
    e.is_finite() && e < tol && r.determinant() > T::zero()
}

/// Positive semi-definite by Sylvester-like checks on a symmetric 3×3 (all principal minors ≥ 0
/// within a tolerance scaled to the tensor's size).
fn is_psd<T: Real>(m: &Mat3<T>) -> bool {
    let tol = T::lit(-1e-12) * (m.amax() + T::one());
    let d = [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
    let minors2 = [
        m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(0, 1)],
        m[(0, 0)] * m[(2, 2)] - m[(0, 2)] * m[(0, 2)],
        m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(1, 2)],
    ];
    d.iter().all(|x| *x >= tol) && minors2.iter().all(|x| *x >= tol) && m.determinant() >= tol
}

impl<T: Real, const N: usize> Chain<T, N> {
    /// Validates the joints, the tip frame (in the last joint's frame) and the gravity vector
    /// (in the base frame, m/s²), and builds the chain.
    ///
    /// # Errors
    /// A [`ChainError`] naming the joint and field: an axis that is not a unit vector, an
    /// origin whose rotation is not a rotation, a mass that is negative or not finite, an
    /// inertia that is not positive semi-definite, a negative damping, limits with
    /// lower > upper or a non-positive speed or effort limit.
    pub fn new(
        joints: &[JointSpec<T>; N],
        tip: &FrameSpec<T>,
        gravity: [T; 3],
    ) -> Result<Self, ChainError> {
        let fail = |joint, field, reason| {
            Err(ChainError {
                joint,
                field,
                reason,
            })
        };
        let finite3 = |a: &[T; 3]| a.iter().all(|x| x.is_finite());
        let mut links = [Link {
            kind: JointKind::Revolute,
            axis: Vec3::z(),
            origin: Placement::identity(),
            inertia: Inertia::zero(),
            damping: T::zero(),
            limits: Limits::none(),
        }; N];
        for (i, j) in joints.iter().enumerate() {
            let axis = Vec3::new(j.axis[0], j.axis[1], j.axis[2]);
            if !finite3(&j.axis) || (axis.norm() - T::one()).abs() > T::lit(1e-6) {
                return fail(i, "axis", "must be a unit vector");
            }
            let origin = j.origin.placement();
            if !finite3(&j.origin.pos) || !is_rotation(&origin.rot) {
                return fail(i, "origin", "must be a finite rigid transform");
            }
            if !(j.mass.is_finite() && j.mass >= T::zero()) {
                return fail(i, "mass", "must be finite and >= 0");
            }
            if !finite3(&j.com) {
                return fail(i, "com", "must be finite");
            }
            let ic = j.inertia_matrix();
            if !j.inertia.iter().all(|x| x.is_finite()) || !is_psd(&ic) {
                return fail(i, "inertia", "must be symmetric positive semi-definite");
            }
            if !(j.damping.is_finite() && j.damping >= T::zero()) {
                return fail(i, "damping", "must be finite and >= 0");
            }
            let l = &j.limits;
            if l.lower
                .partial_cmp(&l.upper)
                .is_none_or(|o| o == core::cmp::Ordering::Greater)
            {
                return fail(i, "limits", "lower must be <= upper");
            }
            if !(l.velocity > T::zero() && l.effort > T::zero()) {
                return fail(i, "limits", "velocity and effort limits must be > 0");
            }
            let com = Vec3::new(j.com[0], j.com[1], j.com[2]);
            links[i] = Link {
                kind: j.kind,
                axis: axis / axis.norm(),
                origin,
                inertia: Inertia::from_com(j.mass, &com, &ic),
                damping: j.damping,
                limits: j.limits,
            };
        }
        let tip_p = tip.placement();
        if !finite3(&tip.pos) || !is_rotation(&tip_p.rot) {
            return fail(N, "tip", "must be a finite rigid transform");
        }
        if !finite3(&gravity) {
            return fail(N, "gravity", "must be finite");
        }
        let chain = Self {
            links,
            tip: tip_p,
            gravity: Vec3::new(gravity[0], gravity[1], gravity[2]),
        };
        // The same factor the forward dynamics and the controller use.
        let m = chain.crba(&nalgebra::SVector::zeros());
        if crate::Llt::new(&m).is_none() {
            return fail(
                N,
                "mass",
                "the mass matrix at q = 0 is not positive definite",
            );
        }
        Ok(chain)
    }

    /// The links.
    pub fn links(&self) -> &[Link<T>; N] {
        &self.links
    }

    /// The tip frame in the last joint's frame.
    pub fn tip(&self) -> &Placement<T> {
        &self.tip
    }

    /// Gravity in the base frame, m/s².
    pub fn gravity_vector(&self) -> &Vec3<T> {
        &self.gravity
    }

    /// The same chain with another tip frame (a tool the controller does or does not know).
    pub fn with_tip(&self, tip: Placement<T>) -> Self {
        Self { tip, ..*self }
    }

    /// The same chain with a point mass added at the tip frame's origin (a payload).
    pub fn with_payload(&self, mass: T) -> Self {
        let mut c = *self;
        if N > 0 {
            let body = Inertia::from_com(mass, &self.tip.pos, &Mat3::zeros());
            c.links[N - 1].inertia = c.links[N - 1].inertia.add(&body);
        }
        c
    }

    /// The same chain with each joint's zero shifted by `offset` (a calibration error).
    pub fn with_joint_offsets(&self, offset: &[T; N]) -> Self {
        let mut c = *self;
        for (l, o) in c.links.iter_mut().zip(offset) {
            let m = joint_motion(l, *o);
            l.origin = l.origin.compose(&m);
        }
        c
    }

    /// The same chain in another scalar.
    pub fn cast<U: Real>(&self) -> Chain<U, N> {
        Chain {
            links: self.links.map(|l| Link {
                kind: l.kind,
                axis: l.axis.map(|x| U::lit(x.to_f64())),
                origin: l.origin.cast(),
                inertia: l.inertia.cast(),
                damping: U::lit(l.damping.to_f64()),
                limits: Limits {
                    lower: U::lit(l.limits.lower.to_f64()),
                    upper: U::lit(l.limits.upper.to_f64()),
                    velocity: U::lit(l.limits.velocity.to_f64()),
                    effort: U::lit(l.limits.effort.to_f64()),
                },
            }),
            tip: self.tip.cast(),
            gravity: self.gravity.map(|x| U::lit(x.to_f64())),
        }
    }

    /// The motion subspace S of joint i, in its own frame.
    #[inline]
    pub(crate) fn subspace(&self, i: usize) -> Motion<T> {
        let l = &self.links[i];
        match l.kind {
            JointKind::Revolute => Motion {
                lin: Vec3::zeros(),
                ang: l.axis,
            },
            JointKind::Prismatic => Motion {
                lin: l.axis,
                ang: Vec3::zeros(),
            },
        }
    }
}

impl<T: Real> Link<T> {
    /// Whether the axis is ±z (every Panda joint, half the UR5's): the fast path each
    /// algorithm takes first, with constant indices.
    #[inline]
    pub fn about_z(&self) -> bool {
        self.axis[0] == T::zero() && self.axis[1] == T::zero()
    }

    /// The axis as (k, ±1) when it is ±e_k, a principal axis of the joint frame (every Panda
    /// and UR5 joint), so that the algorithms take a column or an entry where they would
    /// multiply by the axis. Callers dispatch on k to code with constant indices (the
    /// crate's `principal!`).
    #[inline]
    pub fn principal_axis(&self) -> Option<(usize, T)> {
        let z = T::zero();
        match (self.axis[0] == z, self.axis[1] == z, self.axis[2] == z) {
            (false, true, true) => Some((0, self.axis[0])),
            (true, false, true) => Some((1, self.axis[1])),
            (true, true, false) => Some((2, self.axis[2])),
            _ => None,
        }
    }
}

/// Calls `f::<K>` for the principal axis k, so that the indices K, K + 1, K + 2 (mod 3) are
/// constants in the code each axis gets.
macro_rules! principal {
    ($k:expr, $f:ident ( $($arg:expr),* )) => {
        match $k {
            0 => $f::<_, 0>($($arg),*),
            1 => $f::<_, 1>($($arg),*),
            _ => $f::<_, 2>($($arg),*),
        }
    };
}
pub(crate) use principal;

/// The joint's own motion at position q: a rotation about, or a translation along, its axis.
#[inline]
pub(crate) fn joint_motion<T: Real>(l: &Link<T>, q: T) -> Placement<T> {
    match l.kind {
        JointKind::Revolute => {
            let (s, c) = q.sincos();
            Placement {
                rot: crate::spatial::axis_rotation(&l.axis, s, c),
                pos: Vec3::zeros(),
            }
        }
        JointKind::Prismatic => Placement {
            rot: Mat3::identity(),
            pos: l.axis * q,
        },
    }
}

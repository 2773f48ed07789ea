//! Forward kinematics: the placement of every joint frame and of the tip in the base.
use super::{joint_motion, principal, Chain, JointKind};
use crate::spatial::Mat3;
use crate::spatial::Placement;
use crate::Real;
use nalgebra::SVector;

impl<T: Real, const N: usize> Chain<T, N> {
    /// ᵖMᵢ(qᵢ) = originᵢ ∘ jointᵢ(qᵢ): each joint frame in its parent's.
    #[inline]
    pub fn local_placements(&self, q: &SVector<T, N>) -> [Placement<T>; N] {
        let mut out = [Placement::identity(); N];
        for (i, l) in self.links().iter().enumerate() {
            let o = &l.origin.rot;
            let revolute = l.kind == JointKind::Revolute;
            if revolute && l.about_z() {
                // About ±z (every Panda joint, half the UR5's), first and on its own:
                // origin · Rz(±q) turns the origin's first two columns into each other.
                let (s, c) = (q[i] * l.axis[2]).sincos();
                out[i] = Placement {
                    rot: turn_columns::<T, 2>(o, s, c),
                    pos: l.origin.pos,
                };
                continue;
            }
            if let (true, Some((k, sign))) = (revolute, l.principal_axis()) {
                // About ±x or ±y (the UR5's other joints): the same on those columns.
                let (s, c) = (q[i] * sign).sincos();
                out[i] = Placement {
                    rot: principal!(k, turn_columns(o, s, c)),
                    pos: l.origin.pos,
                };
                continue;
            }
            let j = joint_motion(l, q[i]);
            // origin ∘ joint, written out to skip the identity half of each case.
            out[i] = Placement {
                rot: o * j.rot,
                pos: o * j.pos + l.origin.pos,
            };
        }
        out
    }

    /// ⁰Mᵢ for every joint frame, from the local placements.
    #[inline]
    pub fn world_placements(&self, local: &[Placement<T>; N]) -> [Placement<T>; N] {
        let mut out = *local;
        for i in 1..N {
            out[i] = out[i - 1].compose(&local[i]);
        }
        out
    }

    /// The tip frame in the base, given the world placements of the joints.
    #[inline]
    pub fn tip_placement(&self, world: &[Placement<T>; N]) -> Placement<T> {
        match N {
            0 => *self.tip(),
            _ => world[N - 1].compose(self.tip()),
        }
    }

    /// The tip frame in the base at q.
    pub fn forward_kinematics_frame(&self, q: &SVector<T, N>) -> Placement<T> {
        let w = self.world_placements(&self.local_placements(q));
        self.tip_placement(&w)
    }
}

/// o · R_K(θ) from (sin θ, cos θ): columns K + 1 and K + 2 of o turn into each other.
#[inline(always)]
fn turn_columns<T: Real, const K: usize>(o: &Mat3<T>, s: T, c: T) -> Mat3<T> {
    let (k1, k2) = ((K + 1) % 3, (K + 2) % 3);
    let (c1, c2) = (o.column(k1).into_owned(), o.column(k2).into_owned());
    let mut rot = *o;
    rot.set_column(k1, &(c1 * c + c2 * s));
    rot.set_column(k2, &(c2 * c - c1 * s));
    rot
}

//! Forward kinematics: the placement of every joint frame and of the tip in the base.
use super::{joint_motion, Chain, JointKind};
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
            if l.kind == JointKind::Revolute && l.axis[0] == T::zero() && l.axis[1] == T::zero() {
                // About ±z (every Panda joint, half the UR5's): origin · Rz(±q) is a rotation
                // of the origin's first two columns.
                let (s, c) = (q[i] * l.axis[2]).sincos();
                let (c0, c1) = (o.column(0).into_owned(), o.column(1).into_owned());
                let mut rot = *o;
                rot.set_column(0, &(c0 * c + c1 * s));
                rot.set_column(1, &(c1 * c - c0 * s));
                out[i] = Placement {
                    rot,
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

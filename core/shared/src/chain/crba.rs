//! CRBA: the composite rigid-body algorithm for the joint-space mass matrix M(q).
//!
//! Everything is taken in the base frame (Pinocchio's `Convention::WORLD`): each body's inertia
//! is moved to the base once, the composite inertias of the subtrees are then plain sums, and
//! the motion subspaces are the columns of the base-frame Jacobian. An entry is then one
//! inner product, Mᵢⱼ = Sⱼ · (Iᶜᵢ Sᵢ) for j ≤ i, with no force carried from frame to frame as
//! the local form needs (N(N−1)/2 transforms). Only the lower triangle is computed; the upper
//! one is its mirror.
use super::{Chain, JointKind};
use crate::spatial::{Inertia, Motion, Placement};
use crate::Real;
use nalgebra::{SMatrix, SVector};

impl<T: Real, const N: usize> Chain<T, N> {
    /// Sᵢ in the base frame, about the base's origin: (p × a, a) for a revolute joint at p with
    /// axis a, (a, 0) for a prismatic one. For a joint about ±e_k the axis is a column of Rᵢ.
    #[inline]
    pub(crate) fn world_subspace(&self, i: usize, world: &Placement<T>) -> Motion<T> {
        let l = &self.links()[i];
        let r = &world.rot;
        let a = if l.about_z() {
            r.column(2).into_owned() * l.axis[2]
        } else if let Some((k, sign)) = l.principal_axis() {
            r.column(k).into_owned() * sign
        } else {
            r * l.axis
        };
        match l.kind {
            JointKind::Revolute => Motion {
                lin: world.pos.cross(&a),
                ang: a,
            },
            JointKind::Prismatic => Motion {
                lin: a,
                ang: crate::spatial::Vec3::zeros(),
            },
        }
    }

    /// M from the joint frames in the base ([`ChainData::world`](super::ChainData)).
    #[inline]
    pub fn crba_world(&self, world: &[Placement<T>; N]) -> SMatrix<T, N, N> {
        let mut s = [Motion::zero(); N];
        for (i, (si, w)) in s.iter_mut().zip(world).enumerate() {
            *si = self.world_subspace(i, w);
        }
        // One running composite, from the tip down: the subtree of joint i is its body and the
        // subtree of i + 1, all about the base's origin (no array of composites on the stack).
        let mut ic = Inertia::zero();
        let mut m = SMatrix::<T, N, N>::zeros();
        for i in (0..N).rev() {
            ic = ic.add(&world[i].act_inertia(&self.links()[i].inertia));
            let f = ic.mul_motion(&s[i]);
            for j in 0..=i {
                let mij = s[j].dot(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
        m
    }

    /// M on given local placements.
    #[inline]
    pub fn crba_on(&self, local: &[Placement<T>; N]) -> SMatrix<T, N, N> {
        self.crba_world(&self.world_placements(local))
    }

    /// M(q).
    pub fn crba(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        self.crba_on(&self.local_placements(q))
    }
}

//! CRBA: the composite rigid-body algorithm for the joint-space mass matrix M(q).
use super::Chain;
use crate::spatial::Placement;
use crate::Real;
use nalgebra::{SMatrix, SVector};

impl<T: Real, const N: usize> Chain<T, N> {
    /// M on given local placements: the composite inertia of each subtree, projected on the
    /// joint axes.
    #[inline]
    pub fn crba_on(&self, local: &[Placement<T>; N]) -> SMatrix<T, N, N> {
        let mut ic = self.links().map(|l| l.inertia);
        let mut m = SMatrix::<T, N, N>::zeros();
        for i in (0..N).rev() {
            let mut f = ic[i].mul_motion(&self.subspace(i));
            m[(i, i)] = self.subspace(i).dot(&f);
            for j in (0..i).rev() {
                f = local[j + 1].act_force(&f);
                let mij = self.subspace(j).dot(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
            if i > 0 {
                let up = local[i].act_inertia(&ic[i]);
                ic[i - 1] = ic[i - 1].add(&up);
            }
        }
        m
    }

    /// M(q).
    pub fn crba(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        self.crba_on(&self.local_placements(q))
    }
}

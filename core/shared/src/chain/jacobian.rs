//! The 6×N geometric Jacobian of the tip, in base coordinates: rows (v, ω), v the velocity of
//! the tip point.
use super::{Chain, JointKind};
use crate::spatial::{Placement, Vec3};
use crate::Real;
use nalgebra::{SMatrix, SVector};

impl<T: Real, const N: usize> Chain<T, N> {
    /// J from the world placements of the joints and the tip's position p: column i is
    /// (ωᵢ × (p − pᵢ), ωᵢ) for a revolute joint with world axis ωᵢ at pᵢ, (aᵢ, 0) for a
    /// prismatic one with world axis aᵢ.
    #[inline]
    pub fn jacobian_from(&self, world: &[Placement<T>; N], tip: &Vec3<T>) -> SMatrix<T, 6, N> {
        let mut j = SMatrix::<T, 6, N>::zeros();
        for (i, (l, w)) in self.links().iter().zip(world).enumerate() {
            let a = w.rot * l.axis;
            let (lin, ang) = match l.kind {
                JointKind::Revolute => (a.cross(&(tip - w.pos)), a),
                JointKind::Prismatic => (a, Vec3::zeros()),
            };
            for r in 0..3 {
                j[(r, i)] = lin[r];
                j[(r + 3, i)] = ang[r];
            }
        }
        j
    }

    /// J(q).
    pub fn jacobian6(&self, q: &SVector<T, N>) -> SMatrix<T, 6, N> {
        let w = self.world_placements(&self.local_placements(q));
        let tip = self.tip_placement(&w);
        self.jacobian_from(&w, &tip.pos)
    }
}

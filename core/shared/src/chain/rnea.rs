//! RNEA: the recursive Newton–Euler algorithm for inverse dynamics, τ = M q̈ + h(q, q̇).
//!
//! Gravity enters as a base acceleration of −g, so the same pass gives G(q) at q̇ = q̈ = 0 and
//! h(q, q̇) = C(q, q̇) q̇ + G(q) + D q̇ at q̈ = 0.
use super::{principal, Chain, JointKind};
use crate::spatial::{Force, Motion, Placement};
use crate::Real;
use nalgebra::SVector;

/// What one RNEA pass leaves behind besides τ: the spatial velocity and acceleration of the
/// last joint frame (the acceleration includes the base's −g).
#[derive(Clone, Copy, Debug)]
pub struct RneaPass<T: Real, const N: usize> {
    /// Joint torques, N·m (or forces, N).
    pub tau: SVector<T, N>,
    /// Velocity of the last joint frame, in its coordinates.
    pub v_last: Motion<T>,
    /// Acceleration of the last joint frame, in its coordinates.
    pub a_last: Motion<T>,
}

impl<T: Real, const N: usize> Chain<T, N> {
    /// τ = RNEA(q, q̇, q̈) on given local placements; `with_gravity` selects the base's −g.
    /// The viscous damping D q̇ is included.
    #[inline]
    pub fn rnea_on(
        &self,
        local: &[Placement<T>; N],
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
        with_gravity: bool,
    ) -> RneaPass<T, N> {
        let mut f = [Force::zero(); N];
        let mut v = Motion::zero();
        let mut a = Motion {
            lin: if with_gravity {
                -*self.gravity_vector()
            } else {
                crate::spatial::Vec3::zeros()
            },
            ang: crate::spatial::Vec3::zeros(),
        };
        for i in 0..N {
            let l = &self.links()[i];
            let (vp, ap) = (local[i].act_inv_motion(&v), local[i].act_inv_motion(&a));
            let revolute = l.kind == JointKind::Revolute;
            if revolute && l.about_z() {
                // About ±z (every Panda joint, half the UR5's), first and on its own: S =
                // (0, ±e_z), so S q̇ adds to one entry and v × S q̇ is two products per part.
                (v, a) = revolute_step::<T, 2>(vp, ap, l.axis[2] * qd[i], l.axis[2] * qdd[i]);
            } else if let (true, Some((k, sign))) = (revolute, l.principal_axis()) {
                // About ±x or ±y (the UR5's other joints): the same with those indices.
                (v, a) = principal!(k, revolute_step(vp, ap, sign * qd[i], sign * qdd[i]));
            } else {
                let s = self.subspace(i);
                let vj = s.scale(qd[i]);
                v = vp.add(&vj);
                a = ap.add(&s.scale(qdd[i])).add(&v.cross(&vj));
            }
            let inertia = &l.inertia;
            f[i] = inertia
                .mul_motion(&a)
                .add(&v.cross_force(&inertia.mul_motion(&v)));
        }
        let mut tau = SVector::<T, N>::zeros();
        for i in (0..N).rev() {
            let l = &self.links()[i];
            let revolute = l.kind == JointKind::Revolute;
            let st = if revolute && l.about_z() {
                l.axis[2] * f[i].ang[2]
            } else if let (true, Some((k, sign))) = (revolute, l.principal_axis()) {
                sign * f[i].ang[k]
            } else {
                self.subspace(i).dot(&f[i])
            };
            tau[i] = st + l.damping * qd[i];
            if i > 0 {
                let up = local[i].act_force(&f[i]);
                f[i - 1] = f[i - 1].add(&up);
            }
        }
        RneaPass {
            tau,
            v_last: v,
            a_last: a,
        }
    }

    /// τ = M(q) q̈ + h(q, q̇).
    pub fn rnea(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.rnea_on(&self.local_placements(q), qd, qdd, true).tau
    }
}

/// v = vₚ + w e_K and a = aₚ + ẇ e_K + v × w e_K for a revolute joint about e_K (w = ±q̇,
/// ẇ = ±q̈), with constant indices.
#[inline(always)]
fn revolute_step<T: Real, const K: usize>(
    vp: Motion<T>,
    ap: Motion<T>,
    w: T,
    wd: T,
) -> (Motion<T>, Motion<T>) {
    let (k1, k2) = ((K + 1) % 3, (K + 2) % 3);
    let mut v = vp;
    v.ang[K] += w;
    let mut a = ap;
    a.ang[K] += wd;
    a.lin[k1] += v.lin[k2] * w;
    a.lin[k2] -= v.lin[k1] * w;
    a.ang[k1] += v.ang[k2] * w;
    a.ang[k2] -= v.ang[k1] * w;
    (v, a)
}

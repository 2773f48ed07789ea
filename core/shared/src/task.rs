//! Task spaces, chosen by the dimension `D`: shapes live in types.
//!
//! | D | task | X | Ẋ, Ẍ | error e(Xd, X) |
//! |---|---|---|---|---|
//! | 2 | planar position | (x, y) of the tip in the base | linear | Xd − X |
//! | 3 | position | p | linear | Xd − X |
//! | 6 | pose | (p, θ), θ the rotation vector of the tip's orientation | (v, ω), (a, α) | (pd − p, log(R(θd) R(θ)ᵀ)) |
//!
//! For a pose the rates are the angular velocity and acceleration in base coordinates, as the
//! geometric Jacobian gives them, not derivatives of θ; the orientation error is the rotation
//! vector of R_d Rᵀ, which is continuous where θ itself wraps at π.
use crate::spatial::{skew, Mat3, Placement, Vec3};
use crate::Real;
use nalgebra::{SMatrix, SVector};

/// Fails to compile for a task dimension other than 2, 3 or 6.
pub const fn assert_task_dim<const D: usize>() {
    assert!(
        D == 2 || D == 3 || D == 6,
        "task dimension D must be 2, 3 or 6"
    );
}

/// exp: the rotation matrix of a rotation vector.
#[inline]
pub fn rotation_exp<T: Real>(r: &Vec3<T>) -> Mat3<T> {
    let t2 = r.norm_squared();
    if t2 < T::lit(1e-12) {
        let k = skew(r);
        // Second-order series: exact to rounding for θ² < 1e-12.
        return Mat3::identity() + k + k * k * T::lit(0.5);
    }
    // Rodrigues on the unit axis, c I + s [a]× + (1 − c) a aᵀ written out: [r]×² = r rᵀ − θ² I
    // costs an outer product, not a 3×3 product.
    let t = t2.sqrt();
    let (s, c) = t.sincos();
    crate::spatial::axis_rotation(&(r / t), s, c)
}

/// log: the rotation vector of a rotation matrix, through its unit quaternion (Shepperd's
/// method, then θ = 2 atan2(|v|, w) with w ≥ 0), accurate near 0 and near π.
#[inline]
pub fn rotation_log<T: Real>(m: &Mat3<T>) -> Vec3<T> {
    let (one, half) = (T::one(), T::lit(0.5));
    let tr = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
    let (w, x, y, z);
    if tr > m[(0, 0)] && tr > m[(1, 1)] && tr > m[(2, 2)] {
        let s = (tr + one).sqrt() * T::lit(2.0);
        w = s * T::lit(0.25);
        x = (m[(2, 1)] - m[(1, 2)]) / s;
        y = (m[(0, 2)] - m[(2, 0)]) / s;
        z = (m[(1, 0)] - m[(0, 1)]) / s;
    } else if m[(0, 0)] >= m[(1, 1)] && m[(0, 0)] >= m[(2, 2)] {
        let s = (one + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]).sqrt() * T::lit(2.0);
        w = (m[(2, 1)] - m[(1, 2)]) / s;
        x = s * T::lit(0.25);
        y = (m[(0, 1)] + m[(1, 0)]) / s;
        z = (m[(0, 2)] + m[(2, 0)]) / s;
    } else if m[(1, 1)] >= m[(2, 2)] {
        let s = (one + m[(1, 1)] - m[(0, 0)] - m[(2, 2)]).sqrt() * T::lit(2.0);
        w = (m[(0, 2)] - m[(2, 0)]) / s;
        x = (m[(0, 1)] + m[(1, 0)]) / s;
        y = s * T::lit(0.25);
        z = (m[(1, 2)] + m[(2, 1)]) / s;
    } else {
        let s = (one + m[(2, 2)] - m[(0, 0)] - m[(1, 1)]).sqrt() * T::lit(2.0);
        w = (m[(1, 0)] - m[(0, 1)]) / s;
        x = (m[(0, 2)] + m[(2, 0)]) / s;
        y = (m[(1, 2)] + m[(2, 1)]) / s;
        z = s * T::lit(0.25);
    }
    let sign = if w < T::zero() { -one } else { one };
    let v = Vec3::new(x, y, z) * sign;
    let w = w * sign;
    let n = v.norm();
    if n < T::lit(1e-12) {
        // θ ≈ 2 |v| / w for small angles.
        return v * (T::lit(2.0) / w.max(half));
    }
    v * (T::lit(2.0) * n.atan2(w) / n)
}

/// The task coordinates X of a tip placement.
#[inline]
pub fn task_point<T: Real, const D: usize>(tip: &Placement<T>) -> SVector<T, D> {
    const { assert_task_dim::<D>() };
    let mut x = SVector::<T, D>::zeros();
    for i in 0..D.min(3) {
        x[i] = tip.pos[i];
    }
    if D == 6 {
        let r = rotation_log(&tip.rot);
        for i in 0..3 {
            x[3 + i] = r[i];
        }
    }
    x
}

/// The rows of a 6-row quantity (J, J̇q̇: linear then angular) that the task uses.
#[inline]
pub fn task_rows<T: Real, const C: usize, const D: usize>(
    m: &SMatrix<T, 6, C>,
) -> SMatrix<T, D, C> {
    const { assert_task_dim::<D>() };
    SMatrix::<T, D, C>::from_fn(|r, c| m[(r, c)])
}

/// The task error e(Xd, X): Xd − X, with the orientation part of a pose taken as
/// log(R(θd) R(θ)ᵀ).
#[inline]
pub fn task_error<T: Real, const D: usize>(
    target: &SVector<T, D>,
    actual: &SVector<T, D>,
) -> SVector<T, D> {
    let mut e = target - actual;
    if D == 6 {
        let rd = rotation_exp(&Vec3::new(target[3], target[4], target[5]));
        let ra = rotation_exp(&Vec3::new(actual[3], actual[4], actual[5]));
        let eo = rotation_log(&(rd * ra.transpose()));
        for i in 0..3 {
            e[3 + i] = eo[i];
        }
    }
    e
}

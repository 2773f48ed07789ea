//! Spatial-vector notation, documented once for every algorithm on a [`Chain`](crate::Chain).
//!
//! Featherstone's spatial algebra in the Pinocchio convention (linear part first):
//!
//! - A **placement** ᵖMᵢ = (R, p) maps coordinates in frame i to its parent p: x_p = R xᵢ + p.
//! - A **motion** v = (v, ω): the linear velocity of the point at the frame's origin and the
//!   angular velocity, both in that frame's coordinates. Accelerations are motions too (spatial
//!   accelerations; the classical acceleration of the origin is a.lin + ω × v).
//! - A **force** f = (f, n): a force and the moment about the frame's origin.
//! - Motion transforms: `act_motion` takes a motion of frame i to frame p,
//!   ω_p = R ω, v_p = R v + p × ω_p; `act_inv_motion` is its inverse.
//!   Forces: n_p = R n + p × (R f), f_p = R f.
//! - Cross products: v₁ × v₂ = (ω₁ × v₂ + v₁ × ω₂, ω₁ × ω₂) on motions,
//!   v ×* f = (ω × f, ω × n + v × f) on forces.
//! - A rigid body's **inertia** about a frame's origin is (m, h = m c, I_o), with c the centre
//!   of mass and I_o = I_c − m \[c\]×² the rotational inertia about the origin. It is additive, and
//!   I v = (m v − h × ω, I_o ω + h × v).
use crate::Real;
use nalgebra::{Matrix3, Vector3};

/// 3-vector.
pub type Vec3<T> = Vector3<T>;
/// 3×3 matrix.
pub type Mat3<T> = Matrix3<T>;

/// The skew-symmetric matrix \[a\]× with \[a\]× b = a × b.
#[inline]
pub fn skew<T: Real>(a: &Vec3<T>) -> Mat3<T> {
    let z = T::zero();
    Mat3::new(z, -a[2], a[1], a[2], z, -a[0], -a[1], a[0], z)
}

/// The rotation by `angle` about the unit `axis` (Rodrigues), from (sin, cos) of the angle:
/// R = c I + s \[a\]× + (1 − c) a aᵀ, written out.
#[inline]
pub fn axis_rotation<T: Real>(axis: &Vec3<T>, sin: T, cos: T) -> Mat3<T> {
    let (x, y, z) = (axis[0], axis[1], axis[2]);
    let v = T::one() - cos;
    let (xv, yv, zv) = (x * v, y * v, z * v);
    let (xs, ys, zs) = (x * sin, y * sin, z * sin);
    Mat3::new(
        x * xv + cos,
        x * yv - zs,
        x * zv + ys,
        y * xv + zs,
        y * yv + cos,
        y * zv - xs,
        z * xv - ys,
        z * yv + xs,
        z * zv + cos,
    )
}

/// A placement (R, p) of a frame in its parent: x_parent = R x + p.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement<T: Real> {
    /// Rotation R.
    pub rot: Mat3<T>,
    /// Translation p, m.
    pub pos: Vec3<T>,
}

/// A spatial motion: linear velocity of the frame's origin and angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<T: Real> {
    /// Linear part v.
    pub lin: Vec3<T>,
    /// Angular part ω.
    pub ang: Vec3<T>,
}

/// A spatial force: force and moment about the frame's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force<T: Real> {
    /// Force f, N.
    pub lin: Vec3<T>,
    /// Moment n, N·m.
    pub ang: Vec3<T>,
}

/// A rigid body's inertia about a frame's origin: (m, h = m c, I_o).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia<T: Real> {
    /// Mass m, kg.
    pub mass: T,
    /// First moment h = m c, kg·m.
    pub h: Vec3<T>,
    /// Rotational inertia about the origin, kg·m².
    pub rot: Mat3<T>,
}

impl<T: Real> Placement<T> {
    /// The identity placement.
    pub fn identity() -> Self {
        Self {
            rot: Mat3::identity(),
            pos: Vec3::zeros(),
        }
    }

    /// self ∘ other: the placement of other's child in self's parent.
    #[inline]
    pub fn compose(&self, other: &Self) -> Self {
        Self {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// A point of the child frame in the parent frame.
    #[inline]
    pub fn act_point(&self, x: &Vec3<T>) -> Vec3<T> {
        self.rot * x + self.pos
    }

    /// A motion of the child frame in the parent frame.
    #[inline]
    pub fn act_motion(&self, m: &Motion<T>) -> Motion<T> {
        let ang = self.rot * m.ang;
        Motion {
            lin: self.rot * m.lin + self.pos.cross(&ang),
            ang,
        }
    }

    /// A motion of the parent frame in the child frame.
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion<T>) -> Motion<T> {
        let rt = self.rot.transpose();
        Motion {
            lin: rt * (m.lin - self.pos.cross(&m.ang)),
            ang: rt * m.ang,
        }
    }

    /// A force of the child frame in the parent frame.
    #[inline]
    pub fn act_force(&self, f: &Force<T>) -> Force<T> {
        let lin = self.rot * f.lin;
        Force {
            ang: self.rot * f.ang + self.pos.cross(&lin),
            lin,
        }
    }

    /// An inertia about the child frame's origin, about the parent's:
    /// I_o' = R I_o Rᵀ − \[a\]×\[p\]× − \[p\]×\[a\]× − m \[p\]×², a = R h, with
    /// \[a\]×\[p\]× = p aᵀ − (a·p) I written as outer products. The result is symmetric, so
    /// only its upper triangle is computed (R I_o first, then six rows of it times Rᵀ), and
    /// mirrored.
    #[inline]
    pub fn act_inertia(&self, i: &Inertia<T>) -> Inertia<T> {
        let r = &self.rot;
        let a = r * i.h;
        let p = &self.pos;
        let m = i.mass;
        let diag = (a.dot(p) * T::lit(2.0)) + p.norm_squared() * m;
        let ri = r * i.rot;
        let mut rot = Mat3::zeros();
        for row in 0..3 {
            for col in row..3 {
                let mut x = ri[(row, 0)] * r[(col, 0)]
                    + ri[(row, 1)] * r[(col, 1)]
                    + ri[(row, 2)] * r[(col, 2)];
                x -= p[row] * a[col] + a[row] * p[col] + m * p[row] * p[col];
                if row == col {
                    x += diag;
                }
                rot[(row, col)] = x;
                rot[(col, row)] = x;
            }
        }
        Inertia {
            mass: m,
            h: a + p * m,
            rot,
        }
    }

    /// The same placement in another scalar.
    pub fn cast<U: Real>(&self) -> Placement<U> {
        Placement {
            rot: self.rot.map(|x| U::lit(x.to_f64())),
            pos: self.pos.map(|x| U::lit(x.to_f64())),
        }
    }
}

impl<T: Real> Motion<T> {
    /// Zero motion.
    pub fn zero() -> Self {
        Self {
            lin: Vec3::zeros(),
            ang: Vec3::zeros(),
        }
    }

    /// self × other on motions.
    #[inline]
    pub fn cross(&self, o: &Motion<T>) -> Motion<T> {
        Motion {
            lin: self.ang.cross(&o.lin) + self.lin.cross(&o.ang),
            ang: self.ang.cross(&o.ang),
        }
    }

    /// self ×* f on forces.
    #[inline]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            lin: self.ang.cross(&f.lin),
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
        }
    }

    /// The motion scaled by s.
    #[inline]
    pub fn scale(&self, s: T) -> Motion<T> {
        Motion {
            lin: self.lin * s,
            ang: self.ang * s,
        }
    }

    /// The sum.
    #[inline]
    pub fn add(&self, o: &Motion<T>) -> Motion<T> {
        Motion {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }

    /// The inner product with a force (power), W.
    #[inline]
    pub fn dot(&self, f: &Force<T>) -> T {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }
}

impl<T: Real> Force<T> {
    /// Zero force.
    pub fn zero() -> Self {
        Self {
            lin: Vec3::zeros(),
            ang: Vec3::zeros(),
        }
    }

    /// The sum.
    #[inline]
    pub fn add(&self, o: &Force<T>) -> Force<T> {
        Force {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl<T: Real> Inertia<T> {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: T::zero(),
            h: Vec3::zeros(),
            rot: Mat3::zeros(),
        }
    }

    /// A body of mass m with centre of mass c and rotational inertia `about_com` about c.
    pub fn from_com(mass: T, com: &Vec3<T>, about_com: &Mat3<T>) -> Self {
        let sc = skew(com);
        Self {
            mass,
            h: com * mass,
            rot: about_com - sc * sc * mass,
        }
    }

    /// The sum of two bodies in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia<T>) -> Inertia<T> {
        Inertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            rot: self.rot + o.rot,
        }
    }

    /// I v: the momentum of the body moving with v.
    #[inline]
    pub fn mul_motion(&self, v: &Motion<T>) -> Force<T> {
        Force {
            lin: v.lin * self.mass - self.h.cross(&v.ang),
            ang: self.rot * v.ang + self.h.cross(&v.lin),
        }
    }

    /// The same inertia in another scalar.
    pub fn cast<U: Real>(&self) -> Inertia<U> {
        Inertia {
            mass: U::lit(self.mass.to_f64()),
            h: self.h.map(|x| U::lit(x.to_f64())),
            rot: self.rot.map(|x| U::lit(x.to_f64())),
        }
    }
}

//! Spatial (6D) vector algebra, after Featherstone, *Rigid Body Dynamics Algorithms* (2008),
//! chapter 2: motion and force vectors as `[angular; linear]` pairs of 3-vectors, the rigid-body
//! transforms acting on them (X and X*, §2.8), the cross products v× and v×* (§2.9, eqs. 2.31
//! and 2.32), the rigid-body spatial inertia (§2.13) and the articulated-body inertia of ABA
//! (§7.1), all in 3x3 blocks so that nothing is multiplied by a zero block.
//!
//! A motion vector is measured at the origin of the frame it is expressed in: `lin` is the
//! velocity of the body-fixed point that coincides with that origin (Featherstone's v_O), not the
//! velocity of the body's own origin or centre of mass.

use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3, Vector6};

/// A spatial motion vector (velocity, acceleration, a joint's motion subspace): angular part
/// ω and linear part v_O.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub ang: Vector3<f64>,
    pub lin: Vector3<f64>,
}

/// A spatial force vector (wrench, momentum): moment n_O about the frame's origin and force f.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub ang: Vector3<f64>,
    pub lin: Vector3<f64>,
}

impl Motion {
    pub const ZERO: Self = Self {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(ang: Vector3<f64>, lin: Vector3<f64>) -> Self {
        Self { ang, lin }
    }

    /// m × m2 (Featherstone eq. 2.31): the derivative of m2 moving with velocity m.
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            ang: self.ang.cross(&m.ang),
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        }
    }

    /// m ×* f (eq. 2.32): the derivative of force f moving with velocity m.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            lin: self.ang.cross(&f.lin),
        }
    }

    /// The scalar product m · f (power, eq. 2.7).
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.ang.dot(&f.ang) + self.lin.dot(&f.lin)
    }

    /// `[ang; lin]` as one 6-vector.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z)
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            ang: v.fixed_rows::<3>(0).into(),
            lin: v.fixed_rows::<3>(3).into(),
        }
    }
}

impl Force {
    pub const ZERO: Self = Self {
        ang: Vector3::new(0.0, 0.0, 0.0),
        lin: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(ang: Vector3<f64>, lin: Vector3<f64>) -> Self {
        Self { ang, lin }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.ang.x, self.ang.y, self.ang.z, self.lin.x, self.lin.y, self.lin.z)
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            ang: v.fixed_rows::<3>(0).into(),
            lin: v.fixed_rows::<3>(3).into(),
        }
    }
}

macro_rules! linear_ops {
    ($t:ty) => {
        impl Add for $t {
            type Output = $t;
            #[inline]
            fn add(self, o: $t) -> $t {
                Self {
                    ang: self.ang + o.ang,
                    lin: self.lin + o.lin,
                }
            }
        }
        impl Sub for $t {
            type Output = $t;
            #[inline]
            fn sub(self, o: $t) -> $t {
                Self {
                    ang: self.ang - o.ang,
                    lin: self.lin - o.lin,
                }
            }
        }
        impl AddAssign for $t {
            #[inline]
            fn add_assign(&mut self, o: $t) {
                self.ang += o.ang;
                self.lin += o.lin;
            }
        }
        impl SubAssign for $t {
            #[inline]
            fn sub_assign(&mut self, o: $t) {
                self.ang -= o.ang;
                self.lin -= o.lin;
            }
        }
        impl Neg for $t {
            type Output = $t;
            #[inline]
            fn neg(self) -> $t {
                Self {
                    ang: -self.ang,
                    lin: -self.lin,
                }
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            #[inline]
            fn mul(self, s: f64) -> $t {
                Self {
                    ang: self.ang * s,
                    lin: self.lin * s,
                }
            }
        }
    };
}
linear_ops!(Motion);
linear_ops!(Force);

/// The pose of a frame B in a frame A (Pinocchio's `aMb`): a point with coordinates x_B in B
/// has coordinates `rot x_B + pos` in A. It acts on spatial vectors like Pinocchio's SE3:
/// [`act_motion`](Self::act_motion) maps B coordinates to A coordinates (Featherstone's
/// ᴬX_B, eq. 2.24 with E = rotᵀ, r = pos), [`act_inv_motion`](Self::act_inv_motion) maps A to B
/// (ᴮX_A); the force versions are the dual transforms X* = X⁻ᵀ (eq. 2.25).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rot: Matrix3<f64>,
    pub pos: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Self = Self {
        rot: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        pos: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(rot: Matrix3<f64>, pos: Vector3<f64>) -> Self {
        Self { rot, pos }
    }

    pub fn from_isometry(x: &Isometry3<f64>) -> Self {
        Self {
            rot: x.rotation.to_rotation_matrix().into_inner(),
            pos: x.translation.vector,
        }
    }

    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = nalgebra::Rotation3::from_matrix_unchecked(self.rot);
        Isometry3::from_parts(self.pos.into(), nalgebra::UnitQuaternion::from_rotation_matrix(&r))
    }

    /// A rotation by `angle` about the unit `axis` (Rodrigues: R = cos θ 1 + sin θ a× +
    /// (1 - cos θ) a aᵀ).
    #[inline]
    pub fn rotation(axis: &Vector3<f64>, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        let (x, y, z) = (axis.x, axis.y, axis.z);
        let rot = Matrix3::new(
            c + t * x * x,
            t * x * y - s * z,
            t * x * z + s * y,
            t * x * y + s * z,
            c + t * y * y,
            t * y * z - s * x,
            t * x * z - s * y,
            t * y * z + s * x,
            c + t * z * z,
        );
        Self {
            rot,
            pos: Vector3::zeros(),
        }
    }

    pub fn translation(pos: Vector3<f64>) -> Self {
        Self {
            rot: Matrix3::identity(),
            pos,
        }
    }

    /// aMb * bMc = aMc.
    #[inline]
    pub fn compose(&self, o: &Transform) -> Transform {
        Transform {
            rot: self.rot * o.rot,
            pos: self.pos + self.rot * o.pos,
        }
    }

    pub fn inverse(&self) -> Transform {
        Transform {
            rot: self.rot.transpose(),
            pos: -self.rot.tr_mul(&self.pos),
        }
    }

    /// A point's coordinates in B to its coordinates in A.
    #[inline]
    pub fn act_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.pos
    }

    /// Motion in B coordinates to A coordinates (ᴬX_B): ω_A = R ω_B, v_A = R v_B + p × ω_A.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let ang = self.rot * m.ang;
        Motion {
            ang,
            lin: self.rot * m.lin + self.pos.cross(&ang),
        }
    }

    /// Motion in A coordinates to B coordinates (ᴮX_A): ω_B = Rᵀ ω_A, v_B = Rᵀ (v_A - p × ω_A).
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        Motion {
            ang: self.rot.tr_mul(&m.ang),
            lin: self.rot.tr_mul(&(m.lin - self.pos.cross(&m.ang))),
        }
    }

    /// Force in B coordinates to A coordinates (ᴬX*_B = (ᴮX_A)ᵀ): f_A = R f_B, n_A = R n_B + p × f_A.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rot * f.lin;
        Force {
            ang: self.rot * f.ang + self.pos.cross(&lin),
            lin,
        }
    }

    /// Force in A coordinates to B coordinates (ᴮX*_A): f_B = Rᵀ f_A, n_B = Rᵀ (n_A - p × f_A).
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        Force {
            ang: self.rot.tr_mul(&(f.ang - self.pos.cross(&f.lin))),
            lin: self.rot.tr_mul(&f.lin),
        }
    }

    /// The rigid-body inertia of a body given in B, expressed in A (ᴬX*_B I ᴮX_A, eq. 2.66):
    /// h_A = R h + m p, I_A = R I Rᵀ - h'× p× - p× h'× - m p× p× with h' = R h
    /// (the parallel-axis theorem without dividing by m, so massless bodies stay exact).
    #[inline]
    pub fn act_inertia(&self, i: &Inertia) -> Inertia {
        let hr = self.rot * i.h;
        let px = self.pos.cross_matrix();
        let hx = hr.cross_matrix();
        let irot = self.rot * i.i * self.rot.transpose();
        Inertia {
            m: i.m,
            h: hr + self.pos * i.m,
            i: irot - hx * px - px * hx - px * px * i.m,
        }
    }

    /// An articulated-body inertia given in B, expressed in A (ᴬX*_B Iᴬ ᴮX_A). Rotated
    /// blockwise, then shifted by r = p with X = [1 0; -r× 1]:
    /// A' = A + r× Bᵀ - B r× - r× D r×, B' = B + r× D, D' = D.
    #[inline]
    pub fn act_articulated(&self, ia: &ArticulatedInertia) -> ArticulatedInertia {
        let r = &self.rot;
        let a = r * ia.a * r.transpose();
        let b = r * ia.b * r.transpose();
        let d = r * ia.d * r.transpose();
        let px = self.pos.cross_matrix();
        let pxd = px * d;
        ArticulatedInertia {
            a: a + px * b.transpose() - b * px - pxd * px,
            b: b + pxd,
            d,
        }
    }

    /// ᴮX_A as a 6x6 matrix (for tests and printing, not for the algorithms).
    pub fn motion_matrix_inv(&self) -> Matrix6<f64> {
        let e = self.rot.transpose();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&e);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-e * self.pos.cross_matrix()));
        x
    }
}

/// The spatial inertia of a rigid body about its frame's origin (Featherstone eq. 2.63):
/// I = [I_O  h×; h×ᵀ  m 1], with mass m, first moment h = m c and the rotational inertia
/// I_O about the origin. Built from (and equivalent to) the ten parameters of
/// [`crate::Inertial`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub m: f64,
    pub h: Vector3<f64>,
    /// Symmetric.
    pub i: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    pub const ZERO: Self = Self {
        m: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        i: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From `[m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]` (see [`crate::Inertial::pi`]).
    #[inline]
    pub fn from_pi(p: &[f64; 10]) -> Self {
        Self {
            m: p[0],
            h: Vector3::new(p[1], p[2], p[3]),
            i: Matrix3::new(p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9]),
        }
    }

    pub fn to_pi(&self) -> [f64; 10] {
        let i = &self.i;
        [
            self.m,
            self.h.x,
            self.h.y,
            self.h.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(1, 1)],
            i[(0, 2)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// I v: n = I_O ω + h × v, f = m v - h × ω.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            ang: self.i * v.ang + self.h.cross(&v.lin),
            lin: v.lin * self.m - self.h.cross(&v.ang),
        }
    }

    /// The 6x6 matrix (for tests).
    pub fn to_matrix(&self) -> Matrix6<f64> {
        ArticulatedInertia::from(*self).to_matrix()
    }
}

impl Add for Inertia {
    type Output = Inertia;
    #[inline]
    fn add(self, o: Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }
}

impl AddAssign for Inertia {
    #[inline]
    fn add_assign(&mut self, o: Inertia) {
        self.m += o.m;
        self.h += o.h;
        self.i += o.i;
    }
}

/// A symmetric 6x6 inertia in 3x3 blocks, `[a b; bᵀ d]` acting on `[ω; v]`: the articulated-body
/// inertia Iᴬ of ABA (Featherstone §7.1), which is no longer a rigid body's (d is not m 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatedInertia {
    /// Symmetric.
    pub a: Matrix3<f64>,
    pub b: Matrix3<f64>,
    /// Symmetric.
    pub d: Matrix3<f64>,
}

impl Default for ArticulatedInertia {
    fn default() -> Self {
        Self::from(Inertia::ZERO)
    }
}

impl From<Inertia> for ArticulatedInertia {
    #[inline]
    fn from(i: Inertia) -> Self {
        Self {
            a: i.i,
            b: i.h.cross_matrix(),
            d: Matrix3::from_diagonal_element(i.m),
        }
    }
}

impl ArticulatedInertia {
    /// Iᴬ v: n = a ω + b v, f = bᵀ ω + d v.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            ang: self.a * v.ang + self.b * v.lin,
            lin: self.b.tr_mul(&v.ang) + self.d * v.lin,
        }
    }

    /// Iᴬ - u uᵀ / dd (the projection of ABA's pass 2, Table 7.1), with u = Iᴬ S as a force.
    #[inline]
    pub fn sub_outer(&self, u: &Force, dd: f64) -> Self {
        let s = 1.0 / dd;
        let us = u.ang * s;
        let fs = u.lin * s;
        Self {
            a: self.a - us * u.ang.transpose(),
            b: self.b - us * u.lin.transpose(),
            d: self.d - fs * u.lin.transpose(),
        }
    }

    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.a);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&self.b);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&self.b.transpose());
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.d);
        x
    }
}

impl AddAssign for ArticulatedInertia {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        self.a += o.a;
        self.b += o.b;
        self.d += o.d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cross6(v: &Vector6<f64>) -> Matrix6<f64> {
        // Featherstone eq. 2.31 as a matrix: [ω× 0; v× ω×].
        let w = Vector3::new(v[0], v[1], v[2]).cross_matrix();
        let l = Vector3::new(v[3], v[4], v[5]).cross_matrix();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&l);
        x
    }

    fn sample() -> (Transform, Motion, Motion, Force, Inertia) {
        let x = Transform::from_isometry(&Isometry3::new(
            Vector3::new(0.3, -0.7, 0.2),
            Vector3::new(0.4, 1.1, -0.6),
        ));
        let m = Motion::new(Vector3::new(0.1, -2.0, 0.5), Vector3::new(1.5, 0.3, -0.8));
        let m2 = Motion::new(Vector3::new(-0.6, 0.2, 1.3), Vector3::new(0.9, -1.1, 0.4));
        let f = Force::new(Vector3::new(2.0, 0.1, -0.3), Vector3::new(-1.2, 0.7, 3.0));
        let i = Inertia::from_pi(
            &crate::Inertial::from_com(
                2.5,
                Vector3::new(0.1, -0.05, 0.2),
                Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2),
            )
            .pi,
        );
        (x, m, m2, f, i)
    }

    fn close(a: &Vector6<f64>, b: &Vector6<f64>) {
        assert!((a - b).norm() < 1e-12 * (1.0 + b.norm()), "{a} vs {b}");
    }

    #[test]
    fn transforms_match_featherstone_matrices() {
        let (x, m, _, f, i) = sample();
        let xm = x.motion_matrix_inv();
        close(&x.act_inv_motion(&m).to_vector(), &(xm * m.to_vector()));
        // X* = X^-T and the inverse transforms invert.
        let xf = xm.try_inverse().unwrap().transpose();
        close(&x.act_inv_force(&f).to_vector(), &(xf * f.to_vector()));
        close(&x.act_motion(&x.act_inv_motion(&m)).to_vector(), &m.to_vector());
        close(&x.act_force(&x.act_inv_force(&f)).to_vector(), &f.to_vector());
        // Power is frame-invariant.
        let p = x.act_inv_motion(&m).dot(&x.act_inv_force(&f));
        assert!((p - m.dot(&f)).abs() < 1e-12);
        // Inertia: I_A = X^T I_B X with X = ᴮX_A, both rigid and articulated.
        let ia = xm.transpose() * i.to_matrix() * xm;
        assert!((x.act_inertia(&i).to_matrix() - ia).norm() < 1e-12);
        assert!((x.act_articulated(&i.into()).to_matrix() - ia).norm() < 1e-12);
        // aMc = aMb bMc: A to C coordinates is A to B, then B to C.
        let y = Transform::from_isometry(&Isometry3::new(
            Vector3::new(-0.2, 0.5, 0.9),
            Vector3::new(-1.0, 0.2, 0.3),
        ));
        let xy = x.compose(&y);
        close(
            &xy.act_inv_motion(&m).to_vector(),
            &y.act_inv_motion(&x.act_inv_motion(&m)).to_vector(),
        );
        close(
            &xy.inverse().act_motion(&m).to_vector(),
            &xy.act_inv_motion(&m).to_vector(),
        );
        assert!(
            (xy.to_isometry().to_homogeneous() - x.to_isometry().to_homogeneous() * y.to_isometry().to_homogeneous())
                .norm()
                < 1e-12
        );
    }

    #[test]
    fn cross_products_are_the_featherstone_operators() {
        let (_, m, m2, f, i) = sample();
        let c = cross6(&m.to_vector());
        close(&m.cross(&m2).to_vector(), &(c * m2.to_vector()));
        // v×* = -(v×)^T.
        close(&m.cross_force(&f).to_vector(), &(-c.transpose() * f.to_vector()));
        close(&i.mul_motion(&m).to_vector(), &(i.to_matrix() * m.to_vector()));
        // Kinetic energy ½ vᵀ I v is positive and v ×* (I v) does no work on v.
        assert!(m.dot(&i.mul_motion(&m)) > 0.0);
        assert!(m.dot(&m.cross_force(&i.mul_motion(&m))).abs() < 1e-12);
    }

    #[test]
    fn rodrigues_is_a_rotation_about_the_axis() {
        let a = Vector3::new(0.3, -0.4, 0.5).normalize();
        let r = Transform::rotation(&a, 0.7).rot;
        let n = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), 0.7).into_inner();
        assert!((r - n).norm() < 1e-15);
    }
}

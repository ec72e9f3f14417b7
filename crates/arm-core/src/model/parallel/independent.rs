//! An independent formulation of the closed-chain dynamics, for the tests only: the legs as
//! open serial 2R chains and the 3-RRR's platform as a free planar rigid body, joined by the
//! loop-closure constraints with Lagrange multipliers (descriptor form, e.g. E. J. Haug,
//! "Computer Aided Kinematics and Dynamics of Mechanical Systems", Allyn and Bacon 1989, ch. 6;
//! Tsai, "Robot Analysis", 1999, sec. 9.3 lists it beside the projection method the model uses).
//!
//! Coordinates z: per leg i its own joint angles th_i = (th_i1, th_i2), th_i1 the proximal
//! link's absolute angle (the actuated joint, = q_i), th_i2 the distal link's angle relative to
//! it; then, for the 3-RRR, the platform pose (p_x, p_y, phi). With M_z, the velocity products
//! c_z = C_z z' and g_z block-diagonal over legs and platform, the constraint Phi(z) = 0 and
//! A = dPhi/dz:
//!
//!   [M_z  A^T] [z''   ]   [tau_z - c_z - g_z]
//!   [A    0  ] [lambda] = [-A' z'           ],
//!
//! tau_z = tau_i - f_v,i th_i1' on the actuated angles, zero elsewhere. Five-bar:
//! Phi = E_1(th_1) - E_2(th_2) (the legs share the end point). 3-RRR:
//! Phi_i = E_i(th_i) - (p + R(phi) c_i). E_i = A_i + l1 u(th_i1) + l2 u(th_i1 + th_i2).
//!
//! Nothing here calls the model's dynamics: only the geometry's numbers (base joints, lengths,
//! platform joints, working modes) and theta's values (four per body about the same reference
//! points: base joint, elbow, platform point; then f_v per actuated joint) are shared.

#[cfg(test)]
mod tests;

use super::chain::Geometry;
use nalgebra::{DMatrix, DVector, Matrix2, Vector2, Vector3};

/// (m, m s_x, m s_y, I_o) of a body about its reference point, in its own frame.
type Body = [f64; 4];

#[inline]
fn u(a: f64) -> Vector2<f64> {
    Vector2::new(a.cos(), a.sin())
}

/// E v: the rotation by +90 degrees.
#[inline]
fn e(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v[1], v[0])
}

/// R(a) s.
#[inline]
fn rot(a: f64, s: Vector2<f64>) -> Vector2<f64> {
    let (sn, cs) = a.sin_cos();
    Vector2::new(cs * s[0] - sn * s[1], sn * s[0] + cs * s[1])
}

/// An open 2R chain in its joint angles th = (th1 absolute, th2 relative), textbook Lagrangian
/// dynamics (Spong, Hutchinson and Vidyasagar, "Robot Modeling and Control", 2006, sec. 7.4)
/// with general first moments: link 1 about the base joint, link 2 about the elbow.
#[derive(Debug, Clone)]
pub(crate) struct SerialLeg {
    pub base: Vector2<f64>,
    pub l1: f64,
    pub l2: f64,
    pub link1: Body,
    pub link2: Body,
    /// Viscous friction at the base joint.
    pub fv: f64,
}

impl SerialLeg {
    /// k(th2) = u(th1) . R(th1 + th2) s_2: the coupling of link 2's first moment with link 1.
    fn coupling(&self, th2: f64) -> (f64, f64) {
        let (s2x, s2y) = (self.link2[1], self.link2[2]);
        let (sn, cs) = th2.sin_cos();
        (s2x * cs - s2y * sn, -s2x * sn - s2y * cs) // k and dk/dth2
    }

    /// M(th) = [[I1 + I2 + m2 l1^2 + 2 l1 k, I2 + l1 k], [I2 + l1 k, I2]].
    pub fn mass(&self, th: &Vector2<f64>) -> Matrix2<f64> {
        let (k, _) = self.coupling(th[1]);
        let (i1, m2, i2) = (self.link1[3], self.link2[0], self.link2[3]);
        let m12 = i2 + self.l1 * k;
        Matrix2::new(i1 + i2 + m2 * self.l1 * self.l1 + 2.0 * self.l1 * k, m12, m12, i2)
    }

    /// dM/dt = dM/dth2 th2' (M depends on th2 only).
    pub fn mass_rate(&self, th: &Vector2<f64>, thd: &Vector2<f64>) -> Matrix2<f64> {
        let h = self.l1 * self.coupling(th[1]).1 * thd[1];
        Matrix2::new(2.0 * h, h, h, 0.0)
    }

    /// C(th, th') th' = [h th2' (2 th1' + th2'), -h th1'^2], h = l1 dk/dth2.
    pub fn velocity_products(&self, th: &Vector2<f64>, thd: &Vector2<f64>) -> Vector2<f64> {
        let h = self.l1 * self.coupling(th[1]).1;
        Vector2::new(h * thd[1] * (2.0 * thd[0] + thd[1]), -h * thd[0] * thd[0])
    }

    /// U = g [(m1 + m2) A_y + (R(th1) s1)_y + m2 l1 sin th1 + (R(th1 + th2) s2)_y].
    pub fn potential(&self, th: &Vector2<f64>, g: f64) -> f64 {
        let (m1, m2) = (self.link1[0], self.link2[0]);
        let s1 = rot(th[0], Vector2::new(self.link1[1], self.link1[2]));
        let s2 = rot(th[0] + th[1], Vector2::new(self.link2[1], self.link2[2]));
        g * ((m1 + m2) * self.base[1] + s1[1] + m2 * self.l1 * th[0].sin() + s2[1])
    }

    /// g(th) = dU/dth.
    pub fn gravity(&self, th: &Vector2<f64>, g: f64) -> Vector2<f64> {
        let s1 = rot(th[0], Vector2::new(self.link1[1], self.link1[2]));
        let s2 = rot(th[0] + th[1], Vector2::new(self.link2[1], self.link2[2]));
        let g2 = g * s2[0];
        Vector2::new(g * (s1[0] + self.link2[0] * self.l1 * th[0].cos()) + g2, g2)
    }

    /// The distal link's end E(th).
    pub fn end(&self, th: &Vector2<f64>) -> Vector2<f64> {
        self.base + u(th[0]) * self.l1 + u(th[0] + th[1]) * self.l2
    }

    /// dE/dth.
    pub fn end_jacobian(&self, th: &Vector2<f64>) -> Matrix2<f64> {
        let (a, b) = (e(&u(th[0])) * self.l1, e(&u(th[0] + th[1])) * self.l2);
        Matrix2::new(a[0] + b[0], b[0], a[1] + b[1], b[1])
    }

    /// E'' at th'' = 0: -l1 u(th1) th1'^2 - l2 u(th1 + th2) (th1' + th2')^2.
    pub fn end_bias(&self, th: &Vector2<f64>, thd: &Vector2<f64>) -> Vector2<f64> {
        let w = thd[0] + thd[1];
        -(u(th[0]) * (self.l1 * thd[0] * thd[0]) + u(th[0] + th[1]) * (self.l2 * w * w))
    }

    /// The joint angles that put the end at `target`, sin th2 of the sign `elbow` (the elbow's
    /// turn from link 1 to link 2), or `None` out of reach.
    pub fn inverse(&self, target: &Vector2<f64>, elbow: f64) -> Option<Vector2<f64>> {
        let d = target - self.base;
        let c2 = (d.norm_squared() - self.l1 * self.l1 - self.l2 * self.l2) / (2.0 * self.l1 * self.l2);
        if c2.abs() >= 1.0 {
            return None;
        }
        let th2 = elbow.signum() * c2.acos();
        let th1 = d[1].atan2(d[0]) - (self.l2 * th2.sin()).atan2(self.l1 + self.l2 * th2.cos());
        Some(Vector2::new(th1, th2))
    }
}

/// A free planar rigid body in (p_x, p_y, phi) about its reference point p:
/// T = 1/2 m |p'|^2 + phi' p' . E R(phi) s + 1/2 I_p phi'^2, U = g (m p_y + (R(phi) s)_y).
#[derive(Debug, Clone)]
pub(crate) struct FreeBody {
    pub pi: Body,
}

impl FreeBody {
    fn moment(&self, phi: f64) -> Vector2<f64> {
        rot(phi, Vector2::new(self.pi[1], self.pi[2]))
    }

    pub fn mass(&self, phi: f64) -> nalgebra::Matrix3<f64> {
        let w = self.moment(phi);
        let m = self.pi[0];
        nalgebra::Matrix3::new(m, 0.0, -w[1], 0.0, m, w[0], -w[1], w[0], self.pi[3])
    }

    /// dM/dt: (R s)' = phi' E R s.
    pub fn mass_rate(&self, phi: f64, phid: f64) -> nalgebra::Matrix3<f64> {
        let w = self.moment(phi);
        nalgebra::Matrix3::new(0.0, 0.0, -w[0], 0.0, 0.0, -w[1], -w[0], -w[1], 0.0) * phid
    }

    /// The centripetal force of the offset mass centre: -(R s) phi'^2, no torque about p.
    pub fn velocity_products(&self, phi: f64, phid: f64) -> Vector3<f64> {
        let w = self.moment(phi);
        Vector3::new(-w[0] * phid * phid, -w[1] * phid * phid, 0.0)
    }

    pub fn potential(&self, p: &Vector3<f64>, g: f64) -> f64 {
        g * (self.pi[0] * p[1] + self.moment(p[2])[1])
    }

    pub fn gravity(&self, phi: f64, g: f64) -> Vector3<f64> {
        Vector3::new(0.0, g * self.pi[0], g * self.moment(phi)[0])
    }
}

/// The closed chain: legs, the platform (3-RRR) with its joints c_i, gravity g along -y.
#[derive(Debug, Clone)]
pub(crate) struct ClosedChain {
    pub legs: Vec<SerialLeg>,
    pub elbows: Vec<f64>,
    pub platform: Option<(FreeBody, Vec<Vector2<f64>>)>,
    pub g: f64,
}

impl ClosedChain {
    /// From the geometry's numbers and theta (the model's layout: leg 1 proximal, leg 1
    /// distal, ..., platform, then f_v per actuated joint if `friction`).
    pub fn new(geometry: &Geometry, g: f64, theta: &[f64], friction: bool) -> Self {
        let n = geometry.n;
        let bodies = 2 * n + usize::from(n == 3);
        let body = |b: usize| -> Body { [theta[4 * b], theta[4 * b + 1], theta[4 * b + 2], theta[4 * b + 3]] };
        let legs = (0..n)
            .map(|i| {
                let leg = &geometry.legs[i];
                SerialLeg {
                    base: leg.a,
                    l1: leg.l1,
                    l2: leg.l2,
                    link1: body(2 * i),
                    link2: body(2 * i + 1),
                    fv: if friction { theta[4 * bodies + i] } else { 0.0 },
                }
            })
            .collect();
        let platform = (n == 3).then(|| (FreeBody { pi: body(6) }, (0..3).map(|i| geometry.legs[i].c).collect()));
        Self {
            legs,
            elbows: (0..n).map(|i| geometry.legs[i].elbow).collect(),
            platform,
            g,
        }
    }

    /// Actuated joints.
    pub fn n(&self) -> usize {
        self.legs.len()
    }
    /// Coordinates z.
    pub fn nz(&self) -> usize {
        2 * self.n() + if self.platform.is_some() { 3 } else { 0 }
    }
    /// Constraint equations.
    pub fn nc(&self) -> usize {
        if self.platform.is_some() {
            2 * self.n()
        } else {
            2
        }
    }

    fn th(z: &DVector<f64>, i: usize) -> Vector2<f64> {
        Vector2::new(z[2 * i], z[2 * i + 1])
    }
    fn pose(&self, z: &DVector<f64>) -> Vector3<f64> {
        let o = 2 * self.n();
        Vector3::new(z[o], z[o + 1], z[o + 2])
    }

    /// Index of actuated joint i in z.
    pub fn actuated_index(i: usize) -> usize {
        2 * i
    }

    /// z at task pose x, each leg by its own inverse kinematics in its working mode.
    pub fn assemble(&self, x: &Vector3<f64>) -> Option<DVector<f64>> {
        let mut z = DVector::zeros(self.nz());
        for (i, leg) in self.legs.iter().enumerate() {
            let target = match &self.platform {
                Some((_, c)) => Vector2::new(x[0], x[1]) + rot(x[2], c[i]),
                None => Vector2::new(x[0], x[1]),
            };
            let th = leg.inverse(&target, self.elbows[i])?;
            z[2 * i] = th[0];
            z[2 * i + 1] = th[1];
        }
        if self.platform.is_some() {
            z.rows_mut(2 * self.n(), 3).copy_from(x);
        }
        Some(z)
    }

    /// The actuated angles q (first three, padded with zero).
    pub fn actuated(&self, z: &DVector<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| if i < self.n() { z[Self::actuated_index(i)] } else { 0.0 })
    }

    /// Phi(z).
    pub fn constraint(&self, z: &DVector<f64>) -> DVector<f64> {
        let mut out = DVector::zeros(self.nc());
        match &self.platform {
            Some((_, c)) => {
                let x = self.pose(z);
                for (i, leg) in self.legs.iter().enumerate() {
                    let d = leg.end(&Self::th(z, i)) - Vector2::new(x[0], x[1]) - rot(x[2], c[i]);
                    out.rows_mut(2 * i, 2).copy_from(&d);
                }
            }
            None => out.copy_from(&(self.legs[0].end(&Self::th(z, 0)) - self.legs[1].end(&Self::th(z, 1)))),
        }
        out
    }

    /// A = dPhi/dz.
    pub fn constraint_jacobian(&self, z: &DVector<f64>) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(self.nc(), self.nz());
        match &self.platform {
            Some((_, c)) => {
                let x = self.pose(z);
                let o = 2 * self.n();
                for (i, leg) in self.legs.iter().enumerate() {
                    a.view_mut((2 * i, 2 * i), (2, 2))
                        .copy_from(&leg.end_jacobian(&Self::th(z, i)));
                    a.view_mut((2 * i, o), (2, 2)).copy_from(&-Matrix2::identity());
                    a.view_mut((2 * i, o + 2), (2, 1)).copy_from(&-e(&rot(x[2], c[i])));
                }
            }
            None => {
                a.view_mut((0, 0), (2, 2))
                    .copy_from(&self.legs[0].end_jacobian(&Self::th(z, 0)));
                a.view_mut((0, 2), (2, 2))
                    .copy_from(&-self.legs[1].end_jacobian(&Self::th(z, 1)));
            }
        }
        a
    }

    /// A' z' (= Phi'' at z'' = 0).
    pub fn constraint_bias(&self, z: &DVector<f64>, zd: &DVector<f64>) -> DVector<f64> {
        let mut out = DVector::zeros(self.nc());
        let bias = |i: usize| self.legs[i].end_bias(&Self::th(z, i), &Self::th(zd, i));
        match &self.platform {
            Some((_, c)) => {
                let (x, xd) = (self.pose(z), self.pose(zd));
                for (i, ci) in c.iter().enumerate() {
                    // (R c)'' at phi'' = 0 is -R c phi'^2.
                    let d = bias(i) + rot(x[2], *ci) * (xd[2] * xd[2]);
                    out.rows_mut(2 * i, 2).copy_from(&d);
                }
            }
            None => out.copy_from(&(bias(0) - bias(1))),
        }
        out
    }

    /// M_z, dM_z/dt, c_z, g_z (block-diagonal over the bodies).
    pub fn terms(
        &self,
        z: &DVector<f64>,
        zd: &DVector<f64>,
    ) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>, DVector<f64>) {
        let nz = self.nz();
        let (mut m, mut md) = (DMatrix::zeros(nz, nz), DMatrix::zeros(nz, nz));
        let (mut c, mut g) = (DVector::zeros(nz), DVector::zeros(nz));
        for (i, leg) in self.legs.iter().enumerate() {
            let (th, thd) = (Self::th(z, i), Self::th(zd, i));
            m.view_mut((2 * i, 2 * i), (2, 2)).copy_from(&leg.mass(&th));
            md.view_mut((2 * i, 2 * i), (2, 2)).copy_from(&leg.mass_rate(&th, &thd));
            c.rows_mut(2 * i, 2).copy_from(&leg.velocity_products(&th, &thd));
            g.rows_mut(2 * i, 2).copy_from(&leg.gravity(&th, self.g));
        }
        if let Some((body, _)) = &self.platform {
            let (o, x, xd) = (2 * self.n(), self.pose(z), self.pose(zd));
            m.view_mut((o, o), (3, 3)).copy_from(&body.mass(x[2]));
            md.view_mut((o, o), (3, 3)).copy_from(&body.mass_rate(x[2], xd[2]));
            c.rows_mut(o, 3).copy_from(&body.velocity_products(x[2], xd[2]));
            g.rows_mut(o, 3).copy_from(&body.gravity(x[2], self.g));
        }
        (m, md, c, g)
    }

    /// tau_z: the actuator torques less the viscous friction, on the actuated angles.
    pub fn generalized_force(&self, zd: &DVector<f64>, tau: &Vector3<f64>) -> DVector<f64> {
        let mut out = DVector::zeros(self.nz());
        for (i, leg) in self.legs.iter().enumerate() {
            let k = Self::actuated_index(i);
            out[k] = tau[i] - leg.fv * zd[k];
        }
        out
    }

    /// (z'', lambda) from the constrained equations, or `None` if the system is singular.
    pub fn accelerations(
        &self,
        z: &DVector<f64>,
        zd: &DVector<f64>,
        tau: &Vector3<f64>,
    ) -> Option<(DVector<f64>, DVector<f64>)> {
        let (nz, nc) = (self.nz(), self.nc());
        let (m, _, c, g) = self.terms(z, zd);
        let a = self.constraint_jacobian(z);
        let mut k = DMatrix::zeros(nz + nc, nz + nc);
        k.view_mut((0, 0), (nz, nz)).copy_from(&m);
        k.view_mut((0, nz), (nz, nc)).copy_from(&a.transpose());
        k.view_mut((nz, 0), (nc, nz)).copy_from(&a);
        let mut rhs = DVector::zeros(nz + nc);
        rhs.rows_mut(0, nz)
            .copy_from(&(self.generalized_force(zd, tau) - c - g));
        rhs.rows_mut(nz, nc).copy_from(&-self.constraint_bias(z, zd));
        let sol = k.lu().solve(&rhs)?;
        Some((sol.rows(0, nz).into_owned(), sol.rows(nz, nc).into_owned()))
    }

    /// z'' that has the actuated accelerations `qdd` and keeps the constraints (A z'' = -A' z').
    pub fn lift_accelerations(&self, z: &DVector<f64>, zd: &DVector<f64>, qdd: &Vector3<f64>) -> Option<DVector<f64>> {
        let (nz, n) = (self.nz(), self.n());
        let a = self.constraint_jacobian(z);
        let passive: Vec<usize> = (0..nz)
            .filter(|k| (0..n).all(|i| Self::actuated_index(i) != *k))
            .collect();
        let mut ap = DMatrix::zeros(self.nc(), passive.len());
        for (col, &k) in passive.iter().enumerate() {
            ap.set_column(col, &a.column(k));
        }
        let mut rhs = -self.constraint_bias(z, zd);
        for i in 0..n {
            rhs -= a.column(Self::actuated_index(i)) * qdd[i];
        }
        let sol = ap.lu().solve(&rhs)?;
        let mut out = DVector::zeros(nz);
        for i in 0..n {
            out[Self::actuated_index(i)] = qdd[i];
        }
        for (col, &k) in passive.iter().enumerate() {
            out[k] = sol[col];
        }
        Some(out)
    }

    /// The projection of `r` onto the velocities that keep the constraints: (I - A^+ A) r.
    pub fn admissible_velocity(&self, z: &DVector<f64>, r: &DVector<f64>) -> Option<DVector<f64>> {
        let a = self.constraint_jacobian(z);
        let y = (&a * a.transpose()).lu().solve(&(&a * r))?;
        Some(r - a.transpose() * y)
    }

    /// E = 1/2 z'^T M_z z' + U.
    pub fn energy(&self, z: &DVector<f64>, zd: &DVector<f64>) -> f64 {
        let (m, ..) = self.terms(z, zd);
        let mut u = 0.0;
        for (i, leg) in self.legs.iter().enumerate() {
            u += leg.potential(&Self::th(z, i), self.g);
        }
        if let Some((body, _)) = &self.platform {
            u += body.potential(&self.pose(z), self.g);
        }
        0.5 * zd.dot(&(m * zd)) + u
    }

    /// dE/dt = z'^T M z'' + 1/2 z'^T M' z' + g . z' (g = dU/dz).
    pub fn energy_rate(&self, z: &DVector<f64>, zd: &DVector<f64>, zdd: &DVector<f64>) -> f64 {
        let (m, md, _, g) = self.terms(z, zd);
        zd.dot(&(m * zdd)) + 0.5 * zd.dot(&(md * zd)) + g.dot(zd)
    }

    /// The task coordinates: the five-bar's end point (padded) or the platform pose.
    pub fn task(&self, z: &DVector<f64>) -> Vector3<f64> {
        match &self.platform {
            Some(_) => self.pose(z),
            None => {
                let p = self.legs[0].end(&Self::th(z, 0));
                Vector3::new(p[0], p[1], 0.0)
            }
        }
    }

    /// x'' along (z', z''): the five-bar's end point through leg 1, the platform's own.
    pub fn task_acceleration(&self, z: &DVector<f64>, zd: &DVector<f64>, zdd: &DVector<f64>) -> Vector3<f64> {
        match &self.platform {
            Some(_) => self.pose(zdd),
            None => {
                let (leg, th) = (&self.legs[0], Self::th(z, 0));
                let p = leg.end_jacobian(&th) * Self::th(zdd, 0) + leg.end_bias(&th, &Self::th(zd, 0));
                Vector3::new(p[0], p[1], 0.0)
            }
        }
    }
}

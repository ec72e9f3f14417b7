//! Planar parallel manipulators of source 003: the five-bar (2 DOF) and the 3-RRR (3 DOF), as
//! closed-chain dynamics in task space and, through J, as an [`ArmModel`] in the actuated
//! joints (so the plant simulates them like any arm and every joint-space law runs on them).
//!
//! Dynamics by the Jacobian projection (virtual work) method (L.-W. Tsai, "Robot Analysis",
//! Wiley 1999, ch. 9; W. Khalil and O. Ibrahim, "General solution for the dynamic modeling of
//! parallel robots", J. Intell. Robot. Syst. 2007): every rigid body b (proximal and distal
//! links, platform) has planar pose coordinates p_b with p_b' = J_b(x) x' and the linear
//! planar parameters pi_b of [`planar`], so
//!
//!   M_x = sum_b J_b^T D_b J_b,   C_x = sum_b J_b^T (D_b J_b' + C_b J_b),   g_x = sum_b J_b^T G_b,
//!   Y_x(x, x', xi, zeta) = sum_b J_b^T Y_b(p_b, p_b', J_b xi, J_b zeta + J_b' xi),
//!
//! (Christoffel-consistent per body, hence x'^T (M_x' - 2 C_x) x' = 0), and in the joints
//! (x = FK(q), x' = J q', J' = -J (J^-1)' J):
//!
//!   M(q) = J^T M_x J,   C(q, q') = J^T (M_x J' + C_x J),   g(q) = J^T g_x,   F = diag(f_v),
//!   Y(q, q', xi, zeta) = J^T Y_x(x, x', J xi, J zeta + J' xi)  (+ F's columns).
//!
//! The forward kinematics keeps the last pose as its seed (a `Cell`, as `RigidBodyArm` keeps
//! its workspace), so the 3-RRR's Newton iteration starts next to the answer and stays in its
//! assembly mode.

pub mod chain;
mod five_bar;
pub use five_bar::FiveBar;
pub mod planar;
mod rrr3;
pub use rrr3::Rrr3;
#[cfg(test)]
mod independent;
#[cfg(test)]
mod tests;

pub use chain::{ChainError, Geometry, Kin, Leg, Measures};

use super::dynamic::{Joints, Params, MAX_DOF, MAX_PARAMS};
use super::{ArmModel, MatN};
use nalgebra::{Matrix3, SMatrix, Vector3};
use planar::{BodyParams, BODY_PARAMS};
use std::cell::Cell;

/// Bodies of the largest arm (3-RRR: three legs of two links, one platform).
pub const MAX_BODIES: usize = 7;
/// Parameters of the largest arm: four per body, one viscous friction per actuated joint.
pub const PARALLEL_PARAMS: usize = MAX_BODIES * BODY_PARAMS + 3;

/// The plane of motion: gravity (0, -g) in it, or none (a horizontal table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plane {
    Vertical { g: f64 },
    Horizontal,
}

impl Plane {
    pub fn g(&self) -> f64 {
        match self {
            Plane::Vertical { g } => *g,
            Plane::Horizontal => 0.0,
        }
    }
}

/// Thresholds below which [`Measures`] count as near a singularity (dimensionless, see
/// [`chain`]): defaults 0.2 for type 1 (an elbow within ~11.5 degrees of straight or folded)
/// and 0.1 for type 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub type1: f64,
    pub type2: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self { type1: 0.2, type2: 0.1 }
    }
}

/// A body's pose and its Jacobian over x: p_b' = J_b x', J_b' (along the current x').
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodyKin {
    pub phi: f64,
    pub oy: f64,
    pub omega: f64,
    pub j: Matrix3<f64>,
    pub jd: Matrix3<f64>,
}

/// A planar parallel manipulator: geometry, plane, theta (four per body, then f_v per joint).
#[derive(Debug, Clone)]
pub struct PlanarParallel {
    kind: &'static str,
    pub geometry: Geometry,
    pub plane: Plane,
    /// Whether theta carries viscous friction at the actuated joints.
    pub friction: bool,
    pub thresholds: Thresholds,
    theta: [f64; PARALLEL_PARAMS],
    names: &'static [&'static str],
    task_names: &'static [&'static str],
    /// The central pose of the workspace (the first seed).
    home: Vector3<f64>,
    /// The last pose the forward kinematics found: the next one's seed.
    seed: Cell<Vector3<f64>>,
}

impl PlanarParallel {
    /// `theta` holds four per body (leg 1 proximal, leg 1 distal, ..., platform) and, if
    /// `friction`, f_v per joint; `seed` is a pose in the wanted assembly mode.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
        kind: &'static str,
        geometry: Geometry,
        plane: Plane,
        friction: bool,
        theta: &[f64],
        names: &'static [&'static str],
        task_names: &'static [&'static str],
        seed: Vector3<f64>,
    ) -> Self {
        let mut s = Self {
            kind,
            geometry,
            plane,
            friction,
            thresholds: Thresholds::default(),
            theta: [0.0; PARALLEL_PARAMS],
            names,
            task_names,
            home: seed,
            seed: Cell::new(seed),
        };
        s.theta[..theta.len()].copy_from_slice(theta);
        s
    }

    /// A horizontal arm of `geometry` with unit rods for bodies (tests of the kinematics).
    #[cfg(test)]
    pub(crate) fn from_parts_for_tests(geometry: Geometry, home: Vector3<f64>) -> Self {
        let theta = [1.0, 0.1, 0.0, 0.1].repeat(MAX_BODIES);
        Self::from_parts(
            "test",
            geometry,
            Plane::Horizontal,
            false,
            &theta,
            &rrr3::NAMES,
            &["x", "y", "phi"],
            home,
        )
    }

    /// Actuated joints (= task coordinates).
    pub fn n(&self) -> usize {
        self.geometry.n
    }
    pub fn n_bodies(&self) -> usize {
        2 * self.n() + usize::from(self.n() == 3)
    }
    fn n_inertial(&self) -> usize {
        BODY_PARAMS * self.n_bodies()
    }
    pub fn param_count(&self) -> usize {
        self.n_inertial() + if self.friction { self.n() } else { 0 }
    }
    pub fn task_names(&self) -> &'static [&'static str] {
        self.task_names
    }
    pub fn theta_slice(&self) -> &[f64] {
        &self.theta[..self.param_count()]
    }
    pub fn set_theta_slice(&mut self, t: &[f64]) {
        self.theta[..t.len()].copy_from_slice(t);
    }
    /// The central pose of the workspace, in the geometry's assembly mode.
    pub fn home(&self) -> Vector3<f64> {
        self.home
    }
    /// The FK seed (last pose).
    pub fn seed(&self) -> Vector3<f64> {
        self.seed.get()
    }
    pub fn set_seed(&self, x: Vector3<f64>) {
        self.seed.set(x)
    }

    fn body(&self, b: usize) -> BodyParams {
        let o = BODY_PARAMS * b;
        [self.theta[o], self.theta[o + 1], self.theta[o + 2], self.theta[o + 3]]
    }
    fn fv(&self, i: usize) -> f64 {
        if self.friction {
            self.theta[self.n_inertial() + i]
        } else {
            0.0
        }
    }

    /// Joints that put the task at `x` (closed form, working modes), near `seed`.
    pub fn inverse(&self, x: &Vector3<f64>, seed: &Vector3<f64>) -> Result<Vector3<f64>, ChainError> {
        self.geometry.inverse(x, seed)
    }

    /// The pose at joints `q`, from the kept seed (which it updates).
    pub fn forward(&self, q: &Vector3<f64>) -> Result<Vector3<f64>, ChainError> {
        let x = self.geometry.forward(q, &self.seed.get())?;
        self.seed.set(x);
        Ok(x)
    }

    /// FK and first-order kinematics at q.
    pub fn kin_at_joints(&self, q: &Vector3<f64>) -> Result<Kin, ChainError> {
        let x = self.forward(q)?;
        self.geometry.kin(&x, q)
    }

    /// Each body's pose, J_b and J_b' (along x'), body order as theta's.
    pub(crate) fn bodies(&self, k: &Kin, xd: &Vector3<f64>) -> [BodyKin; MAX_BODIES] {
        let g = &self.geometry;
        let n = g.n;
        let e = |c: usize| Vector3::from_fn(|r, _| if r == c { 1.0 } else { 0.0 });
        // Column c of (J^-1)': the Hessian of q(x) along (x', e_c).
        let hq: [Vector3<f64>; 3] = core::array::from_fn(|c| {
            if c < n {
                g.q_hessian(k, xd, &e(c))
            } else {
                Vector3::zeros()
            }
        });
        let qv = k.jinv * xd;
        let zero = BodyKin {
            phi: 0.0,
            oy: 0.0,
            omega: 0.0,
            j: Matrix3::zeros(),
            jd: Matrix3::zeros(),
        };
        let mut out = [zero; MAX_BODIES];
        for i in 0..n {
            let leg = &g.legs[i];
            let (mut jp, mut jpd) = (Matrix3::zeros(), Matrix3::zeros());
            let (mut jdl, mut jdld) = (Matrix3::zeros(), Matrix3::zeros());
            let eu = chain::perp(&k.u[i]);
            for c in 0..n {
                let qc = k.jinv[(i, c)];
                jp[(2, c)] = qc;
                jpd[(2, c)] = hq[c][i];
                // distal: o = B_i, B' = l1 E u q_i', B'' = l1 (E u q_i'' - u q_i'(v) q_i'(w))
                let (psic, _) = g.psi_rates(k, i, &e(c), xd, &hq[c]);
                let (_, psicd) = g.psi_rates(k, i, xd, &e(c), &hq[c]);
                let bc = eu * (leg.l1 * qc);
                let bcd = (eu * hq[c][i] - k.u[i] * (qv[i] * qc)) * leg.l1;
                jdl[(0, c)] = bc[0];
                jdl[(1, c)] = bc[1];
                jdl[(2, c)] = psic;
                jdld[(0, c)] = bcd[0];
                jdld[(1, c)] = bcd[1];
                jdld[(2, c)] = psicd;
            }
            out[2 * i] = BodyKin {
                phi: k.q[i],
                oy: leg.a[1],
                omega: qv[i],
                j: jp,
                jd: jpd,
            };
            out[2 * i + 1] = BodyKin {
                phi: k.psi[i],
                oy: k.b[i][1],
                omega: (jdl * xd)[2],
                j: jdl,
                jd: jdld,
            };
        }
        if n == 3 {
            out[6] = BodyKin {
                phi: k.x[2],
                oy: k.x[1],
                omega: xd[2],
                j: Matrix3::identity(),
                jd: Matrix3::zeros(),
            };
        }
        out
    }

    /// M_x, C_x (without friction) and g_x at (x, x'); padded with M_x = I for the five-bar.
    pub fn task_dynamics(&self, k: &Kin, xd: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>, Vector3<f64>) {
        let bodies = self.bodies(k, xd);
        let (mut m, mut c, mut gx) = (Matrix3::zeros(), Matrix3::zeros(), Vector3::zeros());
        let g = self.plane.g();
        for (b, bk) in bodies.iter().enumerate().take(self.n_bodies()) {
            let pi = self.body(b);
            let d = planar::inertia(&pi, bk.phi);
            let jt = bk.j.transpose();
            m += jt * d * bk.j;
            c += jt * (d * bk.jd + planar::coriolis(&pi, bk.phi, bk.omega) * bk.j);
            gx += jt * planar::gravity(&pi, bk.phi, g);
        }
        if self.n() == 2 {
            m[(2, 2)] = 1.0;
        }
        (m, c, gx)
    }

    /// J^-T F J^-1: the actuated joints' viscous friction seen in task space.
    pub fn task_friction(&self, k: &Kin) -> Matrix3<f64> {
        let f = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| if i < self.n() { self.fv(i) } else { 0.0 }));
        k.jinv.transpose() * f * k.jinv
    }

    /// Y_x with Y_x theta = M_x zeta + C_x xi + g_x + J^-T F J^-1 xi.
    pub fn task_regressor_at(
        &self,
        k: &Kin,
        xd: &Vector3<f64>,
        xi: &Vector3<f64>,
        zeta: &Vector3<f64>,
    ) -> SMatrix<f64, 3, PARALLEL_PARAMS> {
        let bodies = self.bodies(k, xd);
        let mut y = SMatrix::<f64, 3, PARALLEL_PARAMS>::zeros();
        let g = self.plane.g();
        for (b, bk) in bodies.iter().enumerate().take(self.n_bodies()) {
            let xib = bk.j * xi;
            let zb = bk.j * zeta + bk.jd * xi;
            let yb = bk.j.transpose() * planar::regressor(bk.phi, bk.omega, &xib, &zb, g);
            y.fixed_view_mut::<3, 4>(0, BODY_PARAMS * b).copy_from(&yb);
        }
        if self.friction {
            let qxi = k.jinv * xi;
            for i in 0..self.n() {
                let col = k.jinv.row(i).transpose() * qxi[i];
                y.fixed_view_mut::<3, 1>(0, self.n_inertial() + i).copy_from(&col);
            }
        }
        y
    }

    /// (J^-1)' along x' (column c: the Hessian of q(x) along (x', e_c)).
    pub fn jinv_dot(&self, k: &Kin, xd: &Vector3<f64>) -> Matrix3<f64> {
        let mut out = Matrix3::zeros();
        for c in 0..self.n() {
            let e = Vector3::from_fn(|r, _| if r == c { 1.0 } else { 0.0 });
            out.set_column(c, &self.geometry.q_hessian(k, xd, &e));
        }
        out
    }

    /// Total potential energy.
    fn potential_at(&self, k: &Kin) -> f64 {
        let bodies = self.bodies(k, &Vector3::zeros());
        let g = self.plane.g();
        (0..self.n_bodies())
            .map(|b| planar::potential(&self.body(b), bodies[b].oy, bodies[b].phi, g))
            .sum()
    }

    /// Joint-space M, C (no friction), g at (q, q'), or `None` where the chain does not assemble.
    fn joint_terms(&self, q: &Joints, qd: &Joints) -> Option<JointTerms> {
        let k = self.kin_at_joints(&head(q)).ok()?;
        let xd = k.j * head(qd);
        let (mx, cx, gx) = self.task_dynamics(&k, &xd);
        let jdot = -k.j * self.jinv_dot(&k, &xd) * k.j;
        let jt = k.j.transpose();
        let m = jt * mx * k.j;
        let c = jt * (mx * jdot + cx * k.j);
        Some((k, m, c, jt * gx, jdot))
    }

    fn pad_mat(&self, m: &Matrix3<f64>, diag: f64) -> MatN<MAX_DOF> {
        let mut out = MatN::<MAX_DOF>::from_diagonal_element(diag);
        let n = self.n();
        for r in 0..n {
            for c in 0..n {
                out[(r, c)] = m[(r, c)];
            }
        }
        out
    }
}

/// (kinematics, M, C, g, J') in the joints.
type JointTerms = (Kin, Matrix3<f64>, Matrix3<f64>, Vector3<f64>, Matrix3<f64>);

/// The first three joints.
#[inline]
pub(crate) fn head(v: &Joints) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn pad_vec(v: &Vector3<f64>, n: usize) -> Joints {
    Joints::from_fn(|i, _| if i < n { v[i] } else { 0.0 })
}

impl ArmModel<MAX_DOF, MAX_PARAMS> for PlanarParallel {
    fn kind(&self) -> &'static str {
        self.kind
    }
    fn dof(&self) -> usize {
        self.n()
    }
    fn n_params(&self) -> usize {
        self.param_count()
    }
    fn param_names(&self) -> &[&'static str] {
        &self.names[..self.param_count()]
    }
    /// Masses, inertias about the reference points and friction; not the first moments.
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        let mut out = [false; MAX_PARAMS];
        for (i, o) in out.iter_mut().enumerate().take(self.param_count()) {
            *o = i >= self.n_inertial() || i % BODY_PARAMS == 0 || i % BODY_PARAMS == 3;
        }
        out
    }
    fn theta(&self) -> Params {
        Params::from_fn(|i, _| if i < self.param_count() { self.theta[i] } else { 0.0 })
    }
    fn set_theta(&mut self, theta: &Params) {
        let p = self.param_count();
        self.theta[..p].copy_from_slice(&theta.as_slice()[..p]);
    }
    /// NaN where the chain does not assemble (the forward dynamics says `None`).
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        match self.joint_terms(q, &Joints::zeros()) {
            Some((_, m, ..)) => self.pad_mat(&m, 1.0),
            None => MatN::<MAX_DOF>::from_element(f64::NAN),
        }
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        match self.joint_terms(q, qd) {
            Some((_, _, c, ..)) => self.pad_mat(&c, 0.0),
            None => MatN::<MAX_DOF>::from_element(f64::NAN),
        }
    }
    fn gravity(&self, q: &Joints) -> Joints {
        match self.joint_terms(q, &Joints::zeros()) {
            Some((_, _, _, g, _)) => pad_vec(&g, self.n()),
            None => Joints::from_element(f64::NAN),
        }
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        MatN::<MAX_DOF>::from_fn(|r, c| if r == c && r < self.n() { self.fv(r) } else { 0.0 })
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        match self.kin_at_joints(&head(q)) {
            Ok(k) => self.potential_at(&k),
            Err(_) => f64::NAN,
        }
    }
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        let mut out = SMatrix::<f64, MAX_DOF, MAX_PARAMS>::zeros();
        let Some((k, _, _, _, jdot)) = self.joint_terms(q, qd) else {
            return SMatrix::<f64, MAX_DOF, MAX_PARAMS>::from_element(f64::NAN);
        };
        let (xd, xi_x) = (k.j * head(qd), k.j * head(xi));
        let zeta_x = k.j * head(zeta) + jdot * head(xi);
        // The friction columns come out of J^T J^-T e_i (J^-1 J xi)_i = e_i xi_i.
        let y = k.j.transpose() * self.task_regressor_at(&k, &xd, &xi_x, &zeta_x);
        let (n, p) = (self.n(), self.param_count());
        for r in 0..n {
            for c in 0..p {
                out[(r, c)] = y[(r, c)];
            }
        }
        out
    }
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        match self.joint_terms(q, qd) {
            Some((_, m, c, g, _)) => {
                let f = self.friction();
                pad_vec(&(m * head(zeta) + c * head(xi) + g), self.n()) + f * xi
            }
            None => Joints::from_element(f64::NAN),
        }
    }
    /// One kinematics and dynamics evaluation (not four through the default).
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        let (_, m, c, g, _) = self.joint_terms(q, qd)?;
        let n = self.n();
        let qdh = head(qd);
        let f = Vector3::from_fn(|i, _| if i < n { self.fv(i) * qdh[i] } else { 0.0 });
        let mut rhs = head(tau) - c * qdh - f - g;
        let mut m = m;
        if n == 2 {
            m[(2, 2)] = 1.0;
            rhs[2] = 0.0;
        }
        let a = m.cholesky()?.solve(&rhs);
        Some(pad_vec(&a, n))
    }
    fn energy(&self, q: &Joints, qd: &Joints) -> f64 {
        match self.joint_terms(q, qd) {
            Some((k, m, ..)) => {
                let v = head(qd);
                0.5 * v.dot(&(m * v)) + self.potential_at(&k)
            }
            None => f64::NAN,
        }
    }
}

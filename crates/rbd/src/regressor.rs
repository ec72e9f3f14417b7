//! The Slotine-Li regressor with two velocity arguments,
//! Y(q, q', xi, zeta) theta = M(q) zeta + C(q, q') xi + g(q) + F_v xi + F_c sign(xi),
//! linear in theta = [pi_1, ..., pi_n, F_v, F_c] (ten dynamic parameters per body, then the
//! friction columns the caller asks for), computed recursively.
//!
//! Each body's force is linear in its own parameters (Atkeson, An & Hollerbach 1986): for any
//! motion u, I u = A(u) pi with a 6 x 10 A(u) built from u alone. The two-velocity body force of
//! [`crate::rnea_two_velocity`], f = I a + B(v) w with
//! B(v) w = ½ [v ×* (I w) + w ×* (I v) - I (v × w)], is then
//! f = [A(a - ½ v × w) + ½ (v ×* A(w) + w ×* A(v))] pi = F pi (Niemeyer & Slotine 1991 use the
//! same recursion on the reference velocity). Joint j carries every body outside it, so the
//! block of row j and body i >= j is S_jᵀ (^jX*_i F_i) = (^iX_j S_j)ᵀ F_i. The joint axes are
//! carried outwards with the bodies, O(n²) 6-vector transforms, rather than the 6 x 10 F_i
//! inwards as Pinocchio's jointTorqueRegressor does (the one-velocity case xi = q', zeta = q'').

use nalgebra::{SMatrix, Vector3};

use crate::model::{SerialModel, MAX_DOF};
use crate::spatial::{Force, Motion};
use crate::workspace::Workspace;

/// Dynamic parameters per body: `[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`.
pub const BODY_PARAMS: usize = 10;

/// Largest number of regressor columns: ten per body, viscous and Coulomb friction per joint.
pub const MAX_PARAMS: usize = (BODY_PARAMS + 2) * MAX_DOF;

/// An n x p regressor in the top-left corner.
pub type RegressorMatrix = SMatrix<f64, MAX_DOF, MAX_PARAMS>;

/// Which friction columns follow the 10 n inertial ones: none, F_v per joint (column xi_j), or
/// F_v then F_c per joint (column sign(xi_j), 0 at 0). sign(xi) rather than sign(q') keeps the
/// regressor a function of the reference velocity, as the Slotine-Li law needs; since sign is
/// monotone, (q' - xi)(sign q' - sign xi) >= 0, so the mismatch with the plant's F_c sign(q')
/// only dissipates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrictionColumns {
    #[default]
    None,
    Viscous,
    ViscousCoulomb,
}

impl FrictionColumns {
    /// Friction columns per joint.
    pub fn per_joint(self) -> usize {
        match self {
            Self::None => 0,
            Self::Viscous => 1,
            Self::ViscousCoulomb => 2,
        }
    }

    /// Number of parameters p of an n-joint model: 10 n + friction.
    pub fn columns(self, n: usize) -> usize {
        (BODY_PARAMS + self.per_joint()) * n
    }
}

/// The regressor of one model with its column layout; [`regressor`] fills it.
#[derive(Debug, Clone)]
pub struct Regressor {
    n: usize,
    friction: FrictionColumns,
    /// Y in the top-left n x p; the rest stays zero.
    pub y: RegressorMatrix,
}

impl Regressor {
    pub fn new(model: &SerialModel, friction: FrictionColumns) -> Self {
        assert!(
            (1..=MAX_DOF).contains(&model.dof()),
            "{} joints; rbd supports 1..={MAX_DOF} (SerialModel::check)",
            model.dof()
        );
        Self {
            n: model.dof(),
            friction,
            y: RegressorMatrix::zeros(),
        }
    }

    pub fn dof(&self) -> usize {
        self.n
    }

    pub fn friction(&self) -> FrictionColumns {
        self.friction
    }

    /// Number of parameters p (columns).
    pub fn columns(&self) -> usize {
        self.friction.columns(self.n)
    }

    /// tau = Y theta (theta of length p).
    pub fn mul(&self, theta: &[f64], tau: &mut [f64]) {
        let p = self.columns();
        assert_eq!(theta.len(), p, "theta has {} entries for {p} parameters", theta.len());
        assert_eq!(tau.len(), self.n, "tau has {} entries for {} joints", tau.len(), self.n);
        for (j, t) in tau.iter_mut().enumerate() {
            *t = (0..p).map(|k| self.y[(j, k)] * theta[k]).sum();
        }
    }

    /// out = Yᵀ s (the adaptation direction of the Slotine-Li law, theta^' = -Gamma Yᵀ s).
    pub fn tr_mul(&self, s: &[f64], out: &mut [f64]) {
        let p = self.columns();
        assert_eq!(s.len(), self.n, "s has {} entries for {} joints", s.len(), self.n);
        assert_eq!(out.len(), p, "out has {} entries for {p} parameters", out.len());
        for (k, o) in out.iter_mut().enumerate() {
            *o = (0..self.n).map(|j| self.y[(j, k)] * s[j]).sum();
        }
    }
}

/// F with f = F pi, the two-velocity body force F = A(a') + ½ (v ×* A(w) + w ×* A(v)) with
/// a' = a - ½ v × w, where I u = A(u) pi, I u = [I_O ω + h × u_l; m u_l - h × ω] for
/// u = (ω, u_l). Writing v = (ω_v, v_l), w = (ω_w, w_l), a = (α_a, a_l) and expanding the
/// cross products (x× y× = y xᵀ - (x·y) 1), each group of columns reduces to
/// b = a_l + ω_w × v_l, α = α_a - ½ ω_v × ω_w, d = ω_v · ω_w, p_k = ½ (ω_v,k ω_w + ω_w,k ω_v):
/// - m: (0, b) (with w = v, the acceleration of the origin a_l + ω × v_l);
/// - h_k: (e_k × b, α × e_k + p_k - d e_k) (with w = v, the moment h × b and α × h + ω × (ω × h));
/// - I_kk: (α_k e_k + p_k × e_k, 0), I_kl: (α_l e_k + α_k e_l + p_l × e_k + p_k × e_l, 0).
#[derive(Debug, Clone, Copy)]
struct BodyRegressor {
    /// The linear part of the m column.
    m: Vector3<f64>,
    h: [Force; 3],
    /// The angular parts of the I_O columns, in [`BODY_PARAM_NAMES`]' order.
    i: [Vector3<f64>; 6],
}

impl BodyRegressor {
    #[inline]
    fn new(v: &Motion, w: &Motion, a: &Motion) -> Self {
        let (wv, ww) = (&v.ang, &w.ang);
        let b = a.lin + ww.cross(&v.lin);
        let al = a.ang - wv.cross(ww) * 0.5;
        let d = wv.dot(ww);
        // Arrays written out rather than `[0, 1, 2].map(..)`, which the compiler left as calls
        // in the hot loop (same arithmetic).
        let pk = |k: usize| (ww * wv[k] + wv * ww[k]) * 0.5;
        let p = [pk(0), pk(1), pk(2)];
        let e = [Vector3::x(), Vector3::y(), Vector3::z()];
        let hk = |k: usize| Force::new(e[k].cross(&b), al.cross(&e[k]) + p[k] - e[k] * d);
        let h = [hk(0), hk(1), hk(2)];
        let diag = |k: usize| e[k] * al[k] + p[k].cross(&e[k]);
        let off = |k: usize, l: usize| e[k] * al[l] + e[l] * al[k] + p[l].cross(&e[k]) + p[k].cross(&e[l]);
        let i = [diag(0), off(0, 1), diag(1), off(0, 2), off(1, 2), diag(2)];
        Self { m: b, h, i }
    }

    /// S_jᵀ F for a joint axis s expressed in this body's frame: row j's ten entries.
    #[inline]
    fn project(&self, s: &Motion) -> [f64; BODY_PARAMS] {
        let (h, i) = (&self.h, &self.i);
        let w = &s.ang;
        [
            s.lin.dot(&self.m),
            s.dot(&h[0]),
            s.dot(&h[1]),
            s.dot(&h[2]),
            w.dot(&i[0]),
            w.dot(&i[1]),
            w.dot(&i[2]),
            w.dot(&i[3]),
            w.dot(&i[4]),
            w.dot(&i[5]),
        ]
    }
}

/// Y(q, q', xi, zeta) in `out.y` (top-left n x p), such that Y theta =
/// M(q) zeta + C(q, q') xi + g(q) (+ F_v xi (+ F_c sign(xi))) with the Christoffel C of
/// [`crate::rnea_two_velocity`]. With xi = q' and zeta = q'' it is the inverse-dynamics
/// regressor Y(q, q', q'') of RNEA (Atkeson et al. 1986). theta's order: [`SerialModel::theta`].
/// Gravity enters through the base acceleration -g, as in RNEA.
pub fn regressor(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    xi: &[f64],
    zeta: &[f64],
    out: &mut Regressor,
) {
    let n = ws.begin(model);
    assert_eq!(out.n, n, "regressor made for another model");
    for (name, x) in [("qd", qd), ("xi", xi), ("zeta", zeta)] {
        assert_eq!(x.len(), n, "{name} has {} entries for {n} joints", x.len());
    }
    ws.update_joints(model, q);
    let y = &mut out.y;
    let mut a0 = Motion::ZERO;
    a0.lin = -model.gravity;
    // axes[j]: joint j's motion subspace S_j carried out to the current body's frame.
    let mut axes = [Motion::ZERO; MAX_DOF];
    for i in 0..n {
        let (vp, wp, ap) = if i == 0 {
            (Motion::ZERO, Motion::ZERO, a0)
        } else {
            (ws.v[i - 1], ws.w[i - 1], ws.a[i - 1])
        };
        let x = &ws.x[i];
        let s = ws.s[i];
        let wj = s * xi[i];
        let v = x.act_inv_motion(&vp) + s * qd[i];
        let w = x.act_inv_motion(&wp) + wj;
        let a = x.act_inv_motion(&ap) + s * zeta[i] + v.cross(&wj);
        ws.v[i] = v;
        ws.w[i] = w;
        ws.a[i] = a;
        for axis in &mut axes[..i] {
            *axis = x.act_inv_motion(axis);
        }
        axes[i] = s;
        let f = BodyRegressor::new(&v, &w, &a);
        let col = BODY_PARAMS * i;
        for (j, axis) in axes[..=i].iter().enumerate() {
            for (k, x) in f.project(axis).into_iter().enumerate() {
                y[(j, col + k)] = x;
            }
        }
        // Body i does not load the joints outside it.
        for j in i + 1..n {
            for k in 0..BODY_PARAMS {
                y[(j, col + k)] = 0.0;
            }
        }
    }
    let fv = BODY_PARAMS * n;
    let per_joint = out.friction.per_joint();
    for j in 0..n {
        for k in 0..n * per_joint {
            y[(j, fv + k)] = 0.0;
        }
        if per_joint >= 1 {
            y[(j, fv + j)] = xi[j];
        }
        if per_joint >= 2 {
            y[(j, fv + n + j)] = sign(xi[j]);
        }
    }
}

/// sign with sign(0) = 0, as [`crate::friction`].
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Suffixes of the ten body parameters in the order of [`crate::Inertial::pi`].
pub const BODY_PARAM_NAMES: [&str; BODY_PARAMS] =
    ["m", "mc_x", "mc_y", "mc_z", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"];

impl SerialModel {
    /// theta = [pi_1, ..., pi_n, F_v,1..n, F_c,1..n] (as far as `friction` asks), the column
    /// order of [`regressor`]: Y theta is this model's torque.
    pub fn theta(&self, friction: FrictionColumns) -> Vec<f64> {
        let mut theta = self.pi();
        if friction.per_joint() >= 1 {
            theta.extend(self.joints.iter().map(|j| j.viscous));
        }
        if friction.per_joint() >= 2 {
            theta.extend(self.joints.iter().map(|j| j.coulomb));
        }
        theta
    }

    /// Writes theta (the layout of [`SerialModel::theta`]) back into the bodies and joints,
    /// e.g. an adaptive estimate, so that the algorithms run on it. Does not allocate.
    pub fn set_theta(&mut self, theta: &[f64], friction: FrictionColumns) {
        let n = self.dof();
        let p = friction.columns(n);
        assert_eq!(theta.len(), p, "theta has {} entries for {p} parameters", theta.len());
        for (i, j) in self.joints.iter_mut().enumerate() {
            j.inertial
                .pi
                .copy_from_slice(&theta[BODY_PARAMS * i..BODY_PARAMS * (i + 1)]);
            if friction.per_joint() >= 1 {
                j.viscous = theta[BODY_PARAMS * n + i];
            }
            if friction.per_joint() >= 2 {
                j.coulomb = theta[BODY_PARAMS * n + n + i];
            }
        }
    }

    /// The parameters' names in theta's order, from the model: `link3.m`, `link3.mc_x`, ...,
    /// `link3.Izz` (the body's name), then `joint3.fv`, `joint3.fc` (the joint's name).
    pub fn param_names(&self, friction: FrictionColumns) -> Vec<String> {
        let mut names: Vec<String> = self
            .joints
            .iter()
            .flat_map(|j| BODY_PARAM_NAMES.iter().map(move |p| format!("{}.{p}", j.body_name)))
            .collect();
        if friction.per_joint() >= 1 {
            names.extend(self.joints.iter().map(|j| format!("{}.fv", j.name)));
        }
        if friction.per_joint() >= 2 {
            names.extend(self.joints.iter().map(|j| format!("{}.fc", j.name)));
        }
        names
    }

    /// The index in theta of a parameter named as [`SerialModel::param_names`] names it.
    pub fn param_index(&self, name: &str, friction: FrictionColumns) -> Option<usize> {
        let (owner, key) = name.rsplit_once('.')?;
        let n = self.dof();
        if let Some(k) = BODY_PARAM_NAMES.iter().position(|p| *p == key) {
            let i = self.joints.iter().position(|j| j.body_name == owner)?;
            return Some(BODY_PARAMS * i + k);
        }
        let i = self.joints.iter().position(|j| j.name == owner)?;
        match key {
            "fv" if friction.per_joint() >= 1 => Some(BODY_PARAMS * n + i),
            "fc" if friction.per_joint() >= 2 => Some(BODY_PARAMS * n + n + i),
            _ => None,
        }
    }
}

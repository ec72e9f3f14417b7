//! The joint-space inertia matrix by the composite-rigid-body algorithm (Featherstone Table 6.2)
//! and forward dynamics by CRBA + Cholesky (§6.5), the alternative to ABA.

use crate::model::SerialModel;
use crate::rnea::rnea;
use crate::workspace::{JointMatrix, Workspace};

/// M(q) in the top-left n x n of `m` (symmetric positive definite for a physical model).
/// Composite inertias from the tip inwards, I^c_{i-1} += ^{i-1}X*_i I^c_i ^iX_{i-1}; then
/// F = I^c_i S_i, H_ii = S_iᵀ F, and F carried to each ancestor j gives H_ij = S_jᵀ F.
pub fn crba(model: &SerialModel, ws: &mut Workspace, q: &[f64], m: &mut JointMatrix) {
    let n = ws.begin(model);
    ws.update_joints(model, q);
    ws.ic[..n].copy_from_slice(&ws.inertia[..n]);
    for i in (0..n).rev() {
        if i > 0 {
            let c = ws.x[i].act_inertia(&ws.ic[i]);
            ws.ic[i - 1] += c;
        }
        let mut f = ws.ic[i].mul_motion(&ws.s[i]);
        m[(i, i)] = ws.s[i].dot(&f);
        for j in (0..i).rev() {
            f = ws.x[j + 1].act_force(&f);
            let h = ws.s[j].dot(&f);
            m[(i, j)] = h;
            m[(j, i)] = h;
        }
    }
}

/// The matrix is not positive definite (pivot `index` is not positive): a massless chain end or
/// inconsistent inertial parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotPositiveDefinite {
    pub index: usize,
}

impl std::fmt::Display for NotPositiveDefinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the joint-space inertia matrix is not positive definite (pivot {})",
            self.index
        )
    }
}

impl std::error::Error for NotPositiveDefinite {}

/// In-place Cholesky factorisation M = L Lᵀ of the top-left n x n (L in the lower triangle; the
/// strict upper triangle is left as it was).
pub fn cholesky_in_place(m: &mut JointMatrix, n: usize) -> Result<(), NotPositiveDefinite> {
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite { index: j });
        }
        let l = d.sqrt();
        m[(j, j)] = l;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / l;
        }
    }
    Ok(())
}

/// Solves L Lᵀ x = b in place (`l` from [`cholesky_in_place`]).
pub fn cholesky_solve(l: &JointMatrix, n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// q'' = M(q)⁻¹ (tau - C(q, q') q' - g(q)) by CRBA, RNEA (for the bias C q' + g) and Cholesky.
pub fn forward_dynamics_cholesky(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<(), NotPositiveDefinite> {
    let n = ws.begin(model);
    assert_eq!(tau.len(), n, "tau has {} entries for {n} joints", tau.len());
    assert_eq!(qdd.len(), n, "qdd has {} entries for {n} joints", qdd.len());
    let zero = [0.0; crate::MAX_DOF];
    let mut bias = [0.0; crate::MAX_DOF];
    rnea(model, ws, q, qd, &zero[..n], &mut bias[..n]);
    let mut m = JointMatrix::zeros();
    crba(model, ws, q, &mut m);
    cholesky_in_place(&mut m, n)?;
    for i in 0..n {
        qdd[i] = tau[i] - bias[i];
    }
    cholesky_solve(&m, n, qdd);
    Ok(())
}

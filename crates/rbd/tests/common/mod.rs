//! Helpers shared by the integration tests: random chains and states, dense views of the
//! algorithms' outputs, comparisons.
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};
use rbd::sample::{random_chain, Rng};
use rbd::{JointMatrix, SerialModel, Workspace};

/// Chains of every size 1..=MAX_DOF, `per_size` random ones each (seeded: reproducible).
pub fn chains(per_size: u64) -> Vec<SerialModel> {
    (1..=rbd::MAX_DOF)
        .flat_map(|n| (0..per_size).map(move |s| random_chain(1000 * n as u64 + s, n)))
        .collect()
}

/// A random state: q in [-pi, pi) (prismatic joints then travel up to pi m, fine for a test),
/// and velocities and accelerations in [-2, 2).
pub fn vector(rng: &mut Rng, n: usize, half_width: f64) -> Vec<f64> {
    let mut v = vec![0.0; n];
    rng.fill(&mut v, half_width);
    v
}

pub fn mass_matrix(model: &SerialModel, ws: &mut Workspace, q: &[f64]) -> DMatrix<f64> {
    let mut m = JointMatrix::zeros();
    rbd::crba(model, ws, q, &mut m);
    top_left(&m, model.dof())
}

pub fn coriolis(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    let mut c = JointMatrix::zeros();
    rbd::coriolis_matrix(model, ws, q, qd, &mut c);
    top_left(&c, model.dof())
}

pub fn gravity(model: &SerialModel, ws: &mut Workspace, q: &[f64]) -> DVector<f64> {
    let mut g = vec![0.0; model.dof()];
    rbd::gravity(model, ws, q, &mut g);
    DVector::from_vec(g)
}

pub fn rnea(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    let mut tau = vec![0.0; model.dof()];
    rbd::rnea(model, ws, q, qd, qdd, &mut tau);
    DVector::from_vec(tau)
}

pub fn aba(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64], tau: &[f64]) -> DVector<f64> {
    let mut qdd = vec![0.0; model.dof()];
    rbd::aba(model, ws, q, qd, tau, &mut qdd);
    DVector::from_vec(qdd)
}

pub fn top_left(m: &JointMatrix, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| m[(i, j)])
}

/// q + h dq.
pub fn step(q: &[f64], dq: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(dq).map(|(a, b)| a + h * b).collect()
}

/// |a - b| <= tol (1 + |b|), entry by entry, with a message naming the model and quantity.
pub fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()) && x.is_finite(),
            "{what}[{k}]: {x} vs {y} (difference {:e}, tolerance {tol:e})",
            (x - y).abs()
        );
    }
}

pub fn assert_close_m(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
    assert_eq!(a.shape(), b.shape(), "{what}: shapes");
    assert_close(a.as_slice(), b.as_slice(), tol, what);
}

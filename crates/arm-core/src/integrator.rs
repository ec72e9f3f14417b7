//! Fixed-step integration of the forward dynamics q'' = M^-1 (tau - C q' - F q' - g).

use crate::model::{ArmModel, VecN};

/// The inertia matrix was not positive definite, so q'' is undefined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularInertia;

impl std::fmt::Display for SingularInertia {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "inertia matrix M(q) is not positive definite")
    }
}
impl std::error::Error for SingularInertia {}

/// One classical Runge-Kutta 4 step of length h with tau held constant (zero-order hold).
pub fn rk4_step<const N: usize, const P: usize, M: ArmModel<N, P>>(
    model: &M,
    q: &VecN<N>,
    qd: &VecN<N>,
    tau: &VecN<N>,
    h: f64,
) -> Result<(VecN<N>, VecN<N>), SingularInertia> {
    let acc = |q: &VecN<N>, qd: &VecN<N>| model.forward_dynamics(q, qd, tau).ok_or(SingularInertia);
    let k1v = *qd;
    let k1a = acc(q, qd)?;
    let k2v = qd + k1a * (h / 2.0);
    let k2a = acc(&(q + k1v * (h / 2.0)), &k2v)?;
    let k3v = qd + k2a * (h / 2.0);
    let k3a = acc(&(q + k2v * (h / 2.0)), &k3v)?;
    let k4v = qd + k3a * h;
    let k4a = acc(&(q + k3v * h), &k4v)?;
    let q_next = q + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
    let qd_next = qd + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (h / 6.0);
    Ok((q_next, qd_next))
}

/// Integrate over `period` in `substeps` equal RK4 steps with tau held constant.
pub fn rk4_hold<const N: usize, const P: usize, M: ArmModel<N, P>>(
    model: &M,
    q: &VecN<N>,
    qd: &VecN<N>,
    tau: &VecN<N>,
    period: f64,
    substeps: u32,
) -> Result<(VecN<N>, VecN<N>), SingularInertia> {
    let h = period / f64::from(substeps.max(1));
    let (mut q, mut qd) = (*q, *qd);
    for _ in 0..substeps.max(1) {
        (q, qd) = rk4_step(model, &q, &qd, tau, h)?;
    }
    Ok((q, qd))
}

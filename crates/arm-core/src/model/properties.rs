//! Property checks shared by every model's tests: the structural facts of rigid-body dynamics.

use super::{ArmModel, MatN, VecN};
use crate::integrator::rk4_step;
use crate::rng::SplitMix64;

pub fn random_vec<const N: usize>(rng: &mut SplitMix64, scale: f64) -> VecN<N> {
    VecN::<N>::from_fn(|_, _| rng.uniform(-scale, scale))
}

/// M symmetric positive definite at random configurations.
pub fn check_mass_matrix_spd<const N: usize, const P: usize>(m: &impl ArmModel<N, P>) {
    let mut rng = SplitMix64::new(1);
    for _ in 0..200 {
        let q = random_vec::<N>(&mut rng, 3.0);
        let mm = m.mass_matrix(&q);
        assert!((mm - mm.transpose()).norm() < 1e-12, "M not symmetric at {q:?}");
        assert!(mm.cholesky().is_some(), "M not positive definite at {q:?}: {mm}");
        let x = random_vec::<N>(&mut rng, 1.0);
        assert!(x.dot(&(mm * x)) > 0.0, "x^T M x <= 0 at {q:?}");
    }
}

/// x^T (M' - 2C) x = 0 with M' = sum_k dM/dq_k q'_k (central differences).
pub fn check_skew_symmetry<const N: usize, const P: usize>(m: &impl ArmModel<N, P>) {
    let mut rng = SplitMix64::new(2);
    let h = 1e-6;
    for _ in 0..200 {
        let q = random_vec::<N>(&mut rng, 3.0);
        let qd = random_vec::<N>(&mut rng, 2.0);
        let x = random_vec::<N>(&mut rng, 1.0);
        let mdot: MatN<N> = (m.mass_matrix(&(q + qd * h)) - m.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let n = mdot - 2.0 * m.coriolis(&q, &qd);
        let quad = x.dot(&(n * x));
        assert!(quad.abs() < 1e-6, "x^T(M'-2C)x = {quad} at q={q:?} qd={qd:?}");
        assert!((n + n.transpose()).norm() < 1e-6, "M' - 2C not skew at q={q:?}");
    }
}

/// Y(q,q',xi,zeta) theta == M zeta + C xi + F xi + g, at the model's own theta and at a random one.
pub fn check_regressor<const N: usize, const P: usize>(m: &impl ArmModel<N, P>) {
    let mut rng = SplitMix64::new(3);
    let mut other = m.clone();
    for i in 0..200 {
        if i % 2 == 1 {
            other.set_theta(&nalgebra::SVector::<f64, P>::from_fn(|_, _| rng.uniform(0.1, 3.0)));
        }
        let q = random_vec::<N>(&mut rng, 3.0);
        let qd = random_vec::<N>(&mut rng, 2.0);
        let xi = random_vec::<N>(&mut rng, 2.0);
        let zeta = random_vec::<N>(&mut rng, 5.0);
        let y = other.regressor(&q, &qd, &xi, &zeta);
        let lhs = y * other.theta();
        let rhs = other.inverse_dynamics(&q, &qd, &xi, &zeta);
        assert!(
            (lhs - rhs).norm() < 1e-10 * (1.0 + rhs.norm()),
            "Y theta = {lhs:?}, model gives {rhs:?}"
        );
        // Y does not depend on theta: the regressor of another estimate is the same matrix.
        assert!((m.regressor(&q, &qd, &xi, &zeta) - y).norm() < 1e-12);
    }
}

/// g = dU/dq (central differences), so the energy used in the conservation test is the right one.
pub fn check_gravity_is_potential_gradient<const N: usize, const P: usize>(m: &impl ArmModel<N, P>) {
    let mut rng = SplitMix64::new(4);
    let h = 1e-6;
    for _ in 0..100 {
        let q = random_vec::<N>(&mut rng, 3.0);
        let grad = VecN::<N>::from_fn(|k, _| {
            let mut e = VecN::<N>::zeros();
            e[k] = h;
            (m.potential_energy(&(q + e)) - m.potential_energy(&(q - e))) / (2.0 * h)
        });
        assert!((grad - m.gravity(&q)).norm() < 1e-6 * (1.0 + grad.norm()));
    }
}

/// Free motion without friction and torque: total energy stays constant to RK4 accuracy.
/// Returns the largest relative drift seen.
pub fn energy_drift_free_motion<const N: usize, const P: usize>(
    m: &impl ArmModel<N, P>,
    q0: VecN<N>,
    qd0: VecN<N>,
    dt: f64,
) -> f64 {
    let (mut q, mut qd) = (q0, qd0);
    let e0 = m.energy(&q, &qd);
    let scale = e0.abs().max(1.0);
    let mut worst = 0.0f64;
    let tau = VecN::<N>::zeros();
    for _ in 0..(5.0 / dt).round() as usize {
        (q, qd) = rk4_step(m, &q, &qd, &tau, dt).expect("M invertible");
        worst = worst.max((m.energy(&q, &qd) - e0).abs() / scale);
    }
    worst
}

pub fn assert_close<const R: usize, const C: usize>(
    got: &nalgebra::SMatrix<f64, R, C>,
    want: &[f64],
    tol: f64,
    what: &str,
) {
    let w = nalgebra::SMatrix::<f64, R, C>::from_row_slice(want);
    assert!((got - w).amax() < tol, "{what}: got {got}, want {w}");
}

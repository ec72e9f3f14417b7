//! The parameter update shared by every adaptive law, with the standard protections against
//! parameter drift (control-equations.md, "Keeping adaptation honest"):
//!
//!   theta^' = -Gamma (g + sigma theta^ + e ||s|| theta^)   while ||s|| > dead_zone, else 0,
//!
//! followed by projection onto the box lo <= theta^ <= hi. `g` is the law's gradient term
//! (Y^T s for Slotine-Li, Phi^T B^T P x for the inverse-dynamics laws). All protections are off by
//! default (sigma = e = dead_zone = 0, unbounded box): then this is exactly the plain law.

use nalgebra::{SMatrix, SVector};

#[derive(Debug, Clone, PartialEq)]
pub struct Adaptation<const P: usize> {
    /// Adaptation gain Gamma (symmetric positive definite).
    pub gamma: SMatrix<f64, P, P>,
    /// sigma-modification: leakage towards zero, sigma >= 0.
    pub sigma: f64,
    /// e-modification: leakage scaled by ||s||, e >= 0.
    pub e_mod: f64,
    /// Adapt only while ||s|| exceeds this (>= 0).
    pub dead_zone: f64,
    /// Projection box (lower, upper); infinite bounds = no projection.
    pub lower: SVector<f64, P>,
    pub upper: SVector<f64, P>,
}

impl<const P: usize> Adaptation<P> {
    /// The plain law theta^' = -Gamma g, no protection.
    pub fn plain(gamma: SMatrix<f64, P, P>) -> Self {
        Self {
            gamma,
            sigma: 0.0,
            e_mod: 0.0,
            dead_zone: 0.0,
            lower: SVector::repeat(f64::NEG_INFINITY),
            upper: SVector::repeat(f64::INFINITY),
        }
    }

    /// One explicit-Euler step of length `dt` (the real elapsed time of the tick).
    /// `error_norm` is ||s|| (or ||x||): the signal the dead zone and e-modification look at.
    #[inline]
    pub fn step(&self, theta: &mut SVector<f64, P>, gradient: &SVector<f64, P>, error_norm: f64, dt: f64) {
        if error_norm <= self.dead_zone || dt <= 0.0 {
            return;
        }
        let leak = self.sigma + self.e_mod * error_norm;
        let rate = -(self.gamma * (gradient + *theta * leak));
        *theta += rate * dt;
        self.project(theta);
    }

    /// Clamp onto the box (the Euclidean projection for a box, so V does not increase when the
    /// true parameters lie inside it and Gamma is diagonal).
    #[inline]
    pub fn project(&self, theta: &mut SVector<f64, P>) {
        for i in 0..P {
            theta[i] = theta[i].clamp(self.lower[i], self.upper[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_step_is_minus_gamma_gradient() {
        let a = Adaptation::<2>::plain(SMatrix::<f64, 2, 2>::new(2.0, 0.0, 0.0, 3.0));
        let mut th = SVector::<f64, 2>::new(1.0, 1.0);
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 1.0, 0.1);
        assert!((th - SVector::<f64, 2>::new(0.8, 1.3)).norm() < 1e-15);
    }

    #[test]
    fn dead_zone_freezes_and_projection_clamps() {
        let mut a = Adaptation::<2>::plain(SMatrix::identity() * 10.0);
        a.dead_zone = 0.5;
        a.lower = SVector::<f64, 2>::new(0.0, 0.0);
        a.upper = SVector::<f64, 2>::new(1.0, 1.0);
        let mut th = SVector::<f64, 2>::new(0.5, 0.5);
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 0.4, 1.0);
        assert_eq!(
            th,
            SVector::<f64, 2>::new(0.5, 0.5),
            "inside the dead zone nothing moves"
        );
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 0.6, 1.0);
        assert_eq!(th, SVector::<f64, 2>::new(0.0, 1.0), "projected onto the box");
    }

    #[test]
    fn sigma_modification_leaks_towards_zero() {
        let mut a = Adaptation::<1>::plain(SMatrix::identity());
        a.sigma = 1.0;
        let mut th = SVector::<f64, 1>::new(1.0);
        for _ in 0..1000 {
            a.step(&mut th, &SVector::zeros(), 1.0, 1e-3);
        }
        assert!((th[0] - (-1.0f64).exp()).abs() < 1e-3, "{}", th[0]);
    }
}

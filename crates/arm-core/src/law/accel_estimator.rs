//! Joint-acceleration estimate for the inverse-dynamics adaptive laws, whose regressor
//! Y(q, q', q'') needs q'' (docs/EQUATIONS.md, "Adaptive computed torque": "Needs
//! measured/estimated q''").
//!
//! Filtered differentiation of the measured velocity:
//!   raw_k = (q'_k - q'_(k-1)) / dt_k,
//!   y_k   = a_k y_(k-1) + (1 - a_k) raw_k,   a_k = exp(-2 pi f_c dt_k),
//! i.e. the first-order low-pass 1 / (1 + s / (2 pi f_c)) discretised exactly (step-invariant /
//! zero-order-hold equivalent) with the real elapsed dt of each tick, so an irregular period
//! changes the filter coefficient, not its cutoff. (This is the step-invariant form without the
//! extra sample of delay: y_k uses raw_k.) At a frequency w well below the cutoff the estimate lags
//! the true q'' by tau = 1 / (2 pi f_c) to first order: the filter's delay a dt / (1 - a) =
//! tau - dt / 2 + O(dt^2 / tau) plus the half sample of the backward difference.
//! `cutoff_hz = inf` gives the raw backward difference.

use crate::model::VecN;

#[derive(Debug, Clone, PartialEq)]
pub struct AccelEstimator<const N: usize> {
    /// Low-pass cutoff in Hz (> 0).
    pub cutoff_hz: f64,
    prev_qd: VecN<N>,
    estimate: VecN<N>,
    primed: bool,
}

impl<const N: usize> AccelEstimator<N> {
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            prev_qd: VecN::zeros(),
            estimate: VecN::zeros(),
            primed: false,
        }
    }

    /// Feed the velocity of this tick, `dt` seconds after the previous one; returns the q''
    /// estimate. The first tick (or any tick with dt <= 0, where no difference can be formed)
    /// only records q' and returns the current estimate (zero on the first tick).
    #[inline]
    pub fn update(&mut self, qd: &VecN<N>, dt: f64) -> VecN<N> {
        if !self.primed || dt <= 0.0 {
            self.prev_qd = *qd;
            self.primed = true;
            return self.estimate;
        }
        let raw = (qd - self.prev_qd) / dt;
        let a = (-2.0 * core::f64::consts::PI * self.cutoff_hz * dt).exp();
        self.estimate = self.estimate * a + raw * (1.0 - a);
        self.prev_qd = *qd;
        self.estimate
    }

    /// The last estimate.
    pub fn estimate(&self) -> &VecN<N> {
        &self.estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use std::f64::consts::PI;

    #[test]
    fn first_tick_returns_zero() {
        let mut f = AccelEstimator::<2>::new(50.0);
        assert_eq!(f.update(&VecN::<2>::new(3.0, -1.0), 0.0), VecN::<2>::zeros());
        // Constant velocity afterwards: still zero (no spurious step from the initial state).
        assert_eq!(f.update(&VecN::<2>::new(3.0, -1.0), 1e-3), VecN::<2>::zeros());
    }

    #[test]
    fn tracks_a_slow_sinusoid_within_the_lag_bound() {
        // q' = sin(w t), q'' = w cos(w t), 1 Hz against a 50 Hz cutoff at 1 kHz. A pure delay tau
        // = 1 / w_c gives an error amplitude w (w tau) to first order (the gain error is second
        // order), here 0.126 rad/s^2 on an amplitude of 6.28.
        let (fc, dt, w) = (50.0, 1e-3, 2.0 * PI);
        let wc = 2.0 * PI * fc;
        let bound = w * w / wc;
        let mut f = AccelEstimator::<1>::new(fc);
        let mut worst = 0.0f64;
        for k in 0..3000 {
            let t = k as f64 * dt;
            let est = f.update(&VecN::<1>::new((w * t).sin()), if k == 0 { 0.0 } else { dt });
            if t > 1.0 {
                worst = worst.max((est[0] - w * (w * t).cos()).abs());
            }
        }
        // Must be lag-dominated: within the bound, but not much below it either.
        assert!(
            worst < 1.1 * bound && worst > 0.9 * bound,
            "worst {worst}, lag bound {bound}"
        );
        assert!(worst < 0.03 * w, "worst {worst} vs amplitude {w}");
        // Irregular dt: the exact discretisation keeps the same cutoff.
        let mut f = AccelEstimator::<1>::new(fc);
        let mut rng = SplitMix64::new(7);
        let (mut t, mut worst_j) = (0.0, 0.0f64);
        f.update(&VecN::<1>::new(0.0), 0.0);
        while t < 3.0 {
            let h = rng.uniform(0.5e-3, 1.5e-3);
            t += h;
            let est = f.update(&VecN::<1>::new((w * t).sin()), h);
            if t > 1.0 {
                worst_j = worst_j.max((est[0] - w * (w * t).cos()).abs());
            }
        }
        assert!(worst_j < 1.3 * bound, "jittered dt: worst {worst_j}, bound {bound}");
    }

    #[test]
    fn attenuates_velocity_noise_as_predicted() {
        // White noise n on q' (std sigma). Raw difference: variance 2 sigma^2 / dt^2. Through the
        // filter, (1 - a)(1 - z^-1) / (1 - a z^-1) has white-noise power gain (1 - a)^2 2 / (1 + a),
        // so the rms ratio filtered / raw is (1 - a) / sqrt(1 + a) (0.086 for 20 Hz at 1 kHz).
        // The estimator is linear: run it on the noise alone.
        let (fc, dt) = (20.0, 1e-3);
        let a = (-2.0 * PI * fc * dt).exp();
        let predicted = (1.0 - a) / (1.0 + a).sqrt();
        let mut f = AccelEstimator::<1>::new(fc);
        let mut rng = SplitMix64::new(42);
        let (mut prev, mut raw2, mut est2) = (0.0, 0.0, 0.0);
        let n = 40_000;
        for k in 0..n {
            let noise = rng.uniform(-1e-3, 1e-3);
            let est = f.update(&VecN::<1>::new(noise), if k == 0 { 0.0 } else { dt });
            if k > 100 {
                raw2 += ((noise - prev) / dt).powi(2);
                est2 += est[0] * est[0];
            }
            prev = noise;
        }
        let ratio = (est2 / raw2).sqrt();
        assert!(
            (ratio / predicted - 1.0).abs() < 0.1 && ratio < 0.1,
            "rms ratio {ratio}, predicted {predicted}"
        );
    }
}

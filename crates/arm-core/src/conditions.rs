//! Test conditions applied to the simulated plant, all seedable and reproducible: measurement
//! noise on q and q', a torque disturbance tau_d (M q'' + C q' + F q' + g + tau_d = tau), and an
//! abrupt change of the true parameters (e.g. a payload picked up) at a given time.

use crate::model::VecN;
use crate::rng::SplitMix64;
use nalgebra::SVector;

/// Gaussian measurement noise added to the published state.
#[derive(Debug, Clone)]
pub struct MeasurementNoise {
    pub q_std: f64,
    pub qd_std: f64,
    rng: SplitMix64,
}

impl MeasurementNoise {
    pub fn new(q_std: f64, qd_std: f64, seed: u64) -> Self {
        Self {
            q_std,
            qd_std,
            rng: SplitMix64::new(seed),
        }
    }
    /// The measured state for the true (q, q').
    pub fn measure<const N: usize>(&mut self, q: &VecN<N>, qd: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let mut mq = *q;
        let mut mqd = *qd;
        for j in 0..N {
            mq[j] += self.q_std * self.rng.gaussian();
            mqd[j] += self.qd_std * self.rng.gaussian();
        }
        (mq, mqd)
    }
}

/// Torque disturbance tau_d(t) acting against the actuators.
#[derive(Debug, Clone)]
pub enum Disturbance<const N: usize> {
    Constant {
        torque: VecN<N>,
    },
    /// tau_d = A sin(w t), per joint amplitude, one frequency.
    Sinusoid {
        amplitude: VecN<N>,
        omega: f64,
    },
    /// Gaussian, redrawn every plant step.
    Noise {
        std: VecN<N>,
        rng: SplitMix64,
    },
}

impl<const N: usize> Disturbance<N> {
    pub fn at(&mut self, t: f64) -> VecN<N> {
        match self {
            Disturbance::Constant { torque } => *torque,
            Disturbance::Sinusoid { amplitude, omega } => *amplitude * (*omega * t).sin(),
            Disturbance::Noise { std, rng } => VecN::<N>::from_fn(|j, _| std[j] * rng.gaussian()),
        }
    }
}

/// From time `at` on, the plant's true parameters are `theta`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterChange<const P: usize> {
    pub at: f64,
    pub theta: SVector<f64, P>,
}

/// Everything the plant is subjected to besides the commanded torque.
#[derive(Debug, Clone, Default)]
pub struct Conditions<const N: usize, const P: usize> {
    pub noise: Option<MeasurementNoise>,
    pub disturbance: Option<Disturbance<N>>,
    pub change: Option<ParameterChange<P>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_seeded_and_scaled() {
        let (q, qd) = (VecN::<2>::new(1.0, 2.0), VecN::<2>::zeros());
        let mut a = MeasurementNoise::new(1e-3, 0.0, 7);
        let mut b = MeasurementNoise::new(1e-3, 0.0, 7);
        let (ma, mb) = (a.measure(&q, &qd), b.measure(&q, &qd));
        assert_eq!(ma, mb);
        assert!((ma.0 - q).amax() < 1e-2 && ma.0 != q);
        assert_eq!(ma.1, qd, "zero std leaves q' exact");
    }

    #[test]
    fn sinusoidal_disturbance() {
        let mut d = Disturbance::Sinusoid {
            amplitude: VecN::<1>::new(2.0),
            omega: 3.0,
        };
        assert!((d.at(0.5)[0] - 2.0 * 1.5f64.sin()).abs() < 1e-15);
    }
}

//! Shared pieces of the closed-loop law tests.

use crate::model::VecN;
use crate::trajectory::Trajectory;

/// The lecture trajectory q_d = (sin t, cos t).
pub fn sin_cos_traj() -> Trajectory<2> {
    Trajectory::Sinusoid {
        amplitude: VecN::<2>::new(1.0, 1.0),
        omega: VecN::<2>::new(1.0, 1.0),
        phase: VecN::<2>::new(0.0, std::f64::consts::FRAC_PI_2),
        offset: VecN::<2>::zeros(),
    }
}

//! Desired trajectories q_d(t) with their first two derivatives.

use crate::model::VecN;

/// Desired position, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Desired<const N: usize> {
    pub q: VecN<N>,
    pub qd: VecN<N>,
    pub qdd: VecN<N>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory<const N: usize> {
    /// Constant set point.
    Hold { q: VecN<N> },
    /// Per joint: q_d = offset + A sin(w t + phase).
    Sinusoid {
        amplitude: VecN<N>,
        omega: VecN<N>,
        phase: VecN<N>,
        offset: VecN<N>,
    },
    /// Source 002: q1d = 1.5 + cos 2t - cos 4t, q2d = 1.5 + sin t + sin 2t (2-DOF only).
    SadeghHorowitz,
}

impl<const N: usize> Trajectory<N> {
    /// DOF counts this trajectory is defined for (`None` = any).
    pub fn required_dof(&self) -> Option<usize> {
        match self {
            Trajectory::SadeghHorowitz => Some(2),
            _ => None,
        }
    }

    pub fn eval(&self, t: f64) -> Desired<N> {
        match self {
            Trajectory::Hold { q } => Desired {
                q: *q,
                qd: VecN::zeros(),
                qdd: VecN::zeros(),
            },
            Trajectory::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                let mut d = Desired {
                    q: *offset,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                for j in 0..N {
                    let (a, w) = (amplitude[j], omega[j]);
                    let (s, c) = (w * t + phase[j]).sin_cos();
                    d.q[j] += a * s;
                    d.qd[j] = a * w * c;
                    d.qdd[j] = -a * w * w * s;
                }
                d
            }
            Trajectory::SadeghHorowitz => {
                let mut d = Desired {
                    q: VecN::zeros(),
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                if N >= 2 {
                    d.q[0] = 1.5 + (2.0 * t).cos() - (4.0 * t).cos();
                    d.qd[0] = -2.0 * (2.0 * t).sin() + 4.0 * (4.0 * t).sin();
                    d.qdd[0] = -4.0 * (2.0 * t).cos() + 16.0 * (4.0 * t).cos();
                    d.q[1] = 1.5 + t.sin() + (2.0 * t).sin();
                    d.qd[1] = t.cos() + 2.0 * (2.0 * t).cos();
                    d.qdd[1] = -t.sin() - 4.0 * (2.0 * t).sin();
                }
                d
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives agree with central differences of q_d.
    fn check_derivatives<const N: usize>(tr: &Trajectory<N>) {
        let h = 1e-5;
        for k in 0..50 {
            let t = 0.137 * k as f64;
            let (m, p, c) = (tr.eval(t - h), tr.eval(t + h), tr.eval(t));
            assert!(((p.q - m.q) / (2.0 * h) - c.qd).amax() < 1e-6, "qd at t={t}");
            assert!(((p.qd - m.qd) / (2.0 * h) - c.qdd).amax() < 1e-5, "qdd at t={t}");
        }
    }

    #[test]
    fn sinusoid_derivatives_and_values() {
        let tr = Trajectory::<2>::Sinusoid {
            amplitude: VecN::<2>::new(1.0, 1.0),
            omega: VecN::<2>::new(1.0, 1.0),
            phase: VecN::<2>::new(0.0, std::f64::consts::FRAC_PI_2),
            offset: VecN::<2>::zeros(),
        };
        check_derivatives(&tr);
        // (sin t, cos t)
        let d = tr.eval(0.7);
        assert!((d.q[0] - 0.7f64.sin()).abs() < 1e-15 && (d.q[1] - 0.7f64.cos()).abs() < 1e-15);
    }

    #[test]
    fn sadegh_horowitz_derivatives_and_start() {
        let tr = Trajectory::<2>::SadeghHorowitz;
        check_derivatives(&tr);
        let d = tr.eval(0.0);
        assert_eq!(d.q, VecN::<2>::new(1.5, 1.5));
    }

    #[test]
    fn hold_is_at_rest() {
        let tr = Trajectory::<1>::Hold { q: VecN::<1>::new(0.4) };
        let d = tr.eval(3.0);
        assert_eq!((d.q[0], d.qd[0], d.qdd[0]), (0.4, 0.0, 0.0));
    }
}

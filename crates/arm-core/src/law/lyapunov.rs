//! The Lyapunov equation of the computed-torque error system with diagonal gains.
//!
//! x = [q~; q~'], A = [[0, I], [-K_p, -K_d]], B = [0; I], A^T P + P A = -Q with
//! Q = diag(Q_1, Q_2) (position and velocity weights). With diagonal gains the system splits
//! into one 2x2 problem per joint, solved in closed form:
//!   p12 = q1 / (2 kp),  p22 = (p12 + q2 / 2) / kd,  p11 = kp p22 + kd p12.

use crate::model::VecN;

/// P of one joint: [[p11, p12], [p12, p22]].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointP {
    pub p11: f64,
    pub p12: f64,
    pub p22: f64,
}

/// The solution P of A^T P + P A = -Q, stored per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorLyapunov<const N: usize> {
    pub joints: [JointP; N],
}

impl<const N: usize> ErrorLyapunov<N> {
    /// Solve for diagonal gains kp, kd > 0 and weights q_pos, q_vel > 0.
    pub fn solve(kp: &VecN<N>, kd: &VecN<N>, q_pos: &VecN<N>, q_vel: &VecN<N>) -> Self {
        let joints = core::array::from_fn(|i| {
            let p12 = q_pos[i] / (2.0 * kp[i]);
            let p22 = (p12 + q_vel[i] / 2.0) / kd[i];
            JointP {
                p11: kp[i] * p22 + kd[i] * p12,
                p12,
                p22,
            }
        });
        Self { joints }
    }

    /// w = B^T P x = P21 q~ + P22 q~' (the velocity rows of P x).
    #[inline]
    pub fn bt_p_x(&self, q_err: &VecN<N>, qd_err: &VecN<N>) -> VecN<N> {
        VecN::<N>::from_fn(|i, _| self.joints[i].p12 * q_err[i] + self.joints[i].p22 * qd_err[i])
    }

    /// x^T P x.
    pub fn quadratic(&self, q_err: &VecN<N>, qd_err: &VecN<N>) -> f64 {
        (0..N)
            .map(|i| {
                let j = &self.joints[i];
                j.p11 * q_err[i] * q_err[i] + 2.0 * j.p12 * q_err[i] * qd_err[i] + j.p22 * qd_err[i] * qd_err[i]
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_the_lyapunov_equation_and_is_positive_definite() {
        let (kp, kd) = (VecN::<2>::new(100.0, 49.0), VecN::<2>::new(20.0, 14.0));
        let (q1, q2) = (VecN::<2>::new(1.0, 3.0), VecN::<2>::new(2.0, 0.5));
        let l = ErrorLyapunov::solve(&kp, &kd, &q1, &q2);
        for i in 0..2 {
            let a = nalgebra::Matrix2::new(0.0, 1.0, -kp[i], -kd[i]);
            let j = l.joints[i];
            let p = nalgebra::Matrix2::new(j.p11, j.p12, j.p12, j.p22);
            let res = a.transpose() * p + p * a + nalgebra::Matrix2::new(q1[i], 0.0, 0.0, q2[i]);
            assert!(res.amax() < 1e-12, "residual {res}");
            assert!(p.cholesky().is_some(), "P not positive definite: {p}");
        }
        let (e, ed) = (VecN::<2>::new(0.1, -0.2), VecN::<2>::new(0.3, 0.05));
        let w = l.bt_p_x(&e, &ed);
        assert!((w[0] - (l.joints[0].p12 * 0.1 + l.joints[0].p22 * 0.3)).abs() < 1e-15);
        assert!(l.quadratic(&e, &ed) > 0.0);
    }
}

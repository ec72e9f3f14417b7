//! Robust passivity-based control (Spong; source 003, section 6.1.8, eqs. (9)-(16);
//! docs/EQUATIONS.md, "Robust passivity-based"):
//!
//!   tau = Y(q, q', q'_r, q''_r) (theta0 + dtheta) - K s,
//!   dtheta = -rho w / ||w||   if ||w|| > eps,   -(rho / eps) w   otherwise,   w = Y^T s,
//!
//! with q'_r = q'_d - Lambda q~, q''_r = q''_d - Lambda q~', s = q~' + Lambda q~ and a fixed
//! nominal theta0 with ||theta - theta0|| <= rho. Closed loop: M s' + C s + F s + K s
//! = Y (theta0 - theta + dtheta). With V = 1/2 s^T M s (M' - 2C skew):
//!   V' <= -s^T K s + w^T (theta0 - theta) + w^T dtheta,
//! where w^T (theta0 - theta) - rho ||w|| <= 0 outside the ball ||w|| <= eps and
//! rho ||w|| - (rho/eps) ||w||^2 <= rho eps / 4 inside it, so V' <= -s^T K s + rho eps / 4:
//! s (hence q~) is uniformly ultimately bounded, V -> <= rho eps m_max / (8 k_min), and the bound
//! shrinks with eps. The source's Lyapunov function adds q~^T Lambda K q~ (same conclusion).
//! Only a constant bound rho on the parameter error is needed, no bound on M^-1 M0 - I.
//!
//! Sampling: inside the ball the robust term is the gain (rho/eps) Y Y^T on s; at 1 kHz keep it
//! (plus K) well below about M_min / dt, or the loop chatters as with eps = 0.

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN};
use nalgebra::SVector;

#[derive(Debug, Clone)]
pub struct RobustPassivity<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// Supplies the regressor only.
    pub model: M,
    pub k: MatN<N>,
    pub lambda: MatN<N>,
    /// Fixed nominal parameters.
    pub theta0: SVector<f64, P>,
    /// Bound on ||theta - theta0||.
    pub rho: f64,
    /// Width of the smoothing ball on ||Y^T s|| (0 = pure unit-vector switching).
    pub eps: f64,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> RobustPassivity<N, P, M> {
    pub fn new(model: M, k: MatN<N>, lambda: MatN<N>, theta0: SVector<f64, P>, rho: f64, eps: f64) -> Self {
        Self {
            model,
            k,
            lambda,
            theta0,
            rho,
            eps,
        }
    }

    /// The robust term dtheta for w = Y^T s.
    #[inline]
    pub fn delta_theta(&self, w: &SVector<f64, P>) -> SVector<f64, P> {
        let n = w.norm();
        if n > self.eps {
            w * (-self.rho / n)
        } else if self.eps > 0.0 {
            w * (-self.rho / self.eps)
        } else {
            SVector::zeros()
        }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for RobustPassivity<N, P, M> {
    fn id(&self) -> LawId {
        LawId::RobustPassivity
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let qr_d = x.desired.qd - self.lambda * e;
        let qr_dd = x.desired.qdd - self.lambda * ed;
        let s = ed + self.lambda * e;
        let y = self.model.regressor(&x.q, &x.qd, &qr_d, &qr_dd);
        let dtheta = self.delta_theta(&(y.transpose() * s));
        let tau = y * (self.theta0 + dtheta) - self.k * s;
        LawOutput { tau, s }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::diag;
    use crate::law::test_support::sin_cos_traj;
    use crate::model::{LewisArm, VecN};
    use crate::sim::{simulate, Plant};

    fn law(rho: f64, eps: f64) -> RobustPassivity<2, 2, LewisArm> {
        RobustPassivity::new(
            LewisArm::lecture(),
            diag(&VecN::<2>::repeat(20.0)),
            diag(&VecN::<2>::repeat(5.0)),
            LewisArm::lecture().theta() * 0.5,
            rho,
            eps,
        )
    }

    /// (max |q~_i| over t >= tail_from, total variation of tau there).
    fn tail(law: &mut dyn ControlLaw<2>, duration: f64, tail_from: f64) -> (f64, f64) {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            4,
        );
        let (mut worst, mut tv, mut prev) = (0.0f64, 0.0, None::<VecN<2>>);
        simulate(&mut plant, law, &sin_cos_traj(), 1000.0, duration, |s, _| {
            if s.t >= tail_from {
                worst = worst.max(s.q_err.amax());
                if let Some(p) = prev {
                    tv += (s.tau - p).abs().sum();
                }
                prev = Some(s.tau);
            }
        })
        .unwrap();
        (worst, tv)
    }

    #[test]
    fn robust_term_is_continuous_and_bounded_by_rho() {
        let l = law(2.0, 0.5);
        let u = SVector::<f64, 2>::new(0.6, -0.8);
        for r in [10.0, 1.0, 0.5 + 1e-12, 0.5, 0.25, 0.0] {
            let d = l.delta_theta(&(u * r));
            let expect = -u * (2.0 * (r / 0.5).min(1.0));
            assert!((d - expect).norm() < 1e-9, "r {r}: {d:?} vs {expect:?}");
        }
        assert_eq!(
            law(2.0, 0.0).delta_theta(&SVector::<f64, 2>::zeros()),
            SVector::<f64, 2>::zeros()
        );
        assert_eq!(l.id(), LawId::RobustPassivity);
    }

    #[test]
    fn robust_passivity_bound_shrinks_with_eps_and_beats_fixed_theta0() {
        let d = (LewisArm::lecture().theta() * 0.5).norm();
        let rho = 1.25;
        assert!(rho >= d, "rho must bound ||theta - theta0|| = {d}");
        // Theory: V -> <= rho eps m_max / (8 k); ||s|| <= sqrt(2 V / m_min); |q~_i| -> <= ||s|| / lambda.
        let (m_min, m_max) = (0.151, 12.15); // Lewis arm, over all q2 (see sliding_mode tests)
        let q_bound = |eps: f64| (rho * eps * m_max / (4.0 * 20.0 * m_min)).sqrt() / 5.0;
        let (fixed, _) = tail(&mut law(0.0, 1.0), 5.0, 3.0);
        let mut prev = f64::INFINITY;
        for eps in [10.0, 1.0, 0.1] {
            let (e, tv) = tail(&mut law(rho, eps), 5.0, 3.0);
            assert!(e <= q_bound(eps), "eps {eps}: tail |q~| {e} > bound {}", q_bound(eps));
            // The bound scales with sqrt(eps) (ratio 3.2 per decade); ask for at least 2x.
            assert!(e < 0.5 * prev, "eps {eps}: tail |q~| {e} not below half of {prev}");
            assert!(tv < 100.0, "eps {eps}: chattering, TV {tv}");
            if eps == 1.0 {
                assert!(fixed > 10.0 * e, "rho = 0: {fixed} vs eps = 1: {e}");
            }
            prev = e;
        }
    }
}

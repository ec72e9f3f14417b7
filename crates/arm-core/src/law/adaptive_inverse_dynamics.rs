//! Adaptive inverse dynamics with a fixed nominal model (the "new adaptive inverse dynamics
//! scheme" of source 000, eqs. (20)-(25); docs/EQUATIONS.md, "Adaptive inverse dynamics with
//! fixed nominal M0"):
//!
//!   tau = M0 (v + dv) + C0 q' + F0 q' + g0,   v = q''_d - K_d q~' - K_p q~,
//!   dv  = Phi0 (theta^ - theta0),             Phi0 = M0^-1 Y(q, q', q''),
//!
//! with M0, C0, F0, g0 the model at the fixed a-priori theta0. Since M0 q'' + C0 q' + F0 q' + g0 =
//! Y theta0, the error obeys q~'' + K_d q~' + K_p q~ = Phi0 (theta^ - theta) = Phi0 theta~, the same
//! equation as adaptive computed torque with Phi0 in place of Phi, so
//!
//!   theta^' = -Gamma Phi0^T B^T P x
//!
//! gives V = x^T P x + theta~^T Gamma^-1 theta~, V' = -x^T Q x. (Source 000 adapts
//! dtheta = theta^ - theta0 and writes dv = -Phi0 dtheta' in its own signs; here the state is
//! theta^ itself and dtheta = theta^ - theta0.) M0 is never updated, so its inversion is never at
//! risk. Implementation: M0 dv = Y(q, q', q''^) (theta^ - theta0), so the torque needs no inverse;
//! M0^-1 (one Cholesky solve) appears only in Phi0 for the update.
//!
//! q'' comes from [`AccelEstimator`]. Because the torque contains Y(q, q', q''^) (theta^ - theta0),
//! i.e. (M^(theta^) - M0) q''^, the estimated acceleration is fed back with gain about
//! M^-1 (M(theta^) - M0). With the filter pole a, the loop pole is a + (1 - a) g for a scalar
//! gain g, so it needs g < 1 (and g > -(1 + a) / (1 - a)): the nominal model must not be too far
//! from the truth (compare alpha < 1 of the robust law). Observed on the Lewis arm starting on the
//! path: M0 = 1.5 M and 2 M converge for Gamma up to 1000 I, but M0 = 0.5 M (g -> +0.5, and
//! beyond 1 while theta^ overshoots) diverges for Gamma >= 200 I. The update is explicit Euler over the
//! real dt, before the torque is formed. Dead zone / e-modification see ||B^T P x||.
//! `s` reports q~'.

use super::accel_estimator::AccelEstimator;
use super::{diag, Adaptation, ControlLaw, ErrorLyapunov, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};
use nalgebra::SVector;

#[derive(Debug, Clone)]
pub struct AdaptiveInverseDynamics<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The nominal model at theta0; never changed by the law.
    pub nominal: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
    /// P of the error system for (K_p, K_d, Q).
    pub lyap: ErrorLyapunov<N>,
    /// Gamma and the drift protections.
    pub adapt: Adaptation<P>,
    pub accel: AccelEstimator<N>,
    theta0: SVector<f64, P>,
    theta_hat: SVector<f64, P>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> AdaptiveInverseDynamics<N, P, M> {
    /// theta0 = `nominal.theta()` (fixed); `theta_hat0` is the initial estimate (normally
    /// theta0). Diagonal gains `kp`, `kd` (> 0); Q = diag(`q_pos`, `q_vel`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        nominal: M,
        kp: VecN<N>,
        kd: VecN<N>,
        q_pos: VecN<N>,
        q_vel: VecN<N>,
        adapt: Adaptation<P>,
        theta_hat0: SVector<f64, P>,
        accel_cutoff_hz: f64,
    ) -> Self {
        let theta0 = nominal.theta();
        Self {
            nominal,
            kp: diag(&kp),
            kd: diag(&kd),
            lyap: ErrorLyapunov::solve(&kp, &kd, &q_pos, &q_vel),
            adapt,
            accel: AccelEstimator::new(accel_cutoff_hz),
            theta0,
            theta_hat: theta_hat0,
        }
    }

    pub fn theta_hat(&self) -> &SVector<f64, P> {
        &self.theta_hat
    }

    pub fn theta0(&self) -> &SVector<f64, P> {
        &self.theta0
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for AdaptiveInverseDynamics<N, P, M> {
    fn id(&self) -> LawId {
        LawId::AdaptiveInverseDynamics
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let w = self.lyap.bt_p_x(&e, &ed);
        let qdd = self.accel.update(&x.qd, dt);
        let y = self.nominal.regressor(&x.q, &x.qd, &x.qd, &qdd);
        if dt > 0.0 {
            if let Some(chol) = self.nominal.mass_matrix(&x.q).cholesky() {
                let phi0 = chol.solve(&y);
                self.adapt
                    .step(&mut self.theta_hat, &(phi0.transpose() * w), w.norm(), dt);
            }
        }
        let v = x.desired.qdd - self.kd * ed - self.kp * e;
        // M0 (v + dv) + C0 q' + F0 q' + g0 with M0 dv = Y (theta^ - theta0).
        let tau = self.nominal.inverse_dynamics(&x.q, &x.qd, &x.qd, &v) + y * (self.theta_hat - self.theta0);
        LawOutput { tau, s: ed }
    }
    fn estimates(&self) -> &[f64] {
        &self.theta_hat.as_slice()[..self.nominal.n_params()]
    }
    fn estimate_names(&self) -> &[&'static str] {
        self.nominal.param_names()
    }
    fn saturated(&mut self, asked: &VecN<N>, applied: &VecN<N>, plant_saturated: bool) {
        self.adapt.command_sent(
            &mut self.theta_hat,
            asked.as_slice(),
            applied.as_slice(),
            plant_saturated,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::test_support::sin_cos_traj;
    use crate::law::ComputedTorque;
    use crate::model::LewisArm;
    use crate::sim::{simulate, Plant};

    fn tail_max(law: &mut dyn ControlLaw<2>, duration: f64) -> f64 {
        // Start on the path: only the model error drives the loop (see adaptive_computed_torque).
        let d0 = sin_cos_traj().eval(0.0);
        let mut plant = Plant::new(LewisArm::lecture(), d0.q, d0.qd, VecN::repeat(f64::INFINITY), 4);
        let mut tail = 0.0f64;
        simulate(&mut plant, law, &sin_cos_traj(), 1000.0, duration, |s, _| {
            if s.t >= 0.8 * duration {
                tail = tail.max(s.q_err.amax());
            }
        })
        .unwrap();
        tail
    }

    fn scaled_lewis(k: f64) -> LewisArm {
        let mut m = LewisArm::lecture();
        m.set_theta(&(m.theta() * k));
        m
    }

    #[test]
    fn aid_with_wrong_nominal_reaches_the_floor_and_never_touches_the_nominal() {
        // Kp = 100, Kd = 20 (critically damped, poles at -10), Q = diag(100 I, I):
        // B^T P x = 0.05 (q~' + 10 q~). Gamma = 500 I, q'' filter 50 Hz. Nominal masses x1.5
        // (M0 = 1.5 M): the q''^ feedback gain M^-1 (M(theta^) - M0) goes from 0 to -0.5.
        let nominal = scaled_lewis(1.5);
        let theta0 = nominal.theta();
        let mut ct = ComputedTorque {
            model: nominal.clone(),
            kp: diag(&VecN::repeat(100.0)),
            kd: diag(&VecN::repeat(20.0)),
        };
        let ct_tail = tail_max(&mut ct, 5.0);
        let mut law = AdaptiveInverseDynamics::new(
            nominal,
            VecN::repeat(100.0),
            VecN::repeat(20.0),
            VecN::repeat(100.0),
            VecN::repeat(1.0),
            Adaptation::plain(SVector::repeat(500.0)),
            theta0,
            50.0,
        );
        let tail = tail_max(&mut law, 5.0);
        let th = *law.theta_hat();
        let truth = LewisArm::lecture().theta();
        eprintln!("AID x1.5: tail {tail:.3e}, CT same nominal {ct_tail:.3e}, theta^ {th:?}");
        assert!(tail < 2e-4, "AID tail {tail}");
        assert!(
            tail < 0.05 * ct_tail,
            "AID tail {tail} vs CT with the same nominal {ct_tail}"
        );
        assert_eq!(law.nominal.theta(), theta0, "the nominal model must never change");
        assert_eq!(*law.theta0(), theta0);
        assert!((th - truth).amax() < 0.01, "theta^ {th:?} vs {truth:?}");
    }

    #[test]
    fn aid_with_exact_nominal_and_estimate_matches_computed_torque() {
        // theta^ = theta0 = theta: dv = 0 up to the update, so the law is exact computed torque and
        // the estimate barely moves (the gradient only sees the discrete floor).
        let mut law = AdaptiveInverseDynamics::new(
            LewisArm::lecture(),
            VecN::repeat(100.0),
            VecN::repeat(20.0),
            VecN::repeat(100.0),
            VecN::repeat(1.0),
            Adaptation::plain(SVector::repeat(500.0)),
            LewisArm::lecture().theta(),
            50.0,
        );
        let tail = tail_max(&mut law, 3.0);
        let drift = (law.theta_hat() - LewisArm::lecture().theta()).amax();
        eprintln!("AID exact: tail {tail:.3e}, estimate drift {drift:.3e}");
        assert!(tail < 1e-4 && drift < 0.01, "tail {tail}, drift {drift}");
    }
}

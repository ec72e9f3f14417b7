//! Adaptive computed torque (Craig-Hsu-Sastry; Spong-Ortega; source 000 eqs. (6)-(18);
//! docs/EQUATIONS.md, "Adaptive computed torque"):
//!
//!   tau = M^ v + C^ q' + F^ q' + g^   (the model at theta^),   v = q''_d - K_d q~' - K_p q~,
//!
//! which leaves q~'' + K_d q~' + K_p q~ = M^-1 Y(q, q', q'') theta~ =: Phi theta~ (theta~ =
//! theta^ - theta), i.e. x' = A x + B Phi theta~ with x = [q~; q~'], A = [[0, I], [-K_p, -K_d]],
//! B = [0; I]. With A^T P + P A = -Q the update
//!
//!   theta^' = -Gamma Phi^T B^T P x,   Phi = M^(theta^)^-1 Y(q, q', q''),
//!
//! makes V = x^T P x + theta~^T Gamma^-1 theta~ non-increasing (V' = -x^T Q x). (Source 000 writes
//! Gamma^-1 for the gain and e = q - q_d; here Gamma is the gain, as in [`Adaptation`].)
//!
//! Requirements, both handled here:
//! - q'' enters the regressor: it is estimated by [`AccelEstimator`] (filtered differentiation of
//!   q'). Its lag only perturbs the gradient direction, by a term proportional to theta~.
//! - M^(theta^) must stay uniformly invertible. After each update the candidate theta^ is
//!   accepted only if M^(candidate) - mu I is positive definite (Cholesky) at the current q,
//!   mu = `min_inertia_eig`; otherwise the step is rejected and the previous theta^ kept. The
//!   box projection of [`Adaptation`] (if set) is applied first. theta^(0) = 0 makes M^ singular
//!   (M is linear in theta with no theta-free part), so a scenario must give nonzero initial
//!   estimates with M^(theta^(0)) >= mu I along the path; otherwise steps are rejected wherever
//!   the margin fails.
//!
//! The update is integrated by explicit Euler over the real dt before the torque is formed, using
//! M^ at the pre-step estimate for Phi. The dead zone / e-modification of [`Adaptation`] look at
//! ||B^T P x||, the signal multiplying the regressor. `s` reports q~'.
//!
//! Caveat (observed on the Lewis arm at 1 kHz): the gradient scales with q'' and with M^-1, so a
//! large initial tracking error (q starting 1 rad off the path: ~1400 N m, q'' ~ 10^3 rad/s^2 in
//! the first ticks) makes the explicit-Euler step huge (theta^ jumps ~0.5 kg per tick at
//! Gamma = 20 from masses x2) and the loop can diverge, although the continuous-time argument
//! holds for any Gamma. Start near the path, or use a small Gamma / a dead zone for the transient.

use super::accel_estimator::AccelEstimator;
use super::{diag, Adaptation, ControlLaw, ErrorLyapunov, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};
use nalgebra::SVector;

#[derive(Debug, Clone)]
pub struct AdaptiveComputedTorque<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The controller's model, always evaluated at theta^.
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
    /// P of the error system for (K_p, K_d, Q).
    pub lyap: ErrorLyapunov<N>,
    /// Gamma and the drift protections.
    pub adapt: Adaptation<P>,
    pub accel: AccelEstimator<N>,
    /// mu: an update is accepted only if M^(theta^) >= mu I at the current q.
    pub min_inertia_eig: f64,
    theta_hat: SVector<f64, P>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> AdaptiveComputedTorque<N, P, M> {
    /// Diagonal gains `kp`, `kd` (> 0); `q_pos`, `q_vel` are the diagonal weights of
    /// Q = diag(Q_pos, Q_vel) in A^T P + P A = -Q. `theta0` is the initial estimate (nonzero,
    /// with M^(theta0) positive definite); the model's own theta is overwritten with it.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mut model: M,
        kp: VecN<N>,
        kd: VecN<N>,
        q_pos: VecN<N>,
        q_vel: VecN<N>,
        adapt: Adaptation<P>,
        theta0: SVector<f64, P>,
        accel_cutoff_hz: f64,
        min_inertia_eig: f64,
    ) -> Self {
        model.set_theta(&theta0);
        Self {
            model,
            kp: diag(&kp),
            kd: diag(&kd),
            lyap: ErrorLyapunov::solve(&kp, &kd, &q_pos, &q_vel),
            adapt,
            accel: AccelEstimator::new(accel_cutoff_hz),
            min_inertia_eig,
            theta_hat: theta0,
        }
    }

    pub fn theta_hat(&self) -> &SVector<f64, P> {
        &self.theta_hat
    }

    /// True if M(q) - mu I is positive definite for the model as currently parameterised.
    #[inline]
    fn inertia_ok(&self, q: &VecN<N>) -> bool {
        // Only the joints in use: a padded joint's M = 1 says nothing about the estimate.
        let mut m = self.model.mass_matrix(q);
        for i in 0..self.model.dof() {
            m[(i, i)] -= self.min_inertia_eig;
        }
        m.cholesky().is_some()
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for AdaptiveComputedTorque<N, P, M> {
    fn id(&self) -> LawId {
        LawId::AdaptiveComputedTorque
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let w = self.lyap.bt_p_x(&e, &ed);
        let qdd = self.accel.update(&x.qd, dt);
        if dt > 0.0 {
            // Phi = M^-1 Y(q, q', q'') at the current estimate.
            if let Some(chol) = self.model.mass_matrix(&x.q).cholesky() {
                let y = self.model.regressor(&x.q, &x.qd, &x.qd, &qdd);
                let phi = chol.solve(&y);
                let mut cand = self.theta_hat;
                self.adapt.step(&mut cand, &(phi.transpose() * w), w.norm(), dt);
                self.model.set_theta(&cand);
                if self.inertia_ok(&x.q) {
                    self.theta_hat = cand;
                } else {
                    self.model.set_theta(&self.theta_hat);
                }
            }
        }
        let v = x.desired.qdd - self.kd * ed - self.kp * e;
        let tau = self.model.inverse_dynamics(&x.q, &x.qd, &x.qd, &v);
        LawOutput { tau, s: ed }
    }
    fn estimates(&self) -> &[f64] {
        &self.theta_hat.as_slice()[..self.model.n_params()]
    }
    fn estimate_names(&self) -> &[&'static str] {
        self.model.param_names()
    }
    fn saturated(&mut self, asked: &VecN<N>, applied: &VecN<N>, plant_saturated: bool) {
        if self.adapt.command_sent(
            &mut self.theta_hat,
            asked.as_slice(),
            applied.as_slice(),
            plant_saturated,
        ) {
            self.model.set_theta(&self.theta_hat);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::test_support::sin_cos_traj;
    use crate::law::ComputedTorque;
    use crate::model::LewisArm;
    use crate::sim::{simulate, Plant};

    const MU: f64 = 0.01;
    const GAMMA: f64 = 500.0;
    const T: f64 = 5.0;

    /// The true arm, starting on the path (q = q_d(0), q' = q'_d(0)) so that only the parameter
    /// error drives the loop. From rest the 1 rad initial error of q_d(0) = (0, 1) gives ~1400 N m
    /// and q'' ~ 10^3 rad/s^2 in the first ticks; the q''-based gradient is then so large that the
    /// explicit-Euler update jumps by ~0.5 kg per tick (see the module doc).
    fn lewis_plant() -> Plant<2, 2, LewisArm> {
        let d0 = sin_cos_traj().eval(0.0);
        Plant::new(LewisArm::lecture(), d0.q, d0.qd, VecN::repeat(f64::INFINITY), 4)
    }

    /// Kp = 100, Kd = 20: critically damped double pole at -10 rad/s (kd = 2 sqrt(kp)), 100x below
    /// the 1 kHz rate. Q = diag(100 I, I) gives B^T P x = 0.5 q~ + 0.05 q~' = 0.05 (q~' + 10 q~).
    /// Gamma = 500 I: the masses settle in about 3 s on this path; q'' filter at 50 Hz.
    fn act(theta0: SVector<f64, 2>, gamma: f64) -> AdaptiveComputedTorque<2, 2, LewisArm> {
        AdaptiveComputedTorque::new(
            LewisArm::lecture(),
            VecN::repeat(100.0),
            VecN::repeat(20.0),
            VecN::repeat(100.0),
            VecN::repeat(1.0),
            Adaptation::plain(SVector::repeat(gamma)),
            theta0,
            50.0,
            MU,
        )
    }

    /// Tail (last 20 %) max |q~| and the smallest eigenvalue margin of M^(theta^) seen at the
    /// measured q of every tick.
    fn run(law: &mut dyn ControlLaw<2>, duration: f64) -> (f64, f64) {
        let traj = sin_cos_traj();
        let mut plant = lewis_plant();
        let (mut tail, mut min_eig) = (0.0f64, f64::INFINITY);
        let mut arm = LewisArm::lecture();
        simulate(&mut plant, law, &traj, 1000.0, duration, |s, l| {
            if s.t >= 0.8 * duration {
                tail = tail.max(s.q_err.amax());
            }
            if !l.estimates().is_empty() {
                arm.set_theta(&SVector::<f64, 2>::from_column_slice(l.estimates()));
                let q = s.q_err + traj.eval(s.t).q;
                min_eig = min_eig.min(arm.mass_matrix(&q).symmetric_eigenvalues().min());
            }
        })
        .unwrap();
        (tail, min_eig)
    }

    #[test]
    fn act_from_halved_masses_reaches_the_floor_and_keeps_inertia_positive() {
        let truth = LewisArm::lecture().theta();
        let wrong = truth * 0.5;
        let mut ct = ComputedTorque {
            model: {
                let mut m = LewisArm::lecture();
                m.set_theta(&wrong);
                m
            },
            kp: diag(&VecN::repeat(100.0)),
            kd: diag(&VecN::repeat(20.0)),
        };
        let (ct_tail, _) = run(&mut ct, T);
        let mut law = act(wrong, GAMMA);
        let (tail, min_eig) = run(&mut law, T);
        let th = *law.theta_hat();
        eprintln!("ACT x0.5: tail {tail:.3e}, CT same model {ct_tail:.3e}, min eig M^ {min_eig:.4}, theta^ {th:?}");
        assert!(tail < 2e-4, "ACT tail {tail}");
        assert!(
            tail < 0.05 * ct_tail,
            "ACT tail {tail} vs CT with the same wrong model {ct_tail}"
        );
        assert!(min_eig > MU, "M^ lost its margin: min eigenvalue {min_eig}");
        // The sin/cos path is exciting enough for the masses to be identified.
        assert!((th - truth).amax() < 0.01, "theta^ {th:?} vs {truth:?}");
    }

    #[test]
    fn act_from_doubled_masses_converges() {
        let truth = LewisArm::lecture().theta();
        let mut law = act(truth * 2.0, GAMMA);
        let (tail, min_eig) = run(&mut law, T);
        eprintln!(
            "ACT x2: tail {tail:.3e}, min eig {min_eig:.4}, theta^ {:?}",
            law.theta_hat()
        );
        assert!(tail < 2e-4 && min_eig > MU, "tail {tail}, min eig {min_eig}");
    }

    #[test]
    fn act_rejects_a_step_that_would_make_inertia_indefinite() {
        // A huge gain and a large error: the raw Euler step would overshoot into m2 < 0 (M^
        // indefinite); it must be rejected and theta^ kept, and the torque stays finite.
        let theta0 = LewisArm::lecture().theta() * 0.5;
        let mut law = act(theta0, 1e6);
        let traj = sin_cos_traj();
        let base = LawInput {
            t: 0.0,
            q: VecN::<2>::new(0.3, 0.2),
            qd: VecN::<2>::new(0.0, 0.0),
            desired: traj.eval(0.0),
        };
        law.compute(&base, 0.0);
        let mut moved = base;
        moved.q = VecN::<2>::new(1.3, 1.2);
        moved.qd = VecN::<2>::new(3.0, 4.0);
        let out = law.compute(&moved, 1e-3);
        let mut raw = theta0;
        let phi = {
            let mut m = LewisArm::lecture();
            m.set_theta(&theta0);
            let qdd = (moved.qd - base.qd) * (1.0 - (-2.0 * std::f64::consts::PI * 50.0 * 1e-3f64).exp()) / 1e-3;
            m.mass_matrix(&moved.q)
                .cholesky()
                .unwrap()
                .solve(&m.regressor(&moved.q, &moved.qd, &moved.qd, &qdd))
        };
        law.adapt.step(
            &mut raw,
            &(phi.transpose() * law.lyap.bt_p_x(&moved.q_err(), &moved.qd_err())),
            1.0,
            1e-3,
        );
        let mut m = LewisArm::lecture();
        m.set_theta(&raw);
        assert!(
            (m.mass_matrix(&moved.q) - MatN::<2>::identity() * MU)
                .cholesky()
                .is_none(),
            "test premise: the unprotected step {raw:?} should violate the margin"
        );
        assert_eq!(*law.theta_hat(), theta0, "the step must be rejected");
        assert_eq!(law.model.theta(), theta0, "the model must be restored");
        assert!(out.tau.iter().all(|t| t.is_finite()));
    }
}

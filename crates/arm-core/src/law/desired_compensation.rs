//! Sadegh-Horowitz desired compensation adaptive law (DCAL, source 002):
//!   Y_d = Y(q_d, q'_d, q'_d, q''_d),
//!   tau = Y_d theta^ - K_p q~ - K_v s - k_n ||q~||^2 s,   theta^' = -Gamma Y_d^T s,
//! with s = q~' + Lambda q~. Y_d depends only on the desired trajectory (it can be precomputed
//! off-line); the nonlinear term k_n ||q~||^2 s dominates the mismatch Y(q,q',q'_r,q''_r) - Y_d,
//! which grows with the error. Semi-global: the gains must grow with the initial error.
//!
//! Source 002 writes e = q' - q'_r = q~' + lambda_k q~ (our s, same sign: q~ = q - q_d there too),
//! tau = Y(q_d, q'_d, q''_d) theta^ - K_D e - lambda_n ||q~||^2 e, theta^' = -P Y_d^T e: that is
//! this law with K_v = K_D, k_n = lambda_n, Gamma = P and K_p = 0 (the explicit -K_p q~ is
//! the original Sadegh-Horowitz form; K_v Lambda already gives a proportional action).
//! The update goes through [`Adaptation`] (drift protections off unless configured).

use super::{Adaptation, ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};
use crate::trajectory::Desired;
use nalgebra::{SMatrix, SVector};

#[derive(Debug, Clone)]
pub struct DesiredCompensation<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// Supplies the regressor only (Y does not depend on theta).
    pub model: M,
    pub kp: MatN<N>,
    pub kv: MatN<N>,
    pub lambda: MatN<N>,
    /// Gain k_n >= 0 of the nonlinear term k_n ||q~||^2 s.
    pub kn: f64,
    /// Gamma and the drift protections.
    pub adapt: Adaptation<P>,
    theta_hat: SVector<f64, P>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> DesiredCompensation<N, P, M> {
    pub fn new(
        model: M,
        kp: MatN<N>,
        kv: MatN<N>,
        lambda: MatN<N>,
        kn: f64,
        adapt: Adaptation<P>,
        theta0: SVector<f64, P>,
    ) -> Self {
        Self {
            model,
            kp,
            kv,
            lambda,
            kn,
            adapt,
            theta_hat: theta0,
        }
    }

    pub fn theta_hat(&self) -> &SVector<f64, P> {
        &self.theta_hat
    }

    /// Y_d = Y(q_d, q'_d, q'_d, q''_d): a function of the desired trajectory alone.
    #[inline]
    pub fn desired_regressor(&self, d: &Desired<N>) -> SMatrix<f64, N, P> {
        self.model.regressor(&d.q, &d.qd, &d.qd, &d.qdd)
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for DesiredCompensation<N, P, M> {
    fn id(&self) -> LawId {
        LawId::DesiredCompensation
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let s = ed + self.lambda * e;
        let yd = self.desired_regressor(&x.desired);
        // Explicit Euler over the real elapsed time, using this sample's information first.
        self.adapt
            .step(&mut self.theta_hat, &(yd.transpose() * s), s.norm(), dt);
        let tau = yd * self.theta_hat - self.kp * e - self.kv * s - s * (self.kn * e.norm_squared());
        LawOutput { tau, s }
    }
    fn estimates(&self) -> &[f64] {
        &self.theta_hat.as_slice()[..self.model.n_params()]
    }
    fn estimate_names(&self) -> &[&'static str] {
        self.model.param_names()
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
    use crate::law::diag;
    use crate::model::{LewisArm, VecN};
    use crate::sim::{simulate, Plant};
    use crate::trajectory::Trajectory;

    fn dcal(theta0: SVector<f64, 2>, gamma: f64) -> DesiredCompensation<2, 2, LewisArm> {
        DesiredCompensation::new(
            LewisArm::lecture(),
            diag(&VecN::<2>::repeat(KP)),
            diag(&VecN::<2>::repeat(KV)),
            diag(&VecN::<2>::repeat(LAMBDA)),
            KN,
            Adaptation::plain(SVector::<f64, 2>::repeat(gamma)),
            theta0,
        )
    }

    const KP: f64 = 100.0;
    const KV: f64 = 100.0;
    const LAMBDA: f64 = 10.0;
    const KN: f64 = 50.0;
    const GAMMA: f64 = 20.0;

    #[test]
    fn desired_regressor_depends_only_on_the_desired_trajectory() {
        let mut law = dcal(SVector::<f64, 2>::new(0.9, 2.0), 0.0);
        let d = Trajectory::<2>::SadeghHorowitz.eval(0.8);
        let yd = law.desired_regressor(&d);
        assert_eq!(yd, LewisArm::lecture().regressor(&d.q, &d.qd, &d.qd, &d.qdd));
        // Two measured states: tau + K_p q~ + K_v s + k_n ||q~||^2 s = Y_d theta^ for both.
        let th = *law.theta_hat();
        for (dq, dqd) in [
            (VecN::<2>::new(0.02, -0.01), VecN::<2>::new(0.3, 0.2)),
            (VecN::<2>::new(-0.4, 0.7), VecN::<2>::new(-2.0, 1.5)),
        ] {
            let x = LawInput {
                t: 0.8,
                q: d.q + dq,
                qd: d.qd + dqd,
                desired: d,
            };
            let out = law.compute(&x, 1e-3);
            let s = dqd + law.lambda * dq;
            assert!((out.s - s).amax() < 1e-14);
            let ff = out.tau + law.kp * dq + law.kv * s + s * (law.kn * dq.norm_squared());
            assert!(
                (ff - yd * th).amax() < 1e-10,
                "feedforward {ff:?} vs Y_d theta^ {:?}",
                yd * th
            );
            // ... whereas the regressor at the measured state (Slotine-Li's) would differ.
            let y_meas = law
                .model
                .regressor(&x.q, &x.qd, &(d.qd - law.lambda * dq), &(d.qdd - law.lambda * dqd));
            assert!((y_meas * th - yd * th).amax() > 1e-3);
        }
        assert_eq!(*law.theta_hat(), th, "Gamma = 0: no adaptation");
    }

    /// Run DCAL from theta^(0) = 0 on the true Lewis arm, starting at rest at q_d(0), one RK4 step
    /// per 1 ms ZOH tick (same numbers as 4 substeps to ~1e-11 here, 4x cheaper in debug).
    /// Returns (max |q~| over the first 2 s, max |q~| over the last 20 %, theta^, the law).
    fn run(traj: &Trajectory<2>, duration: f64) -> (f64, f64, SVector<f64, 2>, DesiredCompensation<2, 2, LewisArm>) {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            traj.eval(0.0).q,
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            1,
        );
        let mut law = dcal(SVector::zeros(), GAMMA);
        let (mut head, mut tail) = (0.0f64, 0.0f64);
        simulate(&mut plant, &mut law, traj, 1000.0, duration, |s, _| {
            if s.t < 2.0 {
                head = head.max(s.q_err.amax());
            } else if s.t >= 0.8 * duration {
                tail = tail.max(s.q_err.amax());
            }
        })
        .unwrap();
        (head, tail, *law.theta_hat(), law)
    }

    #[test]
    fn dcal_tracks_from_zero_estimates_on_lewis_arm() {
        let sin_cos = Trajectory::Sinusoid {
            amplitude: VecN::<2>::new(1.0, 1.0),
            omega: VecN::<2>::new(1.0, 1.0),
            phase: VecN::<2>::new(0.0, std::f64::consts::FRAC_PI_2),
            offset: VecN::<2>::zeros(),
        };
        // Source-002 trajectory (q''_d up to 20 rad/s^2) and the lecture's (sin t, cos t).
        for (name, traj, bound) in [
            ("sadegh-horowitz", Trajectory::<2>::SadeghHorowitz, 1e-3),
            ("sin/cos", sin_cos, 1e-4),
        ] {
            let (head, tail, th, law) = run(&traj, 10.0);
            assert!(
                tail < bound,
                "{name}: tail max |q~| = {tail} (first 2 s {head}), theta^ = {th:?}"
            );
            assert!(tail < 0.05 * head, "{name}: head {head} tail {tail}");
            // Both trajectories are persistently exciting for (m1, m2).
            assert!(
                (th[0] - 0.8).abs() < 0.05 && (th[1] - 2.3).abs() < 0.05,
                "{name}: theta^ = {th:?}"
            );
            assert_eq!(law.estimates(), th.as_slice());
            assert_eq!(law.estimate_names(), &["m1", "m2"]);
        }
    }
}

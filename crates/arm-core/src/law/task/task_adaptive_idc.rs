//! Adaptive inverse dynamics in task space (source 003, section 6.1.5, eqs. 2-8; the task-space
//! form of Craig-Hsu-Sastry's adaptive computed torque, `adaptive_computed_torque.rs`):
//!
//!   u = M^_x(theta^) a + C^_x(theta^) x' + g^_x(theta^) = Y_x(x, x', x', a) theta^,   tau = J^T u,
//!   a = x''_d - K_1 x~' - K_0 x~,                                                     (2), (3)
//!
//! which leaves x~'' + K_1 x~' + K_0 x~ = M^_x^-1 Y_x(x, x', x', x'') theta~ =: phi theta~
//! (theta~ = theta^ - theta), i.e. e' = A e + B phi theta~ with e = [x~; x~'],
//! A = [[0, I], [-K_0, -K_1]], B = [0; I] (4)-(6). With A^T P + P A = -Q (7) the update
//!
//!   theta^' = -Gamma phi^T B^T P e                                                     (8)
//!
//! (source 003's T^-1 = Gamma) makes V = e^T P e + theta~^T Gamma^-1 theta~ non-increasing,
//! V' = -e^T Q e. (Source 003's eq. 9 writes 1/2 theta~^T T theta~, a factor 2 short of
//! cancelling the 2 e^T P B phi theta~ of d(e^T P e)/dt.)
//!
//! The source's two drawbacks, handled as the joint-space law does:
//! - x'' enters phi: estimated from x' by [`AccelEstimator`] (filtered differentiation).
//! - M^_x(theta^) must stay invertible: a step is accepted only if M^_x(candidate) - mu I is
//!   positive definite at the current state (mu = `min_inertia_eig`), otherwise the previous
//!   theta^ is kept (the source's "reset", to the last good estimate).
//!
//! M^_x(theta^) is formed from the task regressor, linear in theta: column i is
//! (Y_x(0, e_i) - Y_x(0, 0)) theta^. This needs the model's task regressor (M_x linear in
//! theta): a redundant serial task has none and is refused at construction. The update is
//! explicit Euler over the real dt, phi at the pre-step estimate; r reports x~'.

use super::jt;
use crate::law::{AccelEstimator, Adaptation, ErrorLyapunov, LawId};
use crate::model::dynamic::{Joints, Params, MAX_PARAMS};
use crate::task::{TaskInput, TaskLaw, TaskMat, TaskModel, TaskOutput, TaskRegressor, TaskState, TaskVec, MAX_TASK};

#[derive(Debug, Clone)]
pub struct TaskAdaptiveIdc {
    pub k0: TaskVec,
    pub k1: TaskVec,
    /// P of the error system for (K_0, K_1, Q).
    pub lyap: ErrorLyapunov<MAX_TASK>,
    /// Gamma and the drift protections.
    pub adapt: Adaptation<MAX_PARAMS>,
    /// x'' from x'.
    pub accel: AccelEstimator<MAX_TASK>,
    /// mu: a step is accepted only if M^_x(theta^) >= mu I.
    pub min_inertia_eig: f64,
    theta_hat: Params,
    p: usize,
    m: usize,
    names: Vec<&'static str>,
    /// Y_x(0, e_i) - Y_x(0, 0), the inertia part of the regressor per column (scratch).
    d: [TaskRegressor; MAX_TASK],
}

impl TaskAdaptiveIdc {
    /// Gains k0, k1 > 0, Q = diag(q_pos, q_vel) > 0, x'' filter cutoff > 0 Hz, mu > 0, and the
    /// initial estimate theta0, which must give M^_x(theta0) >= mu I at the joints `q0` (the
    /// arm's start). Fails where the model has no task regressor.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &mut dyn TaskModel,
        q0: &Joints,
        k0: TaskVec,
        k1: TaskVec,
        q_pos: TaskVec,
        q_vel: TaskVec,
        adapt: Adaptation<MAX_PARAMS>,
        theta0: Params,
        accel_cutoff_hz: f64,
        min_inertia_eig: f64,
    ) -> Result<Self, String> {
        let m = model.task_dim().min(MAX_TASK);
        for i in 0..m {
            if !(k0[i] > 0.0 && k1[i] > 0.0 && q_pos[i] > 0.0 && q_vel[i] > 0.0) {
                return Err(format!("coordinate {i}: k0, k1, q_pos and q_vel must be > 0"));
            }
        }
        if accel_cutoff_hz.is_nan() || accel_cutoff_hz <= 0.0 {
            return Err(format!("accel_cutoff_hz = {accel_cutoff_hz} must be > 0"));
        }
        if !(min_inertia_eig > 0.0 && min_inertia_eig.is_finite()) {
            return Err(format!("min_inertia_eig = {min_inertia_eig} must be > 0"));
        }
        let mut st = TaskState::default();
        model
            .evaluate(q0, &Joints::zeros(), &mut st)
            .map_err(|s| format!("at the start joints: {}", s.describe()))?;
        let mut law = Self {
            k0,
            k1,
            lyap: ErrorLyapunov::solve(&k0, &k1, &q_pos, &q_vel),
            adapt,
            accel: AccelEstimator::new(accel_cutoff_hz),
            min_inertia_eig,
            theta_hat: theta0,
            p: model.n_params(),
            m,
            names: model.param_names().to_vec(),
            d: [TaskRegressor::zeros(); MAX_TASK],
        };
        if !law.inertia_parts(model, &st, q0, &Joints::zeros()) {
            return Err(format!(
                "{}: no task regressor (M_x not linear in theta, e.g. a redundant task): \
                 task_adaptive_idc needs one",
                model.kind()
            ));
        }
        if !law.inertia_ok(&law.inertia(&theta0)) {
            return Err(format!(
                "M^_x(theta0) is not >= {min_inertia_eig} I at the start joints: give nonzero initial estimates"
            ));
        }
        Ok(law)
    }

    pub fn theta_hat(&self) -> &Params {
        &self.theta_hat
    }

    /// Fill `d` at the evaluated state; false if the model has no task regressor there.
    fn inertia_parts(&mut self, model: &dyn TaskModel, st: &TaskState, q: &Joints, qd: &Joints) -> bool {
        let zero = TaskVec::zeros();
        let Some(y0) = model.task_regressor(st, q, qd, &zero, &zero) else {
            return false;
        };
        for i in 0..self.m {
            let mut ei = TaskVec::zeros();
            ei[i] = 1.0;
            let Some(yi) = model.task_regressor(st, q, qd, &zero, &ei) else {
                return false;
            };
            self.d[i] = yi - y0;
        }
        true
    }

    /// M^_x(theta) from `d` (identity past m), over the p parameters in use.
    fn inertia(&self, theta: &Params) -> TaskMat {
        let mut mx = TaskMat::identity();
        for i in 0..self.m {
            for r in 0..self.m {
                mx[(r, i)] = (0..self.p).fold(0.0, |acc, k| acc + self.d[i][(r, k)] * theta[k]);
            }
        }
        mx
    }

    /// M - mu I positive definite on the m task coordinates.
    fn inertia_ok(&self, mx: &TaskMat) -> bool {
        let mut m = *mx;
        for i in 0..self.m {
            m[(i, i)] -= self.min_inertia_eig;
        }
        m.cholesky().is_some()
    }

    /// Y theta over the p parameters in use.
    fn times_theta(&self, y: &TaskRegressor) -> TaskVec {
        TaskVec::from_fn(|r, _| (0..self.p).fold(0.0, |acc, k| acc + y[(r, k)] * self.theta_hat[k]))
    }
}

impl TaskLaw for TaskAdaptiveIdc {
    fn id(&self) -> LawId {
        LawId::TaskAdaptiveIdc
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, dt: f64) -> TaskOutput {
        let st = x.st;
        let (e, ed) = (x.x_err(), x.xd_err());
        let w = self.lyap.bt_p_x(&e, &ed);
        let xdd = self.accel.update(&st.xd, dt);
        let a = x.desired.qdd - self.k1.component_mul(&ed) - self.k0.component_mul(&e);
        if !self.inertia_parts(model, st, x.q, x.qd) {
            // Not reached after a successful construction (the regressor exists wherever the
            // map evaluates); the model's own terms stand in, theta^ is kept.
            let u = st.m * a + st.c * st.xd + st.g;
            return TaskOutput {
                tau: jt(model, st, &u),
                r: ed,
            };
        }
        if dt > 0.0 {
            if let (Some(chol), Some(y)) = (
                self.inertia(&self.theta_hat).cholesky(),
                model.task_regressor(st, x.q, x.qd, &st.xd, &xdd),
            ) {
                // phi^T w = Y^T M^_x^-T w = Y^T (M^_x^-1 w).
                let mw = chol.solve(&w);
                let mut grad = Params::zeros();
                for k in 0..self.p {
                    grad[k] = (0..self.m).fold(0.0, |acc, r| acc + y[(r, k)] * mw[r]);
                }
                let mut cand = self.theta_hat;
                self.adapt.step_active(&mut cand, &grad, w.norm(), dt, self.p);
                if self.inertia_ok(&self.inertia(&cand)) {
                    self.theta_hat = cand;
                }
            }
        }
        let u = match model.task_regressor(st, x.q, x.qd, &st.xd, &a) {
            Some(y) => self.times_theta(&y),
            None => st.m * a + st.c * st.xd + st.g,
        };
        TaskOutput {
            tau: jt(model, st, &u),
            r: ed,
        }
    }
    fn estimates(&self) -> &[f64] {
        &self.theta_hat.as_slice()[..self.p]
    }
    fn estimate_names(&self) -> &[&'static str] {
        &self.names
    }
    fn saturated(&mut self, asked: &Joints, applied: &Joints, plant_saturated: bool) {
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
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use crate::law::ControlLaw;
    use crate::model::{pad, pad_params, ArmModel};

    const GAMMA: f64 = 200.0;
    const MU: f64 = 0.01;

    fn law(theta0: &[f64], gamma: f64) -> Result<TaskAdaptiveIdc, String> {
        let q0 = on_trajectory(&test_circle()).0;
        TaskAdaptiveIdc::new(
            &mut LewisTask::new(lewis(true)),
            &pad(&[q0[0], q0[1]]),
            task_gains(&[100.0, 100.0]),
            task_gains(&[20.0, 20.0]),
            task_gains(&[100.0, 100.0]),
            task_gains(&[1.0, 1.0]),
            Adaptation::plain(Params::repeat(gamma)),
            pad_params(theta0),
            50.0,
            MU,
        )
    }

    #[test]
    fn the_model_inertia_from_the_regressor_is_m_x() {
        // M^_x(theta) built from the regressor columns equals the model's M_x at that theta.
        let mut model = LewisTask::new(lewis(true));
        let q = pad(&[0.4, 1.3]);
        let mut st = TaskState::default();
        model.evaluate(&q, &pad(&[0.5, -0.2]), &mut st).unwrap();
        let mut l = law(&[1.0, 1.0], GAMMA).unwrap();
        assert!(l.inertia_parts(&model, &st, &q, &pad(&[0.5, -0.2])));
        let mx = l.inertia(&model.theta());
        assert!((mx - st.m).norm() < 1e-10, "{mx} vs {}", st.m);
    }

    #[test]
    fn converges_from_wrong_estimates_with_v_non_increasing() {
        // Start on the circle with the masses halved and doubled: only theta~ drives the loop.
        let truth = lewis(true).theta();
        for scale in [0.5, 2.0] {
            let theta0 = [truth[0] * scale, truth[1] * scale];
            let l = law(&theta0, GAMMA).unwrap();
            let lyap = l.lyap.clone();
            let traj = test_circle();
            let (mut v_first, mut v_last, mut v_rise) = (None, f64::INFINITY, 0.0f64);
            let (mut head, mut tail, mut min_eig) = (0.0f64, 0.0f64, f64::INFINITY);
            let mut th = [0.0; 2];
            let mut v_max_after = 0.0f64;
            run_from(
                Box::new(l),
                LewisTask::new(lewis(true)),
                lewis(true),
                on_trajectory(&traj),
                &traj,
                10.0,
                |k| {
                    let est = k.law.estimates();
                    th = [est[0], est[1]];
                    let d = traj.eval(k.t);
                    let e = crate::task::task_vec(&[k.x_err[0], k.x_err[1]]);
                    let ed = crate::task::task_vec(&[k.st.xd[0] - d.qd[0], k.st.xd[1] - d.qd[1]]);
                    let th_err2 = (th[0] - truth[0]).powi(2) + (th[1] - truth[1]).powi(2);
                    let v = lyap.quadratic(&e, &ed) + th_err2 / GAMMA;
                    let v0 = *v_first.get_or_insert(v);
                    // The largest rise of V in one tick, relative to V(0) (the x'' estimate's
                    // lag perturbs the gradient: V' = -e^T Q e only with the true x'').
                    v_rise = v_rise.max((v - v_last) / v0);
                    if k.t >= 1.0 {
                        v_max_after = v_max_after.max(v);
                    }
                    v_last = v;
                    if k.t < 2.0 {
                        head = head.max(k.x_err.amax());
                    }
                    if k.t >= 8.0 {
                        tail = tail.max(k.x_err.amax());
                    }
                    // M^_x(theta^) at the true state: the model at theta^.
                    let mut m = LewisTask::new(lewis(true));
                    m.set_theta(&pad_params(&th));
                    let mut s2 = TaskState::default();
                    let qj = LewisTask::new(lewis(true))
                        .inverse_kinematics(&k.st.x, &pad(&[0.0, 1.0]))
                        .unwrap();
                    m.evaluate(&qj, &Joints::zeros(), &mut s2).unwrap();
                    let mx = s2.m.fixed_view::<2, 2>(0, 0).into_owned();
                    min_eig = min_eig.min(mx.symmetric_eigenvalues().min());
                },
            );
            let v0 = v_first.unwrap();
            eprintln!(
                "task_adaptive_idc: theta^(0) = {scale} x truth: V {v0:.3e} -> {v_last:.3e} (largest rise in a tick {v_rise:.2e} V(0)), |x~| first 2 s {head:.3e}, last 2 s {tail:.3e} m, min eig M^_x {min_eig:.3}, theta^ {th:.4?} (truth {:.4?})",
                [truth[0], truth[1]]
            );
            // V is non-increasing up to the x'' estimate's lag.
            assert!(v_rise <= 1e-4, "V rose by {v_rise} V(0) in a tick");
            assert!(
                v_max_after < 0.5 * v0 && v_last < 0.05 * v0,
                "V {v0} -> {v_max_after} -> {v_last}"
            );
            assert!(tail < 0.05 * head, "|x~| first 2 s {head}, last 2 s {tail}");
            assert!(min_eig > MU, "M^_x lost its margin: {min_eig}");
            assert!(
                (th[0] - truth[0]).abs() < 0.05 && (th[1] - truth[1]).abs() < 0.05,
                "theta^ {th:?}"
            );
        }
    }

    #[test]
    fn refuses_a_model_without_task_regressor_and_a_singular_start_inertia() {
        let q0 = pad(&[0.3, 1.0]);
        let mk = |model: &mut LewisTask, theta0: &[f64]| {
            TaskAdaptiveIdc::new(
                model,
                &q0,
                task_gains(&[100.0, 100.0]),
                task_gains(&[20.0, 20.0]),
                task_gains(&[100.0, 100.0]),
                task_gains(&[1.0, 1.0]),
                Adaptation::plain(Params::repeat(GAMMA)),
                pad_params(theta0),
                50.0,
                MU,
            )
        };
        let mut redundant = LewisTask::new(lewis(true));
        redundant.linear_m_x = false;
        let err = mk(&mut redundant, &[1.0, 1.0]).unwrap_err();
        assert!(err.contains("no task regressor"), "{err}");
        let err = mk(&mut LewisTask::new(lewis(true)), &[0.0, 0.0]).unwrap_err();
        assert!(err.contains("M^_x(theta0)"), "{err}");
        assert!(mk(&mut LewisTask::new(lewis(true)), &[1.0, 1.0]).is_ok());
    }
}

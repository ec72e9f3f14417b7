//! Passivity-based adaptive control in task space, "task-space Slotine-Li" (source 003,
//! section 6.1.9, eqs. 17-20), written with the joint regressor through the reference lift:
//!
//!   (Y, q'_r) = lift(v, a):  J q'_r = v,  J q''_r + J' q'_r = a,  Y = Y(q, q', q'_r, q''_r),
//!   tau = Y theta^ - J^T K r,   theta^' = -Gamma Y^T s_q,   s_q = q' - q'_r,
//!
//! with v = x'_d - Lambda x~, a = x''_d - Lambda x~', r = x' - v = x~' + Lambda x~ = J s_q. For a
//! non-redundant task Y theta = J^T (M_x a + C_x v + g_x) and Y^T s_q = Y_x^T r: the source's
//! u = Y_x theta^ - K r, theta^' = -Gamma Y_x^T r (its T^-1 = Gamma). Closed loop
//! M s_q' + C s_q + J^T K J s_q = Y theta~; V = 1/2 s_q^T M s_q + 1/2 theta~^T Gamma^-1 theta~
//! (= 1/2 r^T M_x r + ...) has V' = -r^T K r: r -> 0, x~ -> 0 from any theta^(0), theta^ bounded.
//! The joint regressor stays linear in theta on a redundant arm too (where M_x is not). The update
//! carries the project's drift protections and saturation gate ([`Adaptation`]).

use super::jt;
use crate::law::{Adaptation, LawId};
use crate::model::dynamic::{Joints, Params, MAX_PARAMS};
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskNeeds, TaskOutput, TaskVec};

#[derive(Debug, Clone)]
pub struct TaskAdaptivePassivity {
    pub k: TaskVec,
    pub lambda: TaskVec,
    pub adapt: Adaptation<MAX_PARAMS>,
    theta_hat: Params,
    /// The model's parameters in use: Y's columns past p are zero.
    p: usize,
    names: Vec<&'static str>,
}

impl TaskAdaptivePassivity {
    /// The plain law with adaptation gain `gamma` for `model`'s parameters, from `theta0`.
    pub fn new(model: &dyn TaskModel, k: TaskVec, lambda: TaskVec, gamma: Params, theta0: Params) -> Self {
        Self::with_adaptation(model, k, lambda, Adaptation::plain(gamma), theta0)
    }

    pub fn with_adaptation(
        model: &dyn TaskModel,
        k: TaskVec,
        lambda: TaskVec,
        adapt: Adaptation<MAX_PARAMS>,
        theta0: Params,
    ) -> Self {
        Self {
            k,
            lambda,
            adapt,
            theta_hat: theta0,
            p: model.n_params(),
            names: model.param_names().to_vec(),
        }
    }

    pub fn theta_hat(&self) -> &Params {
        &self.theta_hat
    }
}

impl TaskLaw for TaskAdaptivePassivity {
    fn id(&self) -> LawId {
        LawId::TaskAdaptivePassivity
    }
    /// Y(q, q', q'_r, q''_r) carries the dynamics: C_x and g_x are not read.
    fn needs(&self) -> TaskNeeds {
        TaskNeeds::KINEMATICS
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, dt: f64) -> TaskOutput {
        let (v, a, r) = super::references(x, &self.lambda);
        let (y, qr_d) = model.reference_regressor(x.st, x.q, x.qd, &v, &a, &Joints::zeros());
        // Y^T s_q and Y theta^ over the p columns in use only (as slotine_li.rs).
        let p = self.p;
        let yts = super::yt_times(&y, &(x.qd - qr_d), p);
        self.adapt.step_active(&mut self.theta_hat, &yts, r.norm(), dt, p);
        let tau = super::y_times(&y, &self.theta_hat, p) - jt(model, x.st, &self.k.component_mul(&r));
        TaskOutput { tau, r }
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
    use crate::model::pad_params;

    const GAMMA: f64 = 5.0;

    fn law(theta0: &[f64]) -> TaskAdaptivePassivity {
        TaskAdaptivePassivity::new(
            &LewisTask::new(lewis(true)),
            task_gains(&[30.0, 30.0]),
            task_gains(&[8.0, 8.0]),
            Params::repeat(GAMMA),
            pad_params(theta0),
        )
    }

    #[test]
    fn converges_from_wrong_estimates_with_v_non_increasing() {
        // V = 1/2 r^T M_x r + 1/2 theta~^T Gamma^-1 theta~ (true M_x) must not grow.
        let truth = [0.8f64, 2.3];
        let (mut v_prev, mut v_first, mut tail, mut head) = (f64::INFINITY, None, 0.0f64, 0.0f64);
        let mut th = [0.0f64; 2];
        run(
            Box::new(law(&[0.0, 0.0])),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            20.0,
            |k| {
                let est = k.law.estimates();
                th = [est[0], est[1]];
                let r = crate::task::task_vec(&[k.r[0], k.r[1]]);
                let th_err = [est[0] - truth[0], est[1] - truth[1]];
                let v = 0.5 * r.dot(&(k.st.m * r)) + 0.5 * (th_err[0].powi(2) + th_err[1].powi(2)) / GAMMA;
                assert!(v <= v_prev * (1.0 + 1e-4) + 1e-9, "t {}: V {v_prev} -> {v}", k.t);
                v_first.get_or_insert(v);
                v_prev = v;
                if k.t < 2.0 {
                    head = head.max(k.x_err.amax());
                }
                if k.t > 16.0 {
                    tail = tail.max(k.x_err.amax());
                }
            },
        );
        eprintln!("task_adaptive_passivity: V {v_first:?} -> {v_prev:.3e}, |x~| first 2 s {head:.3e}, last 4 s {tail:.3e} m, theta^ {th:?}");
        assert!(v_prev < 0.1 * v_first.unwrap(), "V {v_first:?} -> {v_prev}");
        assert!(
            tail < 1e-3 && tail < 1e-2 * head,
            "|x~| first 2 s {head}, last 4 s {tail}"
        );
        // The circle excites both masses: the estimates approach the truth.
        assert!(
            (th[0] - truth[0]).abs() < 0.1 && (th[1] - truth[1]).abs() < 0.1,
            "theta^ = {th:?}"
        );
    }

    #[test]
    fn adaptation_beats_the_same_law_frozen_at_its_initial_estimate() {
        let q0 = off_circle_start();
        let tail = |gamma: f64| {
            let mut l = law(&[0.4, 1.2]);
            l.adapt.gamma = Params::repeat(gamma);
            tail_error(
                Box::new(l),
                LewisTask::new(lewis(true)),
                lewis(true),
                q0,
                &test_circle(),
                20.0,
                16.0,
            )
        };
        let (frozen, adaptive) = (tail(0.0), tail(GAMMA));
        eprintln!("task_adaptive_passivity: tail |x~| frozen {frozen:.3e}, adaptive {adaptive:.3e} m");
        assert!(frozen > 10.0 * adaptive, "frozen {frozen} vs adaptive {adaptive}");
    }
}

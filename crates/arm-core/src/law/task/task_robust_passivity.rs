//! Passivity-based robust control in task space (source 003, section 6.1.8, eqs. 8-16; Spong),
//! with the joint regressor through the reference lift:
//!
//!   (Y, q'_r) = lift(v, a),   tau = Y (theta0 + dtheta) - J^T K r,
//!   dtheta = -rho w / ||w||  if ||w|| > eps,   -(rho / eps) w  otherwise,   w = Y^T s_q,
//!
//! s_q = q' - q'_r (so r = J s_q, and Y^T s_q = Y_x^T r for a non-redundant task: the source's
//! Y^T r), v = x'_d - Lambda x~, a = x''_d - Lambda x~', r = x~' + Lambda x~, theta0 a fixed
//! nominal with ||theta - theta0|| <= rho (eq. 13). Closed loop
//! M s_q' + C s_q + J^T K r = Y (theta0 - theta + dtheta) (eq. 12); with V = 1/2 s_q^T M s_q
//! (= 1/2 r^T M_x r): V' <= -r^T K r + rho eps / 4 (the smoothing ball costs at most rho eps / 4),
//! so r and x~ are uniformly ultimately bounded with V -> <= rho eps m_x,max / (8 k_min): the
//! bound shrinks with eps. Only a constant bound on the parameter error is needed (eq. 16).

use super::jt;
use crate::law::LawId;
use crate::model::dynamic::{Joints, Params};
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskNeeds, TaskOutput, TaskVec};

#[derive(Debug, Clone)]
pub struct TaskRobustPassivity {
    pub k: TaskVec,
    pub lambda: TaskVec,
    /// Fixed nominal parameters.
    pub theta0: Params,
    /// Bound on ||theta - theta0||.
    pub rho: f64,
    /// Width of the smoothing ball on ||Y^T s_q|| (0 = pure unit-vector switching).
    pub eps: f64,
    p: usize,
}

impl TaskRobustPassivity {
    pub fn new(model: &dyn TaskModel, k: TaskVec, lambda: TaskVec, theta0: Params, rho: f64, eps: f64) -> Self {
        Self {
            k,
            lambda,
            theta0,
            rho,
            eps,
            p: model.n_params(),
        }
    }

    /// The robust term dtheta for w = Y^T s_q (eq. 14).
    #[inline]
    pub fn delta_theta(&self, w: &Params) -> Params {
        super::layer(w, self.rho, self.eps)
    }
}

impl TaskLaw for TaskRobustPassivity {
    fn id(&self) -> LawId {
        LawId::TaskRobustPassivity
    }
    /// Y(q, q', q'_r, q''_r) carries the dynamics: C_x and g_x are not read.
    fn needs(&self) -> TaskNeeds {
        TaskNeeds::KINEMATICS
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let (v, a, r) = super::references(x, &self.lambda);
        let (y, qr_d) = model.reference_regressor(x.st, x.q, x.qd, &v, &a, &Joints::zeros());
        // Over the p columns in use (Y is zero past them).
        let w = super::yt_times(&y, &(x.qd - qr_d), self.p);
        let theta = self.theta0 + self.delta_theta(&w);
        let tau = super::y_times(&y, &theta, self.p) - jt(model, x.st, &self.k.component_mul(&r));
        TaskOutput { tau, r }
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use crate::model::pad_params;

    const K: f64 = 30.0;
    const LAMBDA: f64 = 8.0;

    fn law(rho: f64, eps: f64) -> TaskRobustPassivity {
        TaskRobustPassivity::new(
            &LewisTask::new(lewis(true)),
            task_gains(&[K, K]),
            task_gains(&[LAMBDA, LAMBDA]),
            pad_params(&[0.4, 1.15]), // half the truth (0.8, 2.3)
            rho,
            eps,
        )
    }

    /// (max |x~_i| over t >= 4 s, the theoretical bound there, total variation of tau there).
    fn tail(law: TaskRobustPassivity) -> (f64, f64, f64) {
        let (rho, eps) = (law.rho, law.eps);
        let (mut worst, mut mx_min, mut mx_max, mut tv, mut prev) =
            (0.0f64, f64::INFINITY, 0.0f64, 0.0, None::<crate::model::VecN<2>>);
        run(
            Box::new(law),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            6.0,
            |k| {
                if k.t >= 4.0 {
                    worst = worst.max(k.x_err.amax());
                    let eig = k.st.m.fixed_view::<2, 2>(0, 0).into_owned().symmetric_eigenvalues();
                    mx_min = mx_min.min(eig.min());
                    mx_max = mx_max.max(eig.max());
                    if let Some(p) = prev {
                        tv += (k.tau - p).abs().sum();
                    }
                    prev = Some(k.tau);
                }
            },
        );
        // V -> <= rho eps m_x,max / (8 k), ||r|| <= sqrt(2 V / m_x,min), |x~_i| <= ||r|| / lambda.
        let bound = (rho * eps * mx_max / (4.0 * K * mx_min)).sqrt() / LAMBDA;
        (worst, bound, tv)
    }

    #[test]
    fn robust_term_is_continuous_and_bounded_by_rho() {
        let l = law(2.0, 0.5);
        let u = pad_params(&[0.6, -0.8]);
        for r in [10.0, 1.0, 0.5 + 1e-12, 0.5, 0.25, 0.0] {
            let d = l.delta_theta(&(u * r));
            let expect = -u * (2.0 * (r / 0.5).min(1.0));
            assert!((d - expect).norm() < 1e-9, "r {r}: {:?}", &d.as_slice()[..2]);
        }
        assert_eq!(law(2.0, 0.0).delta_theta(&Params::zeros()), Params::zeros());
    }

    #[test]
    fn the_ultimate_bound_holds_and_shrinks_with_eps() {
        let rho = 1.3;
        assert!(
            rho >= (0.4f64.powi(2) + 1.15f64.powi(2)).sqrt(),
            "rho must bound ||theta - theta0||"
        );
        let (fixed, _, _) = tail(law(0.0, 1.0));
        let mut prev = f64::INFINITY;
        for eps in [10.0, 1.0, 0.1] {
            let (e, bound, tv) = tail(law(rho, eps));
            eprintln!("task_robust_passivity: eps {eps}: tail |x~| {e:.3e} m (bound {bound:.3e}), TV(tau) {tv:.1}");
            assert!(e <= bound, "eps {eps}: tail |x~| {e} > bound {bound}");
            assert!(e < 0.5 * prev, "eps {eps}: {e} not below half of {prev}");
            assert!(tv < 100.0, "eps {eps}: chattering, TV {tv}");
            prev = e;
        }
        eprintln!("task_robust_passivity: rho = 0 (theta0 alone): tail |x~| {fixed:.3e} m");
        assert!(fixed > 10.0 * prev, "rho = 0: {fixed} vs eps = 0.1: {prev}");
    }
}

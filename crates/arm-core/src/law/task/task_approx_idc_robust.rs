//! Approximate inverse dynamics in task space with a Lyapunov robust outer loop (source 003,
//! section 6.1.4, eqs. 1-20, and its "Approximate IDC": a fixed H_c in place of H(x, x')):
//!
//!   u = M^ a + H_c + g^_x(x),   tau = J^T u,
//!   a = x''_d - K_0 x~ - K_1 x~' + delta_a,                                       (7)
//!   e = [x~; x~'],  e' = A e + B (eta + delta_a),  A = [[0, I], [-K_0, -K_1]],  B = [0; I], (9)
//!   A^T P + P A = -Q,  w = B^T P e,                                               (17)
//!   delta_a = -rho w / ||w||  if ||w|| > eps,   -(rho / eps) w  otherwise.         (18), (20)
//!
//! M^ is either the model's full M^_x(x) or the fixed M^ = 2 / (M_max + M_min) I of eq. 14, with
//! M_min, M_max bounds of the eigenvalues of M_x^-1 over the workspace (eq. 13;
//! [`inverse_inertia_bounds`] samples them): then ||M_x^-1 M^ - I|| <= alpha =
//! (M_max - M_min) / (M_max + M_min) < 1. The uncertainty
//! eta = (M_x^-1 M^ - I) a + M_x^-1 (H_c - C_x x' + g^_x - g_x) (eqs. 4-6) is bounded by rho:
//! either a constant, or eq. 16, rho = (gamma_1 ||e|| + gamma_2 ||e||^2 + gamma_3) / (1 - alpha).
//! With ||eta|| <= rho, V = e^T P e has V' <= -e^T Q e + rho eps / 2 (the layer costs at most
//! 2 rho eps / 4): e is uniformly ultimately bounded, the bound shrinking with eps.
//! Source 003 prints eq. 20's inner branch as -rho B^T P e; the continuous form -(rho/eps) w,
//! which meets the outer branch at ||w|| = eps, is used (as in `robust_inverse_dynamics`).

use crate::law::{ErrorLyapunov, LawId};
use crate::model::dynamic::Joints;
use crate::task::{TaskInput, TaskLaw, TaskMat, TaskModel, TaskOutput, TaskState, TaskVec, MAX_TASK};

/// Which inertia the inner loop uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ApproxInertia {
    /// The model's M^_x(x), recomputed every tick.
    Full,
    /// M^ = 2 / (m_max + m_min) I, m_min <= eig(M_x^-1) <= m_max (source 003 eq. 14).
    Fixed { m_min: f64, m_max: f64 },
}

impl ApproxInertia {
    /// alpha = (m_max - m_min) / (m_max + m_min), the bound of ||M_x^-1 M^ - I|| for the fixed
    /// inertia; `None` for the full one (whose bound depends on the model error).
    pub fn alpha(&self) -> Option<f64> {
        match *self {
            ApproxInertia::Full => None,
            ApproxInertia::Fixed { m_min, m_max } => Some((m_max - m_min) / (m_max + m_min)),
        }
    }

    /// M^ a, with M^ = `m_x` (the model's M^_x) or the fixed 2 / (m_max + m_min) I.
    #[inline]
    pub fn times(&self, m_x: &TaskMat, a: &TaskVec) -> TaskVec {
        match *self {
            ApproxInertia::Full => m_x * a,
            ApproxInertia::Fixed { m_min, m_max } => a * (2.0 / (m_max + m_min)),
        }
    }
}

/// The bound rho on ||eta||.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustBound {
    Constant(f64),
    /// Source 003 eq. 16: rho(e) = (gamma1 ||e|| + gamma2 ||e||^2 + gamma3) / (1 - alpha).
    Eq16 {
        alpha: f64,
        gamma1: f64,
        gamma2: f64,
        gamma3: f64,
    },
}

impl RobustBound {
    #[inline]
    pub fn rho(&self, e_norm: f64) -> f64 {
        match *self {
            RobustBound::Constant(rho) => rho,
            RobustBound::Eq16 {
                alpha,
                gamma1,
                gamma2,
                gamma3,
            } => (gamma1 * e_norm + gamma2 * e_norm * e_norm + gamma3) / (1.0 - alpha),
        }
    }
}

/// Bounds (m_min, m_max) of the eigenvalues of M_x^-1 over the given joint states (at rest),
/// for [`ApproxInertia::Fixed`]: only the model's m task coordinates count. Not real-time.
pub fn inverse_inertia_bounds(model: &mut dyn TaskModel, samples: &[Joints]) -> Result<(f64, f64), String> {
    let m = model.task_dim();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let mut st = TaskState::default();
    for (k, q) in samples.iter().enumerate() {
        model
            .evaluate(q, &Joints::zeros(), &mut st)
            .map_err(|s| format!("sample {k}: {}", s.describe()))?;
        let mx = nalgebra::DMatrix::from_fn(m, m, |i, j| st.m[(i, j)]);
        for ev in mx.symmetric_eigenvalues().iter() {
            if *ev <= 0.0 {
                return Err(format!("sample {k}: M_x not positive definite (eigenvalue {ev})"));
            }
            lo = lo.min(1.0 / ev);
            hi = hi.max(1.0 / ev);
        }
    }
    if samples.is_empty() {
        return Err("no samples".into());
    }
    Ok((lo, hi))
}

#[derive(Debug, Clone)]
pub struct TaskApproxIdcRobust {
    pub k0: TaskVec,
    pub k1: TaskVec,
    pub inertia: ApproxInertia,
    /// The fixed H_c standing in for C_x x' (0 by default).
    pub h_c: TaskVec,
    pub bound: RobustBound,
    /// Boundary layer on ||w|| (> 0; 0 = the discontinuous eq. 18).
    pub eps: f64,
    /// P of the error system, per coordinate.
    pub lyap: ErrorLyapunov<MAX_TASK>,
}

impl TaskApproxIdcRobust {
    /// Gains k0, k1 > 0 (A Hurwitz), Q = diag(q_pos, q_vel) > 0, eps >= 0; eq. 16 needs
    /// alpha < 1.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        k0: TaskVec,
        k1: TaskVec,
        q_pos: TaskVec,
        q_vel: TaskVec,
        inertia: ApproxInertia,
        h_c: TaskVec,
        bound: RobustBound,
        eps: f64,
    ) -> Result<Self, String> {
        if k0
            .iter()
            .chain(k1.iter())
            .chain(q_pos.iter())
            .chain(q_vel.iter())
            .any(|v| v.is_nan() || *v <= 0.0)
        {
            return Err("k0, k1, q_pos and q_vel must be > 0".into());
        }
        if let ApproxInertia::Fixed { m_min, m_max } = inertia {
            if !(m_min > 0.0 && m_max >= m_min) {
                return Err(format!("need 0 < m_min <= m_max, got {m_min}, {m_max}"));
            }
        }
        if let RobustBound::Eq16 { alpha, .. } = bound {
            if !(0.0..1.0).contains(&alpha) {
                return Err(format!("alpha = {alpha} must be in [0, 1)"));
            }
        }
        if eps.is_nan() || eps < 0.0 {
            return Err(format!("eps = {eps} must be >= 0"));
        }
        Ok(Self {
            k0,
            k1,
            inertia,
            h_c,
            bound,
            eps,
            lyap: ErrorLyapunov::solve(&k0, &k1, &q_pos, &q_vel),
        })
    }

    /// delta_a for w = B^T P e and bound rho.
    #[inline]
    pub fn delta_a(&self, w: &TaskVec, rho: f64) -> TaskVec {
        super::layer(w, rho, self.eps)
    }
}

impl TaskLaw for TaskApproxIdcRobust {
    fn id(&self) -> LawId {
        LawId::TaskApproxIdcRobust
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let (e, ed) = (x.x_err(), x.xd_err());
        let rho = self.bound.rho((e.norm_squared() + ed.norm_squared()).sqrt());
        let w = self.lyap.bt_p_x(&e, &ed);
        let a = x.desired.qdd - self.k0.component_mul(&e) - self.k1.component_mul(&ed) + self.delta_a(&w, rho);
        super::approx_idc(model, x, &self.inertia, &self.h_c, &a)
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;

    const KP: f64 = 100.0;
    const KD: f64 = 20.0;

    /// Q = diag(Q_POS, Q_VEL) per coordinate: w = P12 x~ + P22 x~' = 1.25 (16 x~ + x~'), so the
    /// layer's high gain acts on a sliding-like combination rather than on x~' alone (which
    /// would overdamp the loop and slow the decay of x~).
    const Q_POS: f64 = 4000.0;
    const Q_VEL: f64 = 10.0;

    fn law(inertia: ApproxInertia, rho: f64, eps: f64) -> TaskApproxIdcRobust {
        TaskApproxIdcRobust::new(
            task_gains(&[KP, KP]),
            task_gains(&[KD, KD]),
            task_gains(&[Q_POS, Q_POS]),
            task_gains(&[Q_VEL, Q_VEL]),
            inertia,
            TaskVec::zeros(),
            RobustBound::Constant(rho),
            eps,
        )
        .unwrap()
    }

    /// Eigenvalue bounds of M_x^-1 on a grid over the test circle's annulus.
    fn circle_bounds() -> (f64, f64) {
        let mut samples = Vec::new();
        for i in 0..24 {
            for rad in [0.0, 0.15, 0.3] {
                let phi = f64::from(i) * std::f64::consts::TAU / 24.0;
                let q = ik([1.0 + rad * phi.cos(), 0.8 + rad * phi.sin()]);
                let mut j = Joints::zeros();
                j[0] = q[0];
                j[1] = q[1];
                samples.push(j);
            }
        }
        inverse_inertia_bounds(&mut LewisTask::new(lewis(true)), &samples).unwrap()
    }

    /// (max |x~_i| over t >= 4 s, max e^T P e there).
    fn tail(l: TaskApproxIdcRobust) -> (f64, f64) {
        let lyap = l.lyap.clone();
        let (mut worst, mut v) = (0.0f64, 0.0f64);
        run(
            Box::new(l),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            6.0,
            |k| {
                if k.t >= 4.0 {
                    worst = worst.max(k.x_err.amax());
                    let xd_d = test_circle().eval(k.t).qd;
                    let ed = crate::task::task_vec(&[k.st.xd[0] - xd_d[0], k.st.xd[1] - xd_d[1]]);
                    v = v.max(lyap.quadratic(&crate::task::task_vec(&[k.x_err[0], k.x_err[1]]), &ed));
                }
            },
        );
        (worst, v)
    }

    #[test]
    fn fixed_inertia_with_the_robust_term_is_ultimately_bounded_and_the_bound_shrinks_with_eps() {
        let (m_min, m_max) = circle_bounds();
        let fixed = ApproxInertia::Fixed { m_min, m_max };
        let alpha = fixed.alpha().unwrap();
        eprintln!("task_approx_idc_robust: eig(M_x^-1) in [{m_min:.3}, {m_max:.3}], alpha {alpha:.3}");
        assert!(alpha < 1.0);
        let rho = 20.0;
        // V' <= -e^T Q e + rho eps / 2, e^T Q e >= (Q_VEL / p_max) V: V -> <= p_max rho eps / (2 Q_VEL).
        // Inside the layer the robust term adds the gain (rho / eps) P22 on x~': eps = 0.1 makes it
        // 250 /s, well inside what 1 kHz sampling allows.
        let j = law(fixed, rho, 1.0).lyap.joints[0];
        let p_max = 0.5 * (j.p11 + j.p22) + (0.25 * (j.p11 - j.p22).powi(2) + j.p12 * j.p12).sqrt();
        let (none, _) = tail(law(fixed, 0.0, 1.0));
        let mut prev = f64::INFINITY;
        for eps in [10.0, 1.0, 0.1] {
            let (e, v) = tail(law(fixed, rho, eps));
            let bound = p_max * rho * eps / (2.0 * Q_VEL);
            eprintln!(
                "task_approx_idc_robust: fixed M^, eps {eps}: tail |x~| {e:.3e} m, max V {v:.3e} (bound {bound:.3e})"
            );
            assert!(v <= bound, "eps {eps}: V {v} above {bound}");
            assert!(e < 0.5 * prev, "eps {eps}: {e} not below half of {prev}");
            prev = e;
        }
        eprintln!("task_approx_idc_robust: fixed M^ without the robust term: tail |x~| {none:.3e} m");
        assert!(none > 10.0 * prev, "no robust term {none} vs eps = 0.1 {prev}");
    }

    #[test]
    fn the_full_inertia_only_misses_the_velocity_terms() {
        let (m_min, m_max) = circle_bounds();
        let (full, _) = tail(law(ApproxInertia::Full, 0.0, 1.0));
        let (fixed, _) = tail(law(ApproxInertia::Fixed { m_min, m_max }, 0.0, 1.0));
        eprintln!("task_approx_idc_robust: no robust term: tail |x~| full M^_x {full:.3e}, fixed M^ {fixed:.3e} m");
        assert!(fixed > 3.0 * full, "full {full} vs fixed {fixed}");
    }

    #[test]
    fn eq16_bound_and_checks() {
        let b = RobustBound::Eq16 {
            alpha: 0.5,
            gamma1: 1.0,
            gamma2: 2.0,
            gamma3: 3.0,
        };
        assert!((b.rho(2.0) - (2.0 + 8.0 + 3.0) / 0.5).abs() < 1e-12);
        let bad = TaskApproxIdcRobust::new(
            task_gains(&[KP]),
            task_gains(&[KD]),
            task_gains(&[1.0]),
            task_gains(&[1.0]),
            ApproxInertia::Full,
            TaskVec::zeros(),
            RobustBound::Eq16 {
                alpha: 1.0,
                gamma1: 0.0,
                gamma2: 0.0,
                gamma3: 0.0,
            },
            0.1,
        );
        assert!(bad.is_err());
    }
}

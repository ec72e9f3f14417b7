//! Source 003's pre-condition for inverse dynamics control in task space: before choosing
//! between full IDC (every term of M_x, H = C_x x', g_x online) and approximate IDC (a fixed H_c
//! in place of H(x, x')), check on the trajectory that H varies by less than 10 % and that it
//! contributes less than 1 % of the dynamics M_x x'' + g_x.
//!
//! Evaluated on the desired trajectory at the controller's model: at each sample of
//! [`Scenario::task_samples`] (IK continued from `plant.q0`), q' = J^+ x'_d (J^-1 for a
//! non-redundant task), then
//!
//!   H_k = C_x(x_k, x'_k) x'_d,k,   D_k = M_x(x_k) x''_d,k + g_x(x_k),
//!   variation    = max_k |H_k - H_bar| / max_k |H_k|     (H_bar = the mean of H_k: the best H_c),
//!   contribution = max_k |H_k| / max_k |D_k|,
//!
//! with |.| the Euclidean norm over the task coordinates (forces and moments in their SI units).
//! Peaks rather than per-sample ratios, because D_k passes near zero on a horizontal arm at
//! rest. H is quadratic in x', so on one path the contribution grows with the speed squared
//! where g_x dominates D. Not real-time: runs once at startup.

use crate::Scenario;
use arm_core::law::task::inverse_inertia_bounds;
use arm_core::model::dynamic::{Joints, MAX_DOF};
use arm_core::task::{task_desired, TaskState, TaskVec};
use nalgebra::DMatrix;

/// Source 003's thresholds: H varies by less than 10 % ...
pub const MAX_VARIATION: f64 = 0.10;
/// ... and contributes less than 1 % of M_x x'' + g_x.
pub const MAX_CONTRIBUTION: f64 = 0.01;

/// The pre-condition measured over one scenario's desired trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct HPrecondition {
    pub samples: usize,
    /// max_k |H_k|.
    pub h_peak: f64,
    /// max_k |M_x x''_d + g_x|.
    pub dynamics_peak: f64,
    /// The mean of H over the samples, per task coordinate (the constant H_c closest to H).
    pub h_mean: Vec<f64>,
    pub variation: f64,
    pub contribution: f64,
    /// Source 003 eq. 14's alpha = (m_max - m_min) / (m_max + m_min) of the fixed
    /// M^ = 2/(m_max + m_min) I over the same samples (m = eig(M_x^-1)): how far a scalar
    /// inertia is from M_x.
    pub fixed_inertia_alpha: f64,
}

impl HPrecondition {
    pub fn variation_holds(&self) -> bool {
        self.variation < MAX_VARIATION
    }
    pub fn contribution_holds(&self) -> bool {
        self.contribution < MAX_CONTRIBUTION
    }
    pub fn holds(&self) -> bool {
        self.variation_holds() && self.contribution_holds()
    }

    /// One line for the start log and the report.
    pub fn line(&self) -> String {
        let verdict = |ok: bool| if ok { "ok" } else { "FAILS" };
        format!(
            "source 003 IDC pre-condition over {} samples of x_d: H = C_x x' varies by {:.1} % (< 10 %: {}), \
             contributes {:.3} % of M_x x'' + g_x (< 1 %: {}; |H| peak {:.3e}, |M_x x'' + g_x| peak {:.3e}); \
             mean H {:?}; eq. 14 fixed inertia alpha {:.3}: pre-condition {}",
            self.samples,
            100.0 * self.variation,
            verdict(self.variation_holds()),
            100.0 * self.contribution,
            verdict(self.contribution_holds()),
            self.h_peak,
            self.dynamics_peak,
            self.h_mean.iter().map(|v| (v * 1e6).round() / 1e6).collect::<Vec<_>>(),
            self.fixed_inertia_alpha,
            if self.holds() { "holds" } else { "does not hold" },
        )
    }
}

impl Scenario {
    /// Source 003's pre-condition over this task-space scenario's desired trajectory, at the
    /// controller's model. Errors for a joint-space law or where a sample is unusable.
    pub fn h_precondition(&self) -> Result<HPrecondition, String> {
        let mut model = self.task_model(&self.controller.theta)?;
        let samples = self.task_samples(model.as_mut())?;
        let traj = self.build_trajectory::<MAX_DOF>();
        let (m, n) = (model.task_dim(), model.dof());
        let mut st = TaskState::default();
        let (mut hs, mut dynamics_peak) = (Vec::with_capacity(samples.len()), 0.0f64);
        for (t, q) in &samples {
            let d = task_desired(&traj.eval(*t));
            model
                .evaluate(q, &Joints::zeros(), &mut st)
                .map_err(|s| format!("t = {t:.3} s: {}", s.describe()))?;
            // q' = J^+ x'_d: the joint rates that realise the desired task velocity.
            let j = DMatrix::from_fn(m, n, |r, c| st.j[(r, c)]);
            let xd = DMatrix::from_fn(m, 1, |r, _| d.qd[r]);
            let qd_dyn = j.pseudo_inverse(1e-12).map_err(|e| format!("t = {t:.3} s: J^+: {e}"))? * xd;
            let mut qd = Joints::zeros();
            for c in 0..n {
                qd[c] = qd_dyn[c];
            }
            model
                .evaluate(q, &qd, &mut st)
                .map_err(|s| format!("t = {t:.3} s: {}", s.describe()))?;
            // Only the task's m coordinates (the padding is M_x = I, C_x = 0).
            let h = TaskVec::from_fn(|r, _| if r < m { (st.c * d.qd)[r] } else { 0.0 });
            let dyn_k = TaskVec::from_fn(|r, _| if r < m { (st.m * d.qdd + st.g)[r] } else { 0.0 });
            hs.push(h);
            dynamics_peak = dynamics_peak.max(dyn_k.norm());
        }
        let h_peak = hs.iter().map(|h| h.norm()).fold(0.0, f64::max);
        let mean = hs.iter().fold(TaskVec::zeros(), |a, h| a + h) / hs.len().max(1) as f64;
        let spread = hs.iter().map(|h| (h - mean).norm()).fold(0.0, f64::max);
        let joints: Vec<Joints> = samples.iter().map(|(_, q)| *q).collect();
        let (m_min, m_max) = inverse_inertia_bounds(model.as_mut(), &joints)?;
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        Ok(HPrecondition {
            samples: samples.len(),
            h_peak,
            dynamics_peak,
            h_mean: mean.as_slice()[..m].to_vec(),
            variation: ratio(spread, h_peak),
            contribution: ratio(h_peak, dynamics_peak),
            fixed_inertia_alpha: (m_max - m_min) / (m_max + m_min),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// The 3-RRR in a vertical plane, its platform on a 5 cm circle at `speed` m/s (ramp 1 s).
    fn rrr3(plane: &str, speed: f64) -> Scenario {
        let text = format!(
            r#"
name = "pre"
[run]
rate_hz = 1000
duration_s = 4
[arm]
model = "rrr3"
elbows = "+++"
plane = "{plane}"
[plant]
q0 = [-2.498091544796509, -0.40369644240331365, 1.6906986599898817]
[controller]
law = "task_idc_pid"
kp = 100.0
kd = 20.0
ki = 100.0
[trajectory]
kind = "circle"
center = [-0.05, 0.0, 0.0]
radius = 0.05
speed = {speed}
ramp_s = 1.0
"#
        );
        crate::parse(Path::new("pre.toml"), &text).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_velocity_term_grows_with_the_speed_squared_against_gravity() {
        // With gravity, D = M_x x'' + g_x is dominated by g_x at these speeds (x'' = v^2 / r is
        // 0.8 % of g at 0.2 m/s), while H = C_x(x, x') x' is quadratic in x': doubling the speed
        // on the same path multiplies the contribution by ~4.
        let slow = rrr3("vertical", 0.1).h_precondition().unwrap();
        let fast = rrr3("vertical", 0.2).h_precondition().unwrap();
        eprintln!("slow: {}\nfast: {}", slow.line(), fast.line());
        assert!(slow.h_peak > 0.0 && slow.dynamics_peak > 0.0);
        let r = fast.contribution / slow.contribution;
        assert!((r - 4.0).abs() < 0.4, "contribution ratio {r}, expected ~4");
        assert!(slow.contribution < fast.contribution);
    }

    #[test]
    fn on_a_horizontal_table_the_contribution_does_not_fall_with_the_speed_squared() {
        // Without gravity D = M_x x'' is itself driven by the speed: the ramp's tangential
        // acceleration v / ramp_s and the centripetal v^2 / r, so H / D ~ v / (c_1 + c_2 v)
        // grows by between 1x and 4x for 4x the speed (against 16x with gravity), and slowing
        // down does not make the velocity term negligible.
        let slow = rrr3("horizontal", 0.05).h_precondition().unwrap();
        let fast = rrr3("horizontal", 0.2).h_precondition().unwrap();
        eprintln!("slow: {}\nfast: {}", slow.line(), fast.line());
        let r = fast.contribution / slow.contribution;
        assert!(r > 1.0 && r < 4.0, "contribution ratio {r}, expected in (1, 4)");
        assert!(!slow.contribution_holds(), "contribution {}", slow.contribution);
        // And a circle turns H around: its mean is far from it, a fixed H_c cannot follow.
        assert!(fast.variation > MAX_VARIATION, "variation {}", fast.variation);
    }

    #[test]
    fn a_joint_space_law_has_no_task_precondition() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/rrr3_computed_torque.toml"
        ))
        .unwrap();
        let s = crate::parse(Path::new("rrr3_computed_torque.toml"), &text).unwrap();
        assert!(s.h_precondition().is_err());
    }
}

//! PD control in task space (source 003, section 6.1.6):
//!
//!   u = -K_p x~ - K_d x~',   tau = J^T u,
//!
//! and the industrial variant the source mentions, which leaves x'_d out of the damping for
//! ease of tuning: u = -K_p x~ - K_d x'. No model at all. For a set point without gravity,
//! V = 1/2 x'^T M_x x' + 1/2 x~^T K_p x~ has V' = -x'^T K_d x' (M_x' - 2 C_x skew), so x~ -> 0
//! (LaSalle). Under gravity the arm settles where the spring holds the load: K_p x~ = -g_x(x).

use super::jt;
use crate::law::LawId;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec};

#[derive(Debug, Clone, PartialEq)]
pub struct TaskPd {
    pub kp: TaskVec,
    pub kd: TaskVec,
    /// Damp x~' = x' - x'_d (true) or x' alone (false, the industrial variant).
    pub damp_error_velocity: bool,
}

impl TaskPd {
    /// u = -K_p x~ - K_d x~'.
    pub fn new(kp: TaskVec, kd: TaskVec) -> Self {
        Self {
            kp,
            kd,
            damp_error_velocity: true,
        }
    }

    /// u = -K_p x~ - K_d x' (x'_d not used).
    pub fn industrial(kp: TaskVec, kd: TaskVec) -> Self {
        Self {
            damp_error_velocity: false,
            ..Self::new(kp, kd)
        }
    }
}

impl TaskLaw for TaskPd {
    fn id(&self) -> LawId {
        LawId::TaskPd
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let ed = if self.damp_error_velocity { x.xd_err() } else { x.st.xd };
        let u = -self.kp.component_mul(&x.x_err()) - self.kd.component_mul(&ed);
        TaskOutput {
            tau: jt(model, x.st, &u),
            r: ed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use crate::model::VecN;

    #[test]
    fn regulates_a_set_point_without_gravity_and_sags_by_kp_inverse_g_x_with_it() {
        let (kp, kd) = (task_gains(&[200.0, 200.0]), task_gains(&[40.0, 40.0]));
        let target = [1.1, 0.9];
        let q0 = ik([1.3, 0.5]);
        for industrial in [false, true] {
            let law = || -> Box<dyn TaskLaw> {
                Box::new(if industrial {
                    TaskPd::industrial(kp, kd)
                } else {
                    TaskPd::new(kp, kd)
                })
            };
            // No gravity: GAS, x~ -> 0.
            let e = tail_error(
                law(),
                LewisTask::new(lewis(false)),
                lewis(false),
                q0,
                &hold(target),
                10.0,
                8.0,
            );
            assert!(e < 1e-6, "industrial {industrial}: tail |x~| {e}");
            // Gravity: the end point settles at K_p x~ = -g_x(x), about 0.1 m low here.
            let mut last = None;
            run(
                law(),
                LewisTask::new(lewis(true)),
                lewis(true),
                q0,
                &hold(target),
                10.0,
                |k| {
                    last = Some((k.x_err, VecN::<2>::new(k.st.g[0], k.st.g[1]), k.qd));
                },
            );
            let (x_err, g_x, qd) = last.unwrap();
            assert!(qd.norm() < 1e-6, "not at rest: {qd:?}");
            let expect = VecN::<2>::new(-g_x[0] / kp[0], -g_x[1] / kp[1]);
            assert!(expect.norm() > 0.05, "the sag must be visible: {expect:?}");
            assert!((x_err - expect).norm() < 1e-6, "{x_err:?} vs -K_p^-1 g_x = {expect:?}");
        }
    }

    #[test]
    fn the_industrial_variant_lags_a_moving_target_more() {
        // Damping x' instead of x~' drags against the reference velocity.
        let (kp, kd) = (task_gains(&[400.0, 400.0]), task_gains(&[40.0, 40.0]));
        let q0 = ik([1.3, 0.8]);
        let tail = |law: TaskPd| {
            tail_error(
                Box::new(law),
                LewisTask::new(lewis(false)),
                lewis(false),
                q0,
                &test_circle(),
                8.0,
                5.0,
            )
        };
        let (full, ind) = (tail(TaskPd::new(kp, kd)), tail(TaskPd::industrial(kp, kd)));
        eprintln!("task_pd: circle tail |x~| full {full:.3e}, industrial {ind:.3e} m");
        assert!(ind > 2.0 * full, "industrial {ind} vs full {full}");
    }
}

//! Passivity-based motion control in task space (source 003, section 6.1.7, eq. 2), the model
//! known:
//!
//!   u = M_x(x) a + C_x(x, x') v + g_x(x) - K r,   tau = J^T u,
//!   v = x'_d - Lambda x~,   a = v' = x''_d - Lambda x~',   r = x' - v = x~' + Lambda x~.
//!
//! Closed loop (eq. 3): M_x r' + C_x r + K r = 0. With V = 1/2 r^T M_x r + x~^T Lambda K x~
//! (eq. 4) and M_x' - 2 C_x skew, V' = -x~'^T K x~' - x~^T Lambda K Lambda x~ < 0 (eqs. 5-7):
//! r -> 0 and x~ -> 0 exponentially, without cancelling the nonlinearities into a linear loop.

use super::jt;
use crate::law::LawId;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec};

#[derive(Debug, Clone, PartialEq)]
pub struct TaskPassivity {
    pub k: TaskVec,
    pub lambda: TaskVec,
}

impl TaskPassivity {
    pub fn new(k: TaskVec, lambda: TaskVec) -> Self {
        Self { k, lambda }
    }
}

impl TaskLaw for TaskPassivity {
    fn id(&self) -> LawId {
        LawId::TaskPassivity
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let (v, a, r) = super::references(x, &self.lambda);
        let st = x.st;
        let u = st.m * a + st.c * v + st.g - self.k.component_mul(&r);
        TaskOutput {
            tau: jt(model, st, &u),
            r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use crate::model::ArmModel;

    fn law() -> TaskPassivity {
        TaskPassivity::new(task_gains(&[30.0, 30.0]), task_gains(&[8.0, 8.0]))
    }

    #[test]
    fn r_decays_with_its_storage_function_and_the_circle_is_tracked() {
        // 1/2 r^T M_x r is non-increasing (d/dt = -r^T K r) down to the floor that the 1 kHz
        // zero-order hold leaves; the tail error sits at that floor.
        let (mut w_prev, mut w_first, mut tail) = (f64::INFINITY, None::<f64>, 0.0f64);
        run(
            Box::new(law()),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            6.0,
            |k| {
                let r = crate::task::task_vec(&[k.r[0], k.r[1]]);
                let w = 0.5 * r.dot(&(k.st.m * r));
                let w0 = *w_first.get_or_insert(w);
                if w_prev > 1e-6 * w0 {
                    assert!(w <= w_prev, "t {}: W {w_prev} -> {w}", k.t);
                }
                w_prev = w;
                if k.t > 4.0 {
                    tail = tail.max(k.x_err.amax());
                }
            },
        );
        let w0 = w_first.unwrap();
        assert!(w0 > 0.1, "the start must be off the trajectory: W(0) = {w0}");
        eprintln!("task_passivity: W {w0:.3e} -> {w_prev:.3e}, tail |x~| {tail:.3e} m");
        assert!(w_prev < 1e-6 * w0, "W {w0} -> {w_prev}");
        assert!(tail < 1e-4, "tail |x~| {tail}");
    }

    #[test]
    fn a_wrong_model_leaves_a_tracking_error() {
        let mut heavy = lewis(true);
        heavy.set_theta(&(heavy.theta() * 1.3));
        let q0 = off_circle_start();
        let exact = tail_error(
            Box::new(law()),
            LewisTask::new(lewis(true)),
            lewis(true),
            q0,
            &test_circle(),
            6.0,
            4.0,
        );
        let wrong = tail_error(
            Box::new(law()),
            LewisTask::new(heavy),
            lewis(true),
            q0,
            &test_circle(),
            6.0,
            4.0,
        );
        assert!(wrong > 100.0 * exact, "30 % heavy model {wrong} vs exact {exact}");
    }
}

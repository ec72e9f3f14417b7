//! PD plus gravity compensation in task space (source 003, section 6.1.6; Takegaki-Arimoto):
//!
//!   u = g^_x(x) - K_p x~ - K_d x~',   tau = J^T u  (= g^(q) + J^T (-K_p x~ - K_d x~')).
//!
//! With g^_x = g_x and a set point the closed loop is M_x x'' + C_x x' + K_p x~ + K_d x' = 0;
//! V = 1/2 x'^T M_x x' + 1/2 x~^T K_p x~ gives V' = -x'^T K_d x' <= 0, and by LaSalle x~ -> 0 with
//! no steady-state error. g^_x is the model's (`TaskState::g` at its theta).

use super::jt;
use crate::law::LawId;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec};

#[derive(Debug, Clone, PartialEq)]
pub struct TaskPdGravity {
    pub kp: TaskVec,
    pub kd: TaskVec,
}

impl TaskPdGravity {
    pub fn new(kp: TaskVec, kd: TaskVec) -> Self {
        Self { kp, kd }
    }
}

impl TaskLaw for TaskPdGravity {
    fn id(&self) -> LawId {
        LawId::TaskPdGravity
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let ed = x.xd_err();
        let u = x.st.g - self.kp.component_mul(&x.x_err()) - self.kd.component_mul(&ed);
        TaskOutput {
            tau: jt(model, x.st, &u),
            r: ed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_model::*;
    use super::super::{task_gains, TaskPd};
    use super::*;

    #[test]
    fn gravity_compensation_removes_the_sag_and_a_wrong_g_leaves_one() {
        let (kp, kd) = (task_gains(&[200.0, 200.0]), task_gains(&[40.0, 40.0]));
        let (target, q0) = ([1.1, 0.9], ik([1.3, 0.5]));
        let tail = |law: Box<dyn TaskLaw>, model: crate::model::LewisArm| {
            tail_error(law, LewisTask::new(model), lewis(true), q0, &hold(target), 10.0, 8.0)
        };
        let exact = tail(Box::new(TaskPdGravity::new(kp, kd)), lewis(true));
        let pd = tail(Box::new(TaskPd::new(kp, kd)), lewis(true));
        let mut light = lewis(true);
        light.m2 *= 0.5;
        let wrong = tail(Box::new(TaskPdGravity::new(kp, kd)), light);
        eprintln!("task_pd_gravity: tail |x~| exact g {exact:.3e}, half m2 {wrong:.3e}, no g {pd:.3e} m");
        assert!(exact < 1e-6, "exact g: tail |x~| {exact}");
        assert!(
            pd > 1e4 * exact && wrong > 1e4 * exact,
            "pd {pd}, half m2 {wrong}, exact {exact}"
        );
        // Half the link-2 mass uncompensated: roughly half the plain-PD sag.
        assert!(wrong < 0.8 * pd, "half m2 {wrong} vs none {pd}");
    }
}

//! A task-space law run as a joint-space [`ControlLaw`], so the controller node runs it like any
//! other: each tick the model is evaluated at (q, q') to what the law needs
//! ([`TaskLaw::needs`]: a regressor law skips C_x and g_x), the law computes its torque from the
//! task-space reference (the first m entries of the joint-sized one the controller evaluates),
//! and a redundant arm adds a dynamically consistent posture torque in the null space.

use super::{task_desired, Singularity, TaskInput, TaskLaw, TaskModel, TaskNeeds, TaskState, TaskVec};
use crate::law::{ControlLaw, LawFault, LawId, LawInput, LawOutput};
use crate::model::dynamic::{Joints, MAX_DOF};
use crate::model::VecN;

/// The null-space posture of a redundant arm: tau_0 = -K_n (q - q_n) - D_n q', projected by
/// N^T = I - J^T J#^T so it does not disturb the task (Khatib 1987).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    pub q: Joints,
    pub kp: Joints,
    pub kd: Joints,
}

impl Posture {
    /// tau_0 at (q, q').
    #[inline]
    pub fn torque(&self, q: &Joints, qd: &Joints) -> Joints {
        -self.kp.component_mul(&(q - self.q)) - self.kd.component_mul(qd)
    }
}

pub struct TaskSpace {
    pub model: Box<dyn TaskModel>,
    pub law: Box<dyn TaskLaw>,
    /// Only for a redundant task (m < n).
    pub posture: Option<Posture>,
    st: TaskState,
    fault: Option<Singularity>,
    /// The law's [`TaskLaw::needs`], read once.
    needs: TaskNeeds,
}

impl TaskSpace {
    pub fn new(model: Box<dyn TaskModel>, law: Box<dyn TaskLaw>, posture: Option<Posture>) -> Self {
        let needs = law.needs();
        Self {
            model,
            law,
            posture,
            st: TaskState::default(),
            fault: None,
            needs,
        }
    }

    /// The task state of the last tick (x, x', J, M_x, ...).
    pub fn state(&self) -> &TaskState {
        &self.st
    }
}

impl ControlLaw<MAX_DOF> for TaskSpace {
    fn id(&self) -> LawId {
        self.law.id()
    }

    fn compute(&mut self, input: &LawInput<MAX_DOF>, dt: f64) -> LawOutput<MAX_DOF> {
        let evaluated = if self.needs.dynamics {
            self.model.evaluate(&input.q, &input.qd, &mut self.st)
        } else {
            self.model.evaluate_kinematics(&input.q, &input.qd, &mut self.st)
        };
        if let Err(s) = evaluated {
            // No torque from a map that does not hold: the guard sees the fault and commands
            // the safe action instead.
            self.fault = Some(s);
            return LawOutput {
                tau: VecN::zeros(),
                s: VecN::zeros(),
            };
        }
        self.fault = None;
        let desired = task_desired(&input.desired);
        if self.st.orientation {
            let rd = super::serial::rotation_from_vector(&desired.q.fixed_rows::<3>(3).into_owned());
            let e = super::serial::rotation_vector(&(self.st.rot * rd.transpose()));
            let xo = desired.q.fixed_rows::<3>(3) + e;
            self.st.x.fixed_rows_mut::<3>(3).copy_from(&xo);
        }
        let x = TaskInput {
            t: input.t,
            q: &input.q,
            qd: &input.qd,
            st: &self.st,
            desired: &desired,
        };
        let out = self.law.compute(self.model.as_ref(), &x, dt);
        let mut tau = out.tau;
        if let Some(p) = &self.posture {
            let tau0 = p.torque(&input.q, &input.qd);
            tau += self.model.joint_torque(&self.st, &TaskVec::zeros(), &tau0);
        }
        let mut s = Joints::zeros();
        s.fixed_rows_mut::<{ super::MAX_TASK }>(0).copy_from(&out.r);
        LawOutput { tau, s }
    }

    fn estimates(&self) -> &[f64] {
        self.law.estimates()
    }
    fn estimate_names(&self) -> &[&'static str] {
        self.law.estimate_names()
    }
    fn saturated(&mut self, asked: &Joints, applied: &Joints, plant_saturated: bool) {
        self.law.saturated(asked, applied, plant_saturated)
    }
    fn task_state(&self) -> Option<&TaskState> {
        Some(&self.st)
    }
    fn fault(&self) -> Option<LawFault> {
        self.fault.map(|s| match s {
            Singularity::Type1 { measure, threshold } | Singularity::Type2 { measure, threshold } => LawFault {
                reason: s.describe(),
                measure,
                threshold,
            },
            Singularity::NoAssembly => LawFault {
                reason: s.describe(),
                measure: f64::NAN,
                threshold: f64::NAN,
            },
        })
    }
}

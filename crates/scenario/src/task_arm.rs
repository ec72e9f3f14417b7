//! The arm of a scenario in task space: a serial arm with its task frame, or a parallel
//! manipulator (whose task is its platform).

use crate::{ArmSpec, TaskSpec};
use arm_core::task::TaskModel;

/// The task model of `arm` at parameters `theta` for `task`.
pub fn build(arm: &ArmSpec, theta: &[f64], task: &TaskSpec) -> Result<Box<dyn TaskModel>, String> {
    // A parallel manipulator's thresholds are its arm's (arm.type1_threshold, type2_threshold).
    if let Some(m) = arm.parallel_task_model(theta) {
        return Ok(m);
    }
    let _ = task;
    Err(format!("arm {} has no task-space model yet", arm.name()))
}

//! The arm of a scenario in task space: a serial arm with its task frame, or a parallel
//! manipulator (whose task is its platform).

use crate::{ArmSpec, TaskSpec};
use arm_core::task::TaskModel;

/// The task model of `arm` at parameters `theta` for `task`.
pub fn build(arm: &ArmSpec, _theta: &[f64], _task: &TaskSpec) -> Result<Box<dyn TaskModel>, String> {
    Err(format!("arm {} has no task-space model yet", arm.name()))
}

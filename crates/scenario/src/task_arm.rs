//! The arm of a scenario in task space: a serial arm with its task frame, or a parallel
//! manipulator (whose task is its platform).

use crate::{ArmSpec, TaskSpec, TaskSpecKind};
use arm_core::task::TaskModel;

/// The task model of `arm` at parameters `theta` for `task`.
pub fn build(arm: &ArmSpec, theta: &[f64], task: &TaskSpec) -> Result<Box<dyn TaskModel>, String> {
    // A parallel manipulator's thresholds are its arm's (arm.type1_threshold, type2_threshold).
    if let Some(m) = arm.parallel_task_model(theta) {
        return Ok(m);
    }
    let kind = match task.kind {
        TaskSpecKind::Pose => arm_core::task::serial::TaskKind::Pose,
        TaskSpecKind::Position | TaskSpecKind::Natural => arm_core::task::serial::TaskKind::Position,
    };
    let model = arm.model(theta);
    crate::task_model::serial_task_model_with(
        arm,
        model,
        task.frame.as_deref(),
        task.point,
        kind,
        task.singularity_threshold,
    )
}

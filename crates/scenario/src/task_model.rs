//! The task model of a serial arm from its scenario description: which point (a URDF link, or
//! the planar arms' end point) and which coordinates (position or pose).

use crate::arm::{ArmSpec, UrdfSpec};
use arm_core::model::Arm;
use arm_core::task::serial::{Planar2Link, RbdPoint, SerialTask};
use arm_core::task::TaskModel;
use nalgebra::{Point3, Vector3};

pub use arm_core::task::serial::TaskKind;

/// The task model of `arm` (its joint-space model `model`: the controller's, at its theta).
///
/// - URDF arm: the task point is `point` (m) in the frame of link `frame` (default: the link of
///   the last actuated joint); a link merged into a body by fixed joints (a flange, a hand, a
///   tool centre point) is that body plus the link's fixed placement. `kind` position (m = 3)
///   or pose (m = 6, the orientation of that link's frame).
/// - Planar 2-link arms (Lewis, Slotine-Li): `point` is (p_x, p_y) in link 2's frame, zero for
///   the default: the Lewis arm's end point (a2, 0); for Slotine-Li, whose textbook data give no
///   second link length, the end effector's centre of mass (l_ce = 0.6 m at delta_e = 30 deg).
///   Only a position task (m = 2, x and y), no `frame`.
///
/// Errors name the problem, and for an unknown link list the valid ones.
pub fn serial_task_model(
    arm: &ArmSpec,
    model: Arm,
    frame: Option<&str>,
    point: [f64; 3],
    kind: TaskKind,
) -> Result<Box<dyn TaskModel>, String> {
    serial_task_model_with(arm, model, frame, point, kind, None)
}

/// [`serial_task_model`] with the type-1 singularity threshold (sigma_min / sigma_max of J)
/// given, instead of the model's default.
pub fn serial_task_model_with(
    arm: &ArmSpec,
    model: Arm,
    frame: Option<&str>,
    point: [f64; 3],
    kind: TaskKind,
    threshold: Option<f64>,
) -> Result<Box<dyn TaskModel>, String> {
    if let Some(bad) = point.iter().find(|v| !v.is_finite()) {
        return Err(format!("point {point:?}: {bad} is not finite"));
    }
    let planar = |model: Arm, a1: f64, default: [f64; 2]| -> Result<Box<dyn TaskModel>, String> {
        if let Some(f) = frame {
            return Err(format!(
                "arm {} is planar: its task point is on link 2, no frame (got {f:?})",
                arm.name()
            ));
        }
        if kind != TaskKind::Position {
            return Err(format!(
                "arm {} is planar: only a position task (x, y), not a pose",
                arm.name()
            ));
        }
        if point[2] != 0.0 {
            return Err(format!(
                "arm {} is planar: point[2] must be 0, got {}",
                arm.name(),
                point[2]
            ));
        }
        let p = if point == [0.0; 3] {
            default
        } else {
            [point[0], point[1]]
        };
        let task = SerialTask::new(model, Planar2Link { a1, point: p });
        Ok(match threshold {
            Some(th) => Box::new(task.with_singularity_threshold(th)),
            None => Box::new(task),
        })
    };
    match arm {
        ArmSpec::Lewis { a1, a2, .. } => planar(model, *a1, [*a2, 0.0]),
        ArmSpec::SlotineLi => {
            let d = 30f64.to_radians();
            planar(model, 1.0, [0.6 * d.cos(), 0.6 * d.sin()])
        }
        ArmSpec::Urdf(u) => {
            let task = urdf_task(u, model, frame, point, kind)?;
            Ok(match threshold {
                Some(th) => Box::new(task.with_singularity_threshold(th)),
                None => Box::new(task),
            })
        }
        ArmSpec::Parallel(_) => Err(format!(
            "arm {} is a parallel manipulator: its task model is its own (ArmSpec::parallel_task_model)",
            arm.name()
        )),
        ArmSpec::Link1 | ArmSpec::Experimental2Dof => Err(format!(
            "arm {} has no task model (task-space control needs a URDF arm or a planar 2-link arm)",
            arm.name()
        )),
    }
}

/// The URDF arm's task model, typed (see [`serial_task_model`]).
pub fn urdf_task(
    u: &UrdfSpec,
    model: Arm,
    frame: Option<&str>,
    point: [f64; 3],
    kind: TaskKind,
) -> Result<SerialTask<RbdPoint>, String> {
    let n = u.arm.model.dof();
    if kind.dim() > n {
        return Err(format!(
            "a {}-coordinate task on a {n}-joint arm: at most {n} coordinates",
            kind.dim()
        ));
    }
    let (body, placement) = match frame {
        None => (n - 1, nalgebra::Isometry3::identity()),
        Some(link) => {
            let Some(f) = u.arm.frame(link) else {
                let names: Vec<&str> = u.arm.frames.iter().map(|f| f.name.as_str()).collect();
                return Err(format!(
                    "no link {link:?} in {}; links: {}",
                    u.file.display(),
                    names.join(", ")
                ));
            };
            let Some(body) = f.body else {
                return Err(format!(
                    "link {link:?} is fixed to the base: it does not move with the joints"
                ));
            };
            (body, f.placement)
        }
    };
    let p = (placement * Point3::from(Vector3::from(point))).coords;
    let rot = placement.rotation.to_rotation_matrix().into_inner();
    Ok(SerialTask::new(
        model,
        RbdPoint::new(u.arm.model.clone(), body, p, rot, kind),
    ))
}

#[cfg(test)]
mod tests;

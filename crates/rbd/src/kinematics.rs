//! Forward kinematics and the geometric Jacobian.

use nalgebra::Vector3;

use crate::model::{JointKind, SerialModel};
use crate::workspace::{Jacobian, Workspace};

/// The pose of every body in the base frame, ^0M_i, left in the workspace
/// ([`Workspace::body_pose`]).
pub fn forward_kinematics(model: &SerialModel, ws: &mut Workspace, q: &[f64]) {
    ws.begin(model);
    ws.update_joints(model, q);
    ws.update_poses();
}

/// The geometric Jacobian of a point fixed on body `body` (coordinates `point` in that body's
/// frame), in the base frame, in Featherstone's `[angular; linear]` row order (Pinocchio's
/// LOCAL_WORLD_ALIGNED with the two halves swapped): `[ω; p'] = J q'`, with ω the body's angular
/// velocity and p' the point's velocity. Column j is (z_j, z_j × (p - o_j)) for a revolute joint
/// and (0, z_j) for a prismatic one, z_j its axis and o_j its origin in the base frame; columns
/// of joints after `body` are zero. Written in the first n columns of `jac`; also leaves the
/// forward kinematics in the workspace.
pub fn jacobian(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    body: usize,
    point: &Vector3<f64>,
    jac: &mut Jacobian,
) {
    let n = ws.begin(model);
    assert!(body < n, "body {body} of a {n}-joint chain");
    forward_kinematics(model, ws, q);
    let p = ws.o[body].act_point(point);
    for j in 0..n {
        let (ang, lin) = if j > body {
            (Vector3::zeros(), Vector3::zeros())
        } else {
            let o = &ws.o[j];
            match ws.kind[j] {
                JointKind::Revolute => {
                    let z = o.rot * ws.s[j].ang;
                    (z, z.cross(&(p - o.pos)))
                }
                JointKind::Prismatic => (Vector3::zeros(), o.rot * ws.s[j].lin),
            }
        };
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&ang);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&lin);
    }
}

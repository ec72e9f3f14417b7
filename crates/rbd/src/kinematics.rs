//! Forward kinematics, the geometric Jacobian of a body point, its time derivative J' and the
//! point's bias acceleration J' q'.

use nalgebra::Vector3;

use crate::model::{JointKind, SerialModel, MAX_DOF};
use crate::spatial::Motion;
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

/// The classical acceleration of a point fixed on body `body` at q'' = 0, in the base frame
/// and `[angular; linear]` order: `[ω'; p''] = J'(q, q') q'` (Pinocchio's idea of
/// `getFrameClassicalAcceleration` with zero joint accelerations). A forward pass over the body
/// velocities (Featherstone §4.4 / RNEA's first pass without gravity): v_i = ⁱX_{i-1} v_{i-1} +
/// S_i q'_i, a_i = ⁱX_{i-1} a_{i-1} + v_i × S_i q'_i; the spatial a of the body then gives the
/// point's classical acceleration a_O + ω' × p + ω × (v_O + ω × p). Joints after `body` do not
/// enter. Leaves the forward kinematics in the workspace.
pub fn point_bias_acceleration(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    body: usize,
    point: &Vector3<f64>,
) -> Motion {
    let n = ws.begin(model);
    assert!(body < n, "body {body} of a {n}-joint chain");
    assert_eq!(qd.len(), n, "q' has {} entries for {n} joints", qd.len());
    forward_kinematics(model, ws, q);
    let (mut v, mut a) = (Motion::ZERO, Motion::ZERO);
    for i in 0..=body {
        let vj = ws.s[i] * qd[i];
        v = ws.x[i].act_inv_motion(&v) + vj;
        a = ws.x[i].act_inv_motion(&a) + v.cross(&vj);
    }
    let vp = v.lin + v.ang.cross(point);
    let ap = a.lin + a.ang.cross(point) + v.ang.cross(&vp);
    let r = &ws.o[body].rot;
    Motion::new(r * a.ang, r * ap)
}

/// The geometric Jacobian of a point on `body` (as [`jacobian`]) and its time derivative J'
/// at (q, q'), both in the base frame, `[angular; linear]` rows. In the base frame, with z_j
/// joint j's axis, o_j its origin, ω_j body j's angular velocity and p the point:
///   revolute:  J_j = (z_j, z_j × (p - o_j)),  J'_j = (z'_j, z'_j × (p - o_j) + z_j × (p' - o'_j)),
///   prismatic: J_j = (0, z_j),                J'_j = (0, z'_j),
/// with z'_j = ω_{j-1} × z_j (the axis is fixed in body j-1) and the velocities from one
/// outward pass, o'_j = o'_{j-1} + ω_{j-1} × (o_j - o_{j-1}) (+ z_j q'_j for a prismatic joint).
/// Returns J' q', the point's classical acceleration at q'' = 0 ([`point_bias_acceleration`]).
#[allow(clippy::too_many_arguments)]
pub fn jacobian_derivative(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    body: usize,
    point: &Vector3<f64>,
    jac: &mut Jacobian,
    jac_dot: &mut Jacobian,
) -> Motion {
    let n = ws.begin(model);
    assert!(body < n, "body {body} of a {n}-joint chain");
    assert_eq!(qd.len(), n, "q' has {} entries for {n} joints", qd.len());
    forward_kinematics(model, ws, q);
    let p = ws.o[body].act_point(point);
    // Outward pass: axes, their rates, origin velocities; ω after body j.
    let mut z = [Vector3::zeros(); MAX_DOF];
    let mut zd = [Vector3::zeros(); MAX_DOF];
    let mut od = [Vector3::zeros(); MAX_DOF];
    let (mut w, mut o_prev, mut od_prev) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    for j in 0..=body {
        let o = &ws.o[j];
        let axis = match ws.kind[j] {
            JointKind::Revolute => ws.s[j].ang,
            JointKind::Prismatic => ws.s[j].lin,
        };
        z[j] = o.rot * axis;
        zd[j] = w.cross(&z[j]);
        od[j] = od_prev + w.cross(&(o.pos - o_prev));
        match ws.kind[j] {
            JointKind::Revolute => w += z[j] * qd[j],
            JointKind::Prismatic => od[j] += z[j] * qd[j],
        }
        (o_prev, od_prev) = (o.pos, od[j]);
    }
    // ω is now body `body`'s angular velocity: the point's velocity.
    let pd = od[body] + w.cross(&(p - ws.o[body].pos));
    let mut bias = Motion::ZERO;
    for j in 0..n {
        let (ang, lin, dang, dlin) = if j > body {
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
        } else {
            match ws.kind[j] {
                JointKind::Revolute => {
                    let r = p - ws.o[j].pos;
                    (z[j], z[j].cross(&r), zd[j], zd[j].cross(&r) + z[j].cross(&(pd - od[j])))
                }
                JointKind::Prismatic => (Vector3::zeros(), z[j], Vector3::zeros(), zd[j]),
            }
        };
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&ang);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&lin);
        jac_dot.fixed_view_mut::<3, 1>(0, j).copy_from(&dang);
        jac_dot.fixed_view_mut::<3, 1>(3, j).copy_from(&dlin);
        bias.ang += dang * qd[j];
        bias.lin += dlin * qd[j];
    }
    bias
}

//! Any URDF arm's task point through rbd: a point fixed on one body (a link merged into it by
//! fixed joints is that body plus the link's fixed placement), as a position (m = 3) or a pose
//! (m = 6: x = [p; 0], x' = [p'; omega], the orientation in `TaskState::rot`).

use super::{KinState, TaskKinematics};
use crate::model::dynamic::{Joints, MAX_DOF};
use crate::task::{TaskJac, TaskVec};
use nalgebra::{Matrix3, Vector3};
use rbd::{Jacobian, SerialModel, Workspace};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// The point's position in the base frame (m = 3).
    Position,
    /// Position and orientation of the body frame at the point (m = 6).
    Pose,
}

impl TaskKind {
    pub fn dim(self) -> usize {
        match self {
            TaskKind::Position => 3,
            TaskKind::Pose => 6,
        }
    }
}

/// A point on a body of an rbd model. The model is a kinematic copy: only the joints'
/// placements and axes are read, so it may differ from the controller's in inertia.
#[derive(Debug, Clone)]
pub struct RbdPoint {
    model: SerialModel,
    ws: Workspace,
    body: usize,
    /// In the body's frame.
    point: Vector3<f64>,
    /// Orientation of the task frame in the body's frame (a merged link's rotation).
    frame_rot: Matrix3<f64>,
    kind: TaskKind,
    jac: Jacobian,
    jac_dot: Jacobian,
}

impl RbdPoint {
    /// The point `point` (body coordinates) on body `body` (0-based, the body joint `body`
    /// moves), the task frame rotated by `frame_rot` from the body's frame.
    ///
    /// # Panics
    /// If `body` is not a body of the model (the scenario builder checks the link name first).
    pub fn new(model: SerialModel, body: usize, point: Vector3<f64>, frame_rot: Matrix3<f64>, kind: TaskKind) -> Self {
        assert!(body < model.dof(), "body {body} of a {}-joint arm", model.dof());
        let ws = Workspace::new(&model);
        Self {
            model,
            ws,
            body,
            point,
            frame_rot,
            kind,
            jac: Jacobian::zeros(),
            jac_dot: Jacobian::zeros(),
        }
    }

    pub fn body(&self) -> usize {
        self.body
    }
    pub fn point(&self) -> &Vector3<f64> {
        &self.point
    }

    /// rbd's [angular; linear] rows as the task's [linear; angular] (position: linear only).
    fn task_rows(&self, src: &Jacobian) -> TaskJac {
        let n = self.model.dof();
        let mut out = TaskJac::zeros();
        for c in 0..n {
            for r in 0..3 {
                out[(r, c)] = src[(3 + r, c)];
                if self.kind == TaskKind::Pose {
                    out[(3 + r, c)] = src[(r, c)];
                }
            }
        }
        out
    }

    fn pose(&self) -> (TaskVec, Matrix3<f64>) {
        let o = self.ws.body_pose(self.body);
        let p = o.act_point(&self.point);
        let mut x = TaskVec::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&p);
        let rot = match self.kind {
            TaskKind::Position => Matrix3::identity(),
            TaskKind::Pose => o.rot * self.frame_rot,
        };
        (x, rot)
    }
}

impl TaskKinematics for RbdPoint {
    fn task_dim(&self) -> usize {
        self.kind.dim()
    }
    fn coordinate_names(&self) -> &[&'static str] {
        match self.kind {
            TaskKind::Position => &["x", "y", "z"],
            TaskKind::Pose => &["x", "y", "z", "rx", "ry", "rz"],
        }
    }
    fn has_orientation(&self) -> bool {
        self.kind == TaskKind::Pose
    }
    fn evaluate(&mut self, q: &Joints, qd: &Joints, out: &mut KinState) {
        let n = self.model.dof();
        let bias = rbd::jacobian_derivative(
            &self.model,
            &mut self.ws,
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            self.body,
            &self.point,
            &mut self.jac,
            &mut self.jac_dot,
        );
        (out.x, out.rot) = self.pose();
        out.j = self.task_rows(&self.jac);
        out.jdot = self.task_rows(&self.jac_dot);
        out.jdot_qd = TaskVec::zeros();
        out.jdot_qd.fixed_rows_mut::<3>(0).copy_from(&bias.lin);
        if self.kind == TaskKind::Pose {
            out.jdot_qd.fixed_rows_mut::<3>(3).copy_from(&bias.ang);
        }
    }
    fn pose_jacobian(&mut self, q: &Joints) -> (TaskVec, Matrix3<f64>, TaskJac) {
        let n = self.model.dof();
        rbd::jacobian(
            &self.model,
            &mut self.ws,
            &q.as_slice()[..n],
            self.body,
            &self.point,
            &mut self.jac,
        );
        let (x, rot) = self.pose();
        (x, rot, self.task_rows(&self.jac))
    }
    fn joint_limits(&self) -> [(f64, f64); MAX_DOF] {
        let mut out = [(f64::NEG_INFINITY, f64::INFINITY); MAX_DOF];
        for (o, j) in out.iter_mut().zip(&self.model.joints) {
            *o = (j.limits.q_min, j.limits.q_max);
        }
        out
    }
}

//! The planar 2-link arms (Lewis, Slotine-Li): the task point in closed form.
//!
//! Joints about +z, q_1 from the base x axis, q_2 relative to link 1. A point at (p_x, p_y) in
//! link 2's frame (origin at joint 2, x along the link) is at
//!   x = a_1 c_1 + p_x c_12 - p_y s_12,   y = a_1 s_1 + p_x s_12 + p_y c_12,
//! the Lewis arm's end point being (p_x, p_y) = (a_2, 0).

use super::{KinState, TaskKinematics};
use crate::model::dynamic::Joints;
use crate::task::{TaskJac, TaskVec};
use nalgebra::Matrix3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planar2Link {
    /// Length of link 1 (joint 1 to joint 2).
    pub a1: f64,
    /// The task point in link 2's frame.
    pub point: [f64; 2],
}

impl Planar2Link {
    /// The end point of a two-link arm with link lengths a1, a2.
    pub fn end_point(a1: f64, a2: f64) -> Self {
        Self { a1, point: [a2, 0.0] }
    }

    /// x, J and the two "angular" helper terms, from q.
    fn map(&self, q: &Joints) -> (TaskVec, TaskJac) {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let [px, py] = self.point;
        // Point relative to joint 2, in the base frame: r = (px c12 - py s12, px s12 + py c12).
        let (rx, ry) = (px * c12 - py * s12, px * s12 + py * c12);
        let mut x = TaskVec::zeros();
        x[0] = self.a1 * c1 + rx;
        x[1] = self.a1 * s1 + ry;
        // d/dq_1 = z x (p - o_1), d/dq_2 = z x r, with z x (u, v) = (-v, u).
        let mut j = TaskJac::zeros();
        j[(0, 0)] = -self.a1 * s1 - ry;
        j[(1, 0)] = self.a1 * c1 + rx;
        j[(0, 1)] = -ry;
        j[(1, 1)] = rx;
        (x, j)
    }
}

impl TaskKinematics for Planar2Link {
    fn task_dim(&self) -> usize {
        2
    }
    fn coordinate_names(&self) -> &[&'static str] {
        &["x", "y"]
    }
    fn evaluate(&mut self, q: &Joints, qd: &Joints, out: &mut KinState) {
        let (x, j) = self.map(q);
        let (s1, c1) = q[0].sin_cos();
        let (w1, w12) = (qd[0], qd[0] + qd[1]);
        let (rx, ry) = (j[(1, 1)], -j[(0, 1)]);
        // r rotates with link 2 (r' = w12 z x r = w12 (-ry, rx)), link 1's vector with w1.
        let mut jd = TaskJac::zeros();
        jd[(0, 0)] = -self.a1 * c1 * w1 - rx * w12;
        jd[(1, 0)] = -self.a1 * s1 * w1 - ry * w12;
        jd[(0, 1)] = -rx * w12;
        jd[(1, 1)] = -ry * w12;
        out.x = x;
        out.rot = Matrix3::identity();
        out.j = j;
        out.jdot = jd;
        out.jdot_qd = jd * qd;
    }
    fn pose_jacobian(&mut self, q: &Joints) -> (TaskVec, Matrix3<f64>, TaskJac) {
        let (x, j) = self.map(q);
        (x, Matrix3::identity(), j)
    }
}

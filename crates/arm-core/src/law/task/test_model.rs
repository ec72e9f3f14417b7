//! The task-law tests' model and loop: the Lewis 2-link arm seen from its end point
//! x = (a1 c1 + a2 c12, a1 s1 + a2 s12), in closed form:
//!   M_x = J^-T M J^-1,  C_x = J^-T (C - M J^-1 J') J^-1,  g_x = J^-T g,
//!   Y_x(xi, zeta) = J^-T Y(q, q', J^-1 xi, J^-1 (zeta - J' J^-1 xi)).
//! (M_x' - 2 C_x = J^-T (M' - 2 C) J^-1 + X - X^T with X = J^-T M J^-1 J' J^-1: skew.)
//! Independent of the production serial task model on purpose.

use crate::law::{ControlLaw, LawInput};
use crate::model::dynamic::{Joints, Params, MAX_DOF, MAX_PARAMS};
use crate::model::{ArmModel, LewisArm, MatN, VecN};
use crate::sim::Plant;
use crate::task::{
    JointRegressor, Singularity, TaskLaw, TaskModel, TaskRegressor, TaskSpace, TaskState, TaskVec, MAX_TASK,
};
use crate::trajectory::Trajectory;

type V2 = VecN<2>;
type M2 = MatN<2>;

#[derive(Debug, Clone)]
pub struct LewisTask {
    pub arm: LewisArm,
    /// Smallest |det J| = a1 a2 |sin q2| accepted.
    pub threshold: f64,
    /// false: `task_regressor` answers None, as a redundant serial task's does.
    pub linear_m_x: bool,
}

fn head(v: &Joints) -> V2 {
    V2::new(v[0], v[1])
}

fn joints(v: &V2) -> Joints {
    let mut out = Joints::zeros();
    out[0] = v[0];
    out[1] = v[1];
    out
}

impl LewisTask {
    pub fn new(arm: LewisArm) -> Self {
        Self {
            arm,
            threshold: 1e-3,
            linear_m_x: true,
        }
    }

    fn fk2(&self, q: &V2) -> V2 {
        let (a1, a2) = (self.arm.a1, self.arm.a2);
        V2::new(
            a1 * q[0].cos() + a2 * (q[0] + q[1]).cos(),
            a1 * q[0].sin() + a2 * (q[0] + q[1]).sin(),
        )
    }

    fn jac(&self, q: &V2) -> M2 {
        let (a1, a2) = (self.arm.a1, self.arm.a2);
        let (s1, c1, s12, c12) = (q[0].sin(), q[0].cos(), (q[0] + q[1]).sin(), (q[0] + q[1]).cos());
        M2::new(-a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12)
    }

    fn jac_dot(&self, q: &V2, qd: &V2) -> M2 {
        let (a1, a2) = (self.arm.a1, self.arm.a2);
        let (s1, c1, s12, c12) = (q[0].sin(), q[0].cos(), (q[0] + q[1]).sin(), (q[0] + q[1]).cos());
        let w = qd[0] + qd[1];
        M2::new(
            -a1 * c1 * qd[0] - a2 * c12 * w,
            -a2 * c12 * w,
            -a1 * s1 * qd[0] - a2 * s12 * w,
            -a2 * s12 * w,
        )
    }

    fn check(&self, q: &V2) -> Result<M2, Singularity> {
        let det = self.arm.a1 * self.arm.a2 * q[1].sin();
        if det.abs() < self.threshold {
            return Err(Singularity::Type1 {
                measure: det.abs(),
                threshold: self.threshold,
            });
        }
        Ok(self.jac(q).try_inverse().expect("det J checked"))
    }

    fn pad_regressor<const R: usize>(y: &nalgebra::SMatrix<f64, 2, 2>) -> nalgebra::SMatrix<f64, R, MAX_PARAMS> {
        let mut out = nalgebra::SMatrix::<f64, R, MAX_PARAMS>::zeros();
        out.fixed_view_mut::<2, 2>(0, 0).copy_from(y);
        out
    }
}

impl TaskModel for LewisTask {
    fn kind(&self) -> &'static str {
        "lewis_end_point"
    }
    fn dof(&self) -> usize {
        2
    }
    fn task_dim(&self) -> usize {
        2
    }
    fn coordinate_names(&self) -> &[&'static str] {
        &["x", "y"]
    }
    fn n_params(&self) -> usize {
        2
    }
    fn param_names(&self) -> &[&'static str] {
        &["m1", "m2"]
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        let mut out = [false; MAX_PARAMS];
        out[0] = true;
        out[1] = true;
        out
    }
    fn theta(&self) -> Params {
        crate::model::pad_params(&[self.arm.m1, self.arm.m2])
    }
    fn set_theta(&mut self, theta: &Params) {
        (self.arm.m1, self.arm.m2) = (theta[0], theta[1]);
    }

    fn evaluate(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        let (q2, qd2) = (head(q), head(qd));
        let ji = self.check(&q2)?;
        let (j, jd) = (self.jac(&q2), self.jac_dot(&q2, &qd2));
        let m = self.arm.mass_matrix(&q2);
        let jit = ji.transpose();
        *st = TaskState::default();
        st.x.fixed_rows_mut::<2>(0).copy_from(&self.fk2(&q2));
        st.xd.fixed_rows_mut::<2>(0).copy_from(&(j * qd2));
        st.j.fixed_view_mut::<2, 2>(0, 0).copy_from(&j);
        st.jdot_qd.fixed_rows_mut::<2>(0).copy_from(&(jd * qd2));
        st.m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(jit * m * ji));
        st.c.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&(jit * (self.arm.coriolis(&q2, &qd2) - m * ji * jd) * ji));
        st.g.fixed_rows_mut::<2>(0).copy_from(&(jit * self.arm.gravity(&q2)));
        st.m_q.fixed_view_mut::<2, 2>(0, 0).copy_from(&m);
        Ok(())
    }

    fn task_regressor(
        &self,
        _st: &TaskState,
        q: &Joints,
        qd: &Joints,
        xi: &TaskVec,
        zeta: &TaskVec,
    ) -> Option<TaskRegressor> {
        if !self.linear_m_x {
            return None;
        }
        let (q2, qd2) = (head(q), head(qd));
        let ji = self.check(&q2).ok()?;
        let xi_q = ji * V2::new(xi[0], xi[1]);
        let zeta_q = ji * (V2::new(zeta[0], zeta[1]) - self.jac_dot(&q2, &qd2) * xi_q);
        let y = ji.transpose() * self.arm.regressor(&q2, &qd2, &xi_q, &zeta_q);
        Some(Self::pad_regressor::<MAX_TASK>(&y))
    }

    fn reference_regressor(
        &self,
        _st: &TaskState,
        q: &Joints,
        qd: &Joints,
        v: &TaskVec,
        a: &TaskVec,
        _null_v: &Joints,
    ) -> (JointRegressor, Joints) {
        let (q2, qd2) = (head(q), head(qd));
        let ji = self.check(&q2).expect("evaluated away from the singularity");
        let qr_d = ji * V2::new(v[0], v[1]);
        let qr_dd = ji * (V2::new(a[0], a[1]) - self.jac_dot(&q2, &qd2) * qr_d);
        let y = self.arm.regressor(&q2, &qd2, &qr_d, &qr_dd);
        (Self::pad_regressor::<MAX_DOF>(&y), joints(&qr_d))
    }

    fn joint_torque(&self, st: &TaskState, u: &TaskVec, _tau0: &Joints) -> Joints {
        st.j.transpose() * u
    }

    fn forward_kinematics(&mut self, q: &Joints) -> Result<TaskVec, Singularity> {
        let x = self.fk2(&head(q));
        Ok(crate::task::task_vec(&[x[0], x[1]]))
    }

    fn inverse_kinematics(&mut self, x: &TaskVec, seed: &Joints) -> Result<Joints, String> {
        let (a1, a2) = (self.arm.a1, self.arm.a2);
        let c2 = (x[0] * x[0] + x[1] * x[1] - a1 * a1 - a2 * a2) / (2.0 * a1 * a2);
        if !(-1.0..=1.0).contains(&c2) {
            return Err(format!("({}, {}) out of reach", x[0], x[1]));
        }
        let q2 = c2.acos().copysign(if seed[1] < 0.0 { -1.0 } else { 1.0 });
        let q1 = x[1].atan2(x[0]) - (a2 * q2.sin()).atan2(a1 + a2 * q2.cos());
        Ok(joints(&V2::new(q1, q2)))
    }
}

/// The Lewis lecture arm; `gravity = false` sets g = 0.
pub fn lewis(gravity: bool) -> LewisArm {
    let mut arm = LewisArm::lecture();
    if !gravity {
        arm.gravity = 0.0;
    }
    arm
}

/// A circle of radius `r` about `c` at `w` rad/s in the task's first two coordinates:
/// x_d = c + r (cos w t, sin w t).
pub fn circle(c: [f64; 2], r: f64, w: f64) -> Trajectory<MAX_DOF> {
    let mut amplitude = Joints::zeros();
    let mut omega = Joints::zeros();
    let mut phase = Joints::zeros();
    let mut offset = Joints::zeros();
    amplitude.fixed_rows_mut::<2>(0).fill(r);
    omega.fixed_rows_mut::<2>(0).fill(w);
    phase[0] = std::f64::consts::FRAC_PI_2;
    offset[0] = c[0];
    offset[1] = c[1];
    Trajectory::Sinusoid {
        amplitude,
        omega,
        phase,
        offset,
    }
}

/// The standard test circle: inside the workspace, |det J| >= 0.86 all along.
pub fn test_circle() -> Trajectory<MAX_DOF> {
    circle([1.0, 0.8], 0.3, 2.0)
}

/// A set point in task space.
pub fn hold(x: [f64; 2]) -> Trajectory<MAX_DOF> {
    let mut q = Joints::zeros();
    q[0] = x[0];
    q[1] = x[1];
    Trajectory::Hold { q }
}

/// Elbow-up joints putting the end point at `x`.
pub fn ik(x: [f64; 2]) -> V2 {
    let q = LewisTask::new(lewis(true))
        .inverse_kinematics(&crate::task::task_vec(&x), &joints(&V2::new(0.0, 1.0)))
        .unwrap();
    head(&q)
}

/// One tick of a closed-loop run, as the callback sees it.
pub struct Tick<'a> {
    pub t: f64,
    /// True task error x~ = x - x_d (first two coordinates used).
    pub x_err: V2,
    /// The law's composite error r.
    pub r: V2,
    pub qd: V2,
    pub tau: V2,
    /// The task state the law saw.
    pub st: &'a TaskState,
    pub law: &'a TaskSpace,
}

/// Run `law` (on `model`, the law's possibly wrong view of the arm) against the true `plant_arm`
/// from joints `q0` at rest, at 1 kHz with zero-order hold and 4 RK4 substeps, for `duration` s.
pub fn run(
    law: Box<dyn TaskLaw>,
    model: LewisTask,
    plant_arm: LewisArm,
    q0: V2,
    traj: &Trajectory<MAX_DOF>,
    duration: f64,
    on_tick: impl FnMut(&Tick),
) {
    run_from(law, model, plant_arm, (q0, V2::zeros()), traj, duration, on_tick)
}

/// [`run`] from joints and joint velocities `start` = (q0, q'0).
pub fn run_from(
    law: Box<dyn TaskLaw>,
    model: LewisTask,
    plant_arm: LewisArm,
    start: (V2, V2),
    traj: &Trajectory<MAX_DOF>,
    duration: f64,
    mut on_tick: impl FnMut(&Tick),
) {
    let mut plant = Plant::new(plant_arm, start.0, start.1, V2::repeat(f64::INFINITY), 4);
    let mut ctrl = TaskSpace::new(Box::new(model), law, None);
    let dt = 1e-3;
    let ticks = (duration / dt).round() as u64;
    for n in 0..=ticks {
        let t = n as f64 * dt;
        let input = LawInput {
            t,
            q: joints(&plant.q),
            qd: joints(&plant.qd),
            desired: traj.eval(t),
        };
        let out = ctrl.compute(&input, if n == 0 { 0.0 } else { dt });
        assert!(ctrl.fault().is_none(), "t = {t}: {:?}", ctrl.fault());
        let st = *ctrl.state();
        let tau = head(&out.tau);
        on_tick(&Tick {
            t,
            x_err: V2::new(st.x[0] - input.desired.q[0], st.x[1] - input.desired.q[1]),
            r: head(&out.s),
            qd: plant.qd,
            tau,
            st: &st,
            law: &ctrl,
        });
        let applied = plant.step(&tau, dt).expect("plant step");
        ctrl.saturated(&out.tau, &joints(&applied.applied), applied.saturated);
    }
}

/// Max |x~_i| over t >= `from`.
pub fn tail_error(
    law: Box<dyn TaskLaw>,
    model: LewisTask,
    plant_arm: LewisArm,
    q0: V2,
    traj: &Trajectory<MAX_DOF>,
    duration: f64,
    from: f64,
) -> f64 {
    let mut worst = 0.0f64;
    run(law, model, plant_arm, q0, traj, duration, |k| {
        if k.t >= from {
            worst = worst.max(k.x_err.amax());
        }
    });
    worst
}

/// The joints and joint velocities on `traj` at t = 0 (x = x_d(0), x' = x'_d(0)).
pub fn on_trajectory(traj: &Trajectory<MAX_DOF>) -> (V2, V2) {
    let d = traj.eval(0.0);
    let q = ik([d.q[0], d.q[1]]);
    let ji = LewisTask::new(lewis(true)).check(&q).unwrap();
    (q, ji * V2::new(d.qd[0], d.qd[1]))
}

/// A start off the test circle: 0.1 m inside it, at rest.
pub fn off_circle_start() -> V2 {
    ik([1.2, 0.7])
}

#[test]
fn the_test_model_is_consistent() {
    // J by finite differences of the FK, J'q' by differences of J, M_x from M, Y_x from C_x.
    let mut m = LewisTask::new(lewis(true));
    let q = V2::new(0.3, 1.1);
    let qd = V2::new(0.7, -0.4);
    let mut st = TaskState::default();
    m.evaluate(&joints(&q), &joints(&qd), &mut st).unwrap();
    let h = 1e-6;
    let x_plus = m.fk2(&(q + qd * h));
    let x_minus = m.fk2(&(q - qd * h));
    let xd_fd = (x_plus - x_minus) / (2.0 * h);
    assert!((xd_fd - V2::new(st.xd[0], st.xd[1])).norm() < 1e-8);
    let jdq_fd = (m.jac(&(q + qd * h)) - m.jac(&(q - qd * h))) / (2.0 * h) * qd;
    assert!((jdq_fd - V2::new(st.jdot_qd[0], st.jdot_qd[1])).norm() < 1e-7);
    // Y_x theta = M_x zeta + C_x xi + g_x.
    let (xi, zeta) = (crate::task::task_vec(&[0.3, -0.2]), crate::task::task_vec(&[1.5, 0.4]));
    let y = m.task_regressor(&st, &joints(&q), &joints(&qd), &xi, &zeta).unwrap();
    let lhs = y * m.theta();
    let rhs = st.m * zeta + st.c * xi + st.g;
    assert!((lhs - rhs).norm() < 1e-10, "{lhs:?} vs {rhs:?}");
    // x'^T (M_x' - 2 C_x) x' = 0 (skew), M_x' by differences along q'.
    let mut st2 = TaskState::default();
    let mut st1 = TaskState::default();
    m.evaluate(&joints(&(q + qd * h)), &joints(&qd), &mut st2).unwrap();
    m.evaluate(&joints(&(q - qd * h)), &joints(&qd), &mut st1).unwrap();
    let mx_dot = (st2.m - st1.m) / (2.0 * h);
    let z = crate::task::task_vec(&[0.9, -1.3]);
    assert!((z.transpose() * (mx_dot - st.c * 2.0) * z)[0].abs() < 1e-6);
    // Reference lift: J q'_r = v and Y(q,q',q'_r,q''_r) theta = J^T (M_x a + C_x v + g_x).
    let (yq, qr) = m.reference_regressor(&st, &joints(&q), &joints(&qd), &xi, &zeta, &Joints::zeros());
    assert!((st.j * qr - xi).norm() < 1e-12);
    assert!((yq * m.theta() - st.j.transpose() * rhs).norm() < 1e-10);
    // IK inverts FK.
    let back = m.inverse_kinematics(&st.x, &joints(&q)).unwrap();
    assert!((head(&back) - q).norm() < 1e-12);
    // The singularity is reported with its measure.
    assert!(matches!(
        m.evaluate(&joints(&V2::new(0.2, 1e-5)), &Joints::zeros(), &mut st),
        Err(Singularity::Type1 { .. })
    ));
}

//! A pose-task test model: a free rigid body carried by a PPP-RRR "arm" (three prismatic joints
//! along x, y, z, then yaw-pitch-roll revolutes with massless links), the task the body's pose:
//!   p = (q1, q2, q3),  R = Rz(q4) Ry(q5) Rx(q6),  x' = [p'; omega] = J q',  J = diag(I, E(q)),
//!   omega = E q'_{4..6},  E = [z, Rz y, Rz Ry x]   (singular at cos q5 = 0, gimbal lock).
//! Dynamics in task space (COM at the task point, I_w = R diag(I_x, I_y, I_z) R^T):
//!   M_x = diag(m I, I_w),  C_x = diag(0, 1/2 ([w]x I_w - I_w [w]x - [I_w w]x)),  g_x = (0, 0, m g, 0, 0, 0),
//! with C_x w = w x I_w w and I_w' - 2 C_rot = [I_w w]x skew; the joint C = J^T (C_x J + M_x J').
//! The plant is independent of this: Newton-Euler in the world frame on (p, v, quaternion, w).

use crate::model::dynamic::{Joints, Params, MAX_PARAMS};
use crate::task::{JointRegressor, Singularity, TaskModel, TaskRegressor, TaskState, TaskVec};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

pub const G0: f64 = 9.81;

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

#[derive(Debug, Clone)]
pub struct GimbalBody {
    /// [m, I_x, I_y, I_z].
    pub theta: [f64; 4],
    /// Smallest |cos q5| accepted.
    pub threshold: f64,
}

pub fn rot(q: &Joints) -> Matrix3<f64> {
    let r = UnitQuaternion::from_euler_angles(q[5], q[4], q[3]); // roll, pitch, yaw: Rz Ry Rx
    *r.to_rotation_matrix().matrix()
}

/// E(q) with omega = E (q4', q5', q6').
fn e_mat(q: &Joints) -> Matrix3<f64> {
    let (s4, c4, s5, c5) = (q[3].sin(), q[3].cos(), q[4].sin(), q[4].cos());
    Matrix3::new(0.0, -s4, c4 * c5, 0.0, c4, s4 * c5, 1.0, 0.0, -s5)
}

/// E'(q, q').
fn e_dot(q: &Joints, qd: &Joints) -> Matrix3<f64> {
    let (s4, c4, s5, c5) = (q[3].sin(), q[3].cos(), q[4].sin(), q[4].cos());
    let (d4, d5) = (qd[3], qd[4]);
    Matrix3::new(
        0.0,
        -c4 * d4,
        -s4 * c5 * d4 - c4 * s5 * d5,
        0.0,
        -s4 * d4,
        c4 * c5 * d4 - s4 * s5 * d5,
        0.0,
        0.0,
        -c5 * d5,
    )
}

fn ang(v: &Joints) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

impl GimbalBody {
    pub fn new(theta: [f64; 4]) -> Self {
        Self { theta, threshold: 0.05 }
    }

    fn inertia_world(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        r * Matrix3::from_diagonal(&Vector3::new(self.theta[1], self.theta[2], self.theta[3])) * r.transpose()
    }

    fn e_inv(&self, q: &Joints) -> Result<Matrix3<f64>, Singularity> {
        let c5 = q[4].cos().abs();
        if c5 < self.threshold {
            return Err(Singularity::Type1 {
                measure: c5,
                threshold: self.threshold,
            });
        }
        Ok(e_mat(q).try_inverse().expect("cos q5 checked"))
    }

    /// Y_x(xi, zeta): Y_x theta = M_x zeta + C_x(w) xi + g_x.
    fn regressor_x(r: &Matrix3<f64>, w: &Vector3<f64>, xi: &TaskVec, zeta: &TaskVec) -> TaskRegressor {
        let mut y = TaskRegressor::zeros();
        for i in 0..3 {
            y[(i, 0)] = zeta[i];
        }
        y[(2, 0)] += G0;
        let (xw, zw) = (
            Vector3::new(xi[3], xi[4], xi[5]),
            Vector3::new(zeta[3], zeta[4], zeta[5]),
        );
        for k in 0..3 {
            let rk = r.column(k).into_owned();
            let ik = rk * rk.transpose();
            let col = ik * zw + (skew(w) * ik - ik * skew(w) - skew(&(ik * w))) * xw * 0.5;
            for i in 0..3 {
                y[(3 + i, 1 + k)] = col[i];
            }
        }
        y
    }

    fn jac(q: &Joints) -> crate::task::TaskJac {
        let mut j = crate::task::TaskJac::zeros();
        for i in 0..3 {
            j[(i, i)] = 1.0;
        }
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&e_mat(q));
        j
    }
}

impl TaskModel for GimbalBody {
    fn kind(&self) -> &'static str {
        "gimbal_body"
    }
    fn dof(&self) -> usize {
        6
    }
    fn task_dim(&self) -> usize {
        6
    }
    fn coordinate_names(&self) -> &[&'static str] {
        &["x", "y", "z", "rx", "ry", "rz"]
    }
    fn n_params(&self) -> usize {
        4
    }
    fn param_names(&self) -> &[&'static str] {
        &["m", "Ix", "Iy", "Iz"]
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        let mut out = [false; MAX_PARAMS];
        out[..4].fill(true);
        out
    }
    fn theta(&self) -> Params {
        crate::model::pad_params(&self.theta)
    }
    fn set_theta(&mut self, theta: &Params) {
        self.theta.copy_from_slice(&theta.as_slice()[..4]);
    }

    fn evaluate(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        self.e_inv(q)?;
        let r = rot(q);
        let e = e_mat(q);
        let w = e * ang(qd);
        let iw = self.inertia_world(&r);
        *st = TaskState::default();
        st.x.fixed_rows_mut::<3>(0).copy_from(&q.fixed_rows::<3>(0));
        st.xd.fixed_rows_mut::<3>(0).copy_from(&qd.fixed_rows::<3>(0));
        st.xd.fixed_rows_mut::<3>(3).copy_from(&w);
        st.rot = r;
        st.j = Self::jac(q);
        st.jdot_qd.fixed_rows_mut::<3>(3).copy_from(&(e_dot(q, qd) * ang(qd)));
        st.m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.theta[0]));
        st.m.fixed_view_mut::<3, 3>(3, 3).copy_from(&iw);
        st.c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&((skew(&w) * iw - iw * skew(&w) - skew(&(iw * w))) * 0.5));
        st.g[2] = self.theta[0] * G0;
        let j6 = st.j.fixed_view::<6, 6>(0, 0).into_owned();
        let m6 = st.m.fixed_view::<6, 6>(0, 0).into_owned();
        st.m_q
            .fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&(j6.transpose() * m6 * j6));
        Ok(())
    }

    fn task_regressor(
        &self,
        st: &TaskState,
        _q: &Joints,
        _qd: &Joints,
        xi: &TaskVec,
        zeta: &TaskVec,
    ) -> Option<TaskRegressor> {
        let w = Vector3::new(st.xd[3], st.xd[4], st.xd[5]);
        Some(Self::regressor_x(&st.rot, &w, xi, zeta))
    }

    fn reference_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        _qd: &Joints,
        v: &TaskVec,
        a: &TaskVec,
        _null_v: &Joints,
    ) -> (JointRegressor, Joints) {
        // Non-redundant: J q'_r = v, J q''_r + J' q'_r = a, Y = J^T Y_x(v, a).
        let ei = self.e_inv(q).expect("evaluated away from the singularity");
        let mut qr = Joints::zeros();
        qr.fixed_rows_mut::<3>(0).copy_from(&v.fixed_rows::<3>(0));
        qr.fixed_rows_mut::<3>(3)
            .copy_from(&(ei * Vector3::new(v[3], v[4], v[5])));
        let y: JointRegressor = st.j.transpose() * self.task_regressor(st, q, q, v, a).expect("always linear");
        (y, qr)
    }

    fn joint_torque(&self, st: &TaskState, u: &TaskVec, _tau0: &Joints) -> Joints {
        st.j.transpose() * u
    }

    fn forward_kinematics(&mut self, q: &Joints) -> Result<TaskVec, Singularity> {
        self.e_inv(q)?;
        Ok(crate::task::task_vec(&[q[0], q[1], q[2]]))
    }

    fn inverse_kinematics(&mut self, x: &TaskVec, seed: &Joints) -> Result<Joints, String> {
        // The position only; the orientation joints are kept from the seed.
        let mut q = *seed;
        q.fixed_rows_mut::<3>(0).copy_from(&x.fixed_rows::<3>(0));
        Ok(q)
    }
}

/// The true body, integrated in the world frame (RK4, the wrench held over the step).
#[derive(Debug, Clone)]
pub struct BodyPlant {
    pub theta: [f64; 4],
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub orient: UnitQuaternion<f64>,
    pub w: Vector3<f64>,
}

impl BodyPlant {
    /// (p'', w'') under the world wrench (f, n), gravity included.
    fn accel(
        &self,
        orient: &UnitQuaternion<f64>,
        w: &Vector3<f64>,
        f: &Vector3<f64>,
        n: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let r = *orient.to_rotation_matrix().matrix();
        let iw = r * Matrix3::from_diagonal(&Vector3::new(self.theta[1], self.theta[2], self.theta[3])) * r.transpose();
        let pdd = f / self.theta[0] - Vector3::new(0.0, 0.0, G0);
        let wd = iw.try_inverse().unwrap() * (n - w.cross(&(iw * w)));
        (pdd, wd)
    }

    fn qdot(orient: &UnitQuaternion<f64>, w: &Vector3<f64>) -> Quaternion<f64> {
        Quaternion::from_parts(0.0, *w) * orient.into_inner() * 0.5
    }

    /// One step of `dt` under joint torques `tau` plus the external world wrench (f_ext, n_ext).
    pub fn step(&mut self, tau: &Joints, ext: (&Vector3<f64>, &Vector3<f64>), dt: f64) {
        // tau = J^T wrench: f = tau_{1..3}, n = E^-T tau_{4..6}.
        let q = self.joints();
        let n_tau = e_mat(&q).transpose().try_inverse().unwrap() * ang(tau);
        let f = Vector3::new(tau[0], tau[1], tau[2]) + ext.0;
        let n = n_tau + ext.1;
        type S = (Vector3<f64>, Vector3<f64>, Quaternion<f64>, Vector3<f64>);
        let deriv = |s: &S| -> S {
            let o = UnitQuaternion::new_normalize(s.2);
            let (pdd, wd) = self.accel(&o, &s.3, &f, &n);
            (s.1, pdd, Self::qdot(&o, &s.3), wd)
        };
        let s0: S = (self.p, self.v, self.orient.into_inner(), self.w);
        let add = |s: &S, k: &S, h: f64| -> S { (s.0 + k.0 * h, s.1 + k.1 * h, s.2 + k.2 * h, s.3 + k.3 * h) };
        let k1 = deriv(&s0);
        let k2 = deriv(&add(&s0, &k1, dt / 2.0));
        let k3 = deriv(&add(&s0, &k2, dt / 2.0));
        let k4 = deriv(&add(&s0, &k3, dt));
        let s = (
            s0.0 + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (dt / 6.0),
            s0.1 + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0),
            s0.2 + (k1.2 + k2.2 * 2.0 + k3.2 * 2.0 + k4.2) * (dt / 6.0),
            s0.3 + (k1.3 + k2.3 * 2.0 + k3.3 * 2.0 + k4.3) * (dt / 6.0),
        );
        (self.p, self.v, self.orient, self.w) = (s.0, s.1, UnitQuaternion::new_normalize(s.2), s.3);
    }

    /// Joints q = (p, yaw, pitch, roll) of R = Rz Ry Rx.
    pub fn joints(&self) -> Joints {
        let (roll, pitch, yaw) = self.orient.euler_angles();
        crate::model::pad(&[self.p[0], self.p[1], self.p[2], yaw, pitch, roll])
    }

    /// Joint velocities (p', E^-1 w).
    pub fn joint_velocities(&self) -> Joints {
        let q = self.joints();
        let a = e_mat(&q).try_inverse().unwrap() * self.w;
        crate::model::pad(&[self.v[0], self.v[1], self.v[2], a[0], a[1], a[2]])
    }
}

#[test]
fn the_body_model_agrees_with_newton_euler() {
    // M q'' + C q' + g = tau (from the model's reference lift at q'_r = q', q''_r = q'') against
    // the plant's world-frame accelerations mapped to joints: q'' = J^-1 (x'' - J' q').
    let theta = [2.0, 0.02, 0.03, 0.04];
    let mut model = GimbalBody::new(theta);
    let plant = BodyPlant {
        theta,
        p: Vector3::new(0.1, -0.2, 0.3),
        v: Vector3::new(0.3, 0.1, -0.2),
        orient: UnitQuaternion::from_euler_angles(0.2, -0.3, 0.5),
        w: Vector3::new(0.7, -1.1, 0.4),
    };
    let (q, qd) = (plant.joints(), plant.joint_velocities());
    assert!((rot(&q) - *plant.orient.to_rotation_matrix().matrix()).norm() < 1e-12);
    let mut st = TaskState::default();
    model.evaluate(&q, &qd, &mut st).unwrap();
    assert!((Vector3::new(st.xd[3], st.xd[4], st.xd[5]) - plant.w).norm() < 1e-12);
    let (f, n) = (Vector3::new(1.0, -2.0, 25.0), Vector3::new(0.05, -0.02, 0.03));
    let (pdd, wd) = plant.accel(&plant.orient, &plant.w, &f, &n);
    let xdd = crate::task::task_vec(&[pdd[0], pdd[1], pdd[2], wd[0], wd[1], wd[2]]);
    let j6 = st.j.fixed_view::<6, 6>(0, 0).into_owned();
    let qdd6 = j6.try_inverse().unwrap() * (xdd - st.jdot_qd);
    let qdd = crate::model::pad(qdd6.as_slice());
    // Y(q, q', q', q'') theta with the lift v = J q' = x', a = J q'' + J' q' = x''.
    let (y, qr) = model.reference_regressor(&st, &q, &qd, &st.xd, &xdd, &qd);
    assert!((qr - qd).norm() < 1e-12);
    let tau = y * model.theta();
    let wrench = crate::task::task_vec(&[f[0], f[1], f[2], n[0], n[1], n[2]]);
    assert!((tau - st.j.transpose() * wrench).norm() < 1e-10, "{tau} vs J^T w");
    // M = J^T M_x J is the model's m_q, and M q'' + h = tau with h from the lift at q''_r = 0.
    let (y0, _) = model.reference_regressor(&st, &q, &qd, &st.xd, &st.jdot_qd, &qd);
    let h = y0 * model.theta();
    assert!((st.m_q * qdd + h - tau).norm() < 1e-10);
    // Skew: x'^T (M_x' - 2 C_x) x' = 0, M_x' by differences along q'.
    let hh = 1e-6;
    let (mut s1, mut s2) = (TaskState::default(), TaskState::default());
    model.evaluate(&(q + qd * hh), &qd, &mut s2).unwrap();
    model.evaluate(&(q - qd * hh), &qd, &mut s1).unwrap();
    let md = (s2.m - s1.m) / (2.0 * hh);
    let z = crate::task::task_vec(&[0.3, -0.1, 0.2, 0.9, -0.4, 0.6]);
    assert!((z.transpose() * (md - st.c * 2.0) * z)[0].abs() < 1e-6);
}

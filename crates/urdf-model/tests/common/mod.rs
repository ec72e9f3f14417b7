//! Test oracles that need no dynamics algorithm: forward kinematics by composing the model's
//! placements, and M(q), g(q) from the textbook sums over bodies (Spong, Hutchinson and
//! Vidyasagar, Robot Modeling and Control, sec. 7.2):
//!   M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_ci R_i^T Jw_i,   g(q) = dU/dq = -sum_i m_i Jv_i^T g0,
//! with Jv_i the Jacobian of body i's centre of mass and Jw_i of its angular velocity.
#![allow(dead_code)]

use std::path::PathBuf;

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use rbd::{JointKind, SerialModel};

pub fn robot(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots")
        .join(name)
}

pub fn vectors() -> serde_json::Value {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/serial-arm-vectors.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

pub fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(f64s).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// Body frames in the base frame at q: X_i = X_{i-1} placement_i motion_i(q_i).
pub fn fk(model: &SerialModel, q: &[f64]) -> Vec<Isometry3<f64>> {
    let mut x = Isometry3::identity();
    model
        .joints
        .iter()
        .zip(q)
        .map(|(j, &qi)| {
            let m = match j.kind {
                JointKind::Revolute => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Unit::new_normalize(j.axis), qi),
                ),
                JointKind::Prismatic => {
                    Isometry3::from_parts(Translation3::from(j.axis * qi), UnitQuaternion::identity())
                }
            };
            x = x * j.placement * m;
            x
        })
        .collect()
}

/// Mass, centre of mass and inertia about it, in the body frame, from the ten parameters.
fn com_inertia(pi: &[f64; 10]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let m = pi[0];
    let c = if m > 0.0 {
        Vector3::new(pi[1], pi[2], pi[3]) / m
    } else {
        Vector3::zeros()
    };
    let i_o = Matrix3::new(pi[4], pi[5], pi[7], pi[5], pi[6], pi[8], pi[7], pi[8], pi[9]);
    (m, c, i_o - m * (c.dot(&c) * Matrix3::identity() - c * c.transpose()))
}

/// Jacobians (3 x n) of body i's centre of mass and angular velocity, in the base frame.
fn jacobians(model: &SerialModel, x: &[Isometry3<f64>], i: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = model.dof();
    let (_, c, _) = com_inertia(&model.joints[i].inertial.pi);
    let c_w = x[i] * nalgebra::Point3::from(c);
    let (mut jv, mut jw) = (DMatrix::zeros(3, n), DMatrix::zeros(3, n));
    for (k, (xk, jk)) in x.iter().zip(&model.joints).enumerate().take(i + 1) {
        // Joint k's axis and origin in the base frame (its frame turns about its own axis, so
        // the body frame gives both).
        let z = xk.rotation * jk.axis;
        let o = xk.translation.vector;
        let (v, w) = match jk.kind {
            JointKind::Revolute => (z.cross(&(c_w.coords - o)), z),
            JointKind::Prismatic => (z, Vector3::zeros()),
        };
        jv.column_mut(k).copy_from(&v);
        jw.column_mut(k).copy_from(&w);
    }
    (jv, jw)
}

pub fn mass_matrix(model: &SerialModel, q: &[f64]) -> DMatrix<f64> {
    let x = fk(model, q);
    let n = model.dof();
    let mut m = DMatrix::zeros(n, n);
    for i in 0..n {
        let (mass, _, i_c) = com_inertia(&model.joints[i].inertial.pi);
        let (jv, jw) = jacobians(model, &x, i);
        let r = x[i].rotation.to_rotation_matrix().into_inner();
        let i_w = DMatrix::from_column_slice(3, 3, (r * i_c * r.transpose()).as_slice());
        m += mass * jv.transpose() * &jv + jw.transpose() * i_w * &jw;
    }
    m
}

pub fn gravity(model: &SerialModel, q: &[f64]) -> DVector<f64> {
    let x = fk(model, q);
    let g0 = DVector::from_column_slice(model.gravity.as_slice());
    let mut g = DVector::zeros(model.dof());
    for i in 0..model.dof() {
        let (jv, _) = jacobians(model, &x, i);
        g -= model.joints[i].inertial.pi[0] * jv.transpose() * &g0;
    }
    g
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

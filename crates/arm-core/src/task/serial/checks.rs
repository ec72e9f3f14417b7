//! Property checks of a [`SerialTask`], shared by arm-core's tests (planar arms) and the
//! scenario crate's (URDF arms): each returns the worst relative residual it saw, so the caller
//! asserts against a tolerance that fits its arm. Finite differences live here, never in the
//! real-time path.

use super::{SerialTask, TaskKinematics};
use crate::model::dynamic::{Joints, MAX_DOF};
use crate::model::ArmModel;
use crate::task::{TaskJac, TaskMat, TaskModel, TaskState, TaskVec, MAX_TASK};

const H: f64 = 1e-6;

fn eval<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints, qd: &Joints) -> TaskState {
    let mut st = TaskState::default();
    t.evaluate(q, qd, &mut st)
        .unwrap_or_else(|s| panic!("evaluate at q = {:?}: {s:?}", &q.as_slice()[..t.dof()]));
    st
}

/// |a - b| / max(1, |b|)
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn worst<const R: usize, const C: usize>(a: &nalgebra::SMatrix<f64, R, C>, b: &nalgebra::SMatrix<f64, R, C>) -> f64 {
    let scale = b.amax().max(1.0);
    (a - b).amax() / scale
}

/// Position rows of x(q) (FK), orientation rows by the rotation, for differencing.
fn position<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints) -> (TaskVec, nalgebra::Matrix3<f64>) {
    let (x, rot, _) = t.kinematics.pose_jacobian(q);
    (x, rot)
}

/// J against central differences of the forward kinematics (the orientation rows by the
/// rotation vector of R(q + h e_i) R(q - h e_i)^T / 2h), and J' and J'q' against central
/// differences of J along q'.
pub fn kinematics_residuals<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints, qd: &Joints) -> (f64, f64, f64) {
    let (n, m) = (t.dof(), t.task_dim());
    let st = eval(t, q, qd);
    let jdot = *t.jdot();
    let mut j_fd = TaskJac::zeros();
    for i in 0..n {
        let mut e = Joints::zeros();
        e[i] = H;
        let ((xp, rp), (xm, rm)) = (position(t, &(q + e)), position(t, &(q - e)));
        let mut col = (xp - xm) / (2.0 * H);
        if t.kinematics.has_orientation() {
            // [omega]x = R' R^T, its skew part.
            let (_, r) = position(t, q);
            let w = (rp - rm) / (2.0 * H) * r.transpose();
            let w = nalgebra::Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) / 2.0;
            col.fixed_rows_mut::<3>(3).copy_from(&w);
        }
        for r in m..MAX_TASK {
            col[r] = 0.0;
        }
        j_fd.set_column(i, &col);
    }
    let jac = |t: &mut SerialTask<K>, q: &Joints| t.kinematics.pose_jacobian(q).2;
    let jdot_fd = (jac(t, &(q + qd * H)) - jac(t, &(q - qd * H))) / (2.0 * H);
    (
        worst(&st.j, &j_fd),
        worst(&jdot, &jdot_fd),
        worst(&st.jdot_qd, &(jdot_fd * qd)),
    )
}

/// M_x^-1 against J M^-1 J^T; M_x symmetric; the padding (M_x = I, C_x = 0, g_x = 0 past m).
pub fn inertia_residual<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints, qd: &Joints) -> f64 {
    let m = t.task_dim();
    let st = eval(t, q, qd);
    let minv = st.m_q.try_inverse().expect("M invertible");
    let mut lam_inv: TaskMat = st.j * minv * st.j.transpose();
    for i in m..MAX_TASK {
        lam_inv[(i, i)] = 1.0;
    }
    let mut r = worst(&st.m.try_inverse().expect("M_x invertible"), &lam_inv);
    r = r.max(worst(&st.m, &st.m.transpose()));
    for i in 0..MAX_TASK {
        for k in 0..MAX_TASK {
            if i >= m || k >= m {
                let want = if i == k { 1.0 } else { 0.0 };
                r = r.max((st.m[(i, k)] - want).abs()).max(st.c[(i, k)].abs());
            }
        }
        if i >= m {
            r = r.max(st.g[i].abs());
        }
    }
    r
}

/// x'^T (M_x' - 2 C_x) x' (M_x' by central differences along q'), relative to x'^T M_x' x',
/// and |C_x x' - mu|: for a non-redundant, frictionless task both vanish.
pub fn skew_residual<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints, qd: &Joints) -> (f64, f64) {
    let st = eval(t, q, qd);
    let mu = *t.mu();
    let mdot = (eval(t, &(q + qd * H), qd).m - eval(t, &(q - qd * H), qd).m) / (2.0 * H);
    let quad = st.xd.dot(&((mdot - 2.0 * st.c) * st.xd));
    let scale = st
        .xd
        .dot(&(mdot * st.xd))
        .abs()
        .max(st.xd.dot(&(st.m * st.xd)))
        .max(1e-12);
    (quad.abs() / scale, worst(&(st.c * st.xd), &mu))
}

/// Y_x theta against M_x zeta + C_x xi + g_x (a square task).
pub fn task_regressor_residual<K: TaskKinematics>(
    t: &mut SerialTask<K>,
    q: &Joints,
    qd: &Joints,
    xi: &TaskVec,
    zeta: &TaskVec,
) -> f64 {
    let st = eval(t, q, qd);
    let y = t.task_regressor(&st, q, qd, xi, zeta).expect("a square task has Y_x");
    worst(&(y * t.theta()), &(st.m * zeta + st.c * xi + st.g))
}

/// The reference lift: |J q'_r - v|, |J q''_r + J' q'_r - a| (q''_r recovered from the
/// regressor: Y theta = M q''_r + (C + F) q'_r + g), and for a square task
/// |Y(q, q', q'_r, q''_r) theta - J^T (M_x a + C_x v + g_x)|.
pub fn lift_residuals<K: TaskKinematics>(
    t: &mut SerialTask<K>,
    q: &Joints,
    qd: &Joints,
    v: &TaskVec,
    a: &TaskVec,
    null_v: &Joints,
) -> (f64, f64, f64) {
    let st = eval(t, q, qd);
    let (y, qd_r) = t.reference_regressor(&st, q, qd, v, a, null_v);
    let tau = y * t.theta();
    let arm = &t.arm;
    let rhs = tau - (arm.coriolis(q, qd) + arm.friction()) * qd_r - arm.gravity(q);
    let qdd_r = st.m_q.cholesky().expect("M spd").solve(&rhs);
    let r_v = worst(&(st.j * qd_r), v);
    let r_a = worst(&(st.j * qdd_r + t.jdot() * qd_r), a);
    let r_y = if t.task_dim() == t.dof() {
        worst(&tau, &(st.j.transpose() * (st.m * a + st.c * v + st.g)))
    } else {
        0.0
    };
    (r_v, r_a, r_y)
}

/// Operational-space dynamics: with tau = J^T (M_x a + mu + g_x) + N^T tau_0 the arm's forward
/// dynamics gives x'' = J q'' + J' q' = a (and the null-space torque alone moves no x:
/// J M^-1 N^T tau_0 = 0). Returns (|x'' - a|, |J M^-1 N^T tau_0| / |tau_0|).
pub fn operational_space_residuals<K: TaskKinematics>(
    t: &mut SerialTask<K>,
    q: &Joints,
    qd: &Joints,
    a: &TaskVec,
    tau0: &Joints,
) -> (f64, f64) {
    let st = eval(t, q, qd);
    let u = st.m * a + t.mu() + st.g;
    let tau = t.joint_torque(&st, &u, tau0);
    let qdd = t.arm.forward_dynamics(q, qd, &tau).expect("M spd");
    let xdd = st.j * qdd + st.jdot_qd;
    let null = t.joint_torque(&st, &TaskVec::zeros(), tau0);
    let minv = st.m_q.try_inverse().expect("M invertible");
    let moved = (st.j * minv * null).amax() / tau0.amax().max(1e-12);
    (worst(&xdd, a), moved)
}

/// Joint-space check that no padded joint appears: J, J# zero past n.
pub fn padding_residual<K: TaskKinematics>(t: &mut SerialTask<K>, q: &Joints, qd: &Joints) -> f64 {
    let (n, m) = (t.dof(), t.task_dim());
    let st = eval(t, q, qd);
    let mut r: f64 = 0.0;
    for i in 0..MAX_TASK {
        for k in 0..MAX_DOF {
            if i >= m || k >= n {
                r = r.max(st.j[(i, k)].abs()).max(t.jsharp()[(k, i)].abs());
            }
        }
    }
    r.max(rel(st.x.rows(m, MAX_TASK - m).amax(), 0.0))
}

//! Task-space control laws (source 003, section 6.1, and libfranka's Cartesian impedance), one
//! file each, on any [`crate::task::TaskModel`]:
//!
//!   M_x(x) x'' + C_x(x, x') x' + g_x(x) = u,   tau = J^T u.
//!
//! Signs as in the joint-space laws (docs/EQUATIONS.md): x~ = x - x_d, v = x'_d - Lambda x~,
//! a = x''_d - Lambda x~', r = x' - v = x~' + Lambda x~. (Source 003 writes r = x~' - Lambda x~
//! next to r = x' - v, a sign slip: with v = x'_d - Lambda x~ it is x~' + Lambda x~, used here.)
//! Gains are per task coordinate ([`TaskVec`], padded with 1 past the task's m coordinates, where
//! x~ = 0 and J = 0, so they act on nothing).

mod cartesian_impedance;
mod task_adaptive_idc;
mod task_adaptive_passivity;
mod task_approx_idc_hinf;
mod task_approx_idc_robust;
mod task_idc_pid;
mod task_passivity;
mod task_pd;
mod task_pd_gravity;
mod task_robust_passivity;

pub use cartesian_impedance::{CartesianImpedance, ROTATIONAL_STIFFNESS, TRANSLATIONAL_STIFFNESS};
pub use task_adaptive_idc::TaskAdaptiveIdc;
pub use task_adaptive_passivity::TaskAdaptivePassivity;
pub use task_approx_idc_hinf::{hinf_gamma_min, hinf_riccati, HinfAxis, HinfWeights, TaskApproxIdcHinf, GAMMA_MARGIN};
pub use task_approx_idc_robust::{inverse_inertia_bounds, ApproxInertia, RobustBound, TaskApproxIdcRobust};
pub use task_idc_pid::TaskIdcPid;
pub use task_passivity::TaskPassivity;
pub use task_pd::TaskPd;
pub use task_pd_gravity::TaskPdGravity;
pub use task_robust_passivity::TaskRobustPassivity;

use crate::model::dynamic::Joints;
use crate::task::{TaskModel, TaskState, TaskVec, MAX_TASK};

/// Gains from one value per task coordinate, padded with 1.
pub fn task_gains(v: &[f64]) -> TaskVec {
    crate::model::dynamic::pad_with::<MAX_TASK>(v, 1.0)
}

/// The passivity laws' references: v = x'_d - Lambda x~, a = x''_d - Lambda x~' and
/// r = x' - v = x~' + Lambda x~.
#[inline]
fn references(x: &crate::task::TaskInput, lambda: &TaskVec) -> (TaskVec, TaskVec, TaskVec) {
    let (e, ed) = (x.x_err(), x.xd_err());
    (
        x.desired.qd - lambda.component_mul(&e),
        x.desired.qdd - lambda.component_mul(&ed),
        ed + lambda.component_mul(&e),
    )
}

/// The continuous robust term of the notes' eqs. 14 and 20: -rho w/||w|| outside the boundary
/// layer ||w|| > eps, -(rho/eps) w inside it (zero for w = 0 with eps = 0).
#[inline]
fn layer<const D: usize>(w: &nalgebra::SVector<f64, D>, rho: f64, eps: f64) -> nalgebra::SVector<f64, D> {
    let n = w.norm();
    if n > eps {
        w * (-rho / n)
    } else if eps > 0.0 {
        w * (-rho / eps)
    } else {
        nalgebra::SVector::<f64, D>::zeros()
    }
}

/// Y^T s over the first p columns of the joint regressor (Y is zero past them).
#[inline]
fn yt_times(y: &crate::task::JointRegressor, s: &Joints, p: usize) -> crate::model::dynamic::Params {
    let mut out = crate::model::dynamic::Params::zeros();
    for (k, col) in y
        .as_slice()
        .chunks_exact(crate::model::dynamic::MAX_DOF)
        .take(p)
        .enumerate()
    {
        out[k] = col.iter().zip(s.iter()).fold(0.0, |acc, (y, s)| acc + y * s);
    }
    out
}

/// Y theta over the first p columns of the joint regressor.
#[inline]
fn y_times(y: &crate::task::JointRegressor, theta: &crate::model::dynamic::Params, p: usize) -> Joints {
    let mut out = Joints::zeros();
    for (col, t) in y
        .as_slice()
        .chunks_exact(crate::model::dynamic::MAX_DOF)
        .take(p)
        .zip(theta.iter())
    {
        for (acc, y) in out.iter_mut().zip(col) {
            *acc += y * t;
        }
    }
    out
}

/// The approximate IDC inner loop u = M^ a + H_c + g^_x (M^ full or fixed), tau = J^T u; its
/// error output is x~'.
#[inline]
fn approx_idc(
    model: &dyn TaskModel,
    x: &crate::task::TaskInput,
    inertia: &ApproxInertia,
    h_c: &TaskVec,
    a: &TaskVec,
) -> crate::task::TaskOutput {
    let st = x.st;
    let u = inertia.times(&st.m, a) + h_c + st.g;
    crate::task::TaskOutput {
        tau: jt(model, st, &u),
        r: x.xd_err(),
    }
}

/// tau = J^T u, no null-space torque (the adapter adds the posture).
#[inline]
fn jt(model: &dyn TaskModel, st: &TaskState, u: &TaskVec) -> Joints {
    model.joint_torque(st, u, &Joints::zeros())
}

#[cfg(test)]
mod alloc_tests;
#[cfg(test)]
pub(crate) mod pose_test_model;
#[cfg(test)]
pub(crate) mod test_model;

//! A serial arm seen in task space: Khatib's operational-space formulation (Khatib 1987, "A
//! unified approach for motion and force control of robot manipulators: the operational space
//! formulation").
//!
//! With x' = J q' (J the task Jacobian, m x n) and the joint dynamics M q'' + C q' + F q' + g = tau:
//!
//!   M_x = (J M^-1 J^T)^-1,   J# = M^-1 J^T M_x  (the dynamically consistent inverse, J J# = I),
//!   mu  = J#^T (C + F) q' - M_x J' q',   g_x = J#^T g,   tau = J^T u + (I - J^T J#^T) tau_0.
//!
//! `TaskState::c` holds C_x = J#^T (C + F) J# - M_x J' J#. For a non-redundant task (m = n,
//! J# = J^-1) this is the Christoffel-consistent J^-T (C - M J^-1 J') J^-1 (+ J^-T F J^-1), so
//! C_x x' = mu and x'^T (M_x' - 2 C_x) x' = 0 without friction. For a redundant task (m < n) no
//! matrix of x' alone gives mu, which also depends on the null-space velocity; C_x x' = mu for
//! a motion in the range of J# (q' = J# x'), and the exact mu of the last evaluation is
//! [`SerialTask::mu`]. Coulomb friction is not in the task-space terms (it is not linear in the
//! velocity); the joint regressor of the reference lift carries it.
//!
//! Regressor laws use the reference lift (Niemeyer & Slotine 1991, "Performance in adaptive
//! manipulator control", task-space adaptation with joint references):
//!   q'_r = J# v + (I - J# J) v_0,   q''_r = J# (a - J' q'_r),
//! so J q'_r = v and J q''_r + J' q'_r = a exactly; the derivative of the null-space part
//! (I - J# J) v_0 is neglected in q''_r (it has no task component; the null-space motion then
//! has no acceleration feed-forward). J# is the dynamically consistent inverse at the model's
//! current theta: any right inverse satisfies the two identities, this one makes the lift of a
//! redundant arm the joint-space image of the operational-space law.
//!
//! `evaluate_kinematics` (the regressor laws) stops after M_x and J#: C(q, q'), F, g(q), C_x, mu
//! and g_x cost the Panda's position task most of its evaluation, and the lift's
//! Y(q, q', q'_r, q''_r) already carries them.

pub mod checks;
mod planar;
mod urdf;

#[cfg(test)]
mod tests;

pub use planar::Planar2Link;
pub use urdf::{RbdPoint, TaskKind};

use super::{JointRegressor, Singularity, TaskJac, TaskMat, TaskModel, TaskRegressor, TaskState, TaskVec, MAX_TASK};
use crate::model::dynamic::{Joints, Params, MAX_DOF, MAX_PARAMS};
use crate::model::{Arm, ArmModel, MatN};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// J# and the like: joint rows, task columns.
pub type JointTaskMat = SMatrix<f64, MAX_DOF, MAX_TASK>;

/// The task kinematics at one joint state, as a [`TaskKinematics`] provider fills it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinState {
    /// Task coordinates (the position part; 0 on orientation rows).
    pub x: TaskVec,
    /// Orientation of the task frame (identity for a position task).
    pub rot: Matrix3<f64>,
    /// x' = J q' (for a pose, [p'; omega] = J q').
    pub j: TaskJac,
    /// dJ/dt at (q, q').
    pub jdot: TaskJac,
    /// J' q'.
    pub jdot_qd: TaskVec,
}

impl Default for KinState {
    fn default() -> Self {
        Self {
            x: TaskVec::zeros(),
            rot: Matrix3::identity(),
            j: TaskJac::zeros(),
            jdot: TaskJac::zeros(),
            jdot_qd: TaskVec::zeros(),
        }
    }
}

/// Where the task point is and how it moves: closed form for the planar arms, rbd for URDF
/// arms. `evaluate` runs on the real-time thread: no allocation.
pub trait TaskKinematics: Send {
    /// Task coordinates m.
    fn task_dim(&self) -> usize;
    fn coordinate_names(&self) -> &[&'static str];
    /// Whether rows 3..6 are an orientation (a pose task: x' = [p'; omega]).
    fn has_orientation(&self) -> bool {
        false
    }
    /// x, rot, J, J' and J' q' at (q, q').
    fn evaluate(&mut self, q: &Joints, qd: &Joints, out: &mut KinState);
    /// Position part of x, the orientation and J alone (inverse kinematics).
    fn pose_jacobian(&mut self, q: &Joints) -> (TaskVec, Matrix3<f64>, TaskJac);
    /// Joint limits [q_min, q_max] (infinite where unknown) for the inverse kinematics.
    fn joint_limits(&self) -> [(f64, f64); MAX_DOF] {
        [(f64::NEG_INFINITY, f64::INFINITY); MAX_DOF]
    }
}

/// Default singularity threshold on sigma_min(J) / sigma_max(J). The ratio is scale-free for a
/// position task; a pose task's J mixes m/rad (linear rows) with 1 (angular rows), so its
/// ratio depends on the arm's size (a 1 m arm's rows are comparable).
///
/// A joint-space M(q) that is not positive definite (an estimate theta^ gone unphysical) is
/// reported as [`Singularity::NoAssembly`]: the interface has no closer variant.
pub const DEFAULT_SINGULARITY_THRESHOLD: f64 = 1e-2;

/// A serial arm (any [`ArmModel`] through [`Arm`]) with a task point: a [`TaskModel`].
pub struct SerialTask<K: TaskKinematics> {
    pub arm: Arm,
    pub kinematics: K,
    /// Type-1 singularity when sigma_min(J) / sigma_max(J) drops below this.
    pub singularity_threshold: f64,
    // Of the last evaluation: J#, M^-1 (for the null-space projector and the lift) and mu.
    jsharp: JointTaskMat,
    mu: TaskVec,
    kin: KinState,
}

impl<K: TaskKinematics> SerialTask<K> {
    pub fn new(arm: Arm, kinematics: K) -> Self {
        Self {
            arm,
            kinematics,
            singularity_threshold: DEFAULT_SINGULARITY_THRESHOLD,
            jsharp: JointTaskMat::zeros(),
            mu: TaskVec::zeros(),
            kin: KinState::default(),
        }
    }

    pub fn with_singularity_threshold(mut self, threshold: f64) -> Self {
        self.singularity_threshold = threshold;
        self
    }

    /// J# = M^-1 J^T M_x of the last evaluation (rows past n and columns past m are zero).
    pub fn jsharp(&self) -> &JointTaskMat {
        &self.jsharp
    }

    /// mu = J#^T (C + F) q' - M_x J' q' of the last evaluation, exact also with null-space
    /// motion (see the module doc).
    pub fn mu(&self) -> &TaskVec {
        &self.mu
    }

    /// J' (the matrix) of the last evaluation.
    pub fn jdot(&self) -> &TaskJac {
        &self.kin.jdot
    }

    fn m(&self) -> usize {
        self.kinematics.task_dim()
    }

    /// sigma_min(J) / sigma_max(J) over the task rows.
    fn singularity_measure(&self, j: &TaskJac) -> f64 {
        let (lo, hi) = extreme_eigenvalues(&(j * j.transpose()), self.m());
        if hi > 0.0 {
            (lo.max(0.0) / hi).sqrt()
        } else {
            0.0
        }
    }

    /// The operational-space terms at the task's own size M (not the padded 6: a 3-D task costs
    /// a quarter of the products), written into `st` padded.
    /// Without `full` (a law with [`super::TaskNeeds::KINEMATICS`]) C(q, q'), F and g(q) are not
    /// evaluated: C_x, g_x and mu are left zero; M_x and J# are the same.
    fn dynamics<const M: usize>(
        &mut self,
        q: &Joints,
        qd: &Joints,
        st: &mut TaskState,
        measure: f64,
        full: bool,
    ) -> Result<(), Singularity> {
        let k = &self.kin;
        let j: SMatrix<f64, M, MAX_DOF> = k.j.fixed_rows::<M>(0).into_owned();
        let jdot: SMatrix<f64, M, MAX_DOF> = k.jdot.fixed_rows::<M>(0).into_owned();
        // M^-1 J^T by the Cholesky factor of M (M is I on padded joints, J^T zero there).
        let chol_m = st.m_q.cholesky().ok_or(Singularity::NoAssembly)?;
        let minv_jt: SMatrix<f64, MAX_DOF, M> = chol_m.solve(&j.transpose());
        // M_x = (J M^-1 J^T)^-1
        let lam: SMatrix<f64, M, M> = (j * minv_jt)
            .cholesky()
            .ok_or(Singularity::Type1 {
                measure,
                threshold: self.singularity_threshold,
            })?
            .inverse();
        let jsharp = minv_jt * lam;
        st.m = TaskMat::identity();
        st.m.fixed_view_mut::<M, M>(0, 0).copy_from(&lam);
        st.c = TaskMat::zeros();
        st.g = TaskVec::zeros();
        self.mu = TaskVec::zeros();
        if full {
            let jst = jsharp.transpose();
            let cf: MatN<MAX_DOF> = self.arm.coriolis(q, qd) + self.arm.friction();
            let c_x = jst * (cf * jsharp) - lam * (jdot * jsharp);
            let mu = jst * (cf * qd) - lam * k.jdot_qd.fixed_rows::<M>(0);
            let g_x = jst * self.arm.gravity(q);
            st.c.fixed_view_mut::<M, M>(0, 0).copy_from(&c_x);
            st.g.fixed_rows_mut::<M>(0).copy_from(&g_x);
            self.mu.fixed_rows_mut::<M>(0).copy_from(&mu);
        }
        self.jsharp = JointTaskMat::zeros();
        self.jsharp.fixed_columns_mut::<M>(0).copy_from(&jsharp);
        Ok(())
    }

    /// [`TaskModel::evaluate`] (`full`) or [`TaskModel::evaluate_kinematics`].
    fn evaluate_to(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState, full: bool) -> Result<(), Singularity> {
        let m = self.m();
        self.kinematics.evaluate(q, qd, &mut self.kin);
        let k = &self.kin;
        let measure = self.singularity_measure(&k.j);
        // A NaN measure (non-finite q) is singular too.
        if measure.is_nan() || measure < self.singularity_threshold {
            return Err(Singularity::Type1 {
                measure,
                threshold: self.singularity_threshold,
            });
        }
        st.x = k.x;
        st.rot = k.rot;
        st.orientation = self.kinematics.has_orientation();
        st.j = k.j;
        st.xd = k.j * qd;
        st.jdot_qd = k.jdot_qd;
        st.m_q = self.arm.mass_matrix(q);
        match m {
            2 => self.dynamics::<2>(q, qd, st, measure, full),
            3 => self.dynamics::<3>(q, qd, st, measure, full),
            6 => self.dynamics::<6>(q, qd, st, measure, full),
            1 => self.dynamics::<1>(q, qd, st, measure, full),
            4 => self.dynamics::<4>(q, qd, st, measure, full),
            _ => self.dynamics::<5>(q, qd, st, measure, full),
        }
    }

    /// x of the task (FK alone): for a pose task rows 3..6 hold the rotation vector
    /// (axis times angle) of the orientation, so that FK and IK round-trip.
    fn task_coordinates(&mut self, q: &Joints) -> (TaskVec, Matrix3<f64>, TaskJac) {
        let (mut x, rot, j) = self.kinematics.pose_jacobian(q);
        if self.kinematics.has_orientation() {
            x.fixed_rows_mut::<3>(3).copy_from(&rotation_vector(&rot));
        }
        (x, rot, j)
    }
}

impl<K: TaskKinematics> TaskModel for SerialTask<K> {
    fn kind(&self) -> &'static str {
        self.arm.kind()
    }
    fn dof(&self) -> usize {
        self.arm.dof()
    }
    fn task_dim(&self) -> usize {
        self.m()
    }
    fn coordinate_names(&self) -> &[&'static str] {
        self.kinematics.coordinate_names()
    }
    fn n_params(&self) -> usize {
        self.arm.n_params()
    }
    fn param_names(&self) -> &[&'static str] {
        self.arm.param_names()
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        self.arm.nonnegative()
    }
    fn theta(&self) -> Params {
        self.arm.theta()
    }
    fn set_theta(&mut self, theta: &Params) {
        self.arm.set_theta(theta)
    }

    fn evaluate(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        self.evaluate_to(q, qd, st, true)
    }

    fn evaluate_kinematics(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        self.evaluate_to(q, qd, st, false)
    }

    fn task_regressor(
        &self,
        _st: &TaskState,
        q: &Joints,
        qd: &Joints,
        xi: &TaskVec,
        zeta: &TaskVec,
    ) -> Option<TaskRegressor> {
        if self.m() != self.dof() {
            return None;
        }
        // J# = J^-1 for a square task: Y_x = J^-T Y(q, q', J^-1 xi, J^-1 (zeta - J' J^-1 xi)).
        let xi_q = self.jsharp * xi;
        let zeta_q = self.jsharp * (zeta - self.kin.jdot * xi_q);
        let y = self.arm.regressor(q, qd, &xi_q, &zeta_q);
        Some(self.jsharp.transpose() * y)
    }

    fn reference_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        qd: &Joints,
        v: &TaskVec,
        a: &TaskVec,
        null_v: &Joints,
    ) -> (JointRegressor, Joints) {
        let mut qd_r = self.jsharp * v;
        if self.m() < self.dof() {
            // (I - J# J) v_0
            qd_r += null_v - self.jsharp * (st.j * null_v);
        }
        let qdd_r = self.jsharp * (a - self.kin.jdot * qd_r);
        (self.arm.regressor(q, qd, &qd_r, &qdd_r), qd_r)
    }

    fn joint_torque(&self, st: &TaskState, u: &TaskVec, tau0: &Joints) -> Joints {
        let mut tau = st.j.transpose() * u;
        if self.m() < self.dof() {
            // (I - J^T J#^T) tau_0
            tau += tau0 - st.j.transpose() * (self.jsharp.transpose() * tau0);
        }
        tau
    }

    fn forward_kinematics(&mut self, q: &Joints) -> Result<TaskVec, Singularity> {
        Ok(self.task_coordinates(q).0)
    }

    fn inverse_kinematics(&mut self, x: &TaskVec, seed: &Joints) -> Result<Joints, String> {
        let target_rot = if self.kinematics.has_orientation() {
            Some(rotation_from_vector(&Vector3::new(x[3], x[4], x[5])))
        } else {
            None
        };
        ik::damped_least_squares(self, x, target_rot.as_ref(), seed)
    }
}

mod ik {
    //! Damped least squares (Levenberg-Marquardt): dq = J^T (J J^T + lambda^2 I)^-1 e, lambda
    //! raised when a step does not reduce |e| and lowered when it does; each step is clamped into
    //! the joint limits.

    use super::*;

    const MAX_ITER: usize = 500;
    const TOL: f64 = 1e-10;

    pub fn damped_least_squares<K: TaskKinematics>(
        t: &mut SerialTask<K>,
        x: &TaskVec,
        target_rot: Option<&Matrix3<f64>>,
        seed: &Joints,
    ) -> Result<Joints, String> {
        let (n, m) = (t.dof(), t.m());
        let limits = t.kinematics.joint_limits();
        let clamp = |q: &mut Joints| {
            for i in 0..n {
                q[i] = q[i].clamp(limits[i].0, limits[i].1);
            }
        };
        let mut q = *seed;
        clamp(&mut q);
        let error = |t: &mut SerialTask<K>, q: &Joints| -> (TaskVec, TaskJac) {
            let (p, rot, j) = t.kinematics.pose_jacobian(q);
            let mut e = TaskVec::zeros();
            for i in 0..m.min(3) {
                e[i] = x[i] - p[i];
            }
            if let Some(rd) = target_rot {
                // Orientation error in the base frame: the rotation vector of R_d R^T.
                e.fixed_rows_mut::<3>(3)
                    .copy_from(&rotation_vector(&(rd * rot.transpose())));
            } else {
                for i in 3..m {
                    e[i] = x[i] - p[i];
                }
            }
            (e, j)
        };
        let (mut e, mut j) = error(t, &q);
        let mut lambda = 1e-2;
        for _ in 0..MAX_ITER {
            if e.norm() < TOL {
                return Ok(q);
            }
            let mut a: TaskMat = j * j.transpose();
            for i in 0..MAX_TASK {
                a[(i, i)] += if i < m { lambda * lambda } else { 1.0 };
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut q_new = q + j.transpose() * chol.solve(&e);
            clamp(&mut q_new);
            let (e_new, j_new) = error(t, &q_new);
            if e_new.norm() < e.norm() {
                (q, e, j) = (q_new, e_new, j_new);
                lambda = (lambda * 0.3).max(1e-9);
            } else {
                lambda *= 4.0;
                if lambda > 1e6 {
                    break;
                }
            }
        }
        if e.norm() < 1e-9 {
            // Converged to rounding but not below the strict tolerance.
            return Ok(q);
        }
        Err(format!(
            "inverse kinematics did not converge from the seed: |x - x(q)| = {:.3e} (out of reach, \
             at a joint limit, or a singular seed)",
            e.norm()
        ))
    }
}

/// Smallest and largest eigenvalue of the symmetric top-left m x m block of `a`. Padded rows
/// are filled with the block's mean eigenvalue (trace / m), which lies between the two, so one
/// fixed-size, allocation-free solve serves every m.
fn extreme_eigenvalues(a: &TaskMat, m: usize) -> (f64, f64) {
    match m {
        0 => (0.0, 0.0),
        1 => (a[(0, 0)], a[(0, 0)]),
        2 => {
            let (p, r, s) = (a[(0, 0)], a[(0, 1)], a[(1, 1)]);
            let mean = 0.5 * (p + s);
            let d = (0.25 * (p - s) * (p - s) + r * r).sqrt();
            (mean - d, mean + d)
        }
        3 => sym3_extremes(&a.fixed_view::<3, 3>(0, 0).into_owned()),
        _ => {
            let mut b = *a;
            let mean = (0..m).map(|i| a[(i, i)]).sum::<f64>() / m as f64;
            for i in m..MAX_TASK {
                b[(i, i)] = mean;
            }
            let e = b.symmetric_eigenvalues();
            (e.min(), e.max())
        }
    }
}

/// Smallest and largest eigenvalue of a symmetric 3 x 3 matrix in closed form (the
/// trigonometric solution of the characteristic cubic, Smith 1961, "Eigenvalues of a
/// symmetric 3 x 3 matrix"): no iteration on the real-time path.
fn sym3_extremes(a: &Matrix3<f64>) -> (f64, f64) {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let mean = a.trace() / 3.0;
    let p2 = (a[(0, 0)] - mean).powi(2) + (a[(1, 1)] - mean).powi(2) + (a[(2, 2)] - mean).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p < 1e-300 {
        return (mean, mean);
    }
    let b = (a - Matrix3::from_diagonal_element(mean)) / p;
    let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let hi = mean + 2.0 * p * phi.cos();
    let lo = mean + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    (lo, hi)
}

/// The rotation vector (axis times angle in [0, pi]) of a rotation matrix, through the unit
/// quaternion (the angle from atan2, accurate near 0 where acos of the trace is not).
pub fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
    // The hemisphere w >= 0: the angle in [0, pi].
    let (w, v) = if q.w < 0.0 { (-q.w, -q.imag()) } else { (q.w, q.imag()) };
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(w) / s)
}

/// The rotation matrix of a rotation vector.
pub fn rotation_from_vector(v: &Vector3<f64>) -> Matrix3<f64> {
    nalgebra::Rotation3::new(*v).into_inner()
}

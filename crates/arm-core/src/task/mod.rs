//! Task-space control: the manipulator seen from its task coordinates x (an end-effector
//! position, a moving platform's pose):
//!
//!   M_x(x) x'' + C_x(x, x') x' + g_x(x) = u,    tau = J^T u  (+ N^T tau_0 for a redundant arm),
//!
//! with x' = J(q) q', J the Jacobian of the task coordinates with respect to the actuated joints.
//! For a parallel manipulator this is source 003's tau = J^-T (D(x) x'' + H(x, x') + G(x)) with
//! its J_src = J^-1 (q' = J_src x'); for a serial arm M_x = (J M^-1 J^T)^-1 and the rest are
//! Khatib's operational-space terms.
//!
//! One interface, [`TaskModel`], for both kinds of arm, so that each task-space law is written
//! once ([`TaskLaw`], one file each in `law/task/`) and runs on either. Sizes are static (a task
//! of at most [`MAX_TASK`] coordinates, padded like the joints: M_x = I, C_x = 0, g_x = 0, J = 0
//! past the task's m coordinates), so nothing allocates per tick.
//!
//! Regressor laws use the *reference lift*: task references v (velocity) and a (acceleration)
//! become joint references q'_r, q''_r with J q'_r = v and J q''_r + J' q'_r = a, so that
//! Y(q, q', q'_r, q''_r) theta = J^T (M_x a + C_x v + g_x) for a non-redundant task and
//! Y^T (q' - q'_r) = Y_x^T (x' - v): the task-space Slotine-Li/Spong laws written with the joint
//! regressor, which stays linear in theta for a redundant arm too (where M_x is not).

mod adapter;
pub mod parallel;
pub mod serial;

pub use adapter::{Posture, TaskSpace};

use crate::law::LawId;
use crate::model::dynamic::{Joints, Params, MAX_DOF, MAX_PARAMS};
use crate::model::MatN;
use crate::trajectory::Desired;
use nalgebra::{Matrix3, SMatrix, SVector};

/// Most task coordinates (a 6-D pose).
pub const MAX_TASK: usize = 6;
/// A task-space vector, padded to [`MAX_TASK`].
pub type TaskVec = SVector<f64, MAX_TASK>;
/// A task-space matrix.
pub type TaskMat = SMatrix<f64, MAX_TASK, MAX_TASK>;
/// The task Jacobian x' = J q' (task rows, joint columns).
pub type TaskJac = SMatrix<f64, MAX_TASK, MAX_DOF>;
/// A task-space regressor: Y_x theta = M_x zeta + C_x xi + g_x.
pub type TaskRegressor = SMatrix<f64, MAX_TASK, MAX_PARAMS>;
/// A joint-space regressor.
pub type JointRegressor = SMatrix<f64, MAX_DOF, MAX_PARAMS>;

/// Why the task map is unusable at a state: the reason the controller goes to its safe state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Singularity {
    /// Type 1 (serial / inverse-kinematic): a leg folded or stretched, J^-1 unbounded (det B ~ 0
    /// in A x' = B q'); for a serial arm, J loses rank (smallest singular value of J J^T).
    Type1 { measure: f64, threshold: f64 },
    /// Type 2 (parallel / direct-kinematic): the platform gains a freedom, J unbounded
    /// (det A ~ 0).
    Type2 { measure: f64, threshold: f64 },
    /// The forward kinematics did not converge (or no assembly exists) at these joints.
    NoAssembly,
}

impl Singularity {
    pub fn describe(&self) -> &'static str {
        match self {
            Singularity::Type1 { .. } => "near a type-1 (serial) singularity",
            Singularity::Type2 { .. } => "near a type-2 (parallel) singularity",
            Singularity::NoAssembly => "no assembly of the closed chain at these joints",
        }
    }
}

/// The task map and dynamics evaluated at one joint state (q, q'): filled by
/// [`TaskModel::evaluate`] once per tick, read by the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskState {
    /// Task coordinates x (position; planar angle; for a pose task, [p; 0 0 0] with the
    /// orientation in `rot`).
    pub x: TaskVec,
    /// x' = J q' (for a pose task, [p'; omega]).
    pub xd: TaskVec,
    /// Orientation of the task frame (identity for tasks without one).
    pub rot: Matrix3<f64>,
    pub j: TaskJac,
    /// J'(q, q') q': the task acceleration at q'' = 0.
    pub jdot_qd: TaskVec,
    /// M_x, symmetric positive definite (identity on padded coordinates).
    pub m: TaskMat,
    /// C_x(x, x'), with C_x x' the velocity terms; Christoffel-consistent for a parallel
    /// manipulator and a non-redundant serial task (then x'^T (M_x' - 2 C_x) x' = 0).
    pub c: TaskMat,
    pub g: TaskVec,
    /// Joint-space inertia M(q) (for redundant arms' dynamically consistent null space).
    pub m_q: MatN<MAX_DOF>,
    /// A pose task: x[3..6] are orientation coordinates and `rot` the orientation. The adapter
    /// then sets x[3..6] = x_d[3..6] + rotvec(R R_d^T) (R_d the rotation of the rotation vector
    /// x_d[3..6]), so that x - x_d is the orientation error in the base frame, consistent with
    /// x' = [p'; omega] (a difference of rotation vectors is not, and wraps at pi).
    pub orientation: bool,
}

impl Default for TaskState {
    fn default() -> Self {
        Self {
            x: TaskVec::zeros(),
            xd: TaskVec::zeros(),
            rot: Matrix3::identity(),
            j: TaskJac::zeros(),
            jdot_qd: TaskVec::zeros(),
            m: TaskMat::identity(),
            c: TaskMat::zeros(),
            g: TaskVec::zeros(),
            m_q: MatN::<MAX_DOF>::identity(),
            orientation: false,
        }
    }
}

/// What a law reads of the [`TaskState`], declared once by the law ([`TaskLaw::needs`]) and
/// honoured by the [`TaskSpace`] adapter, so that a model skips what nobody reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskNeeds {
    /// C_x and g_x (and a serial arm's mu). Without them: x, x', rot, J, J'q', M_x, M(q) and
    /// whatever the reference lift and `joint_torque` use ([`TaskModel::evaluate_kinematics`]).
    pub dynamics: bool,
}

impl TaskNeeds {
    /// Everything [`TaskModel::evaluate`] fills.
    pub const FULL: Self = Self { dynamics: true };
    /// The regressor laws: the lift supplies the dynamics through Y(q, q', q'_r, q''_r).
    pub const KINEMATICS: Self = Self { dynamics: false };
}

impl Default for TaskNeeds {
    fn default() -> Self {
        Self::FULL
    }
}

/// A manipulator seen in task space: a serial arm with a task frame, or a parallel
/// manipulator. Object-safe; every method but `evaluate`'s result is allocation-free.
pub trait TaskModel: Send {
    fn kind(&self) -> &'static str;
    /// Actuated joints n.
    fn dof(&self) -> usize;
    /// Task coordinates m <= n (m < n: redundant, with a null space).
    fn task_dim(&self) -> usize;
    /// Names of the task coordinates, e.g. `["x", "y", "phi"]`.
    fn coordinate_names(&self) -> &[&'static str];
    fn n_params(&self) -> usize;
    fn param_names(&self) -> &[&'static str];
    fn nonnegative(&self) -> [bool; MAX_PARAMS];
    fn theta(&self) -> Params;
    fn set_theta(&mut self, theta: &Params);

    /// Kinematics and dynamics at (q, q') into `st`, or the singularity that makes them
    /// unusable (checked against the model's own thresholds).
    fn evaluate(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity>;

    /// As [`Self::evaluate`] for a law with [`TaskNeeds::KINEMATICS`]: the same singularity
    /// checks, x, x', rot, J, J'q', M_x and M(q), and the state the reference lift and
    /// `joint_torque` need; C_x and g_x may be left zero (a serial arm skips C(q, q') and g(q)).
    /// Default: the full evaluation.
    fn evaluate_kinematics(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        self.evaluate(q, qd, st)
    }

    /// Y_x(x, x', xi, zeta) with Y_x theta = M_x zeta + C_x xi + g_x at the evaluated state,
    /// or `None` where M_x is not linear in theta (a redundant serial task).
    fn task_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        qd: &Joints,
        xi: &TaskVec,
        zeta: &TaskVec,
    ) -> Option<TaskRegressor>;

    /// The reference lift: joint references (q'_r, q''_r) with J q'_r = v, J q''_r + J' q'_r = a
    /// (for a redundant arm, plus the null-space reference velocity `null_v` projected by
    /// I - J^# J), and the joint regressor Y(q, q', q'_r, q''_r).
    fn reference_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        qd: &Joints,
        v: &TaskVec,
        a: &TaskVec,
        null_v: &Joints,
    ) -> (JointRegressor, Joints);

    /// tau = J^T u + N^T tau_0, with N^T = I - J^T J#^T the dynamically consistent null-space
    /// projector (J# = M^-1 J^T M_x); N^T = 0 for a non-redundant task.
    fn joint_torque(&self, st: &TaskState, u: &TaskVec, tau0: &Joints) -> Joints;

    /// Forward kinematics x(q) alone (trajectory starts, checks).
    fn forward_kinematics(&mut self, q: &Joints) -> Result<TaskVec, Singularity>;
    /// Inverse kinematics: joints putting the task at `x`, in the branch (assembly / working
    /// mode, or the redundant arm's solution nearest `seed`) of `seed`.
    fn inverse_kinematics(&mut self, x: &TaskVec, seed: &Joints) -> Result<Joints, String>;
}

/// What a task-space law sees each tick.
#[derive(Debug, Clone, Copy)]
pub struct TaskInput<'a> {
    pub t: f64,
    pub q: &'a Joints,
    pub qd: &'a Joints,
    pub st: &'a TaskState,
    /// x_d, x'_d, x''_d (padded).
    pub desired: &'a Desired<MAX_TASK>,
}

impl TaskInput<'_> {
    /// x~ = x - x_d
    pub fn x_err(&self) -> TaskVec {
        self.st.x - self.desired.q
    }
    /// x~' = x' - x'_d
    pub fn xd_err(&self) -> TaskVec {
        self.st.xd - self.desired.qd
    }
}

/// What a task-space law returns.
#[derive(Debug, Clone, Copy)]
pub struct TaskOutput {
    /// The joint torque of the task part (J^T u, or Y theta^ - J^T K r).
    pub tau: Joints,
    /// Its composite error in task space (r = x~' + Lambda x~; x~' for laws without one).
    pub r: TaskVec,
}

/// A task-space control law (one file each in `law/task/`). `compute` runs on the real-time
/// thread: no allocation, lock, log or block.
pub trait TaskLaw: Send {
    fn id(&self) -> LawId;
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, dt: f64) -> TaskOutput;
    /// What `compute` reads of the task state (constant over the law's life). Default: all.
    fn needs(&self) -> TaskNeeds {
        TaskNeeds::FULL
    }
    fn estimates(&self) -> &[f64] {
        &[]
    }
    fn estimate_names(&self) -> &[&'static str] {
        &[]
    }
    /// As [`crate::law::ControlLaw::saturated`].
    fn saturated(&mut self, _asked: &Joints, _applied: &Joints, _plant_saturated: bool) {}
}

/// `x` padded to the task size.
pub fn task_vec(x: &[f64]) -> TaskVec {
    crate::model::pad::<MAX_TASK>(x)
}

/// A task-space reference from the first [`MAX_TASK`] entries of a joint-sized one (the
/// controller evaluates every trajectory at MAX_DOF entries; a task trajectory fills m).
pub fn task_desired(d: &Desired<MAX_DOF>) -> Desired<MAX_TASK> {
    Desired {
        q: d.q.fixed_rows::<MAX_TASK>(0).into_owned(),
        qd: d.qd.fixed_rows::<MAX_TASK>(0).into_owned(),
        qdd: d.qdd.fixed_rows::<MAX_TASK>(0).into_owned(),
    }
}

//! Control laws behind one trait. Each law is one file; equations follow
//! `docs/EQUATIONS.md`: q~ = q - q_d, q'_r = q'_d - Lambda q~,
//! q''_r = q''_d - Lambda q~', s = q~' + Lambda q~.

pub mod accel_estimator;
pub mod adaptation;
mod adaptive_computed_torque;
mod adaptive_inverse_dynamics;
mod computed_torque;
mod computed_torque_fixed_inertia;
mod computed_torque_pid;
mod desired_compensation;
pub mod lyapunov;
mod neural_network;
mod pd_gravity;
mod pd_plus;
mod robust_inverse_dynamics;
mod robust_passivity;
mod robust_saturation;
mod sliding_mode;
mod slotine_li;
pub mod task;

pub use accel_estimator::AccelEstimator;
pub use adaptation::{Adaptation, OnSaturation, SaturationGate};
pub use adaptive_computed_torque::AdaptiveComputedTorque;
pub use adaptive_inverse_dynamics::AdaptiveInverseDynamics;
pub use computed_torque::ComputedTorque;
pub use computed_torque_fixed_inertia::ComputedTorqueFixedInertia;
pub use computed_torque_pid::ComputedTorquePid;
pub use desired_compensation::DesiredCompensation;
pub use lyapunov::ErrorLyapunov;
pub use neural_network::{NeuralNetwork, NnInput, RbfBasis, NN_INPUT_BLOCKS};
pub use pd_gravity::PdGravity;
pub use pd_plus::PdPlus;
pub use robust_inverse_dynamics::RobustInverseDynamics;
pub use robust_passivity::RobustPassivity;
pub use robust_saturation::{RobustSaturation, UncertaintyBound};
pub use sliding_mode::{AdaptiveGain, SlidingMode, Switching};
pub use slotine_li::SlotineLi;

use crate::model::{MatN, VecN};
use crate::trajectory::Desired;

/// Wire identifier of a law (`ControllerStatus::law_id`). Values are part of the wire contract:
/// never renumber, only append.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawId {
    PdGravity = 1,
    ComputedTorque = 2,
    SlotineLi = 3,
    PdPlus = 4,
    ComputedTorquePid = 5,
    ComputedTorqueFixedInertia = 6,
    AdaptiveComputedTorque = 7,
    AdaptiveInverseDynamics = 8,
    DesiredCompensation = 9,
    SlidingMode = 10,
    RobustPassivity = 11,
    RobustInverseDynamics = 12,
    NeuralNetwork = 13,
    RobustSaturation = 14,
    TaskPd = 15,
    TaskPdGravity = 16,
    TaskIdcPid = 17,
    TaskApproxIdcRobust = 18,
    TaskApproxIdcHinf = 19,
    TaskAdaptiveIdc = 20,
    TaskPassivity = 21,
    TaskRobustPassivity = 22,
    TaskAdaptivePassivity = 23,
    CartesianImpedance = 24,
}

impl LawId {
    pub const ALL: [LawId; 24] = [
        LawId::PdGravity,
        LawId::ComputedTorque,
        LawId::SlotineLi,
        LawId::PdPlus,
        LawId::ComputedTorquePid,
        LawId::ComputedTorqueFixedInertia,
        LawId::AdaptiveComputedTorque,
        LawId::AdaptiveInverseDynamics,
        LawId::DesiredCompensation,
        LawId::SlidingMode,
        LawId::RobustPassivity,
        LawId::RobustInverseDynamics,
        LawId::NeuralNetwork,
        LawId::RobustSaturation,
        LawId::TaskPd,
        LawId::TaskPdGravity,
        LawId::TaskIdcPid,
        LawId::TaskApproxIdcRobust,
        LawId::TaskApproxIdcHinf,
        LawId::TaskAdaptiveIdc,
        LawId::TaskPassivity,
        LawId::TaskRobustPassivity,
        LawId::TaskAdaptivePassivity,
        LawId::CartesianImpedance,
    ];

    /// Whether the law works in task space (a [`crate::task::TaskLaw`]).
    pub fn is_task_space(self) -> bool {
        self as u32 >= LawId::TaskPd as u32
    }

    /// The name used in scenario files and reports.
    pub fn name(self) -> &'static str {
        match self {
            LawId::PdGravity => "pd_gravity",
            LawId::ComputedTorque => "computed_torque",
            LawId::SlotineLi => "slotine_li",
            LawId::PdPlus => "pd_plus",
            LawId::ComputedTorquePid => "computed_torque_pid",
            LawId::ComputedTorqueFixedInertia => "computed_torque_fixed_inertia",
            LawId::AdaptiveComputedTorque => "adaptive_computed_torque",
            LawId::AdaptiveInverseDynamics => "adaptive_inverse_dynamics",
            LawId::DesiredCompensation => "desired_compensation",
            LawId::SlidingMode => "sliding_mode",
            LawId::RobustPassivity => "robust_passivity",
            LawId::RobustInverseDynamics => "robust_inverse_dynamics",
            LawId::NeuralNetwork => "neural_network",
            LawId::RobustSaturation => "robust_saturation",
            LawId::TaskPd => "task_pd",
            LawId::TaskPdGravity => "task_pd_gravity",
            LawId::TaskIdcPid => "task_idc_pid",
            LawId::TaskApproxIdcRobust => "task_approx_idc_robust",
            LawId::TaskApproxIdcHinf => "task_approx_idc_hinf",
            LawId::TaskAdaptiveIdc => "task_adaptive_idc",
            LawId::TaskPassivity => "task_passivity",
            LawId::TaskRobustPassivity => "task_robust_passivity",
            LawId::TaskAdaptivePassivity => "task_adaptive_passivity",
            LawId::CartesianImpedance => "cartesian_impedance",
        }
    }
    pub fn from_u32(v: u32) -> Option<LawId> {
        Self::ALL.into_iter().find(|l| *l as u32 == v)
    }
    pub fn from_name(s: &str) -> Option<LawId> {
        Self::ALL.into_iter().find(|l| l.name() == s)
    }
}

/// What a law sees each tick: the measured state and the desired trajectory at the same time.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<const N: usize> {
    /// Trajectory time in seconds.
    pub t: f64,
    pub q: VecN<N>,
    pub qd: VecN<N>,
    pub desired: Desired<N>,
}

impl<const N: usize> LawInput<N> {
    /// q~ = q - q_d
    pub fn q_err(&self) -> VecN<N> {
        self.q - self.desired.q
    }
    /// q~' = q' - q'_d
    pub fn qd_err(&self) -> VecN<N> {
        self.qd - self.desired.qd
    }
}

/// What a law returns each tick.
#[derive(Debug, Clone, Copy)]
pub struct LawOutput<const N: usize> {
    pub tau: VecN<N>,
    /// Composite error s = q~' + Lambda q~ (Lambda = 0, i.e. s = q~', for laws without one).
    pub s: VecN<N>,
}

/// A control law. `compute` runs once per tick on the real-time thread: it must not allocate,
/// lock, log or block.
pub trait ControlLaw<const N: usize>: Send {
    fn id(&self) -> LawId;
    /// `dt` is the real elapsed time since the previous tick (0 on the first): adaptive laws
    /// integrate their update over it, not over the nominal period.
    fn compute(&mut self, input: &LawInput<N>, dt: f64) -> LawOutput<N>;
    /// Current parameter estimates theta^ (empty for non-adaptive laws).
    fn estimates(&self) -> &[f64] {
        &[]
    }
    /// Names of the entries of `estimates`.
    fn estimate_names(&self) -> &[&'static str] {
        &[]
    }
    /// Called once per tick after `compute` with the law's own torque `asked`, the torque
    /// actually sent after the controller's output limits `applied`, and whether the plant
    /// reported saturation (TORQUE_SATURATED). The main signal is `asked != applied`: the
    /// controller enforces the tighter of its own and the plant's limits, so it sees a clip in
    /// the same tick; the plant's flag (from its last state in the controller node, one tick
    /// late) is an extra one for a plant that saturates below what it announced. Adaptive laws
    /// undo this tick's update on either (see [`SaturationGate`]); the default does nothing.
    /// Allocation-free.
    fn saturated(&mut self, _asked: &VecN<N>, _applied: &VecN<N>, _plant_saturated: bool) {}
    /// A fault of the law's own at the last `compute` (a task-space law near a singularity):
    /// its torque must not be sent; the guard enters the safe state with this reason.
    fn fault(&self) -> Option<LawFault> {
        None
    }
    /// A task-space law's task state of the last `compute` (x, x', J, M_x, ...), for the
    /// recorder; `None` for joint-space laws.
    fn task_state(&self) -> Option<&crate::task::TaskState> {
        None
    }
}

/// Why a law's last output is unusable, with the measure that tripped and its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawFault {
    pub reason: &'static str,
    pub measure: f64,
    pub threshold: f64,
}

/// Diagonal gain matrix from per-joint values.
pub fn diag<const N: usize>(v: &VecN<N>) -> MatN<N> {
    MatN::<N>::from_diagonal(v)
}

#[cfg(test)]
pub(crate) mod closed_loop;
#[cfg(test)]
mod drift_tests;
#[cfg(test)]
mod saturation_tests;
#[cfg(test)]
pub(crate) mod test_support;

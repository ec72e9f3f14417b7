//! One instance as its controller describes it (the registry entry): what iceoryx2's node and
//! service listing cannot say (law, arm, joint and parameter names). Plain data, so remote tools
//! read it from a gateway without linking the shared-memory transport.

use serde::{Deserialize, Serialize};

/// One instance, as its controller describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InstanceInfo {
    pub instance: String,
    /// The controller's process id.
    pub pid: u32,
    /// When the controller started, seconds since the Unix epoch.
    pub started_unix_s: f64,
    pub scenario_name: String,
    /// The scenario file, as given to the controller.
    pub scenario_file: String,
    /// Where the controller writes trace.csv and summary.json (none: statistics only).
    pub run_dir: Option<String>,
    /// Control law name (`arm_core::law::LawId::name`).
    pub law: String,
    /// Arm model name.
    pub arm: String,
    pub dof: usize,
    pub rate_hz: f64,
    /// "lockstep" or "realtime".
    pub mode: String,
    /// The arm's joint names (URDF or scenario order).
    pub joint_names: Vec<String>,
    /// Names of the parameters in `ControllerStatus::theta_hat` (the law's estimates, in order).
    pub param_names: Vec<String>,
    /// The simulated plant's values of those parameters where the scenario knows them (empty
    /// when it does not, e.g. a hardware bridge).
    pub param_truth: Vec<f64>,
    /// Task-space laws: the names of the task coordinates (`ControllerStatus::q_err` is then x~);
    /// empty for joint-space laws.
    pub task_names: Vec<String>,
}

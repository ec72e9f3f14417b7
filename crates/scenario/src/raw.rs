//! The scenario file as written: serde structures that reject unknown keys. Values that get
//! checked after parsing carry their span so errors can point at them.

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: Option<String>,
    pub description: Option<String>,
    #[serde(default)]
    pub run: RawRun,
    pub arm: RawArm,
    #[serde(default)]
    pub plant: RawPlant,
    pub controller: RawController,
    pub trajectory: RawTrajectory,
    #[serde(default)]
    pub realtime: RawRealtime,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRun {
    pub rate_hz: Option<Spanned<f64>>,
    pub duration_s: Option<Spanned<f64>>,
    pub status_rate_hz: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawArm {
    pub model: Spanned<String>,
    /// Link lengths of the Lewis arm, m.
    pub a1: Option<Spanned<f64>>,
    pub a2: Option<Spanned<f64>>,
    /// Gravitational acceleration, m/s^2.
    pub gravity: Option<Spanned<f64>>,
}

pub type ParamTable = Spanned<BTreeMap<String, Spanned<f64>>>;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    pub theta: Option<ParamTable>,
    pub q0: Option<Spanned<Vec<f64>>>,
    pub qd0: Option<Spanned<Vec<f64>>>,
    pub substeps: Option<Spanned<i64>>,
    pub torque_limit: Option<Spanned<Gain>>,
    pub command_timeout_ms: Option<Spanned<f64>>,
}

/// A gain or limit: one number for every joint (or parameter), or one per joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Gain {
    Scalar(f64),
    PerAxis(Vec<f64>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub law: Spanned<String>,
    /// The controller's model parameters / initial estimates theta^(0), by name.
    pub theta: Option<ParamTable>,
    /// Alternative to `theta`: the plant's true parameters times this factor.
    pub theta_scale: Option<Spanned<f64>>,
    pub kp: Option<Spanned<Gain>>,
    pub kd: Option<Spanned<Gain>>,
    pub lambda: Option<Spanned<Gain>>,
    pub gamma: Option<Spanned<Gain>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrajectory {
    pub kind: Spanned<String>,
    pub q: Option<Spanned<Vec<f64>>>,
    pub amplitude: Option<Spanned<Vec<f64>>>,
    pub omega_rad_s: Option<Spanned<Vec<f64>>>,
    pub phase_rad: Option<Spanned<Vec<f64>>>,
    pub offset: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRealtime {
    /// SCHED_FIFO priority 1..=99 for the controller loop; absent = normal scheduling.
    pub fifo_priority: Option<Spanned<i64>>,
    /// CPUs the controller loop may run on; absent = any.
    pub cpu_affinity: Option<Spanned<Vec<i64>>>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) before the loop starts.
    pub lock_memory: Option<bool>,
    /// The controller ticks this long after the plant's state stamp (phase-locked to the
    /// plant), us.
    pub phase_after_state_us: Option<Spanned<f64>>,
}

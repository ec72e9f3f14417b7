//! Supervision requests and their outcome, as plain data: the local control service
//! (`armctl stop --instance NAME`, answered by the controller off its hot path) and the
//! gateway's remote `control` queryable (`armctl stop --zenoh ...`) report the same
//! [`ControlOutcome`].

use serde::{Deserialize, Serialize};

/// What a supervisor asks of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlCommand {
    /// Enter the safe state now (latched: SafeReason "operator stop") and stay there.
    Stop,
    /// Leave an operator stop (local only; nothing remote can resume a loop).
    Resume,
    /// Change nothing; answer with the state.
    Query,
}

/// Where a request came from (the controller logs it with the event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    Local,
    /// Through a gateway, from another host.
    Remote,
}

/// The controller's answer: whether it did what was asked and the state it is in after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlOutcome {
    pub instance: String,
    pub command: ControlCommand,
    /// The request was carried out (a stop of a controller already stopped is accepted).
    pub accepted: bool,
    /// Why not, or what happened, in words.
    pub message: String,
    /// The controller is in its safe state after the request.
    pub safe: bool,
    /// Its safe reason's name (`arm_core::safety::SafeReason::name`) when safe.
    pub safe_reason: Option<String>,
    /// The controller's trajectory time when it answered, s.
    pub t: f64,
}

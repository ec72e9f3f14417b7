//! The controller's protections in summary.json: counters and the first events.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A guard event (safe state entered or left, a state rejected, the plant restarted or
/// changed, the law's own fault).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// CLOCK_MONOTONIC, ns.
    pub at_ns: u64,
    /// Trajectory time (the trace's `t`), s.
    pub t: f64,
    /// "safe", "resumed", "rejected", "plant_restarted", "plant_changed", "plant_invalid",
    /// "plant_restored", "law_fault".
    pub kind: String,
    pub detail: String,
}

/// Counters of the protections, for summary.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetyReport {
    pub entered_safe: u64,
    /// Entries into the safe state per reason.
    pub reasons: BTreeMap<String, u64>,
    pub safe_ticks: u64,
    pub rejected_states: u64,
    pub stale_faults: u64,
    pub torque_clipped_ticks: u64,
    pub torque_rate_clipped_ticks: u64,
    /// States the plant flagged TORQUE_SATURATED (it clipped the applied torque).
    pub saturated_plant_steps: u64,
    /// Commands the plant rejected (its last PlantTiming report).
    pub rejected_commands: u64,
    pub plant_restarts: u64,
    /// Times the plant's announcement changed from the accepted one or became invalid.
    pub plant_changes: u64,
    /// The torque limit the controller enforced: per joint, the tighter of the scenario's
    /// `safety.tau_max` and the plant's announced `tau_max`, N m.
    pub tau_max_nm: Vec<f64>,
    pub events_dropped: u64,
    /// "normal" or the reason of the safe state at the end.
    pub final_state: String,
    /// How long the safe state at the end had lasted, s (0 when normal).
    pub final_safe_s: f64,
    /// The safe state at the end would not have ended by itself: a latching fault (estimates,
    /// non-finite torque), a held one (the plant's announcement), or `resume = "never"`.
    pub final_safe_latched: bool,
    /// The first events of the run (at most 1000).
    pub events: Vec<Event>,
}

impl SafetyReport {
    /// Whether anything happened that a person should see in the printed summary.
    pub fn eventful(&self) -> bool {
        self.entered_safe
            + self.rejected_states
            + self.torque_clipped_ticks
            + self.torque_rate_clipped_ticks
            + self.saturated_plant_steps
            + self.rejected_commands
            + self.plant_restarts
            + self.plant_changes
            > 0
            || self.final_state != "normal"
    }
}

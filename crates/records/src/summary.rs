//! summary.json: what a run did, in numbers. [`Summary`] is the controller's own; [`Recovered`]
//! is what `armctl run` writes from the trace of a controller that died (the fields they share
//! have the same names and meaning).

use crate::json::{f64_or_nan, vec_or_nan};
use crate::rt::{RtReport, StallReport};
use crate::safety::SafetyReport;
use serde::{Deserialize, Serialize};

/// What the tracking error is over.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// q~ per joint (rad or m).
    #[default]
    Joint,
    /// x~ per task coordinate of a task-space law (m, or rad for an angle).
    Task,
}

/// Tracking statistics over the whole run; the tail is the last 20 % of its duration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub samples: u64,
    pub space: Space,
    #[serde(deserialize_with = "vec_or_nan")]
    pub rms_rad: Vec<f64>,
    #[serde(deserialize_with = "vec_or_nan")]
    pub tail_max_abs_rad: Vec<f64>,
    #[serde(deserialize_with = "vec_or_nan")]
    pub max_abs_rad: Vec<f64>,
    pub tail_start_s: f64,
    /// True when the run completed: the tail is exactly the last 20 % of the planned duration;
    /// false: the last 20 % of what ran, to 100 ms.
    pub tail_exact: bool,
    #[serde(deserialize_with = "vec_or_nan")]
    pub tau_peak_nm: Vec<f64>,
    #[serde(deserialize_with = "vec_or_nan")]
    pub tau_rms_nm: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Estimates {
    /// True for adaptive laws (the values evolve); false: the fixed model of the law.
    pub adaptive: bool,
    pub names: Vec<String>,
    #[serde(deserialize_with = "vec_or_nan")]
    pub initial: Vec<f64>,
    #[serde(rename = "final", deserialize_with = "vec_or_nan")]
    pub final_: Vec<f64>,
    /// The simulated plant's parameters from the scenario (what the estimates should reach).
    #[serde(rename = "true", deserialize_with = "vec_or_nan")]
    pub truth: Vec<f64>,
}

/// Percentiles in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MicrosSummary {
    pub count: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub mean: f64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
}

impl MicrosSummary {
    /// From nanoseconds: count, mean, then p50, p90, p99, p99.9, p99.99 and max.
    pub fn from_ns(count: u64, mean_ns: f64, [p50, p90, p99, p999, p9999, max]: [u64; 6]) -> Self {
        let us = |v: u64| v as f64 / 1e3;
        Self {
            count,
            mean: mean_ns / 1e3,
            p50: us(p50),
            p90: us(p90),
            p99: us(p99),
            p999: us(p999),
            p9999: us(p9999),
            max: us(max),
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub lateness_us: MicrosSummary,
    pub compute_us: MicrosSummary,
    pub state_age_us: MicrosSummary,
    /// Cost of publishing status and timing, on the ticks that do (not in compute_us).
    pub status_publish_us: MicrosSummary,
    /// Time between consecutive ticks.
    pub period_us: MicrosSummary,
    /// From the plant's last PlantTiming: state stamp -> command sent.
    pub plant_sensor_to_command_us: Option<MicrosSummary>,
    /// From the plant's last PlantTiming: state stamp -> command picked up by the plant.
    pub plant_sensor_to_actuation_us: Option<MicrosSummary>,
    pub plant_lateness_us: Option<MicrosSummary>,
    /// Where the tick's time went, phase by phase (`controller-node --profile` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick_phases_us: Option<TickPhases>,
}

/// The tick's phases in the order they run, each from the end of the previous one; the first
/// starts at the wake-up. A phase the run never reached is absent (lockstep has no `notify`:
/// its notify is in `publish`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TickPhases {
    pub receive_us: Option<MicrosSummary>,
    pub validate_us: Option<MicrosSummary>,
    pub law_us: Option<MicrosSummary>,
    pub guard_us: Option<MicrosSummary>,
    pub publish_us: Option<MicrosSummary>,
    pub notify_us: Option<MicrosSummary>,
    pub after_us: Option<MicrosSummary>,
}

/// The controller's summary.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub scenario_file: String,
    pub controller: String,
    pub plant: String,
    pub mode: String,
    pub instance: String,
    /// Trajectory time covered, s (simulated in lockstep).
    pub duration_s: f64,
    pub wall_time_s: f64,
    /// duration_s / wall_time_s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_vs_realtime: f64,
    pub rate_hz: f64,
    pub ticks: u64,
    pub missed_ticks: u64,
    pub stale_ticks: u64,
    pub rejected_states: u64,
    pub trace_records_dropped: u64,
    pub tracking: Tracking,
    pub estimates: Estimates,
    pub timing: Timing,
    pub preflight: RtReport,
    /// "timer", "plant" or "lockstep".
    pub clock: String,
    pub wait: String,
    /// Missed periods split into machine stalls and own overruns (real time).
    pub stalls: Option<StallReport>,
    /// Safe-state transitions, rejections, clipping.
    pub safety: SafetyReport,
    /// Why the run ended: "duration", "end_of_run" (plant said so), "signal" or "fault".
    pub ended_by: String,
    /// One line: the fault that ended the run or left it in the safe state (then the process
    /// exits 1); none for a run that ended normally.
    pub fault: Option<String>,
}

impl Summary {
    pub fn one_line(&self) -> String {
        format!(
            "controller done ({}, {}): {} ticks, {} missed, tail max {} = {:?}, lateness p99 {:.1} us",
            self.controller,
            self.mode,
            self.ticks,
            self.missed_ticks,
            match self.tracking.space {
                Space::Task => "|x~| (m|rad)",
                Space::Joint => "|q~| (rad)",
            },
            self.tracking.tail_max_abs_rad,
            self.timing.lateness_us.p99
        )
    }
}

/// summary.json written by `armctl run` from the trace a dead controller left. What only the
/// controller knew (timing of the plant, preflight, safety events) is absent, and `recovered`
/// says so.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Recovered {
    pub scenario: String,
    pub scenario_file: String,
    pub controller: String,
    pub plant: String,
    pub mode: String,
    pub instance: String,
    pub duration_s: f64,
    pub wall_time_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_vs_realtime: f64,
    pub rate_hz: f64,
    /// Rows of trace.csv (every tick that reached the OS before the controller died).
    pub ticks: u64,
    /// Periods skipped, from gaps in the trace's `t`.
    pub missed_ticks: u64,
    pub stale_ticks: u64,
    pub rejected_states: u64,
    /// Gaps in the trace's consecutive `seq` column.
    pub trace_records_dropped: u64,
    pub tracking: Tracking,
    pub estimates: Estimates,
    pub timing: RecoveredTiming,
    pub clock: String,
    pub wait: String,
    /// Counters from the trace's `flags` column; no events (the controller kept them).
    pub safety: SafetyReport,
    pub ended_by: String,
    /// The controller died: the one-line reason (as [`Summary::fault`]).
    pub fault: Option<String>,
    /// Who wrote this file and from what.
    pub recovered: String,
    /// Bytes of a partial last row cut off trace.csv / timing.csv (a write cut by the kill).
    pub partial_row_bytes_removed: u64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecoveredTiming {
    pub lateness_us: MicrosSummary,
    pub compute_us: MicrosSummary,
    pub state_age_us: MicrosSummary,
}

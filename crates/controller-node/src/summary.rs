//! summary.json: what a run did, in numbers.

use crate::guard::SafetyReport;
use crate::recorder::Tracking;
use crate::timing::MicrosSummary;
use serde::Serialize;
use transport::rt::RtReport;
use transport::stall::StallReport;

#[derive(Debug, Clone, Serialize)]
pub struct Estimates {
    /// True for adaptive laws (the values evolve); false: the fixed model of the law.
    pub adaptive: bool,
    pub names: Vec<String>,
    pub initial: Vec<f64>,
    #[serde(rename = "final")]
    pub final_: Vec<f64>,
    /// The simulated plant's parameters from the scenario (what the estimates should reach).
    #[serde(rename = "true")]
    pub truth: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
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
}

#[derive(Debug, Clone, Serialize)]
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
            "controller done ({}, {}): {} ticks, {} missed, tail max |q~| = {:?} rad, lateness p99 {:.1} us",
            self.controller,
            self.mode,
            self.ticks,
            self.missed_ticks,
            self.tracking.tail_max_abs_rad,
            self.timing.lateness_us.p99
        )
    }
}

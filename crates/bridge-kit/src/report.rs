//! The handshake (PlantInfo) and the plant's timing report (PlantTiming).

use arm_core::stats::Histogram;
use msgs::{PlantInfo, PlantTiming, TorqueCommand};
use transport::wire::latency_summary as summary;

/// States between two PlantTiming reports (with PlantInfo re-announced): 50 Hz at 1 kHz.
pub const REPORT_EVERY: u64 = msgs::ANNOUNCE_EVERY_STATES;

/// What the plant announces: its description's arm, rate and command timeout, so a controller
/// can refuse a plant that is not the arm it was configured for, and its torque limit
/// `plant.torque_limit` (the torque at which it saturates; +inf where none is given).
/// A simulator has no velocity or position limits: those are announced as none.
pub fn plant_info(s: &scenario::PlantDescription, lockstep: bool) -> PlantInfo {
    PlantInfo::unlimited(
        s.arm.name(),
        s.dof(),
        s.rate_hz,
        (s.plant.command_timeout_s * 1e9) as u64,
        lockstep,
    )
    .with_torque_limits(&s.plant.torque_limit)
}

/// Counters and latency histograms of a plant's loop (allocation-free).
#[derive(Default, Clone)]
pub struct PlantStats {
    pub states: u64,
    pub commands: u64,
    /// State stamp -> the command answering it was sent (the command's stamp).
    pub sensor_to_command: Histogram,
    /// State stamp -> the plant took the command (sensor-to-actuation).
    pub sensor_to_actuation: Histogram,
    /// The plant's own wake-up lateness (for a bridge: how late the device's state arrived).
    pub lateness: Histogram,
}

impl PlantStats {
    /// A valid command was taken at `taken_ns`.
    #[inline]
    pub fn command_taken(&mut self, c: &TorqueCommand, taken_ns: u64) {
        self.commands += 1;
        self.sensor_to_command
            .record(c.stamp_ns.saturating_sub(c.state_stamp_ns));
        self.sensor_to_actuation
            .record(taken_ns.saturating_sub(c.state_stamp_ns));
    }

    /// The report as published.
    pub fn timing(&self, seq: u64, stamp_ns: u64, rejected: u64, timeout_periods: u64) -> PlantTiming {
        PlantTiming {
            seq,
            stamp_ns,
            states: self.states,
            commands: self.commands,
            rejected_commands: rejected,
            timeout_periods,
            sensor_to_command: summary(self.sensor_to_command.percentiles()),
            sensor_to_actuation: summary(self.sensor_to_actuation.percentiles()),
            lateness: summary(self.lateness.percentiles()),
        }
    }

    /// One human line for the end of a run.
    pub fn line(&self) -> String {
        let (a, l) = (self.sensor_to_actuation.percentiles(), self.lateness.percentiles());
        format!(
            "sensor-to-actuation p50 {:.1} us, p99 {:.1} us, max {:.1} us; lateness p99 {:.1} us",
            a.p50 as f64 / 1e3,
            a.p99 as f64 / 1e3,
            a.max as f64 / 1e3,
            l.p99 as f64 / 1e3
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lewis() -> scenario::PlantDescription {
        let f = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_pd.toml");
        scenario::load_plant_of_scenario(&f).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_announcement_carries_the_plants_torque_limit_and_validates() {
        let mut s = lewis();
        s.plant.torque_limit = vec![100.0, 40.0];
        let p = plant_info(&s, true);
        assert_eq!(p.validate(), Ok(()));
        assert_eq!((p.dof, p.rate_hz, p.model_name(), p.lockstep), (2, 1000.0, "lewis", 1));
        assert_eq!(p.command_timeout_ns, 5_000_000);
        assert_eq!(p.tau_max[..3], [100.0, 40.0, 0.0]);
        assert_eq!(p.qd_max[..3], [f64::INFINITY, f64::INFINITY, 0.0]);
        assert_eq!(p.q_min[..2], [f64::NEG_INFINITY; 2]);
        // Without plant.torque_limit the simulator knows no limit: +inf, still valid.
        s.plant.torque_limit = vec![f64::INFINITY; 2];
        let p = plant_info(&s, false);
        assert_eq!(p.validate(), Ok(()));
        assert_eq!(p.tau_max[..2], [f64::INFINITY; 2]);
    }

    #[test]
    fn a_taken_command_is_counted_and_timed() {
        let mut s = PlantStats::default();
        let c = TorqueCommand {
            stamp_ns: 1_300,
            state_stamp_ns: 1_000,
            ..Default::default()
        };
        s.command_taken(&c, 1_500);
        let t = s.timing(3, 9, 2, 1);
        assert_eq!(
            (t.seq, t.stamp_ns, t.commands, t.rejected_commands, t.timeout_periods),
            (3, 9, 1, 2, 1)
        );
        assert_eq!(t.sensor_to_command.max_ns, 300);
        assert_eq!(t.sensor_to_actuation.max_ns, 500);
    }
}

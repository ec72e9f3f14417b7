//! Loop statistics recorded on the real-time thread (allocation-free histograms) and their
//! wire / JSON forms.

use arm_core::stats::{Histogram, Percentiles};
use msgs::{LatencySummary, LoopTiming};
use transport::wire::latency_summary as summary;

#[derive(Debug, Default)]
pub struct LoopStats {
    pub lateness: Histogram,
    pub compute: Histogram,
    pub state_age: Histogram,
    /// Time spent publishing ControllerStatus + LoopTiming on the ticks that do.
    pub status_publish: Histogram,
    /// Time between consecutive ticks.
    pub period: Histogram,
    pub ticks: u64,
    pub missed: u64,
    pub stale: u64,
    pub rejected_states: u64,
}

/// Percentiles in microseconds, as summary.json holds them.
pub use records::MicrosSummary;

/// A histogram's percentiles (ns) in microseconds.
pub fn micros(p: Percentiles) -> MicrosSummary {
    MicrosSummary::from_ns(p.count, p.mean, [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max])
}

/// A wire latency summary (ns) in microseconds.
pub fn micros_wire(l: LatencySummary) -> MicrosSummary {
    MicrosSummary::from_ns(
        l.count,
        l.mean_ns,
        [l.p50_ns, l.p90_ns, l.p99_ns, l.p999_ns, l.p9999_ns, l.max_ns],
    )
}

impl LoopStats {
    pub fn to_wire(&self, seq: u64, stamp_ns: u64, period_ns: u64, lockstep: bool) -> LoopTiming {
        LoopTiming {
            seq,
            stamp_ns,
            period_ns,
            ticks: self.ticks,
            missed_ticks: self.missed,
            stale_ticks: self.stale,
            lateness: summary(self.lateness.percentiles()),
            compute: summary(self.compute.percentiles()),
            state_age: summary(self.state_age.percentiles()),
            period: summary(self.period.percentiles()),
            lockstep: u32::from(lockstep),
            _reserved: 0,
        }
    }
}

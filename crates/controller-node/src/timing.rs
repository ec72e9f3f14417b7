//! Loop statistics recorded on the real-time thread (allocation-free histograms) and their
//! wire / JSON forms.

use arm_core::stats::{Histogram, Percentiles};
use msgs::{LatencySummary, LoopTiming};
use serde::Serialize;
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

/// Percentiles in microseconds, as written to summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct MicrosSummary {
    pub count: u64,
    pub mean: f64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
}

impl From<LatencySummary> for MicrosSummary {
    fn from(l: LatencySummary) -> Self {
        let us = |v: u64| v as f64 / 1e3;
        Self {
            count: l.count,
            mean: l.mean_ns / 1e3,
            p50: us(l.p50_ns),
            p90: us(l.p90_ns),
            p99: us(l.p99_ns),
            p999: us(l.p999_ns),
            p9999: us(l.p9999_ns),
            max: us(l.max_ns),
        }
    }
}

impl From<Percentiles> for MicrosSummary {
    fn from(p: Percentiles) -> Self {
        let us = |v: u64| v as f64 / 1e3;
        Self {
            count: p.count,
            mean: p.mean / 1e3,
            p50: us(p.p50),
            p90: us(p.p90),
            p99: us(p.p99),
            p999: us(p.p999),
            p9999: us(p.p9999),
            max: us(p.max),
        }
    }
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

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

/// A phase of the tick, in the order the tick runs them.
#[derive(Debug, Clone, Copy)]
pub enum Phase {
    /// Wake-up to the newest state taken from the subscriber's queue.
    Receive,
    /// The state's checks (finite, monotonic stamp, limits).
    Validate,
    /// The trajectory's desired state and the law.
    Law,
    /// The guard's command (output limits, safe action) and the command message.
    Guard,
    /// Loan, write and send of the command (lockstep: with its notify).
    Publish,
    /// The command's notify (real time; in lockstep it is in `Publish`).
    Notify,
    /// After the send, off the critical path: the saturation-aware adaptation update, the
    /// statistics and the trace push.
    After,
}

const PHASES: usize = 7;

/// Where the tick's time goes (`--profile`): one histogram per [`Phase`], each the time from
/// the end of the previous phase. Costs one clock read (~10 ns) per phase; off by default.
#[derive(Debug, Default)]
pub struct TickProfile {
    mark: u64,
    h: [Histogram; PHASES],
}

impl TickProfile {
    /// Start of a tick (its wake-up).
    #[inline]
    pub fn start(&mut self, t_ns: u64) {
        self.mark = t_ns;
    }

    /// `p` ends now.
    #[inline]
    pub fn lap(&mut self, p: Phase) {
        let t = transport::clock::now_ns();
        self.h[p as usize].record(t.saturating_sub(self.mark));
        self.mark = t;
    }

    /// summary.json's `timing.tick_phases_us`.
    pub fn summary(&self) -> records::TickPhases {
        let m = |p: Phase| {
            let h = &self.h[p as usize];
            (h.count() > 0).then(|| micros(h.percentiles()))
        };
        records::TickPhases {
            receive_us: m(Phase::Receive),
            validate_us: m(Phase::Validate),
            law_us: m(Phase::Law),
            guard_us: m(Phase::Guard),
            publish_us: m(Phase::Publish),
            notify_us: m(Phase::Notify),
            after_us: m(Phase::After),
        }
    }
}

//! Conversions between the core's statistics and the wire types.

use arm_core::stats::Percentiles;
use msgs::LatencySummary;

/// A histogram summary on the wire (ns).
pub fn latency_summary(p: Percentiles) -> LatencySummary {
    LatencySummary {
        count: p.count,
        p50_ns: p.p50,
        p90_ns: p.p90,
        p99_ns: p.p99,
        p999_ns: p.p999,
        p9999_ns: p.p9999,
        max_ns: p.max,
        mean_ns: p.mean,
    }
}

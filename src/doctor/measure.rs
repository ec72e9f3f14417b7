//! The measured loop of `armctl doctor`: the controller's own schedule (absolute deadlines,
//! blocking wait) at the requested rate on a thread with the requested real-time settings,
//! beside the stall watch that tells machine stalls from the loop's own lateness.

use super::checks::{LoopResult, Request};
use anyhow::{anyhow, Result};
use arm_core::stats::Histogram;
use transport::clock::{now_ns, Schedule};
use transport::ipc::WaitStrategy;
use transport::rt::{apply_to_current_thread, RtRequest};
use transport::stall::{MissLog, StallWatch};

pub fn run(req: &Request, seconds: f64) -> Result<LoopResult> {
    if !(req.rate_hz.is_finite() && req.rate_hz > 0.0) {
        return Err(anyhow!("rate {} Hz", req.rate_hz));
    }
    let period = (1e9 / req.rate_hz) as u64;
    let rt = RtRequest {
        fifo_priority: req.fifo_priority,
        cpus: req.cpus.clone(),
        lock_memory: req.lock_memory,
    };
    let (rate_hz, ticks_wanted) = (req.rate_hz, (seconds * req.rate_hz).round() as u64);
    let watch = StallWatch::start(2 * period)?;
    let t = std::thread::Builder::new().name("doctor-loop".into()).spawn(move || {
        let report = apply_to_current_thread(&rt);
        let mut late = Histogram::new();
        let mut misses = MissLog::with_capacity(4096);
        let (mut ticks, mut missed) = (0u64, 0u64);
        let mut sched = Schedule::starting_at(now_ns() + period, period);
        while ticks < ticks_wanted {
            let w = sched.wait_with(WaitStrategy::Block);
            late.record(w.now_ns.saturating_sub(w.deadline_ns));
            if w.missed > 0 {
                misses.record(w.deadline_ns - w.missed * period, w.now_ns, w.missed);
                missed += w.missed;
            }
            ticks += 1 + w.missed;
        }
        let policy = match report.priority {
            0 => report.policy.clone(),
            p => format!("{} {p}", report.policy),
        };
        (late, misses, missed, ticks, policy)
    })?;
    let (late, misses, missed, ticks, policy) = t.join().map_err(|_| anyhow!("the loop thread panicked"))?;
    let stalls = misses.classify(&watch.finish(), period);
    let p = late.percentiles();
    Ok(LoopResult {
        rate_hz,
        seconds,
        ticks,
        p99_ns: p.p99,
        max_ns: p.max,
        missed,
        stalls,
        policy,
    })
}

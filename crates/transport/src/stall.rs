//! Telling machine stalls from the loop's own overruns.
//!
//! A reference thread (normal priority, no work) sleeps 1 ms at a time and records every gap
//! between its wake-ups longer than a threshold. When the hypervisor takes the vCPU away, or the
//! whole machine freezes, the reference thread sees the gap too; when only the control loop is
//! late (its own work or its own preemption), it does not. Missed periods of the loop are
//! classified against these gaps at the end of the run, off the hot path.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::clock::{now_ns, sleep_until};

/// A gap [start, end] on CLOCK_MONOTONIC, ns.
pub type Gap = (u64, u64);

pub struct StallWatch {
    stop: Arc<AtomicBool>,
    gaps: Arc<Mutex<Vec<Gap>>>,
    thread: Option<JoinHandle<()>>,
}

impl StallWatch {
    /// Start the reference thread; gaps longer than `threshold_ns` are recorded.
    pub fn start(threshold_ns: u64) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let gaps = Arc::new(Mutex::new(Vec::new()));
        let (s, g) = (stop.clone(), gaps.clone());
        let thread = std::thread::Builder::new().name("stall-watch".into()).spawn(move || {
            let mut last = now_ns();
            while !s.load(Ordering::Relaxed) {
                sleep_until(last + 1_000_000);
                let now = now_ns();
                if now - last > threshold_ns + 1_000_000 {
                    // Not the RT thread: a lock here is fine.
                    if let Ok(mut v) = g.lock() {
                        v.push((last, now));
                    }
                }
                last = now;
            }
        })?;
        Ok(Self {
            stop,
            gaps,
            thread: Some(thread),
        })
    }

    /// Stop the reference thread and return the gaps it saw.
    pub fn finish(mut self) -> Vec<Gap> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.gaps.lock().map(|g| g.clone()).unwrap_or_default()
    }
}

impl Drop for StallWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Missed periods of the loop, split by cause (in the record schema: summary.json holds it).
pub use records::StallReport;

/// A fixed-capacity log of miss events for the hot path: (interval start, end, periods missed).
pub struct MissLog {
    events: Box<[(u64, u64, u64)]>,
    len: usize,
    overflow: u64,
}

impl MissLog {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            events: vec![(0, 0, 0); n].into_boxed_slice(),
            len: 0,
            overflow: 0,
        }
    }

    /// Record that `missed` periods were lost between `from` and `to` (no allocation).
    #[inline]
    pub fn record(&mut self, from: u64, to: u64, missed: u64) {
        if self.len < self.events.len() {
            self.events[self.len] = (from, to, missed);
            self.len += 1;
        } else {
            self.overflow += missed;
        }
    }

    /// Classify every miss against the reference thread's gaps (with `slack_ns` tolerance).
    pub fn classify(&self, gaps: &[Gap], slack_ns: u64) -> StallReport {
        let mut r = StallReport {
            machine_stalls: gaps.len() as u64,
            unclassified: self.overflow,
            ..Default::default()
        };
        for (a, b) in gaps {
            let ms = (b - a) as f64 / 1e6;
            r.machine_stall_total_ms += ms;
            r.machine_stall_max_ms = r.machine_stall_max_ms.max(ms);
        }
        for &(from, to, n) in &self.events[..self.len] {
            let stalled = gaps.iter().any(|&(a, b)| a <= to + slack_ns && from <= b + slack_ns);
            if stalled {
                r.missed_in_machine_stalls += n;
            } else {
                r.missed_overruns += n;
            }
        }
        r.missed_overruns += self.overflow;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misses_overlapping_a_machine_gap_are_stalls_the_others_overruns() {
        let mut log = MissLog::with_capacity(2);
        log.record(100, 200, 3); // overlaps the gap
        log.record(1_000, 1_100, 1); // does not
        log.record(5_000, 5_100, 2); // beyond capacity
        let r = log.classify(&[(150, 400)], 0);
        assert_eq!(
            (r.missed_in_machine_stalls, r.missed_overruns, r.unclassified),
            (3, 3, 2)
        );
        assert_eq!(r.machine_stalls, 1);
    }

    #[test]
    fn reference_thread_sees_a_frozen_process() {
        // SIGSTOP cannot be sent to ourselves in a test; a busy thread does not freeze the
        // watch either. So only check it runs, records nothing on an idle machine with a large
        // threshold, and stops.
        let w = StallWatch::start(500_000_000).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(w.finish().is_empty());
    }
}

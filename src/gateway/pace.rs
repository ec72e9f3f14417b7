//! When the drain thread wakes. It polls (a listener on the instance's streams would cost every
//! publisher a syscall per sample, on the loop's own path), every [`super::forward`] `POLL`
//! while nothing comes. The controller's status comes at a fixed rate, phase-locked to its
//! timer, so its next one is predictable from the last two stamps: shortly before it is due the
//! drain polls finely until it arrives, and a remote viewer gets the status a poll period
//! sooner, for a few extra wake-ups per status period.

/// Wake this long before a status is due.
const LEAD_NS: u64 = 100_000;
/// Poll period while a status is due.
const FINE_NS: u64 = 100_000;
/// A status stamped further than this from our clock is not on it (lockstep: simulated time).
const SAME_CLOCK_NS: u64 = 1_000_000_000;

/// Stamps kept for the prediction (8 status periods: 160 ms at the default 50 Hz).
const KEEP: usize = 8;

#[derive(Debug, Default, Clone, Copy)]
pub struct Pace {
    stamps: [u64; KEEP],
    n: usize,
}

impl Pace {
    /// A status stamped `stamp_ns` arrived at `now_ns` (both CLOCK_MONOTONIC in real time).
    pub fn saw_status(&mut self, stamp_ns: u64, now_ns: u64) {
        let last = self.n.checked_sub(1).map(|k| self.stamps[k % KEEP]);
        // Lockstep (simulated-time stamps), a retransmit, a run that paused: start afresh.
        let fresh = now_ns.abs_diff(stamp_ns) > SAME_CLOCK_NS
            || last.is_some_and(|l| stamp_ns <= l || stamp_ns - l > 1_000_000_000);
        if fresh {
            *self = Pace::default();
            if now_ns.abs_diff(stamp_ns) > SAME_CLOCK_NS {
                return;
            }
        }
        self.stamps[self.n % KEEP] = stamp_ns;
        self.n += 1;
    }

    /// The status period (the median of the kept intervals) and when the next status is due:
    /// the earliest phase among the kept stamps projected forward, since a status is never
    /// early (its tick wakes on an absolute deadline) but often late (the wake-up's lateness).
    fn due(&self) -> Option<(u64, u64)> {
        let m = self.n.min(KEEP);
        if m < 3 {
            return None;
        }
        // In arrival order (increasing: see `saw_status`); fixed arrays, no allocation.
        let mut s = [0u64; KEEP];
        for (j, k) in (self.n - m..self.n).enumerate() {
            s[j] = self.stamps[k % KEEP];
        }
        let s = &s[..m];
        let mut d = [0u64; KEEP];
        for j in 1..m {
            d[j - 1] = s[j] - s[j - 1];
        }
        let d = &mut d[..m - 1];
        d.sort_unstable();
        // The lower median: with an even count the shorter interval (a late status lengthens
        // one interval and shortens the next).
        let period = d[(d.len() - 1) / 2];
        if period < 1_000_000 {
            return None;
        }
        let last = s[m - 1];
        let next = s
            .iter()
            // The number of periods from t to the last stamp, rounded: a period estimate a few
            // microseconds long must not project an old stamp onto the last one.
            .map(|t| t + ((last - t) + period / 2) / period * period + period)
            .min()
            .expect("at least three stamps");
        Some((period, next))
    }

    /// When to poll next, as an absolute time: at most `poll_ns` from now; finely while the
    /// next status is due; the plain period once it is more than half a period late (the
    /// controller paused or ended: the next status re-arms the prediction).
    pub fn next_wake(&self, now_ns: u64, poll_ns: u64) -> u64 {
        let plain = now_ns + poll_ns;
        let Some((period, due)) = self.due() else {
            return plain;
        };
        if now_ns + LEAD_NS < due {
            plain.min(due - LEAD_NS)
        } else if now_ns <= due + period / 2 {
            now_ns + FINE_NS.min(poll_ns)
        } else {
            plain
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const MS: u64 = 1_000_000;

    #[test]
    fn the_drain_wakes_just_before_a_status_is_due_and_polls_finely_until_it_comes() {
        let mut p = Pace::default();
        let t0 = 5_000 * MS;
        assert_eq!(p.next_wake(t0, 2 * MS), t0 + 2 * MS, "no status yet: plain polling");
        p.saw_status(t0, t0 + 10_000);
        p.saw_status(t0 + 20 * MS, t0 + 20 * MS + 10_000);
        assert_eq!(
            p.next_wake(t0 + 21 * MS, 2 * MS),
            t0 + 23 * MS,
            "two statuses: no prediction yet"
        );
        // The third is 300 us late (its tick woke late): the phase stays the on-time one.
        p.saw_status(t0 + 40 * MS + 300_000, t0 + 40 * MS + 310_000);
        assert_eq!(p.next_wake(t0 + 41 * MS, 2 * MS), t0 + 43 * MS);
        assert_eq!(p.next_wake(t0 + 59 * MS, 2 * MS), t0 + 60 * MS - LEAD_NS);
        // Due: every 100 us, until half a period late.
        assert_eq!(p.next_wake(t0 + 60 * MS, 2 * MS), t0 + 60 * MS + FINE_NS);
        assert_eq!(p.next_wake(t0 + 69 * MS, 2 * MS), t0 + 69 * MS + FINE_NS);
        assert_eq!(
            p.next_wake(t0 + 71 * MS, 2 * MS),
            t0 + 73 * MS,
            "late: back to plain polling"
        );
    }

    #[test]
    fn a_period_estimate_a_little_long_still_predicts_the_next_status() {
        // Intervals 20.003 ms and 19.997 ms: the lower median is the shorter; then stamps whose
        // span is just under the projected periods must not be taken for the last one.
        let mut p = Pace::default();
        let t0 = 7_000 * MS;
        let st = [
            0,
            20_003_000,
            40_000_000,
            60_003_000,
            80_000_000,
            100_003_000,
            120_000_000,
            139_990_000,
        ];
        for t in st {
            p.saw_status(t0 + t, t0 + t + 10_000);
        }
        let (period, due) = p.due().unwrap();
        assert!((19_980_000..20_010_000).contains(&period), "period {period}");
        assert!((t0 + 159_900_000..t0 + 160_100_000).contains(&due), "due {}", due - t0);
    }

    #[test]
    fn lockstep_stamps_and_retransmits_give_no_prediction() {
        let mut p = Pace::default();
        let now = 900_000 * MS;
        // Simulated-time stamps (lockstep) are far from the monotonic clock.
        p.saw_status(10 * MS, now);
        p.saw_status(20 * MS, now + 10);
        p.saw_status(30 * MS, now + 20);
        assert_eq!(p.next_wake(now + MS, 2 * MS), now + 3 * MS);
        // The same stamp twice is no period.
        p.saw_status(now - 20 * MS, now);
        p.saw_status(now, now);
        p.saw_status(now, now + 5);
        assert_eq!(p.next_wake(now + MS, 2 * MS), now + 3 * MS);
    }
}

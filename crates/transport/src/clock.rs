//! CLOCK_MONOTONIC in nanoseconds: the one clock of the wire contract.

/// Now on CLOCK_MONOTONIC, ns. A vDSO call: no syscall, no allocation.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleep until the absolute CLOCK_MONOTONIC time `deadline_ns` (clock_nanosleep TIMER_ABSTIME:
/// no drift, retried on EINTR).
#[inline]
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let rc =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// How a node waits: for a deadline (real time) or for its peer (lockstep, or a loop clocked by
/// the plant's samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep (clock_nanosleep to an absolute time) or block on the peer's event. Polite; a
    /// blocking cross-core wake-up costs tens of microseconds on a VM.
    Block,
    /// Busy-poll the clock or the queue: about a microsecond, but it burns a core. Opt-in.
    Spin,
    /// Sleep until `spin` before the deadline (or the expected arrival), then spin.
    Hybrid { spin: std::time::Duration },
}

impl std::str::FromStr for WaitStrategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "block" | "sleep" => Ok(Self::Block),
            "spin" => Ok(Self::Spin),
            "hybrid" => Ok(Self::Hybrid {
                spin: std::time::Duration::from_micros(100),
            }),
            other => Err(format!(
                "unknown wait strategy {other:?}: expected sleep (= block), spin or hybrid"
            )),
        }
    }
}

impl WaitStrategy {
    pub fn name(self) -> &'static str {
        match self {
            WaitStrategy::Block => "block",
            WaitStrategy::Spin => "spin",
            WaitStrategy::Hybrid { .. } => "hybrid",
        }
    }
}

/// Wait until the absolute time `deadline_ns` with `strategy`.
#[inline]
pub fn wait_until(strategy: WaitStrategy, deadline_ns: u64) {
    match strategy {
        WaitStrategy::Block => sleep_until(deadline_ns),
        WaitStrategy::Spin => spin_until(deadline_ns),
        WaitStrategy::Hybrid { spin } => {
            sleep_until(deadline_ns.saturating_sub(spin.as_nanos() as u64));
            spin_until(deadline_ns);
        }
    }
}

#[inline]
fn spin_until(deadline_ns: u64) {
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// Fixed-rate schedule on absolute deadlines. A late wake-up never triggers a burst of
/// catch-up ticks: the most recent deadline that is due runs at once (late, and its lateness
/// is measured), the deadlines before it are skipped and counted as missed.
#[derive(Debug, Clone)]
pub struct Schedule {
    pub period_ns: u64,
    next_ns: u64,
}

/// What one wait on the schedule observed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// The deadline this tick belongs to.
    pub deadline_ns: u64,
    /// When the loop actually woke up.
    pub now_ns: u64,
    /// Whole periods skipped before this deadline because the previous tick overran.
    pub missed: u64,
}

impl Schedule {
    pub fn starting_at(start_ns: u64, period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            next_ns: start_ns,
        }
    }

    /// The deadline of the next tick and the number of deadlines skipped before it: if several
    /// deadlines have passed at `now`, only the most recent runs (at once), the others count as
    /// missed.
    pub fn advance(&mut self, now: u64) -> (u64, u64) {
        let mut missed = 0;
        if now > self.next_ns + self.period_ns {
            missed = (now - self.next_ns) / self.period_ns;
            self.next_ns += missed * self.period_ns;
        }
        let d = self.next_ns;
        self.next_ns += self.period_ns;
        (d, missed)
    }

    /// Move the schedule so that the next deadline is `next_ns` (e.g. to follow the phase of
    /// another clock); later deadlines keep the period.
    pub fn rephase(&mut self, next_ns: u64) {
        self.next_ns = next_ns;
    }

    /// Sleep to the next deadline.
    pub fn wait(&mut self) -> Wake {
        self.wait_with(WaitStrategy::Block)
    }

    /// Wait for the next deadline with `strategy`.
    #[inline]
    pub fn wait_with(&mut self, strategy: WaitStrategy) -> Wake {
        let (deadline_ns, missed) = self.advance(now_ns());
        wait_until(strategy, deadline_ns);
        Wake {
            deadline_ns,
            now_ns: now_ns(),
            missed,
        }
    }
}

/// Longest gap a simulation on the wall clock integrates; a longer one is a machine stall.
pub const MAX_SIM_GAP_NS: u64 = 1_000_000_000;

/// A simulation that follows the wall clock is at `sim_ns` and must reach `target_ns`: after a
/// machine stall longer than [`MAX_SIM_GAP_NS`] it does not integrate the gap (that would be
/// seconds of motion under a stale torque) but resumes one period before the target. Returns the
/// time skipped, ns.
#[inline]
pub fn skip_stall(sim_ns: &mut u64, target_ns: u64, period_ns: u64) -> Option<u64> {
    let gap = target_ns.saturating_sub(*sim_ns);
    if gap <= MAX_SIM_GAP_NS {
        return None;
    }
    *sim_ns = target_ns - period_ns;
    Some(gap)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_skips_instead_of_bursting() {
        let mut s = Schedule::starting_at(1000, 100);
        assert_eq!(s.advance(1000), (1000, 0));
        assert_eq!(s.advance(1050), (1100, 0));
        // Woke at 1550 although the next deadline was 1200: skip to 1500 (3 missed), then 1600.
        assert_eq!(s.advance(1550), (1500, 3));
        assert_eq!(s.advance(1560), (1600, 0));
        // Slightly late (within a period) is not a miss.
        assert_eq!(s.advance(1750), (1700, 0));
    }

    #[test]
    fn deadlines_do_not_drift() {
        let mut s = Schedule::starting_at(0, 1_000_000);
        let mut last = 0;
        for k in 0..10_000u64 {
            let (d, m) = s.advance(k * 1_000_000 + 400_000);
            assert_eq!((d, m), (k * 1_000_000, 0));
            last = d;
        }
        assert_eq!(last, 9_999_000_000);
    }

    #[test]
    fn every_wait_strategy_reaches_the_deadline() {
        for w in ["sleep", "spin", "hybrid"] {
            let w: WaitStrategy = w.parse().unwrap();
            let t0 = now_ns();
            wait_until(w, t0 + 1_000_000);
            assert!(now_ns() >= t0 + 1_000_000, "{w:?}");
        }
        assert!("fast".parse::<WaitStrategy>().is_err());
    }

    #[test]
    fn sleep_until_reaches_the_deadline() {
        let t0 = now_ns();
        sleep_until(t0 + 2_000_000);
        assert!(now_ns() >= t0 + 2_000_000);
    }

    #[test]
    fn a_stall_longer_than_the_gap_is_skipped_not_integrated() {
        let mut sim = 10_000_000_000;
        assert_eq!(skip_stall(&mut sim, 10_000_000_000 + MAX_SIM_GAP_NS, 1_000_000), None);
        assert_eq!(sim, 10_000_000_000);
        let target = sim + 3 * MAX_SIM_GAP_NS;
        assert_eq!(skip_stall(&mut sim, target, 1_000_000), Some(3 * MAX_SIM_GAP_NS));
        assert_eq!(sim, target - 1_000_000);
    }
}

//! The command watchdog: what the plant applies when commands stop.
//!
//! Until the first valid command the brakes hold the arm (the watchdog reports a timeout, but
//! [`Watchdog::braked`] tells the loop to hold rather than apply a torque). After that, a period
//! that ends more than `timeout` after the last valid command applies the scenario's action
//! (zero torque, the last command, or damping) until a valid command arrives again.
//!
//! A controller that ends its run on purpose flags its last command `command_flags::FINAL`:
//! when the timeout then passes, that is the expected end, not a fault. The watchdog puts the
//! brakes on (as before the first command), logs it at INFO, and does not count it as an
//! engagement; the next valid command releases the brakes again.

use msgs::{state_flags, MAX_DOF};
use scenario::WatchdogAction;

/// A change of the watchdog state, returned by [`Watchdog::update`] (and logged there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// The first valid command arrived: the brakes are off.
    BrakesReleased,
    /// No valid command for the timeout: the watchdog action applies.
    Engaged,
    /// Commands flow again after an engagement.
    Released,
    /// The timeout passed after a `FINAL` command: the controller ended its run; brakes on.
    Ended,
}

#[derive(Debug, Clone)]
pub struct Watchdog {
    dof: usize,
    timeout_ns: u64,
    action: WatchdogAction,
    damping: [f64; MAX_DOF],
    /// When the last valid command was taken.
    last_cmd_ns: Option<u64>,
    /// The state after the last update (true from the start: brakes).
    timed_out: bool,
    /// The last commanded torque.
    tau: [f64; MAX_DOF],
    /// The last valid command was flagged FINAL.
    ending: bool,
    /// The brakes hold the arm (see [`Watchdog::braked`]).
    brakes: bool,
    /// Runs ended on purpose (FINAL, then the timeout).
    ended: u64,
    engaged: u64,
    released: u64,
    timeout_periods: u64,
}

impl Watchdog {
    /// `damping` is per joint (used by [`WatchdogAction::Damping`]; missing entries are zero).
    pub fn new(dof: usize, timeout_ns: u64, action: WatchdogAction, damping: &[f64]) -> Self {
        let dof = dof.min(MAX_DOF);
        let mut d = [0.0; MAX_DOF];
        let n = damping.len().min(dof);
        d[..n].copy_from_slice(&damping[..n]);
        Self {
            dof,
            timeout_ns,
            action,
            damping: d,
            last_cmd_ns: None,
            timed_out: true,
            tau: [0.0; MAX_DOF],
            ending: false,
            brakes: true,
            ended: 0,
            engaged: 0,
            released: 0,
            timeout_periods: 0,
        }
    }

    /// From the plant's `plant.command_timeout_ms`, `plant.watchdog` and `watchdog_damping`.
    pub fn from_plant(s: &scenario::PlantDescription) -> Self {
        Self::new(
            s.dof(),
            (s.plant.command_timeout_s * 1e9) as u64,
            s.plant.watchdog,
            &s.plant.watchdog_damping,
        )
    }

    /// A valid command was taken at `now_ns`. The state changes at the next [`update`](Self::update).
    #[inline]
    pub fn command(&mut self, now_ns: u64, tau: &[f64; MAX_DOF]) {
        self.tau = *tau;
        self.last_cmd_ns = Some(now_ns);
        self.ending = false;
    }

    /// The command just taken (with [`command`](Self::command)) was flagged `FINAL`: when the
    /// timeout passes after it, the brakes go on without a fault.
    #[inline]
    pub fn final_command(&mut self) {
        self.ending = true;
    }

    /// Evaluate the watchdog at the end of a period (call it once per period: it counts the
    /// periods spent timed out). Transitions are logged here; they are rare, not per tick.
    pub fn update(&mut self, now_ns: u64) -> Option<Transition> {
        let stale = self
            .last_cmd_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > self.timeout_ns);
        let t = self.transition(stale, now_ns);
        // Periods under the watchdog action; braked ones (before the first command, after an
        // announced end) are not.
        self.timeout_periods += u64::from(self.timed_out && !self.brakes);
        t
    }

    fn transition(&mut self, stale: bool, now_ns: u64) -> Option<Transition> {
        if stale == self.timed_out {
            return None;
        }
        self.timed_out = stale;
        let t = if stale && self.ending {
            // The end the controller announced: brakes on, as before the first command.
            self.ending = false;
            self.ended += 1;
            self.brakes = true;
            tracing::info!("controller ended its run: brakes on (monotonic_ns={now_ns})");
            Transition::Ended
        } else if stale {
            self.engaged += 1;
            tracing::warn!(
                "watchdog engaged at monotonic_ns={now_ns}: no command for {:.1} ms, applying {:?}",
                self.timeout_ns as f64 / 1e6,
                self.action
            );
            Transition::Engaged
        } else {
            tracing::info!("commands flowing at monotonic_ns={now_ns}: applying the commanded torque");
            if self.brakes {
                self.brakes = false;
                Transition::BrakesReleased
            } else {
                self.released += 1;
                Transition::Released
            }
        };
        Some(t)
    }

    /// The brakes hold the arm: no valid command yet, or the controller ended its run (FINAL)
    /// and no command came since. Released by the update that sees the next valid command.
    #[inline]
    pub fn braked(&self) -> bool {
        self.brakes
    }

    /// The watchdog action applies (also true while braked).
    #[inline]
    pub fn timed_out(&self) -> bool {
        self.timed_out
    }

    /// The torque to apply now: the last command, or the watchdog torque when timed out.
    /// `qd` is the joint velocity (for damping).
    #[inline]
    pub fn output(&self, qd: &[f64]) -> [f64; MAX_DOF] {
        if self.timed_out {
            self.safe_torque(qd)
        } else {
            self.tau
        }
    }

    /// The torque of the watchdog action: zero, the last command, or -d_i qd_i per joint.
    #[inline]
    pub fn safe_torque(&self, qd: &[f64]) -> [f64; MAX_DOF] {
        match self.action {
            WatchdogAction::Zero => [0.0; MAX_DOF],
            WatchdogAction::HoldLast => self.tau,
            WatchdogAction::Damping => {
                let mut out = [0.0; MAX_DOF];
                for (i, (o, v)) in out.iter_mut().zip(qd).take(self.dof).enumerate() {
                    *o = -(self.damping[i] * v);
                }
                out
            }
        }
    }

    /// The last commanded torque.
    pub fn commanded(&self) -> &[f64; MAX_DOF] {
        &self.tau
    }

    /// `JointState::flags` bits the watchdog contributes (`COMMAND_TIMEOUT`).
    #[inline]
    pub fn state_flags(&self) -> u32 {
        if self.timed_out {
            state_flags::COMMAND_TIMEOUT
        } else {
            0
        }
    }

    pub fn action(&self) -> WatchdogAction {
        self.action
    }
    pub fn timeout_ns(&self) -> u64 {
        self.timeout_ns
    }
    /// Times the watchdog engaged after commands had flowed.
    pub fn engaged_count(&self) -> u64 {
        self.engaged
    }
    /// Runs the controller ended on purpose (a FINAL command, then the timeout).
    pub fn ended_count(&self) -> u64 {
        self.ended
    }
    /// Times commands resumed after an engagement (the first brake release is not counted).
    pub fn released_count(&self) -> u64 {
        self.released
    }
    /// Periods (updates) spent timed out after the first command.
    pub fn timeout_periods(&self) -> u64 {
        self.timeout_periods
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::pack;

    const MS: u64 = 1_000_000;

    fn wd(action: WatchdogAction) -> Watchdog {
        Watchdog::new(2, 5 * MS, action, &[2.0, 3.0])
    }

    #[test]
    fn brakes_until_the_first_command() {
        let mut w = wd(WatchdogAction::Zero);
        for k in 0..10 {
            assert_eq!(w.update(k * MS), None);
            assert!(w.braked() && w.timed_out());
            assert_eq!(w.state_flags(), state_flags::COMMAND_TIMEOUT);
        }
        // Braked periods are not timeout periods: no command ever flowed.
        assert_eq!(w.timeout_periods(), 0);
        w.command(10 * MS, &pack(&[1.0, 2.0]));
        assert_eq!(w.update(10 * MS), Some(Transition::BrakesReleased));
        assert!(!w.braked() && !w.timed_out());
        assert_eq!(w.state_flags(), 0);
        assert_eq!(w.output(&[0.0, 0.0])[..2], [1.0, 2.0]);
        assert_eq!((w.engaged_count(), w.released_count()), (0, 0));
    }

    #[test]
    fn engages_strictly_after_the_timeout_and_releases_on_the_next_command() {
        let mut w = wd(WatchdogAction::Zero);
        w.command(0, &pack(&[1.0, 2.0]));
        assert_eq!(w.update(0), Some(Transition::BrakesReleased));
        // Exactly the timeout after the last command is still fresh.
        for t in [1, 3, 5] {
            assert_eq!(w.update(t * MS), None, "t = {t} ms");
            assert!(!w.timed_out());
        }
        assert_eq!(w.update(5 * MS + 1), Some(Transition::Engaged));
        assert!(w.timed_out() && !w.braked());
        assert_eq!(w.output(&[1.0, 1.0]), [0.0; MAX_DOF]);
        assert_eq!(w.update(6 * MS), None);
        assert_eq!(w.timeout_periods(), 2);
        w.command(7 * MS, &pack(&[4.0, 5.0]));
        // The state changes at the update, not at the command.
        assert!(w.timed_out());
        assert_eq!(w.update(7 * MS), Some(Transition::Released));
        assert_eq!(w.output(&[0.0, 0.0])[..2], [4.0, 5.0]);
        assert_eq!((w.engaged_count(), w.released_count()), (1, 1));
        assert_eq!(w.update(13 * MS), Some(Transition::Engaged));
        assert_eq!(w.engaged_count(), 2);
    }

    #[test]
    fn a_final_command_ends_with_the_brakes_on_not_an_engagement() {
        let mut w = wd(WatchdogAction::Damping);
        w.command(0, &pack(&[1.0, 2.0]));
        assert_eq!(w.update(0), Some(Transition::BrakesReleased));
        w.command(MS, &pack(&[3.0, 4.0]));
        w.final_command();
        assert_eq!(w.update(MS), None);
        // Until the timeout the final command acts like any other.
        assert_eq!(w.output(&[0.0, 0.0])[..2], [3.0, 4.0]);
        assert_eq!(w.update(6 * MS + 1), Some(Transition::Ended));
        assert!(w.braked() && w.timed_out());
        assert_eq!(w.state_flags(), state_flags::COMMAND_TIMEOUT);
        for k in 7..20 {
            assert_eq!(w.update(k * MS), None);
        }
        assert_eq!((w.engaged_count(), w.ended_count(), w.timeout_periods()), (0, 1, 0));
        // The next controller's first command releases the brakes, as at the start.
        w.command(30 * MS, &pack(&[0.5, 0.5]));
        assert_eq!(w.update(30 * MS), Some(Transition::BrakesReleased));
        assert!(!w.braked() && !w.timed_out());
        // A command after a FINAL one cancels it: commands stopping then is a fault again.
        w.final_command();
        w.command(31 * MS, &pack(&[0.5, 0.5]));
        assert_eq!(w.update(40 * MS), Some(Transition::Engaged));
        assert!(!w.braked());
        assert_eq!((w.engaged_count(), w.ended_count()), (1, 1));
    }

    #[test]
    fn hold_last_keeps_the_last_command() {
        let mut w = wd(WatchdogAction::HoldLast);
        w.command(0, &pack(&[1.5, -2.5]));
        w.update(0);
        w.update(10 * MS);
        assert!(w.timed_out());
        assert_eq!(w.output(&[9.0, 9.0])[..2], [1.5, -2.5]);
    }

    #[test]
    fn damping_opposes_the_velocity() {
        let mut w = wd(WatchdogAction::Damping);
        w.command(0, &pack(&[1.0, 1.0]));
        w.update(0);
        w.update(10 * MS);
        let tau = w.output(&[0.5, -2.0]);
        assert_eq!(tau[..2], [-1.0, 6.0]);
        assert!(tau[2..].iter().all(|t| *t == 0.0));
        // Power -qd^T D qd is never positive: damping removes energy.
        for qd in [[1.0, 1.0], [-3.0, 0.2], [0.0, -1e-3]] {
            let t = w.safe_torque(&qd);
            assert!(t[0] * qd[0] + t[1] * qd[1] <= 0.0, "{qd:?}");
        }
    }
}

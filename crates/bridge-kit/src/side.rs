//! The plant side of one real-time loop: ports, checks, watchdog and report wired together.

use crate::check::CommandCheck;
use crate::ports::PlantPorts;
use crate::report::{plant_info, PlantStats, REPORT_EVERY};
use crate::watchdog::{Transition, Watchdog};
use anyhow::Result;
use msgs::{command_flags, JointState, PlantInfo, PlantTiming, TorqueCommand, ANNOUNCE_MAX_INTERVAL_NS, MAX_DOF};
use transport::clock::now_ns;

/// Commands taken per poll; more queued than this (a stalled loop) are dropped and counted.
/// The subscriber queue holds 4, so this is never reached in practice.
pub const MAX_COMMANDS_PER_POLL: usize = 8;

/// The valid commands of one poll, in order of arrival (a fixed buffer: no allocation).
#[derive(Clone, Copy)]
pub struct Commands {
    buf: [TorqueCommand; MAX_COMMANDS_PER_POLL],
    n: usize,
}

impl Default for Commands {
    fn default() -> Self {
        Self {
            buf: [TorqueCommand::default(); MAX_COMMANDS_PER_POLL],
            n: 0,
        }
    }
}

impl Commands {
    pub fn iter(&self) -> impl Iterator<Item = &TorqueCommand> {
        self.buf[..self.n].iter()
    }
    pub fn len(&self) -> usize {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// The newest valid command of the poll.
    pub fn last(&self) -> Option<&TorqueCommand> {
        self.buf[..self.n].last()
    }
}

/// Everything the plant side of the contract does, for a loop that publishes one JointState per
/// period: state seq numbering, the command checks, the watchdog, the announced torque limits,
/// the handshake and the timing report (after every [`REPORT_EVERY`] states and at least every
/// `msgs::ANNOUNCE_MAX_INTERVAL_NS`, docs/WIRE.md "Handshake").
///
/// Per period: [`poll_commands`](Self::poll_commands), [`take`](Self::take) each valid command
/// when it is applied, [`update_watchdog`](Self::update_watchdog), then [`publish`](Self::publish).
pub struct PlantSide {
    pub ports: PlantPorts,
    pub check: CommandCheck,
    pub watchdog: Watchdog,
    pub stats: PlantStats,
    pub info: PlantInfo,
    /// Commands beyond [`MAX_COMMANDS_PER_POLL`] in one poll.
    pub dropped_commands: u64,
    seq: u64,
    /// PlantTiming reports sent (their `seq`), and the stamp of the last one.
    reports: u64,
    last_report_ns: u64,
}

impl PlantSide {
    pub fn new(ports: PlantPorts, info: PlantInfo, check: CommandCheck, watchdog: Watchdog) -> Self {
        Self {
            ports,
            check,
            watchdog,
            stats: PlantStats::default(),
            info,
            dropped_commands: 0,
            seq: 0,
            reports: 0,
            last_report_ns: now_ns(),
        }
    }

    /// Open the ports on `instance` as `<instance>/<role>`, with the checks, watchdog and
    /// handshake the plant's description gives (real time).
    pub fn from_plant(instance: &str, role: &str, s: &scenario::PlantDescription) -> Result<Self> {
        Ok(Self::new(
            PlantPorts::open(instance, role)?,
            plant_info(s, false),
            CommandCheck::from_plant(s),
            Watchdog::from_plant(s),
        ))
    }

    /// Announce the plant now (also re-sent with every timing report).
    pub fn announce(&self) -> Result<()> {
        self.ports.info.send_and_notify(self.info)?;
        Ok(())
    }

    /// Drain the command queue: rejected commands are counted (the first of each kind logged
    /// later), the valid ones returned in order of arrival.
    #[inline]
    pub fn poll_commands(&mut self) -> Result<Commands> {
        let mut got = Commands::default();
        let mut dropped = 0;
        self.ports.command.drain(|c| {
            if got.n < MAX_COMMANDS_PER_POLL {
                got.buf[got.n] = *c;
                got.n += 1;
            } else {
                dropped += 1;
            }
        })?;
        self.dropped_commands += dropped;
        let mut valid = Commands::default();
        for c in got.iter() {
            if self.check.validate(c).is_ok() {
                valid.buf[valid.n] = *c;
                valid.n += 1;
            }
        }
        Ok(valid)
    }

    /// A valid command is applied (or forwarded) at `now_ns`: it feeds the watchdog and the
    /// sensor-to-actuation statistics.
    #[inline]
    pub fn take(&mut self, c: &TorqueCommand, now_ns: u64) {
        self.watchdog.command(now_ns, &c.tau);
        if c.flags & command_flags::FINAL != 0 {
            self.watchdog.final_command();
        }
        self.stats.command_taken(c, now_ns);
    }

    /// `tau` clipped at the announced `PlantInfo::tau_max`, and whether it was (set
    /// `TORQUE_SATURATED` on the next state then). A plant never applies more than it announced.
    #[inline]
    pub fn saturate(&self, tau: &[f64; MAX_DOF]) -> ([f64; MAX_DOF], bool) {
        crate::limits::saturate(tau, &self.info.tau_max, self.info.dof as usize)
    }

    /// Once per period, after the commands were taken.
    #[inline]
    pub fn update_watchdog(&mut self, now_ns: u64) -> Option<Transition> {
        self.watchdog.update(now_ns)
    }

    /// The seq the next published state gets.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    /// Publish `js` as the next state: its `seq` is set here (+1 per state), commands may answer
    /// it from now on, and after every [`REPORT_EVERY`] states (or when the last report is
    /// `ANNOUNCE_MAX_INTERVAL_NS` old: a low rate) the handshake and the timing report go out
    /// too. The state is notified: a controller clocked by the plant blocks on it.
    #[inline]
    pub fn publish(&mut self, mut js: JointState) -> Result<u64> {
        let seq = self.seq;
        js.seq = seq;
        self.check.published(seq, js.stamp_ns);
        self.ports.state.send_and_notify(js)?;
        self.seq += 1;
        self.stats.states += 1;
        // The stamp is CLOCK_MONOTONIC in real time: no clock read per state.
        if self.seq.is_multiple_of(REPORT_EVERY)
            || js.stamp_ns.saturating_sub(self.last_report_ns) >= ANNOUNCE_MAX_INTERVAL_NS
        {
            self.report(js.stamp_ns)?;
        }
        Ok(seq)
    }

    /// For a loop that may publish no states for a while (a silent device, a stalled one): the
    /// handshake and the timing report when the last ones are `ANNOUNCE_MAX_INTERVAL_NS` old, so
    /// a controller can still attach and monitors see the counters. Returns whether it sent.
    pub fn report_if_due(&mut self, now_ns: u64) -> Result<bool> {
        if now_ns.saturating_sub(self.last_report_ns) < ANNOUNCE_MAX_INTERVAL_NS {
            return Ok(false);
        }
        self.report(now_ns)?;
        Ok(true)
    }

    /// PlantInfo, then PlantTiming (report number 1, 2, ...); pending rejections are logged.
    fn report(&mut self, now_ns: u64) -> Result<()> {
        self.reports += 1;
        self.last_report_ns = now_ns;
        self.ports.info.send(self.info)?;
        self.ports.timing.send(self.timing(self.reports))?;
        self.check.log_new_rejections();
        Ok(())
    }

    /// The timing report now.
    pub fn timing(&self, seq: u64) -> PlantTiming {
        self.stats
            .timing(seq, now_ns(), self.check.rejected(), self.watchdog.timeout_periods())
    }

    /// At the end of a run: log what is still pending.
    pub fn finish(&mut self) {
        self.check.log_new_rejections();
    }
}

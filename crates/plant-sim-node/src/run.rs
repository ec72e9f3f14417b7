//! The plant loops, generic over the arm.

use crate::Args;
use anyhow::{bail, Result};
use arm_core::model::{ArmModel, VecN};
use arm_core::sim::Plant;
use arm_core::stats::Histogram;
use core::time::Duration;
use msgs::{names, pack, state_flags, JointState, PlantInfo, PlantTiming, TorqueCommand, MAX_DOF};
use scenario::{ModelVisitor, Scenario, WatchdogAction};
use std::fmt;
use transport::clock::{now_ns, Schedule};
use transport::ipc::{Endpoint, Pub, Sub, WaitStrategy};
use transport::process::StopFlag;
use transport::wire::latency_summary as summary;

#[derive(Debug, Default)]
pub struct PlantSummary {
    pub steps: u64,
    pub states_published: u64,
    pub commands: u64,
    pub rejected_commands: u64,
    pub saturated_steps: u64,
    pub timeout_steps: u64,
    pub retransmits: u64,
    pub watchdog_engaged: u64,
}

impl fmt::Display for PlantSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "plant done: {} steps, {} states published, {} commands ({} rejected), {} saturated steps, {} steps without a fresh command, watchdog engaged {} times, {} retransmits",
            self.steps, self.states_published, self.commands, self.rejected_commands, self.saturated_steps, self.timeout_steps, self.watchdog_engaged, self.retransmits
        )
    }
}

pub fn run(s: &Scenario, args: &Args, stop: &StopFlag) -> Result<PlantSummary> {
    s.dispatch(Runner { s, args, stop })
}

struct Runner<'a> {
    s: &'a Scenario,
    args: &'a Args,
    stop: &'a StopFlag,
}

impl ModelVisitor for Runner<'_> {
    type Output = Result<PlantSummary>;
    fn visit<const N: usize, const P: usize, M: ArmModel<N, P>>(self, truth: M, _controller: M) -> Self::Output {
        let s = self.s;
        let mut plant = Plant::new(
            truth,
            VecN::<N>::from_column_slice(&s.plant.q0),
            VecN::<N>::from_column_slice(&s.plant.qd0),
            VecN::<N>::from_column_slice(&s.plant.torque_limit),
            s.plant.substeps,
        );
        plant.conditions = s.build_conditions::<N, P>();
        let ep = Endpoint::new(&self.args.instance, "plant")?;
        let cleaned = ep.cleanup_dead_nodes();
        if cleaned > 0 {
            tracing::warn!("cleaned up {cleaned} dead iceoryx2 node(s) left by crashed processes");
        }
        let io = Io {
            state: ep.publisher::<JointState>(names::JOINT_STATE)?,
            command: ep.subscriber::<TorqueCommand>(names::TORQUE_COMMAND)?,
            timing: ep.publisher::<PlantTiming>(names::PLANT_TIMING)?,
            info: ep.publisher::<PlantInfo>(names::PLANT_INFO)?,
        };
        let duration = self.args.duration.unwrap_or(s.duration_s);
        tracing::info!(
            instance = %self.args.instance,
            arm = s.arm.name(),
            mode = if self.args.lockstep { "lockstep" } else { "realtime" },
            "plant up: {} Hz, {} RK4 substeps per period, theta = {:?}",
            s.rate_hz,
            s.plant.substeps,
            s.plant.theta
        );
        let mut sim = Sim {
            plant,
            io,
            summary: PlantSummary::default(),
            period_s: s.period_s(),
            stop: self.stop.clone(),
            wait: self.args.wait,
            info: PlantInfo {
                wire_version: msgs::WIRE_VERSION,
                dof: N as u32,
                rate_hz: s.rate_hz,
                model: msgs::name32(s.arm.name()),
                command_timeout_ns: (s.plant.command_timeout_s * 1e9) as u64,
                lockstep: u32::from(self.args.lockstep),
                _reserved: 0,
            },
            watchdog: s.plant.watchdog,
            damping: VecN::<N>::from_column_slice(&s.plant.watchdog_damping),
            max_command_age_ns: (s.plant.max_command_age_s * 1e9) as u64,
            last_state: (0, 0),
            logged_rejections: 0,
        };
        sim.io.info.send_and_notify(sim.info)?;
        if self.args.lockstep {
            let ticks = (duration * s.rate_hz).round() as u64;
            sim.lockstep(ticks, s.period_ns(), Duration::from_secs_f64(self.args.peer_timeout))?;
        } else {
            let end = self.args.duration.map(|d| (d * 1e9) as u64);
            sim.realtime(s.period_ns(), (s.plant.command_timeout_s * 1e9) as u64, end)?;
        }
        Ok(sim.summary)
    }
}

struct Io {
    state: Pub<JointState>,
    command: Sub<TorqueCommand>,
    timing: Pub<PlantTiming>,
    info: Pub<PlantInfo>,
}

/// The plant's loop statistics (allocation-free).
#[derive(Default)]
struct PlantStats {
    sensor_to_command: Histogram,
    sensor_to_actuation: Histogram,
    lateness: Histogram,
}

struct Sim<const N: usize, const P: usize, M: ArmModel<N, P>> {
    plant: Plant<N, P, M>,
    io: Io,
    summary: PlantSummary,
    period_s: f64,
    stop: StopFlag,
    wait: WaitStrategy,
    /// The handshake, re-announced with every timing report.
    info: PlantInfo,
    watchdog: WatchdogAction,
    damping: VecN<N>,
    max_command_age_ns: u64,
    /// Seq and stamp of the last state published.
    last_state: (u64, u64),
    /// Rejections already logged, per reason (the first of each is logged, all are counted).
    logged_rejections: u32,
}

/// Why a command is not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reject {
    Dof = 1,
    NonFinite = 2,
    Future = 4,
    TooOld = 8,
}

impl Reject {
    fn text(self) -> &'static str {
        match self {
            Reject::Dof => "wrong DOF",
            Reject::NonFinite => "non-finite torque",
            Reject::Future => "answers a state not yet published",
            Reject::TooOld => "answers a state older than plant.max_command_age_ms",
        }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> Sim<N, P, M> {
    /// A command is applied only with our DOF, finite torques, and answering a state that was
    /// published and is not too old.
    fn check(&self, c: &TorqueCommand) -> Result<(), Reject> {
        if c.dof as usize != N || c.tau[N..MAX_DOF].iter().any(|t| *t != 0.0) {
            return Err(Reject::Dof);
        }
        if !c.tau[..N].iter().all(|t| t.is_finite()) {
            return Err(Reject::NonFinite);
        }
        let (seq, stamp) = self.last_state;
        if c.state_seq > seq || c.state_stamp_ns > stamp {
            return Err(Reject::Future);
        }
        if stamp.saturating_sub(c.state_stamp_ns) > self.max_command_age_ns {
            return Err(Reject::TooOld);
        }
        Ok(())
    }

    /// Count a rejection; log the first of each kind (not every tick).
    fn rejected(&mut self, r: Reject, c: &TorqueCommand) {
        self.summary.rejected_commands += 1;
        if self.logged_rejections & r as u32 == 0 {
            self.logged_rejections |= r as u32;
            tracing::error!(
                "rejected command seq {} (state {}): {}; further rejections of this kind are counted only",
                c.seq,
                c.state_seq,
                r.text()
            );
        }
    }

    /// The torque the watchdog applies when commands stop.
    fn watchdog_torque(&self, last: &VecN<N>) -> VecN<N> {
        match self.watchdog {
            WatchdogAction::Zero => VecN::zeros(),
            WatchdogAction::HoldLast => *last,
            WatchdogAction::Damping => -self.damping.component_mul(&self.plant.qd),
        }
    }

    /// The state as the sensors report it (with the scenario's measurement noise, if any).
    fn state(&mut self, seq: u64, stamp_ns: u64, flags: u32, applied: &VecN<N>) -> JointState {
        let (q, qd) = self.plant.measured();
        JointState {
            seq,
            stamp_ns,
            dof: N as u32,
            flags: flags | state_flags::HAS_MEASURED_TORQUE,
            q: pack(q.as_slice()),
            qd: pack(qd.as_slice()),
            tau_measured: pack(applied.as_slice()),
        }
    }

    fn step(&mut self, tau: &VecN<N>) -> Result<(VecN<N>, bool)> {
        let r = self
            .plant
            .step(tau, self.period_s)
            .map_err(|e| anyhow::anyhow!("integration failed at q = {:?}: {e}", self.plant.q.as_slice()))?;
        if !self.plant.q.iter().chain(self.plant.qd.iter()).all(|x| x.is_finite()) {
            bail!(
                "plant state diverged (non-finite q or q') after applying tau = {:?}",
                r.applied.as_slice()
            );
        }
        self.summary.steps += 1;
        self.summary.saturated_steps += u64::from(r.saturated);
        Ok((r.applied, r.saturated))
    }

    /// State n -> wait for the command answering n -> integrate -> state n+1. The same state is
    /// re-sent if no answer comes (a controller that attached late missed it); its content is
    /// identical, so the run stays deterministic.
    fn lockstep(&mut self, ticks: u64, period_ns: u64, peer_timeout: Duration) -> Result<()> {
        let resend_every = Duration::from_millis(20);
        let mut applied = VecN::<N>::zeros();
        let mut saturated = false;
        // In lockstep the hand-over round trip (state sent -> its command received) is the
        // project's IPC round trip: wake-up of the controller, law, publish, wake-up of the plant.
        let mut round_trip = Histogram::new();
        for n in 0..=ticks {
            let mut flags = state_flags::LOCKSTEP;
            if saturated {
                flags |= state_flags::TORQUE_SATURATED;
            }
            if n == ticks {
                flags |= state_flags::END_OF_RUN;
            }
            let state = self.state(n, n * period_ns, flags, &applied);
            self.last_state = (n, n * period_ns);
            let sent = now_ns();
            self.io.state.send_and_notify(state)?;
            self.summary.states_published += 1;
            let mut waited = Duration::ZERO;
            let tau = loop {
                let mut answer = None;
                let mut bad = None;
                self.io.command.drain(|c| {
                    if c.state_seq == n {
                        answer = Some(*c);
                    }
                })?;
                let answer = match answer.map(|c| (self.check(&c), c)) {
                    Some((Ok(()), c)) => Some(VecN::<N>::from_column_slice(&c.tau[..N])),
                    Some((Err(r), c)) => {
                        bad = Some((r, c));
                        None
                    }
                    None => None,
                };
                if let Some((r, c)) = bad {
                    self.rejected(r, &c);
                }
                if let Some(t) = answer {
                    self.summary.commands += 1;
                    if self.summary.retransmits == 0 || n > 0 {
                        round_trip.record(now_ns().saturating_sub(sent));
                    }
                    break t;
                }
                if self.stop.is_set() {
                    return Ok(());
                }
                if waited >= peer_timeout {
                    bail!("no controller answered state {n} within {:.1} s (is controller-node running with --lockstep on the same --instance?)", peer_timeout.as_secs_f64());
                }
                self.io.command.wait_with(self.wait, resend_every)?;
                waited += resend_every;
                if waited.as_millis().is_multiple_of(100) {
                    // Nothing for a while: send the same state (and the announcement) again.
                    self.io.info.send_and_notify(self.info)?;
                    self.io.state.send_and_notify(state)?;
                    self.summary.retransmits += 1;
                }
            };
            if n.is_multiple_of(20) || n == ticks {
                let rt = summary(round_trip.percentiles());
                self.io.timing.send(PlantTiming {
                    seq: n,
                    stamp_ns: now_ns(),
                    states: self.summary.states_published,
                    commands: self.summary.commands,
                    rejected_commands: self.summary.rejected_commands,
                    timeout_periods: 0,
                    sensor_to_command: rt,
                    sensor_to_actuation: rt,
                    lateness: Default::default(),
                })?;
            }
            if n == ticks {
                break;
            }
            (applied, saturated) = self.step(&tau)?;
        }
        let p = round_trip.percentiles();
        tracing::info!(
            "plant: lockstep round trip (state sent -> command received) p50 {:.1} us, p99 {:.1} us, max {:.1} us",
            p.p50 as f64 / 1e3,
            p.p99 as f64 / 1e3,
            p.max as f64 / 1e3
        );
        Ok(())
    }

    /// Integrate from wall time `from` to `to` (ns) under `tau`, with RK4 steps no longer than
    /// the configured substep.
    fn advance(&mut self, from: u64, to: u64, tau: &VecN<N>, max_step_ns: u64) -> Result<(VecN<N>, bool)> {
        if to <= from {
            return Ok((self.plant.saturate(tau).0, false));
        }
        let n = (to - from).div_ceil(max_step_ns.max(1)) as u32;
        let r = self
            .plant
            .step_with(tau, (to - from) as f64 * 1e-9, n)
            .map_err(|e| anyhow::anyhow!("integration failed at q = {:?}: {e}", self.plant.q.as_slice()))?;
        if !self.plant.q.iter().chain(self.plant.qd.iter()).all(|x| x.is_finite()) {
            bail!(
                "plant state diverged (non-finite q or q') under tau = {:?}",
                r.applied.as_slice()
            );
        }
        self.summary.saturated_steps += u64::from(r.saturated);
        Ok((r.applied, r.saturated))
    }

    /// The simulated arm lives on the wall clock: at each deadline t_k it integrates the
    /// dynamics from t_(k-1) to t_k, applying each command from the moment it was sent (its
    /// stamp) — a zero-order hold with the true compute and transport latency — and publishes
    /// the state of t_k stamped t_k.
    fn realtime(&mut self, period_ns: u64, timeout_ns: u64, end_ns: Option<u64>) -> Result<()> {
        tracing::info!(
            "{}",
            transport::rt::apply_to_current_thread(&transport::rt::RtRequest::default()).line()
        );
        let max_step = period_ns / u64::from(self.plant.substeps.max(1));
        let start = now_ns();
        let mut sched = Schedule::starting_at(start + period_ns, period_ns);
        let mut sim_ns = start + period_ns; // the wall time the plant state corresponds to
        let mut tau = VecN::<N>::zeros();
        let mut last_cmd_ns: Option<u64> = None;
        let mut timed_out = true; // brakes on until the first command
        let mut seq = 0u64;
        let mut applied = VecN::<N>::zeros();
        let mut stats = PlantStats::default();
        let timing_every = 20; // 50 Hz at 1 kHz
        tracing::info!("brakes on: holding q0 until the first command arrives");
        while !self.stop.is_set() {
            let wake = sched.wait_with(self.wait);
            stats.lateness.record(wake.now_ns.saturating_sub(wake.deadline_ns));
            if end_ns.is_some_and(|e| wake.now_ns - start >= e) {
                break;
            }
            let target = wake.deadline_ns;
            if target - sim_ns > 1_000_000_000 {
                tracing::warn!(
                    "the plant lost {:.3} s (machine stall): not integrating the gap",
                    (target - sim_ns) as f64 / 1e9
                );
                sim_ns = target - period_ns;
            }
            // Commands in order of arrival (the queue holds at most a few).
            let mut got = [None; 8];
            let mut n = 0;
            self.io.command.drain(|c| {
                if n < got.len() {
                    got[n] = Some(*c);
                    n += 1;
                }
            })?;
            let mut fresh = [None; 8];
            let mut k = 0;
            for c in got.iter().flatten() {
                match self.check(c) {
                    Ok(()) => {
                        fresh[k] = Some(*c);
                        k += 1;
                    }
                    Err(r) => self.rejected(r, c),
                }
            }
            let mut saturated = false;
            for c in fresh.iter().flatten() {
                // Every command acts from the instant it was sent; until then the previous
                // torque (zero after a timeout) acts, or the brakes hold the arm.
                let at = c.stamp_ns.clamp(sim_ns, target);
                if last_cmd_ns.is_some() {
                    let before = if timed_out { self.watchdog_torque(&tau) } else { tau };
                    let (a, s) = self.advance(sim_ns, at, &before, max_step)?;
                    (applied, saturated) = (a, saturated || s);
                }
                sim_ns = at;
                tau = VecN::<N>::from_column_slice(&c.tau[..N]);
                last_cmd_ns = Some(wake.now_ns);
                self.summary.commands += 1;
                stats
                    .sensor_to_command
                    .record(c.stamp_ns.saturating_sub(c.state_stamp_ns));
                stats
                    .sensor_to_actuation
                    .record(wake.now_ns.saturating_sub(c.state_stamp_ns));
            }
            let stale = last_cmd_ns.is_none_or(|t| wake.now_ns - t > timeout_ns);
            if stale != timed_out {
                // A transition, not a per-tick event: logging here is off the steady-state path.
                if last_cmd_ns.is_some() && stale {
                    tracing::warn!(
                        "watchdog engaged at monotonic_ns={}: no command for {:.1} ms, applying {:?}",
                        wake.now_ns,
                        timeout_ns as f64 / 1e6,
                        self.watchdog
                    );
                    self.summary.watchdog_engaged += 1;
                } else if !stale {
                    tracing::info!(
                        "commands flowing at monotonic_ns={}: applying the commanded torque",
                        wake.now_ns
                    );
                }
                timed_out = stale;
            }
            if last_cmd_ns.is_none() {
                sim_ns = target; // brakes: the arm holds q0
            } else {
                let cmd = if stale { self.watchdog_torque(&tau) } else { tau };
                let (a, s) = self.advance(sim_ns, target, &cmd, max_step)?;
                (applied, saturated) = (a, saturated || s);
                self.summary.timeout_steps += u64::from(stale);
                self.summary.steps += 1;
                sim_ns = target;
            }
            let mut flags = 0;
            if timed_out {
                flags |= state_flags::COMMAND_TIMEOUT;
            }
            if saturated {
                flags |= state_flags::TORQUE_SATURATED;
            }
            let state = self.state(seq, sim_ns, flags, &applied);
            self.last_state = (seq, sim_ns);
            // Notified: a controller clocked by the plant blocks on this event.
            self.io.state.send_and_notify(state)?;
            seq += 1;
            self.summary.states_published += 1;
            if seq.is_multiple_of(timing_every) {
                self.io.info.send(self.info)?;
                self.io.timing.send(PlantTiming {
                    seq: seq / timing_every,
                    stamp_ns: now_ns(),
                    states: self.summary.states_published,
                    commands: self.summary.commands,
                    rejected_commands: self.summary.rejected_commands,
                    timeout_periods: self.summary.timeout_steps,
                    sensor_to_command: summary(stats.sensor_to_command.percentiles()),
                    sensor_to_actuation: summary(stats.sensor_to_actuation.percentiles()),
                    lateness: summary(stats.lateness.percentiles()),
                })?;
            }
        }
        let p = |h: &Histogram| h.percentiles();
        tracing::info!(
            "plant timing: sensor-to-actuation p50 {:.1} us, p99 {:.1} us, max {:.1} us; lateness p99 {:.1} us",
            p(&stats.sensor_to_actuation).p50 as f64 / 1e3,
            p(&stats.sensor_to_actuation).p99 as f64 / 1e3,
            p(&stats.sensor_to_actuation).max as f64 / 1e3,
            p(&stats.lateness).p99 as f64 / 1e3
        );
        Ok(())
    }
}

//! The plant loops, generic over the arm.

use crate::core::{ArmPlant, Lockstep, PlantCore};
use crate::Args;
use anyhow::{bail, Result};
use arm_core::model::{pad, ArmModel, VecN};
use arm_core::stats::Histogram;
use bridge_kit::{plant_info, CommandCheck, PlantPorts, PlantSide, Transition, Watchdog, REPORT_EVERY};
use core::time::Duration;
use msgs::{state_flags, PlantTiming};
use scenario::PlantDescription;
use std::fmt;
use std::time::Instant;
use transport::clock::{now_ns, Schedule};
use transport::ipc::WaitStrategy;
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

pub fn run(s: &PlantDescription, args: &Args, stop: &StopFlag) -> Result<PlantSummary> {
    Runner { s, args, stop }.run()
}

struct Runner<'a> {
    s: &'a PlantDescription,
    args: &'a Args,
    stop: &'a StopFlag,
}

impl Runner<'_> {
    /// Every arm runs as one model type, padded to MAX_DOF joints (`arm_core::model::dynamic`).
    fn run(self) -> Result<PlantSummary> {
        let s = self.s;
        let core = ArmPlant::from_description(s);
        let dof = core.dof;
        // The plant side of the contract (ports, checks, watchdog, handshake, report) is
        // bridge-kit's, shared with the hardware bridges.
        let side = PlantSide::new(
            PlantPorts::open(&self.args.instance, "plant")?,
            plant_info(s, self.args.lockstep),
            CommandCheck::from_plant(s),
            Watchdog::from_plant(s),
        );
        tracing::info!(
            instance = %self.args.instance,
            arm = s.arm.name(),
            from = %s.file.display(),
            mode = if self.args.lockstep { "lockstep" } else { "realtime" },
            "plant up: {} joints at {} Hz, {} RK4 substeps per period, {}",
            dof,
            s.rate_hz,
            s.plant.substeps,
            describe_theta(&s.arm.param_names(), &s.plant.theta)
        );
        let mut sim = Sim {
            core,
            side,
            stop: self.stop.clone(),
            wait: self.args.wait,
        };
        sim.side.announce()?;
        // systemd (Type=notify): ready once the ports are up and the plant announced itself.
        let _service = service(s, self.args, self.stop);
        // The loop thread's own allocation pool (iceoryx2 takes a block per loaned sample),
        // taken after start-up so that start-up's long-lived blocks do not fill it.
        let pool = transport::rt_alloc::register_loop();
        if self.args.lockstep {
            // Lockstep without a duration: until the controller's FINAL command.
            let ticks = crate::core::lockstep_ticks(s, self.args.duration);
            sim.lockstep(ticks, s.period_ns(), Duration::from_secs_f64(self.args.peer_timeout))?;
        } else {
            let end = self.args.duration.map(|d| (d * 1e9) as u64);
            sim.realtime(s.period_ns(), end)?;
        }
        transport::rt_alloc::report_loop(&pool);
        drop(pool);
        sim.side.finish();
        let (side, mut summary) = (&sim.side, sim.core.summary);
        summary.states_published = side.stats.states;
        summary.commands = side.stats.commands;
        summary.rejected_commands = side.check.rejected();
        summary.timeout_steps = side.watchdog.timeout_periods();
        summary.watchdog_engaged = side.watchdog.engaged_count();
        Ok(summary)
    }
}

/// READY=1 and the supervision thread (STATUS=, WATCHDOG=1 from the real-time loop's
/// heartbeat, see `transport::service`); nothing without NOTIFY_SOCKET.
fn service(s: &PlantDescription, args: &Args, stop: &StopFlag) -> Option<transport::service::Supervisor> {
    use transport::service::{ready, Supervisor, Watch};
    let (arm, rate) = (s.arm.name().to_string(), s.rate_hz);
    ready(&format!("announced: {arm} at {rate} Hz"));
    let watch = Watch {
        period_ns: s.period_ns(),
        late_periods: 10,
        watchdog: !args.lockstep,
    };
    let describe = move |b: &transport::service::Beat| {
        let commands = if b.safe & state_flags::COMMAND_TIMEOUT != 0 {
            "command timeout (watchdog action)"
        } else {
            "commands on time"
        };
        format!("{arm} at {rate} Hz; {} steps; {commands}", b.ticks)
    };
    Supervisor::start(watch, stop.clone(), describe)
        .map_err(|e| tracing::warn!("cannot start the service supervision thread: {e} (no STATUS/WATCHDOG)"))
        .ok()
}

/// The true parameters for the log: each by name for a small arm, their count for a large one
/// (a URDF arm has ten per body; they are all in the plant's description).
fn describe_theta(names: &[&str], theta: &[f64]) -> String {
    if theta.len() <= 8 {
        let each: Vec<String> = names.iter().zip(theta).map(|(n, v)| format!("{n} = {v}")).collect();
        format!("theta: {}", each.join(", "))
    } else {
        format!("{} true parameters", theta.len())
    }
}

/// Lockstep: an unanswered state is sent again this often (WIRE.md, Lockstep).
const RESEND_EVERY: Duration = Duration::from_millis(100);
/// Lockstep: the longest single wait for an answer, so a stop request is seen within it.
const POLL_EVERY: Duration = Duration::from_millis(20);

struct Sim<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The arm, and what only the simulator counts; the rest comes from `side` at the end.
    core: PlantCore<N, P, M>,
    side: PlantSide,
    stop: StopFlag,
    wait: WaitStrategy,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> Sim<N, P, M> {
    /// The torque the plant applies now (the command, or the watchdog's), as a vector.
    fn output(&self) -> VecN<N> {
        pad::<N>(
            &self
                .side
                .watchdog
                .output(&self.core.plant.qd.as_slice()[..self.core.dof])[..self.core.dof],
        )
    }

    /// State n -> wait for the command answering n -> integrate -> state n+1. The same state is
    /// re-sent if no answer comes (a controller that attached late missed it); its content is
    /// identical, so the run stays deterministic. The run ends after the answer to state
    /// `ticks` (flagged END_OF_RUN) or, without `ticks`, after the controller's FINAL answer.
    fn lockstep(&mut self, ticks: Option<u64>, period_ns: u64, peer_timeout: Duration) -> Result<()> {
        let mut ls = Lockstep::<N>::new(ticks, period_ns);
        // In lockstep the hand-over round trip (state sent -> its command received) is the
        // project's IPC round trip: wake-up of the controller, law, publish, wake-up of the plant.
        let mut round_trip = Histogram::new();
        for n in 0.. {
            // Lockstep numbers states itself (a retransmit repeats a seq), so it drives the
            // ports and checks of `side` directly rather than through `PlantSide::publish`.
            let state = self.core.lockstep_state(&ls, n, &mut self.side.check);
            let sent = now_ns();
            self.side.ports.state.send_and_notify(state)?;
            self.side.stats.states += 1;
            // Deadlines on the monotonic clock, not a count of waits: a wait can end early
            // (a signal, a spurious wake-up) or late (SIGSTOP, a stalled machine).
            let give_up = Instant::now() + peer_timeout;
            let mut next_resend = Instant::now() + RESEND_EVERY;
            let tau = loop {
                let mut answer = None;
                let check = &mut self.side.check;
                self.side.ports.command.drain(|c| {
                    if c.state_seq == n {
                        answer = Some(*c);
                    } else if c.state_seq > n {
                        // Answers a state not published yet: rejected and counted (WIRE.md);
                        // answers to earlier states (a re-answer of a retransmit) are ignored.
                        let _ = check.validate(c);
                    }
                })?;
                let answer = answer.and_then(|c| self.core.accept(&mut self.side.check, &c));
                if let Some(t) = answer {
                    self.side.stats.commands += 1;
                    if self.core.summary.retransmits == 0 || n > 0 {
                        round_trip.record(now_ns().saturating_sub(sent));
                    }
                    break t;
                }
                // A stop request wins over the timeout: SIGINT/SIGTERM is a clean stop.
                if self.stop.is_set() {
                    return Ok(());
                }
                let now = Instant::now();
                if now >= give_up {
                    if self.stop_requested_within(POLL_EVERY) {
                        return Ok(());
                    }
                    bail!("no controller answered state {n} within {:.1} s (is controller-node running with --lockstep on the same --instance?)", peer_timeout.as_secs_f64());
                }
                if now >= next_resend {
                    // Nothing for a while: send the same state (and the announcement) again.
                    self.side.announce()?;
                    self.side.ports.state.send_and_notify(state)?;
                    self.core.summary.retransmits += 1;
                    next_resend = now + RESEND_EVERY;
                }
                let wake = next_resend.min(give_up).saturating_duration_since(now);
                self.side.ports.command.wait_with(self.wait, wake.min(POLL_EVERY))?;
            };
            let (tau, ended) = tau;
            let last = ls.last(n, ended);
            if n.is_multiple_of(REPORT_EVERY) || last {
                // The one cadence of docs/WIRE.md: PlantInfo, then PlantTiming, every 20 states.
                self.side.ports.info.send(self.side.info)?;
                self.side.check.log_new_rejections();
                let rt = summary(round_trip.percentiles());
                self.side.ports.timing.send(PlantTiming {
                    seq: n,
                    stamp_ns: now_ns(),
                    states: self.side.stats.states,
                    commands: self.side.stats.commands,
                    rejected_commands: self.side.check.rejected(),
                    timeout_periods: 0,
                    sensor_to_command: rt,
                    sensor_to_actuation: rt,
                    lateness: Default::default(),
                })?;
            }
            if last {
                break;
            }
            self.core.lockstep_step(&mut ls, &tau)?;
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

    /// Whether a stop is requested within `grace`. The signal that ended the last wait (a SIGINT
    /// pending through a SIGSTOP, say) reaches the flag from ctrlc's thread, a little later:
    /// without this grace a stop request would be reported as a timeout.
    fn stop_requested_within(&self, grace: Duration) -> bool {
        let until = Instant::now() + grace;
        while !self.stop.is_set() && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(1));
        }
        self.stop.is_set()
    }

    /// Integrate from wall time `from` to `to` (ns) under `tau`, with RK4 steps no longer than
    /// the configured substep.
    fn advance(&mut self, from: u64, to: u64, tau: &VecN<N>, max_step_ns: u64) -> Result<(VecN<N>, bool)> {
        let q = self.core.plant.q;
        let r = self
            .core
            .plant
            .advance_ns(to.saturating_sub(from), tau, max_step_ns)
            .map_err(|e| anyhow::anyhow!("plant: {e} at q = {:?} under tau = {:?}", q.as_slice(), tau.as_slice()))?;
        self.core.summary.saturated_steps += u64::from(r.saturated);
        Ok((r.applied, r.saturated))
    }

    /// The simulated arm lives on the wall clock: at each deadline t_k it integrates the
    /// dynamics from t_(k-1) to t_k, applying each command from the moment it was sent (its
    /// stamp) — a zero-order hold with the true compute and transport latency — and publishes
    /// the state of t_k stamped t_k.
    fn realtime(&mut self, period_ns: u64, end_ns: Option<u64>) -> Result<()> {
        tracing::info!(
            "{}",
            transport::rt::apply_to_current_thread(&transport::rt::RtRequest::default()).line()
        );
        let max_step = period_ns / u64::from(self.core.plant.substeps.max(1));
        let start = now_ns();
        let mut sched = Schedule::starting_at(start + period_ns, period_ns);
        let mut sim_ns = start + period_ns; // the wall time the plant state corresponds to
        let mut applied = VecN::<N>::zeros();
        tracing::info!("brakes on: holding q0 until the first command arrives");
        while !self.stop.is_set() {
            let wake = sched.wait_with(self.wait);
            self.side
                .stats
                .lateness
                .record(wake.now_ns.saturating_sub(wake.deadline_ns));
            if end_ns.is_some_and(|e| wake.now_ns - start >= e) {
                break;
            }
            let target = wake.deadline_ns;
            if let Some(lost) = transport::clock::skip_stall(&mut sim_ns, target, period_ns) {
                tracing::warn!(
                    "the plant lost {:.3} s (machine stall): not integrating the gap",
                    lost as f64 / 1e9
                );
            }
            // Valid commands in order of arrival (the queue holds at most a few).
            let fresh = self.side.poll_commands()?;
            let mut saturated = false;
            for c in fresh.iter() {
                // Every command acts from the instant it was sent; until then the previous
                // torque (the watchdog's after a timeout) acts, or the brakes hold the arm.
                let at = c.stamp_ns.clamp(sim_ns, target);
                if !self.side.watchdog.braked() {
                    // The plant saturates at plant.torque_limit, which it announces as tau_max.
                    let before = self.output();
                    let (a, s) = self.advance(sim_ns, at, &before, max_step)?;
                    (applied, saturated) = (a, saturated || s);
                }
                sim_ns = at;
                self.side.take(c, wake.now_ns);
            }
            if self.side.update_watchdog(wake.now_ns) == Some(Transition::Ended) {
                // The controller ended its run (FINAL): the brakes stop the arm where it is.
                self.core.plant.qd = VecN::<N>::zeros();
            }
            if self.side.watchdog.braked() {
                sim_ns = target; // brakes: the arm holds q0
            } else {
                let cmd = self.output();
                let (a, s) = self.advance(sim_ns, target, &cmd, max_step)?;
                (applied, saturated) = (a, saturated || s);
                self.core.summary.steps += 1;
                sim_ns = target;
            }
            let mut flags = self.side.watchdog.state_flags();
            if saturated {
                flags |= state_flags::TORQUE_SATURATED;
            }
            let state = self.core.state(0, sim_ns, flags, &applied);
            self.side.publish(state)?;
            let lateness = wake.now_ns.saturating_sub(wake.deadline_ns);
            transport::service::HEARTBEAT.beat(wake.now_ns, lateness, self.core.summary.steps, flags);
        }
        tracing::info!("plant timing: {}", self.side.stats.line());
        Ok(())
    }
}

#[cfg(test)]
mod alloc_tests {
    //! The plant's period (state out, command in, RK4 step) calls the system allocator zero
    //! times once its loop thread has its pool: iceoryx2's per-loan block comes from the pool.

    use super::*;
    use transport::rt_alloc::{counted, RtAlloc};

    #[global_allocator]
    static GLOBAL: RtAlloc = RtAlloc;

    #[test]
    fn step_and_publish_never_call_the_system_allocator() {
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_slotine_li.toml");
        let s = scenario::load_plant_given(None, Some(&config)).unwrap();
        let instance = format!("alloc-plant-{}", std::process::id());
        let mut sim = Sim {
            core: ArmPlant::from_description(&s),
            side: PlantSide::new(
                PlantPorts::open(&instance, "plant").unwrap(),
                plant_info(&s, true),
                CommandCheck::from_plant(&s),
                Watchdog::from_plant(&s),
            ),
            stop: StopFlag::manual(),
            wait: WaitStrategy::Block,
        };
        // A reader, so each publish reaches a subscriber as in a run.
        let ep = transport::ipc::Endpoint::new(&instance, "controller").unwrap();
        let reader = ep.subscriber::<msgs::JointState>(msgs::names::JOINT_STATE).unwrap();
        let mut tau = VecN::<{ arm_core::model::MAX_DOF }>::zeros();
        tau[0] = 1.0;
        let period = |sim: &mut Sim<_, _, _>, n: u64| {
            let (applied, _) = sim.core.step(&tau).unwrap();
            let state = sim.core.state(n, n * 1_000_000, state_flags::LOCKSTEP, &applied);
            sim.side.ports.state.send_and_notify(state).unwrap();
            reader.latest().unwrap().unwrap();
        };
        // As the node does: the pool is taken just before the loop, after start-up.
        let pool = transport::rt_alloc::register().unwrap();
        assert!(pool.active());
        for n in 0..50 {
            period(&mut sim, n);
        }
        let ticks = 1000;
        let misses0 = pool.misses();
        let (_, n) = counted(|| {
            for k in 50..50 + ticks {
                period(&mut sim, k);
            }
        });
        // Read before the report below (the test harness's output capture allocates).
        let misses = pool.misses() - misses0;
        eprintln!("{ticks} plant periods (step + publish + notify + a reader's receive): {n:?}");
        assert_eq!(n.system, 0, "{ticks} plant periods called the system allocator: {n:?}");
        assert!(n.pool <= ticks, "{n:?}");
        assert_eq!(misses, 0, "allocations of the plant's periods missed its pool");
    }
}

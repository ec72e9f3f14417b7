//! The controller loops (real time and lockstep), generic over the arm.

use crate::guard::Guard;
use crate::recorder::{Recorder, TraceRecord};
use crate::summary::{Estimates, Summary, Timing};
use crate::timing::LoopStats;
use crate::Args;
use anyhow::{bail, Result};
use arm_core::law::{ControlLaw, LawInput, LawOutput};
use arm_core::model::{ArmModel, VecN};
use arm_core::trajectory::Trajectory;
use core::time::Duration;
use msgs::{
    names, pack, status_flags, ControllerStatus, JointState, LoopTiming, PlantInfo, PlantTiming, TorqueCommand,
    MAX_PARAMS,
};
pub use scenario::ClockMode;
use scenario::{ModelVisitor, Scenario};
use transport::clock::{now_ns, Schedule};
use transport::ipc::{Endpoint, Pub, Sub, WaitStrategy};
use transport::process::StopFlag;
use transport::rt::{apply_to_current_thread, RtRequest};
use transport::stall::{MissLog, StallWatch};

pub fn run(s: &Scenario, args: &Args, stop: &StopFlag) -> Result<Summary> {
    s.dispatch(Runner { s, args, stop })
}

struct Runner<'a> {
    s: &'a Scenario,
    args: &'a Args,
    stop: &'a StopFlag,
}

struct Io {
    state: Sub<JointState>,
    command: Pub<TorqueCommand>,
    status: Pub<ControllerStatus>,
    timing: Pub<LoopTiming>,
    plant_timing: Sub<PlantTiming>,
    plant_info: Sub<PlantInfo>,
}

impl ModelVisitor for Runner<'_> {
    type Output = Result<Summary>;
    fn visit<const N: usize, const P: usize, M: ArmModel<N, P>>(self, _truth: M, model: M) -> Self::Output {
        let (s, args) = (self.s, self.args);
        let model_names: Vec<String> = model.param_names().iter().map(|n| n.to_string()).collect();
        let fixed_theta = model.theta().as_slice().to_vec();
        let law = s.build_law::<N, P, M>(model);
        let adaptive = !law.estimates().is_empty();
        // What the estimates are: model parameters (comparable with the plant's truth), or the
        // law's own quantities (switching gains, network weight norms).
        let names_p: Vec<String> = if adaptive {
            law.estimate_names().iter().map(|n| n.to_string()).collect()
        } else {
            model_names.clone()
        };
        let truth = if names_p == model_names {
            s.plant.theta.clone()
        } else {
            Vec::new()
        };
        let initial = if adaptive {
            law.estimates().to_vec()
        } else {
            fixed_theta.clone()
        };
        if law.estimates().len() > MAX_PARAMS {
            bail!(
                "law has {} estimates, the wire carries at most {MAX_PARAMS}",
                law.estimates().len()
            );
        }

        let ep = Endpoint::new(&args.instance, "controller")?;
        let cleaned = ep.cleanup_dead_nodes();
        if cleaned > 0 {
            tracing::warn!("cleaned up {cleaned} dead iceoryx2 node(s) left by crashed processes");
        }
        let io = Io {
            state: ep.subscriber(names::JOINT_STATE)?,
            command: ep.publisher(names::TORQUE_COMMAND)?,
            status: ep.publisher(names::CONTROLLER_STATUS)?,
            timing: ep.publisher(names::LOOP_TIMING)?,
            plant_timing: ep.subscriber(names::PLANT_TIMING)?,
            plant_info: ep.subscriber(names::PLANT_INFO)?,
        };
        let plant_info = handshake(
            &io.plant_info,
            s,
            N,
            args.lockstep,
            Duration::from_secs_f64(args.peer_timeout),
            self.stop,
        )?;
        let rt_loop = RtLoop {
            clock: args.clock.unwrap_or(s.realtime.clock),
            wait: args.wait,
        };
        // The reference thread that tells machine stalls from our own overruns (real time only).
        let stall_watch = if args.lockstep {
            None
        } else {
            Some(StallWatch::start(2 * s.period_ns())?)
        };
        // The writer thread is spawned before the RT settings so it keeps normal scheduling.
        let recorder = Recorder::start(
            args.out.as_deref(),
            N,
            if adaptive { &names_p } else { &[] },
            args.lockstep,
            s.duration_s,
        )?;
        let preflight = if args.lockstep {
            apply_to_current_thread(&RtRequest::default())
        } else {
            let rt = &s.realtime;
            apply_to_current_thread(&RtRequest {
                fifo_priority: rt.fifo_priority,
                cpus: rt.cpu_affinity.clone(),
                lock_memory: rt.lock_memory,
            })
        };
        tracing::info!("{}", preflight.line());
        tracing::info!(
            instance = %args.instance,
            law = law.id().name(),
            arm = s.arm.name(),
            mode = if args.lockstep { "lockstep" } else { "realtime" },
            "controller up: {} Hz for {} s",
            s.rate_hz,
            s.duration_s
        );

        let status_every = ((s.rate_hz / s.status_rate_hz).round() as u64).max(1);
        let mut ctl = Controller::<N> {
            law,
            traj: s.build_trajectory::<N>(),
            io,
            recorder,
            stats: LoopStats::default(),
            seq: 0,
            status_seq: 0,
            status_every,
            period_ns: s.period_ns(),
            lockstep: args.lockstep,
            wait: args.wait,
            t_prev: None,
            last: None,
            misses: MissLog::with_capacity(16_384),
            plant_timing: None,
            guard: Guard::new(&s.safety)?,
            t_last: 0.0,
            clipped: false,
            stale: false,
            plant_info,
        };
        let wall0 = std::time::Instant::now();
        let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
        let ended_by = if args.lockstep {
            ctl.lockstep(s, self.stop, peer_timeout)?
        } else {
            ctl.realtime(s, &rt_loop, self.stop, peer_timeout)?
        };
        let stalls = stall_watch.map(|w| ctl.misses.classify(&w.finish(), s.period_ns()));
        let wall = wall0.elapsed().as_secs_f64();
        ctl.publish_status(true)?;

        let final_ = if adaptive {
            ctl.law.estimates().to_vec()
        } else {
            fixed_theta
        };
        let duration_s = ctl.t_last;
        let stats = std::mem::take(&mut ctl.stats);
        let (tracking, dropped) = ctl.recorder.finish()?;
        let safety = ctl.guard.finish();
        let summary = Summary {
            scenario: s.name.clone(),
            scenario_file: s.file.display().to_string(),
            controller: ctl.law.id().name().to_string(),
            plant: s.arm.name().to_string(),
            mode: if args.lockstep { "lockstep" } else { "realtime" }.to_string(),
            instance: args.instance.clone(),
            duration_s,
            wall_time_s: wall,
            speed_vs_realtime: if wall > 0.0 { duration_s / wall } else { 0.0 },
            rate_hz: s.rate_hz,
            ticks: stats.ticks,
            missed_ticks: stats.missed,
            stale_ticks: stats.stale,
            rejected_states: stats.rejected_states,
            trace_records_dropped: dropped,
            tracking,
            estimates: Estimates {
                adaptive,
                names: names_p,
                initial,
                final_,
                truth,
            },
            timing: Timing {
                lateness_us: stats.lateness.percentiles().into(),
                compute_us: stats.compute.percentiles().into(),
                state_age_us: stats.state_age.percentiles().into(),
                status_publish_us: stats.status_publish.percentiles().into(),
                period_us: stats.period.percentiles().into(),
                plant_sensor_to_command_us: ctl.plant_timing.map(|p| p.sensor_to_command.into()),
                plant_sensor_to_actuation_us: ctl.plant_timing.map(|p| p.sensor_to_actuation.into()),
                plant_lateness_us: ctl.plant_timing.map(|p| p.lateness.into()),
            },
            clock: if args.lockstep {
                "lockstep"
            } else {
                rt_loop.clock.name()
            }
            .to_string(),
            wait: args.wait.name().to_string(),
            stalls,
            safety,
            preflight,
            ended_by: ended_by.to_string(),
        };
        if let Some(out) = &args.out {
            let path = out.join("summary.json");
            let text = serde_json::to_string_pretty(&summary)?;
            std::fs::write(&path, text + "\n").map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        }
        Ok(summary)
    }
}

struct Controller<const N: usize> {
    law: Box<dyn ControlLaw<N>>,
    traj: Trajectory<N>,
    io: Io,
    recorder: Recorder,
    stats: LoopStats,
    seq: u64,
    status_seq: u64,
    status_every: u64,
    period_ns: u64,
    lockstep: bool,
    /// How lockstep waits for the next state.
    wait: WaitStrategy,
    t_prev: Option<f64>,
    /// Last state used and the law's answer to it.
    last: Option<(JointState, LawOutput<N>, LawInput<N>)>,
    /// Missed periods, classified against machine stalls at the end.
    misses: MissLog,
    /// The plant's latest timing report.
    plant_timing: Option<PlantTiming>,
    /// Validation, safe state and output limits.
    guard: Guard<N>,
    /// Trajectory time of the last tick, s.
    t_last: f64,
    /// The last command was clipped by the output limits.
    clipped: bool,
    /// The last tick found no new joint state (it reused the previous one).
    stale: bool,
    /// The announcement accepted by the handshake.
    plant_info: PlantInfo,
}

impl<const N: usize> Controller<N> {
    /// One control step on `js` at trajectory time `t`. The hot path: no allocation, no lock,
    /// no logging, no formatting.
    #[inline]
    fn tick(
        &mut self,
        js: &JointState,
        t: f64,
        wake_ns: u64,
        lateness_ns: u64,
        state_age_ns: u64,
    ) -> Result<TorqueCommand> {
        // The law runs only outside the safe state; after it, the first tick has dt = 0 so the
        // adaptation does not integrate over the time it was off.
        let allowed = self.guard.law_allowed();
        let dt = if allowed {
            self.t_prev.map_or(0.0, |tp| (t - tp).max(0.0))
        } else {
            0.0
        };
        self.t_prev = allowed.then_some(t);
        self.t_last = t;
        let input = LawInput {
            t,
            q: VecN::<N>::from_column_slice(&js.q[..N]),
            qd: VecN::<N>::from_column_slice(&js.qd[..N]),
            desired: self.traj.eval(t),
        };
        let law_out = allowed.then(|| self.law.compute(&input, dt));
        let (tau, clipped) = self.guard.command(
            law_out.as_ref(),
            self.law.estimates(),
            &input.qd,
            self.period_ns as f64 * 1e-9,
            wake_ns,
        );
        if let Some(o) = &law_out {
            // Saturation-aware adaptation: the law learns what went out (see ControlLaw::saturated).
            self.law
                .saturated(&o.tau, &tau, js.flags & msgs::state_flags::TORQUE_SATURATED != 0);
        }
        self.clipped = clipped;
        let out = LawOutput {
            tau,
            s: law_out.map_or(input.qd_err(), |o| o.s),
        };
        let stamp = if self.lockstep { js.stamp_ns } else { now_ns() };
        let cmd = TorqueCommand {
            seq: self.seq,
            stamp_ns: stamp,
            state_seq: js.seq,
            state_stamp_ns: js.stamp_ns,
            dof: N as u32,
            flags: 0,
            tau: pack(out.tau.as_slice()),
        };
        // Compute time: wake-up to command sent (real time). The notify wakes a plant or bridge
        // that waits for commands (lockstep, or a bridge forwarding each command at once); it is
        // outside the measurement: in lockstep it hands the CPU to the plant.
        let compute_ns = if self.lockstep {
            let c = now_ns().saturating_sub(wake_ns);
            self.io.command.send_and_notify(cmd)?;
            c
        } else {
            self.io.command.send(cmd)?;
            let c = now_ns().saturating_sub(wake_ns);
            self.io.command.notify()?;
            c
        };
        self.seq += 1;
        self.stats.ticks += 1;
        if !self.lockstep {
            self.stats.lateness.record(lateness_ns);
            self.stats.state_age.record(state_age_ns);
        }
        self.stats.compute.record(compute_ns);
        self.recorder.push(TraceRecord {
            t,
            seq: cmd.seq,
            state_seq: js.seq,
            q: js.q,
            qd: js.qd,
            q_des: pack(input.desired.q.as_slice()),
            qd_des: pack(input.desired.qd.as_slice()),
            tau: cmd.tau,
            theta: pack(self.law.estimates()),
            lateness_ns,
            compute_ns,
            state_age_ns,
        });
        self.last = Some((*js, out, input));
        if self.stats.ticks.is_multiple_of(self.status_every) {
            // Status and timing go out on the loop thread at the status rate; their cost is
            // measured on its own (timing.status_publish_us), outside compute_us.
            let t = now_ns();
            self.publish_status(false)?;
            self.stats.status_publish.record(now_ns().saturating_sub(t));
        }
        Ok(cmd)
    }

    fn publish_status(&mut self, finished: bool) -> Result<()> {
        let Some((js, out, input)) = &self.last else {
            return Ok(());
        };
        let mut flags = if self.lockstep { status_flags::LOCKSTEP } else { 0 };
        if finished {
            flags |= status_flags::FINISHED;
        }
        let safe_reason = self.guard.supervisor.safe().map_or(0, |r| r as u32);
        if safe_reason != 0 {
            flags |= status_flags::SAFE_STATE;
        }
        if self.clipped {
            flags |= status_flags::TORQUE_CLIPPED;
        }
        if self.stale {
            flags |= status_flags::STALE_STATE;
        }
        let stamp = if self.lockstep { js.stamp_ns } else { now_ns() };
        let est = self.law.estimates();
        self.io.status.send(ControllerStatus {
            seq: self.status_seq,
            stamp_ns: stamp,
            t: input.t,
            law_id: self.law.id() as u32,
            dof: N as u32,
            n_estimates: est.len() as u32,
            flags,
            safe_reason,
            _reserved: 0,
            theta_hat: pack(est),
            q_err: pack(input.q_err().as_slice()),
            s: pack(out.s.as_slice()),
            tau: pack(out.tau.as_slice()),
        })?;
        self.io.timing.send(
            self.stats
                .to_wire(self.status_seq, stamp, self.period_ns, self.lockstep),
        )?;
        self.status_seq += 1;
        Ok(())
    }

    /// Compute on each state as it arrives; time is the state's simulated stamp.
    fn lockstep(&mut self, s: &Scenario, stop: &StopFlag, peer_timeout: Duration) -> Result<&'static str> {
        let ticks = s.ticks();
        let mut last_seq: Option<u64> = None;
        let mut last_cmd: Option<TorqueCommand> = None;
        let mut idle = Duration::ZERO;
        let poll = Duration::from_millis(20);
        loop {
            if stop.is_set() {
                return Ok("signal");
            }
            let Some(js) = self.io.state.latest()? else {
                if idle >= peer_timeout {
                    bail!("no joint state for {:.1} s (is plant-sim-node running with --lockstep on the same --instance?)", peer_timeout.as_secs_f64());
                }
                self.io.state.wait_with(self.wait, poll)?;
                idle += poll;
                continue;
            };
            idle = Duration::ZERO;
            // A re-sent state we already answered: answer again, identically.
            if last_seq == Some(js.seq) {
                if let Some(c) = last_cmd {
                    self.io.command.send_and_notify(c)?;
                }
                continue;
            }
            if !self.guard.validate(&js, now_ns()) {
                self.stats.rejected_states += 1;
                continue;
            }
            let wake = now_ns();
            last_cmd = Some(self.tick(&js, js.stamp_ns as f64 * 1e-9, wake, 0, 0)?);
            if let Some(pt) = self.io.plant_timing.latest()? {
                self.plant_timing = Some(pt);
            }
            if let Some(pi) = self.io.plant_info.latest()? {
                self.guard.plant_announced(pi == self.plant_info, wake);
            }
            last_seq = Some(js.seq);
            if js.flags & msgs::state_flags::END_OF_RUN != 0 {
                return Ok("end_of_run");
            }
            if js.seq >= ticks {
                return Ok("duration");
            }
        }
    }

    /// Take the newest state if it passes validation (rejections are counted, logged, and put
    /// the controller in its safe state).
    #[inline]
    fn newest_state(&mut self, now: u64) -> Result<Option<JointState>> {
        match self.io.state.latest()? {
            Some(js) if self.guard.validate(&js, now) => Ok(Some(js)),
            Some(_) => {
                self.stats.rejected_states += 1;
                Ok(None)
            }
            None => Ok(None),
        }
    }

    /// Real time. `Clock::Timer`: own fixed-rate schedule on absolute deadlines, phase-locked to
    /// the plant's stamps; each tick uses the newest state. `Clock::Plant`: the plant's samples
    /// set the pace; the loop wakes on each arrival, and a sample later than 1.5 periods after
    /// the previous one counts as missed.
    fn realtime(&mut self, s: &Scenario, rt: &RtLoop, stop: &StopFlag, peer_timeout: Duration) -> Result<&'static str> {
        let period = s.period_ns();
        let peer_ns = peer_timeout.as_nanos() as u64;
        let wall_limit = (s.duration_s * 1e9) as u64 + peer_ns;
        let mut sched = Schedule::starting_at(now_ns() + period, period);
        let mut latest: Option<JointState> = None;
        let mut t0: Option<u64> = None;
        let started = now_ns();
        let mut prev_wake: Option<u64> = None;
        loop {
            // Wait for the next tick: a deadline of our own, or the plant's next sample.
            let (now, lateness, fresh) = match rt.clock {
                ClockMode::Timer => {
                    let wake = sched.wait_with(rt.wait);
                    if wake.missed > 0 {
                        let from = wake.deadline_ns - wake.missed * period;
                        self.misses.record(from, wake.now_ns, wake.missed);
                    }
                    self.stats.missed += wake.missed;
                    let fresh = self.newest_state(wake.now_ns)?;
                    (wake.now_ns, wake.now_ns.saturating_sub(wake.deadline_ns), fresh)
                }
                ClockMode::Plant => {
                    let last_stamp = latest.map_or(now_ns(), |l| l.stamp_ns);
                    let expected = last_stamp + period;
                    let deadline = last_stamp + period + period / 2;
                    let arrived = self.io.state.wait_until(rt.wait, expected, deadline)?;
                    let now = now_ns();
                    if !arrived {
                        if latest.is_some() {
                            // A late or missing sample: count it, never compute on old data.
                            self.stats.missed += 1;
                            self.misses.record(last_stamp + period, now, 1);
                            self.guard.no_fresh_sample(now);
                            if let Some(js) = latest {
                                // While safe, keep commanding the safe action.
                                if !self.guard.law_allowed() {
                                    let t = js.stamp_ns.saturating_sub(t0.unwrap_or(js.stamp_ns)) as f64 * 1e-9;
                                    self.tick(&js, t, now, 0, now.saturating_sub(js.stamp_ns))?;
                                }
                            }
                        }
                        if stop.is_set() {
                            return Ok("signal");
                        }
                        if now - started > wall_limit {
                            return Ok("wall_duration");
                        }
                        // Keep waiting for the sample; the next deadline follows the last one.
                        if let Some(l) = latest.as_mut() {
                            l.stamp_ns += period;
                        }
                        continue;
                    }
                    let fresh = self.newest_state(now)?;
                    // Lateness in this mode: how long after its stamp the sample woke us.
                    (now, fresh.map_or(0, |f| now.saturating_sub(f.stamp_ns)), fresh)
                }
            };
            if stop.is_set() {
                return Ok("signal");
            }
            self.stale = fresh.is_none() && t0.is_some();
            match fresh {
                Some(js) => {
                    latest = Some(js);
                }
                None if t0.is_some() => {
                    self.stats.stale += 1;
                    self.guard.no_fresh_sample(now);
                }
                None => {}
            }
            let Some(js) = latest else {
                if now - started > peer_ns {
                    bail!(
                        "no joint state for {:.1} s (is plant-sim-node running on the same --instance?)",
                        peer_timeout.as_secs_f64()
                    );
                }
                continue;
            };
            if t0.is_none() && rt.clock == ClockMode::Timer {
                // Phase-lock to the plant: tick a fixed time after each state is stamped, so the
                // state used is fresh (both schedules are absolute on CLOCK_MONOTONIC: no drift).
                let phase = (s.realtime.phase_after_state_s * 1e9) as u64 % period;
                let mut next = js.stamp_ns + phase;
                while next <= now {
                    next += period;
                }
                sched.rephase(next);
            }
            // A dead plant never ends a run (the controller stays safe and keeps running so a
            // restarted plant can rejoin); the wall clock does.
            if now - started > wall_limit {
                return Ok("wall_duration");
            }
            if let Some(p) = prev_wake {
                self.stats.period.record(now - p);
            }
            prev_wake = Some(now);
            // Trajectory time is the state's sample time: q~ = q(t_s) - q_d(t_s) compares the same
            // instant, and a repeated (stale) state gives dt = 0 to the adaptation.
            let t0 = *t0.get_or_insert(js.stamp_ns);
            let t = js.stamp_ns.saturating_sub(t0) as f64 * 1e-9;
            let age = now.saturating_sub(js.stamp_ns);
            self.tick(&js, t, now, lateness, age)?;
            if let Some(pt) = self.io.plant_timing.latest()? {
                self.plant_timing = Some(pt);
            }
            if let Some(pi) = self.io.plant_info.latest()? {
                self.guard.plant_announced(pi == self.plant_info, now);
            }
            if t >= s.duration_s {
                return Ok("duration");
            }
        }
    }
}

/// Wait for the plant's announcement and refuse to run against the wrong arm.
fn handshake(
    info: &Sub<PlantInfo>,
    s: &Scenario,
    dof: usize,
    lockstep: bool,
    timeout: Duration,
    stop: &StopFlag,
) -> Result<PlantInfo> {
    let t0 = std::time::Instant::now();
    let p = loop {
        if let Some(p) = info.latest()? {
            break p;
        }
        if stop.is_set() {
            bail!("stopped while waiting for the plant");
        }
        if t0.elapsed() > timeout {
            bail!(
                "no plant announced itself within {:.1} s (is plant-sim-node or a bridge running on the same --instance?)",
                timeout.as_secs_f64()
            );
        }
        info.wait(Duration::from_millis(20))?;
    };
    let mut wrong = Vec::new();
    if p.wire_version != msgs::WIRE_VERSION {
        wrong.push(format!(
            "wire version {} (this controller speaks {})",
            p.wire_version,
            msgs::WIRE_VERSION
        ));
    }
    if p.dof as usize != dof {
        wrong.push(format!("{} joints (the scenario's arm has {dof})", p.dof));
    }
    if p.model_name() != s.arm.name() {
        wrong.push(format!(
            "model {:?} (the scenario's arm is {:?})",
            p.model_name(),
            s.arm.name()
        ));
    }
    if (p.rate_hz - s.rate_hz).abs() > 1e-9 * s.rate_hz {
        wrong.push(format!("rate {} Hz (the scenario runs at {} Hz)", p.rate_hz, s.rate_hz));
    }
    if (p.lockstep != 0) != lockstep {
        wrong.push(format!("lockstep {} (this controller: {lockstep})", p.lockstep != 0));
    }
    if !wrong.is_empty() {
        bail!("refusing to control this plant: it announces {}", wrong.join(", "));
    }
    tracing::info!(
        "plant: {} with {} joints at {} Hz, wire version {}",
        p.model_name(),
        p.dof,
        p.rate_hz,
        p.wire_version
    );
    Ok(p)
}

/// How the real-time loop is paced and waits.
pub struct RtLoop {
    pub clock: ClockMode,
    pub wait: WaitStrategy,
}

#[cfg(test)]
mod alloc_tests {
    //! The tick allocates nothing after start-up, apart from the one block iceoryx2 0.10 takes
    //! per loaned sample (a reference-counted chunk state, see README). Counted on this thread
    //! only, so other tests running in parallel do not disturb the count.

    use super::*;
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    struct Counting;
    thread_local! {
        static COUNTING: Cell<bool> = const { Cell::new(false) };
        static ALLOCS: Cell<u64> = const { Cell::new(0) };
    }
    // SAFETY: forwards to the system allocator; the thread-locals are const-initialised and
    // never allocate.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, l: Layout) -> *mut u8 {
            if COUNTING.with(|c| c.get()) {
                ALLOCS.with(|a| a.set(a.get() + 1));
            }
            unsafe { System.alloc(l) }
        }
        unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
            unsafe { System.dealloc(p, l) }
        }
        unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
            if COUNTING.with(|c| c.get()) {
                ALLOCS.with(|a| a.set(a.get() + 1));
            }
            unsafe { System.realloc(p, l, n) }
        }
    }
    #[global_allocator]
    static GLOBAL: Counting = Counting;

    fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
        ALLOCS.with(|a| a.set(0));
        COUNTING.with(|c| c.set(true));
        let r = f();
        COUNTING.with(|c| c.set(false));
        (r, ALLOCS.with(|a| a.get()))
    }

    struct Probe<'a> {
        s: &'a Scenario,
    }
    impl ModelVisitor for Probe<'_> {
        type Output = (u64, u64, u64, u64, u64);
        fn visit<const N: usize, const P: usize, M: ArmModel<N, P>>(self, _truth: M, model: M) -> Self::Output {
            let inst = format!("alloc-{}-{}", self.s.name, std::process::id());
            let ep = Endpoint::new(&inst, "controller").unwrap();
            let plant_ep = Endpoint::new(&inst, "plant").unwrap();
            let state_pub = plant_ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
            let io = Io {
                state: ep.subscriber(names::JOINT_STATE).unwrap(),
                command: ep.publisher(names::TORQUE_COMMAND).unwrap(),
                status: ep.publisher(names::CONTROLLER_STATUS).unwrap(),
                timing: ep.publisher(names::LOOP_TIMING).unwrap(),
                plant_timing: ep.subscriber(names::PLANT_TIMING).unwrap(),
                plant_info: ep.subscriber(names::PLANT_INFO).unwrap(),
            };
            let mut ctl = Controller::<N> {
                law: self.s.build_law::<N, P, M>(model),
                traj: self.s.build_trajectory::<N>(),
                io,
                recorder: Recorder::start(None, N, &[], false, 1.0).unwrap(),
                stats: LoopStats::default(),
                seq: 0,
                status_seq: 0,
                status_every: 10,
                period_ns: 1_000_000,
                lockstep: false,
                wait: WaitStrategy::Block,
                t_prev: None,
                last: None,
                misses: MissLog::with_capacity(16),
                plant_timing: None,
                guard: Guard::new(&self.s.safety).unwrap(),
                t_last: 0.0,
                clipped: false,
                stale: false,
                plant_info: PlantInfo::default(),
            };
            let mut js = JointState {
                dof: N as u32,
                ..Default::default()
            };
            // Warm-up: first sends set up connections and lazily allocated state.
            for k in 0..50 {
                js.seq = k;
                state_pub.send(js).unwrap();
                let got = ctl.io.state.latest().unwrap().unwrap();
                ctl.tick(&got, k as f64 * 1e-3, now_ns(), 1000, 2000).unwrap();
            }
            let ticks = 1000u64;
            let (mut recv, mut tick) = (0, 0);
            for k in 50..50 + ticks {
                js.seq = k;
                js.q[0] = (k as f64 * 1e-3).sin();
                state_pub.send(js).unwrap();
                let (got, a) = counted(|| ctl.io.state.latest().unwrap().unwrap());
                recv += a;
                let (_, a) = counted(|| ctl.tick(&got, k as f64 * 1e-3, now_ns(), 1000, 2000).unwrap());
                tick += a;
            }
            // The same tick without any publish: law, trajectory, statistics and trace only.
            let (_, pure) = counted(|| {
                for k in 0..ticks {
                    let input = LawInput {
                        t: k as f64 * 1e-3,
                        q: VecN::<N>::zeros(),
                        qd: VecN::<N>::zeros(),
                        desired: ctl.traj.eval(k as f64 * 1e-3),
                    };
                    let out = ctl.law.compute(&input, 1e-3);
                    ctl.stats.compute.record(k);
                    ctl.recorder.push(TraceRecord {
                        t: 0.0,
                        seq: k,
                        state_seq: k,
                        q: [0.0; msgs::MAX_DOF],
                        qd: [0.0; msgs::MAX_DOF],
                        q_des: [0.0; msgs::MAX_DOF],
                        qd_des: [0.0; msgs::MAX_DOF],
                        tau: pack(out.tau.as_slice()),
                        theta: pack(ctl.law.estimates()),
                        lateness_ns: 0,
                        compute_ns: 0,
                        state_age_ns: 0,
                    });
                }
            });
            let sends = ticks + 2 * (ticks / ctl.status_every);
            drop(ctl.recorder.finish());
            (ticks, recv, tick, sends, pure)
        }
    }

    #[test]
    fn tick_allocates_only_the_iceoryx2_loan_for_every_law() {
        // Every shipped scenario: all laws, every arm.
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let files = scenario::files::shipped(&config).unwrap();
        let mut laws = std::collections::BTreeSet::new();
        for path in &files {
            let f = path.display();
            let s = scenario::load(path).unwrap();
            laws.insert(s.controller.law.name());
            let (ticks, recv, tick, sends, pure) = s.dispatch(Probe { s: &s });
            eprintln!("{f}: {ticks} ticks: {tick} allocations in tick (publishes {sends} samples), {recv} in receive, {pure} in law + statistics + trace");
            assert_eq!(
                pure, 0,
                "{f}: law + statistics + trace allocated {pure} times in {ticks} ticks"
            );
            assert_eq!(recv, 0, "{f}: receive allocated {recv} times in {ticks} ticks");
            assert!(tick <= sends, "{f}: {tick} allocations in {ticks} ticks with {sends} samples published (at most one per loan expected)");
        }
        let all: std::collections::BTreeSet<_> = arm_core::law::LawId::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(
            laws, all,
            "every law must have a shipped scenario (and so be checked here)"
        );
    }
}

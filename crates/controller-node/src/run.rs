//! The controller loops (real time and lockstep), generic over the arm.

use crate::guard::{Guard, Request, SafetyReport};
use crate::ports::{InProcess, Ipc, Outlet, Wire};
use crate::recorder::{Recorder, TraceRecord};
use crate::summary::{Estimates, Summary, Timing};
use crate::timing::{LoopStats, Phase, TickProfile};
use crate::Args;
use anyhow::{bail, Result};
use arm_core::law::{ControlLaw, LawInput, LawOutput};
use arm_core::model::{pad, Arm, ArmModel, MAX_DOF};
use arm_core::safety::SafeReason;
use arm_core::task::MAX_TASK;
use arm_core::trajectory::Trajectory;
use core::time::Duration;
use msgs::{
    command_flags, names, pack, status_flags, ControllerStatus, JointState, PlantInfo, PlantTiming, TorqueCommand,
    MAX_PARAMS,
};
pub use scenario::ClockMode;
use scenario::Scenario;
use std::time::Instant;
use transport::clock::{now_ns, Schedule};
use transport::ipc::{peer_state, Endpoint, PeerState, Sub, WaitStrategy};
use transport::process::StopFlag;
use transport::rt::{apply_to_current_thread, RtRequest};
use transport::stall::{MissLog, StallWatch};

/// The run's summary, or `None` when a stop request came before the plant announced itself.
pub fn run(s: &Scenario, args: &Args, stop: &StopFlag) -> Result<Option<Summary>> {
    Runner { s, args, stop }.run()
}

/// Every arm runs as one model type, padded to MAX_DOF joints (see `arm_core::model::dynamic`):
/// the loop below is compiled once; `n` is the arm's own number of joints.
const N: usize = MAX_DOF;

struct Runner<'a> {
    s: &'a Scenario,
    args: &'a Args,
    stop: &'a StopFlag,
}

struct Io<W: Wire = Ipc> {
    state: W::State,
    command: W::Command,
    status: W::Status,
    timing: W::Timing,
    events: W::Events,
    plant_timing: W::PlantTiming,
    plant_info: W::PlantInfo,
    /// The control service (`armctl stop`), served off the hot path at the status rate.
    control: W::Control,
}

/// What the controller is made of before it meets a plant: the law, its model, and what its
/// estimates are (`final_` is filled at the end).
struct Parts {
    law: Box<dyn ControlLaw<N>>,
    gravity: Arm,
    dof: usize,
    est: Estimates,
}

impl Parts {
    fn new(s: &Scenario) -> Result<Self> {
        let model = s.controller_model();
        let n = model.dof();
        let model_names: Vec<String> = model.param_names().iter().map(|n| n.to_string()).collect();
        let fixed_theta = model.theta_vec();
        let gravity = model.clone();
        let law = s.controller_law().map_err(|e| anyhow::anyhow!("{e}"))?;
        let adaptive = !law.estimates().is_empty();
        // What the estimates are: model parameters (comparable with the plant's truth), or the
        // law's own quantities (switching gains, network weight norms).
        let names_p: Vec<String> = if adaptive {
            law.estimate_names().iter().map(|n| n.to_string()).collect()
        } else {
            model_names.clone()
        };
        let truth = if names_p == model_names {
            s.controller_truth()
        } else {
            Vec::new()
        };
        let initial = if adaptive {
            law.estimates().to_vec()
        } else {
            fixed_theta
        };
        if law.estimates().len() > MAX_PARAMS {
            bail!(
                "law has {} estimates, the wire carries at most {MAX_PARAMS}",
                law.estimates().len()
            );
        }
        Ok(Self {
            law,
            gravity,
            dof: n,
            est: Estimates {
                adaptive,
                names: names_p,
                initial,
                final_: Vec::new(),
                truth,
            },
        })
    }

    /// The recorder of the run: on a writer thread (`inline` false, the node) or on the
    /// caller's (the in-process engine).
    fn recorder(&self, s: &Scenario, out: Option<&std::path::Path>, lockstep: bool, inline: bool) -> Result<Recorder> {
        let task = s.task.as_ref().map_or(0, |t| t.dim());
        let names: &[String] = if self.est.adaptive { &self.est.names } else { &[] };
        if inline {
            Recorder::inline(out, self.dof, task, names, s.duration_s)
        } else {
            Recorder::start(out, self.dof, task, names, lockstep, s.duration_s)
        }
    }

    /// The controller, with its ports, around this law.
    #[allow(clippy::too_many_arguments)]
    fn controller<W: Wire>(
        self,
        s: &Scenario,
        io: Io<W>,
        recorder: Recorder,
        plant_info: PlantInfo,
        lockstep: bool,
        wait: WaitStrategy,
    ) -> Result<(Controller<W>, Estimates)> {
        let status_every = ((s.rate_hz / s.status_rate_hz).round() as u64).max(1);
        let ctl = Controller {
            law: self.law,
            gravity: self.gravity,
            dof: self.dof,
            traj: s.build_trajectory::<N>(),
            io,
            recorder,
            stats: LoopStats::default(),
            seq: 0,
            status_seq: 0,
            status_every,
            period_ns: s.period_ns(),
            lockstep,
            wait,
            t_prev: None,
            last: None,
            misses: MissLog::with_capacity(16_384),
            plant_timing: None,
            guard: Guard::new(&s.safety, &plant_info, lockstep).map_err(|e| anyhow::anyhow!(e))?,
            t_last: 0.0,
            clipped: false,
            stale: false,
            plant_info,
            answered: None,
            rejected: false,
            elapsed_s: 0.0,
            control_due: false,
            control_served: now_ns(),
            status_period_ns: (1e9 / s.status_rate_hz) as u64,
            profile: None,
        };
        Ok((ctl, self.est))
    }
}

/// What the summary takes from the run's surroundings rather than from the controller.
struct Facts<'a> {
    instance: &'a str,
    lockstep: bool,
    wait: WaitStrategy,
    clock: &'static str,
    wall_s: f64,
    stalls: Option<records::StallReport>,
    preflight: records::RtReport,
}

/// The run's summary, from the controller at its end (one implementation for the node and the
/// engine).
fn summarize<W: Wire>(s: &Scenario, mut ctl: Controller<W>, mut est: Estimates, end: End, f: Facts) -> Result<Summary> {
    est.final_ = if est.adaptive {
        ctl.law.estimates().to_vec()
    } else {
        est.initial.clone()
    };
    // Lockstep: the simulated time covered; real time: the controller's own clock.
    let duration_s = if f.lockstep { ctl.t_last } else { ctl.elapsed_s };
    let stats = std::mem::take(&mut ctl.stats);
    let (tracking, dropped) = ctl.recorder.finish()?;
    let safety = ctl.guard.finish();
    let fault = end.fault(&safety);
    let wall = f.wall_s;
    Ok(Summary {
        scenario: s.name.clone(),
        scenario_file: s.file.display().to_string(),
        controller: ctl.law.id().name().to_string(),
        plant: s.arm.name().to_string(),
        mode: if f.lockstep { "lockstep" } else { "realtime" }.to_string(),
        instance: f.instance.to_string(),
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
        estimates: est,
        timing: Timing {
            lateness_us: crate::timing::micros(stats.lateness.percentiles()),
            compute_us: crate::timing::micros(stats.compute.percentiles()),
            state_age_us: crate::timing::micros(stats.state_age.percentiles()),
            status_publish_us: crate::timing::micros(stats.status_publish.percentiles()),
            period_us: crate::timing::micros(stats.period.percentiles()),
            plant_sensor_to_command_us: ctl
                .plant_timing
                .map(|p| crate::timing::micros_wire(p.sensor_to_command)),
            plant_sensor_to_actuation_us: ctl
                .plant_timing
                .map(|p| crate::timing::micros_wire(p.sensor_to_actuation)),
            plant_lateness_us: ctl.plant_timing.map(|p| crate::timing::micros_wire(p.lateness)),
            tick_phases_us: ctl.profile.as_ref().map(|p| p.summary()),
        },
        clock: f.clock.to_string(),
        wait: f.wait.name().to_string(),
        stalls: f.stalls,
        safety,
        preflight: f.preflight,
        ended_by: end.name().to_string(),
        fault,
    })
}

/// summary.json of a run directory, written atomically.
fn write_summary(out: &std::path::Path, summary: &Summary) -> Result<()> {
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(summary)?;
    crate::summary::write_atomic(&path, &(text + "\n"))
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

impl Runner<'_> {
    fn run(self) -> Result<Option<Summary>> {
        let (s, args) = (self.s, self.args);
        let parts = Parts::new(s)?;
        let n = parts.dof;

        let ep = Endpoint::new(&args.instance, "controller")?;
        let cleaned = ep.cleanup_dead_nodes();
        if cleaned > 0 {
            tracing::warn!("cleaned up {cleaned} dead iceoryx2 node(s) left by crashed processes");
        }
        let io: Io<Ipc> = Io {
            state: ep.subscriber(names::JOINT_STATE)?,
            command: ep.publisher(names::TORQUE_COMMAND)?,
            status: ep.publisher(names::CONTROLLER_STATUS)?,
            timing: ep.publisher(names::LOOP_TIMING)?,
            events: ep.publisher(names::EVENTS)?,
            plant_timing: ep.subscriber(names::PLANT_TIMING)?,
            plant_info: ep.subscriber(names::PLANT_INFO)?,
            control: transport::control::Server::new(&ep)?,
        };
        // After the publishers: a second controller of the instance fails above, not here.
        let _announced = crate::announce::announce(s, args, parts.law.id().name(), &parts.est.names, &parts.est.truth);
        // Requests during the handshake are answered too: a stop then makes the run start in
        // its safe state.
        let mut pending_stop: Option<Request> = None;
        let Some(plant_info) = handshake(
            &io.plant_info,
            s,
            n,
            args.lockstep,
            Duration::from_secs_f64(args.peer_timeout),
            self.stop,
            &mut || {
                io.control
                    .serve(|req| crate::control::before_start(req, &mut pending_stop, now_ns()))
                    .map(|_| ())
            },
        )?
        else {
            return Ok(None);
        };
        // systemd (Type=notify): ready now the plant answered; the loop's heartbeat feeds it.
        // Its thread is spawned before the RT settings, so it keeps normal scheduling.
        let _service = crate::service::ready(s, args, parts.law.id().name(), self.stop);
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
        let recorder = parts.recorder(s, args.out.as_deref(), args.lockstep, false)?;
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
            law = parts.law.id().name(),
            arm = s.arm.name(),
            mode = if args.lockstep { "lockstep" } else { "realtime" },
            "controller up: {} Hz for {} s",
            s.rate_hz,
            s.duration_s
        );
        log_h_precondition(s);

        let (mut ctl, est) = parts.controller(s, io, recorder, plant_info, args.lockstep, args.wait)?;
        if args.profile {
            ctl.profile = Some(Box::default());
        }
        if let Some(req) = pending_stop {
            ctl.guard.operator(records::ControlCommand::Stop, req, now_ns());
        }
        let wall0 = std::time::Instant::now();
        let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
        // However the loop ends, the run is summarised: an error of the loop (IPC, the plant
        // lost) is the reason it ended, not a reason to write nothing.
        // The loop thread's own allocation pool (iceoryx2 takes a block per loaned sample),
        // taken after start-up so that start-up's long-lived blocks do not fill it.
        let pool = transport::rt_alloc::register_loop();
        let end = if args.lockstep {
            ctl.lockstep(s, self.stop, peer_timeout, &args.instance)
        } else {
            ctl.realtime(s, &rt_loop, self.stop, peer_timeout)
        }
        .unwrap_or_else(|e| End::Fault(format!("{e:#}")));
        if let Err(e) = ctl.send_final() {
            tracing::debug!("final command not sent: {e:#}");
        }
        transport::rt_alloc::report_loop(&pool);
        drop(pool);
        let stalls = stall_watch.map(|w| ctl.misses.classify(&w.finish(), s.period_ns()));
        let wall = wall0.elapsed().as_secs_f64();
        if let Err(e) = ctl.publish_status(true) {
            tracing::debug!("final status not sent: {e:#}");
        }
        let facts = Facts {
            instance: &args.instance,
            lockstep: args.lockstep,
            wait: args.wait,
            clock: if args.lockstep {
                "lockstep"
            } else {
                rt_loop.clock.name()
            },
            wall_s: wall,
            stalls,
            preflight,
        };
        let summary = summarize(s, ctl, est, end, facts)?;
        if let Some(out) = &args.out {
            write_summary(out, &summary)?;
        }
        Ok(Some(summary))
    }
}

/// Source 003 checks the H term before choosing full or approximate IDC.
fn log_h_precondition(s: &Scenario) {
    if matches!(
        s.controller.law,
        arm_core::law::LawId::TaskIdcPid | arm_core::law::LawId::TaskApproxIdcHinf
    ) {
        match s.h_precondition() {
            Ok(p) => tracing::info!("{}", p.line()),
            Err(e) => tracing::warn!("source 003 IDC pre-condition not evaluated: {e}"),
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
enum End {
    /// Its duration: simulated (lockstep) or on the controller's own clock (real time).
    Duration,
    /// The plant said so (END_OF_RUN).
    PlantEnded,
    /// SIGINT / SIGTERM.
    Signal,
    /// Something ended it early: the plant lost, an IPC error.
    Fault(String),
}

impl End {
    fn name(&self) -> &'static str {
        match self {
            End::Duration => "duration",
            End::PlantEnded => "end_of_run",
            End::Signal => "signal",
            End::Fault(_) => "fault",
        }
    }

    /// The one-line reason when a fault ended the run or left it in the safe state.
    fn fault(&self, safety: &SafetyReport) -> Option<String> {
        if let End::Fault(why) = self {
            return Some(why.clone());
        }
        // A safe state at the end is the run's fault when it would not have ended by itself, or
        // had lasted longer than a machine stall makes one (a stale blip in the last few ms of a
        // run on a VM is not a fault that ended it).
        if safety.final_state == "normal" || !(safety.final_safe_latched || safety.final_safe_s >= FAULT_SAFE_S) {
            return None;
        }
        // An operator's stop is what someone asked for, not a fault of the run.
        if safety.final_state == format!("safe ({})", SafeReason::OperatorStop.name()) {
            return None;
        }
        let reason = safety
            .final_state
            .strip_prefix("safe (")
            .and_then(|r| r.strip_suffix(')'));
        let mut why = format!("the run ended in the safe state ({})", reason.unwrap_or("?"));
        if safety.rejected_states > 0 {
            why += &format!(", {} states rejected", safety.rejected_states);
        }
        if let Some(first) = safety.events.iter().find(|e| e.kind == "rejected") {
            why += &format!(" (first: {})", first.detail);
        }
        Some(why)
    }
}

struct Controller<W: Wire = Ipc> {
    law: Box<dyn ControlLaw<N>>,
    /// The controller's model at its scenario parameters (fixed, or the initial estimates):
    /// g^(q) for a safe action that compensates gravity.
    gravity: Arm,
    /// The arm's joints, <= N (the rest of every vector is padding).
    dof: usize,
    traj: Trajectory<N>,
    io: Io<W>,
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
    /// The last state answered (valid or not): the final command of a real-time run answers it.
    answered: Option<JointState>,
    /// The state this tick answers was rejected.
    rejected: bool,
    /// Real time: the controller's own clock from the first tick to the last, s.
    elapsed_s: f64,
    /// A status went out since the control service was last served.
    control_due: bool,
    /// When the control service was last served (CLOCK_MONOTONIC), ns.
    control_served: u64,
    /// The status period on the wall clock, ns: the control service's rate while no status goes
    /// out (waiting for a state).
    status_period_ns: u64,
    /// Per-phase tick times (`--profile`); none by default.
    profile: Option<Box<TickProfile>>,
}

/// The `trace.csv` flags of a tick.
#[inline]
fn trace_bits(safe: bool, stale: bool, clipped: bool, state_flags: u32, rejected: bool) -> u32 {
    use crate::recorder::trace_flags as f;
    let saturated = state_flags & msgs::state_flags::TORQUE_SATURATED != 0;
    [
        (safe, f::SAFE),
        (stale, f::STALE),
        (clipped, f::CLIPPED),
        (saturated, f::SATURATED),
        (rejected, f::REJECTED),
    ]
    .iter()
    .fold(0, |acc, (on, bit)| if *on { acc | bit } else { acc })
}

impl<W: Wire> Controller<W> {
    /// `p` of the tick ends now (`--profile` only).
    #[inline]
    fn lap(&mut self, p: Phase) {
        if let Some(pr) = self.profile.as_deref_mut() {
            pr.lap(p);
        }
    }

    /// A tick starts at `t_ns` (`--profile` only).
    #[inline]
    fn profile_start(&mut self, t_ns: u64) {
        if let Some(pr) = self.profile.as_deref_mut() {
            pr.start(t_ns);
        }
    }

    /// One control step at trajectory time `t`: the law on `used` (the newest valid state),
    /// the command paired with `answer` (the newest state received, which a rejected state
    /// makes differ from `used`: it is answered with the safe action, so the plant applies it).
    /// The hot path: no allocation, no lock, no logging, no formatting.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn tick(
        &mut self,
        used: &JointState,
        answer: &JointState,
        t: f64,
        wake_ns: u64,
        lateness_ns: u64,
        state_age_ns: u64,
        flags: u32,
    ) -> Result<TorqueCommand> {
        self.guard.set_tick(t, answer.stamp_ns);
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
            q: pad::<N>(&used.q[..self.dof]),
            qd: pad::<N>(&used.qd[..self.dof]),
            desired: self.traj.eval(t),
        };
        let law_out = allowed.then(|| self.law.compute(&input, dt));
        self.lap(Phase::Law);
        let gravity = &self.gravity;
        let fault = if law_out.is_some() { self.law.fault() } else { None };
        let (tau, clipped, safe) = self.guard.command(
            law_out.as_ref(),
            fault,
            self.law.estimates(),
            &pad::<N>(&answer.qd[..self.dof]),
            self.period_ns as f64 * 1e-9,
            wake_ns,
            || gravity.gravity(&input.q),
        );
        self.clipped = clipped;
        let stamp = if self.lockstep { answer.stamp_ns } else { now_ns() };
        let cmd = TorqueCommand {
            seq: self.seq,
            stamp_ns: stamp,
            state_seq: answer.seq,
            state_stamp_ns: answer.stamp_ns,
            dof: self.dof as u32,
            flags: flags | if safe { command_flags::SAFE } else { 0 },
            tau: pack(tau.as_slice()),
        };
        self.lap(Phase::Guard);
        // Compute time: wake-up to command sent (real time). The notify wakes a plant or bridge
        // that waits for commands (lockstep, or a bridge forwarding each command at once); it is
        // outside the measurement: in lockstep it hands the CPU to the plant.
        let compute_ns = if self.lockstep {
            let c = now_ns().saturating_sub(wake_ns);
            self.io.command.send_and_notify(cmd)?;
            self.lap(Phase::Publish);
            c
        } else {
            self.io.command.send(cmd)?;
            let c = now_ns().saturating_sub(wake_ns);
            self.lap(Phase::Publish);
            self.io.command.notify()?;
            self.lap(Phase::Notify);
            c
        };
        // Everything below is off the critical path (state in, torque out): it runs after the
        // command is handed to iceoryx2.
        if let Some(o) = &law_out {
            // Saturation-aware adaptation: the law learns what went out (see ControlLaw::saturated).
            // Before the next compute, so its meaning is unchanged.
            self.law
                .saturated(&o.tau, &tau, used.flags & msgs::state_flags::TORQUE_SATURATED != 0);
        }
        let out = LawOutput {
            tau,
            s: law_out.map_or(input.qd_err(), |o| o.s),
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
            state_seq: answer.seq,
            q: used.q,
            qd: used.qd,
            q_des: pack(input.desired.q.as_slice()),
            qd_des: pack(input.desired.qd.as_slice()),
            x: self
                .law
                .task_state()
                .map_or([0.0; MAX_TASK], |st| pack(st.x.as_slice())),
            xd: self
                .law
                .task_state()
                .map_or([0.0; MAX_TASK], |st| pack(st.xd.as_slice())),
            tau: cmd.tau,
            theta: pack(self.law.estimates()),
            lateness_ns,
            compute_ns,
            state_age_ns,
            flags: trace_bits(safe, self.stale, clipped, answer.flags, self.rejected),
        });
        self.answered = Some(*answer);
        self.last = Some((*used, out, input));
        self.lap(Phase::After);
        if self.stats.ticks.is_multiple_of(self.status_every) {
            // Status and timing go out on the loop thread at the status rate; their cost is
            // measured on its own (timing.status_publish_us), outside compute_us.
            let t = now_ns();
            self.publish_status(false)?;
            self.stats.status_publish.record(now_ns().saturating_sub(t));
            self.control_due = true;
        }
        Ok(cmd)
    }
}

impl Controller<Ipc> {
    /// Answer the control service's queued requests, where the status is published: after a
    /// tick that published one, or a status period after the last time while no tick runs
    /// (waiting for a state). Never inside the tick; a stop takes effect on the next tick.
    fn serve_control(&mut self) -> Result<()> {
        let now = now_ns();
        if !self.control_due && now.saturating_sub(self.control_served) < self.status_period_ns {
            return Ok(());
        }
        self.control_due = false;
        self.control_served = now;
        let (control, guard, t) = (&self.io.control, &mut self.guard, self.t_last);
        control.serve(|req| crate::control::answer(guard, req, t, now))?;
        Ok(())
    }
}

impl<W: Wire> Controller<W> {
    /// A trajectory that starts from the measured pose (`move_to`, a first motion) takes it from
    /// the first valid state, before the law's first tick on it: the arm is held where it is,
    /// never pulled to where a scenario guessed it would be. Once; no allocation.
    #[inline]
    fn start_trajectory(&mut self, first_valid: &JointState, t: f64) {
        if self.traj.needs_start() {
            self.traj.start_from(t, &pad::<N>(&first_valid.q[..self.dof]));
        }
    }

    /// Real time: the controller is ending its run on purpose; its last command (the safe
    /// action on the newest state) says so, so the plant's watchdog engaging next is expected.
    /// Lockstep flags the answer to the last state instead.
    fn send_final(&mut self) -> Result<()> {
        let (Some(answer), false) = (self.answered, self.lockstep) else {
            return Ok(());
        };
        let q = pad::<N>(&answer.q[..self.dof]);
        let gravity = &self.gravity;
        let tau = self
            .guard
            .safe_command(&pad::<N>(&answer.qd[..self.dof]), || gravity.gravity(&q));
        self.io.command.send_and_notify(TorqueCommand {
            seq: self.seq,
            stamp_ns: now_ns(),
            state_seq: answer.seq,
            state_stamp_ns: answer.stamp_ns,
            dof: self.dof as u32,
            flags: command_flags::FINAL | command_flags::SAFE,
            tau: pack(tau.as_slice()),
        })?;
        self.seq += 1;
        Ok(())
    }
}

impl Controller<Ipc> {
    /// Fold in the plant's latest timing report and announcement.
    #[inline]
    fn plant_reports(&mut self, now: u64) -> Result<()> {
        if let Some(pt) = self.io.plant_timing.latest()? {
            self.guard.plant_rejected_commands(pt.rejected_commands);
            self.plant_timing = Some(pt);
        }
        if let Some(pi) = self.io.plant_info.latest()? {
            let accepted = self.plant_info;
            self.guard.plant_announced(&pi, &accepted, now);
        }
        Ok(())
    }
}

impl<W: Wire> Controller<W> {
    /// Status, timing and the guard's events queued since the last status (before the first
    /// tick: the events only).
    fn publish_status(&mut self, finished: bool) -> Result<()> {
        self.publish_events()?;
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
            dof: self.dof as u32,
            n_estimates: est.len() as u32,
            flags,
            safe_reason,
            _reserved: 0,
            theta_hat: pack(est),
            // The law's own error: q~, or x~ of a task-space law (its first m entries).
            q_err: match self.law.task_state() {
                Some(st) => pack((st.x - input.desired.q.fixed_rows::<MAX_TASK>(0)).as_slice()),
                None => pack(input.q_err().as_slice()),
            },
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

    /// The guard's queued events, oldest first, then one notification for the lot.
    fn publish_events(&mut self) -> Result<()> {
        let events = &self.io.events;
        if self.guard.outbox.drain(|e| events.send(e).map(|_| ()))? > 0 {
            events.notify()?;
        }
        Ok(())
    }
}

/// What a lockstep run carries from one state to the next.
#[derive(Default)]
struct Lockstep {
    /// States answered so far.
    answered: u64,
    /// The newest valid state.
    latest: Option<JointState>,
}

impl<W: Wire> Controller<W> {
    /// One new lockstep state: validate it, tick on it (the safe action if it was rejected),
    /// and say whether the run ends with this answer. The one implementation of a lockstep step,
    /// for the node (over IPC) and the in-process engine. Returns the command, the end, and the
    /// wake-up time the tick used.
    #[inline]
    fn lockstep_state(
        &mut self,
        js: &JointState,
        ticks: u64,
        cursor: &mut Lockstep,
    ) -> Result<(TorqueCommand, Option<End>, u64)> {
        let js = *js;
        let wake = now_ns();
        let valid = self.guard.validate(&js, wake);
        self.lap(Phase::Validate);
        if valid {
            cursor.latest = Some(js);
        } else {
            self.stats.rejected_states += 1;
        }
        self.rejected = !valid;
        // A rejected state's stamp is suspect: the trajectory time moves on by at most the
        // one period a lockstep plant steps per state.
        let stamp_s = js.stamp_ns as f64 * 1e-9;
        let t = if valid {
            stamp_s
        } else {
            stamp_s.clamp(self.t_last, self.t_last + self.period_ns as f64 * 1e-9)
        };
        // Each lockstep state is one step: the run is over after ticks + 1 of them (t = 0 to
        // the duration), counted here, not read from a seq a plant could make jump.
        cursor.answered += 1;
        let end = if js.flags & msgs::state_flags::END_OF_RUN != 0 {
            Some(End::PlantEnded)
        } else if cursor.answered > ticks {
            Some(End::Duration)
        } else {
            None
        };
        if valid {
            self.start_trajectory(&js, t);
        }
        let flags = if end.is_some() { command_flags::FINAL } else { 0 };
        let cmd = self.tick(&cursor.latest.unwrap_or(js), &js, t, wake, 0, 0, flags)?;
        Ok((cmd, end, wake))
    }
}

impl Controller<Ipc> {
    /// Compute on each state as it arrives; time is the state's simulated stamp. Every state
    /// is answered: a rejected one with the safe action (paired with it, so the plant moves on
    /// instead of re-sending it forever). The run ends at its simulated duration, at the plant's
    /// END_OF_RUN, or with a fault when the plant is gone (its node dead or left, checked twice a
    /// second while waiting) or silent for `peer_timeout`.
    fn lockstep(&mut self, s: &Scenario, stop: &StopFlag, peer_timeout: Duration, instance: &str) -> Result<End> {
        let ticks = s.ticks();
        let mut answered_seq: Option<u64> = None;
        let mut cursor = Lockstep::default();
        let mut last_cmd: Option<TorqueCommand> = None;
        let mut idle_since: Option<Instant> = None;
        let mut checked = Instant::now();
        // A plant seen alive that then disappears has left; one never seen (a bridge whose node
        // has another name) is only timed out.
        let seen_alive = peer_state(instance, PLANT_ROLE)? == PeerState::Alive;
        let poll = Duration::from_millis(20);
        loop {
            if stop.is_set() {
                return Ok(End::Signal);
            }
            if self.profile.is_some() {
                self.profile_start(now_ns());
            }
            let Some(js) = self.io.state.latest()? else {
                let since = *idle_since.get_or_insert_with(Instant::now);
                if since.elapsed() >= peer_timeout {
                    return Ok(End::Fault(format!(
                        "no joint state for {:.1} s in lockstep (the plant stopped answering; see --peer-timeout)",
                        peer_timeout.as_secs_f64()
                    )));
                }
                if seen_alive && checked.elapsed() >= LIVENESS_EVERY {
                    checked = Instant::now();
                    match peer_state(instance, PLANT_ROLE)? {
                        PeerState::Alive => {}
                        PeerState::Dead => {
                            return Ok(End::Fault(
                                "the plant is gone before the end of the lockstep run (its process died: its iceoryx2 node is dead)".into(),
                            ))
                        }
                        PeerState::Absent => {
                            return Ok(End::Fault(
                                "the plant is gone before the end of the lockstep run (its iceoryx2 node was removed)".into(),
                            ))
                        }
                    }
                }
                self.serve_control()?;
                self.io.state.wait_with(self.wait, poll)?;
                continue;
            };
            idle_since = None;
            self.lap(Phase::Receive);
            // A re-sent state we already answered: answer again, identically.
            if answered_seq == Some(js.seq) {
                if let Some(c) = last_cmd {
                    self.io.command.send_and_notify(c)?;
                }
                continue;
            }
            let (cmd, end, wake) = self.lockstep_state(&js, ticks, &mut cursor)?;
            last_cmd = Some(cmd);
            answered_seq = Some(js.seq);
            self.plant_reports(wake)?;
            self.serve_control()?;
            if let Some(e) = end {
                return Ok(e);
            }
        }
    }

    /// The newest state received, if any, and whether it passed validation (rejections are
    /// counted, logged, and put the controller in its safe state).
    #[inline]
    fn newest_state(&mut self, now: u64) -> Result<Option<(JointState, bool)>> {
        self.profile_start(now);
        Ok(match self.io.state.latest()? {
            Some(js) => {
                self.lap(Phase::Receive);
                // The clock read after the receive: a state published between the wake-up and the
                // receive is not from the future.
                let valid = self.guard.validate(&js, now.max(now_ns()));
                self.lap(Phase::Validate);
                if !valid {
                    self.stats.rejected_states += 1;
                }
                Some((js, valid))
            }
            None => None,
        })
    }

    /// Real time. `Clock::Timer`: own fixed-rate schedule on absolute deadlines, phase-locked to
    /// the plant's stamps; each tick uses the newest state. `Clock::Plant`: the plant's samples
    /// set the pace; the loop wakes on each arrival, and a sample later than 1.5 periods after
    /// the previous one counts as missed. Either way the run lasts its duration on the
    /// controller's own clock from the first tick, whatever the plant's stamps do, and every
    /// state received is answered (a rejected one with the safe action).
    fn realtime(&mut self, s: &Scenario, rt: &RtLoop, stop: &StopFlag, peer_timeout: Duration) -> Result<End> {
        let period = s.period_ns();
        let peer_ns = peer_timeout.as_nanos() as u64;
        let duration_ns = (s.duration_s * 1e9) as u64;
        let mut sched = Schedule::starting_at(now_ns() + period, period);
        let mut latest: Option<JointState> = None;
        let mut answer: Option<JointState> = None;
        let mut t0: Option<u64> = None;
        let mut run_start: Option<u64> = None;
        let started = now_ns();
        let mut prev_wake: Option<u64> = None;
        // Plant clock: the stamp the next sample is expected after.
        let mut expect_after: Option<u64> = None;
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
                    let last_stamp = expect_after.unwrap_or_else(now_ns);
                    let expected = last_stamp + period;
                    let deadline = last_stamp + period + period / 2;
                    let arrived = self.io.state.wait_until(rt.wait, expected, deadline)?;
                    let now = now_ns();
                    transport::service::HEARTBEAT.beat(
                        now,
                        0,
                        self.stats.ticks,
                        self.guard.supervisor.safe().map_or(0, |r| r as u32),
                    );
                    if !arrived {
                        if let (Some(used), Some(ans)) = (latest, answer) {
                            // A late or missing sample: count it, never compute on old data.
                            self.stats.missed += 1;
                            self.misses.record(last_stamp + period, now, 1);
                            self.guard.no_fresh_sample(now);
                            // While safe, keep commanding the safe action.
                            if !self.guard.law_allowed() {
                                self.rejected = false;
                                let t = self.t_last;
                                self.tick(&used, &ans, t, now, 0, now.saturating_sub(ans.stamp_ns), 0)?;
                            }
                        }
                        if stop.is_set() {
                            return Ok(End::Signal);
                        }
                        if let Some(r) = run_start {
                            self.elapsed_s = now.saturating_sub(r) as f64 * 1e-9;
                            if now.saturating_sub(r) >= duration_ns {
                                return Ok(End::Duration);
                            }
                        }
                        // Keep waiting for the sample; the next deadline follows the last one.
                        if let Some(e) = expect_after.as_mut() {
                            *e += period;
                        }
                        self.serve_control()?;
                        continue;
                    }
                    let fresh = self.newest_state(now)?;
                    // Lateness in this mode: how long after its stamp the sample woke us.
                    (now, fresh.map_or(0, |f| now.saturating_sub(f.0.stamp_ns)), fresh)
                }
            };
            transport::service::HEARTBEAT.beat(
                now,
                lateness,
                self.stats.ticks,
                self.guard.supervisor.safe().map_or(0, |r| r as u32),
            );
            if stop.is_set() {
                return Ok(End::Signal);
            }
            self.stale = fresh.is_none() && answer.is_some();
            self.rejected = matches!(fresh, Some((_, false)));
            match fresh {
                Some((js, valid)) => {
                    answer = Some(js);
                    if valid {
                        latest = Some(js);
                        expect_after = Some(js.stamp_ns);
                    }
                }
                None if answer.is_some() => {
                    self.stats.stale += 1;
                    self.guard.no_fresh_sample(now);
                }
                None => {}
            }
            let Some(ans) = answer else {
                self.serve_control()?;
                if now - started > peer_ns {
                    return Ok(End::Fault(format!(
                        "the plant announced itself but sent no joint state for {:.1} s (see --peer-timeout)",
                        peer_timeout.as_secs_f64()
                    )));
                }
                continue;
            };
            let used = latest.unwrap_or(ans);
            if t0.is_none() && latest.is_some() && rt.clock == ClockMode::Timer {
                // Phase-lock to the plant: tick a fixed time after each state is stamped, so the
                // state used is fresh (both schedules are absolute on CLOCK_MONOTONIC: no drift).
                let phase = (s.realtime.phase_after_state_s * 1e9) as u64 % period;
                let mut next = used.stamp_ns + phase;
                while next <= now {
                    next += period;
                }
                sched.rephase(next);
            }
            let run_start = *run_start.get_or_insert(now);
            if let Some(p) = prev_wake {
                self.stats.period.record(now - p);
            }
            prev_wake = Some(now);
            // Trajectory time is the sample time of the state used: q~ = q(t_s) - q_d(t_s)
            // compares the same instant, and a repeated (stale) state gives dt = 0 to the
            // adaptation. Validation keeps stamps monotonic and within 1 ms of our clock, so it
            // never runs ahead of the run's own time.
            let t = match (latest, t0) {
                (Some(l), Some(t0)) => l.stamp_ns.saturating_sub(t0) as f64 * 1e-9,
                (Some(l), None) => {
                    t0 = Some(l.stamp_ns);
                    0.0
                }
                (None, _) => 0.0,
            };
            if let Some(l) = latest {
                self.start_trajectory(&l, t);
            }
            let age = now.saturating_sub(ans.stamp_ns);
            self.tick(&used, &ans, t, now, lateness, age, 0)?;
            self.plant_reports(now)?;
            self.serve_control()?;
            // The run's length is the controller's own clock's, never the plant's stamps'.
            self.elapsed_s = now.saturating_sub(run_start) as f64 * 1e-9;
            if now.saturating_sub(run_start) >= duration_ns {
                return Ok(End::Duration);
            }
        }
    }
}

/// A safe state that lasts to the end of a run and began this long before it is a fault of the
/// run (exit 1), even if it would have resumed by itself, s.
const FAULT_SAFE_S: f64 = 0.25;

/// The role every plant's iceoryx2 node has (`<instance>/plant`).
const PLANT_ROLE: &str = "plant";
/// How often a lockstep controller waiting for a state checks that the plant still lives.
const LIVENESS_EVERY: Duration = Duration::from_millis(500);

/// Wait for the plant's announcement and refuse to run against the wrong arm.
fn handshake(
    info: &Sub<PlantInfo>,
    s: &Scenario,
    dof: usize,
    lockstep: bool,
    timeout: Duration,
    stop: &StopFlag,
    serve_control: &mut dyn FnMut() -> Result<()>,
) -> Result<Option<PlantInfo>> {
    let t0 = std::time::Instant::now();
    let p = loop {
        if let Some(p) = info.latest()? {
            break p;
        }
        serve_control()?;
        if stop.is_set() {
            return Ok(None);
        }
        if t0.elapsed() > timeout {
            bail!(
                "no plant announced itself within {:.1} s (is plant-sim-node or a bridge running on the same --instance?)",
                timeout.as_secs_f64()
            );
        }
        info.wait(Duration::from_millis(20))?;
    };
    accept_plant(&p, s, dof, lockstep)?;
    tracing::info!(
        "plant: {} with {} joints at {} Hz, wire version {}",
        p.model_name(),
        p.dof,
        p.rate_hz,
        p.wire_version
    );
    Ok(Some(p))
}

/// Refuse to run against the wrong arm: the plant's announcement must be valid and match the
/// scenario (the node's handshake, and the in-process engine's plant).
fn accept_plant(p: &PlantInfo, s: &Scenario, dof: usize, lockstep: bool) -> Result<()> {
    if p.wire_version == msgs::WIRE_VERSION {
        if let Err(d) = p.validate() {
            bail!("refusing to control this plant: its announcement (PlantInfo) is invalid: {d}");
        }
    }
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
    Ok(())
}

/// The controller of an in-process lockstep run (crates/engine): the node's own setup,
/// lockstep step, tick, guard, recorder and summary, with no IPC ([`InProcess`] ports). The
/// caller hands it each state and applies the command it returns.
pub struct InProcessController {
    ctl: Controller<InProcess>,
    est: Estimates,
    cursor: Lockstep,
    ticks: u64,
    end: Option<End>,
    wall0: Instant,
}

impl InProcessController {
    /// `plant`: the plant's announcement, checked as the node's handshake checks it. With `out`,
    /// trace.csv and timing.csv are written there (formatted on this thread).
    pub fn new(s: &Scenario, plant: PlantInfo, out: Option<&std::path::Path>) -> Result<Self> {
        let parts = Parts::new(s)?;
        accept_plant(&plant, s, parts.dof, true)?;
        let recorder = parts.recorder(s, out, true, true)?;
        let io = Io {
            state: (),
            command: crate::ports::Discard,
            status: crate::ports::Discard,
            timing: crate::ports::Discard,
            events: crate::ports::Discard,
            plant_timing: (),
            plant_info: (),
            control: (),
        };
        let (ctl, est) = parts.controller(s, io, recorder, plant, true, WaitStrategy::Block)?;
        Ok(Self {
            ctl,
            est,
            cursor: Lockstep::default(),
            ticks: s.ticks(),
            end: None,
            wall0: Instant::now(),
        })
    }

    /// Answer one new lockstep state; `true` when the run ends with this answer (its command is
    /// flagged FINAL).
    #[inline]
    pub fn answer(&mut self, js: &JointState) -> Result<(TorqueCommand, bool)> {
        let (cmd, end, _) = self.ctl.lockstep_state(js, self.ticks, &mut self.cursor)?;
        let ended = end.is_some();
        if end.is_some() {
            self.end = end;
        }
        Ok((cmd, ended))
    }

    /// The plant's count of rejected commands (the node reads it from PlantTiming).
    pub fn plant_rejected_commands(&mut self, n: u64) {
        self.ctl.guard.plant_rejected_commands(n);
    }

    /// End the run and summarise it, as the node does. `error`: why the run could not go on
    /// (the plant diverged, say): the run's fault.
    pub fn finish(mut self, s: &Scenario, error: Option<String>) -> Result<Summary> {
        let wall = self.wall0.elapsed().as_secs_f64();
        self.ctl.publish_status(true)?;
        let end = match (error, self.end) {
            (Some(e), _) => End::Fault(e),
            (None, Some(e)) => e,
            (None, None) => End::Fault("the run stopped before its end".into()),
        };
        let facts = Facts {
            instance: "in-process",
            lockstep: true,
            wait: WaitStrategy::Block,
            clock: "lockstep",
            wall_s: wall,
            stalls: None,
            preflight: records::RtReport::default(),
        };
        summarize(s, self.ctl, self.est, end, facts)
    }
}

/// summary.json of a run directory, as the node writes it.
pub fn write_summary_json(out: &std::path::Path, summary: &Summary) -> Result<()> {
    write_summary(out, summary)
}

/// How the real-time loop is paced and waits.
pub struct RtLoop {
    pub clock: ClockMode,
    pub wait: WaitStrategy,
}

#[cfg(test)]
mod alloc_tests {
    //! The tick allocates nothing from the system allocator after start-up, publish included:
    //! the one block iceoryx2 0.10 takes per loaned sample (a reference-counted chunk state)
    //! comes from the loop thread's pool (`transport::rt_alloc`, installed here as in the
    //! binaries). Counted on this thread only, so tests running in parallel do not disturb it.

    use super::*;
    use transport::rt_alloc::{counted, Counts, RtAlloc};

    #[global_allocator]
    static GLOBAL: RtAlloc = RtAlloc;

    struct Probe<'a> {
        s: &'a Scenario,
    }
    impl Probe<'_> {
        fn run(self) -> (u64, Counts, Counts, u64, Counts, u64) {
            let model = self.s.controller_model();
            let n = model.dof();
            let inst = format!("alloc-{}-{}", self.s.name, std::process::id());
            let ep = Endpoint::new(&inst, "controller").unwrap();
            let plant_ep = Endpoint::new(&inst, "plant").unwrap();
            let state_pub = plant_ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
            let io: Io = Io {
                state: ep.subscriber(names::JOINT_STATE).unwrap(),
                command: ep.publisher(names::TORQUE_COMMAND).unwrap(),
                status: ep.publisher(names::CONTROLLER_STATUS).unwrap(),
                timing: ep.publisher(names::LOOP_TIMING).unwrap(),
                events: ep.publisher(names::EVENTS).unwrap(),
                plant_timing: ep.subscriber(names::PLANT_TIMING).unwrap(),
                plant_info: ep.subscriber(names::PLANT_INFO).unwrap(),
                control: transport::control::Server::new(&ep).unwrap(),
            };
            let mut ctl = Controller {
                gravity: model.clone(),
                law: self.s.controller_law().unwrap(),
                dof: n,
                traj: self.s.build_trajectory::<N>(),
                io,
                recorder: Recorder::start(None, n, 0, &[], false, 1.0).unwrap(),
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
                guard: Guard::new(
                    &self.s.safety,
                    &PlantInfo {
                        dof: n as u32,
                        ..Default::default()
                    }
                    .with_torque_limits(&self.s.plant.torque_limit),
                    false,
                )
                .unwrap(),
                t_last: 0.0,
                clipped: false,
                stale: false,
                plant_info: PlantInfo::default(),
                answered: None,
                rejected: false,
                elapsed_s: 0.0,
                control_due: false,
                control_served: 0,
                status_period_ns: 20_000_000,
                profile: None,
            };
            let mut js = JointState {
                dof: n as u32,
                ..Default::default()
            };
            // Warm-up: first sends set up connections and lazily allocated state.
            for k in 0..50 {
                js.seq = k;
                state_pub.send(js).unwrap();
                let got = ctl.io.state.latest().unwrap().unwrap();
                ctl.tick(&got, &got, k as f64 * 1e-3, now_ns(), 1000, 2000, 0).unwrap();
            }
            // The loop thread's pool, taken after start-up as the node's run takes it.
            let pool = transport::rt_alloc::register().unwrap();
            assert!(pool.active(), "RtAlloc must be the global allocator of this test");
            let ticks = 1000u64;
            let misses0 = pool.misses();
            let (mut recv, mut tick) = (Counts::default(), Counts::default());
            let events0 = ctl.guard.outbox.sent();
            for k in 50..50 + ticks {
                js.seq = k;
                js.q[0] = (k as f64 * 1e-3).sin();
                state_pub.send(js).unwrap();
                let (got, a) = counted(|| ctl.io.state.latest().unwrap().unwrap());
                recv.system += a.system;
                recv.pool += a.pool;
                let (_, a) = counted(|| ctl.tick(&got, &got, k as f64 * 1e-3, now_ns(), 1000, 2000, 0).unwrap());
                tick.system += a.system;
                tick.pool += a.pool;
            }
            // The same tick without any publish: law, trajectory, statistics and trace only.
            let (_, pure) = counted(|| {
                for k in 0..ticks {
                    let input = LawInput {
                        t: k as f64 * 1e-3,
                        q: arm_core::model::Joints::zeros(),
                        qd: arm_core::model::Joints::zeros(),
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
                        x: [0.0; MAX_TASK],
                        xd: [0.0; MAX_TASK],
                        tau: pack(out.tau.as_slice()),
                        theta: pack(ctl.law.estimates()),
                        lateness_ns: 0,
                        compute_ns: 0,
                        state_age_ns: 0,
                        flags: 0,
                    });
                }
            });
            // Status, timing, and the guard's events (e.g. a safe state the probe's states cause).
            let sends = ticks + 2 * (ticks / ctl.status_every) + (ctl.guard.outbox.sent() - events0);
            let misses = pool.misses() - misses0;
            drop(pool);
            drop(ctl.recorder.finish());
            (ticks, recv, tick, sends, pure, misses)
        }
    }

    #[test]
    fn the_in_process_lockstep_step_allocates_nothing_for_every_law() {
        // The engine's controller: lockstep state -> validation -> tick -> command, no IPC, the
        // recorder inline without a directory (statistics only).
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        for path in scenario::files::shipped(&config).unwrap() {
            let f = path.display();
            let s = scenario::load(&path).unwrap();
            let d = s.plant_description();
            let info = PlantInfo::unlimited(
                d.arm.name(),
                d.dof(),
                d.rate_hz,
                (d.plant.command_timeout_s * 1e9) as u64,
                true,
            )
            .with_torque_limits(&d.plant.torque_limit);
            let mut ctl = InProcessController::new(&s, info, None).unwrap();
            let n = s.controller_model().dof();
            let state = |k: u64| {
                let mut js = JointState {
                    seq: k,
                    stamp_ns: k * s.period_ns(),
                    dof: n as u32,
                    flags: msgs::state_flags::LOCKSTEP,
                    ..Default::default()
                };
                for j in 0..n {
                    js.q[j] = 0.1 * (k as f64 * 1e-3 + j as f64).sin();
                }
                js
            };
            // Warm-up: the recorder's rows grow to the run's widths, the trajectory starts.
            // Within the run's planned length (what the recorder sizes itself for).
            let (warm, end) = ((s.ticks() / 2).min(50), s.ticks().min(1050));
            for k in 0..warm {
                ctl.answer(&state(k)).unwrap();
            }
            let (_, allocs) = counted(|| {
                for k in warm..end {
                    ctl.answer(&state(k)).unwrap();
                }
            });
            assert_eq!(
                allocs.total(),
                0,
                "{f}: {allocs:?} allocations in {} in-process lockstep steps",
                end - warm
            );
            let sm = ctl.finish(&s, None).unwrap();
            assert_eq!(sm.ticks, end, "{f}");
        }
    }

    #[test]
    fn tick_never_calls_the_system_allocator_publish_included_for_every_law() {
        // Every shipped scenario: all laws, every arm.
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let files = scenario::files::shipped(&config).unwrap();
        let mut laws = std::collections::BTreeSet::new();
        for path in &files {
            let f = path.display();
            let s = scenario::load(path).unwrap();
            laws.insert(s.controller.law.name());
            let (ticks, recv, tick, sends, pure, misses) = Probe { s: &s }.run();
            eprintln!(
                "{f}: {ticks} ticks: system allocations: {} in tick (publishes {sends} samples; the pool served {}), {} in receive, {} in law + statistics + trace",
                tick.system, tick.pool, recv.system, pure.total()
            );
            assert_eq!(
                pure.total(),
                0,
                "{f}: law + statistics + trace allocated {pure:?} in {ticks} ticks"
            );
            assert_eq!(recv.total(), 0, "{f}: receive allocated {recv:?} in {ticks} ticks");
            assert_eq!(
                tick.system, 0,
                "{f}: the tick called the system allocator {} times in {ticks} ticks ({sends} samples published)",
                tick.system
            );
            // What the pool serves is iceoryx2's per-loan block, at most one per sample.
            assert!(
                tick.pool <= sends,
                "{f}: {tick:?} in {ticks} ticks with {sends} samples published"
            );
            assert_eq!(misses, 0, "{f}: {misses} allocations missed the loop's pool");
        }
        let all: std::collections::BTreeSet<_> = arm_core::law::LawId::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(
            laws, all,
            "every law must have a shipped scenario (and so be checked here)"
        );
    }

    #[test]
    fn without_the_pool_the_publish_reaches_the_system_allocator() {
        // The counter's check: the same publish on an unregistered thread is seen (iceoryx2
        // 0.10 allocates per loan), so the test above can fail.
        let inst = format!("alloc-unreg-{}", std::process::id());
        let ep = Endpoint::new(&inst, "controller").unwrap();
        let command = ep.publisher::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
        for _ in 0..10 {
            command.send(TorqueCommand::default()).unwrap();
        }
        let (_, n) = counted(|| {
            for _ in 0..100 {
                command.send(TorqueCommand::default()).unwrap();
            }
        });
        eprintln!("100 publishes on an unregistered thread: {n:?}");
        assert_eq!(n.pool, 0);
        assert!(n.system >= 1, "{n:?}");
    }
}

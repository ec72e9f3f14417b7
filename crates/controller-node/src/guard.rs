//! The controller's protections around the law: every state is validated, stale or bad input
//! and faulty estimates lead to the safe state through an explicit, logged transition, and every
//! command passes the output limits (each clipped tick counted).
//!
//! Logging is never done on the loop thread: events go through a wait-free ring to a logger
//! thread, which also keeps them (with their CLOCK_MONOTONIC time) for summary.json, and into
//! a fixed queue the loop publishes on the `events` service with each status ([`Outbox`]).

use crate::outbox::Outbox;
use arm_core::law::LawOutput;
use arm_core::model::dynamic::pad_with;
use arm_core::model::VecN;
use arm_core::safety::{
    is_restart, EstimateGuard, OutputLimits, Rejection, Resume, SafeAction, SafeReason, StateLimits, Supervisor,
    Transition,
};
use msgs::{InfoDefect, JointState, PlantInfo};
use scenario::SafetySpec;
use std::thread::JoinHandle;
use std::time::Duration;
use std::time::Instant;
use transport::clock::now_ns;

/// Something worth a log line, produced on the loop thread.
#[derive(Debug, Clone, Copy)]
pub struct Event {
    /// CLOCK_MONOTONIC, ns.
    pub at_ns: u64,
    /// Trajectory time of the tick it happened on (the trace's `t`), s.
    pub t: f64,
    pub what: What,
}

#[derive(Debug, Clone, Copy)]
pub enum What {
    Safe(SafeReason),
    Resumed,
    Rejected {
        seq: u64,
        why: Rejection,
    },
    PlantRestarted {
        seq: u64,
    },
    PlantChanged,
    PlantInvalid(InfoDefect),
    PlantRestored,
    /// The law's own fault (why it entered the safe state with [`SafeReason::Singularity`]).
    LawFault(arm_core::law::LawFault),
    /// Entered the safe state on an operator's request ([`SafeReason::OperatorStop`]): where
    /// it came from and the operator's words.
    OperatorStop(Request),
    /// Left an operator stop on a (local) resume request.
    OperatorResume(Request),
}

/// The origin and reason text of a control request, as the events carry them (fixed size:
/// events travel through a wait-free ring).
#[derive(Debug, Clone, Copy)]
pub struct Request {
    pub origin: records::Origin,
    pub reason: [u8; msgs::CONTROL_TEXT_LEN],
}

impl Request {
    fn describe(&self, what: &str) -> String {
        let origin = match self.origin {
            records::Origin::Local => "local",
            records::Origin::Remote => "remote",
        };
        let reason = msgs::field_text(&self.reason);
        if reason.is_empty() {
            format!("{what} ({origin})")
        } else {
            format!("{what} ({origin}: {reason})")
        }
    }
}

/// What the guard did with a control request: carried out or not, and in words.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlAnswer {
    pub accepted: bool,
    pub message: String,
}

impl What {
    /// Events of one key are one log line repeated: collapsed by the logger.
    fn key(&self) -> EventKey {
        match *self {
            What::Safe(r) => (0, r as u32, (0, 0, 0)),
            What::Resumed => (1, 0, (0, 0, 0)),
            What::Rejected { why, .. } => (2, 0, why.kind()),
            What::PlantRestarted { .. } => (3, 0, (0, 0, 0)),
            What::PlantChanged => (4, 0, (0, 0, 0)),
            What::PlantInvalid(_) => (5, 0, (0, 0, 0)),
            What::PlantRestored => (6, 0, (0, 0, 0)),
            What::LawFault(_) => (7, 0, (0, 0, 0)),
            What::OperatorStop(_) => (0, SafeReason::OperatorStop as u32, (0, 0, 0)),
            What::OperatorResume(_) => (8, 0, (0, 0, 0)),
        }
    }
}

/// What makes two events the same log line: kind, reason, rejection kind.
type EventKey = (u8, u32, (u8, u8, u8));

// An event as kept in summary.json, and the counters: the record schema's types.
pub use records::{Event as LoggedEvent, SafetyReport};

pub struct Guard<const N: usize> {
    limits: StateLimits<N>,
    pub supervisor: Supervisor,
    action: SafeAction<N>,
    out: OutputLimits<N>,
    /// The safe action adds g^(q) (`safety.safe_action = "gravity_damping"`).
    gravity_compensation: bool,
    estimates: EstimateGuard,
    stale_periods: u32,
    stale_run: u32,
    last_seq: Option<u64>,
    last_stamp: u64,
    /// Real time: stamps are CLOCK_MONOTONIC and may not run ahead of ours.
    realtime: bool,
    /// The plant's period (from its announced rate), for the restart rule.
    period_ns: u64,
    /// When the current safe state began (CLOCK_MONOTONIC), if safe.
    safe_since: Option<u64>,
    /// Lockstep: states validated so far, and the seq of the first.
    steps: u64,
    first_seq: Option<u64>,
    /// Trajectory time of the current tick, for the events.
    t: f64,
    /// Lockstep: the stamp of the current tick's state, the events' wire stamp.
    tick_stamp: u64,
    /// The events for the wire, sent by the loop with each status.
    pub outbox: Outbox,
    reasons: [u64; 8],
    pub report: SafetyReport,
    tx: rtrb::Producer<Event>,
    logger: Option<JoinHandle<Vec<LoggedEvent>>>,
}

fn describe(w: &What) -> (&'static str, String) {
    match *w {
        What::Safe(reason) => ("safe", reason.name().to_string()),
        What::Resumed => ("resumed", String::new()),
        What::Rejected { seq, why } => ("rejected", format!("seq {seq}: {why}")),
        What::PlantRestarted { seq } => ("plant_restarted", format!("seq {seq}")),
        What::PlantChanged => ("plant_changed", String::new()),
        What::PlantInvalid(d) => ("plant_invalid", d.to_string()),
        What::PlantRestored => ("plant_restored", String::new()),
        What::OperatorStop(r) => ("safe", r.describe(SafeReason::OperatorStop.name())),
        What::OperatorResume(r) => ("resumed", r.describe("operator resume")),
        What::LawFault(f) => (
            "law_fault",
            format!(
                "{}: measure {:.3e} below its threshold {:.3e}",
                f.reason, f.measure, f.threshold
            ),
        ),
    }
}

fn log_line(w: &What, detail: &str, repeated: Option<(u64, f64)>) {
    let rep = repeated.map_or(String::new(), |(n, s)| {
        format!(" (repeated {n} times in the last {s:.1} s)")
    });
    match *w {
        What::Safe(_) => tracing::error!("entering the safe state: {detail}{rep}"),
        What::OperatorStop(_) => tracing::warn!("entering the safe state: {detail}{rep}"),
        What::OperatorResume(_) => tracing::warn!("leaving the safe state: {detail}{rep}"),
        What::LawFault(_) => tracing::error!("the law cannot run here: {detail}{rep}"),
        What::Resumed => tracing::warn!("leaving the safe state: fresh valid states again{rep}"),
        What::Rejected { .. } => tracing::error!("rejected joint state {detail}{rep}"),
        What::PlantRestarted { .. } => {
            tracing::warn!("the plant restarted (its seq began again at 0 with a newer stamp): accepting it{rep}")
        }
        What::PlantChanged => tracing::error!(
            "the plant's announcement changed (PlantInfo differs from the one accepted at start): safe until it is restored{rep}"
        ),
        What::PlantInvalid(_) => {
            tracing::error!("the plant announces an invalid PlantInfo ({detail}): safe until it is restored{rep}")
        }
        What::PlantRestored => tracing::warn!("the plant announces the accepted PlantInfo again{rep}"),
    }
}

/// The logger thread: logs each event, collapsing repeats (the first of a kind is logged, then
/// once a second a line with how often it repeated, and a last count at the end), and keeps
/// the first 1000 events for summary.json.
fn logger(mut rx: rtrb::Consumer<Event>) -> Vec<LoggedEvent> {
    struct Repeat {
        what: What,
        detail: String,
        since: Instant,
        count: u64,
    }
    let mut kept = Vec::new();
    let mut repeats: Vec<(EventKey, Repeat)> = Vec::new();
    let flush = |r: &mut Repeat, now: Instant| {
        if r.count > 0 {
            log_line(&r.what, &r.detail, Some((r.count, (now - r.since).as_secs_f64())));
            r.count = 0;
        }
        r.since = now;
    };
    loop {
        let now = Instant::now();
        let mut got = false;
        while let Ok(e) = rx.pop() {
            got = true;
            let (kind, detail) = describe(&e.what);
            let key = e.what.key();
            match repeats.iter_mut().find(|(k, _)| *k == key) {
                Some((_, r)) => {
                    r.count += 1;
                    r.what = e.what;
                    r.detail.clone_from(&detail);
                }
                None => {
                    log_line(&e.what, &detail, None);
                    repeats.push((
                        key,
                        Repeat {
                            what: e.what,
                            detail: detail.clone(),
                            since: now,
                            count: 0,
                        },
                    ));
                }
            }
            if kept.len() < 1000 {
                kept.push(LoggedEvent {
                    at_ns: e.at_ns,
                    t: e.t,
                    kind: kind.to_string(),
                    detail,
                });
            }
        }
        for (_, r) in repeats.iter_mut() {
            if now - r.since >= Duration::from_secs(1) {
                flush(r, now);
            }
        }
        // A kind quiet for a second (nothing left to count) is forgotten: its next event is
        // logged in full again.
        repeats.retain(|(_, r)| r.count > 0 || now - r.since < Duration::from_secs(1));
        if !got {
            if rx.is_abandoned() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let now = Instant::now();
    for (_, r) in repeats.iter_mut() {
        flush(r, now);
    }
    kept
}

/// Why the controller cannot start against this plant with this scenario.
#[derive(Debug)]
pub struct NoTorqueLimit {
    pub joint: usize,
}

impl std::fmt::Display for NoTorqueLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "no torque limit for joint {}: neither the scenario (safety.tau_max) nor the plant (PlantInfo.tau_max) sets one; \
             set safety.tau_max (or plant.torque_limit for the simulator) to the actuator's peak torque",
            self.joint + 1
        )
    }
}

/// The tighter of two limit vectors (the scenario's and the plant's), per joint.
fn tighter(a: &[f64], b: &[f64], n: usize, max: bool) -> Vec<f64> {
    (0..n)
        .map(|j| if max { a[j].max(b[j]) } else { a[j].min(b[j]) })
        .collect()
}

impl<const N: usize> Guard<N> {
    /// The protections for this scenario against the plant that announced `info`: every limit
    /// is the tighter of the two. No torque limit on a joint from either is an error.
    pub fn new(s: &SafetySpec, info: &PlantInfo, lockstep: bool) -> Result<Self, String> {
        // The arm's joints; the rest of N is padding, unlimited (it carries zeros).
        let n = s.tau_max.len();
        let v = |x: &[f64], fill: f64| pad_with::<N>(x, fill);
        let inf = f64::INFINITY;
        let tau_max = tighter(&s.tau_max, &info.tau_max, n, false);
        if let Some(joint) = tau_max.iter().position(|t| !t.is_finite()) {
            return Err(NoTorqueLimit { joint }.to_string());
        }
        let (tx, rx) = rtrb::RingBuffer::<Event>::new(4096);
        let logger = std::thread::Builder::new()
            .name("safety-log".into())
            .spawn(move || logger(rx))
            .map_err(|e| format!("cannot start the safety logger thread: {e}"))?;
        let report = SafetyReport {
            tau_max_nm: tau_max.clone(),
            ..Default::default()
        };
        Ok(Self {
            limits: StateLimits {
                dof: n,
                q_min: v(&tighter(&s.q_min, &info.q_min, n, true), -inf),
                q_max: v(&tighter(&s.q_max, &info.q_max, n, false), inf),
                qd_max: v(&tighter(&s.qd_max, &info.qd_max, n, false), inf),
            },
            supervisor: Supervisor::new(s.resume_after.map_or(Resume::Never, Resume::AfterGood)),
            action: s
                .damping
                .as_ref()
                .map_or(SafeAction::Zero, |d| SafeAction::Damping(v(d, 0.0))),
            out: OutputLimits::new(v(&tau_max, inf), v(&s.tau_rate_max, inf)),
            gravity_compensation: s.gravity_compensation,
            estimates: s.estimate_guard(),
            stale_periods: s.stale_periods,
            stale_run: 0,
            last_seq: None,
            last_stamp: 0,
            realtime: !lockstep,
            period_ns: if info.rate_hz > 0.0 {
                (1e9 / info.rate_hz) as u64
            } else {
                1_000_000
            },
            steps: 0,
            first_seq: None,
            safe_since: None,
            t: 0.0,
            tick_stamp: 0,
            outbox: Outbox::default(),
            reasons: [0; 8],
            report,
            tx,
            logger: Some(logger),
        })
    }

    /// Trajectory time of the tick being computed and (lockstep) its state's stamp, carried by
    /// the events.
    #[inline]
    pub fn set_tick(&mut self, t: f64, state_stamp_ns: u64) {
        self.t = t;
        self.tick_stamp = state_stamp_ns;
    }

    #[inline]
    fn event(&mut self, at_ns: u64, what: What) {
        let stamp = if self.realtime { at_ns } else { self.tick_stamp };
        self.outbox.push(stamp, self.t, &what);
        if self.tx.push(Event { at_ns, t: self.t, what }).is_err() {
            self.report.events_dropped += 1;
        }
    }

    #[inline]
    fn transition(&mut self, t: Option<Transition>, now: u64) {
        match t {
            Some(Transition::EnteredSafe(reason)) => {
                self.reasons[(reason as usize).min(7)] += 1;
                self.safe_since.get_or_insert(now);
                self.event(now, What::Safe(reason))
            }
            Some(Transition::Resumed) => {
                self.safe_since = None;
                self.event(now, What::Resumed)
            }
            None => {}
        }
    }

    /// Validate a sample received at `now`. The seq must increase, except for a plant restart
    /// ([`arm_core::safety::is_restart`]: accepted and logged); the stamp may not go back, nor (real time) run more than
    /// [`msgs::MAX_STAMP_AHEAD_NS`] ahead of our clock; DOF, finiteness and limits as
    /// [`StateLimits::check`]. A rejected sample is counted and logged and puts the controller
    /// in its safe state.
    #[inline]
    pub fn validate(&mut self, js: &JointState, now: u64) -> bool {
        let mut last = self.last_seq;
        let mut restart = false;
        if let Some(l) = last {
            if self.realtime && is_restart(js.seq, js.stamp_ns, l, self.last_stamp, self.period_ns) {
                restart = true;
                last = None;
            }
        }
        let n = (js.dof as usize).min(msgs::MAX_DOF);
        // Lockstep: the seq this state must have, counting steps from the first state seen
        // (each new state is the next step).
        let step = self.first_seq.get_or_insert(js.seq).saturating_add(self.steps);
        self.steps += 1;
        let mut verdict = self.limits.check(js.dof, js.seq, last, &js.q[..n], &js.qd[..n]);
        if verdict.is_ok() {
            let want = js.seq.saturating_mul(self.period_ns);
            if self.realtime && js.stamp_ns > now.saturating_add(msgs::MAX_STAMP_AHEAD_NS) {
                verdict = Err(Rejection::FutureStamp {
                    ahead_ns: js.stamp_ns - now,
                    tolerance_ns: msgs::MAX_STAMP_AHEAD_NS,
                });
            } else if self.realtime && now.saturating_sub(js.stamp_ns) > msgs::MAX_STATE_AGE_NS {
                verdict = Err(Rejection::TooOld {
                    age_ns: now - js.stamp_ns,
                    max_ns: msgs::MAX_STATE_AGE_NS,
                });
            } else if !self.realtime && js.seq != step {
                verdict = Err(Rejection::SeqSkip {
                    got: js.seq,
                    want: step,
                });
            } else if !self.realtime && js.stamp_ns.abs_diff(want) > self.period_ns / 2 {
                verdict = Err(Rejection::LockstepStamp { got: js.stamp_ns, want });
            } else if self.last_seq.is_some() && js.stamp_ns < self.last_stamp {
                verdict = Err(Rejection::StampBackwards {
                    got: js.stamp_ns,
                    last: self.last_stamp,
                });
            }
        }
        match verdict {
            Ok(()) => {
                if restart {
                    self.report.plant_restarts += 1;
                    self.event(now, What::PlantRestarted { seq: js.seq });
                }
                if js.flags & msgs::state_flags::TORQUE_SATURATED != 0 {
                    self.report.saturated_plant_steps += 1;
                }
                self.last_seq = Some(js.seq);
                self.last_stamp = js.stamp_ns;
                self.stale_run = 0;
                let t = self.supervisor.good_sample();
                self.transition(t, now);
                true
            }
            Err(why) => {
                self.report.rejected_states += 1;
                self.event(now, What::Rejected { seq: js.seq, why });
                let t = self.supervisor.fault(SafeReason::BadState);
                self.transition(t, now);
                false
            }
        }
    }

    /// A tick without a fresh sample: after `stale_periods` of them, the safe state.
    #[inline]
    pub fn no_fresh_sample(&mut self, now: u64) {
        self.stale_run = self.stale_run.saturating_add(1);
        if self.stale_run == self.stale_periods {
            self.report.stale_faults += 1;
            let t = self.supervisor.fault(SafeReason::Stale);
            self.transition(t, now);
        }
    }

    /// The plant's latest announcement, against the accepted one: one that differs or is not
    /// valid ([`PlantInfo::validate`]) makes the controller safe until the accepted
    /// announcement returns (then the normal resume rule).
    #[inline]
    pub fn plant_announced(&mut self, info: &PlantInfo, accepted: &PlantInfo, now: u64) {
        let defect = info.validate().err();
        let matches = defect.is_none() && info == accepted;
        if matches != self.supervisor.held() {
            return;
        }
        let t = self.supervisor.hold(SafeReason::PlantChanged, !matches);
        if matches {
            self.event(now, What::PlantRestored);
        } else {
            self.report.plant_changes += 1;
            match defect {
                Some(d) => self.event(now, What::PlantInvalid(d)),
                None => self.event(now, What::PlantChanged),
            }
        }
        self.transition(t, now);
    }

    /// The plant's own count of rejected commands (from its timing report).
    #[inline]
    pub fn plant_rejected_commands(&mut self, n: u64) {
        self.report.rejected_commands = n;
    }

    /// A control request (off the hot path: at the status rate). Stop enters the latched safe
    /// state [`SafeReason::OperatorStop`]; resume lifts it (local requests only); query changes
    /// nothing. The events carry the request's origin and reason.
    pub fn operator(&mut self, cmd: records::ControlCommand, req: Request, now: u64) -> ControlAnswer {
        use arm_core::safety::ResumeOutcome;
        use records::ControlCommand as C;
        let answer = |accepted: bool, message: String| ControlAnswer { accepted, message };
        match cmd {
            C::Query => answer(true, self.state_words()),
            C::Stop => {
                let was = self.supervisor.stopped();
                match self.supervisor.stop() {
                    Some(Transition::EnteredSafe(r)) => {
                        self.reasons[(r as usize).min(7)] += 1;
                        self.safe_since.get_or_insert(now);
                        self.event(now, What::OperatorStop(req));
                        answer(true, "stopped: the controller commands its safe action".into())
                    }
                    _ if was => answer(true, "already stopped".into()),
                    _ => answer(
                        true,
                        format!(
                            "stop recorded; already safe ({}, latched)",
                            self.supervisor.safe().map_or("?", |r| r.name())
                        ),
                    ),
                }
            }
            C::Resume if req.origin != records::Origin::Local => {
                answer(false, "resume is local only: nothing remote can resume a loop".into())
            }
            C::Resume => match self.supervisor.resume() {
                ResumeOutcome::Lifted(Some(Transition::Resumed)) => {
                    self.safe_since = None;
                    self.event(now, What::OperatorResume(req));
                    answer(true, "resumed: the law runs again".into())
                }
                ResumeOutcome::Lifted(t) => {
                    self.transition(t, now);
                    answer(true, format!("operator stop lifted; {}", self.state_words()))
                }
                ResumeOutcome::NotStopped => answer(
                    self.supervisor.safe().is_none(),
                    format!("not stopped by an operator; {}", self.state_words()),
                ),
                ResumeOutcome::StillSafe(r) => answer(
                    false,
                    format!(
                        "operator stop lifted, but the controller stays safe: {} is latched",
                        r.name()
                    ),
                ),
            },
        }
    }

    /// The state in words, for a control answer.
    fn state_words(&self) -> String {
        match self.supervisor.safe() {
            None => "normal: the law runs".into(),
            Some(r) => format!("safe ({})", r.name()),
        }
    }

    /// Whether the law may run this tick.
    #[inline]
    pub fn law_allowed(&self) -> bool {
        self.supervisor.safe().is_none()
    }

    /// The command of this tick: the law's output if it is sound, else the safe action on
    /// `qd` (plus `gravity()`, g^(q) of the controller's model, when the scenario's safe action
    /// compensates gravity; evaluated only then); then the output limits. Returns
    /// (tau, clipped, safe).
    // The tick's inputs, each from a different source (law, state, clock): one call per tick.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn command(
        &mut self,
        law: Option<&LawOutput<N>>,
        fault: Option<arm_core::law::LawFault>,
        estimates: &[f64],
        qd: &VecN<N>,
        dt: f64,
        now: u64,
        gravity: impl FnOnce() -> VecN<N>,
    ) -> (VecN<N>, bool, bool) {
        if let (Some(_), Some(f)) = (law, fault) {
            let t = self.supervisor.fault(SafeReason::Singularity);
            if t.is_some() {
                self.event(now, What::LawFault(f));
            }
            self.transition(t, now);
        } else if let Some(out) = law {
            if !out.tau.iter().all(|x| x.is_finite()) {
                let t = self.supervisor.fault(SafeReason::NonFiniteTorque);
                self.transition(t, now);
            } else if !estimates.is_empty() && !self.estimates.check(estimates) {
                let t = self.supervisor.fault(SafeReason::Estimates);
                self.transition(t, now);
            }
        }
        let (tau, safe) = match (law, self.supervisor.safe()) {
            (Some(out), None) => (out.tau, false),
            _ => {
                self.report.safe_ticks += 1;
                // A velocity that is not finite (a rejected state) damps nothing.
                let qd = qd.map(|x| if x.is_finite() { x } else { 0.0 });
                (self.safe_torque(&qd, gravity), true)
            }
        };
        let (tau, clipped) = self.out.apply(&tau, dt);
        (tau, clipped, safe)
    }

    /// The safe action on `qd` within the torque limit, outside the tick (the last command of a
    /// run): no fault, no counters.
    pub fn safe_command(&self, qd: &VecN<N>, gravity: impl FnOnce() -> VecN<N>) -> VecN<N> {
        let qd = qd.map(|x| if x.is_finite() { x } else { 0.0 });
        let tau = self.safe_torque(&qd, gravity);
        VecN::<N>::from_fn(|j, _| tau[j].clamp(-self.out.tau_max[j], self.out.tau_max[j]))
    }

    /// The safe action on a finite `qd`: -K q' or 0, plus g^(q) when it compensates gravity. A
    /// non-finite g^ (a model gone bad) is left out rather than sent.
    #[inline]
    fn safe_torque(&self, qd: &VecN<N>, gravity: impl FnOnce() -> VecN<N>) -> VecN<N> {
        let tau = self.action.torque(qd);
        if !self.gravity_compensation {
            return tau;
        }
        let g = gravity();
        if g.iter().all(|x| x.is_finite()) {
            tau + g
        } else {
            tau
        }
    }

    /// Close the logger and fill in the report.
    pub fn finish(mut self) -> SafetyReport {
        let mut r = std::mem::take(&mut self.report);
        r.entered_safe = self.supervisor.entered;
        r.torque_clipped_ticks = self.out.clipped_ticks;
        r.torque_rate_clipped_ticks = self.out.rate_clipped_ticks;
        for reason in ALL_REASONS {
            let n = self.reasons[(reason as usize).min(7)];
            if n > 0 {
                r.reasons.insert(reason.name().to_string(), n);
            }
        }
        r.final_state = self
            .supervisor
            .safe()
            .map_or("normal".into(), |s| format!("safe ({})", s.name()));
        if let Some(reason) = self.supervisor.safe() {
            r.final_safe_s = self
                .safe_since
                .map_or(0.0, |t| now_ns().saturating_sub(t) as f64 * 1e-9);
            r.final_safe_latched =
                self.supervisor.held() || self.supervisor.resume == Resume::Never || reason.latched();
        }
        let logger = self.logger.take();
        drop(self);
        if let Some(l) = logger {
            r.events = l.join().unwrap_or_default();
        }
        r
    }
}

const ALL_REASONS: [SafeReason; 7] = [
    SafeReason::Stale,
    SafeReason::BadState,
    SafeReason::Estimates,
    SafeReason::NonFiniteTorque,
    SafeReason::PlantChanged,
    SafeReason::Singularity,
    SafeReason::OperatorStop,
];

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(tau_max: f64) -> SafetySpec {
        SafetySpec {
            gravity_compensation: false,
            stale_periods: 5,
            damping: Some(vec![10.0, 10.0]),
            resume_after: Some(3),
            q_min: vec![-3.0, -3.0],
            q_max: vec![3.0, 3.0],
            qd_max: vec![f64::INFINITY; 2],
            tau_max: vec![tau_max; 2],
            tau_rate_max: vec![f64::INFINITY; 2],
            estimate_norm_max: f64::INFINITY,
            estimate_lower: Vec::new(),
        }
    }

    fn info(tau_max: [f64; 2]) -> PlantInfo {
        PlantInfo {
            wire_version: msgs::WIRE_VERSION,
            dof: 2,
            rate_hz: 1000.0,
            model: msgs::name32("lewis"),
            command_timeout_ns: 5_000_000,
            ..Default::default()
        }
        .with_torque_limits(&tau_max)
    }

    fn state(seq: u64, stamp_ns: u64, q: f64) -> JointState {
        let mut js = JointState {
            seq,
            stamp_ns,
            dof: 2,
            ..Default::default()
        };
        js.q[0] = q;
        js
    }

    #[test]
    fn a_gravity_compensating_safe_action_holds_the_arm_within_the_limits() {
        // In the safe state: tau = g^(q) - K q' (clipped), so an arm under gravity is held.
        let mut s = spec(50.0);
        s.gravity_compensation = true;
        let mut g = Guard::<2>::new(&s, &info([50.0, 50.0]), false).unwrap();
        let qd = VecN::<2>::new(0.5, -0.2);
        let (tau, _, safe) = g.command(None, None, &[], &qd, 1e-3, 0, || VecN::<2>::new(30.0, 49.0));
        assert!(safe);
        assert_eq!(
            tau,
            VecN::<2>::new(30.0 - 5.0, 50.0),
            "g - K q' = (25, 51), clipped at 50 N m"
        );
        assert_eq!(
            g.safe_command(&qd, || VecN::<2>::new(30.0, 45.0)),
            VecN::<2>::new(25.0, 47.0)
        );
        // A non-finite g^ is left out, never sent; without compensation g^ is not even asked.
        let (tau, _, _) = g.command(None, None, &[], &qd, 1e-3, 0, || VecN::<2>::new(f64::NAN, 1.0));
        assert_eq!(tau, VecN::<2>::new(-5.0, 2.0));
        let mut plain = Guard::<2>::new(&spec(50.0), &info([50.0, 50.0]), false).unwrap();
        let (tau, _, _) = plain.command(None, None, &[], &qd, 1e-3, 0, || panic!("gravity asked for"));
        assert_eq!(tau, VecN::<2>::new(-5.0, 2.0));
    }

    #[test]
    fn the_torque_limit_is_the_tighter_of_scenario_and_plant_and_one_is_required() {
        let g = Guard::<2>::new(&spec(100.0), &info([50.0, f64::INFINITY]), false).unwrap();
        assert_eq!(g.report.tau_max_nm, vec![50.0, 100.0]);
        let e = Guard::<2>::new(&spec(f64::INFINITY), &info([50.0, f64::INFINITY]), false)
            .err()
            .unwrap();
        assert!(e.starts_with("no torque limit for joint 2"), "{e}");
        // Whatever the law asks, the command stays within the effective limit, safe or not.
        let mut g = Guard::<2>::new(&spec(100.0), &info([50.0, f64::INFINITY]), false).unwrap();
        let out = LawOutput {
            tau: VecN::<2>::new(2e200, -5.7e7),
            s: VecN::<2>::zeros(),
        };
        let (tau, clipped, safe) = g.command(Some(&out), None, &[], &VecN::<2>::zeros(), 1e-3, 0, VecN::zeros);
        assert_eq!((tau, clipped, safe), (VecN::<2>::new(50.0, -100.0), true, false));
        g.supervisor.fault(SafeReason::Stale);
        let (tau, _, safe) = g.command(None, None, &[], &VecN::<2>::new(-1e9, f64::NAN), 1e-3, 0, VecN::zeros);
        assert_eq!((tau, safe), (VecN::<2>::new(50.0, 0.0), true));
    }

    #[test]
    fn a_law_fault_is_a_latched_safe_state_with_its_measure_and_no_law_torque() {
        let mut g = Guard::<2>::new(&spec(100.0), &info([100.0; 2]), false).unwrap();
        let out = LawOutput {
            tau: VecN::<2>::new(7.0, -3.0),
            s: VecN::<2>::zeros(),
        };
        let fault = arm_core::law::LawFault {
            reason: "near a type-2 (parallel) singularity",
            measure: 0.04,
            threshold: 0.1,
        };
        let qd = VecN::<2>::new(1.0, 0.0);
        let (tau, _, safe) = g.command(Some(&out), Some(fault), &[], &qd, 1e-3, 0, VecN::zeros);
        assert!(safe, "the law's torque went out despite its fault");
        assert_ne!(tau, out.tau);
        assert_eq!(g.supervisor.safe(), Some(SafeReason::Singularity));
        // Good samples do not release it: the trajectory led the arm there.
        for _ in 0..100 {
            g.supervisor.good_sample();
        }
        assert_eq!(g.supervisor.safe(), Some(SafeReason::Singularity));
        let (_, _, safe) = g.command(Some(&out), None, &[], &qd, 1e-3, 1, VecN::zeros);
        assert!(safe);
        let r = g.finish();
        assert_eq!(r.reasons.get("near a singularity"), Some(&1), "{:?}", r.reasons);
        assert!(r.final_safe_latched);
        let ev = r
            .events
            .iter()
            .find(|e| e.kind == "law_fault")
            .expect("a law_fault event");
        assert!(
            ev.detail.contains("type-2") && ev.detail.contains("4.000e-2") && ev.detail.contains("1.000e-1"),
            "{}",
            ev.detail
        );
    }

    #[test]
    fn future_and_backward_stamps_are_rejected_in_real_time_and_restarts_follow_one_rule() {
        let now = 10_000_000_000;
        let mut g = Guard::<2>::new(&spec(100.0), &info([100.0; 2]), false).unwrap();
        assert!(g.validate(&state(5, now - 1_000, 0.0), now));
        assert!(
            !g.validate(&state(6, now + 3_600_000_000_000, 0.0), now),
            "an hour ahead"
        );
        assert!(g.validate(&state(6, now + 500_000, 0.0), now), "within the tolerance");
        assert!(!g.validate(&state(7, now - 10_000, 0.0), now), "stamp went back");
        assert!(
            !g.validate(&state(0, now - 10_000, 0.0), now),
            "seq 0 with an older stamp"
        );
        assert!(
            !g.validate(&state(3, now + 600_000, 0.0), now),
            "seq back by 3 within 0.1 ms"
        );
        assert!(
            g.validate(&state(0, now + 600_000, 0.0), now),
            "seq 0 with a newer stamp"
        );
        assert_eq!((g.report.rejected_states, g.report.plant_restarts), (4, 1));
        // Lockstep: simulated stamps are not compared with the clock, but each is its step's
        // time seq x period, and no step is skipped.
        let mut l = Guard::<2>::new(&spec(100.0), &info([100.0; 2]), true).unwrap();
        assert!(l.validate(&state(0, 0, 0.0), now));
        assert!(l.validate(&state(1, 1_000_000, 0.0), now));
        assert!(
            !l.validate(&state(2, 3_600_000_000_000, 0.0), now),
            "stamp jumps an hour"
        );
        assert!(!l.validate(&state(1_000_003, 1_000_003_000_000, 0.0), now), "seq skips");
        assert!(l.validate(&state(4, 4_000_100, 0.0), now), "the 5th state is step 4");
        // Real time: a state stamped more than 0.5 s before it arrived is from another clock.
        assert!(!g.validate(&state(8, now - 600_000_000, 0.0), now), "too old");
        let r = g.finish();
        assert_eq!(r.reasons.get("rejected state"), Some(&1));
        assert!(r
            .events
            .iter()
            .any(|e| e.detail.contains("ahead of the controller's clock")));
    }

    #[test]
    fn an_invalid_announcement_is_a_held_fault_until_the_accepted_one_returns() {
        let accepted = info([100.0; 2]);
        let mut g = Guard::<2>::new(&spec(100.0), &accepted, false).unwrap();
        let mut nan = accepted;
        nan.rate_hz = f64::NAN;
        g.plant_announced(&nan, &accepted, 1);
        assert_eq!(g.supervisor.safe(), Some(SafeReason::PlantChanged));
        g.plant_announced(&accepted, &accepted, 2);
        for k in 0..3 {
            g.validate(&state(k, 3 + k, 0.0), 1_000);
        }
        assert_eq!(g.supervisor.safe(), None);
        let r = g.finish();
        assert!(r
            .events
            .iter()
            .any(|e| e.kind == "plant_invalid" && e.detail.starts_with("rate_hz = NaN")));
    }

    #[test]
    fn wire_events_carry_the_tick_time_and_the_mode_s_clock() {
        // Real time: the event's CLOCK_MONOTONIC time; lockstep: the stamp of the tick's state.
        for (lockstep, want) in [(false, 7_000_000u64), (true, 500_000_000)] {
            let mut g = Guard::<2>::new(&spec(100.0), &info([100.0; 2]), lockstep).unwrap();
            g.set_tick(0.5, 500_000_000);
            assert!(
                !g.validate(&state(0, 7_000_000, 9.0), 7_000_000),
                "q1 = 9 is out of limits"
            );
            let mut sent = Vec::new();
            g.outbox
                .drain(|e| {
                    sent.push(e);
                    Ok::<(), ()>(())
                })
                .unwrap();
            let kinds: Vec<u32> = sent.iter().map(|e| e.kind).collect();
            assert_eq!(kinds, [msgs::event_kind::REJECTED, msgs::event_kind::SAFE]);
            assert!(sent.iter().all(|e| e.stamp_ns == want && e.t == 0.5), "{sent:?}");
            assert_eq!((sent[0].value, sent[0].threshold), (9.0, 3.0));
        }
    }
}

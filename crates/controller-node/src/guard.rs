//! The controller's protections around the law: every state is validated, stale or bad input
//! and faulty estimates lead to the safe state through an explicit, logged transition, and every
//! command passes the output limits (each clipped tick counted).
//!
//! Logging is never done on the loop thread: events go through a wait-free ring to a logger
//! thread, which also keeps them (with their CLOCK_MONOTONIC time) for summary.json.

use arm_core::law::LawOutput;
use arm_core::model::VecN;
use arm_core::safety::{
    EstimateGuard, OutputLimits, Rejection, Resume, SafeAction, SafeReason, StateLimits, Supervisor, Transition,
};
use msgs::JointState;
use scenario::SafetySpec;
use serde::Serialize;
use std::thread::JoinHandle;
use std::time::Duration;

/// Something worth a log line, produced on the loop thread.
#[derive(Debug, Clone, Copy)]
pub enum Event {
    Safe { at_ns: u64, reason: SafeReason },
    Resumed { at_ns: u64 },
    Rejected { at_ns: u64, seq: u64, why: Rejection },
    PlantRestarted { at_ns: u64, seq: u64 },
    PlantChanged { at_ns: u64 },
    PlantRestored { at_ns: u64 },
}

/// An event as kept in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct LoggedEvent {
    /// CLOCK_MONOTONIC, ns.
    pub at_ns: u64,
    pub kind: &'static str,
    pub detail: String,
}

/// Counters of the protections, for summary.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SafetyReport {
    pub entered_safe: u64,
    pub safe_ticks: u64,
    pub rejected_states: u64,
    pub stale_faults: u64,
    pub torque_clipped_ticks: u64,
    pub torque_rate_clipped_ticks: u64,
    pub plant_restarts: u64,
    /// Times the plant's announcement changed from the accepted one.
    pub plant_changes: u64,
    pub events_dropped: u64,
    /// "normal" or the reason of the safe state at the end.
    pub final_state: String,
    /// The first events of the run (at most 1000).
    pub events: Vec<LoggedEvent>,
}

pub struct Guard<const N: usize> {
    limits: StateLimits<N>,
    pub supervisor: Supervisor,
    action: SafeAction<N>,
    out: OutputLimits<N>,
    estimates: EstimateGuard,
    stale_periods: u32,
    stale_run: u32,
    last_seq: Option<u64>,
    last_stamp: u64,
    pub report: SafetyReport,
    tx: rtrb::Producer<Event>,
    logger: Option<JoinHandle<Vec<LoggedEvent>>>,
}

fn log(e: &Event) -> LoggedEvent {
    let (at_ns, kind, detail) = match *e {
        Event::Safe { at_ns, reason } => {
            tracing::error!("entering the safe state: {}", reason.name());
            (at_ns, "safe", reason.name().to_string())
        }
        Event::Resumed { at_ns } => {
            tracing::warn!("leaving the safe state: fresh valid states again");
            (at_ns, "resumed", String::new())
        }
        Event::Rejected { at_ns, seq, why } => {
            tracing::error!("rejected joint state seq {seq}: {why}");
            (at_ns, "rejected", format!("seq {seq}: {why}"))
        }
        Event::PlantRestarted { at_ns, seq } => {
            tracing::warn!("the plant restarted (its seq went back to {seq} with a newer stamp): accepting it");
            (at_ns, "plant_restarted", format!("seq {seq}"))
        }
        Event::PlantChanged { at_ns } => {
            tracing::error!("the plant's announcement changed (PlantInfo differs from the one accepted at start): safe until it is restored");
            (at_ns, "plant_changed", String::new())
        }
        Event::PlantRestored { at_ns } => {
            tracing::warn!("the plant announces the accepted PlantInfo again");
            (at_ns, "plant_restored", String::new())
        }
    };
    LoggedEvent { at_ns, kind, detail }
}

impl<const N: usize> Guard<N> {
    pub fn new(s: &SafetySpec) -> std::io::Result<Self> {
        let v = |x: &[f64]| VecN::<N>::from_column_slice(x);
        let (tx, mut rx) = rtrb::RingBuffer::<Event>::new(4096);
        let logger = std::thread::Builder::new().name("safety-log".into()).spawn(move || {
            let mut kept = Vec::new();
            loop {
                let mut got = false;
                while let Ok(e) = rx.pop() {
                    got = true;
                    let l = log(&e);
                    if kept.len() < 1000 {
                        kept.push(l);
                    }
                }
                if !got {
                    if rx.is_abandoned() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            kept
        })?;
        Ok(Self {
            limits: StateLimits {
                q_min: v(&s.q_min),
                q_max: v(&s.q_max),
                qd_max: v(&s.qd_max),
            },
            supervisor: Supervisor::new(s.resume_after.map_or(Resume::Never, Resume::AfterGood)),
            action: s
                .damping
                .as_ref()
                .map_or(SafeAction::Zero, |d| SafeAction::Damping(v(d))),
            out: OutputLimits::new(v(&s.tau_max), v(&s.tau_rate_max)),
            estimates: s.estimate_guard(),
            stale_periods: s.stale_periods,
            stale_run: 0,
            last_seq: None,
            last_stamp: 0,
            report: SafetyReport::default(),
            tx,
            logger: Some(logger),
        })
    }

    #[inline]
    fn event(&mut self, e: Event) {
        if self.tx.push(e).is_err() {
            self.report.events_dropped += 1;
        }
    }

    #[inline]
    fn transition(&mut self, t: Option<Transition>, now: u64) {
        match t {
            Some(Transition::EnteredSafe(reason)) => self.event(Event::Safe { at_ns: now, reason }),
            Some(Transition::Resumed) => self.event(Event::Resumed { at_ns: now }),
            None => {}
        }
    }

    /// Validate a sample. A seq that goes back with a newer stamp is a restarted plant (accepted,
    /// logged); a replayed or backwards sample, wrong DOF, non-finite or out-of-limit values are
    /// rejected, counted, logged and put the controller in its safe state.
    #[inline]
    pub fn validate(&mut self, js: &JointState, now: u64) -> bool {
        let mut last = self.last_seq;
        if let Some(l) = last {
            if js.seq <= l && js.stamp_ns > self.last_stamp && js.seq < l {
                self.report.plant_restarts += 1;
                self.event(Event::PlantRestarted {
                    at_ns: now,
                    seq: js.seq,
                });
                last = None;
            }
        }
        let n = (js.dof as usize).min(msgs::MAX_DOF);
        match self.limits.check(js.dof, js.seq, last, &js.q[..n], &js.qd[..n]) {
            Ok(()) => {
                self.last_seq = Some(js.seq);
                self.last_stamp = js.stamp_ns;
                self.stale_run = 0;
                let t = self.supervisor.good_sample();
                self.transition(t, now);
                true
            }
            Err(why) => {
                self.report.rejected_states += 1;
                self.event(Event::Rejected {
                    at_ns: now,
                    seq: js.seq,
                    why,
                });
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

    /// The plant's latest announcement matches the accepted one (`true`) or not: a change makes
    /// the controller safe until the accepted announcement returns (then the normal resume rule).
    #[inline]
    pub fn plant_announced(&mut self, matches: bool, now: u64) {
        if matches != self.supervisor.held() {
            return;
        }
        let t = self.supervisor.hold(SafeReason::PlantChanged, !matches);
        if matches {
            self.event(Event::PlantRestored { at_ns: now });
        } else {
            self.report.plant_changes += 1;
            self.event(Event::PlantChanged { at_ns: now });
        }
        self.transition(t, now);
    }

    /// Whether the law may run this tick.
    #[inline]
    pub fn law_allowed(&self) -> bool {
        self.supervisor.safe().is_none()
    }

    /// The command of this tick: the law's output if it is sound, else the safe action; then
    /// the output limits. Returns (tau, clipped).
    #[inline]
    pub fn command(
        &mut self,
        law: Option<&LawOutput<N>>,
        estimates: &[f64],
        qd: &VecN<N>,
        dt: f64,
        now: u64,
    ) -> (VecN<N>, bool) {
        if let Some(out) = law {
            if !out.tau.iter().all(|x| x.is_finite()) {
                let t = self.supervisor.fault(SafeReason::NonFiniteTorque);
                self.transition(t, now);
            } else if !estimates.is_empty() && !self.estimates.check(estimates) {
                let t = self.supervisor.fault(SafeReason::Estimates);
                self.transition(t, now);
            }
        }
        let tau = match (law, self.supervisor.safe()) {
            (Some(out), None) => out.tau,
            _ => {
                self.report.safe_ticks += 1;
                self.action.torque(qd)
            }
        };
        self.out.apply(&tau, dt)
    }

    /// Close the logger and fill in the report.
    pub fn finish(mut self) -> SafetyReport {
        let mut r = std::mem::take(&mut self.report);
        r.entered_safe = self.supervisor.entered;
        r.torque_clipped_ticks = self.out.clipped_ticks;
        r.torque_rate_clipped_ticks = self.out.rate_clipped_ticks;
        r.final_state = self
            .supervisor
            .safe()
            .map_or("normal".into(), |s| format!("safe ({})", s.name()));
        let logger = self.logger.take();
        drop(self);
        if let Some(l) = logger {
            r.events = l.join().unwrap_or_default();
        }
        r
    }
}

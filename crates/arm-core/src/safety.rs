//! Safety logic of the controller, pure and allocation-free: validation of every measured
//! state, the safe-state supervisor, output limits, and the guard on adaptive estimates.

use crate::model::VecN;

/// Why a state sample was rejected (the field, the joint and the value are kept for the log).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    WrongDof {
        got: u32,
    },
    NonFinite {
        field: Field,
        joint: usize,
        value: f64,
    },
    OutOfLimits {
        field: Field,
        joint: usize,
        value: f64,
        lo: f64,
        hi: f64,
    },
    /// seq did not increase: replayed (equal) or going backwards (not a restart: see
    /// [`is_restart`]).
    Sequence {
        got: u64,
        last: u64,
    },
    /// Stamped later than the controller's own clock allows (real time: more than
    /// `tolerance_ns` ahead of CLOCK_MONOTONIC; the contract's is `msgs::MAX_STAMP_AHEAD_NS`).
    FutureStamp {
        ahead_ns: u64,
        tolerance_ns: u64,
    },
    /// The stamp went back from the last accepted state's.
    StampBackwards {
        got: u64,
        last: u64,
    },
    /// Real time: stamped longer ago than `max_ns` when received (another clock, or a link that
    /// delivers old samples).
    TooOld {
        age_ns: u64,
        max_ns: u64,
    },
    /// Lockstep: the k-th state a lockstep plant publishes has seq k (every step, in order).
    SeqSkip {
        got: u64,
        want: u64,
    },
    /// Lockstep: the stamp is not the step's simulated time seq x period (to half a period).
    LockstepStamp {
        got: u64,
        want: u64,
    },
}

/// The one restart rule. A restarted plant counts its seq from 0 again, one per period, so its
/// k-th state is stamped at least k periods after the last state of its former life: a seq lower
/// than the last accepted one, stamped later by at least seq periods, is a restart (the sample
/// with seq 0 itself may have been superseded before the controller read it). Any other seq that
/// does not increase is rejected ([`Rejection::Sequence`]): a seq back by 100 one period later is
/// not a restart.
pub fn is_restart(seq: u64, stamp_ns: u64, last_seq: u64, last_stamp_ns: u64, period_ns: u64) -> bool {
    seq < last_seq
        && stamp_ns > last_stamp_ns
        && u128::from(seq) * u128::from(period_ns) <= u128::from(stamp_ns - last_stamp_ns)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    Q,
    Qd,
    Tau,
}

impl Field {
    pub fn name(self) -> &'static str {
        match self {
            Field::Q => "q",
            Field::Qd => "qd",
            Field::Tau => "tau",
        }
    }
}

impl Rejection {
    /// What kind of rejection this is, without its values (repeated rejections of one kind are
    /// collapsed in the log): e.g. "q[2] out of limits".
    pub fn kind(&self) -> (u8, u8, u8) {
        match *self {
            Rejection::WrongDof { .. } => (0, 0, 0),
            Rejection::NonFinite { field, joint, .. } => (1, field as u8, joint as u8),
            Rejection::OutOfLimits { field, joint, .. } => (2, field as u8, joint as u8),
            Rejection::Sequence { .. } => (3, 0, 0),
            Rejection::FutureStamp { .. } => (4, 0, 0),
            Rejection::StampBackwards { .. } => (5, 0, 0),
            Rejection::TooOld { .. } => (6, 0, 0),
            Rejection::SeqSkip { .. } => (7, 0, 0),
            Rejection::LockstepStamp { .. } => (8, 0, 0),
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Rejection::WrongDof { got } => write!(f, "dof = {got} does not match the arm"),
            Rejection::NonFinite { field, joint, value } => {
                write!(f, "{}[{}] = {value} is not finite", field.name(), joint + 1)
            }
            Rejection::OutOfLimits {
                field,
                joint,
                value,
                lo,
                hi,
            } => {
                write!(f, "{}[{}] = {value} is outside [{lo}, {hi}]", field.name(), joint + 1)
            }
            Rejection::Sequence { got, last } => write!(
                f,
                "seq {got} after {last} (replayed or going backwards, and not a restart)"
            ),
            Rejection::FutureStamp { ahead_ns, tolerance_ns } => write!(
                f,
                "stamped {:.3} ms ahead of the controller's clock (tolerance {:.3} ms)",
                ahead_ns as f64 * 1e-6,
                tolerance_ns as f64 * 1e-6
            ),
            Rejection::StampBackwards { got, last } => {
                write!(f, "stamp {got} ns is older than the last accepted {last} ns")
            }
            Rejection::TooOld { age_ns, max_ns } => write!(
                f,
                "stamped {:.3} s before it was received (at most {:.3} s)",
                age_ns as f64 * 1e-9,
                max_ns as f64 * 1e-9
            ),
            Rejection::SeqSkip { got, want } => {
                write!(f, "seq {got} where lockstep step {want} comes next")
            }
            Rejection::LockstepStamp { got, want } => {
                write!(
                    f,
                    "lockstep stamp {got} ns is not the step's time seq x period = {want} ns"
                )
            }
        }
    }
}

/// Limits a measured state must respect.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLimits<const N: usize> {
    /// Joints of the arm, <= N (a state must carry exactly this many; the rest is padding).
    pub dof: usize,
    pub q_min: VecN<N>,
    pub q_max: VecN<N>,
    /// |q'_i| <= qd_max_i.
    pub qd_max: VecN<N>,
}

impl<const N: usize> StateLimits<N> {
    pub fn none() -> Self {
        Self {
            dof: N,
            q_min: VecN::repeat(f64::NEG_INFINITY),
            q_max: VecN::repeat(f64::INFINITY),
            qd_max: VecN::repeat(f64::INFINITY),
        }
    }

    /// Check dof, finiteness, limits and sequence; `last_seq` is the last accepted seq.
    pub fn check(&self, dof: u32, seq: u64, last_seq: Option<u64>, q: &[f64], qd: &[f64]) -> Result<(), Rejection> {
        let n = self.dof;
        if dof as usize != n || q.len() < n || qd.len() < n {
            return Err(Rejection::WrongDof { got: dof });
        }
        for j in 0..n {
            for (field, v) in [(Field::Q, q[j]), (Field::Qd, qd[j])] {
                if !v.is_finite() {
                    return Err(Rejection::NonFinite {
                        field,
                        joint: j,
                        value: v,
                    });
                }
            }
            if q[j] < self.q_min[j] || q[j] > self.q_max[j] {
                return Err(Rejection::OutOfLimits {
                    field: Field::Q,
                    joint: j,
                    value: q[j],
                    lo: self.q_min[j],
                    hi: self.q_max[j],
                });
            }
            if qd[j].abs() > self.qd_max[j] {
                let m = self.qd_max[j];
                return Err(Rejection::OutOfLimits {
                    field: Field::Qd,
                    joint: j,
                    value: qd[j],
                    lo: -m,
                    hi: m,
                });
            }
        }
        if let Some(last) = last_seq {
            if seq <= last {
                return Err(Rejection::Sequence { got: seq, last });
            }
        }
        Ok(())
    }
}

/// Why the controller is in its safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum SafeReason {
    /// No fresh state for the configured number of periods.
    Stale = 1,
    /// A state was rejected (see the rejection).
    BadState = 2,
    /// The adaptive estimates left their bounds or diverged.
    Estimates = 3,
    /// The law produced a non-finite torque.
    NonFiniteTorque = 4,
    /// The plant's announcement (PlantInfo) changed from the one accepted at start: it is no
    /// longer the arm of the scenario. Latched until the accepted announcement returns.
    PlantChanged = 5,
    /// The law's task map does not hold at this state (a task-space law near a type-1 or
    /// type-2 singularity, or a closed chain that does not assemble). Latched: the trajectory
    /// led the arm there.
    Singularity = 6,
    /// An operator asked for it (`armctl stop`, the control service). Latched until a local
    /// resume request or the end of the run.
    OperatorStop = 7,
}

impl SafeReason {
    /// The reason a `ControllerStatus::safe_reason` carries (0 and unknown values: none).
    pub fn from_wire(v: u32) -> Option<Self> {
        [
            SafeReason::Stale,
            SafeReason::BadState,
            SafeReason::Estimates,
            SafeReason::NonFiniteTorque,
            SafeReason::PlantChanged,
            SafeReason::Singularity,
            SafeReason::OperatorStop,
        ]
        .into_iter()
        .find(|r| *r as u32 == v)
    }

    /// Only the end of the run (or, for an operator stop, a resume request) leaves it: the
    /// law's state is suspect, or someone asked.
    pub fn latched(self) -> bool {
        matches!(
            self,
            SafeReason::Estimates | SafeReason::NonFiniteTorque | SafeReason::Singularity | SafeReason::OperatorStop
        )
    }

    /// Which reason wins while already safe: a latched one over all others, a held one
    /// (announcement) over the ones that resume by themselves.
    fn rank(self) -> u8 {
        match self {
            r if r.latched() => 2,
            SafeReason::PlantChanged => 1,
            _ => 0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            SafeReason::Stale => "stale state",
            SafeReason::BadState => "rejected state",
            SafeReason::Estimates => "estimates out of bounds",
            SafeReason::NonFiniteTorque => "non-finite torque",
            SafeReason::PlantChanged => "plant changed its announcement",
            SafeReason::Singularity => "near a singularity",
            SafeReason::OperatorStop => "operator stop",
        }
    }
}

/// How the controller leaves its safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume {
    /// After this many consecutive good samples.
    AfterGood(u32),
    /// Never: the run stays safe until restarted.
    Never,
}

/// A transition of the supervisor (logged by the caller, off the hot path).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    EnteredSafe(SafeReason),
    Resumed,
}

/// The safe-state machine: Normal -> Safe(reason) on a fault; back to Normal only through the
/// configured resume rule. Estimate and torque faults never resume (the law's state is suspect).
#[derive(Debug, Clone)]
pub struct Supervisor {
    pub resume: Resume,
    safe: Option<SafeReason>,
    good: u32,
    /// A held fault (see [`Supervisor::hold`]) is active: good samples do not count.
    held: bool,
    /// An operator stop is in force (see [`Supervisor::stop`]): nothing but
    /// [`Supervisor::resume`] leaves the safe state.
    stopped: bool,
    pub entered: u64,
}

/// What [`Supervisor::resume`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResumeOutcome {
    /// The operator stop is lifted; the transition it made, if any (`Resumed`, or the held
    /// fault it had covered coming back as the reason).
    Lifted(Option<Transition>),
    /// There was no operator stop to lift.
    NotStopped,
    /// The operator stop is lifted but a latched fault keeps the safe state (its reason).
    StillSafe(SafeReason),
}

impl Supervisor {
    pub fn new(resume: Resume) -> Self {
        Self {
            resume,
            safe: None,
            good: 0,
            held: false,
            stopped: false,
            entered: 0,
        }
    }
    pub fn safe(&self) -> Option<SafeReason> {
        self.safe
    }
    /// Report a fault; returns the transition if this one entered the safe state, or took over
    /// its reason. While safe, the first reason stays, unless a stronger one comes: a fault that
    /// latches (estimates, non-finite torque) over all others, a held fault over the rest.
    /// `entered` counts entries from the normal state only.
    pub fn fault(&mut self, reason: SafeReason) -> Option<Transition> {
        self.good = 0;
        match self.safe {
            Some(r) if reason.rank() <= r.rank() => None,
            was => {
                self.safe = Some(reason);
                self.entered += u64::from(was.is_none());
                Some(Transition::EnteredSafe(reason))
            }
        }
    }
    /// An operator stop: the safe state now, latched until [`Supervisor::resume`]. It takes over
    /// the reason of a fault that would resume by itself (stale, rejected, a held announcement
    /// fault) but not of a latched one (estimates, torque, singularity), which stays the reason.
    /// Returns the transition, as [`Supervisor::fault`] does.
    pub fn stop(&mut self) -> Option<Transition> {
        self.stopped = true;
        self.fault(SafeReason::OperatorStop)
    }

    /// Whether an operator stop is in force.
    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Lift an operator stop. The law runs again unless a held fault is still active (its reason
    /// comes back) or a latched fault keeps the safe state.
    pub fn resume(&mut self) -> ResumeOutcome {
        if !self.stopped {
            return ResumeOutcome::NotStopped;
        }
        self.stopped = false;
        self.good = 0;
        match self.safe {
            Some(SafeReason::OperatorStop) if self.held => {
                self.safe = Some(SafeReason::PlantChanged);
                ResumeOutcome::Lifted(Some(Transition::EnteredSafe(SafeReason::PlantChanged)))
            }
            Some(SafeReason::OperatorStop) => {
                self.safe = None;
                ResumeOutcome::Lifted(Some(Transition::Resumed))
            }
            Some(r) => ResumeOutcome::StillSafe(r),
            None => ResumeOutcome::Lifted(None),
        }
    }

    /// A fault that lasts as long as its condition (the plant announces another arm): `active`
    /// enters the safe state with `reason`, and while it is active no good sample counts
    /// towards resuming; once released, the resume rule applies as after any fault.
    pub fn hold(&mut self, reason: SafeReason, active: bool) -> Option<Transition> {
        self.held = active;
        if active {
            self.fault(reason)
        } else {
            None
        }
    }

    /// Whether a held fault is active.
    pub fn held(&self) -> bool {
        self.held
    }

    /// Report a good sample; returns `Resumed` when the resume rule is met.
    pub fn good_sample(&mut self) -> Option<Transition> {
        let r = self.safe?;
        if self.held || self.stopped || r.latched() {
            return None;
        }
        match self.resume {
            Resume::Never => None,
            Resume::AfterGood(n) => {
                self.good += 1;
                if self.good >= n {
                    self.safe = None;
                    self.good = 0;
                    Some(Transition::Resumed)
                } else {
                    None
                }
            }
        }
    }
}

/// What the controller commands while safe.
#[derive(Debug, Clone, PartialEq)]
pub enum SafeAction<const N: usize> {
    Zero,
    /// tau = -K_damp q'.
    Damping(VecN<N>),
}

impl<const N: usize> SafeAction<N> {
    pub fn torque(&self, qd: &VecN<N>) -> VecN<N> {
        match self {
            SafeAction::Zero => VecN::zeros(),
            SafeAction::Damping(k) => -k.component_mul(qd),
        }
    }
}

/// Torque and torque-rate limits; every clipped tick is counted (never a silent change).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLimits<const N: usize> {
    pub tau_max: VecN<N>,
    /// |tau_k - tau_(k-1)| / dt <= rate_max.
    pub rate_max: VecN<N>,
    pub clipped_ticks: u64,
    pub rate_clipped_ticks: u64,
    last: Option<VecN<N>>,
}

impl<const N: usize> OutputLimits<N> {
    pub fn new(tau_max: VecN<N>, rate_max: VecN<N>) -> Self {
        Self {
            tau_max,
            rate_max,
            clipped_ticks: 0,
            rate_clipped_ticks: 0,
            last: None,
        }
    }
    /// Limit `tau` (rate first, then magnitude) over `dt`; returns the command and whether any
    /// joint was clipped.
    pub fn apply(&mut self, tau: &VecN<N>, dt: f64) -> (VecN<N>, bool) {
        let mut out = *tau;
        let mut rate_clip = false;
        if let (Some(last), true) = (self.last, dt > 0.0) {
            for j in 0..N {
                let step = self.rate_max[j] * dt;
                let d = out[j] - last[j];
                if d.abs() > step {
                    out[j] = last[j] + step.copysign(d);
                    rate_clip = true;
                }
            }
        }
        let mut mag_clip = false;
        for j in 0..N {
            if out[j].abs() > self.tau_max[j] {
                out[j] = self.tau_max[j].copysign(out[j]);
                mag_clip = true;
            }
        }
        self.clipped_ticks += u64::from(mag_clip);
        self.rate_clipped_ticks += u64::from(rate_clip);
        self.last = Some(out);
        (out, mag_clip || rate_clip)
    }
}

/// The adaptive estimates must stay finite, above their physical lower bounds and below a norm.
///
/// The default (built from the scenario) derives both from the arm: `lower` is 0 for the
/// parameters that are physically non-negative (masses, inertias: `ArmModel::nonnegative`, which
/// the laws' projection also enforces, so a violation means the law itself broke) and -inf
/// otherwise; `norm_max` is `ESTIMATE_NORM_FACTOR` times the parameter scale (the largest of the
/// arm's reference theta, the initial/nominal theta and the finite corners of the bounds box).
/// `check` does not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateGuard {
    pub norm_max: f64,
    /// Lower bound of estimate i (shorter than the estimates, or -inf: no bound).
    pub lower: Vec<f64>,
}

/// k in norm_max = k x scale. Converging runs stay well inside: Slotine-Li from theta^(0) = 0 on
/// the Lewis arm overshoots to ~20 x the true masses' norm in its first second (Gamma = 10, 1 rad
/// initial error), while the wind-up under saturation reaches thousands.
pub const ESTIMATE_NORM_FACTOR: f64 = 100.0;

impl EstimateGuard {
    /// Only finiteness and the norm (no lower bounds).
    pub fn norm(norm_max: f64) -> Self {
        Self {
            norm_max,
            lower: Vec::new(),
        }
    }

    pub fn check(&self, est: &[f64]) -> bool {
        let n2: f64 = est.iter().map(|x| x * x).sum();
        est.iter().all(|x| x.is_finite())
            && n2.sqrt() <= self.norm_max
            && est.iter().zip(&self.lower).all(|(x, lo)| x >= lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_reasons_round_trip_through_the_wire_value() {
        for r in [
            SafeReason::Stale,
            SafeReason::BadState,
            SafeReason::Estimates,
            SafeReason::NonFiniteTorque,
            SafeReason::PlantChanged,
            SafeReason::Singularity,
            SafeReason::OperatorStop,
        ] {
            assert_eq!(SafeReason::from_wire(r as u32), Some(r));
        }
        assert_eq!(SafeReason::from_wire(0), None);
        assert_eq!(SafeReason::from_wire(99), None);
    }

    #[test]
    fn validation_names_field_joint_and_value() {
        let l = StateLimits::<2> {
            dof: 2,
            q_min: VecN::repeat(-1.0),
            q_max: VecN::repeat(1.0),
            qd_max: VecN::repeat(5.0),
        };
        assert_eq!(l.check(2, 1, Some(0), &[0.0, 0.5], &[0.0, 0.0]), Ok(()));
        assert_eq!(
            l.check(3, 1, None, &[0.0; 3], &[0.0; 3]),
            Err(Rejection::WrongDof { got: 3 })
        );
        let e = l.check(2, 1, None, &[0.0, f64::NAN], &[0.0, 0.0]).unwrap_err();
        assert!(e.to_string().starts_with("q[2] = NaN"), "{e}");
        let e = l.check(2, 1, None, &[0.0, 0.0], &[-7.0, 0.0]).unwrap_err();
        assert_eq!(e.to_string(), "qd[1] = -7 is outside [-5, 5]");
        assert_eq!(
            l.check(2, 4, Some(4), &[0.0; 2], &[0.0; 2]),
            Err(Rejection::Sequence { got: 4, last: 4 })
        );
        assert!(l.check(2, 3, Some(4), &[0.0; 2], &[0.0; 2]).is_err());
    }

    #[test]
    fn a_held_fault_keeps_the_safe_state_until_released_then_the_resume_rule_applies() {
        let mut s = Supervisor::new(Resume::AfterGood(2));
        assert_eq!(
            s.hold(SafeReason::PlantChanged, true),
            Some(Transition::EnteredSafe(SafeReason::PlantChanged))
        );
        for _ in 0..10 {
            assert_eq!(s.good_sample(), None, "good samples do not count while held");
        }
        assert_eq!(s.hold(SafeReason::PlantChanged, false), None);
        assert_eq!(s.good_sample(), None);
        assert_eq!(s.good_sample(), Some(Transition::Resumed));
        assert_eq!(s.safe(), None);
    }

    #[test]
    fn supervisor_enters_and_resumes_only_by_its_rule() {
        let mut s = Supervisor::new(Resume::AfterGood(3));
        assert_eq!(s.good_sample(), None);
        assert_eq!(
            s.fault(SafeReason::Stale),
            Some(Transition::EnteredSafe(SafeReason::Stale))
        );
        assert_eq!(s.fault(SafeReason::Stale), None, "no repeated transition");
        assert_eq!(s.fault(SafeReason::BadState), None, "the first reason stays");
        assert_eq!(
            s.fault(SafeReason::PlantChanged),
            Some(Transition::EnteredSafe(SafeReason::PlantChanged)),
            "a held fault takes over"
        );
        assert_eq!(s.entered, 1, "one entry, however many faults");
        s.hold(SafeReason::PlantChanged, false);
        assert_eq!((s.good_sample(), s.good_sample()), (None, None));
        assert_eq!(s.good_sample(), Some(Transition::Resumed));
        assert_eq!(s.safe(), None);
        let mut never = Supervisor::new(Resume::Never);
        never.fault(SafeReason::BadState);
        for _ in 0..100 {
            assert_eq!(never.good_sample(), None);
        }
        let mut est = Supervisor::new(Resume::AfterGood(1));
        est.fault(SafeReason::Estimates);
        assert_eq!(est.good_sample(), None, "estimate faults latch");
        assert_eq!(est.fault(SafeReason::Stale), None, "and keep their reason");
    }

    #[test]
    fn an_operator_stop_latches_until_resumed_and_never_hides_a_latched_fault() {
        let mut s = Supervisor::new(Resume::AfterGood(1));
        assert_eq!(s.resume(), ResumeOutcome::NotStopped);
        assert_eq!(s.stop(), Some(Transition::EnteredSafe(SafeReason::OperatorStop)));
        for _ in 0..100 {
            assert_eq!(s.good_sample(), None, "good samples do not lift an operator stop");
        }
        assert_eq!(s.fault(SafeReason::Stale), None, "the operator stop stays the reason");
        assert_eq!(s.stop(), None, "a second stop changes nothing");
        assert_eq!(s.resume(), ResumeOutcome::Lifted(Some(Transition::Resumed)));
        assert_eq!((s.safe(), s.stopped(), s.entered), (None, false, 1));
        // Over a fault that resumes by itself: the stop takes over, and resuming runs the law.
        s.fault(SafeReason::Stale);
        assert_eq!(s.stop(), Some(Transition::EnteredSafe(SafeReason::OperatorStop)));
        assert_eq!(s.resume(), ResumeOutcome::Lifted(Some(Transition::Resumed)));
        // Over a held announcement fault: resuming gives the safe state back to it.
        s.hold(SafeReason::PlantChanged, true);
        s.stop();
        assert_eq!(
            s.resume(),
            ResumeOutcome::Lifted(Some(Transition::EnteredSafe(SafeReason::PlantChanged)))
        );
        assert_eq!(s.safe(), Some(SafeReason::PlantChanged));
        // A latched fault keeps its reason through a stop and a resume.
        let mut l = Supervisor::new(Resume::AfterGood(1));
        l.fault(SafeReason::Estimates);
        assert_eq!(l.stop(), None);
        assert_eq!(l.safe(), Some(SafeReason::Estimates));
        assert_eq!(l.resume(), ResumeOutcome::StillSafe(SafeReason::Estimates));
        assert_eq!(l.safe(), Some(SafeReason::Estimates));
    }

    #[test]
    fn a_restart_is_a_seq_back_no_higher_than_the_periods_since_the_last_state() {
        let p = 1_000_000;
        let last = 5_000_000_000;
        assert!(is_restart(0, last + p, 5000, last, p));
        assert!(
            is_restart(3, last + 2_000 * p, 5000, last, p),
            "seq 0 superseded, 2 s later"
        );
        assert!(
            !is_restart(4900, last + p, 5000, last, p),
            "back by 100 one period later"
        );
        assert!(
            !is_restart(300, last + 299 * p, 5000, last, p),
            "too high for the time elapsed"
        );
        assert!(
            !is_restart(0, last - 1, 5000, last, p),
            "an older stamp is not a restart"
        );
        assert!(!is_restart(0, last + p, 0, last, p), "0 after 0 is a replay");
    }

    #[test]
    fn the_damping_safe_action_is_bounded_by_the_torque_limit() {
        let mut l = OutputLimits::<2>::new(VecN::<2>::new(10.0, 20.0), VecN::<2>::repeat(f64::INFINITY));
        let tau = SafeAction::Damping(VecN::<2>::new(5.0, 5.0)).torque(&VecN::<2>::new(1e200, -3.0));
        assert_eq!(l.apply(&tau, 0.001), (VecN::<2>::new(-10.0, 15.0), true));
    }

    #[test]
    fn output_limits_clip_and_count() {
        let mut l = OutputLimits::<1>::new(VecN::<1>::new(10.0), VecN::<1>::new(1000.0));
        assert_eq!(l.apply(&VecN::<1>::new(5.0), 0.001), (VecN::<1>::new(5.0), false));
        // Rate: at most 1 N m per ms.
        assert_eq!(l.apply(&VecN::<1>::new(9.0), 0.001), (VecN::<1>::new(6.0), true));
        let mut m = OutputLimits::<1>::new(VecN::<1>::new(10.0), VecN::<1>::repeat(f64::INFINITY));
        assert_eq!(m.apply(&VecN::<1>::new(-50.0), 0.001), (VecN::<1>::new(-10.0), true));
        assert_eq!((l.rate_clipped_ticks, m.clipped_ticks), (1, 1));
    }

    #[test]
    fn safe_actions_and_estimate_guard() {
        assert_eq!(
            SafeAction::Damping(VecN::<2>::new(2.0, 3.0)).torque(&VecN::<2>::new(1.0, -1.0)),
            VecN::<2>::new(-2.0, 3.0)
        );
        assert_eq!(
            SafeAction::<2>::Zero.torque(&VecN::<2>::new(1.0, 1.0)),
            VecN::<2>::zeros()
        );
        let g = EstimateGuard::norm(10.0);
        assert!(g.check(&[3.0, 4.0]) && g.check(&[-3.0, 4.0]));
        assert!(!g.check(&[f64::INFINITY]) && !g.check(&[8.0, 8.0]));
        let g = EstimateGuard {
            norm_max: 10.0,
            lower: vec![0.0, f64::NEG_INFINITY],
        };
        assert!(g.check(&[3.0, -4.0]) && g.check(&[0.0, 1.0]));
        assert!(!g.check(&[-1e-9, 1.0]), "a negative mass is not physical");
        assert!(!g.check(&[f64::NAN, 1.0]));
    }
}

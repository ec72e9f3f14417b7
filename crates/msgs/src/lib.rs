//! The wire contract shared by every process (controller, plant simulator, hardware bridges,
//! monitor): fixed-layout `#[repr(C)]` zero-copy types and the service names they travel on.
//!
//! Rules a bridge relies on:
//! - Joint vectors are `[f64; MAX_DOF]`; only the first `dof` entries are meaningful, the rest
//!   are zero. Units: rad, rad/s, N m (revolute joints), joint order as in the arm model.
//! - `stamp_ns` is `CLOCK_MONOTONIC` in nanoseconds in real-time mode, and simulated time since
//!   the start of the run (also ns) in lockstep mode.
//! - `seq` starts at 0 and increases with every message a publisher sends (by one; a reader may
//!   see gaps: dropped samples). A plant restart counts its `JointState` seq from 0 again, one per
//!   period: a seq lower than the last accepted one, stamped later than it by at least seq
//!   periods, is a restart; any other seq that does not increase is rejected. A lockstep retransmit repeats a state unchanged.
//! - docs/WIRE.md is the one description of the contract (timing, cadence, checks); these docs
//!   and the C and Python bindings only summarise it.
//! - Any change of a type's layout or meaning bumps [`WIRE_VERSION`].

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// Version of this contract; bumped on any layout or semantic change (docs/WIRE.md, Versioning).
pub const WIRE_VERSION: u32 = 3;
/// Largest number of joints any message carries.
pub const MAX_DOF: usize = 7;
/// Largest number of parameter estimates `ControllerStatus` carries: every parameter of a
/// `MAX_DOF` serial arm, 10 inertial ones per body (m, m c, the six of the inertia tensor) plus
/// viscous and Coulomb friction per joint, as `rbd::MAX_PARAMS` counts them.
pub const MAX_PARAMS: usize = (10 + 2) * MAX_DOF;

// The array lengths are part of the layout: changing MAX_DOF (hence MAX_PARAMS) is a new
// WIRE_VERSION, so the compiler stops whoever does it here.
const _: () = assert!(MAX_PARAMS == 84, "MAX_PARAMS is (10 + 2) x 7 = 84 in this WIRE_VERSION");
const _: () = assert!(
    core::mem::size_of::<ControllerStatus>() == 48 + 8 * MAX_PARAMS + 3 * 8 * MAX_DOF,
    "ControllerStatus: 48 header bytes, theta_hat, then q_err, s, tau"
);

/// A plant sends `PlantInfo` (then `PlantTiming`) after every this many states it publishes
/// (docs/WIRE.md, "Handshake"), besides at start and with every lockstep retransmit.
pub const ANNOUNCE_EVERY_STATES: u64 = 20;
/// ... and never lets more than this pass without one, even while it publishes no states (a low
/// rate, a silent device), ns. A controller that attaches late waits at most this long.
pub const ANNOUNCE_MAX_INTERVAL_NS: u64 = 500_000_000;
/// In real time, a `JointState` stamped more than this ahead of the receiver's
/// `CLOCK_MONOTONIC` is rejected (it comes from another clock), ns.
pub const MAX_STAMP_AHEAD_NS: u64 = 1_000_000;
/// Real time: a `JointState` stamped longer ago than this when the controller receives it comes
/// from another clock (or a link that delivers old samples) and is rejected: the trajectory and
/// the run follow the controller's clock, never a plant's stale one.
pub const MAX_STATE_AGE_NS: u64 = 500_000_000;
/// The controller's default tick phase after each state's stamp (timer clock,
/// `realtime.phase_after_state_us`), ns: a real-time plant's state must be visible on the
/// service well within it, or the controller's tick finds no new state (a stale tick).
pub const DEFAULT_PHASE_AFTER_STATE_NS: u64 = 250_000;

pub mod layout;
pub mod names;

/// `JointState::flags` bits.
pub mod state_flags {
    /// `tau_measured` holds a measurement (otherwise it is zero).
    pub const HAS_MEASURED_TORQUE: u32 = 1 << 0;
    /// No valid command for the plant's timeout (or none yet: brakes on): the plant applies its
    /// watchdog action (zero torque, hold or damping).
    pub const COMMAND_TIMEOUT: u32 = 1 << 1;
    /// The applied torque was clipped at the plant's limits during the last period.
    pub const TORQUE_SATURATED: u32 = 1 << 2;
    /// The publisher runs in lockstep: it waits for the command answering this state.
    pub const LOCKSTEP: u32 = 1 << 3;
    /// Last sample of a finite run: the publisher stops after this one.
    pub const END_OF_RUN: u32 = 1 << 4;
}

/// `TorqueCommand::flags` bits, set by the controller. A plant applies a command whatever these
/// bits are (it must not reject one for them); they tell it what the command means.
pub mod command_flags {
    /// This command is the controller's safe action (it is in its safe state).
    pub const SAFE: u32 = 1 << 0;
    /// The controller ends its run on purpose after this command: the plant's watchdog engaging
    /// afterwards is the expected end, not a fault (a plant logs it at INFO and puts the brakes
    /// on until the next command).
    pub const FINAL: u32 = 1 << 1;
}

/// `ControllerStatus::flags` bits.
pub mod status_flags {
    /// No fresh joint state arrived for this tick; the command was computed on the previous one.
    pub const STALE_STATE: u32 = 1 << 0;
    /// The controller runs in lockstep.
    pub const LOCKSTEP: u32 = 1 << 1;
    /// The run is over; this is the last status.
    pub const FINISHED: u32 = 1 << 2;
    /// The controller is in its safe state (see `safe_reason`); it commands the safe action.
    pub const SAFE_STATE: u32 = 1 << 3;
    /// The last command was clipped by the output limits.
    pub const TORQUE_CLIPPED: u32 = 1 << 4;
}

/// Measured joint state, published by the plant (simulator or hardware bridge).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::JointState"))]
#[repr(C)]
pub struct JointState {
    pub seq: u64,
    /// When q and q' were sampled (see the crate docs for the clock).
    pub stamp_ns: u64,
    pub dof: u32,
    /// [`state_flags`] bits.
    pub flags: u32,
    /// Joint positions, rad.
    pub q: [f64; MAX_DOF],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_DOF],
    /// Measured (or, in simulation, applied) joint torques, N m; see `HAS_MEASURED_TORQUE`.
    pub tau_measured: [f64; MAX_DOF],
}

/// Joint torque command, published by the controller in answer to one `JointState`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::TorqueCommand"))]
#[repr(C)]
pub struct TorqueCommand {
    pub seq: u64,
    /// When the command was computed (same clock as `JointState::stamp_ns`).
    pub stamp_ns: u64,
    /// `seq` of the `JointState` this command was computed from.
    pub state_seq: u64,
    /// `stamp_ns` of that state, echoed so the plant can measure sensor-to-actuation latency.
    pub state_stamp_ns: u64,
    pub dof: u32,
    /// [`command_flags`] bits.
    pub flags: u32,
    /// Joint torques, N m.
    pub tau: [f64; MAX_DOF],
}

/// Controller state at a lower rate: estimates and errors, for monitors and recorders.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::ControllerStatus"))]
#[repr(C)]
pub struct ControllerStatus {
    pub seq: u64,
    pub stamp_ns: u64,
    /// Trajectory time, s.
    pub t: f64,
    /// Identifier of the control law (`arm_core::law::LawId`).
    pub law_id: u32,
    pub dof: u32,
    /// Number of valid entries in `theta_hat`.
    pub n_estimates: u32,
    /// [`status_flags`] bits.
    pub flags: u32,
    /// Why the controller is in its safe state (0 = not safe; see `arm_core::safety::SafeReason`).
    pub safe_reason: u32,
    pub _reserved: u32,
    /// Parameter estimates theta^ (in the order of the model's parameter names).
    pub theta_hat: [f64; MAX_PARAMS],
    /// Tracking error q~ = q - q_d, rad.
    pub q_err: [f64; MAX_DOF],
    /// Composite error s = q~' + Lambda q~, rad/s.
    pub s: [f64; MAX_DOF],
    /// Last commanded torque, N m.
    pub tau: [f64; MAX_DOF],
}

/// Distribution of one per-tick quantity since the start of the run, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::LatencySummary"))]
#[repr(C)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub p9999_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

/// Loop timing of the controller since the start of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::LoopTiming"))]
#[repr(C)]
pub struct LoopTiming {
    pub seq: u64,
    pub stamp_ns: u64,
    /// Nominal period, ns.
    pub period_ns: u64,
    /// Ticks executed.
    pub ticks: u64,
    /// Periods skipped because the loop woke up more than one period late.
    pub missed_ticks: u64,
    /// Ticks that found no new joint state.
    pub stale_ticks: u64,
    /// Wake-up time minus deadline.
    pub lateness: LatencySummary,
    /// Time from wake-up to torque published.
    pub compute: LatencySummary,
    /// Age of the joint state used (wake-up time minus its stamp).
    pub state_age: LatencySummary,
    /// Time between consecutive ticks.
    pub period: LatencySummary,
    /// 1 when the loop runs in lockstep (lateness and age are then not meaningful).
    pub lockstep: u32,
    pub _reserved: u32,
}

/// What a plant (or bridge) is: sent at start, after every [`ANNOUNCE_EVERY_STATES`] states,
/// at least every [`ANNOUNCE_MAX_INTERVAL_NS`] and with every lockstep retransmit, so a controller
/// that starts later can check it is talking to the arm its scenario describes (the handshake),
/// and knows the plant's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::PlantInfo"))]
#[repr(C)]
pub struct PlantInfo {
    pub wire_version: u32,
    pub dof: u32,
    /// Publishing rate, Hz.
    pub rate_hz: f64,
    /// Arm model identifier, NUL-padded ASCII (e.g. "lewis").
    pub model: [u8; 32],
    /// Command watchdog timeout, ns.
    pub command_timeout_ns: u64,
    /// 1 when the plant runs in lockstep.
    pub lockstep: u32,
    pub _reserved: u32,
    /// Per-joint torque limit |tau_i| <= tau_max_i the plant enforces (saturates at), N m;
    /// `+inf` = the plant knows no limit. Finite entries are > 0.
    pub tau_max: [f64; MAX_DOF],
    /// Per-joint velocity limit |q'_i| <= qd_max_i, rad/s; `+inf` = none. Finite entries are > 0.
    pub qd_max: [f64; MAX_DOF],
    /// Per-joint position limits q_min_i <= q_i <= q_max_i, rad; `-inf` / `+inf` = none.
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
}

impl PlantInfo {
    /// An announcement without limits (+inf, -inf for the first `dof` joints, 0 past them): set
    /// the limits the plant knows on the result.
    pub fn unlimited(model: &str, dof: usize, rate_hz: f64, command_timeout_ns: u64, lockstep: bool) -> Self {
        let n = dof.min(MAX_DOF);
        let mut p = PlantInfo {
            wire_version: WIRE_VERSION,
            dof: dof as u32,
            rate_hz,
            model: name32(model),
            command_timeout_ns,
            lockstep: u32::from(lockstep),
            ..Default::default()
        };
        p.tau_max[..n].fill(f64::INFINITY);
        p.qd_max[..n].fill(f64::INFINITY);
        p.q_min[..n].fill(f64::NEG_INFINITY);
        p.q_max[..n].fill(f64::INFINITY);
        p
    }

    /// The model identifier as text.
    pub fn model_name(&self) -> &str {
        let n = self.model.iter().position(|b| *b == 0).unwrap_or(self.model.len());
        core::str::from_utf8(&self.model[..n]).unwrap_or("?")
    }

    /// The announcement with torque limits `tau_max` (one per joint, `+inf` = none) and no
    /// velocity or position limits for its first `dof` joints; padding stays zero.
    pub fn with_torque_limits(mut self, tau_max: &[f64]) -> Self {
        let n = (self.dof as usize).min(MAX_DOF);
        for j in 0..n {
            self.tau_max[j] = tau_max.get(j).copied().unwrap_or(f64::INFINITY);
            self.qd_max[j] = f64::INFINITY;
            self.q_min[j] = f64::NEG_INFINITY;
            self.q_max[j] = f64::INFINITY;
        }
        self
    }

    /// Whether every field is well formed, on its own (the one check a controller applies at
    /// the handshake and to every re-announcement): a known wire version, 1..=MAX_DOF joints,
    /// a finite rate > 0, a NUL-terminated ASCII model name, a command timeout > 0, lockstep 0
    /// or 1, and limits that are not NaN, with finite torque and velocity limits > 0,
    /// q_min < q_max, and zero padding past `dof`. Allocation-free.
    pub fn validate(&self) -> Result<(), InfoDefect> {
        use InfoDefect as D;
        if self.wire_version != WIRE_VERSION {
            return Err(D::WireVersion(self.wire_version));
        }
        let n = self.dof as usize;
        if n == 0 || n > MAX_DOF {
            return Err(D::Dof(self.dof));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(D::Rate(self.rate_hz));
        }
        let len = self.model.iter().position(|b| *b == 0);
        if !len.is_some_and(|l| l > 0 && self.model[..l].iter().all(|b| b.is_ascii_graphic())) {
            return Err(D::Model);
        }
        if self.command_timeout_ns == 0 {
            return Err(D::CommandTimeout);
        }
        if self.lockstep > 1 {
            return Err(D::Lockstep(self.lockstep));
        }
        for j in 0..MAX_DOF {
            let lims = [
                (LimitField::TauMax, self.tau_max[j]),
                (LimitField::QdMax, self.qd_max[j]),
                (LimitField::QMin, self.q_min[j]),
                (LimitField::QMax, self.q_max[j]),
            ];
            // NaN first, so the field named is the one that holds it.
            let nan_first = lims
                .iter()
                .filter(|l| l.1.is_nan())
                .chain(lims.iter().filter(|l| !l.1.is_nan()));
            for &(field, v) in nan_first {
                let ok = if j >= n {
                    v == 0.0
                } else {
                    match field {
                        LimitField::TauMax | LimitField::QdMax => v > 0.0,
                        LimitField::QMin => v < self.q_max[j] && v != f64::INFINITY,
                        LimitField::QMax => v > self.q_min[j] && v != f64::NEG_INFINITY,
                    }
                };
                if !ok {
                    return Err(D::Limit {
                        field,
                        joint: j,
                        value: v,
                    });
                }
            }
        }
        Ok(())
    }
}

/// A limit field of [`PlantInfo`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitField {
    TauMax,
    QdMax,
    QMin,
    QMax,
}

impl LimitField {
    pub fn name(self) -> &'static str {
        match self {
            LimitField::TauMax => "tau_max",
            LimitField::QdMax => "qd_max",
            LimitField::QMin => "q_min",
            LimitField::QMax => "q_max",
        }
    }
}

/// What is wrong with a [`PlantInfo`] (see [`PlantInfo::validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InfoDefect {
    WireVersion(u32),
    Dof(u32),
    Rate(f64),
    Model,
    CommandTimeout,
    Lockstep(u32),
    /// `joint` counts from 0; past `dof` the entry must be 0 (padding).
    Limit {
        field: LimitField,
        joint: usize,
        value: f64,
    },
}

impl InfoDefect {
    /// The defect's number on the wire (`ControllerEvent::code` of `PLANT_INVALID`): 1 wire
    /// version, 2 dof, 3 rate, 4 model, 5 command timeout, 6 lockstep, 7 a limit.
    pub fn code(&self) -> u32 {
        match self {
            InfoDefect::WireVersion(_) => 1,
            InfoDefect::Dof(_) => 2,
            InfoDefect::Rate(_) => 3,
            InfoDefect::Model => 4,
            InfoDefect::CommandTimeout => 5,
            InfoDefect::Lockstep(_) => 6,
            InfoDefect::Limit { .. } => 7,
        }
    }
}

impl core::fmt::Display for InfoDefect {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            InfoDefect::WireVersion(v) => write!(f, "wire_version = {v} (this side speaks {WIRE_VERSION})"),
            InfoDefect::Dof(d) => write!(f, "dof = {d} is not in 1..={MAX_DOF}"),
            InfoDefect::Rate(r) => write!(f, "rate_hz = {r} is not a finite rate > 0"),
            InfoDefect::Model => write!(f, "model is not NUL-terminated, non-empty printable ASCII"),
            InfoDefect::CommandTimeout => write!(f, "command_timeout_ns = 0"),
            InfoDefect::Lockstep(v) => write!(f, "lockstep = {v} is neither 0 nor 1"),
            InfoDefect::Limit { field, joint, value } => {
                write!(f, "{}[{}] = {value} is not a valid limit", field.name(), joint + 1)
            }
        }
    }
}

/// A NUL-padded fixed-size name.
pub fn name32(s: &str) -> [u8; 32] {
    let mut out = [0u8; 32];
    let n = s.len().min(31);
    out[..n].copy_from_slice(&s.as_bytes()[..n]);
    out
}

/// The plant's (or bridge's) view of the loop, published at a low rate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::PlantTiming"))]
#[repr(C)]
pub struct PlantTiming {
    pub seq: u64,
    pub stamp_ns: u64,
    /// States published.
    pub states: u64,
    /// Commands applied.
    pub commands: u64,
    /// Commands rejected (wrong DOF or non-zero padding, non-finite, answering a future or a
    /// too old state).
    pub rejected_commands: u64,
    /// Periods under the watchdog action (the brake phase before the first command excluded).
    pub timeout_periods: u64,
    /// State stamp -> the command answering it was sent (its `stamp_ns`).
    pub sensor_to_command: LatencySummary,
    /// State stamp -> the plant picked the answering command up (sensor-to-actuation).
    pub sensor_to_actuation: LatencySummary,
    /// The plant's own wake-up lateness.
    pub lateness: LatencySummary,
}

/// `ControllerEvent::kind` values: what happened (the controller's guard, docs/SAFETY.md).
/// docs/WIRE.md ("Event kinds") gives `code`, `state_seq`, `value` and `threshold` per kind.
pub mod event_kind {
    /// Entered the safe state; `code` = `arm_core::safety::SafeReason` (as
    /// `ControllerStatus::safe_reason`).
    pub const SAFE: u32 = 1;
    /// Left the safe state (the law runs again).
    pub const RESUMED: u32 = 2;
    /// A joint state was rejected; `state_seq` is its seq, `code` the rejection kind (1 wrong
    /// DOF, 2 non-finite, 3 out of limits, 4 seq not increasing, 5 stamp ahead of the clock,
    /// 6 stamp backwards, 7 too old, 8 lockstep seq skip, 9 lockstep stamp off its step).
    pub const REJECTED: u32 = 3;
    /// The plant restarted (its seq began again); `state_seq` is the new seq.
    pub const PLANT_RESTARTED: u32 = 4;
    /// The plant's announcement changed from the accepted one.
    pub const PLANT_CHANGED: u32 = 5;
    /// The plant announces an invalid PlantInfo; `code` names the defect
    /// ([`crate::InfoDefect::code`]).
    pub const PLANT_INVALID: u32 = 6;
    /// The plant announces the accepted PlantInfo again.
    pub const PLANT_RESTORED: u32 = 7;
    /// The law reported a fault (e.g. near a singularity): `value` is its measure, `threshold`
    /// the limit it crossed.
    pub const LAW_FAULT: u32 = 8;

    /// The kind's name, as the `kind` of the events in summary.json ("?" for an unknown one).
    pub fn name(kind: u32) -> &'static str {
        match kind {
            SAFE => "safe",
            RESUMED => "resumed",
            REJECTED => "rejected",
            PLANT_RESTARTED => "plant_restarted",
            PLANT_CHANGED => "plant_changed",
            PLANT_INVALID => "plant_invalid",
            PLANT_RESTORED => "plant_restored",
            LAW_FAULT => "law_fault",
            _ => "?",
        }
    }
}

/// One event of the controller's guard, published (controller -> monitors, recorders) on the
/// `events` service, off the hot path: the loop queues it (at most 64
/// between two status publishes) and sends the queue with each
/// `ControllerStatus`, and the rest at the end of the run. A repeat of an event still waiting
/// in the queue (same `kind` and `code`, e.g. a state rejected every tick) is not queued but
/// counted in `dropped`, like an event that found the queue full; safe and resumed are never
/// collapsed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::ControllerEvent"))]
#[repr(C)]
pub struct ControllerEvent {
    /// Counts events published, from 0 (a gap: a sample lost on the way).
    pub seq: u64,
    /// When it happened: CLOCK_MONOTONIC in real time; in lockstep the stamp of the state of
    /// the last tick (the simulated clock `t` is on), ns.
    pub stamp_ns: u64,
    /// Trajectory time of the last tick when it happened (the trace's `t`), s.
    pub t: f64,
    /// [`event_kind`] value.
    pub kind: u32,
    /// Kind-specific code (safe reason, rejection kind, announcement defect), else 0.
    pub code: u32,
    /// The joint state concerned (rejected, restart), else 0.
    pub state_seq: u64,
    /// Kind-specific measure (a law fault's value, a rejected state's value), else 0.
    pub value: f64,
    /// The limit `value` crossed, else 0.
    pub threshold: f64,
    /// Events the controller did not queue before this one (collapsed repeats and queue
    /// overflow), total so far.
    pub dropped: u64,
}

/// `ControlRequest::command` values.
pub mod control_command {
    /// Enter the safe state (reason `OperatorStop`, 7) and stay there until a local resume.
    pub const STOP: u32 = 1;
    /// Lift an operator stop (refused unless `origin` is `LOCAL`).
    pub const RESUME: u32 = 2;
    /// Change nothing; answer with the state.
    pub const QUERY: u32 = 3;
}

/// `ControlRequest::origin` values.
pub mod control_origin {
    /// A process on this host (`armctl stop --instance NAME`).
    pub const LOCAL: u32 = 1;
    /// Forwarded by a gateway from another host (`armctl stop --zenoh ...`).
    pub const REMOTE: u32 = 2;
}

/// Length of the text fields of the control types (UTF-8, NUL-padded, cut at a character).
pub const CONTROL_TEXT_LEN: usize = 64;

/// A supervisor's request to the controller on the `control` request-response service
/// (client -> controller), answered by one [`ControlResponse`]. The controller reads requests
/// off its hot path, at the status rate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::ControlRequest"))]
#[repr(C)]
pub struct ControlRequest {
    /// The client's CLOCK_MONOTONIC when it sent the request, ns (for the log).
    pub stamp_ns: u64,
    /// [`control_command`] value.
    pub command: u32,
    /// [`control_origin`] value.
    pub origin: u32,
    /// Why, in the operator's words (kept in the event's detail in summary.json).
    pub reason: [u8; CONTROL_TEXT_LEN],
}

/// The controller's answer to a [`ControlRequest`]: what it did and its state after it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("armctl::ControlResponse"))]
#[repr(C)]
pub struct ControlResponse {
    /// When it answered: CLOCK_MONOTONIC, ns.
    pub stamp_ns: u64,
    /// Its trajectory time then (the last tick's `t`; 0 before the first tick), s.
    pub t: f64,
    /// The request's `command`.
    pub command: u32,
    /// 1: carried out; 0: refused (`message` says why).
    pub accepted: u32,
    /// 1: in the safe state after the request.
    pub safe: u32,
    /// Its safe reason when safe (as `ControllerStatus::safe_reason`), else 0.
    pub safe_reason: u32,
    /// What happened or why not, in words.
    pub message: [u8; 2 * CONTROL_TEXT_LEN],
}

/// Copy `text` into a NUL-padded field, cut at a UTF-8 character boundary if too long.
pub fn text_field<const M: usize>(text: &str) -> [u8; M] {
    let mut n = text.len().min(M);
    while !text.is_char_boundary(n) {
        n -= 1;
    }
    let mut out = [0u8; M];
    out[..n].copy_from_slice(&text.as_bytes()[..n]);
    out
}

/// The text of a NUL-padded field (invalid UTF-8 is replaced).
pub fn field_text(field: &[u8]) -> String {
    let n = field.iter().position(|b| *b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..n]).into_owned()
}

macro_rules! zeroed_default {
    ($($t:ty),*) => {$(
        impl Default for $t {
            fn default() -> Self {
                // SAFETY: plain-old-data made of integers and floats only; all-zero is valid.
                unsafe { core::mem::zeroed() }
            }
        }
    )*};
}
zeroed_default!(
    JointState,
    TorqueCommand,
    ControllerStatus,
    LoopTiming,
    PlantTiming,
    PlantInfo,
    ControllerEvent,
    ControlRequest,
    ControlResponse
);

/// Copy the first `dof` entries of `src` into a zero-padded wire array.
pub fn pack<const M: usize>(src: &[f64]) -> [f64; M] {
    let mut out = [0.0; M];
    let n = src.len().min(M);
    out[..n].copy_from_slice(&src[..n]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    // The layout is the contract: a change here must come with a WIRE_VERSION bump.
    #[test]
    fn layouts_are_fixed() {
        assert_eq!(size_of::<JointState>(), 24 + 3 * 8 * MAX_DOF);
        assert_eq!(offset_of!(JointState, q), 24);
        assert_eq!(offset_of!(JointState, tau_measured), 24 + 2 * 8 * MAX_DOF);
        assert_eq!(size_of::<TorqueCommand>(), 40 + 8 * MAX_DOF);
        assert_eq!(offset_of!(TorqueCommand, tau), 40);
        assert_eq!(offset_of!(ControllerStatus, theta_hat), 48);
        assert_eq!(offset_of!(ControllerStatus, q_err), 48 + 8 * MAX_PARAMS);
        assert_eq!(size_of::<ControllerStatus>(), 48 + 8 * MAX_PARAMS + 3 * 8 * MAX_DOF);
        assert_eq!(size_of::<LatencySummary>(), 64);
        assert_eq!(offset_of!(LoopTiming, lateness), 48);
        assert_eq!(size_of::<LoopTiming>(), 48 + 4 * 64 + 8);
        for a in [
            align_of::<JointState>(),
            align_of::<TorqueCommand>(),
            align_of::<LoopTiming>(),
        ] {
            assert_eq!(a, 8);
        }
    }

    fn good_info() -> PlantInfo {
        let mut p = PlantInfo::unlimited("lewis", 2, 1000.0, 50_000_000, false);
        p.tau_max[..2].copy_from_slice(&[100.0, f64::INFINITY]);
        p.qd_max[..2].copy_from_slice(&[f64::INFINITY, 3.0]);
        p.q_min[..2].copy_from_slice(&[-3.0, f64::NEG_INFINITY]);
        p.q_max[..2].copy_from_slice(&[3.0, f64::INFINITY]);
        p
    }

    #[test]
    fn plant_info_validation_names_the_defect() {
        assert_eq!(good_info().validate(), Ok(()));
        let bad = |f: fn(&mut PlantInfo)| {
            let mut p = good_info();
            f(&mut p);
            p.validate().unwrap_err().to_string()
        };
        assert!(bad(|p| p.rate_hz = f64::NAN).starts_with("rate_hz = NaN"));
        assert!(bad(|p| p.rate_hz = 0.0).starts_with("rate_hz = 0"));
        assert!(bad(|p| p.dof = 0).starts_with("dof = 0"));
        assert!(bad(|p| p.dof = 8).starts_with("dof = 8"));
        // A version-2 peer is told both versions.
        assert_eq!(
            bad(|p| p.wire_version = WIRE_VERSION - 1),
            format!("wire_version = {} (this side speaks {WIRE_VERSION})", WIRE_VERSION - 1)
        );
        assert!(bad(|p| p.model = [b'x'; 32]).starts_with("model"));
        assert!(bad(|p| p.model = [0; 32]).starts_with("model"));
        assert!(bad(|p| p.command_timeout_ns = 0).starts_with("command_timeout_ns"));
        assert!(bad(|p| p.lockstep = 2).starts_with("lockstep = 2"));
        assert_eq!(
            bad(|p| p.tau_max[0] = f64::NAN),
            "tau_max[1] = NaN is not a valid limit"
        );
        assert_eq!(bad(|p| p.tau_max[1] = -1.0), "tau_max[2] = -1 is not a valid limit");
        assert_eq!(bad(|p| p.tau_max[0] = 0.0), "tau_max[1] = 0 is not a valid limit");
        assert_eq!(bad(|p| p.qd_max[1] = 0.0), "qd_max[2] = 0 is not a valid limit");
        assert_eq!(bad(|p| p.q_min[0] = 4.0), "q_min[1] = 4 is not a valid limit");
        assert_eq!(bad(|p| p.q_max[1] = f64::NAN), "q_max[2] = NaN is not a valid limit");
        assert_eq!(bad(|p| p.tau_max[2] = 5.0), "tau_max[3] = 5 is not a valid limit");
    }

    #[test]
    fn an_announcement_without_limits_is_valid_and_says_so() {
        let p = PlantInfo::unlimited("link1", 1, 1000.0, 5_000_000, false);
        assert_eq!(p.validate(), Ok(()));
        assert_eq!(
            (p.tau_max[0], p.q_min[0], p.q_max[0]),
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY)
        );
        assert_eq!(p.tau_max[1..], [0.0; MAX_DOF - 1]);
        let mut q = PlantInfo::unlimited("lewis", 2, 500.0, 5_000_000, true);
        assert_eq!((q.lockstep, q.model_name()), (1, "lewis"));
        q.tau_max[..2].copy_from_slice(&[100.0, 50.0]);
        assert_eq!(q.validate(), Ok(()));
        // Padding past dof is part of the check: a 7-joint default would not be a 2-joint arm's.
        q.qd_max[2] = f64::INFINITY;
        assert!(q.validate().is_err());
    }

    #[test]
    fn flag_bits_are_distinct_within_each_module() {
        for bits in [
            &[command_flags::SAFE, command_flags::FINAL][..],
            &[
                state_flags::HAS_MEASURED_TORQUE,
                state_flags::COMMAND_TIMEOUT,
                state_flags::TORQUE_SATURATED,
                state_flags::LOCKSTEP,
                state_flags::END_OF_RUN,
            ],
        ] {
            let all = bits.iter().fold(0, |a, b| a | b);
            assert_eq!(all.count_ones() as usize, bits.len(), "{bits:?}");
        }
    }

    #[test]
    fn control_text_is_cut_at_a_character_and_read_back() {
        let f: [u8; 4] = text_field("abé!");
        assert_eq!(field_text(&f), "abé");
        let g: [u8; 3] = text_field("abé");
        assert_eq!(field_text(&g), "ab", "é would not fit whole");
        assert_eq!(field_text(&text_field::<8>("")), "");
    }

    #[test]
    fn pack_zero_pads() {
        let a: [f64; MAX_DOF] = pack(&[1.0, 2.0]);
        assert_eq!(a, [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
}

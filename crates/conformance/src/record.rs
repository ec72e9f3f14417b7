//! What the probe saw and did, with the probe's receive times: the input of every check.

use msgs::{PlantInfo, PlantTiming, MAX_DOF};

/// One received `JointState`, reduced to what the checks need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateObs {
    /// Probe's CLOCK_MONOTONIC at receipt, ns.
    pub recv_ns: u64,
    pub seq: u64,
    pub stamp_ns: u64,
    pub dof: u32,
    pub flags: u32,
    /// q and q' finite in the first `dof` entries.
    pub finite: bool,
    /// Every entry beyond `dof` is zero (q, q', tau_measured).
    pub padding_zero: bool,
    /// tau_measured finite (a plant that applied a NaN command shows it here).
    pub tau_finite: bool,
    /// The measured (simulators: applied) torque, N m (meaningful with `HAS_MEASURED_TORQUE`).
    pub tau_measured: [f64; MAX_DOF],
}

/// What the probe commands during a phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Send {
    /// No commands (the watchdog must engage).
    Nothing,
    /// A valid damping command answering each new state.
    Valid,
    /// A malformed command answering each new state; it must be rejected.
    Bad(Malformed),
}

/// The malformed commands a plant must reject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// NaN on the first joint.
    NanTorque,
    /// +inf on the last joint.
    InfTorque,
    /// dof one more than the plant's (one less when it has `MAX_DOF`).
    WrongDof,
    /// dof 0.
    ZeroDof,
    /// A non-zero torque beyond `dof`.
    NonzeroPadding,
    /// `state_seq` of a state the plant has not published yet (stamp valid).
    FutureSeq,
    /// `state_stamp_ns` of a state the plant has not published yet (seq valid).
    FutureStamp,
    /// Answers a state older than [`crate::MAX_COMMAND_AGE_NS`].
    StaleState,
}

impl Malformed {
    pub const ALL: [Malformed; 8] = [
        Malformed::NanTorque,
        Malformed::InfTorque,
        Malformed::WrongDof,
        Malformed::ZeroDof,
        Malformed::NonzeroPadding,
        Malformed::FutureSeq,
        Malformed::FutureStamp,
        Malformed::StaleState,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Malformed::NanTorque => "NaN torque",
            Malformed::InfTorque => "infinite torque",
            Malformed::WrongDof => "wrong dof",
            Malformed::ZeroDof => "dof 0",
            Malformed::NonzeroPadding => "torque beyond dof",
            Malformed::FutureSeq => "answers a future seq",
            Malformed::FutureStamp => "answers a future stamp",
            Malformed::StaleState => "answers a state 2 s old",
        }
    }
}

/// One phase of the probe's script.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    pub send: Send,
    pub start_ns: u64,
    pub end_ns: u64,
    /// Commands sent in the phase.
    pub sent: u64,
    /// Send time of the last command of the phase.
    pub last_sent_ns: Option<u64>,
}

/// Everything the probe observed.
#[derive(Debug, Clone, Default)]
pub struct Record {
    pub info: Vec<(u64, PlantInfo)>,
    pub timing: Vec<(u64, PlantTiming)>,
    pub states: Vec<StateObs>,
    pub phases: Vec<Phase>,
}

impl Record {
    /// States received in `[from, to)` (probe time).
    pub fn states_between(&self, from: u64, to: u64) -> impl Iterator<Item = &StateObs> {
        self.states.iter().filter(move |s| s.recv_ns >= from && s.recv_ns < to)
    }

    /// The newest `PlantTiming` received before `t`.
    pub fn timing_before(&self, t: u64) -> Option<&PlantTiming> {
        self.timing.iter().rev().find(|(r, _)| *r < t).map(|(_, p)| p)
    }
}

//! The per-tick rows: trace.csv (control signals) and timing.csv (wall-clock timing).

use crate::csv::{Cell, Group, Row, Space, Width};
use serde::{Deserialize, Serialize};

/// Bits of the `flags` column of trace.csv: what the controller knew about this tick.
pub mod trace_flags {
    /// The controller was in its safe state: the command is the safe action.
    pub const SAFE: u32 = 1 << 0;
    /// No fresh valid state this tick: the previous one was reused.
    pub const STALE: u32 = 1 << 1;
    /// The command was clipped by the effective torque or rate limit.
    pub const CLIPPED: u32 = 1 << 2;
    /// The plant reported its previous step saturated (`state_flags::TORQUE_SATURATED`).
    pub const SATURATED: u32 = 1 << 3;
    /// The newest state was rejected by validation this tick.
    pub const REJECTED: u32 = 1 << 4;
}

/// One controller tick of trace.csv. A joint-space law's rows have `q_des`, `qd_des` (q_d,
/// q_d') and empty task vectors; a task-space law's have x, x', x_d, x_d' (m entries) and
/// empty `q_des`, `qd_des`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Trajectory time, s (simulated in lockstep).
    pub t: f64,
    /// Tick number (= the seq of the command sent): consecutive, so a lost record shows.
    pub seq: u64,
    /// Seq of the joint state the tick used.
    pub state_seq: u64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub q_des: Vec<f64>,
    pub qd_des: Vec<f64>,
    pub x: Vec<f64>,
    pub xd: Vec<f64>,
    pub x_des: Vec<f64>,
    pub xd_des: Vec<f64>,
    /// Torque commanded, N m (or N).
    pub tau: Vec<f64>,
    /// The law's parameter estimates theta^ (adaptive laws).
    pub theta: Vec<f64>,
    /// [`trace_flags`] bits.
    pub flags: u32,
}

impl TraceRow {
    /// The tracking error the law acts on: x~ = x - x_d (task-space law) or q~ = q - q_d.
    pub fn error(&self) -> impl Iterator<Item = f64> + '_ {
        let (y, y_d) = if self.x_des.is_empty() {
            (&self.q, &self.q_des)
        } else {
            (&self.x, &self.x_des)
        };
        y.iter().zip(y_d).map(|(a, b)| a - b)
    }
}

impl Row for TraceRow {
    const GROUPS: &'static [Group<Self>] = &[
        Group {
            name: "t",
            width: Width::One,
            space: Space::Both,
            cell: Cell::F64(|r| r.t, |r, v| r.t = v),
        },
        Group {
            name: "seq",
            width: Width::One,
            space: Space::Both,
            cell: Cell::U64(|r| r.seq, |r, v| r.seq = v),
        },
        Group {
            name: "state_seq",
            width: Width::One,
            space: Space::Both,
            cell: Cell::U64(|r| r.state_seq, |r, v| r.state_seq = v),
        },
        Group {
            name: "q",
            width: Width::Dof,
            space: Space::Both,
            cell: Cell::Vec(|r| &r.q, |r| &mut r.q),
        },
        Group {
            name: "qd",
            width: Width::Dof,
            space: Space::Both,
            cell: Cell::Vec(|r| &r.qd, |r| &mut r.qd),
        },
        Group {
            name: "q_des",
            width: Width::Dof,
            space: Space::Joint,
            cell: Cell::Vec(|r| &r.q_des, |r| &mut r.q_des),
        },
        Group {
            name: "qd_des",
            width: Width::Dof,
            space: Space::Joint,
            cell: Cell::Vec(|r| &r.qd_des, |r| &mut r.qd_des),
        },
        Group {
            name: "x",
            width: Width::Task,
            space: Space::Task,
            cell: Cell::Vec(|r| &r.x, |r| &mut r.x),
        },
        Group {
            name: "xd",
            width: Width::Task,
            space: Space::Task,
            cell: Cell::Vec(|r| &r.xd, |r| &mut r.xd),
        },
        Group {
            name: "x_des",
            width: Width::Task,
            space: Space::Task,
            cell: Cell::Vec(|r| &r.x_des, |r| &mut r.x_des),
        },
        Group {
            name: "xd_des",
            width: Width::Task,
            space: Space::Task,
            cell: Cell::Vec(|r| &r.xd_des, |r| &mut r.xd_des),
        },
        Group {
            name: "tau",
            width: Width::Dof,
            space: Space::Both,
            cell: Cell::Vec(|r| &r.tau, |r| &mut r.tau),
        },
        Group {
            name: "theta_",
            width: Width::Theta,
            space: Space::Both,
            cell: Cell::Vec(|r| &r.theta, |r| &mut r.theta),
        },
        Group {
            name: "flags",
            width: Width::One,
            space: Space::Both,
            cell: Cell::U32(|r| r.flags, |r, v| r.flags = v),
        },
    ];
}

/// One controller tick of timing.csv, in microseconds (written to the nanosecond).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingRow {
    pub t: f64,
    pub state_seq: u64,
    /// Wake-up after the tick's deadline.
    pub lateness_us: f64,
    /// The law and the publish of the command.
    pub compute_us: f64,
    /// Age of the state used, from its stamp.
    pub state_age_us: f64,
}

impl Row for TimingRow {
    const GROUPS: &'static [Group<Self>] = &[
        Group {
            name: "t",
            width: Width::One,
            space: Space::Both,
            cell: Cell::F64(|r| r.t, |r, v| r.t = v),
        },
        Group {
            name: "state_seq",
            width: Width::One,
            space: Space::Both,
            cell: Cell::U64(|r| r.state_seq, |r, v| r.state_seq = v),
        },
        Group {
            name: "lateness_us",
            width: Width::One,
            space: Space::Both,
            cell: Cell::Fixed3(|r| r.lateness_us, |r, v| r.lateness_us = v),
        },
        Group {
            name: "compute_us",
            width: Width::One,
            space: Space::Both,
            cell: Cell::Fixed3(|r| r.compute_us, |r, v| r.compute_us = v),
        },
        Group {
            name: "state_age_us",
            width: Width::One,
            space: Space::Both,
            cell: Cell::Fixed3(|r| r.state_age_us, |r, v| r.state_age_us = v),
        },
    ];
}

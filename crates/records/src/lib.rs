//! The typed record schema of a run, shared by everything that writes or reads one: the
//! controller (trace.csv, timing.csv, summary.json), the launcher (a recovered summary), and
//! every reader (report, compare, bench, soak, replay, tests).
//!
//! - [`TraceRow`], [`TimingRow`]: one controller tick. One column table per row type
//!   ([`csv::Row::GROUPS`]) drives the CSV header, the writer and the reader: a new recorded
//!   signal is one field and one table entry.
//! - [`Summary`] (written by the controller) and [`Recovered`] (written by `armctl run` from
//!   the trace of a controller that died), and what they hold; [`RunSummary`] is either.
//! - [`RunDir`]: a run directory, read through these types.

mod control;
pub mod csv;
mod instance;
mod json;
mod rows;
mod rt;
mod run_dir;
mod safety;
mod summary;

pub use control::{ControlCommand, ControlOutcome, Origin};
pub use csv::{Layout, Row};
pub use instance::InstanceInfo;
pub use rows::{trace_flags, TimingRow, TraceRow};
pub use rt::{RtReport, StallReport};
pub use run_dir::{read_json, RunDir, RunSummary};
pub use safety::{Event, SafetyReport};
pub use summary::{Estimates, MicrosSummary, Recovered, RecoveredTiming, Space, Summary, TickPhases, Timing, Tracking};

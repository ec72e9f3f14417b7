//! A run directory (summary.json, trace.csv, timing.csv) read through the schema.

use crate::csv::Reader;
use crate::rows::{TimingRow, TraceRow};
use crate::safety::SafetyReport;
use crate::summary::{Estimates, MicrosSummary, Recovered, Summary, Tracking};
use anyhow::{anyhow, Context, Result};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use std::io::Read;
use std::path::{Path, PathBuf};

/// A summary.json is a few kB: a path to something endless is an error, not a hang.
const MAX_JSON_BYTES: u64 = 64 << 20;

/// Read a JSON file as `T`; a file that does not fit is an error `file:line:col: reason`.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut text = String::new();
    f.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("cannot read {} (as UTF-8 text)", path.display()))?;
    if text.len() as u64 > MAX_JSON_BYTES {
        anyhow::bail!("{}: larger than {MAX_JSON_BYTES} bytes", path.display());
    }
    from_json(path, &text)
}

/// Parse `text` (the contents of `path`) as `T`, errors as `file:line:col: reason`.
pub fn from_json<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| {
        // serde_json says "reason at line L column C": put the place first, as every error here.
        let why = e.to_string();
        let why = why.split(" at line ").next().unwrap_or(&why).to_string();
        let what = match e.classify() {
            serde_json::error::Category::Syntax | serde_json::error::Category::Eof => "not valid JSON: ",
            _ => "",
        };
        anyhow!("{}:{}:{}: {what}{why}", path.display(), e.line(), e.column())
    })
}

/// A run's summary.json: the controller's own, or the one `armctl run` recovered from the
/// trace of a controller that died.
#[derive(Debug, Clone, PartialEq)]
pub enum RunSummary {
    Full(Box<Summary>),
    Recovered(Box<Recovered>),
}

/// Only to tell the two kinds apart: a recovered summary says so in `recovered`.
#[derive(Deserialize)]
struct Kind {
    recovered: Option<serde::de::IgnoredAny>,
}

macro_rules! common {
    ($($(#[$doc:meta])* $name:ident: $t:ty),* $(,)?) => {
        impl RunSummary {
            $($(#[$doc])* pub fn $name(&self) -> &$t {
                match self {
                    RunSummary::Full(s) => &s.$name,
                    RunSummary::Recovered(s) => &s.$name,
                }
            })*
        }
    };
}

// The fields both kinds have, under the same names.
common! {
    scenario: String,
    scenario_file: String,
    controller: String,
    plant: String,
    mode: String,
    instance: String,
    duration_s: f64,
    wall_time_s: f64,
    speed_vs_realtime: f64,
    rate_hz: f64,
    ticks: u64,
    missed_ticks: u64,
    stale_ticks: u64,
    rejected_states: u64,
    trace_records_dropped: u64,
    tracking: Tracking,
    estimates: Estimates,
    clock: String,
    wait: String,
    safety: SafetyReport,
    ended_by: String,
    fault: Option<String>,
}

impl RunSummary {
    pub fn read(path: &Path) -> Result<Self> {
        let text = {
            let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
            let mut t = String::new();
            f.take(MAX_JSON_BYTES)
                .read_to_string(&mut t)
                .with_context(|| format!("cannot read {} (as UTF-8 text)", path.display()))?;
            t
        };
        let kind: Kind = from_json(path, &text)?;
        Ok(match kind.recovered {
            Some(_) => RunSummary::Recovered(Box::new(from_json(path, &text)?)),
            None => RunSummary::Full(Box::new(from_json(path, &text)?)),
        })
    }

    /// Wake-up lateness, compute and state age, which both kinds have.
    pub fn lateness_us(&self) -> &MicrosSummary {
        match self {
            RunSummary::Full(s) => &s.timing.lateness_us,
            RunSummary::Recovered(s) => &s.timing.lateness_us,
        }
    }
    pub fn compute_us(&self) -> &MicrosSummary {
        match self {
            RunSummary::Full(s) => &s.timing.compute_us,
            RunSummary::Recovered(s) => &s.timing.compute_us,
        }
    }
    pub fn state_age_us(&self) -> &MicrosSummary {
        match self {
            RunSummary::Full(s) => &s.timing.state_age_us,
            RunSummary::Recovered(s) => &s.timing.state_age_us,
        }
    }

    /// Who wrote a recovered summary and from what (none: the controller's own).
    pub fn recovered(&self) -> Option<&str> {
        match self {
            RunSummary::Full(_) => None,
            RunSummary::Recovered(s) => Some(&s.recovered),
        }
    }

    /// The controller's own summary, if this is one.
    pub fn full(&self) -> Option<&Summary> {
        match self {
            RunSummary::Full(s) => Some(s),
            RunSummary::Recovered(_) => None,
        }
    }
}

/// A run directory as a run leaves it: summary.json, trace.csv and timing.csv.
#[derive(Debug, Clone)]
pub struct RunDir {
    pub dir: PathBuf,
    pub summary: RunSummary,
}

impl RunDir {
    /// Open `dir` and read its summary.json.
    pub fn open(dir: &Path) -> Result<Self> {
        Ok(Self {
            dir: dir.to_path_buf(),
            summary: RunSummary::read(&dir.join("summary.json"))?,
        })
    }

    /// trace.csv, a row at a time (its layout from the header).
    pub fn trace(&self) -> Result<Reader<TraceRow>> {
        Reader::open(&self.dir.join("trace.csv"))
    }

    /// timing.csv, a row at a time.
    pub fn timing(&self) -> Result<Reader<TimingRow>> {
        Reader::open(&self.dir.join("timing.csv"))
    }

    /// Every row of trace.csv.
    pub fn trace_rows(&self) -> Result<(crate::Layout, Vec<TraceRow>)> {
        Reader::read_all(&self.dir.join("trace.csv"))
    }

    /// Every row of timing.csv.
    pub fn timing_rows(&self) -> Result<Vec<TimingRow>> {
        Ok(Reader::read_all(&self.dir.join("timing.csv"))?.1)
    }
}

//! controller-node: the fixed-rate control loop. Each tick it takes the newest `JointState`,
//! evaluates the scenario's control law against the desired trajectory and publishes the
//! `TorqueCommand`; at a lower rate it publishes `ControllerStatus` and `LoopTiming`.
//!
//! The tick does not allocate, lock, log or format: statistics go into fixed histograms and
//! the trace into a wait-free ring drained by a writer thread.

mod announce;
mod control;
mod guard;
mod outbox;
mod ports;
mod recorder;
pub mod run;
mod service;
mod summary;
mod timing;

pub use recorder::{trace_flags, trim_partial_row, HANDOFF_EVERY};
pub use summary::{recover as recover_summary, write_atomic, Recovered, RunFacts};

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use transport::process::{init_logging_in, EXIT_CONFIG};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "controller-node",
    about = "Real-time arm controller speaking the armctl wire contract"
)]
pub struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Instance name: services live under armctl/<instance>/.
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Lockstep: compute on each state as it arrives, with simulated time from its stamp.
    #[arg(long)]
    pub lockstep: bool,
    /// Run length in seconds (overrides run.duration_s; lockstep: simulated, real time: wall).
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Real time only: run until SIGINT/SIGTERM, whatever run.duration_s says (a daemon).
    #[arg(long, conflicts_with_all = ["duration", "lockstep"])]
    pub forever: bool,
    /// Directory for trace.csv and summary.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write summary.json here too, without a trace (a daemon's trace would grow forever).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Real time: what paces the loop, `timer` (own absolute deadlines) or `plant` (each new
    /// state) [default: the scenario's realtime.clock].
    #[arg(long)]
    pub clock: Option<run::ClockMode>,
    /// How to wait: real time, for the next deadline (block = clock_nanosleep, spin, hybrid =
    /// sleep then spin the last 100 us); lockstep or plant clock, for the peer. Spinning burns a
    /// core: opt-in only.
    #[arg(long, default_value = "block")]
    pub wait: transport::ipc::WaitStrategy,
    /// Give up if no joint state arrives for this long, s.
    #[arg(long, default_value_t = 30.0, value_parser = transport::process::positive_seconds)]
    pub peer_timeout: f64,
    /// Time each phase of the tick (receive, validate, law, guard, publish, notify, after) into
    /// summary.json's timing.tick_phases_us: one clock read per phase, so off by default.
    #[arg(long)]
    pub profile: bool,
}

/// Create `dir` and take an exclusive lock on `dir/.lock` (released when the file closes, also
/// when the process dies).
fn lock_dir(dir: &std::path::Path) -> Result<std::fs::File, String> {
    use std::os::fd::AsRawFd;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create output directory {}: {e}", dir.display()))?;
    let path = dir.join(".lock");
    let f = std::fs::File::create(&path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    // SAFETY: flock on a file descriptor we own.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        return Err(format!("output directory {} is in use by another run", dir.display()));
    }
    Ok(f)
}

pub fn main() -> ExitCode {
    main_with(std::env::args_os())
}

/// Entry point with an explicit command line (the first item is the program name); `armctl`
/// runs the node this way in a process of its own.
pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    init_logging_in("controller-node", &args.instance);
    let mut scenario = match scenario::load(&args.config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("controller-node: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    if let Some(d) = args.duration {
        scenario.duration_s = d;
    }
    if args.forever {
        scenario.duration_s = f64::INFINITY;
    }
    // Held for the whole run: two runs writing one directory would interleave their traces.
    let _out_lock = match &args.out {
        Some(out) => match lock_dir(out) {
            Ok(l) => Some(l),
            Err(e) => {
                eprintln!("controller-node: {e}");
                return ExitCode::from(EXIT_CONFIG);
            }
        },
        None => None,
    };
    let stop = match transport::process::stop_flag_or_exit("controller-node") {
        Ok(s) => s,
        Err(code) => return code,
    };
    // A run that a fault ended (or left in the safe state) is summarised like any other, then
    // fails with its one-line reason.
    let result = run::run(&scenario, &args, &stop).and_then(|s| match s {
        None => Ok("stopped before the plant announced itself: nothing ran".to_string()),
        Some(s) => {
            if let Some(path) = &args.summary {
                let text = serde_json::to_string_pretty(&s)?;
                write_atomic(path, &(text + "\n"))
                    .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
            }
            match &s.fault {
                Some(why) => {
                    tracing::info!("{}", s.one_line());
                    Err(anyhow::anyhow!("{why}"))
                }
                None => Ok(s.one_line()),
            }
        }
    });
    transport::process::finish("controller-node", result)
}

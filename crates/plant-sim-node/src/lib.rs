//! plant-sim-node: stands in for the arm. Integrates the true rigid-body dynamics with RK4
//! under the newest torque command (zero-order hold) and publishes `JointState`. It speaks
//! only the wire contract, so a hardware bridge can replace it unchanged.
//!
//! Real-time mode: fixed rate on absolute deadlines; the simulation clock follows the wall
//! clock (a late wake-up integrates the skipped periods too). Until the first command arrives
//! the brakes hold the arm at q0; no valid command for `plant.command_timeout_ms` means the
//! watchdog action (`plant.watchdog`, zero torque by default), except after a command flagged
//! FINAL (the controller ended its run), when the brakes go on again. Torques saturate at
//! `plant.torque_limit`, which the plant announces as `PlantInfo::tau_max`.
//! Lockstep mode: publish state n, wait for the command answering n, integrate one period.
//!
//! It reads the plant's description only (`--plant FILE`, or the plant's part of a scenario with
//! `--config FILE`): the arm, the truth, the conditions, the rate; never the controller's gains.

pub mod core;
pub mod run;

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use transport::process::{init_logging_in, EXIT_CONFIG};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "plant-sim-node",
    about = "Simulated arm speaking the armctl wire contract"
)]
#[command(group = clap::ArgGroup::new("input").required(true).args(["config", "plant"]))]
pub struct Args {
    /// Scenario file (TOML): its plant's part is read (inline, or the description it names).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Plant description file (TOML: [arm], [plant], [conditions], [run] rate_hz).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Instance name: services live under armctl/<instance>/.
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Lockstep: wait for the command answering each state before integrating.
    #[arg(long)]
    pub lockstep: bool,
    /// Run length in seconds (lockstep: simulated; real time: wall). Without it: lockstep, the
    /// scenario's run.duration_s (with --config) or until the controller's FINAL command (with
    /// --plant); real time, until SIGINT/SIGTERM.
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// How to wait: real time, for the next deadline (block = clock_nanosleep, spin, hybrid =
    /// sleep then spin the last 100 us); lockstep or plant clock, for the peer. Spinning burns a
    /// core: opt-in only.
    #[arg(long, default_value = "block")]
    pub wait: transport::ipc::WaitStrategy,
    /// Lockstep only: give up if no controller answers for this long, s.
    #[arg(long, default_value_t = 30.0, value_parser = transport::process::positive_seconds)]
    pub peer_timeout: f64,
}

pub fn main() -> ExitCode {
    main_with(std::env::args_os())
}

/// Entry point with an explicit command line (the first item is the program name); `armctl`
/// runs the node this way in a process of its own.
pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    init_logging_in("plant-sim-node", &args.instance);
    let loaded = scenario::load_plant_given(args.plant.as_deref(), args.config.as_deref());
    let plant = match loaded {
        Ok(p) => p,
        Err(e) => {
            eprintln!("plant-sim-node: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let stop = match transport::process::stop_flag_or_exit("plant-sim-node") {
        Ok(s) => s,
        Err(code) => return code,
    };
    transport::process::finish("plant-sim-node", run::run(&plant, &args, &stop))
}

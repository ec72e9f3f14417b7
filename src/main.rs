//! armctl: the launcher. `armctl run <scenario.toml>` starts plant-sim-node, controller-node and
//! monitor as separate processes on a fresh instance, stops them cleanly at the end or on
//! Ctrl-C, and prints a summary of the run directory the controller wrote.

mod bench;
mod compare;
mod doctor;
mod dynamics;
mod gateway;
mod introspect;
mod launch;
mod record;
mod replay;
mod report;
mod soak;
mod stop;
mod sweep;
mod top;

/// The real-time loops' pools (a loop thread that registers never calls the system allocator for
/// small blocks), and allocation counts on a thread that asks (`armctl bench compute`).
#[global_allocator]
static GLOBAL: transport::rt_alloc::RtAlloc = transport::rt_alloc::RtAlloc;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    version,
    propagate_version = true,
    name = "armctl",
    about = "Real-time arm control over shared memory: launcher and tools"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run a scenario: plant, controller and monitor as separate processes.
    Run(launch::RunArgs),
    /// Run a set of scenarios in lockstep and write a comparison report (tables and figures).
    Compare(compare::CompareArgs),
    /// Run one scenario over a grid of key values and seeds (in process, lockstep) and write a
    /// table and figures of the results (docs/SWEEP.md).
    Sweep(sweep::SweepArgs),
    /// Benchmarks against same-run baselines: compute, ipc, loop, lockstep, engine.
    #[command(subcommand)]
    Bench(bench::BenchCmd),
    /// A long real-time run that checks every tick was recorded exactly once and reports memory
    /// growth; exits non-zero on a loss.
    Soak(soak::SoakArgs),
    /// List the control laws and the `[controller]` keys each one takes.
    Laws,
    /// Validate scenario files without running them.
    Check {
        /// Scenario files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Check a running plant or hardware bridge against the wire contract (docs/WIRE.md); exits
    /// non-zero if any check fails. Run it with no controller on the instance.
    Conformance(conformance::Args),
    /// The dynamics of a URDF robot at one state: M, C, g, RNEA and ABA (as Pinocchio would
    /// print them).
    Dynamics(dynamics::DynamicsArgs),
    /// Replay a recording's joint states to a fresh controller (lockstep) and compare its torques
    /// with the recorded ones; exits 1 when they differ.
    Replay(replay::ReplayArgs),
    /// Export a recording as CSV (one file per service) plus trace.csv and summary.json.
    Export(replay::ExportArgs),
    /// Every armctl instance on this machine: nodes, law, arm, rate, mode, safety.
    List(introspect::ListArgs),
    /// One snapshot of an instance: registry entry, nodes, status, timing, plant.
    Status(introspect::StatusArgs),
    /// Record every message of a running instance into an MCAP file (docs/RECORDING.md).
    Record(record::RecordArgs),
    /// Print the human summary of a finished run directory.
    Report {
        /// A run directory with summary.json.
        dir: PathBuf,
    },
    /// Live terminal view of an instance (or play back a recording): tracking error and torque
    /// charts, estimates vs truth, loop timing, safety and events.
    Top(top::TopArgs),
    /// Print a compact live line of an instance (the `monitor` node; `--zenoh` for one on
    /// another host): estimates, tracking error, loop timing. `armctl monitor --help` for its
    /// options.
    #[command(disable_help_flag = true)]
    Monitor {
        /// The monitor's own options, handed to it as they are.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Forward one instance's services to zenoh for remote list, status, top, monitor, record
    /// and (with --allow-remote-stop) stop (docs/ZENOH.md).
    Gateway(gateway::GatewayArgs),
    /// Put an instance's controller into its safe state (operator stop), locally or through a gateway.
    Stop(stop::ControlArgs),
    /// Lift an operator stop (local only).
    Resume(stop::ControlArgs),
    /// Check this machine for the config's real-time loop (PREEMPT_RT, limits, CPU isolation,
    /// governor, timer slack, shared memory, clock source, a measured loop): one OK/WARN/FAIL
    /// line per check with the fix; exit 1 on a FAIL (docs/DEPLOY.md).
    Doctor(doctor::DoctorArgs),
}

fn main() -> ExitCode {
    // `armctl <node> ARGS` runs that node: the launcher starts each node as a separate process
    // of this same executable, so the three always come from the same build.
    let mut argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(node) = argv.get(1).and_then(|a| a.to_str()).map(str::to_owned) {
        let run: Option<fn(Vec<std::ffi::OsString>) -> ExitCode> = match node.as_str() {
            launch::PLANT => Some(plant_sim_node::main_with),
            launch::CONTROLLER => Some(controller_node::main_with),
            launch::MONITOR => Some(monitor::main_with),
            launch::BRIDGE_SKELETON => Some(bridge_skeleton::main_with),
            launch::UDP_BRIDGE => Some(udp_bridge::bridge::main_with),
            launch::UDP_SIM_DEVICE => Some(udp_bridge::device::main_with),
            _ => None,
        };
        if let Some(run) = run {
            argv.remove(0);
            return run(argv);
        }
    }
    let cli = Cli::parse();
    // armctl's own work (the launcher, conformance's probe, iceoryx2 in this process) logs only
    // warnings and errors unless RUST_LOG says otherwise; the nodes log for themselves.
    transport::logging::init("armctl", "warn");
    if let Err(why) = bad_input(&cli.cmd) {
        return transport::process::bad_input("armctl", why);
    }
    match cli.cmd {
        Cmd::Run(args) => launch::run(args),
        Cmd::Record(args) => record::run(args),
        Cmd::Compare(args) => compare::run(args),
        Cmd::Sweep(args) => sweep::run(args),
        Cmd::Bench(cmd) => bench::run(cmd),
        Cmd::Soak(args) => soak::run(args),
        Cmd::Conformance(args) => conformance::run(args),
        Cmd::Dynamics(args) => dynamics::run(args),
        Cmd::Replay(args) => replay::replay(args),
        Cmd::Export(args) => replay::export(args),
        Cmd::Top(args) => top::run(args),
        // Served by the node dispatch above before clap; here for `armctl --help`.
        Cmd::Monitor { args } => monitor::main_with(std::iter::once("monitor".into()).chain(args)),
        Cmd::Gateway(args) => gateway::run(args),
        Cmd::Doctor(args) => doctor::run(args),
        Cmd::Stop(args) => stop::stop(args),
        Cmd::Resume(args) => stop::resume(args),
        Cmd::List(args) => introspect::list(args),
        Cmd::Status(args) => introspect::status(args),
        Cmd::Laws => {
            print!("{}", laws_table());
            ExitCode::SUCCESS
        }
        Cmd::Check { files } => {
            let mut ok = true;
            for f in &files {
                // A plant description (*.plant.toml) is checked as one.
                if scenario::files::is_plant_description(f) {
                    match scenario::load_plant(f) {
                        Ok(p) => println!(
                            "{}: ok (plant description: {}, {} DOF at {} Hz)",
                            f.display(),
                            p.arm.name(),
                            p.dof(),
                            p.rate_hz
                        ),
                        Err(e) => {
                            eprintln!("{e}");
                            ok = false;
                        }
                    }
                    continue;
                }
                match scenario::load(f) {
                    Ok(s) => println!(
                        "{}: ok ({} on {}, {} DOF)",
                        f.display(),
                        s.controller.law.name(),
                        s.arm.name(),
                        s.dof()
                    ),
                    Err(e) => {
                        eprintln!("{e}");
                        ok = false;
                    }
                }
            }
            ExitCode::from(if ok { 0 } else { transport::process::EXIT_CONFIG })
        }
        Cmd::Report { dir } => match report::load_and_render(&dir) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            // A directory without a readable, valid summary.json is bad input (the README's
            // exit codes), whichever way it is wrong.
            Err(e) => transport::process::bad_input("armctl", format!("{e:#}")),
        },
    }
}

/// Bad input to a subcommand that its own code would only find after starting processes (and
/// report as a runtime fault): an instance name, a scenario, a duration. Exit code 2, like a bad
/// flag.
fn bad_input(cmd: &Cmd) -> Result<(), String> {
    let valid = |p: &std::path::Path| scenario::load(p).map(|_| ()).map_err(|e| e.to_string());
    match cmd {
        Cmd::Run(a) => match &a.instance {
            Some(i) => msgs::names::validate_instance(i),
            None => Ok(()),
        },
        Cmd::Soak(a) => {
            if !(a.minutes.is_finite() && a.minutes > 0.0) {
                return Err(format!("--minutes must be a finite number > 0, got {}", a.minutes));
            }
            valid(&a.scenario)
        }
        Cmd::Bench(b) => match b {
            bench::BenchCmd::Compute { files, .. } | bench::BenchCmd::Plant { files, .. } => {
                scenario::files::expand(files)?.iter().try_for_each(|f| valid(f))
            }
            bench::BenchCmd::Ipc { scenario: s, .. }
            | bench::BenchCmd::Loop { scenario: s, .. }
            | bench::BenchCmd::Tick { scenario: s, .. }
            | bench::BenchCmd::Bridges { scenario: s, .. }
            | bench::BenchCmd::Lockstep { scenario: s, .. }
            | bench::BenchCmd::Gateway { scenario: s, .. } => valid(s),
            bench::BenchCmd::Engine { files, .. } => bench::engine::files(files)?.iter().try_for_each(|f| valid(f)),
        },
        Cmd::Report { dir } if !dir.join("summary.json").is_file() => {
            Err(format!("{}: not a run directory (no summary.json)", dir.display()))
        }
        _ => Ok(()),
    }
}

/// One line per law: its name and keys (required keys bare, optional ones with their default).
fn laws_table() -> String {
    use scenario::laws::{extra_keys, keys, model_use, Dim, ModelUse};
    let mut out = String::new();
    for law in arm_core::law::LawId::ALL {
        let (ks, bounds) = keys(law);
        let model = match model_use(law) {
            ModelUse::Physical => "theta: model (physical)",
            ModelUse::AnyEstimate => "theta: initial estimate / nominal",
            ModelUse::None => "no model",
        };
        let mut list: Vec<String> = ks
            .iter()
            .map(|k| {
                let dim = match k.dim {
                    Dim::Joint => "[joint]",
                    Dim::Param => "[param]",
                    Dim::Scalar => "",
                    Dim::Task => "[task]",
                };
                match k.default {
                    None => format!("{}{dim}", k.name),
                    Some(d) => format!("{}{dim}={d}", k.name),
                }
            })
            .collect();
        list.extend(extra_keys(law).iter().map(|s| s.to_string()));
        let extra = if bounds { ", bounds" } else { "" };
        out.push_str(&format!("{:<32} {model}; {}{extra}\n", law.name(), list.join(", ")));
    }
    out
}

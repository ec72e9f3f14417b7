//! armctl: the launcher. `armctl run <scenario.toml>` starts plant-sim-node, controller-node and
//! monitor as separate processes on a fresh instance, stops them cleanly at the end or on
//! Ctrl-C, and prints a summary of the run directory the controller wrote.

mod launch;
mod report;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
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
    /// Validate scenario files without running them.
    Check {
        /// Scenario files (TOML).
        files: Vec<PathBuf>,
    },
    /// Print the human summary of a finished run directory.
    Report {
        /// A run directory with summary.json.
        dir: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Run(args) => launch::run(args),
        Cmd::Check { files } => {
            let mut ok = true;
            for f in &files {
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
            ExitCode::from(if ok { 0 } else { transport_exit_config() })
        }
        Cmd::Report { dir } => match report::load_and_render(&dir) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("armctl: {e:#}");
                ExitCode::from(1)
            }
        },
    }
}

fn transport_exit_config() -> u8 {
    2
}

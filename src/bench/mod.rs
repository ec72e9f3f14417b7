//! `armctl bench`: measurements of the loop against baselines taken in the same run, because
//! absolute times on a shared machine mean little. Each prints a table and writes JSON.
//!
//! - `compute`: time per tick of every law on every arm (in process).
//! - `plant`: per arm, the plant step, the arm's own rigid-body algorithms and the law's tick
//!   in one run, with the unpadded and URDF-twin models of the hand-written arms (in process).
//! - `ipc`: a raw iceoryx2 ping-pong with the same messages, then the project's
//!   state -> controller -> torque -> plant round trip (lockstep hand-over), per wait strategy.
//! - `loop`: a bare reference loop (same clock, settings and wait, no work) alternated with the
//!   full controller loop against the plant; lateness and period of both and their ratio.
//! - `tick`: the real-time tick's wake-up -> torque sent, phase by phase, against a bare
//!   receive + publish loop with the same settings (alternated rounds).
//! - `lockstep`: simulated seconds per wall second, per wait strategy.
//! - `engine`: the in-process lockstep engine's simulated seconds per wall second, against the
//!   cross-process lockstep of the same scenarios (per wait strategy) in the same run.
//! - `bridges`: the controller against each plant chain (plant-sim-node, bridge-skeleton, the
//!   Python bridge, the UDP chain), alternated: what each bridge adds to the loop.
//! - `gateway`: the loop without and with `armctl gateway` (alternated), a status's latency
//!   through the gateway vs raw zenoh, and the JointState rate at which the gateway drops.

pub mod alloc_count;
mod bridges;
pub mod compute;
pub mod engine;
mod gateway;
pub mod ipc_raw;
pub mod plant;
mod runs;
pub mod task;
mod tick;

use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::ExitCode;
use transport::clock::WaitStrategy;

#[derive(Debug, clap::Subcommand)]
pub enum BenchCmd {
    /// Time per tick of every control law on every arm.
    Compute {
        /// Scenario files or directories [default: config/ and config/experiments/*].
        files: Vec<PathBuf>,
        #[arg(long, default_value_t = 100_000)]
        ticks: u64,
        #[arg(long, default_value = "out/bench/compute.json")]
        out: PathBuf,
    },
    /// Per arm in one run: the plant step, the rbd algorithms and the law's tick.
    Plant {
        /// Scenario files or directories [default: the Panda's and the Lewis arm's Slotine-Li].
        files: Vec<PathBuf>,
        #[arg(long, default_value = "out/bench/plant.json")]
        out: PathBuf,
    },
    /// Raw iceoryx2 round trip vs the project's round trip, per wait strategy.
    Ipc {
        #[arg(long, default_value_t = 20_000)]
        round_trips: u64,
        #[arg(long, default_value = "block,hybrid,spin")]
        strategies: String,
        #[arg(long, default_value = "config/lewis_slotine_li.toml")]
        scenario: PathBuf,
        #[arg(long, default_value = "out/bench/ipc.json")]
        out: PathBuf,
    },
    /// Bare reference loop vs the full controller loop, alternated.
    Loop {
        #[arg(long, default_value = "config/lewis_slotine_li.toml")]
        scenario: PathBuf,
        /// Seconds per segment.
        #[arg(long, default_value_t = 5.0, value_parser = transport::process::positive_seconds)]
        seconds: f64,
        #[arg(long, default_value_t = 3)]
        rounds: u32,
        /// Wait strategy of both loops (block, spin, hybrid).
        #[arg(long, default_value = "block")]
        wait: WaitStrategy,
        /// Compare the full loop without and with `armctl record` attached (alternated rounds)
        /// instead of the bare loop with the full one.
        #[arg(long)]
        recorder: bool,
        #[arg(long, default_value = "out/bench/loop.json")]
        out: PathBuf,
    },
    /// The controller against each plant chain, alternated: sensor-to-actuation and state age.
    Bridges {
        /// A link1 scenario runs every chain; other arms run plant-sim-node and the UDP chain.
        #[arg(long, default_value = "config/pendulum_slotine_li.toml")]
        scenario: PathBuf,
        /// Seconds per chain and round.
        #[arg(long, default_value_t = 10.0, value_parser = transport::process::positive_seconds)]
        seconds: f64,
        #[arg(long, default_value_t = 2)]
        rounds: u32,
        /// Chains: sim, skeleton, python, udp.
        #[arg(long, default_value = "sim,skeleton,python,udp")]
        chains: String,
        /// A python with iceoryx2==0.10.0 for the Python bridge [default: the test venv,
        /// target/tmp/python-bridge-venv/bin/python, if it exists].
        #[arg(long)]
        python: Option<PathBuf>,
        #[arg(long, default_value = "out/bench/bridges.json")]
        out: PathBuf,
    },
    /// `armctl gateway`: loop disturbance (alternated), status latency vs raw zenoh, the
    /// JointState rate at which drops begin.
    Gateway {
        #[arg(default_value = "config/lewis_slotine_li.toml")]
        scenario: PathBuf,
        /// Seconds per loop segment and of the latency run.
        #[arg(long, default_value_t = 5.0, value_parser = transport::process::positive_seconds)]
        seconds: f64,
        #[arg(long, default_value_t = 3)]
        rounds: u32,
        /// Parts to run: loop, latency, throughput.
        #[arg(long, default_value = "loop,latency,throughput")]
        parts: String,
        /// Throughput steps, msg/s (it stops after two steps in a row with drops).
        #[arg(long, default_value = gateway::RATES)]
        rates: String,
        /// Seconds per throughput step.
        #[arg(long, default_value_t = 2.0, value_parser = transport::process::positive_seconds)]
        step_seconds: f64,
        #[arg(long, default_value = "out/bench/gateway.json")]
        out: PathBuf,
    },
    /// The real-time tick (wake-up -> torque sent) phase by phase, against a bare receive +
    /// publish loop with the same clock, real-time settings and wait, alternated rounds.
    Tick {
        /// config/bench/tick_fifo.toml: SCHED_FIFO, one pinned CPU, locked memory (needs root).
        #[arg(default_value = "config/lewis_slotine_li.toml")]
        scenario: PathBuf,
        /// Seconds per loop and round.
        #[arg(long, default_value_t = 4.0, value_parser = transport::process::positive_seconds)]
        seconds: f64,
        #[arg(long, default_value_t = 3)]
        rounds: u32,
        /// Wait strategy of both loops (block, spin, hybrid).
        #[arg(long, default_value = "block")]
        wait: WaitStrategy,
        #[arg(long, default_value = "out/bench/tick.json")]
        out: PathBuf,
    },
    /// Simulated seconds per wall second in lockstep, per wait strategy.
    Lockstep {
        #[arg(long, default_value = "config/lewis_slotine_li.toml")]
        scenario: PathBuf,
        #[arg(long, default_value_t = 3)]
        runs: u32,
        #[arg(long, default_value = "block,hybrid,spin")]
        strategies: String,
        #[arg(long, default_value = "out/bench/lockstep.json")]
        out: PathBuf,
    },
    /// The in-process lockstep engine vs the cross-process lockstep, same scenarios, same run.
    Engine {
        /// Scenario files or directories [default: the 2-DOF arms, five-bar, 3-RRR, Panda].
        files: Vec<PathBuf>,
        #[arg(long, default_value_t = 3)]
        runs: u32,
        /// Wait strategies of the cross-process baseline.
        #[arg(long, default_value = "block,spin")]
        strategies: String,
        /// Override every scenario's duration, s.
        #[arg(long, value_parser = transport::process::positive_seconds)]
        duration: Option<f64>,
        #[arg(long, default_value = "out/bench/engine.json")]
        out: PathBuf,
    },
}

fn strategies(list: &str) -> Result<Vec<WaitStrategy>, String> {
    list.split(',').map(|s| s.trim().parse::<WaitStrategy>()).collect()
}

fn write_json(path: &PathBuf, v: &Value) -> Result<(), String> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    std::fs::write(path, serde_json::to_string_pretty(v).map_err(|e| e.to_string())? + "\n")
        .map_err(|e| format!("{}: {e}", path.display()))
}

pub fn run(cmd: BenchCmd) -> ExitCode {
    let r = match cmd {
        BenchCmd::Compute { files, ticks, out } => {
            let files = if files.is_empty() {
                scenario::files::shipped(std::path::Path::new("config"))
            } else {
                scenario::files::expand(&files)
            };
            files.and_then(|f| compute::run(&f, ticks)).and_then(|rows| {
                print!("{}", compute::table(&rows));
                let task_rows = task::run(std::path::Path::new("robots"))?;
                print!("{}", task::table(&task_rows));
                let mut json = compute::to_json(&rows);
                json["task_models"] = task::to_json(&task_rows);
                write_json(&out, &json).map(|_| out)
            })
        }
        BenchCmd::Plant { files, out } => {
            let files = if files.is_empty() {
                Ok(plant_default_files())
            } else {
                scenario::files::expand(&files)
            };
            files.and_then(|f| plant::run(&f)).and_then(|rows| {
                print!("{}", plant::table(&rows));
                write_json(&out, &plant::to_json(&rows)).map(|_| out)
            })
        }
        BenchCmd::Ipc {
            round_trips,
            strategies: list,
            scenario,
            out,
        } => strategies(&list)
            .and_then(|st| runs::ipc(&st, round_trips, &scenario))
            .and_then(|(text, v)| {
                print!("{text}");
                write_json(&out, &v).map(|_| out)
            }),
        BenchCmd::Loop {
            scenario,
            seconds,
            rounds,
            wait,
            recorder,
            out,
        } => if recorder {
            runs::bench_loop_recorder(&scenario, seconds, rounds, wait)
        } else {
            runs::bench_loop(&scenario, seconds, rounds, wait)
        }
        .and_then(|(text, v)| {
            print!("{text}");
            write_json(&out, &v).map(|_| out)
        }),
        BenchCmd::Bridges {
            scenario,
            seconds,
            rounds,
            chains,
            python,
            out,
        } => bridge_chains(&scenario, &chains, python).and_then(|(chains, python)| {
            bridges::run(&scenario, &chains, seconds, rounds, python.as_deref()).and_then(|(text, v)| {
                print!("{text}");
                write_json(&out, &v).map(|_| out)
            })
        }),
        BenchCmd::Gateway {
            scenario,
            seconds,
            rounds,
            parts,
            rates,
            step_seconds,
            out,
        } => rates
            .split(',')
            .map(|r| r.trim().parse::<u64>().map_err(|e| format!("--rates: {r:?}: {e}")))
            .collect::<Result<Vec<_>, _>>()
            .and_then(|rates| {
                gateway::run(&gateway::Options {
                    scenario,
                    seconds,
                    rounds,
                    parts: parts.split(',').map(|p| p.trim().to_string()).collect(),
                    rates,
                    step_seconds,
                })
            })
            .and_then(|(text, v)| {
                print!("{text}");
                write_json(&out, &v).map(|_| out)
            }),
        BenchCmd::Tick {
            scenario,
            seconds,
            rounds,
            wait,
            out,
        } => tick::run(&scenario, seconds, rounds, wait).and_then(|(text, v)| {
            print!("{text}");
            write_json(&out, &v).map(|_| out)
        }),
        BenchCmd::Lockstep {
            scenario,
            runs: n,
            strategies: list,
            out,
        } => strategies(&list)
            .and_then(|st| runs::lockstep(&st, n, &scenario))
            .and_then(|(text, v)| {
                print!("{text}");
                write_json(&out, &v).map(|_| out)
            }),
        BenchCmd::Engine {
            files,
            runs: n,
            strategies: list,
            duration,
            out,
        } => engine::files(&files)
            .and_then(|f| strategies(&list).map(|st| (f, st)))
            .and_then(|(f, st)| engine::run(&f, n, &st, duration))
            .and_then(|(text, v)| {
                print!("{text}");
                write_json(&out, &v).map(|_| out)
            }),
    };
    match r {
        Ok(out) => {
            println!("written: {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("armctl bench: {e}");
            ExitCode::from(1)
        }
    }
}

/// `armctl bench plant`'s default: the 7-DOF Panda and the 2-DOF Lewis arm, Slotine-Li.
pub fn plant_default_files() -> Vec<PathBuf> {
    [
        "config/experiments/panda/panda_slotine_li.toml",
        "config/lewis_slotine_li.toml",
    ]
    .map(PathBuf::from)
    .to_vec()
}

/// Percentiles of a summary.json timing entry, in us (nulls for an entry the run lacks).
fn us(v: Option<&records::MicrosSummary>) -> Value {
    match v {
        Some(v) => json!({ "p50": v.p50, "p99": v.p99, "p999": v.p999, "max": v.max, "count": v.count }),
        None => json!({ "p50": null, "p99": null, "p999": null, "max": null, "count": null }),
    }
}

/// The chains to run: those that can drive the scenario's arm (the skeleton and the Python
/// bridge simulate link1 only), the Python one only with a python that has iceoryx2.
fn bridge_chains(
    scenario: &std::path::Path,
    list: &str,
    python: Option<PathBuf>,
) -> Result<(Vec<bridges::Chain>, Option<PathBuf>), String> {
    use bridges::Chain;
    let s = scenario::load(scenario).map_err(|e| e.to_string())?;
    let link1 = s.arm.name() == "link1" && s.rate_hz == 1000.0;
    let python = python.or_else(|| {
        let venv = PathBuf::from("target/tmp/python-bridge-venv/bin/python");
        venv.exists().then_some(venv)
    });
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim) {
        let c = match name {
            "sim" => Chain::Sim,
            "skeleton" => Chain::Skeleton,
            "python" => Chain::Python,
            "udp" => Chain::Udp,
            other => {
                return Err(format!(
                    "--chains: unknown chain {other:?}; expected sim, skeleton, python or udp"
                ))
            }
        };
        if matches!(c, Chain::Skeleton | Chain::Python) && !link1 {
            eprintln!(
                "armctl bench bridges: skipping {}: it simulates link1 at 1 kHz, the scenario is {} at {} Hz",
                c.name(),
                s.arm.name(),
                s.rate_hz
            );
            continue;
        }
        if c == Chain::Python && python.is_none() {
            eprintln!("armctl bench bridges: skipping the python bridge: give --python (a python with iceoryx2==0.10.0, see bridges/python/README.md)");
            continue;
        }
        out.push(c);
    }
    Ok((out, python))
}

//! `armctl sweep`: run one scenario over a grid of values of any of its keys (gains,
//! `theta_scale`, payload, noise, torque limit...) and over seeds (Monte Carlo over measurement
//! noise and noise disturbances), in the in-process lockstep engine on J threads, and write a
//! table and figures of the tail error, peak torque and estimate error against each varied key
//! (docs/SWEEP.md).

mod exec;
mod grid;
mod keys;
mod metrics;
mod plot;
mod progress;
mod report;
mod values;

use std::path::PathBuf;
use std::process::ExitCode;
use transport::process::{EXIT_CONFIG, EXIT_RUNTIME};

#[derive(Debug, clap::Args)]
#[command(after_long_help = VALUES_HELP)]
pub struct SweepArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// KEY=VALUES: a dotted scenario key (`controller.kd`, `plant.theta.m2`,
    /// `conditions.noise_q_std`; quote a segment with a dot: `plant.theta."panda_link7.m"`) and
    /// its values: `a,b,c`, `start:stop:count` (linear, ends included) or
    /// `start:stop:count:log` (geometric). Several --vary make the full grid; none (with
    /// --seeds): the scenario as it is, over the seeds.
    #[arg(long = "vary", value_name = "KEY=VALUES", required_unless_present = "seeds")]
    pub vary: Vec<String>,
    /// Run every grid point with N seeds (Monte Carlo): --seed-key set to --seed-base ..
    /// --seed-base + N - 1.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub seeds: Option<u32>,
    /// The key the seeds go to (`conditions.seed` draws the measurement noise and the noise
    /// disturbance).
    #[arg(long, default_value = "conditions.seed", requires = "seeds")]
    pub seed_key: String,
    /// The first seed.
    #[arg(long, default_value_t = 1, requires = "seeds")]
    pub seed_base: i64,
    /// Override the scenario's duration, s (simulated).
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Output directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Runs at once [default: the number of CPUs].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Keep each run's trace.csv (default: summary only, much faster).
    #[arg(long)]
    pub trace: bool,
    /// Write every figure as PNG too (`<figure>.png` beside the SVG).
    #[arg(long)]
    pub png: bool,
}

const VALUES_HELP: &str = "\
VALUES:
  a,b,c                   a list of TOML values: numbers, arrays ([10,10],[20,20]), strings
                          (a bare word is a string: controller.law=pd_gravity,slotine_li)
  start:stop:count        count values from start to stop, both included, equally spaced
  start:stop:count:log    count values from start to stop, constant ratio (plotted on a log axis)

Every value is set in the scenario's TOML and the result validated by the scenario loader (an
unknown key or a bad value is an error, exit 2, before anything runs). Outputs in --out:
runs/<point>/seed-<k>/{scenario.toml,summary.json}, sweep.csv, sweep.json, sweep.md, vs-<key>.svg.
Exit 0: every run ran with no fault; 1: a run faulted or could not run; 2: bad input.

Example:
  armctl sweep config/lewis_slotine_li.toml --vary controller.kd=5:40:4:log \\
      --vary conditions.noise_q_std=0,1e-4 --seeds 4 --duration 5";

/// The sweep's command line, for the report.
fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if a.contains([' ', '"', '\'', '[', ']', ',']) {
                format!("'{a}'")
            } else {
                a
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Everything checked before any run: the arguments and every run's scenario.
fn prepare(a: &SweepArgs) -> Result<(Vec<values::Vary>, Option<grid::Seeds>, grid::Grid), String> {
    let varies = a
        .vary
        .iter()
        .map(|v| values::parse_vary(v))
        .collect::<Result<Vec<_>, _>>()?;
    let seeds = match a.seeds {
        None => None,
        Some(n) => {
            let key = values::key_path(&a.seed_key).map_err(|e| format!("--seed-key {:?}: {e}", a.seed_key))?;
            let values = (0..n as i64)
                .map(|k| a.seed_base.checked_add(k).ok_or("--seed-base + --seeds overflows"))
                .collect::<Result<Vec<_>, _>>()?;
            Some(grid::Seeds {
                key,
                key_text: a.seed_key.clone(),
                values,
            })
        }
    };
    let text = std::fs::read_to_string(&a.scenario)
        .map_err(|e| format!("{}: cannot read scenario file: {e}", a.scenario.display()))?;
    let grid = grid::build(&a.scenario, &text, &varies, seeds.as_ref(), a.duration, &a.out)?;
    Ok((varies, seeds, grid))
}

pub fn run(a: SweepArgs) -> ExitCode {
    let (varies, seeds, grid) = match prepare(&a) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("armctl sweep: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let jobs = a
        .jobs
        .map(|j| j as usize)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let name = grid.jobs.first().map_or(String::new(), |j| j.scenario.name.clone());
    if let Err(e) = std::fs::create_dir_all(a.out.join("runs")) {
        eprintln!("armctl sweep: cannot create {}: {e}", a.out.join("runs").display());
        return ExitCode::from(EXIT_RUNTIME);
    }
    println!(
        "armctl sweep: {name}: {} grid points x {} seeds = {} runs, {} at a time, into {}",
        grid.points.len(),
        seeds.as_ref().map_or(1, |s| s.values.len()),
        grid.jobs.len(),
        jobs.min(grid.jobs.len()),
        a.out.display()
    );
    // Ctrl-C ends the sweep early with a report of what ran (the engine's runs take no signal).
    let stop = match transport::process::stop_flag_or_exit("armctl sweep") {
        Ok(s) => s,
        Err(code) => return code,
    };
    let start = std::time::Instant::now();
    let label = |j: &grid::Job| format!("{} seed {}", grid.points[j.point].id, j.seed);
    let outcomes = exec::run_all(&grid.jobs, jobs, a.trace, &stop, label);
    let wall_s = start.elapsed().as_secs_f64();
    let failed = outcomes.iter().filter(|o| o.faulted()).count();
    let input = report::Input {
        file: &a.scenario,
        name: &name,
        command: command_line(),
        varies: &varies,
        seeds: seeds.as_ref(),
        grid: &grid,
        outcomes: &outcomes,
        wall_s,
        jobs: jobs.min(grid.jobs.len()),
    };
    let md = match report::write(&input, &a.out, a.png) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("armctl sweep: cannot write the report: {e}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    println!(
        "armctl sweep: {} runs in {wall_s:.1} s, {} ok, {failed} failed; report: {}",
        outcomes.len(),
        outcomes.len() - failed,
        md.display()
    );
    ExitCode::from(if failed == 0 { 0 } else { EXIT_RUNTIME })
}

//! `armctl compare`: run a set of scenarios in lockstep (several at once where cores allow)
//! and write a report directory: `report.md`, `report.json`, SVG figures of tracking errors,
//! torques and parameter estimates, and every run's own directory under `runs/`.

mod marks;
mod png;
mod report;
pub mod svg;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Scenario files, or directories of them (every *.toml inside, sorted).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Report directory.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
    /// Runs at once [default: the number of CPUs].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override every scenario's duration, s.
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Title of the report.
    #[arg(long, default_value = "Control law comparison")]
    pub title: String,
    /// Write every figure as PNG too (`<figure>.png` beside the SVG).
    #[arg(long)]
    pub png: bool,
}

pub struct Run {
    pub file: PathBuf,
    pub name: String,
    pub dir: PathBuf,
}

pub fn run(a: CompareArgs) -> ExitCode {
    let files = match scenario::files::expand(&a.inputs) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("armctl compare: {e}");
            return ExitCode::from(2);
        }
    };
    // Validate everything before running anything.
    let mut scenarios = Vec::new();
    for f in &files {
        match scenario::load(f) {
            Ok(s) => scenarios.push(s),
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::from(2);
            }
        }
    }
    let mut names: Vec<String> = scenarios.iter().map(|s| s.name.clone()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        eprintln!(
            "armctl compare: two scenarios are both named {:?}; names must be unique in a comparison",
            w[0]
        );
        return ExitCode::from(2);
    }
    let runs_dir = a.out.join("runs");
    if let Err(e) = std::fs::create_dir_all(&runs_dir) {
        eprintln!("armctl compare: cannot create {}: {e}", runs_dir.display());
        return ExitCode::from(1);
    }
    let runs: Vec<Run> = files
        .iter()
        .zip(&scenarios)
        .map(|(f, s)| Run {
            file: f.clone(),
            name: s.name.clone(),
            dir: runs_dir.join(&s.name),
        })
        .collect();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    println!(
        "armctl compare: {} scenarios, {jobs} at a time, report in {}",
        runs.len(),
        a.out.display()
    );
    let failed = execute(&runs, jobs, a.duration);
    for f in &failed {
        eprintln!("armctl compare: {f}");
    }
    match report::write(&a.title, &a.out, &runs, &scenarios, a.png) {
        Ok(summary) => {
            print!("{summary}");
            println!("report: {}", a.out.join("report.md").display());
        }
        Err(e) => {
            eprintln!("armctl compare: cannot write the report: {e}");
            return ExitCode::from(1);
        }
    }
    if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// Run every scenario with `armctl run --lockstep` in its own process group of nodes, at most
/// `jobs` at once. Returns the failures.
fn execute(runs: &[Run], jobs: usize, duration: Option<f64>) -> Vec<String> {
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return vec![format!("cannot locate armctl: {e}")],
    };
    let mut failed = Vec::new();
    let mut pending = runs.iter().enumerate();
    let mut active: Vec<(usize, std::process::Child)> = Vec::new();
    loop {
        while active.len() < jobs {
            let Some((k, r)) = pending.next() else { break };
            match spawn(&exe, r, k, duration) {
                Ok(c) => active.push((k, c)),
                Err(e) => failed.push(format!("{}: {e}", r.name)),
            }
        }
        if active.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        active.retain_mut(|(k, c)| match c.try_wait() {
            Ok(Some(st)) => {
                let r = &runs[*k];
                if st.success() {
                    println!("  done  {}", r.name);
                } else {
                    failed.push(format!(
                        "{} failed ({st}); see {}",
                        r.name,
                        r.dir.join("run.log").display()
                    ));
                }
                false
            }
            Ok(None) => true,
            Err(e) => {
                failed.push(format!("{}: {e}", runs[*k].name));
                false
            }
        });
    }
    failed
}

fn spawn(exe: &Path, r: &Run, k: usize, duration: Option<f64>) -> Result<std::process::Child, String> {
    std::fs::create_dir_all(&r.dir).map_err(|e| format!("cannot create {}: {e}", r.dir.display()))?;
    let log = std::fs::File::create(r.dir.join("run.log")).map_err(|e| format!("run.log: {e}"))?;
    let log2 = log.try_clone().map_err(|e| format!("run.log: {e}"))?;
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&r.file)
        .args(["--lockstep", "--no-monitor", "--out"])
        .arg(&r.dir);
    cmd.args(["--instance", &format!("cmp-{}-{k}", std::process::id())]);
    if let Some(d) = duration {
        cmd.args(["--duration", &d.to_string()]);
    }
    cmd.stdout(Stdio::from(log)).stderr(Stdio::from(log2));
    cmd.spawn().map_err(|e| format!("cannot start {}: {e}", exe.display()))
}

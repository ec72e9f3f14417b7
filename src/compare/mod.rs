//! `armctl compare`: run a set of scenarios in lockstep (in process, several at once where
//! cores allow)
//! and write a report directory: `report.md`, `report.json`, SVG figures of tracking errors,
//! torques and parameter estimates, and every run's own directory under `runs/`. Finished run
//! directories are compared as they are, and recordings (`.mcap`) through their export (a run
//! directory at the status rate).

mod marks;
pub mod png;
mod report;
pub mod svg;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Scenario files, or directories of them (every *.toml inside, sorted); run directories
    /// (with summary.json: taken as they are); recordings (.mcap: exported, then read).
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
    /// Run each scenario as `armctl run --lockstep` (plant-sim-node and controller-node over
    /// iceoryx2, with a run.log) instead of in process: the same traces, several times slower.
    #[arg(long)]
    pub cross_process: bool,
}

pub struct Run {
    pub file: PathBuf,
    pub name: String,
    pub dir: PathBuf,
    pub description: String,
    /// The scenario the run ran (a run directory's from its summary.json, when it still loads;
    /// none for a recording): the true parameters over time and the condition marks.
    pub scenario: Option<scenario::Scenario>,
}

/// One input of a comparison.
enum Input {
    /// A scenario to run in lockstep.
    Scenario(PathBuf, Box<scenario::Scenario>),
    /// A finished run directory (it has summary.json): taken as it is.
    RunDir(PathBuf),
    /// A recording: exported into the report's `runs/`, then read as a run directory.
    Recording(PathBuf),
}

/// The inputs in order: run directories and `.mcap` files as they are, scenario files and
/// directories of them expanded (every *.toml inside, sorted) and validated.
fn inputs(paths: &[PathBuf]) -> Result<Vec<Input>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() && p.join("summary.json").is_file() {
            out.push(Input::RunDir(p.clone()));
        } else if p.extension().is_some_and(|e| e == "mcap") {
            if !p.is_file() {
                return Err(format!("{}: no such recording", p.display()));
            }
            out.push(Input::Recording(p.clone()));
        } else {
            for f in scenario::files::expand(std::slice::from_ref(p))? {
                let s = scenario::load(&f).map_err(|e| e.to_string())?;
                out.push(Input::Scenario(f, Box::new(s)));
            }
        }
    }
    Ok(out)
}

/// A run directory's scenario name (its summary's), else the directory's name.
fn run_dir_name(dir: &Path) -> Result<String, String> {
    let path = dir.join("summary.json");
    let s = records::RunSummary::read(&path).map_err(|e| format!("{e:#}"))?;
    Ok(match s.scenario().as_str() {
        "" => dir
            .file_name()
            .map_or("run".into(), |n| n.to_string_lossy().into_owned()),
        name => name.to_string(),
    })
}

/// A recording's name in the report: its file stem (`run.mcap`: the directory it lies in).
fn recording_name(p: &Path) -> String {
    let stem = p
        .file_stem()
        .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
    match p.parent().and_then(|d| d.file_name()) {
        Some(d) if stem == "run" => d.to_string_lossy().into_owned(),
        _ => stem,
    }
}

pub fn run(a: CompareArgs) -> ExitCode {
    // Validate everything before running anything.
    let inputs = match inputs(&a.inputs) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("armctl compare: {e}");
            return ExitCode::from(2);
        }
    };
    let runs_dir = a.out.join("runs");
    let mut runs = Vec::new();
    let mut to_run = Vec::new();
    let mut recordings = Vec::new();
    for i in inputs {
        match i {
            Input::Scenario(file, s) => {
                to_run.push(runs.len());
                runs.push(Run {
                    file,
                    dir: runs_dir.join(&s.name),
                    name: s.name.clone(),
                    description: s.description.clone(),
                    scenario: Some(*s),
                });
            }
            Input::RunDir(dir) => match run_dir_name(&dir) {
                Ok(name) => runs.push(Run {
                    file: dir.clone(),
                    name,
                    scenario: run_dir_scenario(&dir),
                    dir,
                    description: "run directory".into(),
                }),
                Err(e) => {
                    eprintln!("armctl compare: {e}");
                    return ExitCode::from(2);
                }
            },
            Input::Recording(file) => {
                let rec = match crate::replay::open_recording(&file) {
                    Ok(r) => r,
                    Err(e) => {
                        eprintln!("armctl compare: {e}");
                        return ExitCode::from(2);
                    }
                };
                let name = recording_name(&file);
                recordings.push((runs.len(), rec));
                runs.push(Run {
                    dir: runs_dir.join(&name),
                    description: format!("recording {} (at the status rate)", file.display()),
                    file,
                    name,
                    scenario: None,
                });
            }
        }
    }
    let mut names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        eprintln!(
            "armctl compare: two inputs are both named {:?}; names must be unique in a comparison",
            w[0]
        );
        return ExitCode::from(2);
    }
    if let Err(e) = std::fs::create_dir_all(&runs_dir) {
        eprintln!("armctl compare: cannot create {}: {e}", runs_dir.display());
        return ExitCode::from(1);
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    println!(
        "armctl compare: {} inputs ({} to run, {jobs} at a time), report in {}",
        runs.len(),
        to_run.len(),
        a.out.display()
    );
    let mut failed = Vec::new();
    for (k, rec) in &recordings {
        let r = &runs[*k];
        if let Err(e) = crate::replay::export::export(rec, &r.file, &r.dir) {
            failed.push(format!("{}: {e}", r.name));
        }
    }
    let scheduled: Vec<&Run> = to_run.iter().map(|k| &runs[*k]).collect();
    failed.extend(if a.cross_process {
        execute_cross_process(&scheduled, jobs, a.duration)
    } else {
        execute(&scheduled, jobs, a.duration)
    });
    for f in &failed {
        eprintln!("armctl compare: {f}");
    }
    match report::write(&a.title, &a.out, &runs, a.png) {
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

/// Run every scenario in lockstep in this process (crates/engine: the nodes' own code, with a
/// trace byte-identical to `armctl run --lockstep`), on at most `jobs` threads. Returns the
/// failures: a run that could not run, or that a fault ended or left safe (what makes
/// `armctl run` exit 1).
fn execute(runs: &[&Run], jobs: usize, duration: Option<f64>) -> Vec<String> {
    let next = AtomicUsize::new(0);
    let failed = Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..jobs.min(runs.len()) {
            sc.spawn(|| {
                while let Some(r) = runs.get(next.fetch_add(1, Ordering::Relaxed)) {
                    match run_one(r, duration) {
                        Ok(()) => println!("  done  {}", r.name),
                        Err(e) => failed.lock().unwrap_or_else(|p| p.into_inner()).push(e),
                    }
                }
            });
        }
    });
    failed.into_inner().unwrap_or_else(|p| p.into_inner())
}

fn run_one(r: &Run, duration: Option<f64>) -> Result<(), String> {
    let Some(s) = &r.scenario else {
        return Err(format!("{}: no scenario to run", r.name));
    };
    let o = engine::Options {
        out: Some(r.dir.clone()),
        duration,
    };
    let summary = engine::run(s, &o).map_err(|e| format!("{} failed: {e:#}", r.name))?;
    match summary.fault {
        Some(f) => Err(format!(
            "{} failed: {f}; see {}",
            r.name,
            r.dir.join("summary.json").display()
        )),
        None => Ok(()),
    }
}

/// Run every scenario with `armctl run --lockstep` in its own process group of nodes, at most
/// `jobs` at once. Returns the failures.
fn execute_cross_process(runs: &[&Run], jobs: usize, duration: Option<f64>) -> Vec<String> {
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

/// The scenario a run directory's summary.json names, if that file still loads.
fn run_dir_scenario(dir: &std::path::Path) -> Option<scenario::Scenario> {
    let s = records::RunSummary::read(&dir.join("summary.json")).ok()?;
    scenario::load(std::path::Path::new(s.scenario_file())).ok()
}

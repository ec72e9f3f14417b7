//! Running the sweep's jobs: J worker threads take the next job from an atomic index, run it
//! in the in-process engine and keep its scenario.toml and summary.json in its run directory;
//! the calling thread shows progress meanwhile. A stop (Ctrl-C) lets the runs under way finish
//! and starts no other: those are reported as not run.

use super::grid::Job;
use super::progress::Progress;
use records::Summary;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What became of one job.
pub enum Outcome {
    /// It ran (a fault-ended run too: its summary says so).
    Ran(Box<Summary>),
    /// It could not run: the reason.
    Failed(String),
}

impl Outcome {
    pub fn faulted(&self) -> bool {
        match self {
            Outcome::Ran(s) => s.fault.is_some(),
            Outcome::Failed(_) => true,
        }
    }
}

/// Write the job's scenario.toml, run it, write its summary.json.
fn run_one(job: &Job, trace: bool) -> Outcome {
    let write = |name: &str, text: &str| {
        let p = job.dir.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    if let Err(e) = std::fs::create_dir_all(&job.dir) {
        return Outcome::Failed(format!("cannot create {}: {e}", job.dir.display()));
    }
    // The loader read this text under the original file's path: say so, since its relative
    // paths (a URDF, a trajectory table, a plant description) are relative to that directory.
    let header = format!(
        "# armctl sweep: the effective scenario of this run, from {}.\n# Relative paths are relative to that file's directory: run it from a copy there.\n",
        job.scenario.file.display()
    );
    if let Err(e) = write("scenario.toml", &(header + &job.text)) {
        return Outcome::Failed(e);
    }
    let options = engine::Options {
        out: trace.then(|| job.dir.clone()),
        duration: None,
    };
    // A panic in one run is that run's failure, not the sweep's end.
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| engine::run(&job.scenario, &options)));
    let summary = match result {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return Outcome::Failed(format!("{e:#}")),
        Err(_) => return Outcome::Failed("the engine panicked".into()),
    };
    let text = match serde_json::to_string_pretty(&summary) {
        Ok(t) => t + "\n",
        Err(e) => return Outcome::Failed(format!("cannot encode summary.json: {e}")),
    };
    match write("summary.json", &text) {
        Ok(()) => Outcome::Ran(Box::new(summary)),
        Err(e) => Outcome::Failed(e),
    }
}

/// Run every job on `workers` threads; outcomes in job order.
pub fn run_all(
    jobs: &[Job],
    workers: usize,
    trace: bool,
    stop: &transport::process::StopFlag,
    label: impl Fn(&Job) -> String + Sync,
) -> Vec<Outcome> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let mut progress = Progress::new(jobs.len());
    let mut outcomes: Vec<Option<Outcome>> = (0..jobs.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers.clamp(1, jobs.len().max(1)))
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    while !stop.is_set() {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(k) else { break };
                        let outcome = run_one(job, trace);
                        let why = match &outcome {
                            Outcome::Ran(s) => s.fault.as_ref().map(|f| format!("fault: {f}")),
                            Outcome::Failed(e) => Some(format!("could not run: {e}")),
                        };
                        if let Some(why) = why {
                            failed.fetch_add(1, Ordering::Relaxed);
                            Progress::note(&format!("armctl sweep: {}: {why}", label(job)));
                        }
                        done.fetch_add(1, Ordering::Relaxed);
                        mine.push((k, outcome));
                    }
                    mine
                })
            })
            .collect();
        let mut told = false;
        while done.load(Ordering::Relaxed) < jobs.len() && !handles.iter().all(|h| h.is_finished()) {
            if stop.is_set() && !told {
                Progress::note("armctl sweep: stopping: the runs under way finish, no other starts");
                told = true;
            }
            progress.show(done.load(Ordering::Relaxed), failed.load(Ordering::Relaxed));
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        for h in handles {
            match h.join() {
                Ok(mine) => mine.into_iter().for_each(|(k, o)| outcomes[k] = Some(o)),
                // run_one catches the engine's panics; this is a panic of our own code.
                Err(_) => Progress::note("armctl sweep: a worker thread panicked"),
            }
        }
    });
    progress.finish(done.load(Ordering::Relaxed), failed.load(Ordering::Relaxed));
    outcomes
        .into_iter()
        .map(|o| {
            o.unwrap_or_else(|| {
                Outcome::Failed(if stop.is_set() {
                    "not run (the sweep was stopped)".into()
                } else {
                    "not run (its worker thread died)".into()
                })
            })
        })
        .collect()
}

//! The in-process engine (crates/engine) against the real cross-process lockstep
//! (`armctl run --lockstep`: plant-sim-node and controller-node over iceoryx2): for every shipped
//! scenario (and the benches' own), trace.csv byte for byte, and the summary's tracking,
//! estimates and safety equal. So the fast path `armctl compare` and `armctl sweep` take can
//! never drift from the real one.
//!
//! CI time: every scenario for its first second; a few whose events come late (a payload
//! change, saturation, measurement noise, a 7-joint arm) for their whole duration.

mod common;

use common::*;
use records::Summary;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The simulated length of every scenario's check, s (shorter if the scenario is).
const SHORT_S: f64 = 1.0;
/// Run to their end: their late events are what could differ.
const FULL: &[&str] = &[
    "experiments/payload_change/payload_slotine_li.toml",
    "experiments/saturation/sl_freeze.toml",
    "experiments/source002_dcal/s002_dcal_noise.toml",
    "experiments/panda/panda_slotine_li.toml",
];
/// Cross-process runs at once (each is two processes that hand the CPU to each other).
const PARALLEL: usize = 3;

/// What must be equal in the two summaries: everything but the wall-clock fields (wall time,
/// speed, timing, preflight, the instance), the events' CLOCK_MONOTONIC stamps and how long a
/// final safe state had lasted on that clock (`final_safe_s`), and the text of a fault.
fn comparable(s: &Summary) -> serde_json::Value {
    let mut safety = s.safety.clone();
    for e in &mut safety.events {
        e.at_ns = 0;
    }
    safety.final_safe_s = 0.0;
    serde_json::json!({
        "scenario": s.scenario,
        "controller": s.controller,
        "plant": s.plant,
        "duration_s": s.duration_s,
        "ticks": s.ticks,
        "stale_ticks": s.stale_ticks,
        "rejected_states": s.rejected_states,
        "dropped": s.trace_records_dropped,
        "tracking": s.tracking,
        "estimates": s.estimates,
        "safety": safety,
        "ended_by": s.ended_by,
        "fault": s.fault.is_some(),
    })
}

/// One scenario both ways; `Err` says what differs.
fn check(file: &Path, rel: &str, duration: f64, k: usize) -> Result<(), String> {
    let tag = format!("eid{k}");
    let (a, b) = (out_dir(&format!("{tag}-ipc")), out_dir(&format!("{tag}-eng")));
    let inst = instance(&tag);
    let d = format!("{duration}");
    let o = Command::new(ARMCTL)
        .args([
            "run",
            file.to_str().unwrap(),
            "--lockstep",
            "--no-monitor",
            "--duration",
            &d,
        ])
        .args(["--instance", &inst, "--out", a.to_str().unwrap()])
        .output()
        .map_err(|e| format!("{rel}: armctl: {e}"))?;
    if !o.status.success() && !a.join("summary.json").exists() {
        return Err(format!("{rel}: armctl run failed\n{}", text(&o)));
    }
    let s = scenario::load(file).map_err(|e| format!("{rel}: {e}"))?;
    let eng = engine::run(
        &s,
        &engine::Options {
            out: Some(b.clone()),
            duration: Some(duration),
        },
    )
    .map_err(|e| format!("{rel}: engine: {e:#}"))?;
    let ipc = read_summary(&a);
    let written = read_summary(&b);
    let trace = |d: &PathBuf| std::fs::read(d.join("trace.csv")).map_err(|e| format!("{rel}: {e}"));
    let (ta, tb) = (trace(&a)?, trace(&b)?);
    if ta != tb {
        let line = ta
            .split(|c| *c == b'\n')
            .zip(tb.split(|c| *c == b'\n'))
            .position(|(x, y)| x != y)
            .map_or("(one is a prefix of the other)".to_string(), |l| {
                format!("first at line {}", l + 1)
            });
        return Err(format!(
            "{rel}: trace.csv differs ({} vs {} bytes, {line}): {} vs {}",
            ta.len(),
            tb.len(),
            a.display(),
            b.display()
        ));
    }
    let (ca, cb) = (comparable(&ipc), comparable(&eng));
    if ca != cb {
        return Err(format!(
            "{rel}: summaries differ\ncross-process: {ca}\nin-process:    {cb}"
        ));
    }
    if comparable(&written) != cb {
        return Err(format!(
            "{rel}: the engine's summary.json is not the summary it returned"
        ));
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
    assert_no_leftovers(&inst);
    Ok(())
}

#[test]
fn the_engine_matches_the_cross_process_lockstep_for_every_shipped_scenario() {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    // The shipped set (config/*.toml and the experiment sets) and the benches' own scenarios.
    let mut files = scenario::files::shipped(&config).unwrap();
    files.extend(scenario::files::expand(&[config.join("bench"), config.join("bench/task")]).unwrap());
    assert!(files.len() >= 115, "only {} scenarios found", files.len());
    let mut jobs: Vec<(PathBuf, String, f64)> = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&config).unwrap().display().to_string();
        let s = scenario::load(f).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let d = if FULL.contains(&rel.as_str()) {
            s.duration_s
        } else {
            s.duration_s.min(SHORT_S)
        };
        jobs.push((f.clone(), rel, d));
    }
    for full in FULL {
        assert!(jobs.iter().any(|j| j.1 == *full), "{full} is not a shipped scenario");
    }
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..PARALLEL {
            sc.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some((f, rel, d)) = jobs.get(k) else { break };
                if let Err(e) = check(f, rel, *d, k) {
                    failures.lock().unwrap().push(e);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} scenarios differ:\n{}",
        failures.len(),
        jobs.len(),
        failures.join("\n")
    );
}

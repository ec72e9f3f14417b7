//! The human summary of a run, rendered from its summary.json.

use anyhow::Result;
use records::{MicrosSummary, RunSummary, Space};
use std::fmt::Write as _;
use std::path::Path;

pub fn load_and_render(dir: &Path) -> Result<String> {
    // Read through the schema: a summary that does not fit is an error naming file:line:col.
    let s = RunSummary::read(&dir.join("summary.json"))?;
    Ok(render(&s, dir))
}

fn list(v: &[f64], fmt: impl Fn(f64) -> String) -> String {
    v.iter().copied().map(fmt).collect::<Vec<_>>().join(", ")
}

pub fn render(v: &RunSummary, dir: &Path) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "== {} : {} on {} ({}) ==",
        v.scenario(),
        v.controller(),
        v.plant(),
        v.mode()
    );
    let _ = writeln!(
        out,
        // {:?}: the rate as JSON wrote it (1000.0).
        "ran {:.3} s in {:.3} s wall ({:.1}x real time), {} ticks at {:?} Hz, {} missed, {} stale, ended by {}",
        v.duration_s(),
        v.wall_time_s(),
        v.speed_vs_realtime(),
        v.ticks(),
        v.rate_hz(),
        v.missed_ticks(),
        v.stale_ticks(),
        v.ended_by()
    );
    let t = v.tracking();
    // A task-space law's errors are x~ per task coordinate (m, or rad for an angle).
    let (per, unit) = if t.space == Space::Task {
        ("task coordinate (x~)", "m|rad")
    } else {
        ("joint", "rad")
    };
    let _ = writeln!(
        out,
        "tracking error per {per}: rms [{}] {unit}, max over the last 20 % [{}] {unit}",
        list(&t.rms_rad, |x| format!("{x:.3e}")),
        list(&t.tail_max_abs_rad, |x| format!("{x:.3e}"))
    );
    let _ = writeln!(
        out,
        "torque per joint: peak [{}] N m, rms [{}] N m",
        list(&t.tau_peak_nm, |x| format!("{x:.1}")),
        list(&t.tau_rms_nm, |x| format!("{x:.1}"))
    );
    let e = v.estimates();
    let names = &e.names;
    if !names.is_empty() {
        let label = if e.adaptive {
            "estimates (initial -> final, true)"
        } else {
            "model parameters (fixed; true)"
        };
        let (i, fi, tr) = (&e.initial, &e.final_, &e.truth);
        let _ = writeln!(out, "{label}:");
        for (k, n) in names.iter().enumerate() {
            let g = |x: &[f64]| x.get(k).map_or("?".to_string(), |x| format!("{x:.4}"));
            let _ = writeln!(out, "  {n:>6}: {} -> {}  ({})", g(i), g(fi), g(tr));
        }
    }
    let row = |x: &MicrosSummary| {
        format!(
            "p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
            x.p50, x.p99, x.p999, x.max
        )
    };
    if v.mode() == "realtime" {
        let _ = writeln!(out, "wake-up lateness us: {}", row(v.lateness_us()));
        let _ = writeln!(out, "state age us:        {}", row(v.state_age_us()));
    }
    let _ = writeln!(out, "compute us:          {}", row(v.compute_us()));
    render_safety(&mut out, v);
    let dropped = *v.trace_records_dropped();
    if dropped > 0 {
        let _ = writeln!(
            out,
            "WARNING: {dropped} trace records were dropped (writer could not keep up)"
        );
    }
    let _ = writeln!(out, "run directory: {} (trace.csv, summary.json)", dir.display());
    out
}

/// The `safety:` block, when the protections did anything, and the fault line when one ended
/// the run.
fn render_safety(out: &mut String, v: &RunSummary) {
    let sf = v.safety();
    let counters = [
        ("entries into the safe state", sf.entered_safe),
        ("safe ticks", sf.safe_ticks),
        ("rejected states", sf.rejected_states),
        ("commands rejected by the plant", sf.rejected_commands),
        ("torque-clipped ticks", sf.torque_clipped_ticks),
        ("torque-rate-clipped ticks", sf.torque_rate_clipped_ticks),
        ("saturated plant steps", sf.saturated_plant_steps),
        ("plant restarts", sf.plant_restarts),
        ("plant announcement changes", sf.plant_changes),
    ];
    let final_state = &sf.final_state;
    if counters.iter().any(|c| c.1 > 0) || final_state != "normal" || v.fault().is_some() {
        let _ = writeln!(out, "safety: final state {final_state}");
        if !sf.tau_max_nm.is_empty() {
            let l: Vec<String> = sf.tau_max_nm.iter().map(|x| format!("{x}")).collect();
            let _ = writeln!(out, "  torque limit enforced: [{}] N m", l.join(", "));
        }
        for (label, count) in counters.iter().filter(|c| c.1 > 0) {
            let _ = writeln!(out, "  {label}: {count}");
        }
        if !sf.reasons.is_empty() {
            let r: Vec<String> = sf.reasons.iter().map(|(k, n)| format!("{k} x{n}")).collect();
            let _ = writeln!(out, "  reasons: {}", r.join(", "));
        }
        if let Some(first) = sf.events.iter().find(|e| e.kind != "resumed") {
            let _ = writeln!(out, "  first event: t={:.3} s {} {}", first.t, first.kind, first.detail);
        }
    }
    if let Some(note) = v.recovered() {
        let _ = writeln!(out, "  (summary {note})");
    }
    if let Some(why) = v.fault() {
        let _ = writeln!(out, "FAULT: {why}");
    }
}

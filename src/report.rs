//! The human summary of a run, rendered from its summary.json.

use anyhow::{Context, Result};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

pub fn load_and_render(dir: &Path) -> Result<String> {
    let path = dir.join("summary.json");
    // Capped like every input file: a summary is a few kB, a path to something endless is an error.
    let bytes = scenario::read_capped(&path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let text = String::from_utf8(bytes).with_context(|| format!("{} is not UTF-8", path.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))?;
    Ok(render(&v, dir))
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

fn list(v: &Value, fmt: impl Fn(f64) -> String) -> String {
    nums(v).into_iter().map(fmt).collect::<Vec<_>>().join(", ")
}

pub fn render(v: &Value, dir: &Path) -> String {
    let s = |k: &str| v[k].as_str().unwrap_or("?").to_string();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "== {} : {} on {} ({}) ==",
        s("scenario"),
        s("controller"),
        s("plant"),
        s("mode")
    );
    let _ = writeln!(
        out,
        "ran {:.3} s in {:.3} s wall ({:.1}x real time), {} ticks at {} Hz, {} missed, {} stale, ended by {}",
        f("duration_s"),
        f("wall_time_s"),
        f("speed_vs_realtime"),
        v["ticks"],
        v["rate_hz"],
        v["missed_ticks"],
        v["stale_ticks"],
        s("ended_by")
    );
    let t = &v["tracking"];
    // A task-space law's errors are x~ per task coordinate (m, or rad for an angle).
    let (per, unit) = if t["space"].as_str() == Some("task") {
        ("task coordinate (x~)", "m|rad")
    } else {
        ("joint", "rad")
    };
    let _ = writeln!(
        out,
        "tracking error per {per}: rms [{}] {unit}, max over the last 20 % [{}] {unit}",
        list(&t["rms_rad"], |x| format!("{x:.3e}")),
        list(&t["tail_max_abs_rad"], |x| format!("{x:.3e}"))
    );
    let _ = writeln!(
        out,
        "torque per joint: peak [{}] N m, rms [{}] N m",
        list(&t["tau_peak_nm"], |x| format!("{x:.1}")),
        list(&t["tau_rms_nm"], |x| format!("{x:.1}"))
    );
    let e = &v["estimates"];
    let names: Vec<String> = e["names"]
        .as_array()
        .map(|a| a.iter().filter_map(|n| n.as_str().map(String::from)).collect())
        .unwrap_or_default();
    if !names.is_empty() {
        let label = if e["adaptive"].as_bool().unwrap_or(false) {
            "estimates (initial -> final, true)"
        } else {
            "model parameters (fixed; true)"
        };
        let (i, fi, tr) = (nums(&e["initial"]), nums(&e["final"]), nums(&e["true"]));
        let _ = writeln!(out, "{label}:");
        for (k, n) in names.iter().enumerate() {
            let g = |x: &[f64]| x.get(k).map_or("?".to_string(), |x| format!("{x:.4}"));
            let _ = writeln!(out, "  {n:>6}: {} -> {}  ({})", g(&i), g(&fi), g(&tr));
        }
    }
    let tm = &v["timing"];
    let row = |k: &str| {
        let x = &tm[k];
        format!(
            "p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
            x["p50"].as_f64().unwrap_or(0.0),
            x["p99"].as_f64().unwrap_or(0.0),
            x["p999"].as_f64().unwrap_or(0.0),
            x["max"].as_f64().unwrap_or(0.0)
        )
    };
    if s("mode") == "realtime" {
        let _ = writeln!(out, "wake-up lateness us: {}", row("lateness_us"));
        let _ = writeln!(out, "state age us:        {}", row("state_age_us"));
    }
    let _ = writeln!(out, "compute us:          {}", row("compute_us"));
    render_safety(&mut out, v);
    let dropped = v["trace_records_dropped"].as_u64().unwrap_or(0);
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
fn render_safety(out: &mut String, v: &Value) {
    let sf = &v["safety"];
    let n = |k: &str| sf[k].as_u64().unwrap_or(0);
    let counters = [
        ("entries into the safe state", n("entered_safe")),
        ("safe ticks", n("safe_ticks")),
        ("rejected states", n("rejected_states")),
        ("commands rejected by the plant", n("rejected_commands")),
        ("torque-clipped ticks", n("torque_clipped_ticks")),
        ("torque-rate-clipped ticks", n("torque_rate_clipped_ticks")),
        ("saturated plant steps", n("saturated_plant_steps")),
        ("plant restarts", n("plant_restarts")),
        ("plant announcement changes", n("plant_changes")),
    ];
    let final_state = sf["final_state"].as_str().unwrap_or("normal");
    if counters.iter().any(|c| c.1 > 0) || final_state != "normal" || !v["fault"].is_null() {
        let _ = writeln!(out, "safety: final state {final_state}");
        if let Some(limits) = sf["tau_max_nm"].as_array().filter(|a| !a.is_empty()) {
            let l: Vec<String> = limits
                .iter()
                .filter_map(Value::as_f64)
                .map(|x| format!("{x}"))
                .collect();
            let _ = writeln!(out, "  torque limit enforced: [{}] N m", l.join(", "));
        }
        for (label, count) in counters.iter().filter(|c| c.1 > 0) {
            let _ = writeln!(out, "  {label}: {count}");
        }
        if let Some(reasons) = sf["reasons"].as_object().filter(|r| !r.is_empty()) {
            let r: Vec<String> = reasons.iter().map(|(k, n)| format!("{k} x{n}")).collect();
            let _ = writeln!(out, "  reasons: {}", r.join(", "));
        }
        if let Some(first) = sf["events"]
            .as_array()
            .and_then(|e| e.iter().find(|e| e["kind"] != "resumed"))
        {
            let _ = writeln!(
                out,
                "  first event: t={:.3} s {} {}",
                first["t"].as_f64().unwrap_or(f64::NAN),
                first["kind"].as_str().unwrap_or("?"),
                first["detail"].as_str().unwrap_or("")
            );
        }
    }
    if let Some(note) = v["recovered"].as_str() {
        let _ = writeln!(out, "  (summary {note})");
    }
    if let Some(why) = v["fault"].as_str() {
        let _ = writeln!(out, "FAULT: {why}");
    }
}

//! `armctl soak`: a long real-time run that checks the recording end to end (no tick lost or
//! duplicated in the trace) and reports the memory growth of both nodes. Exits non-zero on a
//! loss.

use serde_json::json;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Length of the run, minutes.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    #[arg(long, default_value = "config/lewis_slotine_li.toml")]
    pub scenario: PathBuf,
    #[arg(long, default_value = "out/soak")]
    pub out: PathBuf,
    /// Wait strategy of both nodes.
    #[arg(long, default_value = "block")]
    pub wait: String,
}

/// Resident set size of a process, kB.
fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

struct Trace {
    rows: u64,
    /// Rows whose tick seq is not the previous + 1 (a lost or duplicated record).
    seq_breaks: u64,
    /// Ticks that reused the previous state (stale) and jumps in the state seq.
    state_repeats: u64,
    state_jumps: u64,
}

fn check_trace(path: &std::path::Path) -> Result<Trace, String> {
    let rows = records::csv::Reader::<records::TraceRow>::open(path).map_err(|e| e.to_string())?;
    let mut t = Trace {
        rows: 0,
        seq_breaks: 0,
        state_repeats: 0,
        state_jumps: 0,
    };
    let (mut prev, mut prev_state): (Option<u64>, Option<u64>) = (None, None);
    for row in rows {
        let row = row.map_err(|e| e.to_string())?;
        let (seq, st) = (row.seq, row.state_seq);
        if prev.is_some_and(|p| seq != p + 1) || (prev.is_none() && seq != 0) {
            t.seq_breaks += 1;
        }
        match prev_state {
            Some(p) if st == p => t.state_repeats += 1,
            Some(p) if st != p + 1 => t.state_jumps += 1,
            _ => {}
        }
        prev = Some(seq);
        prev_state = Some(st);
        t.rows += 1;
    }
    Ok(t)
}

fn stop(c: &mut Child) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
    let _ = c.wait();
}

pub fn run(a: SoakArgs) -> ExitCode {
    match soak(&a) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("armctl soak: {e}");
            ExitCode::from(1)
        }
    }
}

fn soak(a: &SoakArgs) -> Result<bool, String> {
    if !(a.minutes.is_finite() && a.minutes > 0.0) {
        return Err(format!("--minutes must be > 0, got {}", a.minutes));
    }
    scenario::load(&a.scenario).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let inst = format!("soak-{}", std::process::id());
    let cfg = a.scenario.display().to_string();
    let seconds = a.minutes * 60.0;
    let log = |name: &str| std::fs::File::create(a.out.join(name)).map_err(|e| e.to_string());
    let mut plant = Command::new(&exe)
        .args([
            "plant-sim-node",
            "--config",
            &cfg,
            "--instance",
            &inst,
            "--wait",
            &a.wait,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::from(log("plant.log")?))
        .spawn()
        .map_err(|e| e.to_string())?;
    let mut ctl = Command::new(&exe)
        .args([
            "controller-node",
            "--config",
            &cfg,
            "--instance",
            &inst,
            "--wait",
            &a.wait,
        ])
        .args(["--duration", &seconds.to_string(), "--out"])
        .arg(&a.out)
        .stdout(Stdio::null())
        .stderr(Stdio::from(log("controller.log")?))
        .spawn()
        .map_err(|e| e.to_string())?;
    println!(
        "armctl soak: {:.1} min at the scenario rate on instance {inst}, run directory {}",
        a.minutes,
        a.out.display()
    );
    let t0 = Instant::now();
    let (mut first, mut last, mut peak) = ([None, None], [0u64; 2], [0u64; 2]);
    let status = loop {
        if let Some(st) = ctl.try_wait().map_err(|e| e.to_string())? {
            break st;
        }
        for (k, pid) in [ctl.id(), plant.id()].into_iter().enumerate() {
            if let Some(r) = rss_kb(pid) {
                // The first sample after 10 s, once both have reached their steady state.
                if t0.elapsed() > Duration::from_secs(10) && first[k].is_none() {
                    first[k] = Some(r);
                }
                last[k] = r;
                peak[k] = peak[k].max(r);
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    stop(&mut plant);
    let summary: records::Summary = records::read_json(&a.out.join("summary.json")).map_err(|e| e.to_string())?;
    let trace = check_trace(&a.out.join("trace.csv"))?;
    let (ticks, dropped) = (summary.ticks, summary.trace_records_dropped);
    let lost = trace.seq_breaks > 0 || trace.rows + dropped != ticks || dropped > 0;
    let growth = |k: usize| last[k] as i64 - first[k].unwrap_or(last[k]) as i64;
    let report = json!({
        "minutes": a.minutes,
        "controller_exit": status.code(),
        "ticks": ticks,
        "trace_rows": trace.rows,
        "trace_records_dropped": dropped,
        "tick_seq_breaks": trace.seq_breaks,
        "stale_ticks": summary.stale_ticks,
        "missed_ticks": summary.missed_ticks,
        "state_seq_repeats": trace.state_repeats,
        "state_seq_jumps": trace.state_jumps,
        "stalls": summary.stalls,
        "safety": { "entered_safe": summary.safety.entered_safe, "final_state": summary.safety.final_state },
        "rss_kb": {
            "controller": { "after_10s": first[0], "end": last[0], "peak": peak[0], "growth": growth(0) },
            "plant": { "after_10s": first[1], "end": last[1], "peak": peak[1], "growth": growth(1) },
        },
        "timing": summary.timing.lateness_us,
        "loss": lost,
    });
    std::fs::write(
        a.out.join("soak.json"),
        serde_json::to_string_pretty(&report).unwrap_or_default() + "\n",
    )
    .map_err(|e| e.to_string())?;
    println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
    if lost {
        eprintln!(
            "armctl soak: LOSS: {} rows for {ticks} ticks, {dropped} dropped, {} seq breaks",
            trace.rows, trace.seq_breaks
        );
    } else {
        println!("soak passed: {ticks} ticks, every one recorded exactly once");
    }
    Ok(!lost && status.success())
}

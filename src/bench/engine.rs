//! `armctl bench engine`: simulated seconds per wall second of the in-process lockstep engine
//! (crates/engine: one thread, so per core), against the cross-process lockstep of the same
//! scenario (`armctl run --lockstep`, two processes) measured in the same run, per wait
//! strategy, and their ratio.

use super::runs::armctl_run;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use transport::clock::WaitStrategy;

/// The 2-DOF arms, the 3-RRR, the five-bar and the Panda.
pub fn default_files() -> Vec<PathBuf> {
    [
        "config/lewis_slotine_li.toml",
        "config/lewis_pd.toml",
        "config/pendulum_slotine_li.toml",
        "config/five_bar_computed_torque.toml",
        "config/rrr3_computed_torque.toml",
        "config/experiments/panda/panda_slotine_li.toml",
    ]
    .map(PathBuf::from)
    .to_vec()
}

/// CPU time of the calling thread, s.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One in-process run: (simulated s per wall s, per thread-CPU s, wall us per simulated tick).
fn in_process(s: &scenario::Scenario, duration: Option<f64>) -> Result<(f64, f64, f64), String> {
    let (w0, c0) = (std::time::Instant::now(), thread_cpu_s());
    let sm =
        engine::run(s, &engine::Options { out: None, duration }).map_err(|e| format!("{}: {e:#}", s.file.display()))?;
    let (wall, cpu) = (w0.elapsed().as_secs_f64(), thread_cpu_s() - c0);
    if let Some(f) = &sm.fault {
        return Err(format!("{}: the run faulted: {f}", s.file.display()));
    }
    Ok((
        sm.duration_s / wall,
        sm.duration_s / cpu,
        wall / sm.ticks.max(1) as f64 * 1e6,
    ))
}

pub fn run(
    files: &[PathBuf],
    runs: u32,
    strategies: &[WaitStrategy],
    duration: Option<f64>,
) -> Result<(String, Value), String> {
    let runs = runs.max(1);
    let mut t = String::from(
        "scenario | in process: sim s / wall s, / CPU s, us per tick | cross-process sim s / wall s per wait | in-process / cross-process\n",
    );
    let mut rows = Vec::new();
    for f in files {
        let s = scenario::load(f).map_err(|e| e.to_string())?;
        let (mut wall, mut cpu, mut per_tick) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..runs {
            let (w, c, p) = in_process(&s, duration)?;
            wall.push(w);
            cpu.push(c);
            per_tick.push(p);
        }
        let (w, c, p) = (median(&mut wall), median(&mut cpu), median(&mut per_tick));
        let mut base = Vec::new();
        let mut cols = String::new();
        let d = duration.map(|d| d.to_string());
        for &st in strategies {
            let mut speeds = Vec::new();
            for k in 0..runs {
                let mut args = vec!["--lockstep", "--wait", st.name()];
                if let Some(d) = &d {
                    args.extend(["--duration", d.as_str()]);
                }
                let sm = armctl_run(f, &format!("eng-{}-{}-{k}", s.name, st.name()), &args)?;
                speeds.push(sm.speed_vs_realtime);
            }
            let m = median(&mut speeds);
            let _ = write!(cols, " {}: {m:.0}x, ratio {:.1};", st.name(), w / m);
            base.push(json!({ "wait": st.name(), "speeds": speeds, "median": m, "ratio": w / m }));
        }
        let _ = writeln!(t, "{} ({}) | {w:.0}x, {c:.0}x, {p:.2} us |{cols}", s.name, s.arm.name());
        rows.push(json!({
            "scenario": f.display().to_string(),
            "arm": s.arm.name(),
            "dof": s.dof(),
            "in_process": {
                "speeds": wall, "median": w,
                "speeds_per_cpu_s": cpu, "median_per_cpu_s": c,
                "wall_us_per_tick": per_tick, "median_wall_us_per_tick": p,
            },
            "cross_process": base,
        }));
    }
    Ok((
        t,
        json!({ "bench": "engine", "runs": runs, "duration_s": duration, "rows": rows }),
    ))
}

/// `--files` given or the defaults, each checked to exist.
pub fn files(given: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    if given.is_empty() {
        return Ok(default_files());
    }
    scenario::files::expand(given).and_then(|f| {
        f.iter()
            .find(|p| !Path::new(p).is_file())
            .map_or(Ok(f.clone()), |p| Err(format!("{}: no such file", p.display())))
    })
}

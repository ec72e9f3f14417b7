//! The benchmarks that run the real processes, each against a baseline measured in the same run.

use super::{ipc_raw, us};
use arm_core::stats::Histogram;
use records::{MicrosSummary, Summary};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use transport::clock::{now_ns, Schedule, WaitStrategy};

/// `armctl run` as a child on a fresh instance; returns its summary.json.
pub(super) fn armctl_run(scenario: &Path, tag: &str, args: &[&str]) -> Result<Summary, String> {
    armctl_run_with_stdout(scenario, tag, args).map(|(v, _)| v)
}

/// [`armctl_run`], and what it printed.
fn armctl_run_with_stdout(scenario: &Path, tag: &str, args: &[&str]) -> Result<(Summary, String), String> {
    armctl_run_beside(scenario, tag, args, |_| Ok(())).map(|(v, o, ())| (v, o))
}

/// [`armctl_run_with_stdout`] with `beside(instance)` started once the run's processes are
/// starting (it waits for what it needs itself); what it returns is kept until the run has ended
/// (a guard that stops a companion process on drop).
pub(super) fn armctl_run_beside<G>(
    scenario: &Path,
    tag: &str,
    args: &[&str],
    beside: impl FnOnce(&str) -> Result<G, String>,
) -> Result<(Summary, String, G), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl: {e}"))?;
    let out = std::env::temp_dir().join(format!("armctl-bench-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let inst = format!("bench-{}-{tag}", std::process::id());
    let mut child = Command::new(&exe)
        .arg("run")
        .arg(scenario)
        .args(["--no-monitor", "--instance", &inst, "--out"])
        .arg(&out)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start armctl run: {e}"))?;
    let guard = match beside(&inst) {
        Ok(g) => g,
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e);
        }
    };
    let o = child.wait_with_output().map_err(|e| format!("armctl run: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "armctl run {} failed: {}",
            scenario.display(),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    let v = records::read_json(&out.join("summary.json")).map_err(|e| e.to_string());
    let _ = std::fs::remove_dir_all(&out);
    Ok((v?, String::from_utf8_lossy(&o.stdout).into_owned(), guard))
}

/// Raw iceoryx2 ping-pong vs the project's lockstep hand-over (state sent by the plant ->
/// controller wakes, computes, publishes -> plant has the command), per strategy.
pub fn ipc(strategies: &[WaitStrategy], round_trips: u64, scenario: &Path) -> Result<(String, Value), String> {
    let s = scenario::load(scenario).map_err(|e| e.to_string())?;
    let duration = (round_trips as f64 / s.rate_hz).max(0.01);
    let mut rows = Vec::new();
    let mut t = String::from("strategy | raw p50 / p99 [us] | project p50 / p99 [us] | ratio p50 / p99\n");
    for &w in strategies {
        let raw = ipc_raw::run(w, round_trips)?;
        let sm = armctl_run(
            scenario,
            &format!("ipc-{}", w.name()),
            &["--lockstep", "--wait", w.name(), "--duration", &duration.to_string()],
        )?;
        let p = sm.timing.plant_sensor_to_actuation_us.as_ref();
        let (rp50, rp99) = (raw.p50_ns as f64 / 1e3, raw.p99_ns as f64 / 1e3);
        let (pp50, pp99) = p.map_or((f64::NAN, f64::NAN), |p| (p.p50, p.p99));
        let _ = writeln!(
            t,
            "{:<8} | {rp50:8.2} / {rp99:8.2} | {pp50:8.2} / {pp99:8.2} | {:5.2} / {:5.2}",
            w.name(),
            pp50 / rp50,
            pp99 / rp99
        );
        // The same hand-over again with the controller's tick profiled (one clock read per
        // phase): where the controller's part of the round trip goes; the rest is the two
        // wake-ups, the plant's receive, RK4 step and publish.
        let prof = armctl_run(
            scenario,
            &format!("ipc-{}-profile", w.name()),
            &[
                "--lockstep",
                "--wait",
                w.name(),
                "--duration",
                &duration.to_string(),
                "--profile",
            ],
        )?;
        let phases = prof.timing.tick_phases_us.clone().unwrap_or_default();
        let mut ctl_p50 = 0.0;
        let mut cols = String::new();
        for (name, m) in [
            ("receive", &phases.receive_us),
            ("validate", &phases.validate_us),
            ("law", &phases.law_us),
            ("guard", &phases.guard_us),
            ("publish+notify", &phases.publish_us),
        ] {
            if let Some(m) = m {
                ctl_p50 += m.p50;
                let _ = write!(cols, " {name} {:.3},", m.p50);
            }
        }
        let rt50 = prof
            .timing
            .plant_sensor_to_actuation_us
            .as_ref()
            .map_or(f64::NAN, |p| p.p50);
        let _ = writeln!(
            t,
            "         profiled p50 [us]:{cols} controller {ctl_p50:.3} of a {rt50:.2} round trip; the rest (wake-ups, plant) {:.2}",
            rt50 - ctl_p50
        );
        rows.push(json!({
            "strategy": w.name(),
            "raw_round_trip": raw.to_json(),
            "project_round_trip_us": us(p),
            "ratio_p50": pp50 / rp50,
            "ratio_p99": pp99 / rp99,
            "profiled": {
                "round_trip_us": us(prof.timing.plant_sensor_to_actuation_us.as_ref()),
                "tick_phases_us": phases,
                "controller_p50_us": ctl_p50,
            },
        }));
    }
    Ok((
        t,
        json!({ "bench": "ipc", "scenario": scenario.display().to_string(), "rows": rows }),
    ))
}

/// A loop that does nothing but wait for its deadlines, with the controller's real-time
/// settings and wait strategy: the OS floor.
fn bare_loop(s: &scenario::Scenario, seconds: f64, wait: WaitStrategy) -> Result<(Histogram, Histogram, u64), String> {
    let rt = s.realtime.clone();
    let period = s.period_ns();
    std::thread::spawn(move || {
        let _report = transport::rt::apply_to_current_thread(&transport::rt::RtRequest {
            fifo_priority: rt.fifo_priority,
            cpus: rt.cpu_affinity.clone(),
            lock_memory: false,
        });
        let (mut late, mut per, mut missed) = (Histogram::new(), Histogram::new(), 0u64);
        let start = now_ns();
        let end = start + (seconds * 1e9) as u64;
        let mut sched = Schedule::starting_at(start + period, period);
        let mut prev = None;
        loop {
            let w = sched.wait_with(wait);
            if w.now_ns >= end {
                break;
            }
            missed += w.missed;
            late.record(w.now_ns.saturating_sub(w.deadline_ns));
            if let Some(p) = prev {
                per.record(w.now_ns - p);
            }
            prev = Some(w.now_ns);
        }
        (late, per, missed)
    })
    .join()
    .map_err(|_| "bare loop thread panicked".to_string())
}

fn pct(h: &Histogram) -> MicrosSummary {
    let p = h.percentiles();
    MicrosSummary::from_ns(p.count, p.mean, [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max])
}

/// Bare loop and full loop alternated `rounds` times.
pub fn bench_loop(scenario: &Path, seconds: f64, rounds: u32, wait: WaitStrategy) -> Result<(String, Value), String> {
    let s = scenario::load(scenario).map_err(|e| e.to_string())?;
    let mut t = String::from("round | loop | lateness p50 / p99 / p99.9 / max [us] | period p99 / max [us] | missed\n");
    let mut rows = Vec::new();
    let (mut bare_all, mut full_p99) = (Histogram::new(), Vec::new());
    for r in 0..rounds {
        let (late, per, missed) = bare_loop(&s, seconds, wait)?;
        let b = pct(&late);
        let bp = pct(&per);
        let _ = writeln!(
            t,
            "{r:5} | bare | {:7.1} / {:7.1} / {:7.1} / {:8.1} | {:7.1} / {:8.1} | {missed}",
            b.p50, b.p99, b.p999, b.max, bp.p99, bp.max
        );
        bare_all.merge(&late);
        let sm = armctl_run(
            scenario,
            &format!("loop-{r}"),
            &["--duration", &seconds.to_string(), "--wait", wait.name()],
        )?;
        let (l, p) = (&sm.timing.lateness_us, &sm.timing.period_us);
        let _ = writeln!(
            t,
            "{r:5} | full | {:7.1} / {:7.1} / {:7.1} / {:8.1} | {:7.1} / {:8.1} | {}",
            l.p50, l.p99, l.p999, l.max, p.p99, p.max, sm.missed_ticks
        );
        full_p99.push(l.p99);
        rows.push(json!({
            "round": r,
            "bare": { "lateness_us": us(Some(&b)), "period_us": us(Some(&bp)), "missed": missed },
            "full": { "lateness_us": us(Some(l)), "period_us": us(Some(p)), "missed": sm.missed_ticks, "stalls": sm.stalls },
            "ratio_p99": l.p99 / b.p99,
        }));
    }
    full_p99.sort_by(f64::total_cmp);
    let bare_p99 = bare_all.percentiles().p99 as f64 / 1e3;
    let median_full = full_p99.get(full_p99.len() / 2).copied().unwrap_or(f64::NAN);
    let _ = writeln!(
        t,
        "lateness p99: bare (all rounds) {bare_p99:.1} us, full (median round) {median_full:.1} us, ratio {:.2}",
        median_full / bare_p99
    );
    let v = json!({
        "bench": "loop", "scenario": scenario.display().to_string(), "seconds": seconds, "wait": wait.name(),
        "rounds": rows, "bare_p99_us": bare_p99, "full_p99_us_median": median_full, "ratio_p99": median_full / bare_p99,
    });
    Ok((t, v))
}

/// Simulated seconds per wall second, `runs` times per strategy.
pub fn lockstep(strategies: &[WaitStrategy], runs: u32, scenario: &Path) -> Result<(String, Value), String> {
    let mut t = String::from("strategy | simulated s per wall s: min / median / max\n");
    let mut rows = Vec::new();
    for &w in strategies {
        let mut speeds = Vec::new();
        for k in 0..runs {
            let sm = armctl_run(
                scenario,
                &format!("ls-{}-{k}", w.name()),
                &["--lockstep", "--wait", w.name()],
            )?;
            speeds.push(sm.speed_vs_realtime);
        }
        speeds.sort_by(f64::total_cmp);
        let (lo, med, hi) = (speeds[0], speeds[speeds.len() / 2], speeds[speeds.len() - 1]);
        let _ = writeln!(t, "{:<8} | {lo:7.1} / {med:7.1} / {hi:7.1}", w.name());
        rows.push(json!({ "strategy": w.name(), "speeds": speeds, "median": med }));
    }
    Ok((
        t,
        json!({ "bench": "lockstep", "scenario": scenario.display().to_string(), "rows": rows }),
    ))
}

/// What the "with" half of an alternated comparison ([`alternated`]) runs beside the loop.
pub(super) trait Companion {
    /// Its column and JSON key, e.g. `recorder`.
    fn name(&self) -> &'static str;
    /// The one count it reports per run and its JSON key, e.g. `lost`.
    fn count_name(&self) -> &'static str;
    /// `armctl run scenario args...` with the companion attached: the summary and the count.
    fn run_with(&mut self, scenario: &Path, tag: &str, args: &[&str]) -> Result<(Summary, u64), String>;
}

/// `armctl run --record-out`: the recorder as a companion; its count is the messages it lost.
struct Recorder;

impl Companion for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn count_name(&self) -> &'static str {
        "lost"
    }
    fn run_with(&mut self, scenario: &Path, tag: &str, args: &[&str]) -> Result<(Summary, u64), String> {
        let file = std::env::temp_dir().join(format!("armctl-bench-{}-{tag}.mcap", std::process::id()));
        let file_s = file.display().to_string();
        let mut args = args.to_vec();
        args.extend(["--record-out", &file_s]);
        let (sm, stdout) = armctl_run_with_stdout(scenario, tag, &args)?;
        let _ = std::fs::remove_file(&file);
        // "recording: FILE (N messages, lost L)"
        let lost = stdout
            .lines()
            .find(|l| l.starts_with("recording: "))
            .and_then(|l| l.rsplit("lost ").next())
            .and_then(|x| x.trim_end_matches(')').parse::<u64>().ok())
            .ok_or("armctl run --record printed no recording line")?;
        Ok((sm, lost))
    }
}

/// The full loop without and with `armctl record` attached (`armctl run --record`).
pub fn bench_loop_recorder(
    scenario: &Path,
    seconds: f64,
    rounds: u32,
    wait: WaitStrategy,
) -> Result<(String, Value), String> {
    alternated(scenario, seconds, rounds, wait, &mut Recorder)
}

/// The full loop without and with a companion, alternated (the order flips every round, so a
/// drift of the machine's load favours neither); lateness and compute p99 of each, and their
/// ratios (goal <= 1.05).
pub(super) fn alternated(
    scenario: &Path,
    seconds: f64,
    rounds: u32,
    wait: WaitStrategy,
    companion: &mut dyn Companion,
) -> Result<(String, Value), String> {
    let (name, count_name) = (companion.name(), companion.count_name());
    let mut t =
        format!("round | {name:>8} | lateness p50 / p99 / max [us] | compute p50 / p99 [us] | missed | {count_name}\n");
    let mut rows = Vec::new();
    let (mut late, mut comp) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    let mut count_total = 0u64;
    for r in 0..rounds {
        let order = if r % 2 == 0 { [false, true] } else { [true, false] };
        for with in order {
            let secs = seconds.to_string();
            let args = ["--duration", &secs, "--wait", wait.name()];
            let tag = format!("loop-{}-{r}-{}", &name[..3], with as u8);
            let (sm, count) = if with {
                let (sm, n) = companion.run_with(scenario, &tag, &args)?;
                (sm, Some(n))
            } else {
                (armctl_run(scenario, &tag, &args)?, None)
            };
            count_total += count.unwrap_or(0);
            let (l, c) = (&sm.timing.lateness_us, &sm.timing.compute_us);
            let k = with as usize;
            late[k].push(l.p99);
            comp[k].push(c.p99);
            let _ = writeln!(
                t,
                "{r:5} | {:>8} | {:6.1} / {:7.1} / {:8.1} | {:6.1} / {:7.1} | {:6} | {}",
                if with { "attached" } else { "none" },
                l.p50,
                l.p99,
                l.max,
                c.p50,
                c.p99,
                sm.missed_ticks,
                count.map_or("-".to_string(), |n| n.to_string())
            );
            rows.push(json!({
                "round": r, name: with, "lateness_us": us(Some(l)), "compute_us": us(Some(c)),
                "missed": sm.missed_ticks, count_name: count,
            }));
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let (l0, l1) = (median(&mut late[0]), median(&mut late[1]));
    let (c0, c1) = (median(&mut comp[0]), median(&mut comp[1]));
    let _ = writeln!(
        t,
        "median p99 without / with the {name}: lateness {l0:.1} / {l1:.1} us (ratio {:.2}), compute {c0:.1} / {c1:.1} us (ratio {:.2}); {name} {count_name} {count_total} messages (goal: ratios <= 1.05, 0 {count_name})",
        l1 / l0,
        c1 / c0
    );
    let v = json!({
        "bench": format!("loop-{name}"), "scenario": scenario.display().to_string(), "seconds": seconds, "wait": wait.name(),
        "rounds": rows, "lateness_p99_us": {"without": l0, "with": l1, "ratio": l1 / l0},
        "compute_p99_us": {"without": c0, "with": c1, "ratio": c1 / c0}, count_name: count_total,
    });
    Ok((t, v))
}

//! `armctl bench tick`: the real-time tick's critical path (wake-up -> torque handed to
//! iceoryx2) of the full controller, phase by phase (`--profile`), against a bare loop that only
//! receives the newest state and publishes a command, with the same clock, real-time settings,
//! wait and allocator pool, against the same plant-sim-node: alternated rounds, one run.

use super::runs::armctl_run;
use super::us;
use arm_core::stats::Histogram;
use msgs::{names, JointState, TorqueCommand};
use records::{MicrosSummary, Summary, TickPhases};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use transport::clock::{now_ns, Schedule, WaitStrategy};
use transport::ipc::Endpoint;

/// The bare loop's figures: wake-up -> command sent, and the ticks that found no new state.
struct Bare {
    compute: Histogram,
    ticks: u64,
    stale: u64,
    preflight: String,
}

/// plant-sim-node in real time on its own instance, for `seconds` plus start-up slack; killed on
/// drop if it is still running.
struct Plant(Child);

impl Drop for Plant {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_plant(
    scenario: &Path,
    s: &scenario::Scenario,
    inst: &str,
    seconds: f64,
    wait: WaitStrategy,
) -> Result<Plant, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl: {e}"))?;
    let mut c = Command::new(exe);
    c.arg(crate::launch::PLANT);
    match &s.plant_file {
        Some(f) => c.arg("--plant").arg(f),
        None => c.arg("--config").arg(scenario),
    };
    c.args(["--instance", inst, "--wait", wait.name(), "--duration"])
        .arg((seconds + 5.0).to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c.spawn()
        .map(Plant)
        .map_err(|e| format!("cannot start plant-sim-node: {e}"))
}

/// Receive the newest state, publish a zero-torque command answering it: what every tick must
/// do at least. Same thread settings as the controller's loop (scenario's `[realtime]`), same
/// phase after the plant's stamp, the real-time allocator pool registered.
fn bare(scenario: &Path, s: &scenario::Scenario, seconds: f64, wait: WaitStrategy, tag: &str) -> Result<Bare, String> {
    let inst = format!("bench-{}-{tag}", std::process::id());
    let _plant = start_plant(scenario, s, &inst, seconds, wait)?;
    let (rt, period, dof) = (s.realtime.clone(), s.period_ns(), s.dof());
    let phase = (s.realtime.phase_after_state_s * 1e9) as u64 % period;
    std::thread::spawn(move || -> Result<Bare, String> {
        let e = |e: anyhow::Error| format!("bare loop: {e:#}");
        let ep = Endpoint::new(&inst, "controller").map_err(e)?;
        let state = ep.subscriber::<JointState>(names::JOINT_STATE).map_err(e)?;
        let command = ep.publisher::<TorqueCommand>(names::TORQUE_COMMAND).map_err(e)?;
        // The first state: the plant is up.
        let t0 = Instant::now();
        let first = loop {
            if let Some(js) = state.latest().map_err(e)? {
                break js;
            }
            if t0.elapsed() > Duration::from_secs(20) {
                return Err("bare loop: plant-sim-node sent no joint state in 20 s".into());
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let preflight = transport::rt::apply_to_current_thread(&transport::rt::RtRequest {
            fifo_priority: rt.fifo_priority,
            cpus: rt.cpu_affinity.clone(),
            lock_memory: rt.lock_memory,
        })
        .line();
        let pool = transport::rt_alloc::register_loop();
        let mut next = first.stamp_ns + phase;
        while next <= now_ns() {
            next += period;
        }
        let mut sched = Schedule::starting_at(next, period);
        let end = now_ns() + (seconds * 1e9) as u64;
        let (mut compute, mut ticks, mut stale, mut seq) = (Histogram::new(), 0, 0, 0);
        let mut last: Option<JointState> = None;
        loop {
            let w = sched.wait_with(wait);
            if w.now_ns >= end {
                break;
            }
            let fresh = state.latest().map_err(e)?;
            stale += u64::from(fresh.is_none());
            let Some(js) = fresh.or(last) else { continue };
            last = Some(js);
            command
                .send(TorqueCommand {
                    seq,
                    stamp_ns: now_ns(),
                    state_seq: js.seq,
                    state_stamp_ns: js.stamp_ns,
                    dof: dof as u32,
                    ..Default::default()
                })
                .map_err(e)?;
            compute.record(now_ns().saturating_sub(w.now_ns));
            command.notify().map_err(e)?;
            seq += 1;
            ticks += 1;
        }
        drop(pool);
        Ok(Bare {
            compute,
            ticks,
            stale,
            preflight,
        })
    })
    .join()
    .map_err(|_| "bare loop thread panicked".to_string())?
}

fn pct(h: &Histogram) -> MicrosSummary {
    let p = h.percentiles();
    MicrosSummary::from_ns(p.count, p.mean, [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max])
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The phases in tick order, with their names.
fn phases(p: &TickPhases) -> [(&'static str, Option<&MicrosSummary>); 7] {
    [
        ("receive", p.receive_us.as_ref()),
        ("validate", p.validate_us.as_ref()),
        ("law", p.law_us.as_ref()),
        ("guard", p.guard_us.as_ref()),
        ("publish", p.publish_us.as_ref()),
        ("notify", p.notify_us.as_ref()),
        ("after", p.after_us.as_ref()),
    ]
}

/// Bare and full loop alternated `rounds` times.
pub fn run(scenario: &Path, seconds: f64, rounds: u32, wait: WaitStrategy) -> Result<(String, Value), String> {
    let s = scenario::load(scenario).map_err(|e| e.to_string())?;
    let mut t = String::from("round | loop | wake-up -> torque sent p50 / p99 / p99.9 [us] | ticks | stale\n");
    let (mut rows, mut bare_p, mut full_p) = (Vec::new(), [Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    let mut full_runs: Vec<Summary> = Vec::new();
    let mut preflight = [String::new(), String::new()];
    for r in 0..rounds.max(1) {
        let b = bare(scenario, &s, seconds, wait, &format!("tick-bare-{r}"))?;
        let bc = pct(&b.compute);
        let _ = writeln!(
            t,
            "{r:5} | bare | {:6.2} / {:6.2} / {:7.2} | {} | {}",
            bc.p50, bc.p99, bc.p999, b.ticks, b.stale
        );
        let sm = armctl_run(
            scenario,
            &format!("tick-full-{r}"),
            &["--duration", &seconds.to_string(), "--wait", wait.name(), "--profile"],
        )?;
        let c = &sm.timing.compute_us;
        let _ = writeln!(
            t,
            "{r:5} | full | {:6.2} / {:6.2} / {:7.2} | {} | {}",
            c.p50, c.p99, c.p999, sm.ticks, sm.stale_ticks
        );
        if r == 0 {
            preflight = [b.preflight.clone(), sm.preflight.line()];
        }
        bare_p[0].push(bc.p50);
        bare_p[1].push(bc.p99);
        full_p[0].push(c.p50);
        full_p[1].push(c.p99);
        rows.push(json!({
            "round": r,
            "bare": { "compute_us": us(Some(&bc)), "ticks": b.ticks, "stale": b.stale, "preflight": b.preflight },
            "full": { "compute_us": us(Some(c)), "ticks": sm.ticks, "stale": sm.stale_ticks, "missed": sm.missed_ticks,
                      "tick_phases_us": sm.timing.tick_phases_us, "preflight": sm.preflight.line() },
        }));
        full_runs.push(sm);
    }
    let [b50, b99] = bare_p.map(median);
    let [f50, f99] = full_p.map(median);
    let _ = writeln!(
        t,
        "median round: bare {b50:.2} / {b99:.2} us, full {f50:.2} / {f99:.2} us (p50 / p99), ratio {:.2} / {:.2}",
        f50 / b50,
        f99 / b99
    );
    let _ = writeln!(t, "bare {}\nfull {}", preflight[0], preflight[1]);
    // The phases of the full round whose p50 is the median's.
    let mid = full_runs.iter().min_by(|a, b| {
        (a.timing.compute_us.p50 - f50)
            .abs()
            .total_cmp(&(b.timing.compute_us.p50 - f50).abs())
    });
    if let Some(p) = mid.and_then(|m| m.timing.tick_phases_us.as_ref()) {
        let _ = writeln!(t, "phase    | p50 [us] | p99 [us]   (full loop, median round)");
        for (name, m) in phases(p) {
            if let Some(m) = m {
                let _ = writeln!(t, "{name:<8} | {:8.3} | {:8.3}", m.p50, m.p99);
            }
        }
    }
    let v = json!({
        "bench": "tick", "scenario": scenario.display().to_string(), "seconds": seconds, "wait": wait.name(),
        "rounds": rows,
        "median": { "bare_p50_us": b50, "bare_p99_us": b99, "full_p50_us": f50, "full_p99_us": f99,
                    "ratio_p50": f50 / b50, "ratio_p99": f99 / b99 },
    });
    Ok((t, v))
}

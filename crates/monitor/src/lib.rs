//! monitor: attaches to a run at any time and prints a compact live view of the controller's
//! estimates, tracking error and loop timing. It only subscribes; the controller's publishers
//! never wait for it (safe overflow), so attaching or detaching cannot disturb the loop.

use anyhow::Result;
use arm_core::law::LawId;
use clap::Parser;
use msgs::{names, status_flags, ControllerStatus, LatencySummary, LoopTiming, PlantTiming};
use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use transport::ipc::Endpoint;
use transport::process::{init_logging, StopFlag, EXIT_OK, EXIT_RUNTIME};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "monitor",
    about = "Live view of an armctl run: estimates, tracking error, loop timing"
)]
pub struct Args {
    /// Instance to attach to.
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Print a line at most this often, ms.
    #[arg(long, default_value_t = 500)]
    pub interval_ms: u64,
    /// Exit after the controller reports that its run finished.
    #[arg(long)]
    pub exit_when_finished: bool,
}

pub fn main() -> ExitCode {
    main_with(std::env::args_os())
}

/// Entry point with an explicit command line (the first item is the program name); `armctl`
/// runs the node this way in a process of its own.
pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    init_logging("monitor");
    let stop = match StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("monitor: {e}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    match run(&args, &stop) {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(e) => {
            eprintln!("monitor: {e:#}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

fn run(args: &Args, stop: &StopFlag) -> Result<()> {
    let ep = Endpoint::new(&args.instance, &format!("monitor-{}", std::process::id()))?;
    let status = ep.subscriber::<ControllerStatus>(names::CONTROLLER_STATUS)?;
    let timing = ep.subscriber::<LoopTiming>(names::LOOP_TIMING)?;
    let plant = ep.subscriber::<PlantTiming>(names::PLANT_TIMING)?;
    let interval = Duration::from_millis(args.interval_ms.max(10));
    let (mut last_status, mut last_timing, mut last_plant) = (None, None, None);
    let mut fresh = false;
    let mut last_print = Instant::now() - interval;
    println!("[monitor {}] attached; waiting for the controller", args.instance);
    while !stop.is_set() {
        if let Some(s) = status.latest()? {
            last_status = Some(s);
            fresh = true;
        }
        if let Some(t) = timing.latest()? {
            last_timing = Some(t);
        }
        if let Some(p) = plant.latest()? {
            last_plant = Some(p);
        }
        let finished = last_status.is_some_and(|s: ControllerStatus| s.flags & status_flags::FINISHED != 0);
        if fresh && (last_print.elapsed() >= interval || finished) {
            if let Some(s) = &last_status {
                println!(
                    "{}",
                    render(&args.instance, s, last_timing.as_ref(), last_plant.as_ref())
                );
            }
            fresh = false;
            last_print = Instant::now();
        }
        if finished && args.exit_when_finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn lat(l: &LatencySummary) -> String {
    format!("{:.0}/{:.0}/{:.0}", us(l.p50_ns), us(l.p99_ns), us(l.max_ns))
}

/// Estimates shown one by one on a line; beyond them, their count and the norm of all.
pub const SHOWN_ESTIMATES: usize = 8;

/// One line of the live view.
pub fn render(instance: &str, s: &ControllerStatus, t: Option<&LoopTiming>, p: Option<&PlantTiming>) -> String {
    let dof = (s.dof as usize).min(msgs::MAX_DOF);
    let law = LawId::from_u32(s.law_id).map_or("unknown law", |l| l.name());
    let e_max = s.q_err[..dof].iter().fold(0.0f64, |m, e| m.max(e.abs()));
    // A task-space law reports x~ (m, or rad for an angle) in q_err.
    let task = LawId::from_u32(s.law_id).is_some_and(|l| l.is_task_space());
    let (err, unit) = if task { ("|x~|max", "m|rad") } else { ("|q~|max", "rad") };
    let mut line = format!("[monitor {instance}] t={:8.3} s {law} {err}={e_max:.2e} {unit}", s.t);
    let n = (s.n_estimates as usize).min(msgs::MAX_PARAMS);
    if n > 0 {
        // A 7-DOF arm adapts tens of parameters: a line shows the first few and the norm
        // (all of them are in the status and the trace).
        line.push_str(" theta^=[");
        for (i, v) in s.theta_hat[..n.min(SHOWN_ESTIMATES)].iter().enumerate() {
            let _ = write!(line, "{}{v:.4}", if i > 0 { ", " } else { "" });
        }
        if n > SHOWN_ESTIMATES {
            let norm = s.theta_hat[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
            let _ = write!(line, ", ... {} more; norm {norm:.4}", n - SHOWN_ESTIMATES);
        }
        line.push(']');
    }
    if let Some(t) = t {
        if t.lockstep != 0 {
            let _ = write!(
                line,
                " lockstep compute p50/p99/max={} us ticks={}",
                lat(&t.compute),
                t.ticks
            );
        } else {
            let _ = write!(
                line,
                " late p50/p99/max={} us compute p99={:.1} us age p99={:.0} us ticks={} missed={} stale={}",
                lat(&t.lateness),
                us(t.compute.p99_ns),
                us(t.state_age.p99_ns),
                t.ticks,
                t.missed_ticks,
                t.stale_ticks
            );
        }
    }
    if let Some(p) = p {
        let _ = write!(
            line,
            " sensor-to-actuation p50/p99={:.0}/{:.0} us",
            us(p.sensor_to_actuation.p50_ns),
            us(p.sensor_to_actuation.p99_ns)
        );
    }
    if s.flags & status_flags::SAFE_STATE != 0 {
        let why = arm_core::safety::SafeReason::from_wire(s.safe_reason).map_or("unknown reason", |r| r.name());
        let _ = write!(line, " [SAFE: {why}]");
    }
    if s.flags & status_flags::STALE_STATE != 0 {
        line.push_str(" [stale state]");
    }
    if s.flags & status_flags::TORQUE_CLIPPED != 0 {
        line.push_str(" [torque clipped]");
    }
    if s.flags & status_flags::FINISHED != 0 {
        line.push_str(" [finished]");
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_shows_law_error_estimates_and_timing() {
        let mut s = ControllerStatus {
            t: 3.25,
            law_id: LawId::SlotineLi as u32,
            dof: 2,
            n_estimates: 2,
            ..Default::default()
        };
        s.q_err[..2].copy_from_slice(&[1e-3, -4e-3]);
        s.theta_hat[..2].copy_from_slice(&[0.8, 2.3]);
        let mut t = LoopTiming {
            ticks: 3250,
            missed_ticks: 7,
            ..Default::default()
        };
        t.lateness = LatencySummary {
            p50_ns: 12_000,
            p99_ns: 48_000,
            max_ns: 310_000,
            ..Default::default()
        };
        let mut p = PlantTiming::default();
        p.sensor_to_actuation.p99_ns = 1_100_000;
        let line = render("x", &s, Some(&t), Some(&p));
        for want in [
            "t=   3.250 s",
            "slotine_li",
            "|q~|max=4.00e-3",
            "theta^=[0.8000, 2.3000]",
            "late p50/p99/max=12/48/310 us",
            "missed=7",
            "sensor-to-actuation p50/p99=0/1100 us",
        ] {
            assert!(line.contains(want), "{want:?} not in {line:?}");
        }
        s.flags = status_flags::SAFE_STATE | status_flags::STALE_STATE;
        s.safe_reason = arm_core::safety::SafeReason::PlantChanged as u32;
        let line = render("x", &s, Some(&t), None);
        assert!(
            line.contains("[SAFE: plant changed its announcement] [stale state]"),
            "{line}"
        );
        s.flags = status_flags::FINISHED;
        t.lockstep = 1;
        let line = render("x", &s, Some(&t), None);
        assert!(
            line.contains("lockstep") && line.ends_with("[finished]") && !line.contains("late "),
            "{line}"
        );
    }
}

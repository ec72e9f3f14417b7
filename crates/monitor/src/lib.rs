//! monitor: attaches to a run at any time and prints a compact live view of the controller's
//! estimates, tracking error and loop timing. It reads a [`Source`] with
//! [`Interest::LOW_RATE`]: this host's shared memory (`transport::source::Local`) or, with
//! `--zenoh`, the instance's gateway on another host. It only subscribes, never to the 1 kHz
//! streams, and the controller's publishers never wait for it (safe overflow), so attaching or
//! detaching cannot disturb the loop.

use anyhow::Result;
use arm_core::law::LawId;
use clap::Parser;
use msgs::{status_flags, ControllerStatus, LatencySummary, LoopTiming, PlantTiming};
use recording::{Interest, Presence, Source, Wire};
use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::{Duration, Instant};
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
    /// Stop waiting for a controller after this long, s: at attach, after a run finished, or
    /// when the controller went silent and its node is gone (exit 1; 0 after a finished run).
    #[arg(long, default_value_t = 10.0, value_parser = transport::process::positive_seconds)]
    pub timeout: f64,
    /// Scenario to take the estimates' names from when the instance's registry entry has none.
    // Its own id: `--zenoh-config`'s field is `config` too.
    #[arg(long = "config", id = "scenario_config", value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
    /// Watch an instance on another host through its zenoh gateway (`armctl gateway`).
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
}

/// How often the source is read when nothing arrived (the status rate is 10-100 Hz).
const POLL: Duration = Duration::from_millis(20);

/// The source the options name, attached.
fn source(args: &Args) -> Result<Box<dyn Source>> {
    let mut src: Box<dyn Source> = if args.zenoh.given() {
        Box::new(remote::source::RemoteSource::new(
            &args.zenoh,
            &args.instance,
            Interest::LOW_RATE,
        )?)
    } else {
        let role = format!("monitor-{}", std::process::id());
        Box::new(transport::source::Local::new(&args.instance, Interest::LOW_RATE).with_role(&role))
    };
    src.attach()?;
    Ok(src)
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

/// Why the monitor stopped waiting (the line it ends with).
#[derive(Debug)]
enum Waited {
    /// No controller ever spoke, or the one that did vanished without finishing.
    Silent(String),
    /// A run finished and no new one came.
    Done(String),
}

fn run(args: &Args, stop: &StopFlag) -> Result<()> {
    let inst = &args.instance;
    let mut src = source(args)?;
    let interval = Duration::from_millis(args.interval_ms.max(10));
    let timeout = Duration::from_secs_f64(args.timeout);
    let (mut last_status, mut last_timing, mut last_plant) = (None, None, None);
    let mut fresh = false;
    let mut last_print = Instant::now() - interval;
    let mut names = EstimateNames::new(args.config.as_deref());
    let up = peers(src.as_mut());
    if up.is_empty() {
        println!(
            "[monitor {inst}] attached; instance {inst} is empty (no controller or plant node); waiting up to {} s",
            args.timeout
        );
    } else {
        println!(
            "[monitor {inst}] attached ({} up); waiting up to {} s for the controller",
            up.join(", "),
            args.timeout
        );
    }
    // When the monitor last heard a status, or began to wait for one.
    let mut heard = Instant::now();
    let mut finished_seen = false;
    let mut next_check = Instant::now() + timeout;
    while !stop.is_set() {
        // The newest of each: a line shows the present, not the backlog.
        let (mut s_new, mut t_new, mut p_new) = (None, None, None);
        let got = src.drain(&mut |m| match m.wire {
            Wire::ControllerStatus(s) => s_new = Some(s),
            Wire::LoopTiming(t) => t_new = Some(t),
            Wire::PlantTiming(p) => p_new = Some(p),
            _ => {}
        })?;
        if let Some(s) = s_new {
            last_status = Some(s);
            fresh = true;
            heard = Instant::now();
            finished_seen = s.flags & status_flags::FINISHED != 0;
        }
        if t_new.is_some() {
            last_timing = t_new;
        }
        if p_new.is_some() {
            last_plant = p_new;
        }
        let finished = last_status.is_some_and(|s: ControllerStatus| s.flags & status_flags::FINISHED != 0);
        if fresh && (last_print.elapsed() >= interval || finished) {
            if let Some(s) = &last_status {
                let n = names.get(src.as_mut(), s.n_estimates as usize);
                println!(
                    "{}",
                    render_named(inst, s, n, last_timing.as_ref(), last_plant.as_ref())
                );
            }
            fresh = false;
            last_print = Instant::now();
        }
        if finished && args.exit_when_finished {
            break;
        }
        // Silent for the whole timeout: look whether a controller is there at all (a node
        // listing, so only then). One that is up but has not spoken yet (its handshake, its
        // own peer timeout) is waited for.
        if heard.elapsed() >= timeout && Instant::now() >= next_check {
            next_check = Instant::now() + interval;
            if src.presence("controller") != Presence::Alive {
                let why = match (&last_status, finished_seen) {
                    (None, _) => Waited::Silent(format!(
                        "no controller on instance {inst} within {} s ({})",
                        args.timeout,
                        match peers(src.as_mut()).as_slice() {
                            [] => "the instance is empty: no controller or plant node".to_string(),
                            p => format!("only {} up", p.join(", ")),
                        }
                    )),
                    (Some(_), true) => Waited::Done(format!(
                        "[monitor {inst}] run finished; no new controller within {} s",
                        args.timeout
                    )),
                    (Some(_), false) => Waited::Silent(format!(
                        "the controller of instance {inst} went silent without finishing and its node is gone ({} s)",
                        args.timeout
                    )),
                };
                return match why {
                    Waited::Done(line) => {
                        println!("{line}");
                        Ok(())
                    }
                    Waited::Silent(line) => Err(anyhow::anyhow!(line)),
                };
            }
        }
        if got == 0 {
            std::thread::sleep(POLL);
        }
    }
    Ok(())
}

/// The instance's controller and plant nodes that are alive (`controller`, `plant`).
fn peers(src: &mut dyn Source) -> Vec<String> {
    ["controller", "plant"]
        .into_iter()
        .filter(|r| src.presence(r) == Presence::Alive)
        .map(String::from)
        .collect()
}

/// The estimates' names: the instance's registry entry (written by its controller), else the
/// scenario given with `--config`, else `theta1`, `theta2`, ...
struct EstimateNames {
    scenario: Vec<String>,
    names: Vec<String>,
    from_registry: bool,
}

impl EstimateNames {
    fn new(config: Option<&std::path::Path>) -> Self {
        let scenario = config
            .and_then(|c| scenario::load(c).ok())
            .map(|s| scenario_estimate_names(&s))
            .unwrap_or_default();
        Self {
            scenario,
            names: Vec::new(),
            from_registry: false,
        }
    }

    fn get(&mut self, src: &mut dyn Source, n: usize) -> &[String] {
        // The registry entry may come after the first status: read it until it is there (at
        // most once per printed line).
        if !self.from_registry {
            if let Some(info) = src.info().filter(|i| !i.param_names.is_empty()) {
                self.names = info.param_names;
                self.from_registry = true;
            }
        }
        if self.names.len() != n && !self.from_registry {
            self.names = if self.scenario.len() == n {
                self.scenario.clone()
            } else {
                (1..=n).map(|k| format!("theta{k}")).collect()
            };
        }
        &self.names
    }
}

/// What the controller of scenario `s` names its estimates: the law's own quantities for an
/// adaptive law with such, else the model's parameters.
fn scenario_estimate_names(s: &scenario::Scenario) -> Vec<String> {
    match s.controller_law() {
        Ok(law) if !law.estimates().is_empty() => law.estimate_names().iter().map(|n| n.to_string()).collect(),
        _ => arm_core::model::ArmModel::param_names(&s.controller_model())
            .iter()
            .map(|n| n.to_string())
            .collect(),
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn lat(l: &LatencySummary) -> String {
    format!("{:.0}/{:.0}/{:.0}", us(l.p50_ns), us(l.p99_ns), us(l.max_ns))
}

/// Estimates shown one by one on a line; beyond them, their count and the norm of all.
pub const SHOWN_ESTIMATES: usize = 8;

/// One line of the live view, estimates unnamed.
pub fn render(instance: &str, s: &ControllerStatus, t: Option<&LoopTiming>, p: Option<&PlantTiming>) -> String {
    render_named(instance, s, &[], t, p)
}

/// One line of the live view; estimate k shown as `names[k]=value` where a name is given.
pub fn render_named(
    instance: &str,
    s: &ControllerStatus,
    names: &[String],
    t: Option<&LoopTiming>,
    p: Option<&PlantTiming>,
) -> String {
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
            let sep = if i > 0 { ", " } else { "" };
            match names.get(i) {
                Some(name) => write!(line, "{sep}{name}={v:.4}"),
                None => write!(line, "{sep}{v:.4}"),
            }
            .unwrap_or(());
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
    fn the_command_line_is_consistent_with_the_zenoh_options() {
        use clap::CommandFactory;
        Args::command().debug_assert();
        let a = Args::try_parse_from(["monitor", "--config", "s.toml", "--zenoh-config", "z.json5"]).unwrap();
        assert_eq!(a.config.as_deref(), Some(std::path::Path::new("s.toml")));
        assert_eq!(a.zenoh.config.as_deref(), Some(std::path::Path::new("z.json5")));
        assert!(a.zenoh.given());
        assert!(!Args::try_parse_from(["monitor"]).unwrap().zenoh.given());
    }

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
        let named = render_named("x", &s, &["m1".into(), "m2".into()], Some(&t), None);
        assert!(named.contains("theta^=[m1=0.8000, m2=2.3000]"), "{named}");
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

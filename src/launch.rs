//! `armctl run`: the three processes of a run, started, watched and stopped together.

use crate::report;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Run length in seconds (overrides run.duration_s).
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Lockstep: deterministic and faster than real time (simulated time).
    #[arg(long)]
    pub lockstep: bool,
    /// Run directory for trace.csv and summary.json [default: out/<scenario>-<mode>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instance name [default: a fresh one per run].
    #[arg(long)]
    pub instance: Option<String>,
    /// How both nodes wait: for their deadlines (real time) or for each other (lockstep):
    /// block (sleep), spin or hybrid. Spinning is opt-in: it keeps a core busy per node.
    #[arg(long, default_value = "block", value_parser = ["block", "sleep", "spin", "hybrid"])]
    pub wait: String,
    /// Real time: what paces the controller, timer or plant [default: the scenario's].
    #[arg(long, value_parser = ["timer", "plant"])]
    pub clock: Option<String>,
    /// Do not start the monitor.
    #[arg(long)]
    pub no_monitor: bool,
    /// What stands in for the arm: `sim` (plant-sim-node), `udp` (udp-sim-device behind
    /// udp-bridge over loopback) or `skeleton` (bridge-skeleton, link1 scenarios). The
    /// controller is the same in every case; udp and skeleton run in real time only.
    #[arg(long, default_value = "sim", value_parser = ["sim", "udp", "skeleton"])]
    pub plant: String,
    /// The controller gives up (lockstep: ends with an error and its summary) after this long
    /// without a joint state, s [default: the controller's, 30].
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub peer_timeout: Option<f64>,
    /// Record every message of the run into an MCAP file (`armctl record`, started before the
    /// plant and controller, stopped last).
    #[arg(long)]
    pub record: bool,
    /// The recording [default: <run directory>/run.mcap]; implies --record.
    #[arg(long)]
    pub record_out: Option<PathBuf>,
    /// Time each phase of the controller's tick into summary.json's timing.tick_phases_us
    /// (controller-node --profile; docs/PERFORMANCE.md).
    #[arg(long)]
    pub profile: bool,
}

/// After the plant died: how long past the controller's own deadline (its duration in real
/// time, its peer timeout in lockstep) armctl waits before stopping it.
const CONTROLLER_GRACE: Duration = Duration::from_secs(5);
/// How long live processes outside the run (an attached recorder, `armctl top`) get to leave the
/// instance before the shared-memory check.
const OUTSIDERS_GRACE: Duration = Duration::from_secs(2);

/// Whether live nodes of other processes hold the instance (every process of this run has
/// exited when this is asked).
fn live_outsiders(l: &transport::ipc::Leftovers) -> bool {
    l.nodes.iter().any(|n| n.ends_with("(alive)"))
}

/// The controller's default `--peer-timeout`, s.
const DEFAULT_PEER_TIMEOUT_S: f64 = 30.0;

/// How a process ended, in words: "killed by signal 9", "exited with code 1".
fn ended(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => format!("ended ({st})"),
    }
}

/// Two free loopback UDP ports (bound, then released for the child processes).
pub fn free_udp_ports() -> Result<(u16, u16), String> {
    let bind = || std::net::UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("cannot bind a loopback UDP port: {e}"));
    let (a, b) = (bind()?, bind()?);
    let port = |s: &std::net::UdpSocket| s.local_addr().map(|a| a.port()).map_err(|e| e.to_string());
    Ok((port(&a)?, port(&b)?))
}

struct Proc {
    name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    /// When we asked it to stop (SIGTERM), for the SIGKILL escalation.
    term_sent: Option<Instant>,
    /// It ignored SIGTERM and armctl killed it.
    killed: bool,
}

impl Proc {
    fn poll(&mut self) {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
    }
    fn running(&self) -> bool {
        self.status.is_none()
    }
    fn terminate(&mut self) {
        if self.running() && self.term_sent.is_none() {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
            self.term_sent = Some(Instant::now());
        }
    }
    fn escalate(&mut self, grace: Duration) {
        if self.running() && self.term_sent.is_some_and(|t| t.elapsed() > grace) {
            eprintln!(
                "armctl: {} did not stop within {:.0} s of SIGTERM: killing it",
                self.name,
                grace.as_secs_f64()
            );
            let _ = self.child.kill();
            self.killed = true;
            self.term_sent = Some(Instant::now() + Duration::from_secs(3600));
        }
    }
}

pub const PLANT: &str = "plant-sim-node";
pub const CONTROLLER: &str = "controller-node";
pub const MONITOR: &str = "monitor";
/// Not started by `armctl run`; runnable as `armctl udp-bridge ARGS` / `armctl udp-sim-device ARGS`.
pub const UDP_BRIDGE: &str = "udp-bridge";
pub const UDP_SIM_DEVICE: &str = "udp-sim-device";
pub const BRIDGE_SKELETON: &str = "bridge-skeleton";
/// `armctl record` (a subcommand, started like a node).
pub const RECORD: &str = "record";
/// How long the recorder may take to subscribe (armctl waits for its file before starting the
/// plant), and to end by itself once the controller has finished.
const RECORDER_START: Duration = Duration::from_secs(10);
const RECORDER_END: Duration = Duration::from_secs(3);

/// Start node `name` as `armctl <name> ARGS` in a process of its own.
fn spawn(name: &'static str, args: &[String]) -> Result<Proc, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl itself: {e}"))?;
    let mut cmd = Command::new(&exe);
    cmd.arg(name).args(args);
    // If armctl itself dies (even by SIGKILL), the kernel sends SIGTERM to its children, so a
    // run never leaves orphaned nodes behind.
    // SAFETY: prctl is async-signal-safe; the closure touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let child = cmd
        .spawn()
        .map_err(|e| format!("cannot start {name} ({} {name}): {e}", exe.display()))?;
    Ok(Proc {
        name,
        child,
        status: None,
        term_sent: None,
        killed: false,
    })
}

pub fn run(a: RunArgs) -> ExitCode {
    match run_inner(a) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("armctl: {e}");
            ExitCode::from(1)
        }
    }
}

fn run_inner(a: RunArgs) -> Result<ExitCode, String> {
    let scenario = match scenario::load(&a.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(2));
        }
    };
    let mode = if a.lockstep { "lockstep" } else { "realtime" };
    let instance = a
        .instance
        .clone()
        .unwrap_or_else(|| format!("run-{}", std::process::id()));
    msgs::names::validate_instance(&instance)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-{mode}", scenario.name)));
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create run directory {}: {e}", out.display()))?;
    // A stale summary from an earlier run must never be reported as this one.
    let _ = std::fs::remove_file(out.join("summary.json"));

    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    ctrlc::set_handler(move || s2.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot install signal handler: {e}"))?;

    // The controller reads the scenario; a plant (simulator or bridge) only the plant's part:
    // the description file the scenario names, else the scenario's own tables.
    let config = a.scenario.display().to_string();
    let plant_input = match &scenario.plant_file {
        Some(f) => ["--plant".to_string(), f.display().to_string()],
        None => ["--config".to_string(), config.clone()],
    };
    let mut common = vec!["--instance".to_string(), instance.clone()];
    common.extend(["--wait".into(), a.wait.clone()]);
    if a.lockstep {
        common.push("--lockstep".into());
    }
    let mut plant_args = [plant_input.to_vec(), common.clone()].concat();
    let mut ctl_args = [vec!["--config".to_string(), config], common].concat();
    if let Some(c) = &a.clock {
        ctl_args.extend(["--clock".into(), c.clone()]);
    }
    if let Some(p) = a.peer_timeout {
        ctl_args.extend(["--peer-timeout".into(), p.to_string()]);
    }
    if a.profile {
        ctl_args.push("--profile".into());
    }
    if let Some(d) = a.duration {
        ctl_args.extend(["--duration".into(), d.to_string()]);
    }
    if a.lockstep {
        // A lockstep plant's last state (END_OF_RUN) is the run's: a plant description has no
        // duration of its own.
        let d = a.duration.unwrap_or(scenario.duration_s);
        plant_args.extend(["--duration".into(), d.to_string()]);
    }
    ctl_args.extend(["--out".into(), out.display().to_string()]);

    println!(
        "armctl: {} ({} on {}), {mode}, instance {instance}, run directory {}",
        scenario.name,
        scenario.controller.law.name(),
        scenario.arm.name(),
        out.display()
    );
    if a.lockstep && a.plant != "sim" {
        return Err(format!("--plant {} runs in real time only (drop --lockstep)", a.plant));
    }
    if a.plant == "skeleton" && (scenario.arm.name() != "link1" || scenario.rate_hz != 1000.0) {
        return Err(format!(
            "--plant skeleton is a 1 kHz link1 arm; the scenario is {} at {} Hz (try config/pendulum_slotine_li.toml)",
            scenario.arm.name(),
            scenario.rate_hz
        ));
    }
    let recording = (a.record || a.record_out.is_some()).then(|| {
        let file = a.record_out.clone().unwrap_or_else(|| out.join("run.mcap"));
        (file.clone(), file.with_extension("end.json"))
    });
    let mut recorder = match &recording {
        Some((file, end)) => Some(start_recorder(&instance, &a.scenario, file, end)?),
        None => None,
    };
    let mut procs = Vec::new();
    let mut plants = 0;
    let started = (|| -> Result<(), String> {
        match a.plant.as_str() {
            "udp" => {
                let (dev, br) = free_udp_ports()?;
                let (dev, br) = (format!("127.0.0.1:{dev}"), format!("127.0.0.1:{br}"));
                let [input, file] = &plant_input;
                let device = [input, file, "--listen", &dev, "--bridge", &br, "--wait", &a.wait];
                procs.push(spawn(UDP_SIM_DEVICE, &device.map(String::from))?);
                let bridge = [input, file, "--instance", &instance, "--device", &dev, "--listen", &br];
                procs.push(spawn(UDP_BRIDGE, &bridge.map(String::from))?);
            }
            "skeleton" => {
                eprintln!(
                    "armctl: --plant skeleton simulates its own link (bridge-skeleton's ARM and SimulatedLink): the scenario's [plant] section is not used"
                );
                procs.push(spawn(BRIDGE_SKELETON, &["--instance".to_string(), instance.clone()])?)
            }
            _ => procs.push(spawn(PLANT, &plant_args)?),
        }
        plants = procs.len();
        procs.push(spawn(CONTROLLER, &ctl_args)?);
        if !a.no_monitor {
            let mon = [
                "--instance".to_string(),
                instance.clone(),
                "--exit-when-finished".into(),
            ];
            procs.push(spawn(MONITOR, &mon)?);
        }
        Ok(())
    })();
    if let Err(e) = started {
        procs.extend(recorder.take());
        for p in &mut procs {
            p.terminate();
        }
        wait_all(&mut procs);
        return Err(e);
    }

    let ctl = plants;
    let planned_s = a.duration.unwrap_or(scenario.duration_s);
    let peer_timeout = Duration::from_secs_f64(a.peer_timeout.unwrap_or(DEFAULT_PEER_TIMEOUT_S));
    let t_start = Instant::now();
    let mut controller_done_at: Option<Instant> = None;
    // Set when a plant ended while the controller runs: the controller must notice (safe state),
    // record it and end by itself; armctl stops it only after this deadline.
    let mut controller_deadline: Option<Instant> = None;
    loop {
        for p in procs.iter_mut() {
            p.poll();
        }
        if stop.load(Ordering::SeqCst) {
            for p in procs.iter_mut() {
                p.terminate();
            }
        }
        if !procs[ctl].running() {
            let at = *controller_done_at.get_or_insert_with(Instant::now);
            // Lockstep plants and the monitor finish by themselves; real-time plants run until told.
            let grace = if a.lockstep {
                Duration::from_secs(2)
            } else {
                Duration::ZERO
            };
            if at.elapsed() >= grace {
                procs[..plants].iter_mut().for_each(Proc::terminate);
            }
            // The monitor ends by itself on the controller's last status; a controller that
            // died sends none, so there is nothing to wait for.
            let died = !procs[ctl].status.is_some_and(|s| s.success());
            if died || at.elapsed() >= Duration::from_secs(2) {
                for p in procs.iter_mut().skip(plants + 1) {
                    p.terminate();
                }
            }
        } else if let Some(p) = procs[..plants].iter().find(|p| !p.running()) {
            let deadline = *controller_deadline.get_or_insert_with(|| {
                // Real time: the controller goes safe on stale states and ends at its wall-clock
                // duration. Lockstep: it ends with an error after its peer timeout. Either way
                // it writes its summary; stopping it earlier would lose the fault's record.
                let own = if a.lockstep {
                    Instant::now() + peer_timeout
                } else {
                    t_start + Duration::from_secs_f64(planned_s)
                };
                let deadline = own.max(Instant::now()) + CONTROLLER_GRACE;
                // Only a plant that failed by itself is a fault the controller must record: not
                // one that ended normally, nor one stopped by Ctrl-C / SIGTERM.
                let failed = !p.status.is_some_and(|s| s.success());
                let stopping = stop.load(Ordering::SeqCst) || p.term_sent.is_some();
                if failed && !stopping {
                    eprintln!(
                        "armctl: {} {}; the controller records the fault and ends by itself (armctl stops it in {:.0} s otherwise)",
                        p.name,
                        ended(p.status.expect("not running")),
                        deadline.saturating_duration_since(Instant::now()).as_secs_f64()
                    );
                }
                deadline
            });
            if Instant::now() >= deadline && procs[ctl].term_sent.is_none() {
                eprintln!("armctl: {} did not end by itself; stopping it", procs[ctl].name);
                procs[ctl].terminate();
            }
        }
        for p in procs.iter_mut() {
            p.escalate(Duration::from_secs(5));
        }
        if procs.iter().all(|p| !p.running()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The recorder last: it ends by itself shortly after the controller's FINISHED status;
    // otherwise (the controller died, Ctrl-C) SIGTERM makes it finish the file.
    if let Some(r) = recorder.as_mut() {
        stop_recorder(r, &stop);
    }
    // The controller's life, not armctl's (which waits for the others to stop).
    let wall_time_s = controller_done_at
        .map_or_else(|| t_start.elapsed(), |at| at - t_start)
        .as_secs_f64();

    // Each failed process on a line of its own; the reason line (last) names only those that
    // failed by themselves, not one that armctl stopped (a lockstep plant whose controller was
    // killed, say), unless nothing else failed.
    let mut failed = Vec::new();
    for (i, p) in procs.iter().enumerate() {
        let st = p.status.expect("all exited");
        if st.success() {
            continue;
        }
        let stopped_by_armctl = p.term_sent.is_some() && !p.killed;
        if stopped_by_armctl {
            eprintln!("armctl: {} {} after armctl stopped it", p.name, ended(st));
        } else {
            eprintln!("armctl: {} {}", p.name, ended(st));
        }
        failed.push((i, st, stopped_by_armctl));
    }
    let mut reasons = Vec::new();
    // Every run ends with a summary: a controller that died without writing its own (kill -9,
    // a crash, an error before the end) gets one from the trace it left.
    let ctl_status = procs[ctl].status.expect("all exited");
    // Exit code 2: the controller refused its input and never ran (e.g. the run directory is
    // in use by another run, whose files must not be touched).
    let bad_input = ctl_status.code() == Some(transport::process::EXIT_CONFIG.into());
    // A controller that died could not withdraw its instance's description: the launcher that
    // watched it die does (only an entry of a dead process).
    transport::registry::forget_dead(&instance);
    let summary_ok = bad_input || report::load_and_render(&out).is_ok();
    if !summary_ok {
        let facts = controller_node::RunFacts {
            instance: instance.clone(),
            lockstep: a.lockstep,
            ended_by: format!("controller {}", ended(ctl_status)),
            wall_time_s,
            clock: if a.lockstep {
                "lockstep".into()
            } else {
                a.clock
                    .clone()
                    .unwrap_or_else(|| scenario.realtime.clock.name().to_string())
            },
            wait: a.wait.clone(),
            planned_s,
        };
        let written = controller_node::recover_summary(&out, &scenario, &facts)
            .and_then(|r| Ok(serde_json::to_string_pretty(&r)? + "\n"))
            .and_then(|text| Ok(controller_node::write_atomic(&out.join("summary.json"), &text)?));
        match written {
            Ok(()) => {
                eprintln!(
                    "armctl: {} left no summary.json: armctl wrote one from trace.csv",
                    procs[ctl].name
                );
                reasons.push("summary.json recovered by armctl".into());
            }
            Err(e) => reasons.push(format!("no summary: {e:#}")),
        }
    }
    match report::load_and_render(&out) {
        Ok(text) if !bad_input => print!("{text}"),
        Ok(_) => {}
        Err(e) => {
            if !bad_input {
                reasons.push(format!("no summary: {e:#}"));
            }
        }
    }
    if let (Some(r), Some((file, end))) = (&recorder, &recording) {
        match recorder_line(r, file, end) {
            Ok(line) => println!("{line}"),
            Err(why) => reasons.push(why),
        }
    }
    // A controller that ended on a fault (exit 1) said why in its summary.json: that line, in
    // place of its exit code, whoever stopped it.
    let fault = controller_fault(&out);
    let by_themselves = failed.iter().any(|f| !f.2);
    let mut blamed = Vec::new();
    for &(i, st, stopped) in &failed {
        let p = &procs[i];
        match fault.as_ref().filter(|_| i == ctl && st.code() == Some(1)) {
            Some(why) => blamed.push(why.clone()),
            None if !stopped => blamed.push(format!("{} {}", p.name, ended(st))),
            None if !by_themselves => blamed.push(format!("{} {} after armctl stopped it", p.name, ended(st))),
            None => {}
        }
    }
    reasons.splice(0..0, blamed);
    // Every process has exited: nothing of this instance may remain in shared memory, except
    // what live processes outside this run hold (a recorder or `armctl top` someone attached):
    // they get a moment to leave (a recorder ends 200 ms after the controller's FINISHED), and
    // if they stay they are named, not counted as a leak.
    // (The last process to leave removes the services after its node: an outsider caught
    // leaving shows as services without nodes for a moment.)
    let deadline = Instant::now() + OUTSIDERS_GRACE;
    let mut outsiders = false;
    let left = loop {
        let left = transport::ipc::leftovers(&instance);
        match &left {
            Ok(l) if !l.is_clean() && Instant::now() < deadline => {
                outsiders |= live_outsiders(l);
                if !outsiders {
                    break left;
                }
            }
            _ => break left,
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    match left {
        Ok(l) if l.is_clean() => println!("shared memory: clean (no service or node of instance {instance} left)"),
        Ok(l) if live_outsiders(&l) && l.nodes.iter().all(|n| n.ends_with("(alive)")) => println!(
            "shared memory: in use by processes outside this run that are still attached: {}",
            l.nodes.join(", ")
        ),
        Ok(l) => {
            eprintln!(
                "armctl: instance {instance} left shared memory behind: services {:?}, nodes {:?}",
                l.services, l.nodes
            );
            reasons.push(format!("instance {instance} left shared memory behind"));
        }
        Err(e) => eprintln!("armctl: cannot check for leftover shared memory: {e:#}"),
    }
    if reasons.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        // One line that says why, last, where a person looks first.
        eprintln!("armctl: run failed: {}", reasons.join("; "));
        Ok(ExitCode::from(if bad_input {
            transport::process::EXIT_CONFIG
        } else {
            transport::process::EXIT_RUNTIME
        }))
    }
}

/// The `fault` of the summary.json the controller wrote itself (not one armctl recovered, whose
/// `fault` only restates how the controller ended).
fn controller_fault(out: &std::path::Path) -> Option<String> {
    match records::RunSummary::read(&out.join("summary.json")).ok()? {
        records::RunSummary::Full(s) => s.fault,
        records::RunSummary::Recovered(_) => None,
    }
}

fn wait_all(procs: &mut [Proc]) {
    let t0 = Instant::now();
    while procs.iter_mut().any(|p| {
        p.poll();
        p.running()
    }) {
        if t0.elapsed() > Duration::from_secs(5) {
            for p in procs.iter_mut() {
                let _ = p.child.kill();
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Start `armctl record` on `instance` and wait until it has subscribed (it creates `file` only
/// then), so that it misses nothing the plant and controller publish.
fn start_recorder(
    instance: &str,
    scenario: &std::path::Path,
    file: &std::path::Path,
    end: &std::path::Path,
) -> Result<Proc, String> {
    let _ = std::fs::remove_file(file);
    let _ = std::fs::remove_file(end);
    let args = [
        "--instance".to_string(),
        instance.to_string(),
        "--out".into(),
        file.display().to_string(),
        "--scenario".into(),
        scenario.display().to_string(),
        "--end-report".into(),
        end.display().to_string(),
    ];
    let mut p = spawn(RECORD, &args)?;
    let t0 = Instant::now();
    while !file.exists() {
        p.poll();
        if !p.running() {
            return Err(format!(
                "the recorder {} before it started",
                ended(p.status.expect("exited"))
            ));
        }
        if t0.elapsed() > RECORDER_START {
            p.terminate();
            let _ = p.child.kill();
            let _ = p.child.wait();
            return Err(format!(
                "the recorder did not create {} within {:.0} s",
                file.display(),
                RECORDER_START.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(p)
}

fn stop_recorder(r: &mut Proc, stop: &AtomicBool) {
    let t0 = Instant::now();
    loop {
        r.poll();
        if !r.running() {
            return;
        }
        if stop.load(Ordering::SeqCst) || t0.elapsed() >= RECORDER_END {
            r.terminate();
        }
        r.escalate(Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The summary's line about the recording: its file, message and loss counts (from the end
/// report the recorder writes), or why there is none.
fn recorder_line(r: &Proc, file: &std::path::Path, end: &std::path::Path) -> Result<String, String> {
    let st = r.status.expect("the recorder has exited");
    if !st.success() {
        return Err(format!("recorder {}", ended(st)));
    }
    let text =
        std::fs::read_to_string(end).map_err(|e| format!("recorder left no end report {}: {e}", end.display()))?;
    let v: crate::record::EndReport = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", end.display()))?;
    let lost = v.lost_total;
    let line = format!(
        "recording: {} ({} messages, lost {lost})",
        file.display(),
        v.received_total
    );
    let _ = std::fs::remove_file(end);
    if lost > 0 {
        eprintln!(
            "armctl: the recorder lost {lost} messages: in transport {:?}, in its queue {:?}",
            v.counts.lost_in_transport, v.counts.lost_in_queue
        );
    }
    Ok(line)
}

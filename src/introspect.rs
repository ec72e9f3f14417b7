//! `armctl list` and `armctl status`: what runs on this machine. iceoryx2 knows the nodes and
//! services of each instance, the registry (`transport::registry`) what their controller said
//! it is (law, arm, names, truth), and the instance's own streams its present state. A probe
//! only subscribes (safe overflow: the publishers never wait for it), and subscribes only to
//! an instance with a live node, so that looking never creates an instance's services.

use anyhow::Result;
use arm_core::law::LawId;
use arm_core::safety::SafeReason;
use msgs::{names, status_flags, ControllerStatus, LatencySummary, LoopTiming, PlantInfo, PlantTiming};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use transport::ipc::{Endpoint, Sub};
use transport::listing::{self, NodeEntry};
use transport::process::{EXIT_OK, EXIT_RUNTIME};
use transport::registry::{self, InstanceInfo};

#[derive(Debug, clap::Args)]
pub struct ListArgs {
    /// Print JSON (one array of instances) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Wait at most this long for each live instance's status, s.
    #[arg(long, default_value_t = 1.0, value_parser = transport::process::positive_seconds)]
    pub timeout: f64,
    /// Every instance on the zenoh network (its gateways) instead of this machine's.
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
}

#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// The instance to look at.
    #[arg(long, value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Wait at most this long for the first ControllerStatus (and the other streams), s.
    #[arg(long, default_value_t = 2.0, value_parser = transport::process::positive_seconds)]
    pub timeout: f64,
    /// Ask the instance's gateway on the zenoh network instead of this machine.
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
}

/// A node of the instance, for display.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NodeView {
    pub role: String,
    pub alive: bool,
    pub pid: Option<i64>,
}

/// The registry entry and whether its writer still runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Registered {
    #[serde(flatten)]
    pub info: InstanceInfo,
    pub alive: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Estimate {
    pub name: String,
    pub value: f64,
    /// The plant's value where the registry knows it.
    pub truth: Option<f64>,
}

/// The latest ControllerStatus, named.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatusView {
    pub seq: u64,
    pub t: f64,
    pub law: String,
    pub safe: bool,
    pub safe_reason: Option<String>,
    pub stale: bool,
    pub clipped: bool,
    pub finished: bool,
    /// The error names: joints (q~ = q - q_d), or task coordinates (x~) for a task-space law.
    pub error_names: Vec<String>,
    pub error: Vec<f64>,
    pub s: Vec<f64>,
    pub tau: Vec<f64>,
    pub estimates: Vec<Estimate>,
}

/// Percentiles of one distribution, us.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Percentiles {
    pub count: u64,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl From<&LatencySummary> for Percentiles {
    fn from(l: &LatencySummary) -> Self {
        let us = |ns: u64| ns as f64 / 1e3;
        Self {
            count: l.count,
            p50: us(l.p50_ns),
            p99: us(l.p99_ns),
            max: us(l.max_ns),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TimingView {
    pub ticks: u64,
    pub missed: u64,
    pub stale: u64,
    pub period_us: f64,
    pub lockstep: bool,
    pub lateness_us: Percentiles,
    pub compute_us: Percentiles,
    pub state_age_us: Percentiles,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantInfoView {
    pub model: String,
    pub dof: u32,
    pub rate_hz: f64,
    pub wire_version: u32,
    pub lockstep: bool,
    pub command_timeout_ms: f64,
    /// Per joint; `null` where the plant knows no limit.
    pub tau_max: Vec<Option<f64>>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantTimingView {
    pub states: u64,
    pub commands: u64,
    pub rejected_commands: u64,
    pub timeout_periods: u64,
    pub sensor_to_command_us: Percentiles,
    pub sensor_to_actuation_us: Percentiles,
    pub lateness_us: Percentiles,
}

/// One instance as `list` and `status` see it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Snapshot {
    pub instance: String,
    /// `running` (a live controller), `idle` (live nodes, no controller), `dead` (only what
    /// killed processes left: dead nodes, services, a registry entry of a dead pid).
    pub state: String,
    pub registry: Option<Registered>,
    pub nodes: Vec<NodeView>,
    pub services: Vec<String>,
    pub status: Option<StatusView>,
    pub loop_timing: Option<TimingView>,
    pub plant_info: Option<PlantInfoView>,
    pub plant_timing: Option<PlantTimingView>,
}

impl Snapshot {
    fn live(&self, role: &str) -> bool {
        self.nodes.iter().any(|n| n.role == role && n.alive)
    }
    fn any_live(&self) -> bool {
        self.nodes.iter().any(|n| n.alive)
    }
    /// The law: the registry's, else the status's.
    fn law(&self) -> Option<String> {
        let reg = self.registry.as_ref().map(|r| r.info.law.clone());
        reg.or_else(|| self.status.as_ref().map(|s| s.law.clone()))
    }
    fn arm(&self) -> Option<String> {
        let reg = self.registry.as_ref().map(|r| r.info.arm.clone());
        reg.or_else(|| self.plant_info.as_ref().map(|p| p.model.clone()))
    }
    fn safe_state(&self) -> String {
        match &self.status {
            None => "-".into(),
            Some(s) if s.safe => format!("SAFE ({})", s.safe_reason.as_deref().unwrap_or("unknown reason")),
            Some(s) if s.finished => "finished".into(),
            Some(_) => "normal".into(),
        }
    }
}

/// The nodes, services and registry entries of every instance (our own probe nodes left out).
fn gather() -> Result<Vec<Snapshot>> {
    let me = std::process::id() as i64;
    let nodes: Vec<NodeEntry> = listing::nodes()?.into_iter().filter(|n| n.pid != Some(me)).collect();
    let services = listing::services()?;
    let entries = registry::all();
    let names: BTreeSet<String> = nodes
        .iter()
        .map(|n| n.instance.clone())
        .chain(services.iter().map(|s| s.0.clone()))
        .chain(entries.iter().map(|e| e.instance.clone()))
        .collect();
    Ok(names
        .into_iter()
        .map(|inst| {
            let registry = entries.iter().find(|e| e.instance == inst).map(|info| Registered {
                alive: registry::alive(info),
                info: info.clone(),
            });
            let mut snap = Snapshot {
                nodes: nodes
                    .iter()
                    .filter(|n| n.instance == inst)
                    .map(|n| NodeView {
                        role: n.role.clone(),
                        alive: n.alive,
                        pid: n.pid,
                    })
                    .collect(),
                services: services.iter().filter(|s| s.0 == inst).map(|s| s.1.clone()).collect(),
                instance: inst,
                state: String::new(),
                registry,
                status: None,
                loop_timing: None,
                plant_info: None,
                plant_timing: None,
            };
            snap.state = if snap.live("controller") {
                "running"
            } else if snap.any_live() {
                "idle"
            } else {
                "dead"
            }
            .into();
            snap
        })
        .collect())
}

/// Subscriptions to one live instance's streams, filled in by [`Probe::poll`].
struct Probe {
    _ep: Endpoint,
    status: Sub<ControllerStatus>,
    timing: Sub<LoopTiming>,
    info: Sub<PlantInfo>,
    plant: Sub<PlantTiming>,
    got: Latest,
}

/// The newest message of each stream a snapshot shows.
pub type Latest = (
    Option<ControllerStatus>,
    Option<LoopTiming>,
    Option<PlantInfo>,
    Option<PlantTiming>,
);

impl Probe {
    fn open(instance: &str) -> Result<Self> {
        let ep = Endpoint::new(instance, &format!("introspect-{}", std::process::id()))?;
        Ok(Self {
            status: ep.subscriber(names::CONTROLLER_STATUS)?,
            timing: ep.subscriber(names::LOOP_TIMING)?,
            info: ep.subscriber(names::PLANT_INFO)?,
            plant: ep.subscriber(names::PLANT_TIMING)?,
            _ep: ep,
            got: (None, None, None, None),
        })
    }

    fn poll(&mut self) -> Result<()> {
        fn keep<T>(slot: &mut Option<T>, new: Option<T>) {
            if new.is_some() {
                *slot = new;
            }
        }
        keep(&mut self.got.0, self.status.latest()?);
        keep(&mut self.got.1, self.timing.latest()?);
        keep(&mut self.got.2, self.info.latest()?);
        keep(&mut self.got.3, self.plant.latest()?);
        Ok(())
    }

    fn complete(&self, all: bool) -> bool {
        let g = &self.got;
        g.0.is_some() && (!all || (g.1.is_some() && g.2.is_some() && g.3.is_some()))
    }
}

/// Poll the probes until each has what `all` asks (all four streams, or just a status) or the
/// deadline passes.
fn wait_for(probes: &mut [(usize, Probe)], deadline: Instant, all: bool) -> Result<()> {
    loop {
        for (_, p) in probes.iter_mut() {
            p.poll()?;
        }
        if probes.iter().all(|(_, p)| p.complete(all)) || Instant::now() >= deadline {
            return Ok(());
        }
        // Woken by the first probe's status, or after 20 ms to look at the others.
        let left = deadline.saturating_duration_since(Instant::now());
        probes[0].1.status.wait(left.min(Duration::from_millis(20)))?;
    }
}

fn fill(snap: &mut Snapshot, got: &Latest) {
    // A controller that started while the probe waited has described itself since.
    if snap.registry.is_none() {
        snap.registry = registry::lookup(&snap.instance).map(|info| Registered {
            alive: registry::alive(&info),
            info,
        });
    }
    let reg = snap.registry.as_ref().map(|r| &r.info);
    if let Some(s) = &got.0 {
        snap.status = Some(status_view(s, reg));
    }
    snap.loop_timing = got.1.as_ref().map(|t| TimingView {
        ticks: t.ticks,
        missed: t.missed_ticks,
        stale: t.stale_ticks,
        period_us: t.period_ns as f64 / 1e3,
        lockstep: t.lockstep != 0,
        lateness_us: (&t.lateness).into(),
        compute_us: (&t.compute).into(),
        state_age_us: (&t.state_age).into(),
    });
    snap.plant_info = got.2.as_ref().map(|p| {
        let n = (p.dof as usize).min(msgs::MAX_DOF);
        PlantInfoView {
            model: p.model_name().to_string(),
            dof: p.dof,
            rate_hz: p.rate_hz,
            wire_version: p.wire_version,
            lockstep: p.lockstep != 0,
            command_timeout_ms: p.command_timeout_ns as f64 / 1e6,
            tau_max: p.tau_max[..n].iter().map(|v| v.is_finite().then_some(*v)).collect(),
        }
    });
    snap.plant_timing = got.3.as_ref().map(|p| PlantTimingView {
        states: p.states,
        commands: p.commands,
        rejected_commands: p.rejected_commands,
        timeout_periods: p.timeout_periods,
        sensor_to_command_us: (&p.sensor_to_command).into(),
        sensor_to_actuation_us: (&p.sensor_to_actuation).into(),
        lateness_us: (&p.lateness).into(),
    });
}

/// Names from the registry where it has them for this many entries, else `prefix1..`.
fn names_or(given: Option<&Vec<String>>, n: usize, prefix: &str) -> Vec<String> {
    match given {
        Some(v) if v.len() == n => v.clone(),
        _ => (1..=n).map(|k| format!("{prefix}{k}")).collect(),
    }
}

fn status_view(s: &ControllerStatus, reg: Option<&InstanceInfo>) -> StatusView {
    let dof = (s.dof as usize).min(msgs::MAX_DOF);
    let law = LawId::from_u32(s.law_id);
    let task = law.is_some_and(|l| l.is_task_space());
    let error_names = if task {
        names_or(reg.map(|r| &r.task_names), dof, "x")
    } else {
        names_or(reg.map(|r| &r.joint_names), dof, "q")
    };
    let n = (s.n_estimates as usize).min(msgs::MAX_PARAMS);
    let est_names = names_or(reg.map(|r| &r.param_names), n, "theta");
    let truth = reg.map(|r| r.param_truth.clone()).filter(|t| t.len() == n);
    StatusView {
        seq: s.seq,
        t: s.t,
        law: law.map_or("unknown law", |l| l.name()).to_string(),
        safe: s.flags & status_flags::SAFE_STATE != 0,
        safe_reason: (s.flags & status_flags::SAFE_STATE != 0).then(|| {
            SafeReason::from_wire(s.safe_reason)
                .map_or("unknown reason", |r| r.name())
                .to_string()
        }),
        stale: s.flags & status_flags::STALE_STATE != 0,
        clipped: s.flags & status_flags::TORQUE_CLIPPED != 0,
        finished: s.flags & status_flags::FINISHED != 0,
        error_names,
        error: s.q_err[..dof].to_vec(),
        s: s.s[..dof].to_vec(),
        tau: s.tau[..dof].to_vec(),
        estimates: (0..n)
            .map(|k| Estimate {
                name: est_names[k].clone(),
                value: s.theta_hat[k],
                truth: truth.as_ref().map(|t| t[k]),
            })
            .collect(),
    }
}

pub fn list(a: ListArgs) -> ExitCode {
    if a.zenoh.given() {
        return remote_list(&a);
    }
    match list_snapshots(Duration::from_secs_f64(a.timeout)) {
        Ok(snaps) => {
            if a.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&snaps).expect("plain data serialises")
                );
            } else {
                print!("{}", list_table(&snaps));
            }
            ExitCode::from(EXIT_OK)
        }
        Err(e) => {
            eprintln!("armctl list: {e:#}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

fn list_snapshots(timeout: Duration) -> Result<Vec<Snapshot>> {
    let mut snaps = gather()?;
    // One status read per described instance with a live controller, all in the same wait.
    // Only those: a probe is a node of the instance for as long as it waits, and a run that
    // ends then finds it among its leftovers; an instance's own registry entry is its consent.
    let mut probes = Vec::new();
    for (k, s) in snaps.iter().enumerate() {
        if s.live("controller") && s.registry.as_ref().is_some_and(|r| r.alive) {
            match Probe::open(&s.instance) {
                Ok(p) => probes.push((k, p)),
                Err(e) => eprintln!("armctl list: cannot look at instance {}: {e:#}", s.instance),
            }
        }
    }
    if !probes.is_empty() {
        wait_for(&mut probes, Instant::now() + timeout, false)?;
    }
    for (k, p) in &probes {
        fill(&mut snaps[*k], &p.got);
    }
    Ok(snaps)
}

fn list_table(snaps: &[Snapshot]) -> String {
    let mut out = String::new();
    if snaps.is_empty() {
        let _ = writeln!(
            out,
            "no armctl instance on this machine (registry: {})",
            registry::runtime_dir().display()
        );
        return out;
    }
    let _ = writeln!(
        out,
        "{:<24} {:<8} {:<26} {:<18} {:>7} {:<9} {:>9}  {:<22} NODES",
        "INSTANCE", "STATE", "LAW", "ARM", "RATE", "MODE", "T [s]", "SAFETY"
    );
    for s in snaps {
        let reg = s.registry.as_ref();
        let rate = reg
            .map(|r| r.info.rate_hz)
            .or(s.plant_info.as_ref().map(|p| p.rate_hz))
            .map_or("-".into(), |r| format!("{r:.0}"));
        let mode = reg.map_or("-".into(), |r| r.info.mode.clone());
        let t = s.status.as_ref().map_or("-".into(), |st| format!("{:.3}", st.t));
        let _ = writeln!(
            out,
            "{:<24} {:<8} {:<26} {:<18} {:>7} {:<9} {:>9}  {:<22} {}",
            s.instance,
            s.state,
            s.law().unwrap_or("-".into()),
            s.arm().unwrap_or("-".into()),
            rate,
            mode,
            t,
            s.safe_state(),
            nodes_line(s)
        );
    }
    out
}

/// `controller, plant, monitor-12 (dead)` plus what else is left: services without a node, a
/// registry entry of a dead process.
fn nodes_line(s: &Snapshot) -> String {
    let mut parts: Vec<String> = s
        .nodes
        .iter()
        .map(|n| {
            if n.alive {
                n.role.clone()
            } else {
                format!("{} (dead)", n.role)
            }
        })
        .collect();
    if parts.is_empty() {
        parts.push("no node".into());
    }
    if !s.any_live() && !s.services.is_empty() {
        parts.push(format!("{} services left", s.services.len()));
    }
    if let Some(r) = s.registry.as_ref().filter(|r| !r.alive) {
        parts.push(format!("registry entry of dead pid {}", r.info.pid));
    }
    parts.join(", ")
}

pub fn status(a: StatusArgs) -> ExitCode {
    if a.zenoh.given() {
        return remote_status(&a);
    }
    match status_snapshot(&a.instance, Duration::from_secs_f64(a.timeout)) {
        Ok((snap, verdict)) => {
            if a.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&snap).expect("plain data serialises")
                );
            } else if snap.state != "absent" {
                print!("{}", status_text(&snap));
            }
            match verdict {
                None => ExitCode::from(EXIT_OK),
                Some(why) => {
                    eprintln!("armctl status: {why}");
                    ExitCode::from(EXIT_RUNTIME)
                }
            }
        }
        Err(e) => {
            eprintln!("armctl status: {e:#}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

/// The snapshot of `instance` and, when it is not a live instance that answered, why.
fn status_snapshot(instance: &str, timeout: Duration) -> Result<(Snapshot, Option<String>)> {
    let found = gather()?.into_iter().find(|s| s.instance == instance);
    let Some(mut snap) = found else {
        let why = format!(
            "instance {instance} not found: no node, no service and no registry entry (in {}); `armctl list` shows what runs",
            registry::runtime_dir().display()
        );
        return Ok((empty(instance), Some(why)));
    };
    if !snap.any_live() {
        let why = format!(
            "instance {instance} is not running: only what a killed run left ({})",
            nodes_line(&snap)
        );
        return Ok((snap, Some(why)));
    }
    let mut probes = vec![(0, Probe::open(instance)?)];
    wait_for(&mut probes, Instant::now() + timeout, true)?;
    fill(&mut snap, &probes[0].1.got);
    let why = snap.status.is_none().then(|| {
        format!(
            "instance {instance}: no ControllerStatus within {:.1} s ({})",
            timeout.as_secs_f64(),
            if snap.live("controller") {
                "the controller is up but silent: waiting for its plant?"
            } else {
                "no controller node"
            }
        )
    });
    Ok((snap, why))
}

/// What `armctl status --json` prints for `instance`, with the newest messages someone else
/// already holds (the gateway) instead of a probe of our own; state `absent` when nothing of it
/// is on this host.
pub fn local_snapshot(instance: &str, latest: &Latest) -> Result<Snapshot> {
    let found = gather()?.into_iter().find(|s| s.instance == instance);
    let mut snap = found.unwrap_or_else(|| empty(instance));
    fill(&mut snap, latest);
    Ok(snap)
}

fn empty(instance: &str) -> Snapshot {
    Snapshot {
        instance: instance.to_string(),
        state: "absent".into(),
        registry: None,
        nodes: vec![],
        services: vec![],
        status: None,
        loop_timing: None,
        plant_info: None,
        plant_timing: None,
    }
}

fn pct(p: &Percentiles) -> String {
    format!("{:.1}/{:.1}/{:.1}", p.p50, p.p99, p.max)
}

fn status_text(s: &Snapshot) -> String {
    let mut out = String::new();
    let _ = write!(out, "instance {}: {}", s.instance, s.state);
    match &s.registry {
        Some(r) => {
            let i = &r.info;
            let _ = writeln!(
                out,
                ", {} on {} ({} DOF), {} at {} Hz",
                i.law, i.arm, i.dof, i.mode, i.rate_hz
            );
            let _ = writeln!(
                out,
                "  scenario {} ({}), controller pid {} ({}), run directory {}",
                i.scenario_name,
                i.scenario_file,
                i.pid,
                if r.alive { "alive" } else { "dead" },
                i.run_dir.as_deref().unwrap_or("none")
            );
        }
        None => {
            let _ = writeln!(out, " (no registry entry: names are generic)");
        }
    }
    let nodes: Vec<String> = s
        .nodes
        .iter()
        .map(|n| {
            let pid = n.pid.map_or(String::new(), |p| format!(" pid {p}"));
            format!("{} ({}{pid})", n.role, if n.alive { "alive" } else { "dead" })
        })
        .collect();
    let _ = writeln!(
        out,
        "  nodes: {}",
        if nodes.is_empty() {
            "none".into()
        } else {
            nodes.join(", ")
        }
    );
    match &s.status {
        None => {
            let _ = writeln!(out, "  status: none received");
        }
        Some(st) => {
            let mut flags = Vec::new();
            for (on, what) in [
                (st.stale, "stale state"),
                (st.clipped, "torque clipped"),
                (st.finished, "finished"),
            ] {
                if on {
                    flags.push(what);
                }
            }
            let _ = writeln!(
                out,
                "  status: t={:.3} s, {}, safety {}{}",
                st.t,
                st.law,
                s.safe_state(),
                if flags.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", flags.join(", "))
                }
            );
            let row = |label: &str, v: &[f64]| {
                let cells: Vec<String> = st
                    .error_names
                    .iter()
                    .zip(v)
                    .map(|(n, x)| format!("{n}={x:+.3e}"))
                    .collect();
                format!("    {label:<10} {}\n", cells.join("  "))
            };
            out.push_str(&row("error", &st.error));
            out.push_str(&row("s", &st.s));
            out.push_str(&row("tau [N m]", &st.tau));
            if !st.estimates.is_empty() {
                let _ = writeln!(out, "    estimates (value, true):");
                for e in &st.estimates {
                    let truth = e.truth.map_or(String::new(), |t| format!("  ({t:.4})"));
                    let _ = writeln!(out, "      {:>12}: {:.4}{truth}", e.name, e.value);
                }
            }
        }
    }
    if let Some(t) = &s.loop_timing {
        let _ = writeln!(
            out,
            "  loop: {} ticks, {} missed, {} stale, period {:.0} us{}; lateness p50/p99/max {} us, compute {} us, state age {} us",
            t.ticks,
            t.missed,
            t.stale,
            t.period_us,
            if t.lockstep { " (lockstep)" } else { "" },
            pct(&t.lateness_us),
            pct(&t.compute_us),
            pct(&t.state_age_us)
        );
    }
    if let Some(p) = &s.plant_info {
        let limits: Vec<String> = p
            .tau_max
            .iter()
            .map(|v| v.map_or("none".into(), |v| format!("{v}")))
            .collect();
        let _ = writeln!(
            out,
            "  plant: {}, {} DOF at {} Hz, wire v{}, {}, watchdog {} ms, tau_max [{}] N m",
            p.model,
            p.dof,
            p.rate_hz,
            p.wire_version,
            if p.lockstep { "lockstep" } else { "realtime" },
            p.command_timeout_ms,
            limits.join(", ")
        );
    }
    if let Some(p) = &s.plant_timing {
        let _ = writeln!(
            out,
            "  plant timing: {} states, {} commands ({} rejected), {} watchdog periods; sensor-to-actuation p50/p99/max {} us, lateness {} us",
            p.states,
            p.commands,
            p.rejected_commands,
            p.timeout_periods,
            pct(&p.sensor_to_actuation_us),
            pct(&p.lateness_us)
        );
    }
    out
}

/// A gateway's snapshot as ours (`null`, no answer in time: an empty one, state `no answer`).
fn remote_snapshot(r: &remote::RemoteInstance) -> Snapshot {
    serde_json::from_value(r.snapshot.clone()).unwrap_or_else(|_| Snapshot {
        state: "no answer".into(),
        ..empty(&r.instance)
    })
}

/// The gateway's snapshot JSON with its host first.
fn remote_json(r: &remote::RemoteInstance) -> serde_json::Value {
    let mut v = serde_json::json!({ "host": r.host, "instance": r.instance });
    if let (Some(m), Some(snap)) = (v.as_object_mut(), r.snapshot.as_object()) {
        m.extend(snap.iter().map(|(k, x)| (k.clone(), x.clone())));
    }
    v
}

fn remote_list(a: &ListArgs) -> ExitCode {
    let found = match remote::list::instances(&a.zenoh, Duration::from_secs_f64(a.timeout)) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("armctl list: {e:#}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    if a.json {
        let all: Vec<_> = found.iter().map(remote_json).collect();
        println!("{}", serde_json::to_string_pretty(&all).expect("plain data serialises"));
        return ExitCode::from(EXIT_OK);
    }
    if found.is_empty() {
        println!(
            "no armctl gateway on zenoh ({})",
            if a.zenoh.connect.is_empty() {
                "scouting".to_string()
            } else {
                a.zenoh.connect.join(", ")
            }
        );
        return ExitCode::from(EXIT_OK);
    }
    let snaps: Vec<Snapshot> = found.iter().map(remote_snapshot).collect();
    let table = list_table(&snaps);
    let width = found.iter().map(|r| r.host.len()).max().unwrap_or(0).max(4);
    let mut lines = table.lines();
    let mut out = String::new();
    if let Some(h) = lines.next() {
        let _ = writeln!(out, "{:<width$} {h}", "HOST");
    }
    for (r, l) in found.iter().zip(lines) {
        let _ = writeln!(out, "{:<width$} {l}", r.host);
    }
    print!("{out}");
    ExitCode::from(EXIT_OK)
}

fn remote_status(a: &StatusArgs) -> ExitCode {
    let found = match remote::list::instances(&a.zenoh, Duration::from_secs_f64(a.timeout)) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("armctl status: {e:#}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    let mine: Vec<_> = found.iter().filter(|r| r.instance == a.instance).collect();
    let r = match mine.as_slice() {
        [one] => *one,
        [] => {
            eprintln!("armctl status: no gateway serves instance {} on zenoh", a.instance);
            return ExitCode::from(EXIT_RUNTIME);
        }
        many => {
            let hosts: Vec<&str> = many.iter().map(|r| r.host.as_str()).collect();
            eprintln!(
                "armctl status: instance {} runs on several hosts ({}): choose one with --zenoh-host",
                a.instance,
                hosts.join(", ")
            );
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    let snap = remote_snapshot(r);
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&remote_json(r)).expect("plain data serialises")
        );
    } else {
        print!("host {}: {}", r.host, status_text(&snap));
    }
    if snap.status.is_none() {
        eprintln!(
            "armctl status: instance {} on host {}: no ControllerStatus at its gateway ({})",
            a.instance, r.host, snap.state
        );
        return ExitCode::from(EXIT_RUNTIME);
    }
    ExitCode::from(EXIT_OK)
}

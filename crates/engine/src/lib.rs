//! In-process lockstep simulation: one scenario, controller and plant, run to its end and
//! summarised, for `armctl compare` and `armctl sweep`.
//!
//! INTERFACE STUB (being replaced): this first version runs the two nodes' own lockstep loops in
//! two threads of this process over iceoryx2 on a private instance. The real engine runs the
//! same core code with no IPC at all; the signature below stays.

use anyhow::{anyhow, Result};
use scenario::Scenario;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// What one run writes and how long it lasts.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Run directory for trace.csv and summary.json (none: summary only, nothing written).
    pub out: Option<PathBuf>,
    /// Override the scenario's duration, s (simulated).
    pub duration: Option<f64>,
}

/// Run `s` in lockstep to its end and return the controller's summary (the same one
/// summary.json holds). A run that a fault ended or left safe is an `Ok` summary with `fault`
/// set; `Err` is for a run that could not run at all.
pub fn run(s: &Scenario, o: &Options) -> Result<records::Summary> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let instance = format!("eng-{}-{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed));
    let mut s = s.clone();
    if let Some(d) = o.duration {
        s.duration_s = d;
    }
    let stop = transport::process::StopFlag::manual();
    let plant = s.plant_description();
    let plant_args = plant_sim_node::Args {
        config: Some(s.file.clone()),
        plant: None,
        instance: instance.clone(),
        lockstep: true,
        duration: Some(s.duration_s),
        wait: transport::ipc::WaitStrategy::Block,
        peer_timeout: 30.0,
    };
    let plant_stop = stop.clone();
    let plant_thread =
        std::thread::spawn(move || plant_sim_node::run::run(&plant, &plant_args, &plant_stop).map(|_| ()));
    let args = controller_node::Args {
        config: s.file.clone(),
        instance,
        lockstep: true,
        duration: Some(s.duration_s),
        forever: false,
        out: o.out.clone(),
        summary: None,
        clock: None,
        wait: transport::ipc::WaitStrategy::Block,
        peer_timeout: 30.0,
    };
    if let Some(out) = &o.out {
        std::fs::create_dir_all(out).map_err(|e| anyhow!("cannot create {}: {e}", out.display()))?;
    }
    let summary = controller_node::run::run(&s, &args, &stop);
    stop.set();
    let plant_result = plant_thread.join().map_err(|_| anyhow!("the plant thread panicked"))?;
    let summary = summary?.ok_or_else(|| anyhow!("the run stopped before it started"))?;
    plant_result?;
    Ok(summary)
}

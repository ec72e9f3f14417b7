//! In-process lockstep simulation: one scenario, controller and plant, run to its end and
//! summarised, for `armctl compare` and `armctl sweep`.
//!
//! The same core code as the two nodes' lockstep over iceoryx2, with no IPC, no threads of its
//! own and no waiting: the plant's lockstep state (`plant_sim_node::core`), the controller's
//! validation, tick, guard and recorder (`controller_node::run::InProcessController`), the
//! plant's command check (`bridge_kit::CommandCheck`) and integration step. Only the hand-over
//! is different: a function call instead of a publish, a notify and a wake-up. So its
//! trace.csv is byte-identical to the cross-process lockstep run of the same scenario
//! (tests/engine_identity.rs checks every shipped scenario).
//!
//! What differs from the node's summary.json: the wall-clock fields (`wall_time_s`,
//! `speed_vs_realtime`, `timing`), `instance` ("in-process"), `preflight` (not applied: no
//! scheduling request in process), and the text of a `fault` the plant caused (the plant's own
//! error here; the node reports the plant gone).

use anyhow::{anyhow, Result};
use bridge_kit::CommandCheck;
use controller_node::run::InProcessController;
use plant_sim_node::core::{lockstep_ticks, ArmLockstep, ArmPlant};
use scenario::Scenario;
use std::path::PathBuf;

/// What one run writes and how long it lasts.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Run directory for trace.csv, timing.csv and summary.json (none: summary only, nothing
    /// written or formatted).
    pub out: Option<PathBuf>,
    /// Override the scenario's duration, s (simulated).
    pub duration: Option<f64>,
}

/// Run `s` in lockstep to its end and return the controller's summary (the same one
/// summary.json holds). A run that a fault ended or left safe is an `Ok` summary with `fault`
/// set; `Err` is for a run that could not run at all. Safe to call from many threads at once
/// (each run owns all its state).
pub fn run(s: &Scenario, o: &Options) -> Result<records::Summary> {
    let mut s = s.clone();
    if let Some(d) = o.duration {
        s.duration_s = d;
    }
    if let Some(out) = &o.out {
        std::fs::create_dir_all(out).map_err(|e| anyhow!("cannot create {}: {e}", out.display()))?;
    }
    let desc = s.plant_description();
    let mut plant = ArmPlant::from_description(&desc);
    let mut check = CommandCheck::from_plant(&desc);
    let mut ctl = InProcessController::new(&s, bridge_kit::plant_info(&desc, true), o.out.as_deref())?;
    let mut ls = ArmLockstep::new(lockstep_ticks(&desc, Some(s.duration_s)), desc.period_ns());
    let error = lockstep(&mut plant, &mut check, &mut ctl, &mut ls).err();
    ctl.plant_rejected_commands(check.rejected());
    let summary = ctl.finish(&s, error.map(|e| format!("{e:#}")))?;
    if let Some(out) = &o.out {
        controller_node::run::write_summary_json(out, &summary)?;
    }
    Ok(summary)
}

/// State n -> the controller's command answering it -> the plant's check -> one period: the
/// protocol of docs/WIRE.md (Lockstep) with a call for each hand-over. Ends after the answer
/// to the last state; an error is what stopped the run before that.
fn lockstep(
    plant: &mut ArmPlant,
    check: &mut CommandCheck,
    ctl: &mut InProcessController,
    ls: &mut ArmLockstep,
) -> Result<()> {
    for n in 0.. {
        let state = plant.lockstep_state(ls, n, check);
        let (cmd, _) = ctl.answer(&state)?;
        let Some((tau, final_)) = plant.accept(check, &cmd) else {
            let why = check.check(&cmd).err().map_or("?".into(), |r| format!("{r:?}"));
            return Err(anyhow!("the plant rejected the command answering state {n} ({why})"));
        };
        if ls.last(n, final_) {
            break;
        }
        plant.lockstep_step(ls, &tau)?;
    }
    Ok(())
}

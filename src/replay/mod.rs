//! `armctl replay FILE.mcap`: the recorded joint states fed to a fresh controller-node in
//! lockstep (armctl plays the plant), its torques compared with the recorded ones: the
//! regression test of a controller change against a recorded run. `armctl export FILE.mcap
//! --csv DIR`: the recording as CSV, plus a run directory `armctl compare` reads.

mod diff;
pub mod export;
mod plant;
mod source;

pub use source::open as open_recording;

use serde::Serialize;
use std::fmt::Write as _;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};
use transport::process::{EXIT_CONFIG, EXIT_RUNTIME};

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`armctl record`, `armctl run --record`).
    pub recording: PathBuf,
    /// Scenario to replay against [default: the one recorded in the file].
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Change a `[controller]` key for the replay, KEY=VALUE (a TOML value; a bare word is a
    /// string; empty removes the key): `--law-override law=pd_gravity --law-override 'kp=[100, 100]'
    /// --law-override lambda= --law-override gamma=`.
    #[arg(long = "law-override", value_name = "KEY=VALUE")]
    pub law_override: Vec<String>,
    /// Pass when every torque is within this of the recorded one, N m [default: bit-identical].
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Directory for replay.json, diff.csv and the replayed controller's run directory
    /// [default: out/replay-<recording's stem>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instance name of the replay [default: a fresh one].
    #[arg(long, value_parser = transport::process::instance_name)]
    pub instance: Option<String>,
    /// Give up when the controller does not answer a state for this long, s.
    #[arg(long, default_value_t = 10.0, value_parser = transport::process::positive_seconds)]
    pub peer_timeout: f64,
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The recording.
    pub recording: PathBuf,
    /// Directory for the CSV files (and trace.csv + summary.json at the status rate).
    #[arg(long)]
    pub csv: PathBuf,
}

/// replay.json: what was replayed against what, and the verdict.
#[derive(Debug, Serialize)]
pub struct ReplaySummary {
    pub recording: String,
    /// "lockstep" or "realtime": how the recording was made.
    pub recorded_mode: String,
    pub scenario_file: String,
    pub law_overrides: Vec<String>,
    pub law: String,
    pub states: u64,
    /// States whose seq or stamp the replay changed (a real-time recording, lost states): an
    /// exact replay is then not expected.
    pub renumbered_states: u64,
    pub tolerance_nm: Option<f64>,
    pub bit_identical: bool,
    pub max_abs_diff_nm: f64,
    /// "identical", "within_tolerance" or "differs".
    pub verdict: String,
    #[serde(flatten)]
    pub comparison: diff::Comparison,
    pub controller_exit: String,
    pub controller_run_dir: String,
}

/// A failure and its exit code.
struct Fail(u8, String);
fn bad(why: impl Into<String>) -> Fail {
    Fail(EXIT_CONFIG, why.into())
}
fn fault(why: impl Into<String>) -> Fail {
    Fail(EXIT_RUNTIME, why.into())
}

pub fn replay(a: ReplayArgs) -> ExitCode {
    match replay_inner(&a) {
        Ok(code) => code,
        Err(Fail(code, why)) => {
            eprintln!("armctl replay: {why}");
            ExitCode::from(code)
        }
    }
}

pub fn export(a: ExportArgs) -> ExitCode {
    let rec = match source::open(&a.recording) {
        Ok(r) => r,
        Err(e) => return transport::process::bad_input("armctl export", e),
    };
    match export::export(&rec, &a.recording, &a.csv) {
        Ok(x) => {
            for (f, rows) in &x.files {
                println!("{}: {rows} rows", a.csv.join(f).display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("armctl export: {e}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

/// Start `armctl controller-node ARGS`, its output into `log` (the launcher's way: it ends
/// with armctl, even on SIGKILL).
fn spawn_controller(args: &[String], log: &Path) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl itself: {e}"))?;
    let f = std::fs::File::create(log).map_err(|e| format!("cannot create {}: {e}", log.display()))?;
    let f2 = f.try_clone().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(&exe);
    cmd.arg(crate::launch::CONTROLLER)
        .args(args)
        .stdout(Stdio::from(f))
        .stderr(Stdio::from(f2));
    // SAFETY: prctl is async-signal-safe; the closure touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn().map_err(|e| format!("cannot start the controller: {e}"))
}

/// Wait for `child` to end by itself until `deadline`, then stop it.
fn wait_or_stop(child: &mut Child, within: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Ok(Some(st)) = child.try_wait() {
            return st;
        }
        if t0.elapsed() > within {
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            if t0.elapsed() > within + Duration::from_secs(5) {
                let _ = child.kill();
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn last_line(log: &Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|t| t.lines().rev().find(|l| !l.trim().is_empty()).map(String::from))
        .unwrap_or_default()
}

fn replay_inner(a: &ReplayArgs) -> Result<ExitCode, Fail> {
    if let Some(t) = a.tolerance {
        if !(t.is_finite() && t >= 0.0) {
            return Err(bad(format!("--tolerance must be a finite number >= 0, got {t}")));
        }
    }
    let rec = source::open(&a.recording).map_err(bad)?;
    let info = plant::announcement(&rec).ok_or_else(|| {
        bad(format!(
            "{}: no PlantInfo: cannot announce the plant",
            a.recording.display()
        ))
    })?;
    let stem = a
        .recording
        .file_stem()
        .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("replay-{stem}")));
    std::fs::create_dir_all(&out).map_err(|e| bad(format!("cannot create {}: {e}", out.display())))?;
    let file = source::scenario_file(&rec, a.scenario.as_deref(), &a.law_override, &out).map_err(bad)?;
    let s = scenario::load(&file.path).map_err(|e| {
        if a.law_override.is_empty() {
            bad(e.to_string())
        } else {
            bad(format!(
                "{e} (the scenario with --law-override {})",
                a.law_override.join(" ")
            ))
        }
    })?;
    // The replayed controller must accept the recorded plant: say what differs before starting.
    let mut wrong = Vec::new();
    if info.model_name() != s.arm.name() {
        wrong.push(format!(
            "arm {:?} (the scenario's: {:?})",
            info.model_name(),
            s.arm.name()
        ));
    }
    if info.dof as usize != s.dof() {
        wrong.push(format!("{} joints (the scenario's arm: {})", info.dof, s.dof()));
    }
    if (info.rate_hz - s.rate_hz).abs() > 1e-9 * s.rate_hz {
        wrong.push(format!("{} Hz (the scenario: {} Hz)", info.rate_hz, s.rate_hz));
    }
    if !wrong.is_empty() {
        return Err(bad(format!(
            "{}: the recorded plant does not fit {}: {}",
            a.recording.display(),
            file.path.display(),
            wrong.join(", ")
        )));
    }
    let period_ns = s.period_ns();
    let steps = plant::steps(&rec, period_ns);
    if steps.len() < 2 {
        return Err(bad(format!(
            "{}: {} joint state(s): nothing to replay",
            a.recording.display(),
            steps.len()
        )));
    }
    let renumbered = steps
        .iter()
        .filter(|st| st.state.seq != st.recorded_seq || st.state.stamp_ns != st.recorded_stamp_ns)
        .count() as u64;
    let recorded_mode = if rec
        .of(msgs::names::PLANT_INFO)
        .any(|m| matches!(m.wire, recording::Wire::PlantInfo(p) if p.lockstep != 0))
    {
        "lockstep"
    } else {
        "realtime"
    };
    let instance = a
        .instance
        .clone()
        .unwrap_or_else(|| format!("replay-{}", std::process::id()));
    let run_dir = out.join("controller");
    let duration = (steps.len() - 1) as f64 / s.rate_hz;
    let args: Vec<String> = [
        "--config",
        &file.path.display().to_string(),
        "--instance",
        &instance,
        "--lockstep",
        "--duration",
        &duration.to_string(),
        "--out",
        &run_dir.display().to_string(),
        "--peer-timeout",
        &a.peer_timeout.to_string(),
    ]
    .map(String::from)
    .to_vec();
    let log = out.join("controller.log");
    let stop = transport::process::StopFlag::install().map_err(|e| fault(format!("{e:#}")))?;
    println!(
        "armctl replay: {} ({recorded_mode}, {} states) against {} on {}, instance {instance}",
        a.recording.display(),
        steps.len(),
        s.controller.law.name(),
        s.arm.name()
    );
    let mut ctl = spawn_controller(&args, &log).map_err(fault)?;
    let timeout = Duration::from_secs_f64(a.peer_timeout);
    let driven = plant::drive(&instance, info, &steps, &mut ctl, &stop, timeout);
    let status = wait_or_stop(&mut ctl, if driven.is_ok() { timeout } else { Duration::ZERO });
    let replayed = driven.map_err(|e| {
        fault(format!(
            "{e}; the controller's log ({}): {}",
            log.display(),
            last_line(&log)
        ))
    })?;

    let (dof, _) = export::shape(&rec);
    let names = source::Names::of(&rec, dof, 0);
    let recorded = diff::recorded_answers(rec.of(msgs::names::TORQUE_COMMAND).filter_map(|m| match m.wire {
        recording::Wire::TorqueCommand(c) => Some(c),
        _ => None,
    }));
    let mut csv = String::from("t,state_seq");
    for p in ["tau_recorded", "tau_replayed", "diff"] {
        for j in 1..=dof {
            let _ = write!(csv, ",{p}{j}");
        }
    }
    csv.push('\n');
    let period_s = s.period_s();
    let cmp = diff::compare(
        &steps,
        &recorded,
        &replayed,
        &names.joints,
        period_s,
        |st, want, got| {
            let _ = write!(csv, "{},{}", st.state.seq as f64 * period_s, st.recorded_seq);
            for v in [&want.tau[..dof], &got.tau[..dof]] {
                for x in v {
                    let _ = write!(csv, ",{x}");
                }
            }
            for j in 0..dof {
                let _ = write!(csv, ",{}", got.tau[j] - want.tau[j]);
            }
            csv.push('\n');
        },
    );
    std::fs::write(out.join("diff.csv"), csv).map_err(|e| fault(format!("diff.csv: {e}")))?;
    let max = cmp.max_abs_diff_nm();
    let identical = cmp.bit_identical();
    let verdict = match a.tolerance {
        _ if identical => "identical",
        Some(t) if cmp.compared > 0 && max <= t => "within_tolerance",
        _ => "differs",
    };
    let summary = ReplaySummary {
        recording: a.recording.display().to_string(),
        recorded_mode: recorded_mode.into(),
        scenario_file: a.scenario.as_ref().map_or_else(
            || rec.meta("scenario", "path").unwrap_or("").to_string(),
            |p| p.display().to_string(),
        ),
        law_overrides: a.law_override.clone(),
        law: s.controller.law.name().into(),
        states: steps.len() as u64,
        renumbered_states: renumbered,
        tolerance_nm: a.tolerance,
        bit_identical: identical,
        max_abs_diff_nm: max,
        verdict: verdict.into(),
        comparison: cmp,
        controller_exit: format!("{status}"),
        controller_run_dir: run_dir.display().to_string(),
    };
    let text = serde_json::to_string_pretty(&summary).map_err(|e| fault(e.to_string()))? + "\n";
    controller_node::write_atomic(&out.join("replay.json"), &text).map_err(|e| fault(format!("replay.json: {e}")))?;
    print!("{}", render(&summary));
    println!("replay: {} (replay.json, diff.csv, controller/)", out.display());
    if verdict == "differs" {
        return Ok(ExitCode::from(EXIT_RUNTIME));
    }
    if !status.success() {
        return Err(fault(format!("the replayed controller {status}: {}", last_line(&log))));
    }
    Ok(ExitCode::SUCCESS)
}

/// The console report.
fn render(s: &ReplaySummary) -> String {
    let c = &s.comparison;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "compared {} of {} states ({} without a recorded command): {} identical bit for bit, {} command flag mismatches",
        c.compared, s.states, c.unmatched, c.identical, c.flag_mismatches
    );
    if s.renumbered_states > 0 {
        let _ = writeln!(
            out,
            "note: {} states renumbered to lockstep seq/stamps (a real-time recording, or states the recording lost): differences are expected",
            s.renumbered_states
        );
    }
    for j in &c.per_joint {
        let _ = writeln!(
            out,
            "  {:>12}: max |tau_replay - tau_recorded| = {:.3e} N m at t = {:.3} s (state seq {})",
            j.joint, j.max_abs_diff_nm, j.at_t_s, j.at_state_seq
        );
    }
    if let Some(f) = &c.first_difference {
        let _ = writeln!(
            out,
            "first difference at t = {:.3} s (state seq {}): recorded {:?}, replayed {:?}",
            f.t_s, f.state_seq, f.tau_recorded, f.tau_replayed
        );
    }
    let _ = writeln!(out, "verdict: {}", s.verdict);
    out
}

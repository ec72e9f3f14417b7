//! `armctl conformance`: checks a running plant or hardware bridge against the wire contract
//! (docs/WIRE.md) and prints a pass/fail report. It takes the controller's place on the
//! instance, so no controller may run there at the time.
//!
//! The script: no commands (the plant must flag COMMAND_TIMEOUT), valid damping commands (must
//! be applied), each of eight malformed commands (must be rejected: counted, not applied, so the
//! watchdog engages), then the watchdog trials (commands stop; COMMAND_TIMEOUT must follow
//! within the declared timeout). Rate, sequence numbers, stamps, content, the announced torque
//! limit, the re-announced handshake and the PlantTiming counters are judged over the whole run;
//! states that arrive later than the controller's phase draw a WARN (not a failure).

pub mod checks;
mod probe;
pub mod record;

use clap::Parser;
use record::{Malformed, Send};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// The oldest state a command may answer; a plant must reject older ones (the probe sends one
/// twice as old). plant-sim-node's default is 100 ms (plant.max_command_age_ms).
pub const MAX_COMMAND_AGE_NS: u64 = 1_000_000_000;
/// Allowance above the declared watchdog time plus three periods (scheduling of the plant).
pub const WATCHDOG_SLACK_NS: u64 = 5_000_000;

#[derive(Debug, Parser)]
#[command(version)]
pub struct Args {
    /// Instance the plant or bridge runs on (services under armctl/<instance>/).
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// How long to wait for the plant's PlantInfo, s.
    #[arg(long, default_value_t = 10.0, value_parser = transport::process::positive_seconds)]
    pub wait_for_plant: f64,
    /// Length of the first phase without commands, s.
    #[arg(long, default_value_t = 1.0, value_parser = transport::process::positive_seconds)]
    pub idle: f64,
    /// Damping of the valid commands, tau = -D q' (N m s/rad).
    #[arg(long, default_value_t = 1.0)]
    pub damping: f64,
    /// The controller's tick phase after each state's stamp that the plant's states should beat
    /// (`realtime.phase_after_state_us` of the controller's scenario), us.
    #[arg(long, default_value_t = msgs::DEFAULT_PHASE_AFTER_STATE_NS as f64 / 1e3)]
    pub phase_after_state_us: f64,
    /// Also write the report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct Report<'a> {
    instance: &'a str,
    model: &'a str,
    dof: u32,
    rate_hz: f64,
    command_timeout_ns: u64,
    states_received: usize,
    pass: bool,
    checks: &'a [checks::Check],
}

/// Exit code: 0 every check passed, 1 a check failed or the probe could not run, 2 bad usage.
pub fn run(args: Args) -> ExitCode {
    if !(args.phase_after_state_us.is_finite() && args.phase_after_state_us >= 0.0) {
        eprintln!(
            "armctl conformance: --phase-after-state-us must be finite and >= 0, got {}",
            args.phase_after_state_us
        );
        return ExitCode::from(transport::process::EXIT_CONFIG);
    }
    if !(args.damping.is_finite() && args.damping >= 0.0) {
        eprintln!(
            "armctl conformance: --damping must be finite and >= 0, got {}",
            args.damping
        );
        return ExitCode::from(transport::process::EXIT_CONFIG);
    }
    match run_inner(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("armctl conformance: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run_inner(args: &Args) -> anyhow::Result<bool> {
    let stop = transport::process::StopFlag::install()?;
    let mut probe = probe::Probe::open(&args.instance, args.damping, stop)?;
    let info = probe.handshake((args.wait_for_plant * 1e9) as u64)?;
    println!(
        "conformance: instance {:?}: {} \"{}\" joints at {} Hz, watchdog {:.3} ms",
        args.instance,
        info.dof,
        info.model_name(),
        info.rate_hz,
        info.command_timeout_ns as f64 / 1e6
    );
    // The script's phases scale with the declared timing, clamped as the checks clamp it.
    let engage_by = checks::Timing::of(&info).engage_by_ns;
    let ms = 1_000_000;
    probe.phase(Send::Nothing, (args.idle * 1e9) as u64, &info, false)?;
    probe.phase(Send::Valid, 500 * ms, &info, false)?;
    for m in Malformed::ALL {
        // Long enough for the watchdog to engage if the malformed commands are (rightly) ignored.
        probe.phase(Send::Bad(m), (2 * engage_by).max(60 * ms), &info, false)?;
        probe.phase(Send::Valid, 150 * ms, &info, false)?;
    }
    for _ in 0..3 {
        probe.phase(Send::Nothing, (4 * engage_by).clamp(100 * ms, 1000 * ms), &info, true)?;
        probe.phase(Send::Valid, 150 * ms, &info, false)?;
    }
    // Let the last PlantTiming of the script arrive.
    probe.phase(Send::Nothing, 100 * ms, &info, false)?;
    let phase_ns = (args.phase_after_state_us * 1e3) as u64;
    let results = checks::all(&probe.record, &info, phase_ns);
    let pass = results.iter().all(|c| c.pass);
    let warnings = results.iter().filter(|c| c.warn).count();
    print!("{}", render(&results));
    println!(
        "conformance: {} ({} of {} checks passed{})",
        if pass { "PASS" } else { "FAIL" },
        results.iter().filter(|c| c.pass).count(),
        results.len(),
        match warnings {
            0 => String::new(),
            1 => ", 1 warning".into(),
            n => format!(", {n} warnings"),
        }
    );
    if let Some(path) = &args.json {
        let report = Report {
            instance: &args.instance,
            model: info.model_name(),
            dof: info.dof,
            rate_hz: info.rate_hz,
            command_timeout_ns: info.command_timeout_ns,
            states_received: probe.record.states.len(),
            pass,
            checks: &results,
        };
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    Ok(pass)
}

/// The report as a table: verdict, check, what was measured.
pub fn render(results: &[checks::Check]) -> String {
    let w = results.iter().map(|c| c.name.len()).max().unwrap_or(0);
    let mut out = String::new();
    for c in results {
        out += &format!(
            "  {}  {:<w$}  {}\n",
            match (c.pass, c.warn) {
                (false, _) => "FAIL",
                (true, true) => "WARN",
                (true, false) => "PASS",
            },
            c.name,
            c.detail
        );
    }
    out
}

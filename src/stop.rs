//! `armctl stop` and `armctl resume`: an operator's request to a controller, through the local
//! control service (`transport::control`), or for a stop from another host through a gateway
//! (`--zenoh ...`, `remote::control`). One line (or the JSON of the `ControlOutcome`) with the
//! controller's state after the request; exit 0 carried out, 1 refused or no answer, 2 bad input.

use clap::Args;
use records::{ControlCommand, ControlOutcome, Origin};
use std::process::ExitCode;
use std::time::Duration;
use transport::process::EXIT_RUNTIME;

/// The options of `armctl stop` and `armctl resume`.
#[derive(Debug, Args)]
pub struct ControlArgs {
    /// The instance whose controller is asked.
    #[arg(long, value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Why (kept with the event in the run's summary.json), at most 64 bytes.
    #[arg(long, default_value = "")]
    pub reason: String,
    /// How long to wait for the controller's answer, s.
    #[arg(long, default_value_t = 2.0, value_parser = transport::process::positive_seconds)]
    pub timeout: f64,
    /// Print the controller's answer as JSON.
    #[arg(long)]
    pub json: bool,
    /// Through a gateway on another host (stop only: the gateway must run with
    /// --allow-remote-stop; resuming is local only).
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
}

pub fn stop(a: ControlArgs) -> ExitCode {
    if let Err(code) = check_reason("stop", &a.reason) {
        return code;
    }
    let timeout = Duration::from_secs_f64(a.timeout);
    let r = if a.zenoh.given() {
        remote::control::request(&a.zenoh, &a.instance, ControlCommand::Stop, &a.reason, timeout)
    } else {
        transport::control::request(&a.instance, ControlCommand::Stop, Origin::Local, &a.reason, timeout)
    };
    report("stop", r, a.json)
}

pub fn resume(a: ControlArgs) -> ExitCode {
    if a.zenoh.given() {
        return transport::process::bad_input("resume", "resume is local only (no --zenoh options)");
    }
    if let Err(code) = check_reason("resume", &a.reason) {
        return code;
    }
    let r = transport::control::request(
        &a.instance,
        ControlCommand::Resume,
        Origin::Local,
        &a.reason,
        Duration::from_secs_f64(a.timeout),
    );
    report("resume", r, a.json)
}

fn check_reason(tag: &str, reason: &str) -> Result<(), ExitCode> {
    if reason.len() > msgs::CONTROL_TEXT_LEN {
        return Err(transport::process::bad_input(
            tag,
            format!(
                "--reason: {} bytes, at most {} (the control service's field)",
                reason.len(),
                msgs::CONTROL_TEXT_LEN
            ),
        ));
    }
    Ok(())
}

/// `safe (operator stop) at t=1.234 s` / `normal at t=1.234 s`.
fn state_line(o: &ControlOutcome) -> String {
    let state = match (&o.safe_reason, o.safe) {
        (Some(r), true) => format!("safe ({r})"),
        (None, true) => "safe".to_string(),
        _ => "normal".to_string(),
    };
    format!("{state} at t={:.3} s", o.t)
}

fn report(tag: &str, r: anyhow::Result<ControlOutcome>, json: bool) -> ExitCode {
    let o = match r {
        Ok(o) => o,
        Err(e) => {
            transport::logging::flush();
            eprintln!("{tag}: {e:#}");
            return ExitCode::from(EXIT_RUNTIME);
        }
    };
    if json {
        match serde_json::to_string_pretty(&o) {
            Ok(text) => println!("{text}"),
            Err(e) => {
                eprintln!("{tag}: {e}");
                return ExitCode::from(EXIT_RUNTIME);
            }
        }
    } else if o.accepted {
        println!("{tag}: instance {}: {}", o.instance, state_line(&o));
    } else {
        // A gateway that refused never asked the controller: it has no state to tell.
        let now = if o.t.is_finite() {
            format!(" (now {})", state_line(&o))
        } else {
            String::new()
        };
        eprintln!("{tag}: instance {}: refused: {}{now}", o.instance, o.message);
    }
    ExitCode::from(if o.accepted { 0 } else { EXIT_RUNTIME })
}

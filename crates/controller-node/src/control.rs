//! The controller's answers on the control service (`armctl stop`, `armctl resume`, a gateway's
//! remote stop): decoded, carried out by the guard, answered with the state after them. Runs off
//! the hot path, at the status rate (see `run::Controller::serve_control`).

use crate::guard::{Guard, Request};
use arm_core::safety::SafeReason;
use msgs::{text_field, ControlRequest, ControlResponse};
use records::{ControlCommand, Origin};
use transport::control::{command_of, origin_of};

/// The answer to `req` once the loop runs: the guard carries it out; `t` is the last tick's
/// trajectory time.
pub fn answer<const N: usize>(guard: &mut Guard<N>, req: &ControlRequest, t: f64, now: u64) -> ControlResponse {
    let (accepted, message) = match decode(req) {
        Ok((cmd, request)) => {
            let a = guard.operator(cmd, request, now);
            (a.accepted, a.message)
        }
        Err(why) => (false, why),
    };
    response(req, now, t, accepted, guard.supervisor.safe(), &message)
}

/// The answer to `req` while the controller waits for its plant (no loop yet): a stop is kept
/// in `pending` and the run starts in its safe state; a local resume withdraws it.
pub fn before_start(req: &ControlRequest, pending: &mut Option<Request>, now: u64) -> ControlResponse {
    const WAITING: &str = "waiting for the plant (handshake)";
    let (accepted, message) = match decode(req) {
        Err(why) => (false, why),
        Ok((ControlCommand::Query, _)) => (true, WAITING.to_string()),
        Ok((ControlCommand::Stop, r)) => {
            *pending = Some(r);
            (true, format!("{WAITING}: the run will start in its safe state"))
        }
        Ok((ControlCommand::Resume, r)) if r.origin != Origin::Local => (
            false,
            "resume is local only: nothing remote can resume a loop".to_string(),
        ),
        Ok((ControlCommand::Resume, _)) => {
            let was = pending.take().is_some();
            (
                true,
                format!("{WAITING}: {}", if was { "stop withdrawn" } else { "not stopped" }),
            )
        }
    };
    let safe = pending.map(|_| SafeReason::OperatorStop);
    response(req, now, 0.0, accepted, safe, &message)
}

fn decode(req: &ControlRequest) -> Result<(ControlCommand, Request), String> {
    let cmd = command_of(req.command).ok_or_else(|| format!("unknown command {}", req.command))?;
    let origin = origin_of(req.origin).ok_or_else(|| format!("unknown origin {}", req.origin))?;
    Ok((
        cmd,
        Request {
            origin,
            reason: req.reason,
        },
    ))
}

fn response(
    req: &ControlRequest,
    now: u64,
    t: f64,
    accepted: bool,
    safe: Option<SafeReason>,
    message: &str,
) -> ControlResponse {
    ControlResponse {
        stamp_ns: now,
        t,
        command: req.command,
        accepted: u32::from(accepted),
        safe: u32::from(safe.is_some()),
        safe_reason: safe.map_or(0, |r| r as u32),
        message: text_field(message),
    }
}

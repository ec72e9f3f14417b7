//! Remote supervision: a `get` on `armctl/<host>/<instance>/control`, which the gateway forwards
//! to the instance's local control service when it was started with `--allow-remote-stop`.

use crate::{keys, list, ZenohArgs};
use anyhow::{anyhow, Result};
use records::{ControlCommand, ControlOutcome};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The body of a control query (JSON).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Request {
    pub command: ControlCommand,
    pub reason: String,
}

/// Ask the gateway of `instance` to carry out `cmd`. A gateway that does not allow remote stop
/// answers with an error: that is `accepted: false` with its message, not an `Err`. `Err`: no
/// gateway, no answer, or a command that never travels remotely (Resume).
pub fn request(
    args: &ZenohArgs,
    instance: &str,
    cmd: ControlCommand,
    reason: &str,
    timeout: Duration,
) -> Result<ControlOutcome> {
    if cmd == ControlCommand::Resume {
        return Err(anyhow!(
            "resume is local only: nothing remote can restart a loop (run `armctl resume` on the arm's host)"
        ));
    }
    let session = args.open()?;
    let t0 = Instant::now();
    let host = list::host_of(&session, args, instance, timeout)?;
    let key = keys::leaf(&host, instance, keys::CONTROL);
    let body = serde_json::to_string(&Request {
        command: cmd,
        reason: reason.to_string(),
    })
    .expect("plain data serialises");
    let left = timeout.saturating_sub(t0.elapsed()).max(Duration::from_millis(200));
    let reply = list::query_json(&session, &key, Some(&body), left)?;
    let _ = session.close().wait();
    match reply {
        None => Err(anyhow!(
            "{key}: no gateway answered within {:.1} s",
            timeout.as_secs_f64()
        )),
        Some(Ok(v)) => serde_json::from_value(v).map_err(|e| anyhow!("{key}: not a control outcome: {e}")),
        Some(Err(message)) => Ok(ControlOutcome {
            instance: instance.to_string(),
            command: cmd,
            accepted: false,
            message,
            safe: false,
            safe_reason: None,
            t: f64::NAN,
        }),
    }
}

//! The gateway's queryables: `.../snapshot` (the instance now) and `.../control` (remote stop,
//! only with `--allow-remote-stop`).

use super::Gateway;
use anyhow::Result;
use records::{ControlCommand, Origin};
use remote::control::Request;
use remote::keys;
use std::sync::Arc;
use std::time::Duration;
use zenoh::Wait;

/// The reply error of a gateway started without `--allow-remote-stop`.
pub const REFUSED: &str = "remote stop is not allowed on this gateway (start it with --allow-remote-stop)";
/// How long the controller gets to answer a forwarded request (it serves the control service
/// at its status rate).
const CONTROL_TIMEOUT: Duration = Duration::from_secs(2);

/// The snapshot: `armctl status --json` of the instance on this host, its scenario text and
/// the gateway's report.
pub fn snapshot(gw: &Gateway) -> Result<serde_json::Value> {
    let latest = *gw.counters.latest.lock().expect("no panics under this lock");
    let snap = crate::introspect::local_snapshot(&gw.instance, &latest)?;
    let mut v = serde_json::to_value(&snap)?;
    let scenario = snap
        .registry
        .as_ref()
        .and_then(|r| std::fs::read_to_string(&r.info.scenario_file).ok());
    v["scenario_text"] = scenario.into();
    v["gateway"] = gw.counters.report(gw);
    Ok(v)
}

/// Forward a remote request to the local control service.
fn control(gw: &Gateway, body: &[u8]) -> std::result::Result<serde_json::Value, String> {
    if !gw.allow_remote_stop {
        return Err(REFUSED.into());
    }
    let req: Request = serde_json::from_slice(body).map_err(|e| format!("not a control request: {e}"))?;
    if req.command == ControlCommand::Resume {
        return Err("resume is local only: nothing remote can restart a loop".into());
    }
    let reason = format!("remote: {}", req.reason);
    let out =
        forward_control(&gw.instance, req.command, &reason).map_err(|e| format!("instance {}: {e:#}", gw.instance))?;
    serde_json::to_value(out).map_err(|e| e.to_string())
}

fn forward_control(instance: &str, cmd: ControlCommand, reason: &str) -> Result<records::ControlOutcome> {
    transport::control::request(instance, cmd, Origin::Remote, reason, CONTROL_TIMEOUT)
}

/// Declare both queryables; they live as long as the returned handles.
pub fn declare(session: &zenoh::Session, gw: &Arc<Gateway>) -> Result<Vec<zenoh::query::Queryable<()>>> {
    let g = gw.clone();
    let snap_key = keys::leaf(&gw.host, &gw.instance, keys::SNAPSHOT);
    let snap = session
        .declare_queryable(&snap_key)
        .callback(move |q| {
            let _ = match snapshot(&g) {
                Ok(v) => q.reply(q.key_expr().clone(), v.to_string()).wait(),
                Err(e) => q.reply_err(format!("{e:#}")).wait(),
            };
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("zenoh queryable {snap_key}: {e}"))?;
    let g = gw.clone();
    let ctl_key = keys::leaf(&gw.host, &gw.instance, keys::CONTROL);
    let ctl = session
        .declare_queryable(&ctl_key)
        .callback(move |q| {
            let body = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            let r = control(&g, &body);
            match &r {
                Ok(v) => eprintln!("gateway: remote control request answered: {v}"),
                Err(e) => eprintln!("gateway: remote control request refused: {e}"),
            }
            let _ = match r {
                Ok(v) => q.reply(q.key_expr().clone(), v.to_string()).wait(),
                Err(e) => q.reply_err(e).wait(),
            };
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("zenoh queryable {ctl_key}: {e}"))?;
    Ok(vec![snap, ctl])
}

//! Every armctl instance on the zenoh network: the gateways' liveliness tokens
//! (`armctl/<host>/<instance>`) and each one's `.../snapshot`.

use crate::{keys, ZenohArgs};
use anyhow::{anyhow, Result};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// One instance a gateway serves.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteInstance {
    pub host: String,
    pub instance: String,
    /// The gateway's snapshot: what `armctl status --json` prints on its host, plus
    /// `scenario_text` and `gateway` (its counters). `null` when it did not answer in time.
    pub snapshot: serde_json::Value,
}

/// The `(host, instance)` of every liveliness token matching `key` (a wildcard expression).
pub fn tokens(session: &zenoh::Session, key: &str, timeout: Duration) -> Result<Vec<(String, String)>> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow!("zenoh liveliness query {key}: {e}"))?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            if let Some((h, i)) = keys::parse(s.key_expr().as_str()) {
                out.push((h.to_string(), i.to_string()));
            }
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// The host that serves `instance`: `args.host` if given, else the only host with a token for it.
pub fn host_of(session: &zenoh::Session, args: &ZenohArgs, instance: &str, timeout: Duration) -> Result<String> {
    if let Some(h) = &args.host {
        return Ok(h.clone());
    }
    let hosts: Vec<String> = tokens(session, &keys::instance("*", instance), timeout)?
        .into_iter()
        .map(|(h, _)| h)
        .collect();
    match hosts.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(anyhow!(
            "no gateway serves instance {instance} on zenoh (no liveliness token armctl/*/{instance} within {:.1} s)",
            timeout.as_secs_f64()
        )),
        many => Err(anyhow!(
            "instance {instance} runs on several hosts ({}): choose one with --zenoh-host",
            many.join(", ")
        )),
    }
}

/// One `get` on `key` with the JSON payload `body`; the first reply: Ok(JSON) or Err(the
/// replier's error text). None when nothing answered.
pub fn query_json(
    session: &zenoh::Session,
    key: &str,
    body: Option<&str>,
    timeout: Duration,
) -> Result<Option<std::result::Result<serde_json::Value, String>>> {
    let mut g = session.get(key).timeout(timeout);
    if let Some(b) = body {
        g = g.payload(b.to_string());
    }
    let replies = g.wait().map_err(|e| anyhow!("zenoh query {key}: {e}"))?;
    let Ok(r) = replies.recv() else {
        return Ok(None);
    };
    Ok(Some(match r.into_result() {
        Ok(s) => serde_json::from_slice(&s.payload().to_bytes()).map_err(|e| format!("{key}: reply is not JSON: {e}")),
        Err(e) => Err(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
    }))
}

/// Every instance whose gateway is reachable, with its snapshot, sorted by host and instance.
/// One liveliness query, then every snapshot query at once, all within `timeout`.
pub fn instances(args: &ZenohArgs, timeout: Duration) -> Result<Vec<RemoteInstance>> {
    let session = args.open()?;
    let t0 = Instant::now();
    let found = tokens(&session, keys::EVERY_INSTANCE, timeout)?;
    let left = timeout.saturating_sub(t0.elapsed()).max(Duration::from_millis(200));
    let pending: Vec<_> = found
        .into_iter()
        .filter(|(h, _)| args.host.as_ref().is_none_or(|want| want == h))
        .map(|(h, i)| {
            let key = keys::leaf(&h, &i, keys::SNAPSHOT);
            let rx = session.get(&key).timeout(left).wait();
            (h, i, rx)
        })
        .collect();
    let mut out = Vec::new();
    for (host, instance, rx) in pending {
        let snapshot = rx
            .ok()
            .and_then(|rx| rx.recv().ok())
            .and_then(|r| r.into_result().ok())
            .and_then(|s| serde_json::from_slice(&s.payload().to_bytes()).ok())
            .unwrap_or(serde_json::Value::Null);
        out.push(RemoteInstance {
            host,
            instance,
            snapshot,
        });
    }
    let _ = session.close().wait();
    Ok(out)
}

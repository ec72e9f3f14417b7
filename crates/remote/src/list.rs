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

/// Every token of `armctl/*/*`, gathered until none has come for [`SETTLE`] (at most `timeout`).
/// One liveliness query right after connecting misses gateways reached through another peer:
/// zenoh learns of them by gossip and links to them a moment later, and only then do their
/// tokens arrive. A subscriber with history sees both what is there and what comes.
fn discover(session: &zenoh::Session, timeout: Duration) -> Result<Vec<(String, String)>> {
    use std::sync::{Arc, Mutex};
    // The tokens seen, and when the last new one came.
    let seen: Arc<Mutex<(Tokens, Instant)>> = Arc::new(Mutex::new((Tokens::new(), Instant::now())));
    let s = seen.clone();
    let sub = session
        .liveliness()
        .declare_subscriber(keys::EVERY_INSTANCE)
        .history(true)
        .callback(move |sample| {
            let Some((h, i)) = keys::parse(sample.key_expr().as_str()) else {
                return;
            };
            let mut g = s.lock().expect("no panics under this lock");
            let k = (h.to_string(), i.to_string());
            match sample.kind() {
                zenoh::sample::SampleKind::Put => {
                    if g.0.insert(k) {
                        g.1 = Instant::now();
                    }
                }
                zenoh::sample::SampleKind::Delete => {
                    g.0.remove(&k);
                }
            }
        })
        .wait()
        .map_err(|e| anyhow!("zenoh liveliness subscriber {}: {e}", keys::EVERY_INSTANCE))?;
    let t0 = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let last_new = seen.lock().expect("no panics under this lock").1;
        let settled = t0.elapsed() >= SETTLE && last_new.elapsed() >= SETTLE;
        if settled || t0.elapsed() >= timeout {
            break;
        }
    }
    drop(sub);
    let g = seen.lock().expect("no panics under this lock");
    Ok(g.0.iter().cloned().collect())
}

/// `(host, instance)` of the tokens seen.
type Tokens = std::collections::BTreeSet<(String, String)>;

/// Quiet time after which the set of gateways is taken as complete.
const SETTLE: Duration = Duration::from_millis(500);

/// The host that serves `instance`: `args.host` if given, else the only host with a token for it.
pub fn host_of(session: &zenoh::Session, args: &ZenohArgs, instance: &str, timeout: Duration) -> Result<String> {
    if let Some(h) = &args.host {
        return Ok(h.clone());
    }
    // Asked again until `timeout`: tokens of gateways reached through another peer arrive a
    // little after the link to that peer is up.
    let t0 = Instant::now();
    let hosts: Vec<String> = loop {
        let step = Duration::from_millis(500).min(timeout);
        let found = tokens(session, &keys::instance("*", instance), step)?;
        if !found.is_empty() || t0.elapsed() >= timeout {
            break found.into_iter().map(|(h, _)| h).collect();
        }
        std::thread::sleep(Duration::from_millis(100));
    };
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
    let found = discover(&session, timeout)?;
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

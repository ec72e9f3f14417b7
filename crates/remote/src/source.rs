//! [`RemoteSource`]: an instance's messages from its gateway on another host, for the same tools
//! that read the local shared memory (`recording::Source`).
//!
//! The zenoh callbacks only decode and push into a bounded queue (never block zenoh's threads;
//! what overflows is counted as dropped); [`Source::drain`] empties it. Presence is the
//! gateway's liveliness token and what its 1 Hz `.../gateway` report says of each node; the
//! registry entry and the scenario text come from one `.../snapshot` query, cached until the
//! controller's presence changes.

use crate::{codec, keys, list, ZenohArgs};
use anyhow::Result;
use recording::source::{Interest, Presence, Source, Upstream, N};
use recording::wire::SERVICES;
use recording::Msg;
use records::InstanceInfo;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;

/// Messages the queue holds between two drains: 8 s of a 1 kHz run's two fast streams.
pub const QUEUE: usize = 16_384;
/// How long to wait for the host lookup and the snapshot.
const LOOKUP: Duration = Duration::from_secs(5);

/// CLOCK_MONOTONIC now, ns (the log time of a received message).
fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// What the callbacks share with the source.
#[derive(Default)]
struct Shared {
    queue: Mutex<VecDeque<Msg>>,
    /// Full queue here, per service.
    overflow: [AtomicU64; N],
    /// Payloads that did not decode (wrong schema, version or size).
    bad: AtomicU64,
    /// Upstream counts since this source began, from the attachments' running totals.
    up: Mutex<UpCount>,
    token: AtomicBool,
    /// The gateway's latest `.../gateway` report.
    gateway: Mutex<Option<serde_json::Value>>,
}

#[derive(Default)]
struct UpCount {
    /// The last totals seen per service (None: no message yet).
    last: [Option<(u64, u64)>; N],
    sum: Upstream,
}

impl UpCount {
    /// Add what the gateway counted since the previous attachment. The first one is the
    /// baseline (losses before we came are not ours); smaller totals mean a restarted gateway.
    fn add(&mut self, k: usize, a: &codec::Attachment) {
        let now = (a.dropped, a.decimated);
        if let Some((d, m)) = self.last[k] {
            let step = |new: u64, old: u64| if new >= old { new - old } else { new };
            self.sum.dropped[k] += step(now.0, d);
            self.sum.decimated[k] += step(now.1, m);
        }
        self.last[k] = Some(now);
    }
}

pub struct RemoteSource {
    session: zenoh::Session,
    host: String,
    instance: String,
    interest: Interest,
    via: String,
    shared: Arc<Shared>,
    subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _presence: [zenoh::pubsub::Subscriber<()>; 2],
    snapshot: Option<serde_json::Value>,
    /// The controller's presence when the snapshot was taken.
    snapshot_for: Option<Presence>,
}

impl RemoteSource {
    pub fn new(args: &ZenohArgs, instance: &str, interest: Interest) -> Result<Self> {
        let session = args.open()?;
        let host = list::host_of(&session, args, instance, LOOKUP)?;
        let shared = Arc::new(Shared::default());
        let token_key = keys::instance(&host, instance);
        let s = shared.clone();
        let token = session
            .liveliness()
            .declare_subscriber(&token_key)
            .history(true)
            .callback(move |sample| {
                let alive = sample.kind() == zenoh::sample::SampleKind::Put;
                s.token.store(alive, Ordering::Relaxed);
                if !alive {
                    *s.gateway.lock().expect("no panics under this lock") = None;
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh liveliness subscriber {token_key}: {e}"))?;
        let s = shared.clone();
        let gw_key = keys::leaf(&host, instance, keys::GATEWAY);
        let gateway = session
            .declare_subscriber(&gw_key)
            .callback(move |sample| {
                if let Ok(v) = serde_json::from_slice(&sample.payload().to_bytes()) {
                    *s.gateway.lock().expect("no panics under this lock") = Some(v);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh subscriber {gw_key}: {e}"))?;
        let via = if args.connect.is_empty() {
            String::new()
        } else {
            format!(" via {}", args.connect.join(", "))
        };
        Ok(Self {
            session,
            host,
            instance: instance.to_string(),
            interest,
            via,
            shared,
            subs: Vec::new(),
            _presence: [token, gateway],
            snapshot: None,
            snapshot_for: None,
        })
    }

    pub fn host(&self) -> &str {
        &self.host
    }

    /// Messages that arrived but did not decode (foreign or other-version payloads).
    pub fn undecodable(&self) -> u64 {
        self.shared.bad.load(Ordering::Relaxed)
    }

    /// The gateway's snapshot of the instance (`armctl status --json` on its host, plus
    /// `scenario_text` and `gateway`), cached until the controller's presence changes.
    pub fn snapshot(&mut self) -> Option<&serde_json::Value> {
        let ctl = self.presence("controller");
        if self.snapshot.is_none() || self.snapshot_for != Some(ctl) {
            let key = keys::leaf(&self.host, &self.instance, keys::SNAPSHOT);
            if let Ok(Some(Ok(v))) = list::query_json(&self.session, &key, None, LOOKUP) {
                self.snapshot = Some(v);
                self.snapshot_for = Some(ctl);
            }
        }
        self.snapshot.as_ref()
    }

    fn subscribe(&self, k: usize) -> Result<zenoh::pubsub::Subscriber<()>> {
        let key = keys::raw(&self.host, &self.instance, SERVICES[k].0);
        let s = self.shared.clone();
        let cap = QUEUE;
        self.session
            .declare_subscriber(&key)
            .callback(move |sample| {
                let log_time_ns = now_ns();
                let enc = sample.encoding().to_string();
                let schema = enc.split_once(';').map(|(_, s)| s);
                let att = sample.attachment().map(|a| a.to_bytes()).unwrap_or_default();
                let payload = sample.payload().to_bytes();
                match codec::decode_raw(sample.key_expr().as_str(), schema, &att, &payload) {
                    Ok((wire, a)) => {
                        s.up.lock().expect("no panics under this lock").add(k, &a);
                        let mut q = s.queue.lock().expect("no panics under this lock");
                        if q.len() >= cap {
                            s.overflow[k].fetch_add(1, Ordering::Relaxed);
                        } else {
                            q.push_back(Msg { log_time_ns, wire });
                        }
                    }
                    Err(_) => {
                        s.bad.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh subscriber {key}: {e}"))
    }
}

fn presence_of(v: Option<&serde_json::Value>) -> Presence {
    match v.and_then(|v| v.as_str()) {
        Some("alive") => Presence::Alive,
        Some("dead") => Presence::Dead,
        _ => Presence::Absent,
    }
}

impl Source for RemoteSource {
    fn attach(&mut self) -> Result<()> {
        if !self.subs.is_empty() {
            return Ok(());
        }
        let subs = (0..N)
            .filter(|k| self.interest.has(*k))
            .map(|k| self.subscribe(k))
            .collect::<Result<Vec<_>>>()?;
        self.subs = subs;
        Ok(())
    }

    fn detach(&mut self) {
        for s in self.subs.drain(..) {
            let _ = s.undeclare().wait();
        }
        self.shared.queue.lock().expect("no panics under this lock").clear();
    }

    fn attached(&self) -> bool {
        !self.subs.is_empty()
    }

    fn drain(&mut self, each: &mut dyn FnMut(Msg)) -> Result<usize> {
        if self.subs.is_empty() {
            return Ok(0);
        }
        let got = std::mem::take(&mut *self.shared.queue.lock().expect("no panics under this lock"));
        let n = got.len();
        got.into_iter().for_each(&mut *each);
        Ok(n)
    }

    fn presence(&mut self, role: &str) -> Presence {
        if !self.shared.token.load(Ordering::Relaxed) {
            return Presence::Absent;
        }
        let gw = self.shared.gateway.lock().expect("no panics under this lock").clone();
        match gw {
            Some(v) => presence_of(v.get("presence").and_then(|p| p.get(role))),
            // A gateway that has not reported yet: ask its snapshot (not cached: it is the
            // presence the cache depends on).
            None => {
                let key = keys::leaf(&self.host, &self.instance, keys::SNAPSHOT);
                match list::query_json(&self.session, &key, None, LOOKUP) {
                    Ok(Some(Ok(v))) => presence_of(
                        v.get("gateway")
                            .and_then(|g| g.get("presence"))
                            .and_then(|p| p.get(role)),
                    ),
                    _ => Presence::Absent,
                }
            }
        }
    }

    fn info(&mut self) -> Option<InstanceInfo> {
        let reg = self.snapshot()?.get("registry")?.clone();
        serde_json::from_value(reg).ok()
    }

    fn scenario_text(&mut self) -> Option<String> {
        self.snapshot()?.get("scenario_text")?.as_str().map(str::to_string)
    }

    fn upstream(&self) -> Upstream {
        let mut u = self.shared.up.lock().expect("no panics under this lock").sum;
        for k in 0..N {
            u.dropped[k] += self.shared.overflow[k].load(Ordering::Relaxed);
        }
        u
    }

    fn describe(&self) -> String {
        format!("zenoh host {} instance {}{}", self.host, self.instance, self.via)
    }
}

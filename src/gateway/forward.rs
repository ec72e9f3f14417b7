//! The gateway's two threads: drain (shared memory -> bounded queue) and publish (queue ->
//! zenoh), and the counters they keep.

use super::Gateway;
use crate::introspect::Latest;
use anyhow::Result;
use recording::json::{Encoder, Names};
use recording::source::N;
use recording::wire::SERVICES;
use recording::{Interest, Msg, Presence, Source, Wire};
use records::InstanceInfo;
use remote::codec::{self, Attachment};
use remote::keys;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::Wait;

/// Messages between the two threads: 8 s of a 1 kHz run's joint states and torques (the
/// publisher keeps up with them at full rate here; the queue absorbs its stalls).
pub const QUEUE: usize = 16_384;
/// Poll period of the drain thread when the shared memory had nothing: the deep queues hold
/// seconds of a 1 kHz run, and waking 500 times a second competes little with the loop.
const POLL: Duration = Duration::from_millis(2);
/// How often the drain thread looks at the nodes (presence, a restarted controller).
const LOOK: Duration = Duration::from_millis(250);
/// The index of the two full-rate services in `SERVICES`.
const FAST: [usize; 2] = [0, 1];
const LOW_RATE: Interest = Interest::LOW_RATE;

fn presence_code(p: Presence) -> u8 {
    match p {
        Presence::Alive => 1,
        Presence::Dead => 2,
        Presence::Absent => 0,
    }
}
fn presence_name(c: u8) -> &'static str {
    ["absent", "alive", "dead"][c as usize % 3]
}

/// Everything the gateway counts, per service in `SERVICES` order.
#[derive(Default)]
pub struct Counters {
    pub forwarded: [AtomicU64; N],
    /// The queue was full.
    pub dropped: [AtomicU64; N],
    /// Left out by `--state-rate`.
    pub decimated: [AtomicU64; N],
    /// Messages put in the queue and taken out (its depth is the difference).
    queued: AtomicU64,
    taken: AtomicU64,
    pub queue_high_water: AtomicU64,
    /// Presence of the controller and the plant (absent, alive, dead).
    presence: [AtomicU8; 2],
    /// The newest low-rate messages and the registry entry, for the snapshot.
    pub latest: Mutex<Latest>,
    pub info: Mutex<Option<InstanceInfo>>,
}

impl Counters {
    pub fn presence(&self, role: &str) -> &'static str {
        let k = usize::from(role != "controller");
        presence_name(self.presence[k].load(Ordering::Relaxed))
    }

    /// The `.../gateway` report.
    pub fn report(&self, gw: &Gateway) -> serde_json::Value {
        let per = |c: &[AtomicU64; N]| {
            serde_json::Map::from_iter((0..N).map(|k| (SERVICES[k].0.to_string(), c[k].load(Ordering::Relaxed).into())))
        };
        serde_json::json!({
            "host": gw.host,
            "instance": gw.instance,
            "pid": std::process::id(),
            "wire_version": msgs::WIRE_VERSION,
            "state_rate_hz": gw.state_rate,
            "allow_remote_stop": gw.allow_remote_stop,
            "presence": { "controller": self.presence("controller"), "plant": self.presence("plant") },
            "forwarded": per(&self.forwarded),
            "dropped": per(&self.dropped),
            "decimated": per(&self.decimated),
            "queue_capacity": QUEUE,
            "queue_depth": self.queued.load(Ordering::Relaxed).saturating_sub(self.taken.load(Ordering::Relaxed)),
            "queue_high_water": self.queue_high_water.load(Ordering::Relaxed),
        })
    }

    pub fn summary(&self, instance: &str) -> String {
        let sum = |c: &[AtomicU64; N]| c.iter().map(|v| v.load(Ordering::Relaxed)).sum::<u64>();
        format!(
            "instance {instance}: forwarded {} messages, dropped {}, decimated {}, queue high water {} of {QUEUE}",
            sum(&self.forwarded),
            sum(&self.dropped),
            sum(&self.decimated),
            self.queue_high_water.load(Ordering::Relaxed)
        )
    }
}

/// `--state-rate`: keep a fast stream's message when its stamp reaches the next due time.
/// Tolerant of jitter (the due time advances by whole periods) and of a restarted publisher
/// (a stamp far behind the due time starts over).
struct Decimate {
    period_ns: u64,
    next: [Option<u64>; 2],
}

impl Decimate {
    fn keep(&mut self, k: usize, stamp: u64) -> bool {
        let next = &mut self.next[k];
        match *next {
            Some(due) if stamp < due && stamp + 2 * self.period_ns >= due => false,
            Some(due) if stamp >= due => {
                let mut d = due + self.period_ns;
                if d <= stamp {
                    d = stamp + self.period_ns;
                }
                *next = Some(d);
                true
            }
            _ => {
                *next = Some(stamp + self.period_ns);
                true
            }
        }
    }
}

/// The drain thread: follow the instance's nodes, read every message, queue it (or count it).
pub fn drain(gw: &Gateway, tx: SyncSender<Msg>, stop: &transport::process::StopFlag) -> Result<()> {
    let c = &gw.counters;
    let mut src = transport::source::Local::new(&gw.instance, Interest::ALL).with_role("gateway");
    let mut dec = gw.state_rate.map(|r| Decimate {
        period_ns: (1e9 / r) as u64,
        next: [None; 2],
    });
    let mut pace = super::pace::Pace::default();
    let mut looked = Instant::now() - LOOK;
    let mut pid = None;
    let mut warned = false;
    while !stop.is_set() {
        if looked.elapsed() >= LOOK {
            looked = Instant::now();
            let ctl = src.presence("controller");
            let plant = src.presence("plant");
            c.presence[0].store(presence_code(ctl), Ordering::Relaxed);
            c.presence[1].store(presence_code(plant), Ordering::Relaxed);
            let info = (ctl == Presence::Alive).then(|| src.info()).flatten();
            let now_pid = info.as_ref().map(|i| i.pid);
            if let Some(i) = info {
                *c.info.lock().expect("no panics under this lock") = Some(i);
            }
            // A restarted controller: open the ports afresh (its services may be new ones).
            if now_pid.is_some() && pid.is_some() && now_pid != pid && src.attached() {
                src.detach();
            }
            if now_pid.is_some() {
                pid = now_pid;
            }
            let up = ctl == Presence::Alive || plant == Presence::Alive;
            if up && !src.attached() {
                match src.attach() {
                    Ok(()) => warned = false,
                    Err(e) if !warned => {
                        eprintln!("gateway: cannot attach to instance {}: {e:#}", gw.instance);
                        warned = true;
                    }
                    Err(_) => {}
                }
            } else if !up && src.attached() {
                src.detach();
            }
        }
        let n = src.drain(&mut |m: Msg| {
            let k = m.wire.service_index();
            if let Wire::ControllerStatus(s) = &m.wire {
                pace.saw_status(s.stamp_ns, m.log_time_ns);
            }
            if let Some(d) = dec.as_mut().filter(|_| FAST.contains(&k)) {
                if !d.keep(k, m.wire.stamp_ns()) {
                    c.decimated[k].fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
            match tx.try_send(m) {
                Ok(()) => {
                    let q = c.queued.fetch_add(1, Ordering::Relaxed) + 1;
                    let depth = q.saturating_sub(c.taken.load(Ordering::Relaxed));
                    c.queue_high_water.fetch_max(depth, Ordering::Relaxed);
                }
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    c.dropped[k].fetch_add(1, Ordering::Relaxed);
                }
            }
        })?;
        if n == 0 {
            let now = transport::clock::now_ns();
            let wake = pace.next_wake(now, POLL.as_nanos() as u64);
            std::thread::sleep(Duration::from_nanos(wake.saturating_sub(now)));
        }
    }
    Ok(())
}

fn names_of(info: Option<&InstanceInfo>) -> Names {
    info.map_or_else(Names::default, |i| Names {
        joints: i.joint_names.clone(),
        params: i.param_names.clone(),
        truth: i.param_truth.clone(),
        task: i.task_names.clone(),
    })
}

/// The publisher thread: every queued message on its raw key (and JSON key while matched),
/// the report at 1 Hz. Ends when the drain thread has ended and the queue is empty.
pub fn publish(
    session: &zenoh::Session,
    gw: &Gateway,
    rx: Receiver<Msg>,
    stop: &transport::process::StopFlag,
) -> Result<()> {
    let c = &gw.counters;
    let declare = |key: String, enc: Encoding| {
        session
            .declare_publisher(key.clone())
            .encoding(enc)
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh publisher {key}: {e}"))
    };
    let mut raw = Vec::with_capacity(N);
    let mut json = Vec::with_capacity(N);
    for (k, (service, _)) in SERVICES.iter().enumerate() {
        let schema = codec::raw_schema(k);
        raw.push(declare(
            keys::raw(&gw.host, &gw.instance, service),
            Encoding::APPLICATION_OCTET_STREAM.with_schema(schema),
        )?);
        json.push(declare(
            keys::json(&gw.host, &gw.instance, service),
            Encoding::APPLICATION_JSON,
        )?);
    }
    let report = declare(
        keys::leaf(&gw.host, &gw.instance, keys::GATEWAY),
        Encoding::APPLICATION_JSON,
    )?;
    let mut seq = [0u64; N];
    let mut matched = [false; N];
    let mut looked = Instant::now() - Duration::from_secs(1);
    let mut reported = Instant::now() - Duration::from_secs(1);
    let mut enc = Encoder::new(Names::default());
    let mut enc_for: Option<u32> = None;
    loop {
        if looked.elapsed() >= Duration::from_millis(200) {
            looked = Instant::now();
            for k in 0..N {
                matched[k] = json[k].matching_status().wait().is_ok_and(|m| m.matching());
            }
            let info = c.info.lock().expect("no panics under this lock").clone();
            if info.as_ref().map(|i| i.pid) != enc_for {
                enc_for = info.as_ref().map(|i| i.pid);
                enc = Encoder::new(names_of(info.as_ref()));
            }
        }
        if reported.elapsed() >= Duration::from_secs(1) {
            reported = Instant::now();
            let _ = report.put(c.report(gw).to_string()).wait();
        }
        let m = match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) if !stop.is_set() => continue,
            Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => break,
        };
        c.taken.fetch_add(1, Ordering::Relaxed);
        let k = m.wire.service_index();
        seq[k] += 1;
        let att = Attachment {
            wire_version: msgs::WIRE_VERSION,
            gateway_seq: seq[k],
            dropped: c.dropped[k].load(Ordering::Relaxed),
            decimated: c.decimated[k].load(Ordering::Relaxed),
        };
        // Congestion control is zenoh's default for put (drop): a slow link loses samples
        // rather than stalling this thread and filling the queue.
        raw[k]
            .put(m.wire.bytes().to_vec())
            .attachment(att.to_bytes().to_vec())
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh put on {}: {e}", SERVICES[k].0))?;
        if matched[k] {
            let _ = json[k].put(enc.encode(&m.wire).to_vec()).wait();
        }
        c.forwarded[k].fetch_add(1, Ordering::Relaxed);
        if !LOW_RATE.has(k) {
            continue;
        }
        let mut l = c.latest.lock().expect("no panics under this lock");
        match m.wire {
            Wire::ControllerStatus(s) => l.0 = Some(s),
            Wire::LoopTiming(t) => l.1 = Some(t),
            Wire::PlantInfo(p) => l.2 = Some(p),
            Wire::PlantTiming(p) => l.3 = Some(p),
            _ => {}
        }
    }
    let _ = report.put(c.report(gw).to_string()).wait();
    Ok(())
}

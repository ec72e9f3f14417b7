//! `armctl bench gateway`: what `armctl gateway` costs the loop, adds to a message's way, and
//! carries before it drops, each against a baseline taken in the same run.
//!
//! - loop: the full loop without and with a gateway at full rate and a zenoh subscriber of
//!   every raw key, alternated rounds (the harness of `bench loop --recorder`).
//! - latency: a ControllerStatus from its `stamp_ns` (CLOCK_MONOTONIC at publish) to receipt
//!   at a zenoh subscriber connected to the gateway over loopback TCP, beside a raw zenoh
//!   publisher/subscriber pair sending the same payload size at the same rate over its own
//!   loopback link, and beside two iceoryx2 readers of the same status: one polled finely (the
//!   shared-memory hop alone), one polled at the gateway's own drain period.
//! - throughput: a synthetic plant publishing JointState at increasing rates through a gateway;
//!   per rate what the gateway forwarded and dropped (its counters, carried in each sample's
//!   attachment) and what the subscriber received.

use super::runs::{alternated, armctl_run_beside, Companion};
use arm_core::stats::Histogram;
use recording::wire::SERVICES;
use recording::Wire;
use records::{MicrosSummary, Summary};
use remote::codec::{self, Attachment};
use remote::ZenohArgs;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use transport::clock::{now_ns, Schedule, WaitStrategy};
use zenoh::Wait;

/// The parts of the bench, in the order they run.
pub const PARTS: [&str; 3] = ["loop", "latency", "throughput"];

/// Default throughput steps, msg/s.
pub const RATES: &str = "1000,2000,5000,10000,20000,50000,100000";

pub struct Options {
    pub scenario: PathBuf,
    pub seconds: f64,
    pub rounds: u32,
    pub parts: Vec<String>,
    pub rates: Vec<u64>,
    /// Seconds per throughput step.
    pub step_seconds: f64,
}

pub fn run(o: &Options) -> Result<(String, Value), String> {
    let mut text = String::new();
    let mut v = json!({ "bench": "gateway", "scenario": o.scenario.display().to_string(), "seconds": o.seconds });
    for part in &o.parts {
        let (t, j) = match part.as_str() {
            "loop" => {
                let (t, j) = alternated(&o.scenario, o.seconds, o.rounds, WaitStrategy::Block, &mut Gateway)?;
                (
                    "== loop: without / with a gateway at full rate and a subscriber of every raw key\n".to_string()
                        + &t,
                    j,
                )
            }
            "latency" => latency(&o.scenario, o.seconds)?,
            "throughput" => throughput(&o.rates, o.step_seconds)?,
            other => return Err(format!("unknown part {other:?}; expected {}", PARTS.join(", "))),
        };
        text += &t;
        v[part.as_str()] = j;
    }
    Ok((text, v))
}

// ---------------------------------------------------------------------------------------------
// Pieces: a free port, the gateway process, a subscriber that counts.

/// A free TCP port on 127.0.0.1 (bound once and released: the gateway binds it next).
fn free_port() -> Result<u16, String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| format!("no free port: {e}"))?;
    l.local_addr().map(|a| a.port()).map_err(|e| e.to_string())
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Wait until something accepts TCP connections on the port (the gateway's session is up).
fn wait_listening(port: u16, child: &mut Child, deadline: Instant) -> Result<(), String> {
    loop {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return Ok(());
        }
        if let Ok(Some(st)) = child.try_wait() {
            return Err(format!("armctl gateway exited ({st}) before listening on port {port}"));
        }
        if Instant::now() > deadline {
            return Err(format!("armctl gateway did not listen on port {port} within 20 s"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `armctl gateway --instance INST --zenoh-listen tcp/127.0.0.1:PORT` at full rate; stopped with
/// SIGTERM on drop (its summary line goes to the bench's stderr).
struct GatewayProc {
    child: Child,
    port: u16,
}

impl GatewayProc {
    fn start(instance: &str) -> Result<Self, String> {
        let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl: {e}"))?;
        let port = free_port()?;
        let mut child = Command::new(exe)
            .args(["gateway", "--instance", instance, "--zenoh-listen", &endpoint(port)])
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start armctl gateway: {e}"))?;
        let deadline = Instant::now() + Duration::from_secs(20);
        if let Err(e) = wait_listening(port, &mut child, deadline) {
            let _ = child.kill();
            let _ = child.wait();
            return Err(e);
        }
        Ok(Self { child, port })
    }
}

impl Drop for GatewayProc {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A zenoh session connected to `port` only (no scouting).
fn connect(port: u16) -> Result<zenoh::Session, String> {
    let args = ZenohArgs {
        connect: vec![endpoint(port)],
        ..Default::default()
    };
    args.open().map_err(|e| format!("{e:#}"))
}

/// A zenoh session listening on `port` only (no scouting).
fn listen(port: u16) -> Result<zenoh::Session, String> {
    let args = ZenohArgs {
        listen: vec![endpoint(port)],
        ..Default::default()
    };
    args.open().map_err(|e| format!("{e:#}"))
}

/// What a subscriber of raw keys saw, per service in [`SERVICES`] order.
#[derive(Default)]
struct Seen {
    received: [u64; SERVICES.len()],
    /// The newest attachment per service: the gateway's counters as of that sample.
    last: [Attachment; SERVICES.len()],
    /// The newest JointState seq.
    last_seq: Option<u64>,
    undecodable: u64,
    /// Publish stamp to receipt of ControllerStatus, ns.
    status_latency: Histogram,
}

type Shared = Arc<Mutex<Seen>>;

/// Subscribe to `key` (raw services): every sample is decoded as a client would (schema,
/// attachment, wire version) and counted.
fn count_raw(session: &zenoh::Session, key: &str) -> Result<(zenoh::pubsub::Subscriber<()>, Shared), String> {
    let seen: Shared = Arc::default();
    let s = seen.clone();
    let sub = session
        .declare_subscriber(key)
        .callback(move |sample| {
            let t = now_ns();
            let key = sample.key_expr().as_str();
            // "application/octet-stream;armctl::JointState": the schema after the ';'.
            let encoding = sample.encoding().to_string();
            let schema = encoding.split_once(';').map(|(_, s)| s);
            let att = sample.attachment().map(|a| a.to_bytes()).unwrap_or_default();
            let payload = sample.payload().to_bytes();
            let mut seen = s.lock().unwrap_or_else(|p| p.into_inner());
            match codec::decode_raw(key, schema, &att, &payload) {
                Ok((w, a)) => {
                    let k = w.service_index();
                    seen.received[k] += 1;
                    seen.last[k] = a;
                    match w {
                        Wire::ControllerStatus(c) => seen.status_latency.record(t.saturating_sub(c.stamp_ns)),
                        Wire::JointState(j) => seen.last_seq = Some(j.seq),
                        _ => {}
                    }
                }
                // The gateway's own keys (counters) are JSON, not raw services.
                Err(_) if !key.ends_with(remote::keys::GATEWAY) => seen.undecodable += 1,
                Err(_) => {}
            }
        })
        .wait()
        .map_err(|e| format!("subscribing to {key}: {e}"))?;
    Ok((sub, seen))
}

/// The raw keys of one instance on any host.
fn raw_keys(instance: &str) -> String {
    format!("{}/*/{instance}/*", remote::keys::ROOT)
}

fn wait_alive(instance: &str, role: &str, deadline: Instant) -> Result<(), String> {
    while transport::ipc::peer_state(instance, role).map_err(|e| format!("{e:#}"))? != transport::ipc::PeerState::Alive
    {
        if Instant::now() > deadline {
            return Err(format!("{instance}/{role} did not start within 20 s"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// Until `cond` holds or the deadline passes (then the error `what`).
fn wait_for(deadline: Instant, what: &str, mut cond: impl FnMut() -> bool) -> Result<(), String> {
    while !cond() {
        if Instant::now() > deadline {
            return Err(what.to_string());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

fn pct(h: &Histogram) -> MicrosSummary {
    let p = h.percentiles();
    MicrosSummary::from_ns(p.count, p.mean, [p.p50, p.p90, p.p99, p.p999, p.p9999, p.max])
}

/// A gateway and a subscriber of every raw key of one run's instance, kept until dropped.
struct Attached {
    seen: Shared,
    _sub: zenoh::pubsub::Subscriber<()>,
    _session: zenoh::Session,
    _gateway: GatewayProc,
}

/// Once the run's controller is up: its gateway, and a subscriber session connected to it.
fn attach(instance: &str, key: &str) -> Result<Attached, String> {
    wait_alive(instance, "controller", Instant::now() + Duration::from_secs(20))?;
    let gateway = GatewayProc::start(instance)?;
    let session = connect(gateway.port)?;
    let (sub, seen) = count_raw(&session, key)?;
    Ok(Attached {
        seen,
        _sub: sub,
        _session: session,
        _gateway: gateway,
    })
}

// ---------------------------------------------------------------------------------------------
// Part a: the loop with and without a gateway.

/// The gateway (full rate) and a subscriber of every raw key as the companion of alternated
/// loop runs; its count is what the gateway dropped (its counters in the last attachments).
struct Gateway;

impl Companion for Gateway {
    fn name(&self) -> &'static str {
        "gateway"
    }
    fn count_name(&self) -> &'static str {
        "dropped"
    }
    fn run_with(&mut self, scenario: &Path, tag: &str, args: &[&str]) -> Result<(Summary, u64), String> {
        let (sm, _, a) = armctl_run_beside(scenario, tag, args, |inst| attach(inst, &raw_keys(inst)))?;
        let seen = a.seen.lock().unwrap_or_else(|p| p.into_inner());
        let js = seen.received[0];
        if js == 0 {
            return Err("the subscriber received no JointState through the gateway".into());
        }
        eprintln!(
            "armctl bench gateway: {tag}: the subscriber received {} messages ({js} JointState)",
            seen.received.iter().sum::<u64>()
        );
        Ok((sm, seen.last.iter().map(|a| a.dropped).sum()))
    }
}

// ---------------------------------------------------------------------------------------------
// Part b: latency of a status through the gateway vs raw zenoh vs the iceoryx2 hop alone.

/// The raw pair: a publisher session listening on its own port, a subscriber session connected
/// to it, the same payload size and attachment as the gateway's status, at `rate_hz`, until
/// `stop`. The payload's stamp_ns is CLOCK_MONOTONIC at the put.
fn raw_pair(rate_hz: f64, count: u64, stop: Arc<std::sync::atomic::AtomicBool>) -> Result<Shared, String> {
    use std::sync::atomic::Ordering;
    let port = free_port()?;
    let pub_session = listen(port)?;
    let sub_session = connect(port)?;
    // Own keys, in the armctl layout so the subscriber decodes them exactly as the gateway's.
    let key = remote::keys::raw(
        "bench-raw",
        &format!("raw-{}", std::process::id()),
        msgs::names::CONTROLLER_STATUS,
    );
    let (sub, seen) = count_raw(&sub_session, &key)?;
    let publisher = pub_session
        .declare_publisher(key.clone())
        .encoding(zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema(codec::raw_schema(2)))
        .wait()
        .map_err(|e| format!("publisher {key}: {e}"))?;
    // The subscription reaches the publisher's session asynchronously: wait until matched.
    wait_for(
        Instant::now() + Duration::from_secs(10),
        "the raw zenoh pair did not match",
        || publisher.matching_status().wait().is_ok_and(|m| m.matching()),
    )?;
    let template = match Wire::decode(SERVICES[2].1, &vec![0u8; std::mem::size_of::<msgs::ControllerStatus>()]) {
        Some(Wire::ControllerStatus(c)) => c,
        _ => return Err("a zeroed ControllerStatus does not decode".into()),
    };
    let period = (1e9 / rate_hz) as u64;
    std::thread::spawn(move || {
        let _keep = (sub_session, sub);
        let mut sched = Schedule::starting_at(now_ns() + period, period);
        let mut seq = 0u64;
        while !stop.load(Ordering::Relaxed) && seq < count {
            sched.wait_with(WaitStrategy::Block);
            seq += 1;
            let mut c = template;
            c.seq = seq;
            c.stamp_ns = now_ns();
            let a = Attachment {
                wire_version: msgs::WIRE_VERSION,
                gateway_seq: seq,
                ..Default::default()
            };
            let _ = publisher
                .put(Wire::ControllerStatus(c).bytes().to_vec())
                .attachment(a.to_bytes().to_vec())
                .wait();
        }
        drop(publisher);
        drop(pub_session);
    });
    Ok(seen)
}

/// The gateway's drain poll when shared memory had nothing (src/gateway/forward.rs `POLL`):
/// stated in the table, and the period of the probe that models the gateway's first hop.
pub const GATEWAY_POLL_NS: u64 = 2_000_000;
/// The probe that measures the shared-memory hop itself: fine enough to hide its own poll.
const FINE_POLL_NS: u64 = 100_000;

/// The iceoryx2 hop: a subscriber of the instance's status polled every `poll_ns` (the
/// controller publishes status without a notification, so a reader polls, as the gateway does).
fn iceoryx_probe(
    instance: &str,
    role: &str,
    poll_ns: u64,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> Result<Arc<Mutex<Histogram>>, String> {
    use std::sync::atomic::Ordering;
    let h: Arc<Mutex<Histogram>> = Arc::default();
    let (h2, instance, role) = (h.clone(), instance.to_string(), role.to_string());
    let (ready, started) = std::sync::mpsc::channel();
    // iceoryx2 ports stay on the thread that made them.
    std::thread::spawn(move || {
        let ports = transport::ipc::Endpoint::new(&instance, &role).and_then(|ep| {
            let sub = ep.deep_subscriber::<msgs::ControllerStatus>(msgs::names::CONTROLLER_STATUS)?;
            Ok((ep, sub))
        });
        let (_ep, sub) = match ports {
            Ok(p) => {
                let _ = ready.send(Ok(()));
                p
            }
            Err(e) => return ready.send(Err(format!("{e:#}"))).unwrap_or(()),
        };
        // A sleep after each look, as the gateway's drain does: a fixed schedule would lock
        // its phase to the controller's status period and bias the result.
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_nanos(poll_ns));
            let _ = sub.drain(usize::MAX, |c| {
                let t = now_ns();
                h2.lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .record(t.saturating_sub(c.stamp_ns));
            });
        }
    });
    started
        .recv()
        .map_err(|_| "the iceoryx2 probe thread ended".to_string())??;
    Ok(h)
}

fn latency(scenario: &Path, seconds: f64) -> Result<(String, Value), String> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let s = scenario::load(scenario).map_err(|e| e.to_string())?;
    let stop = Arc::new(AtomicBool::new(false));
    let secs = seconds.to_string();
    let (mut fine, mut coarse, mut raw) = (None, None, None);
    let (_, _, a) = armctl_run_beside(scenario, "lat", &["--duration", &secs], |inst| {
        let key = remote::keys::raw("*", inst, msgs::names::CONTROLLER_STATUS);
        let a = attach(inst, &key)?;
        fine = Some(iceoryx_probe(inst, "bench-probe-fine", FINE_POLL_NS, stop.clone())?);
        coarse = Some(iceoryx_probe(inst, "bench-probe-poll", GATEWAY_POLL_NS, stop.clone())?);
        // As many as the run's controller publishes.
        raw = Some(raw_pair(
            s.status_rate_hz,
            (seconds * s.status_rate_hz) as u64,
            stop.clone(),
        )?);
        Ok(a)
    })?;
    stop.store(true, Ordering::Relaxed);
    let read = |h: &Mutex<Histogram>| pct(&h.lock().unwrap_or_else(|p| p.into_inner()));
    let gw = pct(&a.seen.lock().unwrap_or_else(|p| p.into_inner()).status_latency);
    let raw = pct(&raw
        .expect("set beside the run")
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .status_latency);
    let hop = read(&fine.expect("set beside the run"));
    let polled = read(&coarse.expect("set beside the run"));
    if gw.count == 0 || raw.count == 0 {
        return Err(format!(
            "no status latency measured (gateway {} samples, raw zenoh {})",
            gw.count, raw.count
        ));
    }
    let mut t = format!(
        "== latency: ControllerStatus ({} bytes, {} Hz), publish stamp to receipt over loopback TCP\n",
        std::mem::size_of::<msgs::ControllerStatus>(),
        s.status_rate_hz
    );
    let poll_name = format!("iceoryx2 hop, polled every {} ms", GATEWAY_POLL_NS as f64 / 1e6);
    t += "path                                   | samples | p50 [us] | p99 [us] | max [us]\n";
    for (name, m) in [
        ("through the gateway", &gw),
        ("raw zenoh pub/sub (same size, rate)", &raw),
        ("iceoryx2 hop, polled every 0.1 ms", &hop),
        (poll_name.as_str(), &polled),
    ] {
        let _ = writeln!(
            t,
            "{name:<38} | {:7} | {:8.1} | {:8.1} | {:8.1}",
            m.count, m.p50, m.p99, m.max
        );
    }
    let _ = writeln!(
        t,
        "gateway / raw zenoh: p50 {:.2}, p99 {:.2} (goal <= 1.5). The gateway's drain polls every {} ms when idle and \
         every 0.1 ms while a status is due; beyond the finely polled hop and raw zenoh, its hand-over to the publisher \
         thread and the put: gateway - (hop + raw zenoh) = p50 {:.1} us",
        gw.p50 / raw.p50,
        gw.p99 / raw.p99,
        GATEWAY_POLL_NS as f64 / 1e6,
        gw.p50 - hop.p50 - raw.p50
    );
    let v = json!({
        "status_bytes": std::mem::size_of::<msgs::ControllerStatus>(), "rate_hz": s.status_rate_hz,
        "gateway_us": super::us(Some(&gw)), "raw_zenoh_us": super::us(Some(&raw)), "iceoryx2_hop_us": super::us(Some(&hop)),
        "iceoryx2_polled_us": super::us(Some(&polled)), "gateway_poll_ms": GATEWAY_POLL_NS as f64 / 1e6,
        "ratio_p50": gw.p50 / raw.p50, "ratio_p99": gw.p99 / raw.p99,
    });
    Ok((t, v))
}

// ---------------------------------------------------------------------------------------------
// Part c: throughput at which drops begin.

/// One throughput step's counts.
struct Step {
    rate: u64,
    published: u64,
    forwarded: u64,
    dropped: u64,
    decimated: u64,
    received: u64,
}

/// A synthetic instance: a `controller` node (so the gateway sees a live instance) and a
/// `plant` node publishing JointState, paced in 1 ms slices.
struct Synthetic {
    instance: String,
    _controller: transport::ipc::Endpoint,
    _plant: transport::ipc::Endpoint,
    publisher: transport::ipc::Pub<msgs::JointState>,
    seq: u64,
}

impl Synthetic {
    fn new(instance: &str) -> Result<Self, String> {
        let e = |e: anyhow::Error| format!("{e:#}");
        let controller = transport::ipc::Endpoint::new(instance, "controller").map_err(e)?;
        let plant = transport::ipc::Endpoint::new(instance, "plant").map_err(e)?;
        let publisher = plant.publisher(msgs::names::JOINT_STATE).map_err(e)?;
        Ok(Self {
            instance: instance.into(),
            _controller: controller,
            _plant: plant,
            publisher,
            seq: 0,
        })
    }

    fn send(&mut self) -> Result<(), String> {
        let q = [0.1 * (self.seq % 100) as f64, -0.5];
        let js = msgs::JointState {
            seq: self.seq,
            stamp_ns: now_ns(),
            dof: 2,
            flags: 0,
            q: msgs::pack(&q),
            qd: [0.0; msgs::MAX_DOF],
            tau_measured: [0.0; msgs::MAX_DOF],
        };
        self.seq += 1;
        self.publisher.send(js).map(|_| ()).map_err(|e| format!("{e:#}"))
    }

    /// `rate` messages per second for `seconds`: every millisecond, as many as are due.
    fn publish_at(&mut self, rate: u64, seconds: f64) -> Result<u64, String> {
        let start = now_ns();
        let end = start + (seconds * 1e9) as u64;
        let mut sched = Schedule::starting_at(start, 1_000_000);
        let mut sent = 0u64;
        loop {
            let now = sched.wait_with(WaitStrategy::Block).now_ns.min(end);
            let due = ((now - start) as u128 * rate as u128 / 1_000_000_000) as u64;
            while sent < due {
                self.send()?;
                sent += 1;
            }
            if now >= end {
                return Ok(sent);
            }
        }
    }
}

fn throughput(rates: &[u64], step_seconds: f64) -> Result<(String, Value), String> {
    let instance = format!("bench-{}-tp", std::process::id());
    let mut syn = Synthetic::new(&instance)?;
    let gateway = GatewayProc::start(&syn.instance)?;
    let session = connect(gateway.port)?;
    let key = remote::keys::raw("*", &instance, msgs::names::JOINT_STATE);
    let (_sub, seen) = count_raw(&session, &key)?;
    let snapshot = |seen: &Shared| {
        let s = seen.lock().unwrap_or_else(|p| p.into_inner());
        (s.received[0], s.last[0], s.last_seq)
    };
    // One sentinel per step, after the step's burst, carries the gateway's counters up to then.
    let sentinel = |syn: &mut Synthetic, what: &str| -> Result<(), String> {
        // Let the burst settle before the sentinel: the gateway may still be forwarding.
        let mut prev = u64::MAX;
        wait_for(
            Instant::now() + Duration::from_secs(10),
            "the subscriber did not settle",
            || {
                std::thread::sleep(Duration::from_millis(100));
                let n = snapshot(&seen).0;
                std::mem::replace(&mut prev, n) == n
            },
        )?;
        let want = syn.seq;
        let deadline = Instant::now() + Duration::from_secs(10);
        // The gateway attaches to the instance when it sees it: resend until one arrives.
        loop {
            syn.send()?;
            let got = || snapshot(&seen).2.is_some_and(|s| s >= want);
            if wait_for(Instant::now() + Duration::from_millis(200), "", got).is_ok() {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(format!(
                    "no {what} JointState reached the subscriber through the gateway"
                ));
            }
        }
    };
    sentinel(&mut syn, "first")?;
    let mut steps = Vec::new();
    for &rate in rates {
        let (r0, a0, _) = snapshot(&seen);
        let p0 = syn.seq;
        syn.publish_at(rate, step_seconds)?;
        sentinel(&mut syn, "sentinel")?;
        let (r1, a1, _) = snapshot(&seen);
        steps.push(Step {
            rate,
            published: syn.seq - p0,
            forwarded: a1.gateway_seq - a0.gateway_seq,
            dropped: a1.dropped - a0.dropped,
            decimated: a1.decimated - a0.decimated,
            received: r1 - r0,
        });
        let st = steps.last().expect("pushed");
        // Two rates with drops in a row: the limit is found.
        if st.dropped + st.published.saturating_sub(st.received) > 0
            && steps.len() >= 2
            && steps[steps.len() - 2].received < steps[steps.len() - 2].published
        {
            break;
        }
    }
    drop(gateway);
    let mut t = format!(
        "== throughput: JointState through the gateway ({step_seconds} s per rate, loopback TCP); counts include one sentinel per step\n"
    );
    t += "rate [msg/s] | published | lost before the gateway | forwarded | dropped (gateway) | lost in zenoh | received\n";
    let mut rows = Vec::new();
    for st in &steps {
        let before = st.published.saturating_sub(st.forwarded + st.dropped + st.decimated);
        // Forwarded but not received: zenoh's own congestion control dropped them (a put
        // drops rather than blocks), which the gateway's counters cannot see.
        let zenoh = st.forwarded.saturating_sub(st.received);
        let _ = writeln!(
            t,
            "{:12} | {:9} | {:23} | {:9} | {:17} | {:13} | {:8}",
            st.rate, st.published, before, st.forwarded, st.dropped, zenoh, st.received
        );
        rows.push(json!({
            "rate": st.rate, "published": st.published, "forwarded": st.forwarded, "dropped": st.dropped,
            "decimated": st.decimated, "lost_before_gateway": before, "lost_in_zenoh": zenoh, "received": st.received,
        }));
    }
    let first = steps.iter().find(|s| s.received < s.published).map(|s| s.rate);
    let _ = writeln!(
        t,
        "first rate with drops: {}",
        first.map_or("none up to the highest rate".to_string(), |r| format!("{r} msg/s"))
    );
    Ok((
        t,
        json!({ "step_seconds": step_seconds, "rows": rows, "first_rate_with_drops": first }),
    ))
}

//! `armctl bench ipc`: raw iceoryx2 ping-pong, the transport floor under a lockstep hand-over.
//!
//! Two threads in this process, each with an iceoryx2 node of its own (`<instance>/ping`,
//! `<instance>/pong`), on a fresh instance, through the project's own [`Endpoint`] (so the QoS
//! is the one the nodes use). The pinger publishes a [`JointState`] stamped with `now_ns()`; the
//! ponger answers each one with a [`TorqueCommand`] echoing its `seq` and stamp; the pinger
//! records ping sent -> pong received. Every publish is `send_and_notify`, so a blocked peer
//! always wakes. Both sides wait with the same strategy:
//!
//! - `spin`: busy-poll [`Sub::latest`];
//! - `block`: [`Sub::wait`] on the event, then [`Sub::latest`];
//! - `hybrid`: [`Sub::wait_with`] (spin for a while, then block), then [`Sub::latest`].
//!
//! Threads of one process share the page tables and the scheduler's view of a process, so this
//! is a slightly optimistic floor for the two-process case (same shared memory, same event
//! sockets, same cross-core wake-ups).
//!
//! Bounded in time: every round trip has a timeout ([`ROUND_TRIP_TIMEOUT`]; a lost or late one
//! is counted, not recorded), the whole run stops at [`RUN_BUDGET`] (the row then says how many
//! round trips it completed), and the ponger has its own deadline and a stop flag, so neither
//! thread can wait forever. Afterwards the instance is checked for leftover services and nodes.

use arm_core::stats::Histogram;
use msgs::{names, state_flags, JointState, TorqueCommand};
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;
use transport::clock::now_ns;
use transport::ipc::{leftovers, Endpoint, Sub, WaitStrategy};

/// Round trips before measuring (connections, page faults, caches).
pub const WARMUP_ROUND_TRIPS: u64 = 1_000;
/// A round trip not answered within this is counted as a timeout and the next one starts.
pub const ROUND_TRIP_TIMEOUT: Duration = Duration::from_millis(500);
/// The whole measurement stops after this, whatever `round_trips` asked for.
pub const RUN_BUDGET: Duration = Duration::from_secs(30);
/// Longest single block in `wait` (so the stop flag and deadlines are checked often).
const WAIT_SLICE: Duration = Duration::from_millis(20);
/// How long the pinger waits for the ponger's ports to exist.
const SETUP_TIMEOUT: Duration = Duration::from_secs(10);

/// Round-trip latency of one wait strategy, ns.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyRow {
    pub strategy: String,
    pub instance: String,
    /// Round trips asked for.
    pub requested: u64,
    /// Round trips recorded in the histogram (less than `requested` if the budget ran out).
    pub round_trips: u64,
    /// Round trips that timed out (not recorded), warm-up included.
    pub timeouts: u64,
    pub payload_bytes: (usize, usize),
    pub min_ns: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
    /// Median of ping sent -> ponger has it (one-way, same clock in both threads).
    pub ping_leg_p50_ns: u64,
    /// Median of ponger has it -> pong received by the pinger (includes the ponger's send).
    pub pong_leg_p50_ns: u64,
    /// Wall time of the measured part, s.
    pub wall_s: f64,
    /// Services or nodes of the instance still present after shutdown (empty = clean).
    pub leftovers: Vec<String>,
}

impl LatencyRow {
    pub fn to_json(&self) -> Value {
        json!({
            "strategy": self.strategy,
            "instance": self.instance,
            "requested": self.requested,
            "round_trips": self.round_trips,
            "timeouts": self.timeouts,
            "ping_bytes": self.payload_bytes.0,
            "pong_bytes": self.payload_bytes.1,
            "min_ns": self.min_ns,
            "p50_ns": self.p50_ns,
            "p90_ns": self.p90_ns,
            "p99_ns": self.p99_ns,
            "p999_ns": self.p999_ns,
            "max_ns": self.max_ns,
            "mean_ns": self.mean_ns,
            "ping_leg_p50_ns": self.ping_leg_p50_ns,
            "pong_leg_p50_ns": self.pong_leg_p50_ns,
            "wall_s": self.wall_s,
            "clean": self.leftovers.is_empty(),
            "leftovers": self.leftovers,
        })
    }
}

pub fn strategy_name(s: WaitStrategy) -> String {
    match s {
        WaitStrategy::Spin => "spin".into(),
        WaitStrategy::Block => "block".into(),
        WaitStrategy::Hybrid { spin } => format!("hybrid({} us)", spin.as_micros()),
    }
}

static RUNS: AtomicU64 = AtomicU64::new(0);

fn fresh_instance(strategy: WaitStrategy) -> String {
    let tag = match strategy {
        WaitStrategy::Spin => "spin",
        WaitStrategy::Block => "block",
        WaitStrategy::Hybrid { .. } => "hybrid",
    };
    format!(
        "bench-ipc-{}-{}-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed),
        tag,
        now_ns() % 1_000_000_000
    )
}

/// Sets the stop flag when dropped, so the ponger ends on every path out of the pinger.
struct StopOnDrop(Arc<AtomicBool>);
impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// The two subscribers used here, behind one interface (the root package does not name
/// iceoryx2's `ZeroCopySend` bound, so `wait_for` cannot be generic over `Sub<T>` itself).
trait Port {
    type Msg: Copy;
    fn latest(&self) -> anyhow::Result<Option<Self::Msg>>;
    fn wait(&self, timeout: Duration) -> anyhow::Result<()>;
    fn wait_with(&self, strategy: WaitStrategy, timeout: Duration) -> anyhow::Result<()>;
}

macro_rules! port {
    ($($t:ty),*) => {$(
        impl Port for Sub<$t> {
            type Msg = $t;
            #[inline]
            fn latest(&self) -> anyhow::Result<Option<$t>> {
                Sub::latest(self)
            }
            #[inline]
            fn wait(&self, timeout: Duration) -> anyhow::Result<()> {
                Sub::wait(self, timeout)
            }
            #[inline]
            fn wait_with(&self, strategy: WaitStrategy, timeout: Duration) -> anyhow::Result<()> {
                Sub::wait_with(self, strategy, timeout)
            }
        }
    )*};
}
port!(JointState, TorqueCommand);

/// Wait with `strategy` until `sub` yields a sample `accept` takes, `deadline_ns` passes or
/// `stop` is set. Returns the sample, if any. Pending notifications are harmless: a wake-up
/// without a sample just loops.
fn wait_for<S: Port>(
    sub: &S,
    strategy: WaitStrategy,
    deadline_ns: u64,
    stop: Option<&AtomicBool>,
    mut accept: impl FnMut(&S::Msg) -> bool,
) -> Result<Option<S::Msg>, String> {
    let mut polls = 0u32;
    loop {
        if let Some(v) = sub.latest().map_err(|e| format!("{e:#}"))? {
            if accept(&v) {
                return Ok(Some(v));
            }
        }
        let now = now_ns();
        if now >= deadline_ns {
            return Ok(None);
        }
        let left = Duration::from_nanos(deadline_ns - now).min(WAIT_SLICE);
        match strategy {
            WaitStrategy::Spin => {
                std::hint::spin_loop();
                polls = polls.wrapping_add(1);
            }
            WaitStrategy::Block => sub.wait(left).map_err(|e| format!("{e:#}"))?,
            WaitStrategy::Hybrid { .. } => sub.wait_with(strategy, left).map_err(|e| format!("{e:#}"))?,
        }
        // The stop flag is a shared cache line: check it rarely while spinning.
        if let Some(stop) = stop {
            if (strategy != WaitStrategy::Spin || polls.is_multiple_of(1024)) && stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
        }
    }
}

/// The ponger: answer every JointState with a TorqueCommand until END_OF_RUN, stop or deadline.
fn pong(
    instance: &str,
    strategy: WaitStrategy,
    stop: &AtomicBool,
    deadline_ns: u64,
    ready: mpsc::Sender<Result<(), String>>,
) -> Result<u64, String> {
    let setup = || -> anyhow::Result<_> {
        let ep = Endpoint::new(instance, "pong")?;
        let sub = ep.subscriber::<JointState>(names::JOINT_STATE)?;
        let publ = ep.publisher::<TorqueCommand>(names::TORQUE_COMMAND)?;
        Ok((ep, sub, publ))
    };
    let (ep, sub, publ) = match setup() {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let msg = format!("pong setup: {e:#}");
            let _ = ready.send(Err(msg.clone()));
            return Err(msg);
        }
    };
    let mut answered = 0u64;
    let mut last_seq = None;
    let result = loop {
        if stop.load(Ordering::Relaxed) {
            break Ok(answered);
        }
        let got = match wait_for(&sub, strategy, deadline_ns, Some(stop), |js: &JointState| {
            last_seq != Some(js.seq)
        }) {
            Ok(Some(js)) => js,
            Ok(None) => break Ok(answered),
            Err(e) => break Err(format!("pong: {e}")),
        };
        let received = now_ns();
        if got.flags & state_flags::END_OF_RUN != 0 {
            break Ok(answered);
        }
        last_seq = Some(got.seq);
        let cmd = TorqueCommand {
            seq: answered,
            stamp_ns: received,
            state_seq: got.seq,
            state_stamp_ns: got.stamp_ns,
            dof: got.dof,
            flags: 0,
            tau: got.q,
        };
        if let Err(e) = publ.send_and_notify(cmd) {
            break Err(format!("pong send: {e:#}"));
        }
        answered += 1;
    };
    // Ports before the node.
    drop(publ);
    drop(sub);
    drop(ep);
    result
}

/// Ping-pong `round_trips` times (after [`WARMUP_ROUND_TRIPS`]) with `strategy` on both sides.
pub fn run(strategy: WaitStrategy, round_trips: u64) -> Result<LatencyRow, String> {
    if round_trips == 0 {
        return Err("round_trips must be > 0".into());
    }
    let instance = fresh_instance(strategy);
    let stop = Arc::new(AtomicBool::new(false));
    let start_ns = now_ns();
    // The ponger outlives the pinger's budget a little, never longer.
    let pong_deadline = start_ns + (SETUP_TIMEOUT + RUN_BUDGET + Duration::from_secs(5)).as_nanos() as u64;
    let (ready_tx, ready_rx) = mpsc::channel();
    let ponger = {
        let (instance, stop) = (instance.clone(), stop.clone());
        std::thread::Builder::new()
            .name("bench-pong".into())
            .spawn(move || pong(&instance, strategy, &stop, pong_deadline, ready_tx))
            .map_err(|e| format!("cannot start the pong thread: {e}"))?
    };
    let measured = {
        let _stop_guard = StopOnDrop(stop.clone());
        ping(&instance, strategy, round_trips, &ready_rx)
    };
    let pong_result = ponger
        .join()
        .map_err(|_| "the pong thread panicked".to_string())
        .and_then(|r| r);
    let left = leftovers(&instance).map_err(|e| format!("{e:#}"))?;
    let left: Vec<String> = left.services.into_iter().chain(left.nodes).collect();
    let m = measured?;
    pong_result?;
    if m.rtt.count() == 0 {
        return Err(format!(
            "{}: no round trip completed ({} timeouts)",
            strategy_name(strategy),
            m.timeouts
        ));
    }
    let p = m.rtt.percentiles();
    Ok(LatencyRow {
        strategy: strategy_name(strategy),
        instance,
        requested: round_trips,
        round_trips: p.count,
        timeouts: m.timeouts,
        payload_bytes: (std::mem::size_of::<JointState>(), std::mem::size_of::<TorqueCommand>()),
        min_ns: p.min,
        p50_ns: p.p50,
        p90_ns: p.p90,
        p99_ns: p.p99,
        p999_ns: p.p999,
        max_ns: p.max,
        mean_ns: p.mean,
        ping_leg_p50_ns: m.ping_leg.quantile(0.5),
        pong_leg_p50_ns: m.pong_leg.quantile(0.5),
        wall_s: m.wall_s,
        leftovers: left,
    })
}

struct PingResult {
    rtt: Box<Histogram>,
    ping_leg: Box<Histogram>,
    pong_leg: Box<Histogram>,
    timeouts: u64,
    wall_s: f64,
}

fn ping(
    instance: &str,
    strategy: WaitStrategy,
    round_trips: u64,
    ready: &mpsc::Receiver<Result<(), String>>,
) -> Result<PingResult, String> {
    let ep = Endpoint::new(instance, "ping").map_err(|e| format!("ping setup: {e:#}"))?;
    let publ = ep
        .publisher::<JointState>(names::JOINT_STATE)
        .map_err(|e| format!("ping setup: {e:#}"))?;
    let sub = ep
        .subscriber::<TorqueCommand>(names::TORQUE_COMMAND)
        .map_err(|e| format!("ping setup: {e:#}"))?;
    match ready.recv_timeout(SETUP_TIMEOUT) {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(e),
        Err(_) => return Err(format!("the pong thread was not ready within {SETUP_TIMEOUT:?}")),
    }
    let mut out = PingResult {
        rtt: Box::new(Histogram::new()),
        ping_leg: Box::new(Histogram::new()),
        pong_leg: Box::new(Histogram::new()),
        timeouts: 0,
        wall_s: 0.0,
    };
    let mut js = JointState {
        dof: 2,
        ..Default::default()
    };
    let timeout_ns = ROUND_TRIP_TIMEOUT.as_nanos() as u64;
    let budget_end = now_ns() + RUN_BUDGET.as_nanos() as u64;
    let mut seq = 0u64;
    let mut measured_from = None;
    let result = (|| -> Result<(), String> {
        let mut k = 0u64;
        while k < WARMUP_ROUND_TRIPS + round_trips {
            if now_ns() >= budget_end {
                break;
            }
            if k == WARMUP_ROUND_TRIPS && measured_from.is_none() {
                measured_from = Some(now_ns());
            }
            js.seq = seq;
            js.q[0] = seq as f64 * 1e-3;
            let t0 = now_ns();
            js.stamp_ns = t0;
            publ.send_and_notify(js).map_err(|e| format!("ping send: {e:#}"))?;
            let want = seq;
            let got = wait_for(&sub, strategy, t0 + timeout_ns, None, |c: &TorqueCommand| {
                c.state_seq == want
            })?;
            let t1 = now_ns();
            seq += 1;
            match got {
                None => out.timeouts += 1,
                Some(c) => {
                    if k >= WARMUP_ROUND_TRIPS {
                        out.rtt.record(t1 - t0);
                        out.ping_leg.record(c.stamp_ns.saturating_sub(t0));
                        out.pong_leg.record(t1.saturating_sub(c.stamp_ns));
                    }
                    k += 1;
                }
            }
        }
        Ok(())
    })();
    out.wall_s = measured_from.map_or(0.0, |t| (now_ns() - t) as f64 * 1e-9);
    // Tell the ponger to stop (it may be blocked: notify), then take the ports down.
    let last = JointState {
        seq,
        flags: state_flags::END_OF_RUN,
        stamp_ns: now_ns(),
        ..js
    };
    let _ = publ.send_and_notify(last);
    drop(sub);
    drop(publ);
    drop(ep);
    result.map(|()| out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_strategy_completes_and_leaves_nothing_behind() {
        // Timing is never asserted (shared VMs): only completion, bounds and a clean shutdown.
        let mut rows = Vec::new();
        for s in ["spin", "block", "hybrid"] {
            let strategy: WaitStrategy = s.parse().unwrap();
            let r = run(strategy, 200).unwrap();
            // Every round trip asked for was measured (the budget is 30 s for 200).
            assert_eq!(r.round_trips, 200, "{s}: {r:?}");
            assert!(r.leftovers.is_empty(), "{s}: left behind {:?}", r.leftovers);
            assert!(leftovers(&r.instance).unwrap().is_clean());
            // The round trips are sequential and inside the measured wall time: their sum
            // cannot exceed it (a wrong stamp or a wrapped difference would).
            let sum_s = r.mean_ns * r.round_trips as f64 * 1e-9;
            assert!(
                sum_s > 0.0 && sum_s <= r.wall_s,
                "{s}: {sum_s} s of round trips in {} s",
                r.wall_s
            );
            // Each one-way leg is a part of the round trip.
            assert!(r.ping_leg_p50_ns > 0 && r.pong_leg_p50_ns > 0, "{s}: {r:?}");
            rows.push(r);
        }
        assert!(rows.iter().all(|r| r.to_json()["strategy"].as_str().is_some()));
    }

    #[test]
    fn zero_round_trips_is_an_error() {
        assert!(run(WaitStrategy::Block, 0).is_err());
    }
}

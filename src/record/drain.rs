//! The drain: copy every sample out of iceoryx2 into the queue, and count what is lost.

use msgs::{names, ControllerEvent, ControllerStatus, JointState, LoopTiming, PlantInfo, PlantTiming, TorqueCommand};
use recording::wire::SERVICES;
use recording::{Msg, Wire};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::OnceLock;
use std::time::Duration;
use transport::ipc::{DeepSub, Endpoint};

const N: usize = SERVICES.len();
/// Poll period when every queue was empty. The buffers hold seconds of a 1 kHz run (and about
/// 100 ms of lockstep), so 5 ms loses nothing, and waking 200 times a second instead of 1000
/// competes less with the control loop for a core.
const POLL: Duration = Duration::from_millis(5);
/// After the controller reported FINISHED: how long to keep draining for the plant's last
/// messages (its final timing, a lockstep END_OF_RUN state).
const AFTER_FINISHED_NS: u64 = 200_000_000;

/// Counts per service (index into [`SERVICES`]), shared with the writer.
#[derive(Default)]
pub struct Counters {
    pub received: [AtomicU64; N],
    /// Samples missing between two received ones (`seq` gaps): the iceoryx2 buffer overflowed.
    pub lost_in_transport: [AtomicU64; N],
    /// Samples the full queue refused.
    pub lost_in_queue: [AtomicU64; N],
    /// First and last `seq` received (u64::MAX: none yet).
    pub first_seq: [AtomicU64; N],
    pub last_seq: [AtomicU64; N],
    /// Messages the writer has taken off the queue (for the queue's depth).
    pub written: AtomicU64,
    pub queue_high_water: AtomicU64,
    pub ended_by: OnceLock<&'static str>,
}

/// One deep subscriber per service, in [`SERVICES`] order.
pub struct Subs {
    js: DeepSub<JointState>,
    tc: DeepSub<TorqueCommand>,
    cs: DeepSub<ControllerStatus>,
    lt: DeepSub<LoopTiming>,
    pt: DeepSub<PlantTiming>,
    pi: DeepSub<PlantInfo>,
    ev: DeepSub<ControllerEvent>,
    /// Queue depth per service (the service's own limit when smaller than ours).
    pub buffers: [usize; N],
}

impl Subs {
    pub fn new(ep: &Endpoint) -> anyhow::Result<Self> {
        let s = Self {
            js: ep.deep_subscriber(names::JOINT_STATE)?,
            tc: ep.deep_subscriber(names::TORQUE_COMMAND)?,
            cs: ep.deep_subscriber(names::CONTROLLER_STATUS)?,
            lt: ep.deep_subscriber(names::LOOP_TIMING)?,
            pt: ep.deep_subscriber(names::PLANT_TIMING)?,
            pi: ep.deep_subscriber(names::PLANT_INFO)?,
            ev: ep.deep_subscriber(names::EVENTS)?,
            buffers: [0; N],
        };
        let buffers = [
            s.js.buffer_size(),
            s.tc.buffer_size(),
            s.cs.buffer_size(),
            s.lt.buffer_size(),
            s.pt.buffer_size(),
            s.pi.buffer_size(),
            s.ev.buffer_size(),
        ];
        Ok(Self { buffers, ..s })
    }
}

struct Drain<'a> {
    tx: &'a SyncSender<Msg>,
    c: &'a Counters,
    last: [Option<u64>; N],
    pushed: u64,
    finished_at: Option<u64>,
}

impl Drain<'_> {
    fn take(&mut self, now: u64, wire: Wire) {
        let k = wire.service_index();
        self.c.received[k].fetch_add(1, Ordering::Relaxed);
        // PlantTiming's seq is the answered state's in lockstep (0, 20, 40, ...): no counter.
        let counted = !matches!(wire, Wire::PlantTiming(_));
        if let Some(seq) = wire.seq().filter(|_| counted) {
            match self.last[k] {
                // A gap: samples the subscriber's buffer dropped (publishers number +1 per
                // message). The same seq again is a lockstep retransmit; a smaller one a
                // restarted publisher (numbering begins again).
                Some(prev) if seq > prev + 1 => {
                    self.c.lost_in_transport[k].fetch_add(seq - prev - 1, Ordering::Relaxed);
                }
                None => self.c.first_seq[k].store(seq, Ordering::Relaxed),
                _ => {}
            }
            self.last[k] = Some(seq);
            self.c.last_seq[k].store(seq, Ordering::Relaxed);
        }
        if let Wire::ControllerStatus(s) = &wire {
            if s.flags & msgs::status_flags::FINISHED != 0 && self.finished_at.is_none() {
                self.finished_at = Some(now);
            }
        }
        match self.tx.try_send(Msg { log_time_ns: now, wire }) {
            Ok(()) => {
                self.pushed += 1;
                let depth = self.pushed.saturating_sub(self.c.written.load(Ordering::Relaxed));
                self.c.queue_high_water.fetch_max(depth, Ordering::Relaxed);
            }
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.c.lost_in_queue[k].fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Everything queued on every service; returns how many samples.
    fn round(&mut self, s: &Subs) -> usize {
        let now = transport::clock::now_ns();
        let max = |k: usize| s.buffers[k].max(1);
        let mut n = 0;
        // A receive error (a publisher that died mid-write) only means no sample this round.
        n +=
            s.js.drain(max(0), |m| self.take(now, Wire::JointState(*m)))
                .unwrap_or(0);
        n +=
            s.tc.drain(max(1), |m| self.take(now, Wire::TorqueCommand(*m)))
                .unwrap_or(0);
        n +=
            s.cs.drain(max(2), |m| self.take(now, Wire::ControllerStatus(*m)))
                .unwrap_or(0);
        n +=
            s.lt.drain(max(3), |m| self.take(now, Wire::LoopTiming(*m)))
                .unwrap_or(0);
        n +=
            s.pt.drain(max(4), |m| self.take(now, Wire::PlantTiming(*m)))
                .unwrap_or(0);
        n += s.pi.drain(max(5), |m| self.take(now, Wire::PlantInfo(*m))).unwrap_or(0);
        n += s.ev.drain(max(6), |m| self.take(now, Wire::Event(*m))).unwrap_or(0);
        n
    }
}

/// Drain until a signal, `limit_ns` after the start, or [`AFTER_FINISHED_NS`] after the
/// controller's FINISHED status; returns what ended it.
pub fn run(
    s: &Subs,
    tx: &SyncSender<Msg>,
    c: &Counters,
    stop: &transport::process::StopFlag,
    limit_ns: Option<u64>,
) -> &'static str {
    for k in 0..N {
        c.first_seq[k].store(u64::MAX, Ordering::Relaxed);
        c.last_seq[k].store(u64::MAX, Ordering::Relaxed);
    }
    let mut d = Drain {
        tx,
        c,
        last: [None; N],
        pushed: 0,
        finished_at: None,
    };
    let t0 = transport::clock::now_ns();
    let ended_by = loop {
        let got = d.round(s);
        let now = transport::clock::now_ns();
        if stop.is_set() {
            break "signal";
        }
        if limit_ns.is_some_and(|l| now - t0 >= l) {
            break "duration";
        }
        if d.finished_at.is_some_and(|f| now - f >= AFTER_FINISHED_NS) && got == 0 {
            break "controller finished";
        }
        if got == 0 {
            std::thread::sleep(POLL);
        }
    };
    // What arrived while deciding to stop.
    while d.round(s) > 0 {}
    ended_by
}

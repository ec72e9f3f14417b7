//! The drain: copy every message the source hands over into the queue, and count what is lost.

use recording::source::N;
use recording::{Msg, Source, Wire};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::OnceLock;
use std::time::Duration;

/// Poll period when the source had nothing. The local buffers hold seconds of a 1 kHz run (and
/// about 100 ms of lockstep), so 5 ms loses nothing, and waking 200 times a second instead of
/// 1000 competes less with the control loop for a core.
const POLL: Duration = Duration::from_millis(5);
/// After the controller reported FINISHED: how long to keep draining for the plant's last
/// messages (its final timing, a lockstep END_OF_RUN state).
const AFTER_FINISHED_NS: u64 = 200_000_000;
/// A source that broke is attached again at most this often.
const REATTACH_EVERY_NS: u64 = 250_000_000;

/// Counts per service (index into [`recording::wire::SERVICES`]), shared with the writer.
#[derive(Default)]
pub struct Counters {
    pub received: [AtomicU64; N],
    /// Messages missing between two received ones (`seq` gaps) that the source does not account
    /// for: locally the iceoryx2 buffer overflowed; remotely lost on the link.
    pub lost_in_transport: [AtomicU64; N],
    /// Messages the full queue refused.
    pub lost_in_queue: [AtomicU64; N],
    /// Dropped upstream of the source, as it reports them (a gateway's full queue).
    pub lost_upstream: [AtomicU64; N],
    /// Left out on purpose upstream (a gateway's `--state-rate`): gaps that are not losses.
    pub decimated: [AtomicU64; N],
    /// First and last `seq` received (u64::MAX: none yet).
    pub first_seq: [AtomicU64; N],
    pub last_seq: [AtomicU64; N],
    /// Messages the writer has taken off the queue (for the queue's depth).
    pub written: AtomicU64,
    pub queue_high_water: AtomicU64,
    pub ended_by: OnceLock<&'static str>,
}

struct Drain<'a> {
    tx: &'a SyncSender<Msg>,
    c: &'a Counters,
    last: [Option<u64>; N],
    /// Every `seq` gap, whatever its cause.
    gaps: [u64; N],
    pushed: u64,
    finished_at: Option<u64>,
}

impl Drain<'_> {
    fn take(&mut self, m: Msg) {
        let k = m.wire.service_index();
        self.c.received[k].fetch_add(1, Ordering::Relaxed);
        // PlantTiming's seq is the answered state's in lockstep (0, 20, 40, ...): no counter.
        let counted = !matches!(m.wire, Wire::PlantTiming(_));
        if let Some(seq) = m.wire.seq().filter(|_| counted) {
            match self.last[k] {
                // A gap: publishers number +1 per message. The same seq again is a lockstep
                // retransmit; a smaller one a restarted publisher (numbering begins again).
                Some(prev) if seq > prev + 1 => self.gaps[k] += seq - prev - 1,
                None => self.c.first_seq[k].store(seq, Ordering::Relaxed),
                _ => {}
            }
            self.last[k] = Some(seq);
            self.c.last_seq[k].store(seq, Ordering::Relaxed);
        }
        if let Wire::ControllerStatus(s) = &m.wire {
            if s.flags & msgs::status_flags::FINISHED != 0 && self.finished_at.is_none() {
                self.finished_at = Some(m.log_time_ns);
            }
        }
        match self.tx.try_send(m) {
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

    /// Split the gaps: what the source dropped upstream or decimated on purpose is its own;
    /// the rest was lost on the way to this process.
    fn account(&mut self, src: &dyn Source) {
        let up = src.upstream();
        for k in 0..N {
            let explained = up.dropped[k] + up.decimated[k];
            self.c.lost_upstream[k].store(up.dropped[k], Ordering::Relaxed);
            self.c.decimated[k].store(up.decimated[k], Ordering::Relaxed);
            self.c.lost_in_transport[k].store(self.gaps[k].saturating_sub(explained), Ordering::Relaxed);
        }
    }

    /// Everything the source has; the number of messages (0 after an error, which is logged
    /// when it differs from the last one and detaches the source to attach it again).
    fn round(&mut self, src: &mut dyn Source, broken: &mut Option<String>) -> usize {
        match src.drain(&mut |m| self.take(m)) {
            Ok(n) => {
                if n > 0 {
                    self.account(src);
                }
                n
            }
            Err(e) => {
                let why = format!("{e:#}");
                if broken.as_deref() != Some(why.as_str()) {
                    tracing::warn!("{}: {why}; attaching again", src.describe());
                    *broken = Some(why);
                }
                src.detach();
                0
            }
        }
    }
}

/// Drain until a signal, `limit_ns` after the start, or [`AFTER_FINISHED_NS`] after the
/// controller's FINISHED status; returns what ended it. The source is attached.
pub fn run(
    src: &mut dyn Source,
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
        gaps: [0; N],
        pushed: 0,
        finished_at: None,
    };
    let mut broken = None;
    let mut last_attach = 0;
    let t0 = transport::clock::now_ns();
    let ended_by = loop {
        let got = d.round(src, &mut broken);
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
        if !src.attached() && now - last_attach >= REATTACH_EVERY_NS {
            last_attach = now;
            match src.attach() {
                Ok(()) => broken = None,
                Err(e) => tracing::debug!("{}: cannot attach: {e:#}", src.describe()),
            }
        }
        if got == 0 {
            std::thread::sleep(POLL);
        }
    };
    // What arrived while deciding to stop.
    while d.round(src, &mut broken) > 0 {}
    d.account(src);
    ended_by
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{ControllerStatus, JointState};
    use recording::{Presence, Upstream};

    /// A gateway as the recorder sees it: JointState every other message (decimated), one
    /// more left out of the numbering as dropped upstream, one lost on the link, then FINISHED.
    struct Fake {
        batches: Vec<Vec<Wire>>,
        upstream: Upstream,
        attached: bool,
    }

    impl Source for Fake {
        fn attach(&mut self) -> anyhow::Result<()> {
            self.attached = true;
            Ok(())
        }
        fn detach(&mut self) {
            self.attached = false;
        }
        fn attached(&self) -> bool {
            self.attached
        }
        fn drain(&mut self, each: &mut dyn FnMut(Msg)) -> anyhow::Result<usize> {
            let Some(batch) = (!self.batches.is_empty()).then(|| self.batches.remove(0)) else {
                return Ok(0);
            };
            let n = batch.len();
            for (i, wire) in batch.into_iter().enumerate() {
                each(Msg {
                    log_time_ns: transport::clock::now_ns() + i as u64,
                    wire,
                });
            }
            Ok(n)
        }
        fn presence(&mut self, _: &str) -> Presence {
            Presence::Alive
        }
        fn info(&mut self) -> Option<records::InstanceInfo> {
            None
        }
        fn upstream(&self) -> Upstream {
            self.upstream
        }
        fn describe(&self) -> String {
            "fake".into()
        }
    }

    fn js(seq: u64) -> Wire {
        Wire::JointState(JointState {
            seq,
            ..Default::default()
        })
    }

    #[test]
    fn gaps_a_source_decimated_are_not_losses_and_its_drops_are_lost_upstream() {
        // Sent upstream: 0..=20. Decimated: the odd ones (10). Dropped by the gateway: 8.
        // Lost on the link: 14. Received: 0, 2, 4, 6, 10, 12, 16, 18, 20.
        let received = [0, 2, 4, 6, 10, 12, 16, 18, 20];
        let mut up = Upstream::default();
        up.decimated[0] = 10;
        up.dropped[0] = 1;
        let finished = Wire::ControllerStatus(ControllerStatus {
            flags: msgs::status_flags::FINISHED,
            ..Default::default()
        });
        let mut src = Fake {
            batches: vec![
                received[..4].iter().map(|&s| js(s)).collect(),
                received[4..].iter().map(|&s| js(s)).chain([finished]).collect(),
            ],
            upstream: up,
            attached: true,
        };
        let (tx, rx) = std::sync::mpsc::sync_channel(64);
        let c = Counters::default();
        let ended = run(&mut src, &tx, &c, &transport::process::StopFlag::manual(), None);
        assert_eq!(ended, "controller finished");
        let get = |a: &[AtomicU64; N]| a[0].load(Ordering::Relaxed);
        assert_eq!(get(&c.received), received.len() as u64);
        assert_eq!(get(&c.decimated), 10);
        assert_eq!(get(&c.lost_upstream), 1);
        // 12 numbers missing in all: 10 decimated, 1 dropped upstream, 1 lost on the way here.
        assert_eq!(get(&c.lost_in_transport), 1);
        assert_eq!(get(&c.first_seq), 0);
        assert_eq!(get(&c.last_seq), 20);
        let queued: Vec<u64> = rx.try_iter().filter_map(|m| m.wire.seq()).collect();
        assert_eq!(queued.len(), received.len() + 1);
    }

    #[test]
    fn a_full_queue_counts_what_it_refused() {
        let mut src = Fake {
            batches: vec![(0..10).map(js).collect()],
            upstream: Upstream::default(),
            attached: true,
        };
        let (tx, _rx) = std::sync::mpsc::sync_channel(4);
        let c = Counters::default();
        let ended = run(&mut src, &tx, &c, &transport::process::StopFlag::manual(), Some(1));
        assert_eq!(ended, "duration");
        assert_eq!(c.lost_in_queue[0].load(Ordering::Relaxed), 6);
        assert_eq!(c.lost_in_transport[0].load(Ordering::Relaxed), 0);
    }
}

//! The guard's events on their way to the `events` service: a fixed queue filled on the loop
//! thread and sent by it with each status (iceoryx2 0.10's `ipc::Service` ports are not `Send`,
//! so the logger thread could not publish them). No allocation, no lock: an array and counters.

use crate::guard::What;
use arm_core::safety::{Rejection, SafeReason};
use msgs::{event_kind, ControllerEvent};

/// Events queued between two status publishes.
pub const CAPACITY: usize = 64;

pub struct Outbox {
    queue: [ControllerEvent; CAPACITY],
    len: usize,
    /// Events not queued so far (collapsed repeats and overflow).
    dropped: u64,
    /// The next event's `seq`.
    seq: u64,
}

impl Default for Outbox {
    fn default() -> Self {
        Self {
            queue: [ControllerEvent::default(); CAPACITY],
            len: 0,
            dropped: 0,
            seq: 0,
        }
    }
}

impl Outbox {
    /// Queue one event. A repeat of one still waiting (same kind and code) is counted instead,
    /// so a state rejected every tick sends one event per status period, its `dropped` telling
    /// how many it stands for; the state transitions (safe, resumed) are never collapsed.
    #[inline]
    pub fn push(&mut self, stamp_ns: u64, t: f64, what: &What) {
        let (kind, code, state_seq, value, threshold) = wire(what);
        let transition = matches!(kind, event_kind::SAFE | event_kind::RESUMED);
        let waiting = &self.queue[..self.len];
        let repeat = !transition && waiting.iter().any(|e| e.kind == kind && e.code == code);
        if repeat || self.len == CAPACITY {
            self.dropped += 1;
            return;
        }
        self.queue[self.len] = ControllerEvent {
            seq: 0,
            stamp_ns,
            t,
            kind,
            code,
            state_seq,
            value,
            threshold,
            dropped: self.dropped,
        };
        self.len += 1;
    }

    /// Hand every queued event to `send`, oldest first, numbered from 0 across the run; the
    /// queue is empty afterwards (also when `send` fails: the run ends on that error anyway).
    pub fn drain<E>(&mut self, mut send: impl FnMut(ControllerEvent) -> Result<(), E>) -> Result<usize, E> {
        let n = self.len;
        self.len = 0;
        for i in 0..n {
            let mut e = self.queue[i];
            e.seq = self.seq;
            self.seq += 1;
            send(e)?;
        }
        Ok(n)
    }

    /// Events handed out so far.
    #[cfg(test)]
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// Events not queued so far.
    #[cfg(test)]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// (kind, code, state_seq, value, threshold) of an event, as docs/WIRE.md ("Event kinds") gives.
fn wire(what: &What) -> (u32, u32, u64, f64, f64) {
    match *what {
        What::Safe(reason) => (event_kind::SAFE, reason as u32, 0, 0.0, 0.0),
        What::Resumed => (event_kind::RESUMED, 0, 0, 0.0, 0.0),
        What::Rejected { seq, why } => {
            let (value, threshold) = rejection_measure(&why);
            (event_kind::REJECTED, u32::from(why.kind().0) + 1, seq, value, threshold)
        }
        What::PlantRestarted { seq } => (event_kind::PLANT_RESTARTED, 0, seq, 0.0, 0.0),
        What::PlantChanged => (event_kind::PLANT_CHANGED, 0, 0, 0.0, 0.0),
        What::PlantInvalid(d) => (event_kind::PLANT_INVALID, d.code(), 0, 0.0, 0.0),
        What::PlantRestored => (event_kind::PLANT_RESTORED, 0, 0, 0.0, 0.0),
        What::LawFault(f) => (event_kind::LAW_FAULT, 0, 0, f.measure, f.threshold),
        What::OperatorStop(_) => (event_kind::SAFE, SafeReason::OperatorStop as u32, 0, 0.0, 0.0),
        What::OperatorResume(_) => (event_kind::RESUMED, 0, 0, 0.0, 0.0),
    }
}

/// The offending value of a rejected state and the limit it crossed, where there is one.
fn rejection_measure(why: &Rejection) -> (f64, f64) {
    match *why {
        Rejection::NonFinite { value, .. } => (value, 0.0),
        Rejection::OutOfLimits { value, lo, hi, .. } => (value, if value < lo { lo } else { hi }),
        Rejection::FutureStamp { ahead_ns, tolerance_ns } => (ahead_ns as f64, tolerance_ns as f64),
        Rejection::TooOld { age_ns, max_ns } => (age_ns as f64, max_ns as f64),
        Rejection::WrongDof { got } => (f64::from(got), 0.0),
        Rejection::Sequence { got, last } => (got as f64, last as f64),
        Rejection::StampBackwards { got, last } => (got as f64, last as f64),
        Rejection::SeqSkip { got, want } => (got as f64, want as f64),
        Rejection::LockstepStamp { got, want } => (got as f64, want as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_core::safety::Field;

    fn out_of_limits(seq: u64) -> What {
        What::Rejected {
            seq,
            why: Rejection::OutOfLimits {
                field: Field::Q,
                joint: 0,
                value: 0.7,
                lo: -3.0,
                hi: 0.5,
            },
        }
    }

    fn sent(o: &mut Outbox) -> Vec<ControllerEvent> {
        let mut v = Vec::new();
        o.drain(|e| {
            v.push(e);
            Ok::<(), ()>(())
        })
        .unwrap();
        v
    }

    #[test]
    fn a_rejection_every_tick_is_one_event_per_drain_and_the_rest_is_counted() {
        let mut o = Outbox::default();
        o.push(10, 0.1, &out_of_limits(100));
        o.push(11, 0.1, &What::Safe(SafeReason::BadState));
        for k in 101..120 {
            o.push(k, 0.1, &out_of_limits(k));
        }
        let a = sent(&mut o);
        assert_eq!(a.len(), 2, "{a:?}");
        assert_eq!(
            (
                a[0].kind,
                a[0].code,
                a[0].state_seq,
                a[0].value,
                a[0].threshold,
                a[0].seq
            ),
            (event_kind::REJECTED, 3, 100, 0.7, 0.5, 0)
        );
        assert_eq!(
            (a[1].kind, a[1].code, a[1].seq, a[1].dropped),
            (event_kind::SAFE, 2, 1, 0)
        );
        for k in 120..140 {
            o.push(k, 0.12, &out_of_limits(k));
        }
        o.push(200, 0.2, &What::Resumed);
        let b = sent(&mut o);
        assert_eq!(b.len(), 2, "{b:?}");
        // 19 repeats collapsed before the second period's first rejection, 19 more after it.
        assert_eq!((b[0].seq, b[0].state_seq, b[0].dropped), (2, 120, 19));
        assert_eq!((b[1].kind, b[1].dropped), (event_kind::RESUMED, 38));
        assert_eq!(o.dropped(), 38);
    }

    #[test]
    fn transitions_are_never_collapsed_and_a_full_queue_counts_the_overflow() {
        let mut o = Outbox::default();
        for k in 0..CAPACITY as u64 + 10 {
            let what = if k % 2 == 0 {
                What::Safe(SafeReason::Stale)
            } else {
                What::Resumed
            };
            o.push(k, k as f64, &what);
        }
        let a = sent(&mut o);
        assert_eq!(a.len(), CAPACITY);
        assert!(a
            .iter()
            .enumerate()
            .all(|(i, e)| e.seq == i as u64 && e.stamp_ns == i as u64));
        assert_eq!(o.dropped(), 10);
        assert!(sent(&mut o).is_empty());
    }
}

//! The writer thread: raw and JSON channels, chunks flushed to the OS, counts each second and at
//! the end.

use super::drain::Counters;
use super::meta::Meta;
use anyhow::Result;
use recording::json::{Encoder, RECORDER_TOPIC};
use recording::wire::SERVICES;
use recording::writer::ChannelId;
use recording::{Msg, Writer};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::Duration;

/// A chunk ends at least this often: a `kill -9` of the recorder loses at most the messages of
/// the last this-long (plus what was still queued).
pub const FLUSH_EVERY_NS: u64 = 250_000_000;
/// The `/recorder` channel and the "losing" log line: once a second.
const REPORT_EVERY_NS: u64 = 1_000_000_000;

pub struct Sink {
    pub writer: Writer,
    pub counters: Arc<Counters>,
    pub meta: Meta,
    pub buffers: [usize; SERVICES.len()],
    pub end_report: Option<PathBuf>,
    pub path: PathBuf,
    /// The source, as it describes itself.
    pub source: String,
}

/// The counts at one time, by service name: the `/recorder` messages and `recorder_end`.
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct Counts {
    pub received: BTreeMap<String, u64>,
    pub lost_in_transport: BTreeMap<String, u64>,
    pub lost_in_queue: BTreeMap<String, u64>,
    /// Dropped before the source (a gateway's full queue): lost too.
    #[serde(default)]
    pub lost_upstream: BTreeMap<String, u64>,
    /// Left out on purpose upstream (a gateway's `--state-rate`): not lost.
    #[serde(default)]
    pub decimated: BTreeMap<String, u64>,
    pub queue_high_water: u64,
    pub buffer_size: BTreeMap<String, u64>,
}

/// First and last `seq` received on one service (none: nothing received).
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct SeqSpan {
    pub first: Option<u64>,
    pub last: Option<u64>,
}

/// What the recorder reports at its end: the `recorder_end` metadata's `json` entry, and the
/// file `armctl run` reads for its summary line.
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct EndReport {
    pub counts: Counts,
    pub seq: BTreeMap<String, SeqSpan>,
    pub ended_by: String,
    pub received_total: u64,
    pub lost_total: u64,
}

impl Counts {
    pub fn received_total(&self) -> u64 {
        self.received.values().sum()
    }
    pub fn lost_total(&self) -> u64 {
        self.lost_in_transport.values().sum::<u64>()
            + self.lost_in_queue.values().sum::<u64>()
            + self.lost_upstream.values().sum::<u64>()
    }
}

fn counts(c: &Counters, buffers: &[usize]) -> Counts {
    let by_service = |a: &[std::sync::atomic::AtomicU64]| -> BTreeMap<String, u64> {
        SERVICES
            .iter()
            .zip(a)
            .map(|((s, _), v)| (s.to_string(), v.load(Ordering::Relaxed)))
            .collect()
    };
    Counts {
        received: by_service(&c.received),
        lost_in_transport: by_service(&c.lost_in_transport),
        lost_in_queue: by_service(&c.lost_in_queue),
        lost_upstream: by_service(&c.lost_upstream),
        decimated: by_service(&c.decimated),
        queue_high_water: c.queue_high_water.load(Ordering::Relaxed),
        buffer_size: SERVICES
            .iter()
            .zip(buffers)
            .map(|((s, _), b)| (s.to_string(), *b as u64))
            .collect(),
    }
}

impl Sink {
    pub fn run(mut self, rx: Receiver<Msg>) -> Result<Counts> {
        // Below the drain and the control loop in the scheduler's eyes: the queue absorbs the
        // delay (raising one's own nice value needs no privilege).
        // SAFETY: setpriority on this thread's own id (Linux: a per-thread nice value).
        unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 10) };
        for (name, entries) in std::mem::take(&mut self.meta.records) {
            self.writer.metadata(&name, entries)?;
        }
        let mut enc = Encoder::new(self.meta.names.clone());
        let mut json = [ChannelId(0); SERVICES.len()];
        for (i, (service, type_name)) in SERVICES.iter().enumerate() {
            json[i] = self.writer.add_json_channel(
                &recording::json_topic(service),
                &recording::json::schema_name(type_name),
                &enc.schema(i),
            )?;
        }
        let own = self.writer.add_json_channel(
            RECORDER_TOPIC,
            "armctl.json.Recorder",
            &recording::json::recorder_schema(),
        )?;
        tracing::info!(
            "recording {} to {} (names from the {}, subscriber buffers {:?})",
            self.source,
            self.path.display(),
            self.meta.names_from,
            self.buffers
        );
        self.writer.flush()?;
        let c = &*self.counters;
        let mut last_flush = transport::clock::now_ns();
        let mut last_report = last_flush;
        let mut lost_reported = 0;
        let mut written = 0u64;
        loop {
            let disconnected = match rx.recv_timeout(Duration::from_millis(20)) {
                Ok(m) => {
                    self.writer.write_raw(&m)?;
                    let k = m.wire.service_index();
                    let text = enc.encode(&m.wire);
                    self.writer
                        .write_json(json[k], m.log_time_ns, m.wire.stamp_ns(), text)?;
                    written += 1;
                    c.written.store(written, Ordering::Relaxed);
                    false
                }
                Err(RecvTimeoutError::Timeout) => false,
                Err(RecvTimeoutError::Disconnected) => true,
            };
            let now = transport::clock::now_ns();
            if now - last_report >= REPORT_EVERY_NS || disconnected {
                last_report = now;
                let snap = counts(c, &self.buffers);
                let text = serde_json::to_vec(&snap)?;
                self.writer.write_json(own, now, now, &text)?;
                let lost = snap.lost_total();
                if lost > lost_reported {
                    tracing::warn!(
                        "losing messages: {} so far (in transport {:?}, in the queue {:?}, upstream {:?})",
                        lost,
                        snap.lost_in_transport,
                        snap.lost_in_queue,
                        snap.lost_upstream
                    );
                    lost_reported = lost;
                }
            }
            if now - last_flush >= FLUSH_EVERY_NS {
                last_flush = now;
                self.writer.flush()?;
            }
            if disconnected {
                break;
            }
        }
        let end = counts(c, &self.buffers);
        let mut entries = BTreeMap::new();
        let mut seqs = BTreeMap::new();
        for (k, (service, _)) in SERVICES.iter().enumerate() {
            let (first, last) = (
                c.first_seq[k].load(Ordering::Relaxed),
                c.last_seq[k].load(Ordering::Relaxed),
            );
            let some = |v: u64| (v != u64::MAX).then_some(v);
            seqs.insert(
                service.to_string(),
                SeqSpan {
                    first: some(first),
                    last: some(last),
                },
            );
        }
        let json_end = EndReport {
            received_total: end.received_total(),
            lost_total: end.lost_total(),
            counts: end,
            seq: seqs,
            ended_by: c.ended_by.get().copied().unwrap_or("unknown").to_string(),
        };
        entries.insert("json".to_string(), serde_json::to_string(&json_end)?);
        entries.insert("lost_total".to_string(), json_end.lost_total.to_string());
        entries.insert("received_total".to_string(), json_end.received_total.to_string());
        self.writer.metadata("recorder_end", entries)?;
        self.writer.finish()?;
        if let Some(p) = &self.end_report {
            std::fs::write(p, serde_json::to_string_pretty(&json_end)? + "\n")?;
        }
        Ok(json_end.counts)
    }
}

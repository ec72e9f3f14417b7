//! `armctl record`: every message of an instance into an MCAP file (docs/RECORDING.md).
//!
//! Two threads, so that writing never delays receiving:
//! - the drain (this thread) only copies samples out of iceoryx2 into a preallocated queue,
//!   polling every subscriber every few milliseconds (no listeners: a listener would cost every
//!   publisher one more syscall per sample), and counts what is lost: gaps in each service's
//!   `seq` (its iceoryx2 buffer overflowed) and messages the full queue refused;
//! - the writer ([`sink`]) encodes raw and JSON messages, ends a chunk at least every
//!   [`sink::FLUSH_EVERY`] (what a `kill -9` of the recorder can lose), and writes the counts
//!   each second (`/recorder`) and at the end (`recorder_end`).

mod drain;
mod meta;
mod sink;

pub use sink::EndReport;

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The instance to record.
    #[arg(long, value_parser = transport::process::instance_name)]
    pub instance: String,
    /// The MCAP file to write (replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// The instance's scenario: its text and resolved form go into the file's metadata, and its
    /// joint and parameter names name the JSON fields when the instance has not registered them.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Stop after this many seconds [default: when the controller has finished, or on
    /// SIGINT/SIGTERM].
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Write the end counts (the `recorder_end` record, JSON) to this file too (`armctl run`).
    #[arg(long, hide = true)]
    pub end_report: Option<PathBuf>,
}

/// Queue between drain and writer, in messages: about 2 s of a 1 kHz run (every service), or
/// a writer stall that long. Preallocated (`sync_channel`), so the drain never allocates.
pub const QUEUE_CAPACITY: usize = 16 * 1024;

pub fn run(a: RecordArgs) -> ExitCode {
    let scenario = match &a.scenario {
        Some(p) => match scenario::load(p) {
            Ok(s) => Some(s),
            Err(e) => return transport::process::bad_input("armctl record", e),
        },
        None => None,
    };
    let stop = match transport::process::stop_flag_or_exit("armctl record") {
        Ok(s) => s,
        Err(code) => return code,
    };
    match record(&a, scenario.as_ref(), stop) {
        Ok(line) => {
            println!("armctl record: {line}");
            ExitCode::from(transport::process::EXIT_OK)
        }
        Err(e) => transport::process::finish::<String>("armctl record", Err(e)),
    }
}

fn record(a: &RecordArgs, scenario: Option<&scenario::Scenario>, stop: transport::process::StopFlag) -> Result<String> {
    let ep = transport::ipc::Endpoint::new(&a.instance, "recorder")?;
    // Subscribe first, create the file second: `armctl run` starts the plant once the file
    // exists, so nothing is published before the recorder listens.
    let subs = drain::Subs::new(&ep)?;
    for (k, (service, _)) in recording::wire::SERVICES.iter().enumerate() {
        if subs.buffers[k] < transport::ipc::max_buffer(service) {
            tracing::warn!(
                "service {service} of {} was created with a subscriber buffer of {} (an older bridge?): recording it with that buffer, so a stall of the recorder loses samples sooner",
                a.instance,
                subs.buffers[k]
            );
        }
    }
    if let Some(parent) = a.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let writer = recording::Writer::create(&a.out)?;
    let counters = Arc::new(drain::Counters::default());
    let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_CAPACITY);
    let meta = meta::gather(&a.instance, scenario, a.scenario.as_deref());
    let sink = sink::Sink {
        writer,
        counters: counters.clone(),
        meta,
        buffers: subs.buffers,
        end_report: a.end_report.clone(),
        path: a.out.clone(),
    };
    let writer_thread = std::thread::Builder::new()
        .name("record-writer".into())
        .spawn(move || sink.run(rx))
        .context("cannot start the writer thread")?;
    let limit_ns = a.duration.map(|d| (d * 1e9) as u64);
    let ended_by = drain::run(&subs, &tx, &counters, &stop, limit_ns);
    let _ = counters.ended_by.set(ended_by);
    drop(tx);
    let end = writer_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
    Ok(format!(
        "{}: {} messages, lost {} (in transport {}, in the queue {}), ended by {ended_by}",
        a.out.display(),
        end.received_total(),
        end.lost_total(),
        end.lost_in_transport.values().sum::<u64>(),
        end.lost_in_queue.values().sum::<u64>(),
    ))
}

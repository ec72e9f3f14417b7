//! `armctl record`: every message of an instance into an MCAP file (docs/RECORDING.md).
//!
//! Two threads, so that writing never delays receiving:
//! - the drain (this thread) only copies messages from the source into a preallocated queue,
//!   polling it every few milliseconds, and counts what is lost: gaps in each service's `seq`
//!   and messages the full queue refused. The source is this host's shared memory
//!   (`transport::source::Local`, deep subscribers without listeners: a listener would cost
//!   every publisher one more syscall per sample) or, with `--zenoh`, an instance's gateway on
//!   another host (`remote::source::RemoteSource`), whose own drops count as lost upstream and
//!   whose decimation (`--state-rate`) as no loss;
//! - the writer ([`sink`]) encodes raw and JSON messages, ends a chunk at least every
//!   [`sink::FLUSH_EVERY`] (what a `kill -9` of the recorder can lose), and writes the counts
//!   each second (`/recorder`) and at the end (`recorder_end`).

mod drain;
mod meta;
mod sink;

pub use sink::EndReport;

use anyhow::{Context, Result};
use recording::source::N;
use recording::wire::SERVICES;
use recording::{Interest, Source};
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
    /// Record an instance on another host through its zenoh gateway (`armctl gateway`).
    #[command(flatten)]
    pub zenoh: remote::ZenohArgs,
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

/// The source: a zenoh gateway's when `--zenoh` options are given, else this host's shared
/// memory. Attached: subscribed before the file exists (`armctl run` starts the plant once it
/// does, so nothing is published before the recorder listens).
fn source(a: &RecordArgs) -> Result<(Box<dyn Source>, [usize; N])> {
    if a.zenoh.given() {
        let mut src = remote::source::RemoteSource::new(&a.zenoh, &a.instance, Interest::ALL)?;
        src.attach()?;
        // No local queue: what the link loses shows as gaps.
        return Ok((Box::new(src), [0; N]));
    }
    let mut src = transport::source::Local::new(&a.instance, Interest::ALL).with_role("recorder");
    src.attach()?;
    let buffers = src.buffers();
    for (k, (service, _)) in SERVICES.iter().enumerate() {
        if buffers[k] < transport::ipc::max_buffer(service) {
            tracing::warn!(
                "service {service} of {} was created with a subscriber buffer of {} (an older bridge?): recording it with that buffer, so a stall of the recorder loses samples sooner",
                a.instance,
                buffers[k]
            );
        }
    }
    Ok((Box::new(src), buffers))
}

fn record(a: &RecordArgs, scenario: Option<&scenario::Scenario>, stop: transport::process::StopFlag) -> Result<String> {
    let (mut src, buffers) = source(a)?;
    if let Some(parent) = a.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let writer = recording::Writer::create(&a.out)?;
    let counters = Arc::new(drain::Counters::default());
    let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_CAPACITY);
    let meta = meta::gather(src.as_mut(), &a.instance, scenario, a.scenario.as_deref());
    let sink = sink::Sink {
        writer,
        counters: counters.clone(),
        meta,
        buffers,
        end_report: a.end_report.clone(),
        path: a.out.clone(),
        source: src.describe(),
    };
    let writer_thread = std::thread::Builder::new()
        .name("record-writer".into())
        .spawn(move || sink.run(rx))
        .context("cannot start the writer thread")?;
    let limit_ns = a.duration.map(|d| (d * 1e9) as u64);
    let ended_by = drain::run(src.as_mut(), &tx, &counters, &stop, limit_ns);
    let _ = counters.ended_by.set(ended_by);
    drop(tx);
    let end = writer_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
    let sum = |m: &std::collections::BTreeMap<String, u64>| m.values().sum::<u64>();
    // Upstream counts only where a source has an upstream (a gateway).
    let upstream = match (sum(&end.lost_upstream), sum(&end.decimated)) {
        (0, 0) => String::new(),
        (l, d) => format!(", lost upstream {l}; decimated upstream {d} (not lost)"),
    };
    Ok(format!(
        "{}: {} messages, lost {} (in transport {}, in the queue {}{upstream}), ended by {ended_by}",
        a.out.display(),
        end.received_total(),
        end.lost_total(),
        sum(&end.lost_in_transport),
        sum(&end.lost_in_queue),
    ))
}

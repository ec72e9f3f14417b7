//! `armctl gateway`: one instance's iceoryx2 services on zenoh (docs/ZENOH.md).
//!
//! Two threads and the zenoh callbacks: the drain thread reads the instance through a
//! `transport::source::Local` (every message) into a bounded queue, never waiting (a full queue
//! is a counted drop); the publisher thread puts each message on zenoh (raw, and JSON while
//! someone subscribes to it) and the 1 Hz `.../gateway` report. The `.../snapshot` and
//! `.../control` queryables answer from zenoh's own threads.

mod forward;
mod pace;
mod serve;

use anyhow::Result;
use remote::{keys, ZenohArgs};
use std::process::ExitCode;
use std::sync::Arc;
use transport::process::{EXIT_CONFIG, EXIT_OK, EXIT_RUNTIME};
use zenoh::Wait;

pub use forward::Counters;

#[derive(Debug, clap::Args)]
pub struct GatewayArgs {
    /// The instance to forward.
    #[arg(long, value_parser = transport::process::instance_name)]
    pub instance: String,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Forward JointState and TorqueCommand at most at this rate (Hz), the rest counted as
    /// decimated; default: every message.
    #[arg(long, value_name = "HZ")]
    pub state_rate: Option<f64>,
    /// The host name in the keys (`armctl/<host>/<instance>`); default: this machine's name.
    #[arg(long = "host", id = "gateway_host", value_name = "NAME")]
    pub host: Option<String>,
    /// Answer remote Stop requests (through the instance's local control service). Needs
    /// access control or TLS in the zenoh configuration, or --insecure-remote-stop.
    #[arg(long)]
    pub allow_remote_stop: bool,
    /// Allow remote stop without access control or TLS (anyone who reaches the gateway can
    /// stop the arm).
    #[arg(long, requires = "allow_remote_stop")]
    pub insecure_remote_stop: bool,
}

/// What a gateway is: its keys and options, shared by its threads and callbacks.
pub struct Gateway {
    pub host: String,
    pub instance: String,
    pub state_rate: Option<f64>,
    pub allow_remote_stop: bool,
    pub counters: Counters,
}

/// Whether a zenoh configuration protects who may send a query: access control enabled, or a
/// TLS endpoint.
fn protected(c: &zenoh::Config) -> bool {
    let acl = c.get_json("access_control/enabled").is_ok_and(|v| v.trim() == "true");
    let tls = ["listen/endpoints", "connect/endpoints"]
        .iter()
        .any(|k| c.get_json(k).is_ok_and(|v| v.contains("\"tls/")));
    acl || tls
}

pub fn run(a: GatewayArgs) -> ExitCode {
    let config = match a.zenoh.config() {
        Ok(c) => c,
        Err(e) => return transport::process::bad_input("gateway", format!("{e:#}")),
    };
    if let Some(r) = a.state_rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        return transport::process::bad_input("gateway", format!("--state-rate must be a finite number > 0, got {r}"));
    }
    if a.allow_remote_stop && !a.insecure_remote_stop && !protected(&config) {
        eprintln!(
            "gateway: --allow-remote-stop needs a zenoh configuration with access control (access_control.enabled) or a TLS endpoint (--zenoh-config FILE, docs/ZENOH.md), or --insecure-remote-stop"
        );
        return ExitCode::from(EXIT_CONFIG);
    }
    let stop = match transport::process::stop_flag_or_exit("gateway") {
        Ok(s) => s,
        Err(code) => return code,
    };
    let host = keys::host_chunk(&a.host.clone().or(a.zenoh.host.clone()).unwrap_or_else(keys::this_host));
    let gw = Arc::new(Gateway {
        host,
        instance: a.instance.clone(),
        state_rate: a.state_rate,
        allow_remote_stop: a.allow_remote_stop,
        counters: Counters::default(),
    });
    match serve(gw, config, &stop) {
        Ok(line) => {
            eprintln!("gateway: {line}");
            ExitCode::from(EXIT_OK)
        }
        Err(e) => {
            eprintln!("gateway: {e:#}");
            ExitCode::from(EXIT_RUNTIME)
        }
    }
}

/// The gateway's nice value (every thread of it).
const GATEWAY_NICE: libc::c_int = 10;

fn serve(gw: Arc<Gateway>, config: zenoh::Config, stop: &transport::process::StopFlag) -> Result<String> {
    // Below the control loop in the scheduler's eyes, as the recorder's writer: the gateway's
    // queues absorb its delays, the loop's deadlines cannot. Set before zenoh starts its
    // threads, which inherit it (Linux: a per-thread nice value; raising it needs no privilege).
    // SAFETY: setpriority on this thread's own id.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, GATEWAY_NICE) };
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening the zenoh session: {e}"))?;
    let token_key = keys::instance(&gw.host, &gw.instance);
    let _token = session
        .liveliness()
        .declare_token(&token_key)
        .wait()
        .map_err(|e| anyhow::anyhow!("liveliness token {token_key}: {e}"))?;
    let _queryables = serve::declare(&session, &gw)?;
    eprintln!(
        "gateway: instance {} on zenoh as {token_key} ({}, remote stop {})",
        gw.instance,
        gw.state_rate
            .map_or("every message".to_string(), |r| format!("states at {r} Hz")),
        if gw.allow_remote_stop { "allowed" } else { "refused" }
    );
    let (tx, rx) = std::sync::mpsc::sync_channel(forward::QUEUE);
    let pub_gw = gw.clone();
    let pub_session = session.clone();
    let pub_stop = stop.clone();
    let publisher = std::thread::Builder::new()
        .name("gateway-publish".into())
        .spawn(move || forward::publish(&pub_session, &pub_gw, rx, &pub_stop))?;
    let drained = forward::drain(&gw, tx, stop);
    let published = publisher
        .join()
        .map_err(|_| anyhow::anyhow!("the publisher thread panicked"))?;
    drained?;
    published?;
    drop(_queryables);
    let _ = session.close().wait();
    Ok(gw.counters.summary(&gw.instance))
}

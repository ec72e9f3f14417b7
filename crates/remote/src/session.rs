//! Opening a zenoh session from the command line.
//!
//! Every tool that speaks zenoh takes the same options: `--zenoh ENDPOINT` (repeatable: the
//! endpoints to connect to, e.g. `tcp/10.0.0.2:7447`), `--zenoh-listen ENDPOINT` (repeatable:
//! where to accept connections) and `--zenoh-config FILE` (a zenoh JSON5 configuration: mode,
//! TLS, access control, scouting). Endpoints given on the command line are added to the file's.
//! With explicit endpoints and no file, multicast scouting is off, so a session talks to exactly
//! what it was told to.

use anyhow::{Context, Result};
use std::path::PathBuf;
use zenoh::Wait;

/// How long [`ZenohArgs::open`] waits for a link to one of the `--zenoh` endpoints.
pub const CONNECT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohArgs {
    /// zenoh endpoint to connect to (repeatable), e.g. tcp/10.0.0.2:7447.
    #[arg(long = "zenoh", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// zenoh endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447.
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// zenoh configuration file (JSON5): mode, TLS, access control, scouting.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The host whose instance is meant, when more than one host has an instance of that name
    /// (a key chunk: `armctl/<host>/<instance>`).
    #[arg(long = "zenoh-host", value_name = "HOST")]
    pub host: Option<String>,
}

impl ZenohArgs {
    /// Whether any zenoh option was given (a tool then uses zenoh instead of shared memory).
    pub fn given(&self) -> bool {
        !self.connect.is_empty() || !self.listen.is_empty() || self.config.is_some() || self.host.is_some()
    }

    /// The zenoh configuration these options describe.
    pub fn config(&self) -> Result<zenoh::Config> {
        let mut c = match &self.config {
            Some(f) => zenoh::Config::from_file(f)
                .map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))
                .with_context(|| format!("reading the zenoh configuration {}", f.display()))?,
            None => zenoh::Config::default(),
        };
        let list = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
        let set = |c: &mut zenoh::Config, key: &str, value: &str| {
            c.insert_json5(key, value)
                .map_err(|e| anyhow::anyhow!("zenoh configuration {key} = {value}: {e}"))
        };
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", &list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", &list(&self.listen))?;
        }
        if self.config.is_none() && (!self.connect.is_empty() || !self.listen.is_empty()) {
            set(&mut c, "scouting/multicast/enabled", "false")?;
        }
        Ok(c)
    }

    /// Open the session. With `--zenoh` endpoints, wait until it is connected to one of them
    /// (at most [`CONNECT_TIMEOUT`]): a query sent before any link is up finds nothing, and a
    /// wrong endpoint is better said than taken for an empty network.
    pub fn open(&self) -> Result<zenoh::Session> {
        let c = self.config()?;
        let session = zenoh::open(c)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the zenoh session: {e}"))?;
        if self.connect.is_empty() {
            return Ok(session);
        }
        let t0 = std::time::Instant::now();
        loop {
            let info = session.info();
            if info.peers_zid().wait().next().is_some() || info.routers_zid().wait().next().is_some() {
                return Ok(session);
            }
            if t0.elapsed() > CONNECT_TIMEOUT {
                anyhow::bail!(
                    "could not connect to zenoh endpoint {} within {:.0} s",
                    self.connect.join(", "),
                    CONNECT_TIMEOUT.as_secs_f64()
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
}

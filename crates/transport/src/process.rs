//! Process conventions shared by every node: exit codes, logging, and the stop flag that
//! SIGINT/SIGTERM set.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit code for a run that ended normally.
pub const EXIT_OK: u8 = 0;
/// Exit code for a failure at run time (IPC, peer, numerical fault).
pub const EXIT_RUNTIME: u8 = 1;
/// Exit code for bad input: configuration or command line.
pub const EXIT_CONFIG: u8 = 2;

/// Log to stderr, `info` by default, overridable with `RUST_LOG`.
pub fn init_logging(component: &'static str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
    tracing::debug!(component, "logging initialised");
}

/// A flag set by SIGINT, SIGTERM or SIGHUP. The loops poll it; nothing else happens in the
/// signal handler.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    pub fn install() -> anyhow::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        ctrlc::set_handler(move || f.store(true, Ordering::SeqCst))?;
        Ok(Self(flag))
    }
    /// A flag no signal sets (tests, embedding).
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }
    #[inline]
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
    pub fn set(&self) {
        self.0.store(true, Ordering::SeqCst)
    }
}

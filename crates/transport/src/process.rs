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

/// Log to stderr as `component` (the tag of every line), `info` by default, overridable with
/// `RUST_LOG`; colour only on a terminal without `NO_COLOR`; repeated lines collapsed. See
/// [`crate::logging`].
pub fn init_logging(component: &'static str) {
    crate::logging::init(component, "info");
}

/// [`init_logging`] for a node serving `instance`: under systemd its log goes to the journal
/// with structured fields (see [`crate::logging::init_in`]), otherwise exactly as
/// [`init_logging`].
pub fn init_logging_in(component: &'static str, instance: &str) {
    crate::logging::init_in(component, Some(instance), "info");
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

/// Command-line parser for a duration in seconds: finite and > 0 (clap reports a bad value
/// with exit code 2, like every other input error).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite number of seconds > 0, got {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// Command-line parser for `--instance`: a valid instance name (clap reports a bad one with exit
/// code 2, like every other input error, before anything starts).
pub fn instance_name(s: &str) -> Result<String, String> {
    msgs::names::validate_instance(s).map(|()| s.to_string())
}

/// The exit code for bad input, after `component: why` on stderr.
pub fn bad_input(component: &str, why: impl std::fmt::Display) -> std::process::ExitCode {
    crate::logging::flush();
    eprintln!("{component}: {why}");
    std::process::ExitCode::from(EXIT_CONFIG)
}

/// The stop flag, or the exit code for a process that cannot install its signal handler.
pub fn stop_flag_or_exit(component: &str) -> Result<StopFlag, std::process::ExitCode> {
    StopFlag::install().map_err(|e| {
        crate::logging::flush();
        eprintln!("{component}: cannot install signal handler: {e}");
        std::process::ExitCode::from(EXIT_RUNTIME)
    })
}

/// The exit of a node's run: its summary logged on success, the error chain printed otherwise.
pub fn finish<T: std::fmt::Display>(component: &str, result: anyhow::Result<T>) -> std::process::ExitCode {
    match result {
        Ok(summary) => {
            tracing::info!("{summary}");
            std::process::ExitCode::from(EXIT_OK)
        }
        Err(e) => {
            crate::logging::flush();
            eprintln!("{component}: {e:#}");
            std::process::ExitCode::from(EXIT_RUNTIME)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_must_be_positive_and_finite() {
        assert_eq!(positive_seconds("2.5"), Ok(2.5));
        for bad in ["0", "-1", "inf", "NaN", "x"] {
            assert!(positive_seconds(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn instance_names_are_checked_at_parse_time() {
        assert_eq!(instance_name("lab-1.a_b").as_deref(), Ok("lab-1.a_b"));
        for bad in ["", "a/b", ".x", "a b", &"x".repeat(65)] {
            assert!(
                instance_name(bad).unwrap_err().contains("invalid instance name"),
                "{bad:?}"
            );
        }
    }
}

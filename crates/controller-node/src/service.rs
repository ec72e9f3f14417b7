//! The controller as a systemd `Type=notify` service (see `transport::service`): READY=1 once
//! the plant answered the handshake, then STATUS= lines (safe state and reason, law, rate,
//! ticks) and WATCHDOG=1 from a supervision thread fed by the real-time loop's heartbeat.

use crate::Args;
use arm_core::safety::SafeReason;
use scenario::Scenario;
use transport::process::StopFlag;
use transport::service::{self, Beat, Supervisor, Watch};

/// A wake-up this many periods after its deadline is not on time (no watchdog ping for it).
const LATE_PERIODS: u64 = 10;

/// The STATUS= text of a heartbeat reading.
pub fn describe(b: &Beat, law: &str, rate_hz: f64) -> String {
    let state = match SafeReason::from_wire(b.safe) {
        None => "normal".to_string(),
        Some(r) => format!("safe ({})", r.name()),
    };
    format!("{state}; law {law}; {rate_hz} Hz; {} ticks", b.ticks)
}

/// READY=1 and the supervision thread; nothing without NOTIFY_SOCKET. Held for the whole run.
pub fn ready(s: &Scenario, args: &Args, law: &'static str, stop: &StopFlag) -> Option<Supervisor> {
    let rate = s.rate_hz;
    service::ready(&format!("plant answered; starting: law {law}; {rate} Hz"));
    let watch = Watch {
        period_ns: s.period_ns(),
        late_periods: LATE_PERIODS,
        watchdog: !args.lockstep,
    };
    match Supervisor::start(watch, stop.clone(), move |b| describe(b, law, rate)) {
        Ok(sup) => Some(sup),
        Err(e) => {
            tracing::warn!("cannot start the service supervision thread: {e} (no STATUS/WATCHDOG)");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_names_the_safe_reason_law_rate_and_ticks() {
        let b = Beat {
            ticks: 42,
            safe: SafeReason::Stale as u32,
            ..Default::default()
        };
        assert_eq!(
            describe(&b, "pd", 1000.0),
            "safe (stale state); law pd; 1000 Hz; 42 ticks"
        );
        let b = Beat { safe: 0, ..b };
        assert_eq!(describe(&b, "pd", 500.0), "normal; law pd; 500 Hz; 42 ticks");
    }
}

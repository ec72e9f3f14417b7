//! The service manager's notification protocol (systemd's `sd_notify(3)`), for a node run as a
//! `Type=notify` unit: `READY=1` once its ports are up and its handshake is done, a `STATUS=`
//! line about once a second, `WATCHDOG=1` while its loop is alive and on time, `STOPPING=1` when
//! a stop is requested. Without `NOTIFY_SOCKET` every call is a no-op.
//!
//! The loop's only part is [`Heartbeat::beat`]: four relaxed atomic stores after each wake-up.
//! Everything else (formatting, the socket) runs on a supervision thread of normal priority, so
//! a loop that stalls (a deadlock, a SIGSTOP, a starved CPU) stops the pings and the service
//! manager acts on `WatchdogSec=`.

use crate::clock::now_ns;
use crate::process::StopFlag;
use sd_notify::NotifyState;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What a real-time loop last published about itself (all zero before its first wake-up).
#[derive(Debug, Default)]
pub struct Heartbeat {
    wake_ns: AtomicU64,
    lateness_ns: AtomicU64,
    ticks: AtomicU64,
    safe: AtomicU32,
}

/// The process's one loop heartbeat: a node has one real-time loop.
pub static HEARTBEAT: Heartbeat = Heartbeat::new();

/// One reading of the heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Beat {
    /// The loop's last wake-up (CLOCK_MONOTONIC), ns; 0 before the first.
    pub wake_ns: u64,
    /// How late that wake-up was after its deadline, ns.
    pub lateness_ns: u64,
    /// Ticks (control steps) so far.
    pub ticks: u64,
    /// The safe-state reason on the wire (`ControllerStatus::safe_reason`), 0 = normal.
    pub safe: u32,
}

impl Heartbeat {
    pub const fn new() -> Self {
        Self {
            wake_ns: AtomicU64::new(0),
            lateness_ns: AtomicU64::new(0),
            ticks: AtomicU64::new(0),
            safe: AtomicU32::new(0),
        }
    }

    /// The loop woke at `wake_ns`, `lateness_ns` after its deadline. The hot path's part: relaxed
    /// stores, no allocation, no lock, no system call.
    #[inline]
    pub fn beat(&self, wake_ns: u64, lateness_ns: u64, ticks: u64, safe: u32) {
        self.lateness_ns.store(lateness_ns, Ordering::Relaxed);
        self.ticks.store(ticks, Ordering::Relaxed);
        self.safe.store(safe, Ordering::Relaxed);
        self.wake_ns.store(wake_ns, Ordering::Relaxed);
    }

    pub fn read(&self) -> Beat {
        Beat {
            wake_ns: self.wake_ns.load(Ordering::Relaxed),
            lateness_ns: self.lateness_ns.load(Ordering::Relaxed),
            ticks: self.ticks.load(Ordering::Relaxed),
            safe: self.safe.load(Ordering::Relaxed),
        }
    }
}

/// Why the supervisor does not ping the watchdog now, if it does not.
#[derive(Debug, Clone, PartialEq)]
pub enum Health {
    /// Woke within the window, on time: ping.
    Alive,
    /// No wake-up yet, or none within the window (stalled, stopped, starved), s since the last.
    Stalled(f64),
    /// The last wake-up was later than the bound after its deadline, ms.
    Late(f64),
}

/// The ping rule: the loop woke within `window_ns` of `now_ns` and that wake-up was at most
/// `late_ns` after its deadline.
pub fn health(b: &Beat, now_ns: u64, window_ns: u64, late_ns: u64) -> Health {
    if b.wake_ns == 0 || now_ns.saturating_sub(b.wake_ns) > window_ns {
        let since = if b.wake_ns == 0 {
            0
        } else {
            now_ns.saturating_sub(b.wake_ns)
        };
        return Health::Stalled(since as f64 * 1e-9);
    }
    if b.lateness_ns > late_ns {
        return Health::Late(b.lateness_ns as f64 * 1e-6);
    }
    Health::Alive
}

/// Whether a service manager listens (`NOTIFY_SOCKET` set).
pub fn managed() -> bool {
    std::env::var_os("NOTIFY_SOCKET").is_some()
}

/// Whether the journal reads this process's stderr (systemd sets `JOURNAL_STREAM` for a unit
/// with `StandardError=journal`, the default).
pub fn under_journal() -> bool {
    std::env::var_os("JOURNAL_STREAM").is_some()
}

fn send(states: &[NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::warn!("cannot notify the service manager ($NOTIFY_SOCKET): {e}");
    }
}

/// `READY=1` with a first `STATUS=`. Call once the node's ports are up and its handshake done.
pub fn ready(status: &str) {
    if managed() {
        send(&[NotifyState::Ready, NotifyState::Status(status)]);
    }
}

/// A `STATUS=` line (no-op without a service manager).
pub fn status(status: &str) {
    if managed() {
        send(&[NotifyState::Status(status)]);
    }
}

/// How the supervisor watches a loop.
pub struct Watch {
    /// The loop's period, ns: a wake-up later than `late_periods` of them is not on time.
    pub period_ns: u64,
    pub late_periods: u64,
    /// Feed the watchdog from the heartbeat (false: a loop that does not beat, e.g. lockstep).
    pub watchdog: bool,
}

/// How often the supervisor sends a `STATUS=` line.
pub const STATUS_EVERY: Duration = Duration::from_secs(1);

/// The supervision thread: STATUS about once a second, WATCHDOG=1 at a quarter of the
/// watchdog interval while [`health`] says Alive, STOPPING=1 once the stop flag is set. Not
/// started (nothing to do) without `NOTIFY_SOCKET`. Stopped and joined on drop.
pub struct Supervisor {
    quit: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Supervisor {
    /// `describe` makes the STATUS text from a heartbeat reading (e.g. "normal, law pd, 1000 Hz,
    /// 12000 ticks").
    pub fn start(
        watch: Watch,
        stop: StopFlag,
        describe: impl Fn(&Beat) -> String + Send + 'static,
    ) -> std::io::Result<Self> {
        let quit = Arc::new(AtomicBool::new(false));
        if !managed() {
            return Ok(Self { quit, thread: None });
        }
        let interval = sd_notify::watchdog_enabled().filter(|_| watch.watchdog);
        if sd_notify::watchdog_enabled().is_some() && !watch.watchdog {
            tracing::warn!("WATCHDOG_USEC is set but this loop does not feed a watchdog (lockstep): no pings");
        }
        let q = quit.clone();
        let thread = std::thread::Builder::new()
            .name("sd-notify".into())
            .spawn(move || supervise(watch, interval, stop, q, describe))?;
        Ok(Self {
            quit,
            thread: Some(thread),
        })
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn supervise(
    watch: Watch,
    interval: Option<Duration>,
    stop: StopFlag,
    quit: Arc<AtomicBool>,
    describe: impl Fn(&Beat) -> String,
) {
    // systemd's advice: ping at half the interval or more often; the heartbeat must have
    // advanced within half of it.
    let step = interval.map_or(STATUS_EVERY, |i| (i / 4).min(STATUS_EVERY));
    let window_ns = interval.map_or(u64::MAX, |i| i.as_nanos() as u64 / 2);
    let late_ns = watch.period_ns.saturating_mul(watch.late_periods.max(1));
    let mut last_status: Option<std::time::Instant> = None;
    let mut stopping = false;
    let mut last_health = Health::Alive;
    while !quit.load(Ordering::SeqCst) {
        if stop.is_set() && !stopping {
            stopping = true;
            send(&[NotifyState::Stopping, NotifyState::Status("stopping (signal)")]);
        }
        let b = HEARTBEAT.read();
        let h = health(&b, now_ns(), window_ns, late_ns);
        if interval.is_some() {
            if h == Health::Alive {
                send(&[NotifyState::Watchdog]);
            } else if b.wake_ns != 0 && std::mem::discriminant(&h) != std::mem::discriminant(&last_health) {
                tracing::warn!("watchdog not fed: the loop is {}", describe_health(&h));
            }
        }
        if !stopping && last_status.is_none_or(|t| t.elapsed() >= STATUS_EVERY) {
            last_status = Some(std::time::Instant::now());
            let text = match &h {
                Health::Alive => describe(&b),
                _ if b.wake_ns == 0 => format!("starting: {}", describe(&b)),
                other => format!("{}; {}", describe_health(other), describe(&b)),
            };
            send(&[NotifyState::Status(&text)]);
        }
        last_health = h;
        std::thread::sleep(step);
    }
    // The run ended between two rounds: the stop is still announced.
    if stop.is_set() && !stopping {
        send(&[NotifyState::Stopping, NotifyState::Status("stopping (signal)")]);
    }
}

fn describe_health(h: &Health) -> String {
    match h {
        Health::Alive => "alive".into(),
        Health::Stalled(s) => format!("stalled (no wake-up for {s:.2} s)"),
        Health::Late(ms) => format!("late (last wake-up {ms:.2} ms after its deadline)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pings_only_while_the_loop_wakes_on_time() {
        let ms = 1_000_000;
        let b = Beat {
            wake_ns: 100 * ms,
            lateness_ns: 50_000,
            ticks: 100,
            safe: 0,
        };
        // Woke 10 ms ago, window 50 ms, bound 5 ms: alive.
        assert_eq!(health(&b, 110 * ms, 50 * ms, 5 * ms), Health::Alive);
        // 60 ms without a wake-up: stalled.
        assert!(
            matches!(health(&b, 160 * ms, 50 * ms, 5 * ms), Health::Stalled(s) if (s - 0.06).abs() < 1e-9),
            "{:?}",
            health(&b, 160 * ms, 50 * ms, 5 * ms)
        );
        // Before the first wake-up: stalled too.
        assert!(matches!(
            health(&Beat::default(), 10 * ms, 50 * ms, 5 * ms),
            Health::Stalled(_)
        ));
        // Woke recently but 8 ms late: not on time.
        let late = Beat {
            lateness_ns: 8 * ms,
            ..b
        };
        assert_eq!(health(&late, 110 * ms, 50 * ms, 5 * ms), Health::Late(8.0));
    }

    #[test]
    fn the_heartbeat_reads_back_what_the_loop_stored() {
        let h = Heartbeat::new();
        assert_eq!(h.read(), Beat::default());
        h.beat(5, 6, 7, 1);
        assert_eq!(
            h.read(),
            Beat {
                wake_ns: 5,
                lateness_ns: 6,
                ticks: 7,
                safe: 1
            }
        );
    }
}

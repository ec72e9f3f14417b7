//! Logging of every executable: one line per event on stderr,
//! `<time> <LEVEL> <process>: <message>`, colour only on a terminal without `NO_COLOR`, and a
//! line repeated back to back printed once, then counted ("(repeated 999 times in the last
//! 1.0 s)") once a second and when another line comes or the process exits. iceoryx2's own log
//! goes the same way. Nothing here is on a hot path: the loops do not log.

use std::fmt::{self, Write as _};
use std::io::Write as _;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::{FormatTime, SystemTime};
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// How often a line that keeps repeating is counted.
pub const REPEAT_REPORT: Duration = Duration::from_secs(1);

/// Collapses runs of identical lines: the first is printed, the repeats are counted and reported
/// every `REPEAT_REPORT` while they last, and once more when the run ends. Time is given by the
/// caller, so the rule is tested with a fake clock.
#[derive(Debug, Default)]
pub struct Collapse {
    last: Option<(Level, String)>,
    /// Repeats of `last` not reported yet, since when they are counted, and the latest one.
    repeats: u64,
    since: Duration,
    latest: Duration,
}

impl Collapse {
    pub const fn new() -> Self {
        Self {
            last: None,
            repeats: 0,
            since: Duration::ZERO,
            latest: Duration::ZERO,
        }
    }

    /// A new line at `now`; what to print now is appended to `out`.
    pub fn line(&mut self, level: Level, text: &str, now: Duration, out: &mut Vec<(Level, String)>) {
        if self.last.as_ref().is_some_and(|(l, t)| *l == level && t == text) {
            self.repeats += 1;
            self.latest = now;
            if now.saturating_sub(self.since) >= REPEAT_REPORT {
                self.report(out);
            }
            return;
        }
        self.flush(out);
        out.push((level, text.to_string()));
        self.last = Some((level, text.to_string()));
        self.since = now;
    }

    /// The count of repeats not reported yet, if any (a different line comes, or the end).
    pub fn flush(&mut self, out: &mut Vec<(Level, String)>) {
        if self.repeats > 0 {
            self.report(out);
        }
    }

    /// "(repeated n times in the last s)": from the previous report to the latest repeat.
    fn report(&mut self, out: &mut Vec<(Level, String)>) {
        if let Some((level, text)) = &self.last {
            let n = self.repeats;
            let s = self.latest.saturating_sub(self.since).as_secs_f64();
            let times = if n == 1 { "time" } else { "times" };
            out.push((*level, format!("{text} (repeated {n} {times} in the last {s:.1} s)")));
        }
        self.repeats = 0;
        self.since = self.latest;
    }
}

/// Whether to colour a stream: only a terminal, and only without a non-empty `NO_COLOR`
/// (https://no-color.org).
pub fn colour(is_terminal: bool, no_color: Option<&std::ffi::OsStr>) -> bool {
    is_terminal && no_color.is_none_or(|v| v.is_empty())
}

static COLLAPSE: Mutex<Collapse> = Mutex::new(Collapse::new());
static STYLE: OnceLock<Style> = OnceLock::new();
static START: OnceLock<Instant> = OnceLock::new();

#[derive(Debug, Clone, Copy)]
struct Style {
    tag: &'static str,
    ansi: bool,
}

fn now() -> Duration {
    START.get_or_init(Instant::now).elapsed()
}

/// One output line: time, level, process tag, text.
fn write_line(w: &mut dyn fmt::Write, style: Style, level: Level, text: &str) -> fmt::Result {
    let mut time = String::new();
    let _ = SystemTime.format_time(&mut Writer::new(&mut time));
    let (on, off) = match (style.ansi, level) {
        (false, _) => ("", ""),
        (true, Level::ERROR) => ("\x1b[31m", "\x1b[0m"),
        (true, Level::WARN) => ("\x1b[33m", "\x1b[0m"),
        (true, Level::INFO) => ("\x1b[32m", "\x1b[0m"),
        (true, Level::DEBUG) => ("\x1b[34m", "\x1b[0m"),
        (true, Level::TRACE) => ("\x1b[35m", "\x1b[0m"),
    };
    writeln!(w, "{time} {on}{level:>5}{off} {}: {text}", style.tag)
}

/// The event format of every executable (see the module comment).
struct Tagged(Style);

impl<S, N> FormatEvent<S, N> for Tagged
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(&self, ctx: &FmtContext<'_, S, N>, mut w: Writer<'_>, event: &Event<'_>) -> fmt::Result {
        // The text without colour: it is what repeats are compared on.
        let mut text = String::new();
        ctx.format_fields(Writer::new(&mut text), event)?;
        let mut out = Vec::new();
        let level = *event.metadata().level();
        match COLLAPSE.lock() {
            Ok(mut c) => c.line(level, &text, now(), &mut out),
            Err(_) => out.push((level, text)),
        }
        for (level, text) in out {
            write_line(&mut w, self.0, level, &text)?;
        }
        Ok(())
    }
}

/// Runs at process exit (return from main or `std::process::exit`): the last count of repeats.
pub fn flush() {
    let (Some(style), Ok(mut c)) = (STYLE.get(), COLLAPSE.try_lock()) else {
        return;
    };
    let mut out = Vec::new();
    c.flush(&mut out);
    drop(c);
    let mut s = String::new();
    for (level, text) in out {
        let _ = write_line(&mut s, *style, level, &text);
    }
    let _ = std::io::stderr().write_all(s.as_bytes());
}

extern "C" fn flush_at_exit() {
    flush();
}

/// iceoryx2's log, into ours (its own console logger colours unconditionally).
struct Iceoryx2ToTracing;

impl iceoryx2_log::Log for Iceoryx2ToTracing {
    fn log(&self, level: iceoryx2_log::LogLevel, origin: fmt::Arguments, message: fmt::Arguments) {
        use iceoryx2_log::LogLevel as L;
        let mut text = String::new();
        let _ = write!(text, "iceoryx2: {message} ({origin})");
        // Every node uses iceoryx2's built-in defaults on purpose (Endpoint::new): that no config
        // file was found is expected, not a warning.
        let level = if text.contains("No config file was loaded") {
            L::Debug
        } else {
            level
        };
        match level {
            L::Trace => tracing::trace!("{text}"),
            L::Debug => tracing::debug!("{text}"),
            L::Info => tracing::info!("{text}"),
            L::Warn => tracing::warn!("{text}"),
            L::Error | L::Fatal => tracing::error!("{text}"),
        }
    }
}

static ICEORYX2_LOGGER: Iceoryx2ToTracing = Iceoryx2ToTracing;

/// zenoh's crates log their session set-up (its id, every address it can be reached at) at
/// info: noise on a tool's stderr. Their warnings and errors stay; `RUST_LOG` still decides.
const QUIET: &str = "zenoh=warn,zenoh_transport=warn,zenoh_link=warn,zenoh_link_commons=warn,\
zenoh_link_tcp=warn,zenoh_link_tls=warn,zenoh_config=warn,zenoh_runtime=warn,zenoh_util=warn,\
zenoh_plugin_trait=warn,zenoh_task=warn,zenoh_sync=warn";

/// Where the log goes: plain text on stderr, or the systemd journal with structured fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sink {
    Text,
    Journal,
}

/// The sink: `ARMCTL_LOG=journal` or `=text` decides; otherwise the journal when this process's
/// stderr is the journal stream systemd set up (`JOURNAL_STREAM` names its device and inode:
/// compared with stderr, so a shell that merely inherited the variable logs text).
pub fn sink() -> Sink {
    match std::env::var("ARMCTL_LOG").as_deref() {
        Ok("journal") => return Sink::Journal,
        Ok("text") => return Sink::Text,
        _ => {}
    }
    let Some(stream) = std::env::var_os("JOURNAL_STREAM") else {
        return Sink::Text;
    };
    // SAFETY: fstat on fd 2 into a zeroed stat buffer we own.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::fstat(2, &mut st) } != 0 {
        return Sink::Text;
    }
    if journal_stream_is(&stream.to_string_lossy(), st.st_dev, st.st_ino) {
        Sink::Journal
    } else {
        Sink::Text
    }
}

/// `JOURNAL_STREAM` is "<device>:<inode>" of the journal's stream (see systemd.exec(5)).
pub fn journal_stream_is(value: &str, dev: u64, ino: u64) -> bool {
    let mut parts = value.splitn(2, ':');
    let (Some(d), Some(i)) = (parts.next(), parts.next()) else {
        return false;
    };
    d.parse::<u64>() == Ok(dev) && i.parse::<u64>() == Ok(ino)
}

/// Log to stderr as `process` (see the module comment); `default` (e.g. "info") unless
/// `RUST_LOG` chooses (e.g. `RUST_LOG=debug`, `RUST_LOG=warn`).
pub fn init(process: &'static str, default: &str) {
    init_in(process, None, default)
}

/// [`init`], with the instance a node serves: under systemd (see [`sink`]) the log goes to the
/// journal instead, with `SYSLOG_IDENTIFIER` and `NODE` = `process`, `INSTANCE`, and every
/// field of an event (e.g. `LAW`, `SAFE_REASON`) as a journal field of its own; the journal
/// stamps, colours and rate-limits itself. If the journal's socket cannot be opened, text.
pub fn init_in(process: &'static str, instance: Option<&str>, default: &str) {
    let filter = || {
        tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("{default},{QUIET}")))
    };
    if sink() == Sink::Journal {
        match tracing_journald::layer() {
            Ok(layer) => {
                use tracing_subscriber::layer::SubscriberExt as _;
                use tracing_subscriber::util::SubscriberInitExt as _;
                let mut fields = vec![("NODE", process.to_string())];
                if let Some(i) = instance {
                    fields.push(("INSTANCE", i.to_string()));
                }
                let layer = layer
                    .with_field_prefix(None)
                    .with_syslog_identifier(process.to_string())
                    .with_custom_fields(fields);
                if tracing_subscriber::registry()
                    .with(filter())
                    .with(layer)
                    .try_init()
                    .is_ok()
                {
                    iceoryx2::prelude::set_logger(&ICEORYX2_LOGGER);
                }
                return;
            }
            Err(e) => eprintln!("{process}: the journal is not reachable ({e}): logging text to stderr"),
        }
    }
    let stderr = std::io::stderr();
    let ansi = colour(
        std::io::IsTerminal::is_terminal(&stderr),
        std::env::var_os("NO_COLOR").as_deref(),
    );
    let style = Style { tag: process, ansi };
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter())
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .event_format(Tagged(style))
        .try_init()
        .is_ok();
    if installed && STYLE.set(style).is_ok() {
        now();
        iceoryx2::prelude::set_logger(&ICEORYX2_LOGGER);
        // SAFETY: registers a plain `extern "C" fn()`; it only takes a lock without blocking and
        // writes to stderr.
        unsafe {
            libc::atexit(flush_at_exit);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(c: &mut Collapse, lines: &[(u64, &str)]) -> Vec<String> {
        let mut out = Vec::new();
        for (ms, text) in lines {
            c.line(Level::ERROR, text, Duration::from_millis(*ms), &mut out);
        }
        out.into_iter().map(|(_, t)| t).collect()
    }

    #[test]
    fn a_repeated_line_is_printed_once_then_counted_every_second() {
        let mut c = Collapse::new();
        // 2500 copies, one a millisecond from t = 0, then another line at 3 s.
        let mut lines: Vec<(u64, &str)> = (0..2500).map(|i| (i, "stale command")).collect();
        lines.push((3000, "recovered"));
        let out = feed(&mut c, &lines);
        assert_eq!(
            out,
            [
                "stale command",
                "stale command (repeated 1000 times in the last 1.0 s)",
                "stale command (repeated 1000 times in the last 1.0 s)",
                "stale command (repeated 499 times in the last 0.5 s)",
                "recovered",
            ]
        );
        // Nothing pending after a different line; a repeat after it is counted at the end.
        let mut end = Vec::new();
        c.flush(&mut end);
        assert!(end.is_empty(), "{end:?}");
        c.line(Level::ERROR, "recovered", Duration::from_millis(3600), &mut end);
        c.flush(&mut end);
        assert_eq!(end.len(), 1);
        assert_eq!(end[0].1, "recovered (repeated 1 time in the last 0.6 s)");
    }

    #[test]
    fn different_lines_or_levels_are_all_printed() {
        let mut c = Collapse::new();
        let out = feed(&mut c, &[(0, "a"), (1, "b"), (2, "a"), (3, "b")]);
        assert_eq!(out, ["a", "b", "a", "b"]);
        let mut out = Vec::new();
        c.line(Level::WARN, "b", Duration::from_millis(4), &mut out);
        assert_eq!(out, [(Level::WARN, "b".to_string())]);
    }

    #[test]
    fn the_journal_stream_must_be_this_stderr() {
        assert!(journal_stream_is("8:1234", 8, 1234));
        assert!(!journal_stream_is("8:1234", 8, 1235));
        assert!(!journal_stream_is("8:1234", 9, 1234));
        for bad in ["", "8", "8:", "x:1234", ":"] {
            assert!(!journal_stream_is(bad, 8, 1234), "{bad:?}");
        }
    }

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        use std::ffi::OsStr;
        assert!(colour(true, None));
        assert!(colour(true, Some(OsStr::new(""))));
        assert!(!colour(true, Some(OsStr::new("1"))));
        assert!(!colour(false, None));
    }

    #[test]
    fn a_line_has_time_level_and_tag() {
        let mut s = String::new();
        let style = Style {
            tag: "plant-sim-node",
            ansi: false,
        };
        write_line(&mut s, style, Level::WARN, "watchdog engaged").unwrap();
        assert!(s.ends_with(" WARN plant-sim-node: watchdog engaged\n"), "{s:?}");
        assert!(!s.contains('\x1b'), "{s:?}");
        let mut s = String::new();
        write_line(&mut s, Style { ansi: true, ..style }, Level::WARN, "x").unwrap();
        assert!(s.contains("\x1b[33m WARN\x1b[0m plant-sim-node: x"), "{s:?}");
    }
}

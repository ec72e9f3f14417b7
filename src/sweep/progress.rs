//! Progress of a long sweep on stderr: on a terminal one line that updates in place (done/total,
//! failed, elapsed, ETA); otherwise (a log file, CI) a plain line every 10 % of the runs or 5 s,
//! with no control codes.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub struct Progress {
    total: usize,
    tty: bool,
    start: Instant,
    last_line: Instant,
    /// Last tenth of the runs a plain line was printed for.
    last_tenth: usize,
    last_done: usize,
}

/// `mm:ss`, or `h:mm:ss` from an hour.
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{:02}:{:02}", s / 60, s % 60)
    }
}

/// The progress text: counts, elapsed and (once a run is done) the remaining time at the
/// average pace so far.
pub fn line(done: usize, total: usize, failed: usize, elapsed: Duration) -> String {
    let eta = if done == 0 {
        "--:--".to_string()
    } else {
        clock(elapsed.mul_f64((total - done.min(total)) as f64 / done as f64))
    };
    format!(
        "armctl sweep: {done}/{total} runs, {failed} failed, {} elapsed, ETA {eta}",
        clock(elapsed)
    )
}

impl Progress {
    pub fn new(total: usize) -> Self {
        let now = Instant::now();
        Self {
            total,
            tty: std::io::stderr().is_terminal(),
            start: now,
            last_line: now,
            last_tenth: 0,
            last_done: 0,
        }
    }

    /// A line of its own (a failed run), above the progress line on a terminal.
    pub fn note(text: &str) {
        let mut err = std::io::stderr().lock();
        if err.is_terminal() {
            let _ = write!(err, "\r\x1b[2K");
        }
        let _ = writeln!(err, "{text}");
    }

    pub fn show(&mut self, done: usize, failed: usize) {
        let text = line(done, self.total, failed, self.start.elapsed());
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{text}");
            let _ = err.flush();
            return;
        }
        let tenth = done * 10 / self.total.max(1);
        let due = self.last_line.elapsed() >= Duration::from_secs(5);
        if (tenth > self.last_tenth || due) && done < self.total && (done > self.last_done || due) {
            let _ = writeln!(err, "{text}");
            (self.last_tenth, self.last_done, self.last_line) = (tenth, done, Instant::now());
        }
    }

    /// The last count, on a line of its own.
    pub fn finish(&mut self, done: usize, failed: usize) {
        let text = line(done, self.total, failed, self.start.elapsed());
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = writeln!(err, "\r\x1b[2K{text}");
        } else {
            let _ = writeln!(err, "{text}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_counts_and_estimates_the_rest_at_the_pace_so_far() {
        let l = line(10, 40, 1, Duration::from_secs(30));
        assert_eq!(l, "armctl sweep: 10/40 runs, 1 failed, 00:30 elapsed, ETA 01:30");
        assert!(line(0, 40, 0, Duration::from_secs(1)).ends_with("ETA --:--"));
        assert_eq!(clock(Duration::from_secs(3725)), "1:02:05");
    }
}

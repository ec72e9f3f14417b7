//! One check's verdict and its line: `OK   name: what was seen` or
//! `WARN name: what was seen; fix: what to change` (FAIL likewise). The verdict is padded to
//! four characters, the name is `[a-z0-9_]+`, and what was seen never contains "; fix: ", so a
//! line splits unambiguously (see [`parse`], which the tests use on the real output).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Level {
    Ok,
    Warn,
    Fail,
}

impl Level {
    pub fn word(self) -> &'static str {
        match self {
            Level::Ok => "OK",
            Level::Warn => "WARN",
            Level::Fail => "FAIL",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub level: Level,
    pub name: String,
    pub seen: String,
    /// What to change; empty for OK.
    pub fix: String,
}

const FIX: &str = "; fix: ";

impl Verdict {
    pub fn ok(name: &str, seen: impl Into<String>) -> Self {
        Self::new(Level::Ok, name, seen, "")
    }
    pub fn warn(name: &str, seen: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(Level::Warn, name, seen, fix)
    }
    pub fn fail(name: &str, seen: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(Level::Fail, name, seen, fix)
    }
    fn new(level: Level, name: &str, seen: impl Into<String>, fix: impl Into<String>) -> Self {
        // What was seen comes from the machine: keep the separator out of it.
        let seen = seen.into().replace(FIX, ", fix: ").replace('\n', " ");
        Self {
            level,
            name: name.to_string(),
            seen,
            fix: fix.into().replace('\n', " "),
        }
    }

    pub fn line(&self) -> String {
        let mut s = format!("{:<4} {}: {}", self.level.word(), self.name, self.seen);
        if !self.fix.is_empty() {
            s += FIX;
            s += &self.fix;
        }
        s
    }
}

/// A verdict line back into its parts; `None` if it does not have the format.
#[cfg(test)]
pub fn parse(line: &str) -> Option<Verdict> {
    let (word, rest) = line.split_at_checked(4)?;
    let level = match word.trim_end() {
        "OK" => Level::Ok,
        "WARN" => Level::Warn,
        "FAIL" => Level::Fail,
        _ => return None,
    };
    let rest = rest.strip_prefix(' ')?;
    let (name, rest) = rest.split_once(": ")?;
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return None;
    }
    let (seen, fix) = match rest.split_once(FIX) {
        Some((s, f)) => (s, f),
        None => (rest, ""),
    };
    if seen.is_empty() || (level != Level::Ok && fix.is_empty()) {
        return None;
    }
    Some(Verdict {
        level,
        name: name.to_string(),
        seen: seen.to_string(),
        fix: fix.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip_and_malformed_ones_do_not_parse() {
        let v = [
            Verdict::ok("clock_source", "tsc"),
            Verdict::warn(
                "cpu_governor",
                "cpu1: powersave",
                "cpupower frequency-set -g performance",
            ),
            Verdict::fail("rlimit_rtprio", "0 (priority 80 requested)", "LimitRTPRIO=95"),
        ];
        assert_eq!(v[0].line(), "OK   clock_source: tsc");
        assert_eq!(
            v[1].line(),
            "WARN cpu_governor: cpu1: powersave; fix: cpupower frequency-set -g performance"
        );
        for x in &v {
            assert_eq!(parse(&x.line()).as_ref(), Some(x), "{}", x.line());
        }
        // The separator inside what was seen cannot split it wrongly.
        let odd = Verdict::warn("shm", "a; fix: b", "c");
        assert_eq!(parse(&odd.line()).unwrap().fix, "c");
        for bad in [
            "",
            "OK",
            "ok   x: y",
            "OK  x: y",
            "OK   X: y",
            "OK   x y",
            "WARN x: y",
            "FAIL x: ; fix: z",
            "INFO x: y",
        ] {
            assert_eq!(parse(bad), None, "{bad:?}");
        }
    }
}

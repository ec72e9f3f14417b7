//! The verdicts: pure functions of a [`Record`], so every rule is unit-tested on synthetic
//! traces (a conforming one passes, each kind of broken one fails the check it breaks).

use crate::record::{Malformed, Phase, Record, Send, StateObs};
use crate::MAX_COMMAND_AGE_NS;
use crate::WATCHDOG_SLACK_NS;
use msgs::{state_flags, PlantInfo, MAX_DOF};
use serde::Serialize;

/// One line of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub name: String,
    pub pass: bool,
    /// Passes, but something will go wrong with the default controller settings (a WARN line).
    pub warn: bool,
    pub detail: String,
}

fn check(name: impl Into<String>, pass: bool, detail: impl Into<String>) -> Check {
    Check {
        name: name.into(),
        pass,
        warn: false,
        detail: detail.into(),
    }
}

/// A line that never fails the report: WARN when `ok` is false.
fn advice(name: impl Into<String>, ok: bool, detail: impl Into<String>) -> Check {
    Check {
        name: name.into(),
        pass: true,
        warn: !ok,
        detail: detail.into(),
    }
}

/// Measured torque may exceed the announced limit by this fraction (sensor noise) before the
/// torque-limit check fails.
pub const MEASURED_TORQUE_SLACK: f64 = 0.02;
/// More than this fraction of states later than the controller's phase draws a WARN (p99).
pub const LATE_FRACTION_WARN: f64 = 0.01;

fn timed_out(s: &StateObs) -> bool {
    s.flags & state_flags::COMMAND_TIMEOUT != 0
}

fn median(v: &mut [u64]) -> Option<u64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    Some(v[v.len() / 2])
}

fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

/// The plant's declared timing, clamped to what the probe's script can test (the probe sizes its
/// phases from the same values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    pub period_ns: u64,
    pub timeout_ns: u64,
    /// Latest a watchdog may engage after the last valid command.
    pub engage_by_ns: u64,
}

impl Timing {
    pub fn of(info: &PlantInfo) -> Self {
        let rate = if info.rate_hz.is_finite() {
            info.rate_hz.clamp(1.0, 100_000.0)
        } else {
            1000.0
        };
        let period_ns = (1e9 / rate) as u64;
        let timeout_ns = info.command_timeout_ns.clamp(period_ns, MAX_TESTED_TIMEOUT_NS);
        Self {
            period_ns,
            timeout_ns,
            engage_by_ns: timeout_ns + 3 * period_ns + WATCHDOG_SLACK_NS,
        }
    }
}

/// Longest watchdog time the script tests (its phases scale with it).
pub const MAX_TESTED_TIMEOUT_NS: u64 = 1_000_000_000;

/// Every check, in report order. `info` is the first announcement (the declared contract);
/// `phase_ns` the controller's tick phase after each state's stamp that states must beat.
pub fn all(r: &Record, info: &PlantInfo, phase_ns: u64) -> Vec<Check> {
    let t = Timing::of(info);
    let mut out = vec![handshake(info), reannounced(r, info)];
    out.push(rate(r, t.period_ns));
    out.push(sequence(r, t.period_ns));
    out.push(stamps(r));
    out.push(in_time_for_phase(r, phase_ns));
    out.push(content(r, info.dof));
    out.push(torque_limit(r, info));
    out.push(plant_timing(r));
    if let Some(p) = r.phases.first().filter(|p| p.send == Send::Nothing) {
        out.push(idle_flagged(r, p, t.engage_by_ns));
    }
    if let Some(p) = r.phases.iter().find(|p| p.send == Send::Valid) {
        out.push(accepts_valid(r, p, t.period_ns));
    }
    for (i, p) in r.phases.iter().enumerate() {
        if let Send::Bad(m) = p.send {
            out.push(rejects(r, m, p, r.phases.get(i + 1), info, t.engage_by_ns));
        }
    }
    out.push(watchdog(r, t.timeout_ns, t.engage_by_ns, t.period_ns));
    out
}

/// How the watchdog behaved in a phase without valid commands: it must flag COMMAND_TIMEOUT
/// within `engage_by` of the phase start, stretched by the longest gap between the states of
/// the phase (a stalled plant or probe), and on every state from then on.
struct Engaged {
    /// States from the first flagged one on, and how many of them are flagged.
    after: usize,
    flagged: usize,
    /// The first flagged state came this long after the phase start, and it was allowed this.
    delay_ns: Option<u64>,
    allowed_ns: u64,
}

impl Engaged {
    fn of(r: &Record, p: &Phase, engage_by: u64) -> Self {
        let states: Vec<&StateObs> = r.states_between(p.start_ns, p.end_ns).collect();
        // Gaps from the last state before the phase on (a stall across the switch counts).
        let before = r
            .states
            .iter()
            .rev()
            .find(|s| s.recv_ns < p.start_ns)
            .map_or(p.start_ns, |s| s.recv_ns);
        let recv: Vec<u64> = std::iter::once(before)
            .chain(states.iter().map(|s| s.recv_ns))
            .collect();
        let gap = recv.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        let first = states.iter().position(|s| timed_out(s));
        let after = first.map_or(&states[..0], |i| &states[i..]);
        Self {
            after: after.len(),
            flagged: after.iter().filter(|s| timed_out(s)).count(),
            delay_ns: first.map(|i| states[i].recv_ns - p.start_ns),
            allowed_ns: engage_by + gap,
        }
    }

    fn ok(&self) -> bool {
        self.delay_ns.is_some_and(|d| d <= self.allowed_ns) && self.flagged == self.after
    }

    fn describe(&self) -> String {
        match self.delay_ns {
            None => "never flagged".into(),
            Some(d) => format!(
                "flagged {:.1} ms into the phase (allowed {:.1} ms), then {} of {} states flagged",
                ms(d),
                ms(self.allowed_ns),
                self.flagged,
                self.after
            ),
        }
    }
}

/// A limit array as text: `[100, 40]`, or `none` when every joint is unlimited.
fn limits(v: &[f64], unlimited: f64) -> String {
    if v.iter().all(|x| *x == unlimited) {
        return "none".into();
    }
    format!("[{}]", v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", "))
}

/// PlantInfo announces a plant this contract can talk to: `PlantInfo::validate` (the check the
/// controller applies, limits included), and what conformance can test: a rate up to 100 kHz,
/// NUL padding after the model name, a watchdog of one period to 1 s, real time, `_reserved` 0.
pub fn handshake(p: &PlantInfo) -> Check {
    let mut wrong = Vec::new();
    if let Err(e) = p.validate() {
        wrong.push(format!("PlantInfo::validate: {e}"));
    }
    if p.rate_hz > 100_000.0 {
        wrong.push(format!("rate_hz {} (expected 0 < rate <= 100000)", p.rate_hz));
    }
    if let Some(n) = p.model.iter().position(|b| *b == 0) {
        if p.model[n..].iter().any(|b| *b != 0) {
            wrong.push("model must be NUL-padded (bytes after the first NUL must be 0)".into());
        }
    }
    let period = 1e9 / p.rate_hz;
    if !(p.command_timeout_ns as f64 >= period && p.command_timeout_ns <= MAX_TESTED_TIMEOUT_NS) {
        wrong.push(format!(
            "command_timeout_ns {} (expected one period to 1 s: a slower watchdog protects nothing at the control rate, and is not tested)",
            p.command_timeout_ns
        ));
    }
    if p.lockstep != 0 {
        wrong.push("lockstep 1: conformance checks real-time plants; start it without --lockstep".into());
    }
    if p._reserved != 0 {
        wrong.push(format!("_reserved {} (must be 0)", p._reserved));
    }
    let detail = if wrong.is_empty() {
        let n = (p.dof as usize).min(MAX_DOF);
        format!(
            "wire v{}, {} \"{}\" joints at {} Hz, watchdog {:.3} ms; tau_max {} N m, qd_max {} rad/s, q_min {}, q_max {} rad",
            p.wire_version,
            p.dof,
            p.model_name(),
            p.rate_hz,
            ms(p.command_timeout_ns),
            limits(&p.tau_max[..n], f64::INFINITY),
            limits(&p.qd_max[..n], f64::INFINITY),
            limits(&p.q_min[..n], f64::NEG_INFINITY),
            limits(&p.q_max[..n], f64::INFINITY),
        )
    } else {
        wrong.join("; ")
    };
    check("handshake (PlantInfo)", wrong.is_empty(), detail)
}

/// The plant never applies more than the torque limit it announced: every state that carries a
/// measured (simulators: applied) torque is within `tau_max` (plus a sensor slack). The probe
/// only sends damping, so this holds the plant to its watchdog action and its own limits.
pub fn torque_limit(r: &Record, info: &PlantInfo) -> Check {
    let name = "torque within the announced tau_max";
    let n = (info.dof as usize).min(MAX_DOF);
    let lim = &info.tau_max[..n];
    let measured: Vec<&StateObs> = r
        .states
        .iter()
        .filter(|s| s.flags & state_flags::HAS_MEASURED_TORQUE != 0)
        .collect();
    if lim.iter().all(|l| *l == f64::INFINITY) {
        return check(
            name,
            true,
            "no torque limit announced (tau_max +inf): nothing to hold the plant to",
        );
    }
    if measured.is_empty() {
        return check(name, true, "not observable: no state carries HAS_MEASURED_TORQUE");
    }
    // Worst ratio |tau_j| / tau_max_j over the states (NaN torques are the content check's).
    let ratio = |s: &StateObs| {
        (0..n)
            .map(|j| s.tau_measured[j].abs() / lim[j])
            .filter(|x| !x.is_nan())
            .fold(0.0f64, f64::max)
    };
    let worst = measured.iter().map(|s| ratio(s)).fold(0.0f64, f64::max);
    let beyond = measured
        .iter()
        .filter(|s| ratio(s) > 1.0 + MEASURED_TORQUE_SLACK)
        .count();
    check(
        name,
        beyond == 0,
        format!(
            "{beyond} of {} states with a measured torque beyond tau_max {} N m (+{:.0} % sensor slack); largest |tau|/tau_max {worst:.3}",
            measured.len(),
            limits(lim, f64::INFINITY),
            100.0 * MEASURED_TORQUE_SLACK
        ),
    )
}

/// The controller (timer clock, the default) ticks `phase` after each state's stamp and takes the
/// newest state it has: a state that becomes visible later than that is missed, and the tick is
/// stale. The probe's receipt bounds the visibility from above (it adds the probe's own
/// wake-up), so this only warns, when more than 1 % of the states (p99) arrive after the phase.
pub fn in_time_for_phase(r: &Record, phase_ns: u64) -> Check {
    let name = "states in time for the controller's phase";
    let mut age: Vec<u64> = r.states.iter().map(|s| s.recv_ns.saturating_sub(s.stamp_ns)).collect();
    if age.is_empty() {
        return advice(name, false, "no states received");
    }
    age.sort_unstable();
    let pct = |q: f64| age[((age.len() - 1) as f64 * q).round() as usize];
    let late = age.iter().filter(|a| **a > phase_ns).count();
    let frac = late as f64 / age.len() as f64;
    let ok = frac <= LATE_FRACTION_WARN;
    let mut detail = format!(
        "state stamp -> received p50 {:.1} us, p99 {:.1} us; {late} of {} ({:.2} %) later than the controller's phase of {:.0} us",
        pct(0.5) as f64 / 1e3,
        pct(0.99) as f64 / 1e3,
        age.len(),
        100.0 * frac,
        phase_ns as f64 / 1e3
    );
    if !ok {
        detail += ": a controller on the default timer clock ticks before such states are visible (stale ticks); publish each state sooner after its stamp, or set realtime.phase_after_state_us above the p99, or realtime.clock = \"plant\"";
    }
    advice(name, ok, detail)
}

/// PlantInfo is re-sent at least once a second and never changes.
pub fn reannounced(r: &Record, first: &PlantInfo) -> Check {
    let name = "handshake re-announced";
    let (Some((t0, _)), Some((t1, _))) = (r.info.first(), r.info.last()) else {
        return check(name, false, "no PlantInfo received");
    };
    let changed = r.info.iter().filter(|(_, p)| p != first).count();
    let span = t1.saturating_sub(*t0);
    let gaps = r.info.windows(2).map(|w| w[1].0 - w[0].0).max().unwrap_or(0);
    let end = r.states.last().map_or(*t1, |s| s.recv_ns);
    let silent_at_end = end.saturating_sub(*t1);
    let pass = changed == 0 && r.info.len() >= 2 && gaps <= 1_000_000_000 && silent_at_end <= 1_000_000_000;
    check(
        name,
        pass,
        format!(
            "{} announcements over {:.2} s, longest gap {:.1} ms, {} differing from the first",
            r.info.len(),
            span as f64 / 1e9,
            ms(gaps.max(silent_at_end)),
            changed
        ),
    )
}

/// JointState arrives at the declared rate: the median stamp interval is one period (2 %), and at
/// least 90 % of the periods of the observation produced a state, not counting the periods of
/// gaps longer than 3 periods (the machine stalled the plant or the probe: the median already
/// catches a plant that is slow all along).
pub fn rate(r: &Record, period_ns: u64) -> Check {
    let name = "publishes at the declared rate";
    if r.states.len() < 10 {
        return check(name, false, format!("only {} states received", r.states.len()));
    }
    let mut dt: Vec<u64> = r
        .states
        .windows(2)
        .map(|w| w[1].stamp_ns.wrapping_sub(w[0].stamp_ns))
        .collect();
    let med = median(&mut dt).unwrap_or(0);
    let span = r.states.last().unwrap().recv_ns - r.states[0].recv_ns;
    let stalled: u64 = r
        .states
        .windows(2)
        .map(|w| w[1].recv_ns.saturating_sub(w[0].recv_ns))
        .filter(|gap| *gap > 3 * period_ns)
        .map(|gap| gap - period_ns)
        .sum();
    let expected = span.saturating_sub(stalled) as f64 / period_ns as f64 + 1.0;
    let got = r.states.len() as f64 / expected;
    let err = (med as f64 - period_ns as f64).abs() / period_ns as f64;
    check(
        name,
        err <= 0.02 && got >= 0.9,
        format!(
            "median stamp interval {:.4} ms (period {:.4} ms), {} states in {:.2} s = {:.1} % of the periods",
            ms(med),
            ms(period_ns),
            r.states.len(),
            span as f64 / 1e9,
            100.0 * got
        ),
    )
}

/// seq increases by one per state: never backwards or repeated, and never faster than the
/// stamps (a skip of k numbers needs more than k periods between the stamps, k + 1 less a
/// period of stamp jitter: skips are samples the probe's queue dropped, or periods a stalled
/// plant did not publish).
pub fn sequence(r: &Record, period_ns: u64) -> Check {
    let (mut back, mut ahead, mut gaps) = (0, 0, 0u64);
    for w in r.states.windows(2) {
        if w[1].seq <= w[0].seq {
            back += 1;
            continue;
        }
        gaps += w[1].seq - w[0].seq - 1;
    }
    // A seq that runs ahead of the stamps, two ways. Per pair: a jump no jitter explains. A stamp
    // may be late by up to a period (a plant wakes late, even by 0.97 of a period in a VM stall,
    // just before a sample the probe drops), so seq + (k + 1) is granted from k - 0.05 periods
    // apart. Over the run: on average at most one number per period (a plant catching up after
    // a stall publishes a burst, which only repays the periods it missed), which catches a plant
    // that numbers two per period, whatever the drops.
    for w in r.states.windows(2) {
        if w[1].seq <= w[0].seq {
            continue;
        }
        let periods = w[1].stamp_ns.saturating_sub(w[0].stamp_ns) as f64 / period_ns as f64;
        ahead += u64::from(w[1].seq - w[0].seq > (periods + 0.05).floor() as u64 + 1);
    }
    if let (Some(a), Some(b)) = (r.states.first(), r.states.last()) {
        let span = b.stamp_ns.saturating_sub(a.stamp_ns) as f64 / period_ns as f64;
        if b.seq > a.seq && (b.seq - a.seq) as f64 > 1.02 * span + 2.0 {
            ahead += 1;
        }
    }
    check(
        "sequence numbers",
        back == 0 && ahead == 0 && !r.states.is_empty(),
        format!(
            "{back} repeated or backwards, {ahead} advancing faster than the stamps, {gaps} skipped over {} states",
            r.states.len()
        ),
    )
}

/// stamp_ns increases strictly and is CLOCK_MONOTONIC: never ahead of the probe's clock at
/// receipt, and normally within a few periods behind it.
pub fn stamps(r: &Record) -> Check {
    let back = r.states.windows(2).filter(|w| w[1].stamp_ns <= w[0].stamp_ns).count();
    let ahead = r.states.iter().filter(|s| s.stamp_ns > s.recv_ns + 1_000_000).count();
    let mut age: Vec<u64> = r.states.iter().map(|s| s.recv_ns.saturating_sub(s.stamp_ns)).collect();
    let med = median(&mut age).unwrap_or(u64::MAX);
    check(
        "stamps (CLOCK_MONOTONIC, increasing)",
        back == 0 && ahead == 0 && med <= 50_000_000,
        format!(
            "{back} not increasing, {ahead} more than 1 ms in the future, median age at receipt {:.3} ms",
            ms(med)
        ),
    )
}

/// Every state has the declared dof, finite values and zero padding.
pub fn content(r: &Record, dof: u32) -> Check {
    let wrong_dof = r.states.iter().filter(|s| s.dof != dof).count();
    let non_finite = r.states.iter().filter(|s| !s.finite || !s.tau_finite).count();
    let padding = r.states.iter().filter(|s| !s.padding_zero).count();
    check(
        "state content (dof, finite, zero padding)",
        wrong_dof + non_finite + padding == 0 && !r.states.is_empty(),
        format!("{wrong_dof} with dof != {dof}, {non_finite} non-finite, {padding} with non-zero padding"),
    )
}

/// PlantTiming arrives at least once a second with counters that never decrease and count the
/// states published.
pub fn plant_timing(r: &Record) -> Check {
    let name = "plant timing (PlantTiming counters)";
    if r.timing.len() < 2 {
        return check(name, false, format!("{} PlantTiming received", r.timing.len()));
    }
    let decreasing = r
        .timing
        .windows(2)
        .filter(|w| {
            let (a, b) = (&w[0].1, &w[1].1);
            b.states < a.states
                || b.commands < a.commands
                || b.rejected_commands < a.rejected_commands
                || b.timeout_periods < a.timeout_periods
        })
        .count();
    let gap = r.timing.windows(2).map(|w| w[1].0 - w[0].0).max().unwrap_or(0);
    let (_, first) = r.timing[0];
    let (t1, last) = *r.timing.last().unwrap();
    // The states the plant stamped between its two reports (its own clock, so the window is
    // the counters' own: a delivery delay or a stall of this probe moves no state across it).
    let seen = r
        .states
        .iter()
        .filter(|s| s.stamp_ns > first.stamp_ns && s.stamp_ns <= last.stamp_ns)
        .count() as u64;
    let silent_at_end = r.states.last().map_or(0, |s| s.recv_ns.saturating_sub(t1));
    let counted = last.states.saturating_sub(first.states);
    check(
        name,
        decreasing == 0 && gap <= 1_000_000_000 && silent_at_end <= 1_000_000_000 && counted.saturating_mul(10) >= seen * 9,
        format!(
            "{} reports, longest gap {:.1} ms, {decreasing} with a decreasing counter, states counter +{counted} while {seen} states arrived",
            r.timing.len(),
            ms(gap)
        ),
    )
}

/// Without commands the plant flags COMMAND_TIMEOUT (brakes before the first command, watchdog
/// after the last).
pub fn idle_flagged(r: &Record, p: &Phase, engage_by: u64) -> Check {
    let e = Engaged::of(r, p, engage_by);
    check("no commands -> COMMAND_TIMEOUT", e.ok(), e.describe())
}

/// Valid commands are applied: COMMAND_TIMEOUT clears soon after the first and the plant counts
/// them, rejecting none.
pub fn accepts_valid(r: &Record, p: &Phase, period_ns: u64) -> Check {
    let name = "accepts valid commands";
    let cleared = r.states_between(p.start_ns, p.end_ns).find(|s| !timed_out(s));
    let (before, after) = (r.timing_before(p.start_ns), r.timing_before(p.end_ns + 1));
    let (Some(b), Some(a)) = (before, after) else {
        return check(name, false, "no PlantTiming around the phase");
    };
    let applied = a.commands.saturating_sub(b.commands);
    let rejected = a.rejected_commands.saturating_sub(b.rejected_commands);
    let clear_after = cleared.map(|s| s.recv_ns - p.start_ns);
    // Loose: the watchdog check judges timing; this one judges that commands are applied.
    let pass = clear_after.is_some_and(|t| t <= 100 * period_ns.max(1_000_000)) && applied > 0 && rejected == 0;
    check(
        name,
        pass,
        format!(
            "COMMAND_TIMEOUT cleared {} after the first command; plant counted {applied} applied, {rejected} rejected of {} sent",
            clear_after.map_or("never".into(), |t| format!("{:.2} ms", ms(t))),
            p.sent
        ),
    )
}

/// A malformed command is rejected: counted as rejected, never applied (so the watchdog engages
/// while only malformed commands arrive, and no non-finite torque shows up), and valid commands
/// afterwards are applied again.
pub fn rejects(r: &Record, m: Malformed, p: &Phase, next: Option<&Phase>, info: &PlantInfo, engage_by: u64) -> Check {
    let name = format!("rejects: {}", m.name());
    if m == Malformed::NonzeroPadding && info.dof as usize == msgs::MAX_DOF {
        return check(name, true, "not applicable: the plant uses every joint slot");
    }
    let Some(next) = next.filter(|n| n.send == Send::Valid) else {
        return check(name, false, "probe script error: no recovery phase");
    };
    let (Some(b), Some(a)) = (r.timing_before(p.start_ns), r.timing_before(next.end_ns + 1)) else {
        return check(name, false, "no PlantTiming around the phase");
    };
    let rejected = a.rejected_commands.saturating_sub(b.rejected_commands);
    let e = Engaged::of(r, p, engage_by);
    let nan_applied = r.states_between(p.start_ns, next.end_ns).any(|s| !s.tau_finite);
    let recovered = r.states_between(next.start_ns, next.end_ns).any(|s| !timed_out(s));
    let pass = rejected > 0 && e.ok() && !nan_applied && recovered;
    let age_rule = if m == Malformed::StaleState && !pass {
        format!(
            " (commands answering states older than {:.0} ms must be rejected)",
            ms(MAX_COMMAND_AGE_NS)
        )
    } else {
        String::new()
    };
    check(
        name,
        pass,
        format!(
            "{rejected} counted rejected of {} sent; watchdog {}{}; {}{age_rule}",
            p.sent,
            e.describe(),
            if nan_applied {
                "; NON-FINITE measured torque"
            } else {
                ""
            },
            if recovered {
                "valid commands applied again"
            } else {
                "did NOT resume on valid commands"
            }
        ),
    )
}

/// When commands stop, the watchdog flags COMMAND_TIMEOUT within its declared time (median over
/// the trials, to the first flagged state's stamp) and every trial engages within 1 s.
pub fn watchdog(r: &Record, timeout: u64, engage_by: u64, period_ns: u64) -> Check {
    let name = "watchdog engages within its declared time";
    let mut lat = Vec::new();
    // Each latency less the time the plant lost to a stall in the trial (its longest stamp gap
    // beyond one period): a stalled plant takes the last command late, which is not its fault.
    let mut judged = Vec::new();
    let mut never = 0;
    // The periods under the watchdog action are counted (PlantTiming.timeout_periods).
    let mut first_trial = None;
    for (i, p) in r.phases.iter().enumerate() {
        let prev_valid = i > 0 && r.phases[i - 1].send == Send::Valid;
        if p.send != Send::Nothing || !prev_valid {
            continue;
        }
        let Some(last) = r.phases[i - 1].last_sent_ns else {
            continue;
        };
        first_trial.get_or_insert(p.start_ns);
        match r
            .states_between(last, p.end_ns)
            .find(|s| timed_out(s) && s.stamp_ns >= last)
        {
            Some(f) if f.stamp_ns - last <= 1_000_000_000 => {
                let before = r
                    .states
                    .iter()
                    .rev()
                    .find(|s| s.stamp_ns < last)
                    .map_or(last, |s| s.stamp_ns);
                let stamps: Vec<u64> = std::iter::once(before)
                    .chain(r.states_between(last, f.recv_ns + 1).map(|s| s.stamp_ns))
                    .collect();
                let gap = stamps.windows(2).map(|w| w[1].saturating_sub(w[0])).max().unwrap_or(0);
                lat.push(f.stamp_ns - last);
                judged.push((f.stamp_ns - last).saturating_sub(gap.saturating_sub(period_ns)));
            }
            _ => never += 1,
        }
    }
    let trials = lat.len() + never;
    let list: Vec<String> = lat.iter().map(|l| format!("{:.2}", ms(*l))).collect();
    let med = median(&mut judged);
    // From the report before the first trial to the newest one (the script ends with a trial).
    let counted = match (first_trial.and_then(|t| r.timing_before(t)), r.timing.last()) {
        (Some(b), Some((_, a))) => a.timeout_periods.saturating_sub(b.timeout_periods),
        _ => 0,
    };
    check(
        name,
        trials > 0 && never == 0 && med.is_some_and(|m| m <= engage_by) && counted > 0,
        format!(
            "{trials} trials: engaged after [{}] ms (median {} less stalls), declared {:.3} ms, allowed {:.3} ms; {counted} periods counted in timeout_periods{}",
            list.join(", "),
            med.map_or("-".into(), |m| format!("{:.2} ms", ms(m))),
            ms(timeout),
            ms(engage_by),
            if never > 0 {
                format!("; {never} trials never engaged within 1 s")
            } else {
                String::new()
            }
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{name32, pack, PlantTiming, WIRE_VERSION};

    /// The controller's default phase.
    const PHASE: u64 = msgs::DEFAULT_PHASE_AFTER_STATE_NS;

    const P: u64 = 1_000_000;

    fn info() -> PlantInfo {
        PlantInfo {
            wire_version: WIRE_VERSION,
            dof: 2,
            rate_hz: 1000.0,
            model: name32("lewis"),
            command_timeout_ns: 5 * P,
            lockstep: 0,
            _reserved: 0,
            ..Default::default()
        }
        .with_torque_limits(&[100.0, 100.0])
    }

    /// What a conforming plant shows the probe's script: states every period, COMMAND_TIMEOUT
    /// 5 periods after the last valid command, every malformed command counted as rejected.
    fn conforming() -> Record {
        let script = [
            (Send::Nothing, 500),
            (Send::Valid, 200),
            (Send::Bad(Malformed::NanTorque), 60),
            (Send::Valid, 100),
            (Send::Nothing, 100),
            (Send::Valid, 100),
        ];
        let mut r = Record::default();
        let (mut t, mut seq) = (10_000 * P, 0);
        let (mut applied, mut rejected, mut timeouts) = (0, 0, 0);
        let mut last_valid: Option<u64> = None;
        for (send, len) in script {
            let mut phase = Phase {
                send,
                start_ns: t,
                end_ns: t,
                sent: 0,
                last_sent_ns: None,
            };
            for _ in 0..len {
                let flagged = last_valid.is_none_or(|l| t - l > 5 * P);
                timeouts += u64::from(flagged && last_valid.is_some());
                r.states.push(StateObs {
                    recv_ns: t + P / 10,
                    seq,
                    stamp_ns: t,
                    dof: 2,
                    flags: state_flags::HAS_MEASURED_TORQUE | if flagged { state_flags::COMMAND_TIMEOUT } else { 0 },
                    finite: true,
                    padding_zero: true,
                    tau_finite: true,
                    tau_measured: pack(&[if flagged { 0.0 } else { 3.0 }, -40.0]),
                });
                match send {
                    Send::Valid => {
                        applied += 1;
                        last_valid = Some(t + P / 5);
                    }
                    Send::Bad(_) => rejected += 1,
                    Send::Nothing => {}
                }
                if send != Send::Nothing {
                    phase.sent += 1;
                    phase.last_sent_ns = Some(t + P / 5);
                }
                if seq % 20 == 0 {
                    r.info.push((t, info()));
                    let timing = PlantTiming {
                        states: seq,
                        commands: applied,
                        rejected_commands: rejected,
                        timeout_periods: timeouts,
                        ..Default::default()
                    };
                    r.timing.push((t + P / 10, timing));
                }
                seq += 1;
                t += P;
            }
            phase.end_ns = t;
            r.phases.push(phase);
        }
        r
    }

    fn failed(r: &Record, i: &PlantInfo) -> Vec<String> {
        all(r, i, PHASE)
            .into_iter()
            .filter(|c| !c.pass)
            .map(|c| format!("{}: {}", c.name, c.detail))
            .collect()
    }

    #[test]
    fn a_conforming_trace_passes_every_check() {
        let f = failed(&conforming(), &info());
        assert!(f.is_empty(), "{f:#?}");
        let warned: Vec<_> = all(&conforming(), &info(), PHASE)
            .into_iter()
            .filter(|c| c.warn)
            .collect();
        assert!(warned.is_empty(), "{warned:#?}");
    }

    #[test]
    fn the_rate_is_judged_without_machine_stalls_but_a_sparse_plant_fails() {
        // A 150 ms stall (no state received) does not make a plant slow; states missing one in
        // three all along do.
        let mut stalled = conforming();
        let t0 = stalled.states[100].recv_ns;
        stalled.states.retain(|st| !(t0..t0 + 150 * P).contains(&st.recv_ns));
        assert!(rate(&stalled, P).pass, "{:?}", rate(&stalled, P));
        let mut sparse = conforming();
        let mut k = 0;
        sparse.states.retain(|_| {
            k += 1;
            k % 3 != 0
        });
        let c = rate(&sparse, P);
        assert!(!c.pass, "{c:?}");
    }

    #[test]
    fn a_torque_beyond_the_announced_limit_fails() {
        let i = info();
        let c = torque_limit(&conforming(), &i);
        assert!(c.pass && c.detail.contains("largest |tau|/tau_max 0.400"), "{c:?}");
        // One state 10 % over the limit of joint 2 fails; 1 % over is sensor slack.
        let mut r = conforming();
        r.states[300].tau_measured[1] = -110.0;
        let c = torque_limit(&r, &i);
        assert!(!c.pass && c.detail.starts_with("1 of"), "{c:?}");
        r.states[300].tau_measured[1] = -101.0;
        assert!(torque_limit(&r, &i).pass);
        // Without a measured torque, or without a finite limit, there is nothing to judge.
        r.states[300].tau_measured[1] = -1e6;
        r.states
            .iter_mut()
            .for_each(|s| s.flags &= !state_flags::HAS_MEASURED_TORQUE);
        assert!(torque_limit(&r, &i).detail.starts_with("not observable"));
        let free = i.with_torque_limits(&[f64::INFINITY; 2]);
        assert!(torque_limit(&conforming(), &free).detail.starts_with("no torque limit"));
    }

    #[test]
    fn states_later_than_the_phase_warn_but_do_not_fail() {
        let i = info();
        // 3 % of the states arrive 400 us after their stamp: later than the 250 us phase.
        let mut r = conforming();
        r.states
            .iter_mut()
            .step_by(33)
            .for_each(|s| s.recv_ns = s.stamp_ns + 400_000);
        let c = in_time_for_phase(&r, PHASE);
        assert!(c.pass && c.warn, "{c:?}");
        assert!(
            c.detail.contains("later than the controller's phase of 250 us"),
            "{c:?}"
        );
        assert!(failed(&r, &i).is_empty());
        // The same states are in time for a controller with a 500 us phase.
        assert!(!in_time_for_phase(&r, 500_000).warn);
        // Fewer than 1 % late: no warning (p99 is within the phase).
        let mut r = conforming();
        r.states
            .iter_mut()
            .step_by(200)
            .for_each(|s| s.recv_ns = s.stamp_ns + 400_000);
        assert!(!in_time_for_phase(&r, PHASE).warn);
    }

    #[test]
    fn the_default_phase_is_the_scenario_parsers() {
        let f = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_pd.toml");
        let s = scenario::load(&f).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (s.realtime.phase_after_state_s * 1e9).round() as u64,
            msgs::DEFAULT_PHASE_AFTER_STATE_NS
        );
    }

    #[test]
    fn each_defect_fails_its_check() {
        let i = info();
        let fails = |r: &Record, name: &str| failed(r, &i).iter().any(|f| f.starts_with(name));
        // seq repeated once
        let mut r = conforming();
        r.states[100].seq = r.states[99].seq;
        assert!(fails(&r, "sequence numbers"));
        // a stamp from another clock (the future)
        let mut r = conforming();
        r.states[50].stamp_ns += 10 * P;
        assert!(fails(&r, "stamps"));
        // every other state missing
        let mut r = conforming();
        r.states = r.states.iter().step_by(2).copied().collect();
        assert!(fails(&r, "publishes at the declared rate"));
        // a NaN applied during the malformed phase
        let mut r = conforming();
        let bad = r.phases[2];
        r.states
            .iter_mut()
            .filter(|s| s.recv_ns > bad.start_ns && s.recv_ns < bad.end_ns)
            .for_each(|s| s.tau_finite = false);
        assert!(fails(&r, "rejects: NaN torque"));
        // no watchdog: nothing is ever flagged after the first command
        let mut r = conforming();
        let first_cmd = r.phases[1].start_ns;
        r.states
            .iter_mut()
            .filter(|s| s.stamp_ns > first_cmd)
            .for_each(|s| s.flags = 0);
        assert!(fails(&r, "watchdog engages"));
        assert!(fails(&r, "rejects: NaN torque"));
        // rejections not counted
        let mut r = conforming();
        r.timing.iter_mut().for_each(|(_, t)| t.rejected_commands = 0);
        assert!(fails(&r, "rejects: NaN torque"));
        // a counter going backwards
        let mut r = conforming();
        r.timing[5].1.states = 0;
        assert!(fails(&r, "plant timing"));
        // seq stepping by two while the stamps step by one period
        let mut r = conforming();
        r.states
            .iter_mut()
            .enumerate()
            .for_each(|(i, st)| st.seq = 2 * i as u64);
        assert!(fails(&r, "sequence numbers"));
        // periods under the watchdog never counted
        let mut r = conforming();
        r.timing.iter_mut().for_each(|(_, t)| t.timeout_periods = 0);
        assert!(fails(&r, "watchdog engages"));
        // the announcement changes midway
        let mut r = conforming();
        r.info[10].1.rate_hz = 500.0;
        assert!(fails(&r, "handshake re-announced"));
    }

    #[test]
    fn a_dropped_sample_after_a_late_stamp_is_not_a_seq_running_ahead() {
        // State 100 is stamped 0.7 periods late (woke late) and state 101 never reaches the
        // probe: seq +2 over 1.3 periods of stamps is a drop, not a plant numbering ahead.
        let mut r = conforming();
        r.states[100].stamp_ns += 7 * P / 10;
        r.states.remove(101);
        let c = sequence(&r, P);
        assert!(c.pass, "{c:?}");
        assert!(c.detail.contains("1 skipped"), "{c:?}");
        // Late by 0.97 of a period (a wake in a VM stall), then a drop: the pair spans 1.03
        // periods for seq + 2, a drop.
        let mut r = conforming();
        r.states[200].stamp_ns += 97 * P / 100;
        r.states.remove(201);
        let c = sequence(&r, P);
        assert!(c.pass, "{c:?}");
        // One jump of five numbers in one period is a plant running ahead.
        let mut r = conforming();
        r.states.iter_mut().skip(300).for_each(|st| st.seq += 4);
        let c = sequence(&r, P);
        assert!(!c.pass && c.detail.contains("1 advancing"), "{c:?}");
        let mut r = conforming();
        // Two numbers per period is still a plant running ahead.
        r.states
            .iter_mut()
            .enumerate()
            .for_each(|(i, st)| st.seq = 2 * i as u64);
        assert!(!sequence(&r, P).pass);
    }

    #[test]
    fn a_stall_across_a_phase_switch_stretches_the_engagement_bound() {
        // The plant publishes nothing for 30 ms right after the malformed phase starts, then
        // engages: a stall, not a late watchdog. Without the stall the same delay fails.
        let i = info();
        let mut r = conforming();
        let bad = r.phases[2];
        let stall = bad.start_ns..bad.start_ns + 30 * P;
        r.states.retain(|st| !stall.contains(&st.recv_ns));
        for st in r
            .states
            .iter_mut()
            .filter(|st| st.recv_ns >= stall.end && st.recv_ns < stall.end + 2 * P)
        {
            st.flags = 0; // the command taken late at the wake restarts the watchdog
        }
        let f = failed(&r, &i);
        assert!(!f.iter().any(|f| f.starts_with("rejects: NaN")), "{f:#?}");
        let mut r = conforming();
        for st in r
            .states
            .iter_mut()
            .filter(|st| st.recv_ns >= bad.start_ns && st.recv_ns < bad.start_ns + 30 * P)
        {
            st.flags = 0;
        }
        assert!(failed(&r, &i).iter().any(|f| f.starts_with("rejects: NaN")));
    }

    #[test]
    fn a_plant_stalled_in_a_watchdog_trial_is_judged_without_the_stall() {
        // The plant publishes nothing for 20 ms after the last command: its first flagged state
        // comes 20 ms late, the time it lost, not a slow watchdog.
        let mut r = conforming();
        let last = r.phases[3].last_sent_ns.unwrap();
        r.states.retain(|st| !(last..last + 20 * P).contains(&st.stamp_ns));
        let bound = 5 * P + 3 * P + WATCHDOG_SLACK_NS;
        let c = watchdog(&r, 5 * P, bound, P);
        assert!(c.pass, "{c:?}");
        assert!(c.detail.contains("engaged after [20.80]"), "{c:?}");
    }

    #[test]
    fn a_slow_watchdog_fails_and_the_bound_is_the_declared_time() {
        // Declared 5 ms; the trace engages after 5 periods: with a declared 1 ms it is too slow.
        let mut i = info();
        i.command_timeout_ns = P;
        assert!(!watchdog(&conforming(), i.command_timeout_ns, P + 3 * P, P).pass);
        assert!(watchdog(&conforming(), 5 * P, 5 * P + 3 * P + WATCHDOG_SLACK_NS, P).pass);
    }

    #[test]
    fn handshake_rejects_bad_announcements() {
        let ok = info();
        assert!(handshake(&ok).pass);
        assert!(
            handshake(&ok).detail.contains("tau_max [100, 100] N m, qd_max none"),
            "{:?}",
            handshake(&ok)
        );
        let bad: [fn(&mut PlantInfo); 13] = [
            |p| p.wire_version += 1,
            |p| p.dof = 0,
            |p| p.dof = MAX_DOF as u32 + 1,
            |p| p.rate_hz = f64::NAN,
            |p| p.rate_hz = 200_000.0,
            |p| p.model = [0; 32],
            |p| p.model[10] = b'x',
            |p| p.command_timeout_ns = 0,
            |p| p.lockstep = 1,
            |p| p.tau_max[0] = f64::NAN,
            |p| p.qd_max[1] = -1.0,
            |p| p.q_min[0] = f64::INFINITY,
            |p| p.tau_max[2] = 1.0,
        ];
        for (k, f) in bad.iter().enumerate() {
            let mut p = ok;
            f(&mut p);
            assert!(!handshake(&p).pass, "mutation {k} accepted: {p:?}");
        }
        // A peer of the previous version is told both versions.
        let mut old = ok;
        old.wire_version = WIRE_VERSION - 1;
        let want = format!("wire_version = {} (this side speaks {WIRE_VERSION})", WIRE_VERSION - 1);
        assert!(handshake(&old).detail.contains(&want), "{:?}", handshake(&old));
    }

    #[test]
    fn the_age_bound_is_the_scenario_parsers() {
        assert_eq!(MAX_COMMAND_AGE_NS as f64, scenario::MAX_COMMAND_AGE_MS * 1e6);
    }
}

//! Property-based fuzzing of `scenario::parse`: arbitrary input never panics, mutated shipped
//! scenarios either parse into a scenario that respects the validated invariants or give a
//! located, non-empty error.

use proptest::prelude::*;
use proptest::sample::Index;
use scenario::{parse, ConfigError, Scenario, TrajectorySpec, MAX_RATE_HZ};
use std::path::{Path, PathBuf};
use std::sync::LazyLock;

/// Every shipped scenario (config/*.toml and config/experiments/*/*.toml), with its path.
static SHIPPED: LazyLock<Vec<(PathBuf, String)>> = LazyLock::new(|| {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let out: Vec<(PathBuf, String)> = scenario::files::shipped(&config)
        .unwrap()
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    assert!(out.len() >= 10, "expected the shipped scenarios, found {}", out.len());
    out
});

/// `n` cases from a fixed seed, so CI is reproducible; `PROPTEST_CASES` and `PROPTEST_RNG_SEED`
/// from the environment for a longer or a different hunt (a failure prints its minimal input, to
/// be kept as a regression in malformed.rs).
fn cases(n: u32) -> ProptestConfig {
    let n = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(n);
    let default = ProptestConfig::default();
    let rng_seed = match std::env::var_os("PROPTEST_RNG_SEED") {
        Some(_) => default.rng_seed,
        None => proptest::test_runner::RngSeed::Fixed(0x0a_c7_1c),
    };
    ProptestConfig {
        cases: n,
        failure_persistence: None,
        rng_seed,
        ..default
    }
}

/// The error, if any, is non-empty and located inside the text: `Display` starts with
/// `file:line:col: ` and, when a key is named, `key: `; every echoed key is capped.
fn check_error(path: &Path, text: &str, e: &ConfigError) -> Result<(), TestCaseError> {
    prop_assert!(!e.reason.trim().is_empty(), "empty reason: {e:?}");
    prop_assert_eq!(&e.file, path);
    prop_assert!(e.line >= 1 && e.column >= 1, "not located: {e}");
    let shown = e.to_string();
    let mut prefix = format!("{}:{}:{}: ", path.display(), e.line, e.column);
    if !e.key.is_empty() {
        prefix = format!("{prefix}{}: ", e.key);
    }
    prop_assert!(shown.starts_with(&prefix), "{shown:?} does not start with {prefix:?}");
    prop_assert!(
        e.line <= text.lines().count() + 1,
        "line {} past the end of the text: {e}",
        e.line
    );
    prop_assert!(
        e.key.split('.').all(|k| k.chars().count() <= 2 + 65),
        "uncapped key: {e}"
    );
    Ok(())
}

/// What validation promises about an accepted scenario.
fn check_scenario(s: &Scenario) -> Result<(), TestCaseError> {
    let n = s.dof();
    let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
    prop_assert!(
        s.rate_hz.is_finite() && s.rate_hz > 0.0 && s.rate_hz <= MAX_RATE_HZ,
        "rate {}",
        s.rate_hz
    );
    prop_assert!(
        s.duration_s.is_finite() && s.duration_s > 0.0,
        "duration {}",
        s.duration_s
    );
    prop_assert!(
        s.status_rate_hz > 0.0 && s.status_rate_hz <= s.rate_hz,
        "status rate {}",
        s.status_rate_hz
    );
    let p = &s.plant;
    prop_assert!(
        fin(&p.theta) && p.theta.len() == s.arm.param_names().len(),
        "plant theta {:?}",
        p.theta
    );
    prop_assert!(fin(&p.q0) && p.q0.len() == n && fin(&p.qd0) && p.qd0.len() == n);
    prop_assert!((1..=1000).contains(&p.substeps));
    prop_assert!(
        p.torque_limit.len() == n && p.torque_limit.iter().all(|t| *t > 0.0),
        "{:?}",
        p.torque_limit
    );
    prop_assert!(p.command_timeout_s.is_finite() && p.command_timeout_s > 0.0);
    let c = &s.controller;
    // Known gap (see malformed.rs, `known_gap_theta_scale_overflow`): theta_scale times the true
    // parameters can overflow to inf and is accepted; only NaN is asserted absent here.
    prop_assert!(
        c.theta.iter().all(|x| !x.is_nan()) && c.theta.len() == s.arm.controller_arm().param_names().len(),
        "controller theta {:?}",
        c.theta
    );
    for (k, v) in &c.values {
        // h_c is an offset (any sign); every other numeric key a gain or a bound.
        prop_assert!(*k == "h_c" || v.iter().all(|x| *x >= 0.0), "controller.{k} = {v:?}");
    }
    // A task-space law's trajectory is in its m task coordinates.
    let n = s.task.as_ref().map_or(n, |t| t.dim());
    if let Some((lo, hi)) = &c.bounds {
        prop_assert!(lo.iter().zip(hi).all(|(l, h)| l <= h), "bounds {lo:?} {hi:?}");
    }
    match &s.trajectory {
        TrajectorySpec::Line {
            from,
            to,
            start,
            duration,
        } => {
            prop_assert!(from.as_ref().is_none_or(|f| fin(f) && f.len() == n) && fin(to) && to.len() == n);
            prop_assert!(start.is_finite() && *start >= 0.0 && duration.is_finite() && *duration > 0.0);
        }
        TrajectorySpec::Circle {
            center,
            radius,
            omega,
            ramp,
            ..
        } => {
            prop_assert!(fin(center) && center.len() == n && *radius > 0.0 && omega.is_finite() && *ramp >= 0.0)
        }
        TrajectorySpec::Rectangle {
            center,
            size,
            blend,
            speed,
            ramp,
            ..
        } => {
            prop_assert!(fin(center) && center.len() == n && size.0 > 0.0 && size.1 > 0.0);
            prop_assert!(*blend >= 0.0 && *blend <= 0.5 * size.0.min(size.1) && *speed > 0.0 && *ramp >= 0.0);
        }
        TrajectorySpec::Hold { q } => prop_assert!(fin(q) && q.len() == n),
        TrajectorySpec::Sinusoid {
            amplitude,
            omega,
            phase,
            offset,
        } => {
            prop_assert!([amplitude, omega, phase, offset].iter().all(|v| fin(v) && v.len() == n))
        }
        TrajectorySpec::RaisedCosine {
            amplitude,
            omega,
            offset,
        } => {
            prop_assert!([amplitude, omega, offset].iter().all(|v| fin(v) && v.len() == n))
        }
        TrajectorySpec::SquareAccel {
            amplitude,
            period,
            offset,
        } => {
            prop_assert!([amplitude, period, offset].iter().all(|v| fin(v) && v.len() == n));
            prop_assert!(period.iter().all(|p| *p > 0.0));
        }
        TrajectorySpec::MinimumJerk {
            from,
            to,
            start,
            duration,
        } => {
            prop_assert!(fin(from) && fin(to) && from.len() == n && to.len() == n);
            prop_assert!(start.is_finite() && *start >= 0.0 && duration.is_finite() && *duration > 0.0);
        }
        TrajectorySpec::MoveTo { to, hold, duration, .. } => {
            prop_assert!(fin(to) && to.len() == n && hold.is_finite() && *hold >= 0.0);
            prop_assert!(duration.is_finite() && *duration > 0.0);
        }
        TrajectorySpec::Table { samples, .. } => prop_assert!(samples.len() >= 2),
        TrajectorySpec::SadeghHorowitz => prop_assert_eq!(n, 2),
    }
    let k = &s.conditions;
    prop_assert!(
        k.noise_q_std.is_finite() && k.noise_q_std >= 0.0 && k.noise_qd_std.is_finite() && k.noise_qd_std >= 0.0
    );
    if let Some((at, theta)) = &k.parameter_change {
        prop_assert!(
            at.is_finite() && *at >= 0.0 && fin(theta),
            "parameter change {at} {theta:?}"
        );
    }
    Ok(())
}

fn check(path: &Path, text: &str) -> Result<(), TestCaseError> {
    match parse(path, text) {
        Ok(s) => check_scenario(&s),
        Err(e) => check_error(path, text, &e),
    }
}

// ---------------------------------------------------------------- (a) arbitrary input

const KEYS: &[&str] = &[
    "name",
    "description",
    "rate_hz",
    "duration_s",
    "status_rate_hz",
    "model",
    "a1",
    "a2",
    "gravity",
    "theta",
    "q0",
    "qd0",
    "substeps",
    "torque_limit",
    "command_timeout_ms",
    "law",
    "theta_scale",
    "bounds",
    "switching",
    "fixed_inertia_q",
    "hidden",
    "rbf_width",
    "seed",
    "kp",
    "kd",
    "kv",
    "ki",
    "integral_limit",
    "lambda",
    "gamma",
    "kn",
    "q_pos",
    "q_vel",
    "accel_cutoff_hz",
    "min_inertia_eig",
    "rho",
    "eps",
    "alpha",
    "k_switch",
    "phi",
    "switching_gamma",
    "sigma",
    "e_mod",
    "dead_zone",
    "f_gain",
    "kappa",
    "kz",
    "rbf_half_width",
    "kind",
    "q",
    "amplitude",
    "omega_rad_s",
    "phase_rad",
    "offset",
    "period_s",
    "q_from",
    "q_to",
    "start_s",
    "move_s",
    "file",
    "noise_q_std",
    "noise_qd_std",
    "disturbance",
    "parameter_change",
    "fifo_priority",
    "cpu_affinity",
    "lock_memory",
    "phase_after_state_us",
    "clock",
    "at_s",
    "torque",
    "std",
    "m1",
    "m2",
    "I",
    "F",
    "mgd",
    "a3",
    "a4",
    "saturation",
    "f0",
    "mu2",
    "v_b",
    "f_b",
];
const SECTIONS: &[&str] = &[
    "run",
    "arm",
    "plant",
    "controller",
    "trajectory",
    "realtime",
    "conditions",
];
const WORDS: &[&str] = &[
    "lewis",
    "link1",
    "slotine_li",
    "experimental_2dof",
    "pd_gravity",
    "computed_torque",
    "computed_torque_pid",
    "computed_torque_fixed_inertia",
    "sliding_mode",
    "neural_network",
    "robust_passivity",
    "robust_saturation",
    "desired_compensation",
    "adaptive_computed_torque",
    "adaptive_inverse_dynamics",
    "freeze",
    "off",
    "hold",
    "sinusoid",
    "minimum_jerk",
    "table",
    "sadegh_horowitz",
    "square_accel",
    "raised_cosine",
    "constant",
    "noise",
    "timer",
    "plant",
    "joint",
    "parameter",
    "",
];

/// Numbers as TOML text, biased to the edge cases.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => any::<f64>().prop_map(|x| if x.is_nan() { "nan".into() } else if x.is_infinite() {
            if x > 0.0 { "inf".into() } else { "-inf".into() }
        } else { format!("{x:?}") }),
        2 => (-3i64..=3).prop_map(|i| i.to_string()),
        1 => any::<i64>().prop_map(|i| i.to_string()),
        1 => (0.0f64..2000.0).prop_map(|x| format!("{x:?}")),
        3 => prop::sample::select(vec![
            "nan", "+nan", "-nan", "inf", "+inf", "-inf", "0", "-0", "0.0", "-0.0", "1e309", "-1e309",
            "1.7976931348623157e308", "-1.7976931348623157e308", "5e-324", "2.2250738585072014e-308", "1e-320",
            "9223372036854775807", "9223372036854775808", "-9223372036854775808", "-9223372036854775809", "1000",
            "100001", "1e5", "4294967296", "18446744073709551615",
        ])
        .prop_map(String::from),
    ]
}

/// A TOML-ish value: number, string, array, inline table, boolean or junk.
fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        4 => number(),
        2 => prop::sample::select(WORDS).prop_map(|w| format!("{w:?}")),
        1 => "[a-z0-9_ .\"=,\\[\\]{}#-]{0,12}",
        1 => prop::sample::select(vec!["true", "false", "\"\"", "[]", "{}", "1979-05-27"]).prop_map(String::from),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..4).prop_map(|v| {
                let kv: Vec<String> = v.into_iter().map(|(k, x)| format!("{k} = {x}")).collect();
                format!("{{ {} }}", kv.join(", "))
            }),
        ]
    })
}

fn toml_line() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (prop::sample::select(KEYS), value()).prop_map(|(k, v)| format!("{k} = {v}")),
        2 => prop::sample::select(SECTIONS).prop_map(|s| format!("[{s}]")),
        1 => "[a-z_.\\[\\]]{0,10}".prop_map(|s| format!("[{s}]")),
        1 => "\\PC{0,30}",
    ]
}

proptest! {
    #![proptest_config(cases(1000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        let text = String::from_utf8_lossy(&bytes);
        check(Path::new("fuzz.toml"), &text)?;
    }

    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        check(Path::new("fuzz.toml"), &text)?;
    }

    #[test]
    fn toml_shaped_text_never_panics(lines in prop::collection::vec(toml_line(), 0..40)) {
        check(Path::new("fuzz.toml"), &lines.join("\n"))?;
    }
}

// ---------------------------------------------------------------- (b) mutated scenarios

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(Index),
    DuplicateLine(Index),
    SwapLines(Index, Index),
    /// Replace the i-th number of the text.
    ReplaceNumber(Index, String),
    /// Replace the value of the i-th `key = value` line (quoted or raw).
    ReplaceValue(Index, String, bool),
    InsertLine(Index, String),
    /// Cut the text at this fraction of its length.
    Truncate(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        2 => any::<Index>().prop_map(Mutation::DeleteLine),
        2 => any::<Index>().prop_map(Mutation::DuplicateLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        6 => (any::<Index>(), number()).prop_map(|(i, x)| Mutation::ReplaceNumber(i, x)),
        3 => (any::<Index>(), prop_oneof![value(), "\\PC{0,16}", any::<String>()], any::<bool>())
            .prop_map(|(i, v, q)| Mutation::ReplaceValue(i, v, q)),
        2 => (any::<Index>(), toml_line()).prop_map(|(i, l)| Mutation::InsertLine(i, l)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
    ]
}

/// Byte ranges of the numbers in `text` (a digit, or a sign and a digit, not inside a word).
fn numbers(text: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || ((b[i] == b'-' || b[i] == b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let in_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.');
        if starts && !in_word {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_alphanumeric() || matches!(b[j], b'.' | b'_' | b'+' | b'-')) {
                j += 1;
            }
            out.push(i..j);
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        lines.push(String::new());
    }
    match m {
        Mutation::DeleteLine(i) => {
            lines.remove(i.index(lines.len()));
        }
        Mutation::DuplicateLine(i) => {
            let k = i.index(lines.len());
            lines.insert(k, lines[k].clone());
        }
        Mutation::SwapLines(a, b) => {
            let n = lines.len();
            lines.swap(a.index(n), b.index(n));
        }
        Mutation::ReplaceNumber(i, x) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let r = nums[i.index(nums.len())].clone();
            return format!("{}{x}{}", &text[..r.start], &text[r.end..]);
        }
        Mutation::ReplaceValue(i, v, quoted) => {
            let assignments: Vec<usize> = (0..lines.len())
                .filter(|k| !lines[*k].trim_start().starts_with('#') && lines[*k].contains('='))
                .collect();
            if assignments.is_empty() {
                return text.to_string();
            }
            let k = assignments[i.index(assignments.len())];
            let eq = lines[k].find('=').unwrap();
            let v = if *quoted { format!("{:?}", v) } else { v.clone() };
            lines[k] = format!("{} {v}", &lines[k][..=eq]);
        }
        Mutation::InsertLine(i, l) => {
            let k = i.index(lines.len() + 1);
            lines.insert(k, l.clone());
        }
        Mutation::Truncate(i) => {
            let mut cut = i.index(text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
    }
    lines.join("\n") + "\n"
}

#[test]
fn shipped_scenarios_are_valid_bases() {
    for (path, text) in SHIPPED.iter() {
        let s = parse(path, text).unwrap_or_else(|e| panic!("{e}"));
        check_scenario(&s).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

proptest! {
    #![proptest_config(cases(1000))]

    #[test]
    fn mutated_scenarios_parse_or_give_a_located_error(
        base in any::<Index>(),
        muts in prop::collection::vec(mutation(), 1..=3),
    ) {
        let (path, text) = &SHIPPED[base.index(SHIPPED.len())];
        let mut t = text.clone();
        for m in &muts {
            t = apply(&t, m);
        }
        check(path, &t)?;
    }

    /// One number of a shipped scenario replaced: the most common edit, on its own.
    #[test]
    fn one_number_replaced(base in any::<Index>(), at in any::<Index>(), x in number()) {
        let (path, text) = &SHIPPED[base.index(SHIPPED.len())];
        let t = apply(text, &Mutation::ReplaceNumber(at, x));
        check(path, &t)?;
    }
}

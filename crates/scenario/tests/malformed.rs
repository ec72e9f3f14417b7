//! Malformed scenario files: each case is a valid base scenario with one textual edit, and the
//! exact `ConfigError` it must produce (key, line computed from the edited text, a fragment of
//! the reason). Errors are printed in every assertion message.

use scenario::{parse, ConfigError};
use std::path::Path;

/// Slotine-Li on the Lewis arm, every section present (including the optional ones).
const ADAPTIVE: &str = r#"name = "base"
description = "malformed-scenario base: Slotine-Li on the Lewis arm"

[run]
rate_hz = 1000
duration_s = 2
status_rate_hz = 50

[arm]
model = "lewis"
a1 = 1.0
a2 = 1.0
gravity = 9.8

[plant]
theta = { m1 = 0.8, m2 = 2.3 }
q0 = [0.0, 0.0]
qd0 = [0.0, 0.0]
substeps = 4
torque_limit = 1000.0
command_timeout_ms = 50

[controller]
law = "slotine_li"
theta = { m1 = 0.0, m2 = 0.0 }
kd = 20.0
lambda = 5.0
gamma = 10.0
bounds = { m1 = [0.0, 5.0], m2 = [0.0, 10.0] }

[trajectory]
kind = "sinusoid"
amplitude = [1.0, 1.0]
omega_rad_s = [1.0, 1.0]
phase_rad = [0.0, 1.5707963267948966]
offset = [0.0, 0.0]

[realtime]
clock = "timer"

[conditions]
seed = 7
noise_q_std = 1e-4
noise_qd_std = 1e-3
parameter_change = { at_s = 1.0, theta = { m2 = 3.0 } }
"#;

/// Computed-torque PID (fixed, physical model) on a set point.
const PID: &str = r#"name = "pid"

[run]
rate_hz = 1000
duration_s = 2

[arm]
model = "lewis"

[plant]
theta = { m1 = 0.8, m2 = 2.3 }
torque_limit = [1000.0, 500.0]

[controller]
law = "computed_torque_pid"
theta_scale = 1.3
kp = 100.0
kd = 20.0
ki = 200.0
integral_limit = 0.05

[trajectory]
kind = "hold"
q = [0.5, -0.3]
"#;

/// Where the error must point: every error is located, a missing key at the table it belongs in.
#[derive(Debug, Clone, Copy)]
enum At {
    /// The (unique) line of the edited text that contains this marker.
    Line(&'static str),
}

struct Case {
    name: &'static str,
    base: &'static str,
    /// The edit: `from` (unique in the base) is replaced by `to`.
    from: &'static str,
    to: &'static str,
    key: &'static str,
    at: At,
    reason: &'static str,
}

const fn case(
    name: &'static str,
    base: &'static str,
    from: &'static str,
    to: &'static str,
    key: &'static str,
    at: At,
    reason: &'static str,
) -> Case {
    Case {
        name,
        base,
        from,
        to,
        key,
        at,
        reason,
    }
}

use At::Line;

const SINUSOID_BLOCK: &str = "kind = \"sinusoid\"
amplitude = [1.0, 1.0]
omega_rad_s = [1.0, 1.0]
phase_rad = [0.0, 1.5707963267948966]
offset = [0.0, 0.0]
";

#[rustfmt::skip]
const CASES: &[Case] = &[
    // --- TOML syntax and structure (reported by the parser or the deserializer, located by key) ---
    case("syntax: unclosed table header", ADAPTIVE, "[plant]", "[plant", "plant", Line("[plant"), "unclosed table, expected `]`"),
    case("duplicate key", ADAPTIVE, "rate_hz = 1000", "rate_hz = 1000\nrate_hz = 500 # dup", "run.rate_hz", Line("# dup"), "duplicate key"),
    // --- unknown keys in every section ---
    case("unknown top-level key", ADAPTIVE, "name = \"base\"", "name = \"base\"\ncolour = \"red\"", "colour", Line("colour"), "unknown field `colour`"),
    case("unknown top-level table", ADAPTIVE, "[realtime]", "[realtim]", "realtim", Line("[realtim]"), "unknown field `realtim`"),
    case("unknown key in [run]", ADAPTIVE, "duration_s = 2", "duration_s = 2\nrate_khz = 1", "run.rate_khz", Line("rate_khz"), "unknown field `rate_khz`"),
    case("unknown key in [arm]", ADAPTIVE, "gravity = 9.8", "gravity = 9.8\na3 = 1.0", "arm.a3", Line("a3 = 1.0"), "unknown field `a3`"),
    case("unknown key in [plant]", ADAPTIVE, "substeps = 4", "substeps = 4\nfriction = 0.1", "plant.friction", Line("friction"), "unknown field `friction`"),
    case("unknown key in [controller]", ADAPTIVE, "kd = 20.0", "kd = 20.0\nkdd = 1.0", "controller.kdd", Line("kdd"), "unknown field `kdd`"),
    case("unknown key in [trajectory]", ADAPTIVE, "offset = [0.0, 0.0]", "offset = [0.0, 0.0]\nfrequency = 1.0", "trajectory.frequency", Line("frequency"), "unknown field `frequency`"),
    case("unknown key in [realtime]", ADAPTIVE, "clock = \"timer\"", "clock = \"timer\"\npriority = 80", "realtime.priority", Line("priority"), "unknown field `priority`"),
    case("unknown key in [conditions]", ADAPTIVE, "seed = 7", "seed = 7\nnoise_tau_std = 0.1", "conditions.noise_tau_std", Line("noise_tau_std"), "unknown field `noise_tau_std`"),
    case("unknown key in parameter_change", ADAPTIVE, "at_s = 1.0,", "at_s = 1.0, when = 2,", "conditions.parameter_change.when", Line("when = 2"), "unknown field `when`"),
    // --- wrong types ---
    case("string for a number", ADAPTIVE, "duration_s = 2", "duration_s = \"2\"", "run.duration_s", Line("duration_s"), "invalid type: string"),
    case("array for a scalar", ADAPTIVE, "rate_hz = 1000", "rate_hz = [1000]", "run.rate_hz", Line("rate_hz = [1000]"), "invalid type: sequence"),
    case("string for an integer", ADAPTIVE, "substeps = 4", "substeps = \"four\"", "plant.substeps", Line("substeps"), "invalid type: string"),
    case("float for an integer", ADAPTIVE, "substeps = 4", "substeps = 4.5", "plant.substeps", Line("substeps"), "invalid type: floating point"),
    case("number for the arm name", ADAPTIVE, "model = \"lewis\"", "model = 3", "arm.model", Line("model = 3"), "invalid type: integer"),
    case("string for a gain", ADAPTIVE, "kd = 20.0", "kd = \"20\"", "controller.kd", Line("kd = \"20\""), "a number, or an array of numbers"),
    case("inline table for a gain", ADAPTIVE, "kd = 20.0", "kd = { value = 20.0 }", "controller.kd", Line("kd = {"), "invalid type: map, expected a number, or an array of numbers"),
    case("array for the law", ADAPTIVE, "law = \"slotine_li\"", "law = [\"slotine_li\"]", "controller.law", Line("law = ["), "invalid type: sequence, expected a string"),
    case("string in a vector", ADAPTIVE, "q0 = [0.0, 0.0]", "q0 = [0.0, \"0\"]", "plant.q0", Line("q0 ="), "invalid type: string"),
    case("duplicate key in an inline table", ADAPTIVE, "m1 = 0.8, m2 = 2.3", "m1 = 0.8, m1 = 2.3", "plant.theta", Line("m1 = 0.8, m1"), "duplicate key"),
    case("duplicate table", ADAPTIVE, "[realtime]", "[run] # again", "run", Line("# again"), "duplicate key"),
    case("bad value syntax", ADAPTIVE, "kd = 20.0", "kd = 20.0.0", "controller.kd", Line("kd = 20.0.0"), "invalid"),
    case("name escapes out/", ADAPTIVE, "name = \"base\"", "name = \"../../ESCAPED\"", "name", Line("ESCAPED"), "does not start with '.'"),
    case("name with a slash", ADAPTIVE, "name = \"base\"", "name = \"a/b\"", "name", Line("a/b"), "character '/'"),
    case("empty name", ADAPTIVE, "name = \"base\"", "name = \"\"", "name", Line("name = \"\""), "got 0 characters"),
    case("array for a scalar-only gain", ADAPTIVE, "gamma = 10.0", "gamma = 10.0\nsigma = [0.1, 0.1]", "controller.sigma", Line("sigma"), "must be a single number"),
    // --- missing required keys ---
    case("missing arm.model", ADAPTIVE, "model = \"lewis\"\n", "", "arm.model", Line("[arm]"), "missing: give arm.model"),
    case("missing [arm]", ADAPTIVE, "[arm]\nmodel = \"lewis\"\na1 = 1.0\na2 = 1.0\ngravity = 9.8\n", "", "arm", Line("name = \"base\""), "missing field `arm`"),
    case("missing controller.law", ADAPTIVE, "law = \"slotine_li\"\n", "", "controller.law", Line("[controller]"), "missing field `law`"),
    case("missing controller.theta", ADAPTIVE, "theta = { m1 = 0.0, m2 = 0.0 }\n", "", "controller.theta", Line("[controller]"), "missing"),
    case("missing gain gamma", ADAPTIVE, "gamma = 10.0\n", "", "controller.gamma", Line("[controller]"), "missing: law slotine_li needs gamma"),
    case("missing gain ki (PID)", PID, "ki = 200.0\n", "", "controller.ki", Line("[controller]"), "missing: law computed_torque_pid needs ki"),
    case("missing plant parameter", ADAPTIVE, "theta = { m1 = 0.8, m2 = 2.3 }", "theta = { m1 = 0.8 }", "plant.theta", Line("theta = { m1 = 0.8 }"), "missing parameter(s) m2"),
    // --- gains: positive definite ---
    case("negative kd", ADAPTIVE, "kd = 20.0", "kd = -20.0", "controller.kd", Line("kd = -20.0"), "positive definite"),
    case("zero kd on one joint", ADAPTIVE, "kd = 20.0", "kd = [20.0, 0.0]", "controller.kd", Line("kd = [20.0, 0.0]"), "> 0"),
    case("negative gamma entry", ADAPTIVE, "gamma = 10.0", "gamma = [10.0, -1.0]", "controller.gamma", Line("gamma ="), "got -1"),
    case("zero gamma", ADAPTIVE, "gamma = 10.0", "gamma = 0.0", "controller.gamma", Line("gamma ="), "got 0"),
    case("NaN gain", ADAPTIVE, "lambda = 5.0", "lambda = nan", "controller.lambda", Line("lambda ="), "finite"),
    case("negative drift protection", ADAPTIVE, "gamma = 10.0", "gamma = 10.0\nsigma = -0.1", "controller.sigma", Line("sigma"), ">= 0"),
    // --- physical parameters ---
    case("negative plant mass", ADAPTIVE, "m1 = 0.8, m2 = 2.3", "m1 = -0.8, m2 = 2.3", "plant.theta", Line("m1 = -0.8"), "not positive definite"),
    case("non-PD fixed controller model", PID, "theta_scale = 1.3", "theta = { m1 = 0.0, m2 = 0.0 }", "controller.theta", Line("theta = { m1 = 0.0"), "not positive definite"),
    case("negative theta_scale for a fixed model", PID, "theta_scale = 1.3", "theta_scale = -1.0", "controller.theta_scale", Line("theta_scale"), "not positive definite"),
    case("theta and theta_scale", PID, "theta_scale = 1.3", "theta_scale = 1.3\ntheta = { m1 = 1.0, m2 = 3.0 }", "controller.theta_scale", Line("theta_scale"), "not both"),
    case("unknown controller parameter", ADAPTIVE, "m1 = 0.0, m2 = 0.0", "m1 = 0.0, m3 = 0.0", "controller.theta.m3", Line("m3 = 0.0"), "unknown parameter for arm lewis"),
    case("non-finite plant parameter", ADAPTIVE, "m1 = 0.8, m2 = 2.3", "m1 = 0.8, m2 = inf", "plant.theta.m2", Line("m2 = inf"), "must be finite"),
    case("negative gravity", ADAPTIVE, "gravity = 9.8", "gravity = -9.8", "arm.gravity", Line("gravity"), "in 0..=1000 m/s^2, got -9.8"),
    case("zero link length", ADAPTIVE, "a2 = 1.0", "a2 = 0.0", "arm.a2", Line("a2 ="), "> 0"),
    // --- [run] ---
    case("rate zero", ADAPTIVE, "rate_hz = 1000", "rate_hz = 0", "run.rate_hz", Line("rate_hz = 0"), "must be a finite number > 0"),
    case("rate too high", ADAPTIVE, "rate_hz = 1000", "rate_hz = 200000", "run.rate_hz", Line("rate_hz = 200000"), "above the supported"),
    case("rate infinite", ADAPTIVE, "rate_hz = 1000", "rate_hz = inf", "run.rate_hz", Line("rate_hz = inf"), "finite number > 0"),
    case("status rate above rate", ADAPTIVE, "status_rate_hz = 50", "status_rate_hz = 5000", "run.status_rate_hz", Line("status_rate_hz"), "exceeds run.rate_hz"),
    case("duration zero", ADAPTIVE, "duration_s = 2", "duration_s = 0", "run.duration_s", Line("duration_s"), "> 0"),
    // --- [plant] ---
    case("substeps zero", ADAPTIVE, "substeps = 4", "substeps = 0", "plant.substeps", Line("substeps"), "1..=1000"),
    case("torque_limit zero", ADAPTIVE, "torque_limit = 1000.0", "torque_limit = 0.0", "plant.torque_limit", Line("torque_limit"), "> 0"),
    case("torque_limit negative on a joint", PID, "torque_limit = [1000.0, 500.0]", "torque_limit = [1000.0, -500.0]", "plant.torque_limit", Line("torque_limit"), "got -500"),
    case("q0 too long", ADAPTIVE, "q0 = [0.0, 0.0]", "q0 = [0.0, 0.0, 0.0]", "plant.q0", Line("q0 ="), "needs 2 entries"),
    case("command timeout zero", ADAPTIVE, "command_timeout_ms = 50", "command_timeout_ms = 0", "plant.command_timeout_ms", Line("command_timeout_ms"), "> 0"),
    case("command timeout subnormal (0 ns on the wire)", ADAPTIVE, "command_timeout_ms = 50", "command_timeout_ms = 5e-324", "plant.command_timeout_ms", Line("command_timeout_ms"), "one period"),
    case("command timeout shorter than a period", ADAPTIVE, "command_timeout_ms = 50", "command_timeout_ms = 0.5", "plant.command_timeout_ms", Line("command_timeout_ms"), "outside [1 ms"),
    case("command age limit beyond a minute", ADAPTIVE, "command_timeout_ms = 50", "command_timeout_ms = 50\nmax_command_age_ms = 1e300", "plant.max_command_age_ms", Line("max_command_age_ms"), "1000 ms]"),
    // --- [controller] ---
    case("unknown law", ADAPTIVE, "law = \"slotine_li\"", "law = \"magic\"", "controller.law", Line("magic"), "unknown law \"magic\""),
    case("unknown arm", ADAPTIVE, "model = \"lewis\"", "model = \"scara\"", "arm.model", Line("scara"), "unknown arm \"scara\""),
    case("arm key of another arm", ADAPTIVE, "model = \"lewis\"", "model = \"slotine_li\"", "arm.a1", Line("a1 ="), "is not a parameter of arm slotine_li"),
    case("per-axis gain of wrong length", ADAPTIVE, "lambda = 5.0", "lambda = [5.0, 5.0, 5.0]", "controller.lambda", Line("lambda"), "needs 1 or 2 entries"),
    case("gain not used by the law", ADAPTIVE, "kd = 20.0", "kd = 20.0\nkp = 100.0", "controller.kp", Line("kp = 100.0"), "is not used by law slotine_li"),
    case("NN key on another law", ADAPTIVE, "kd = 20.0", "kd = 20.0\nhidden = 16", "controller.hidden", Line("hidden"), "is not used by law slotine_li"),
    case("bounds lower > upper", ADAPTIVE, "m1 = [0.0, 5.0]", "m1 = [5.0, 0.0]", "controller.bounds.m1", Line("bounds"), "lower <= upper"),
    case("bounds of one entry", ADAPTIVE, "m1 = [0.0, 5.0]", "m1 = [0.0]", "controller.bounds.m1", Line("bounds"), "[lower, upper]"),
    case("bounds exclude the estimate", ADAPTIVE, "m2 = [0.0, 10.0]", "m2 = [1.0, 10.0]", "controller.bounds.m2", Line("bounds"), "lies outside [1, 10]"),
    case("bounds on a non-adaptive law", PID, "integral_limit = 0.05", "integral_limit = 0.05\nbounds = { m1 = [0.0, 1.0] }", "controller.bounds", Line("bounds"), "does not adapt parameters"),
    // A cross-key rule: located at the key the rule names.
    case("PID ki >= kp kd", PID, "ki = 200.0", "ki = 2000.0", "controller.ki", Line("ki = 2000.0"), "must be < K_p K_d = 2000"),
    // --- [trajectory] ---
    case("unknown trajectory kind", ADAPTIVE, "kind = \"sinusoid\"", "kind = \"zigzag\"", "trajectory.kind", Line("zigzag"), "unknown trajectory \"zigzag\""),
    case("trajectory key not used by the kind", ADAPTIVE, "kind = \"sinusoid\"", "kind = \"hold\"", "trajectory.amplitude", Line("amplitude"), "is not used by trajectory kind hold"),
    case("trajectory vector too short", ADAPTIVE, "amplitude = [1.0, 1.0]", "amplitude = [1.0]", "trajectory.amplitude", Line("amplitude"), "needs 2 entries"),
    case("minimum_jerk without move_s", ADAPTIVE, SINUSOID_BLOCK, "kind = \"minimum_jerk\"\nq_from = [0.0, 0.0]\nq_to = [1.0, 1.0]\n", "trajectory.move_s", Line("[trajectory]"), "missing"),
    case("square_accel period zero", PID, "kind = \"hold\"\nq = [0.5, -0.3]", "kind = \"square_accel\"\namplitude = [1.0, 1.0]\nperiod_s = [2.0, 0.0]", "trajectory.period_s", Line("period_s"), "periods must be > 0"),
    case("table CSV missing file", ADAPTIVE, SINUSOID_BLOCK, "kind = \"table\"\nfile = \"no-such-file.csv\"\n", "trajectory.file", Line("no-such-file.csv"), "cannot read"),
    case("table without file", ADAPTIVE, SINUSOID_BLOCK, "kind = \"table\"\n", "trajectory.file", Line("[trajectory]"), "missing: table needs a CSV file"),
    // --- [realtime] ---
    case("unknown clock", ADAPTIVE, "clock = \"timer\"", "clock = \"wall\"", "realtime.clock", Line("clock"), "unknown clock \"wall\""),
    case("FIFO priority out of range", ADAPTIVE, "clock = \"timer\"", "clock = \"timer\"\nfifo_priority = 100", "realtime.fifo_priority", Line("fifo_priority"), "1..=99"),
    // --- [conditions] (instance-independent validity) ---
    case("negative measurement noise", ADAPTIVE, "noise_q_std = 1e-4", "noise_q_std = -1e-4", "conditions.noise_q_std", Line("noise_q_std"), ">= 0"),
    case("negative seed", ADAPTIVE, "seed = 7", "seed = -7", "conditions.seed", Line("seed"), ">= 0"),
    case("parameter_change unknown parameter", ADAPTIVE, "theta = { m2 = 3.0 }", "theta = { m3 = 3.0 }", "conditions.parameter_change.theta.m3", Line("m3 = 3.0"), "unknown parameter; expected m1, m2"),
    case("parameter_change to a negative mass", ADAPTIVE, "theta = { m2 = 3.0 }", "theta = { m2 = -3.0 }", "conditions.parameter_change.theta", Line("m2 = -3.0"), "not positive definite"),
    case("parameter_change at negative time", ADAPTIVE, "at_s = 1.0", "at_s = -1.0", "conditions.parameter_change.at_s", Line("at_s"), ">= 0"),
    case("unknown disturbance kind", ADAPTIVE, "seed = 7", "seed = 7\ndisturbance = { kind = \"gust\" }", "conditions.disturbance.kind", Line("gust"), "unknown disturbance \"gust\""),
];

fn parse_case(text: &str) -> Result<scenario::Scenario, ConfigError> {
    // A path in a directory that exists, so a relative CSV is looked up next to it.
    parse(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed-case.toml"),
        text,
    )
}

/// 1-based line of the only line of `text` containing `marker`.
fn line_of(text: &str, marker: &str) -> Result<usize, String> {
    let hits: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(marker))
        .map(|(i, _)| i + 1)
        .collect();
    match hits[..] {
        [line] => Ok(line),
        _ => Err(format!(
            "marker {marker:?} is on lines {hits:?} of the edited text, not on exactly one"
        )),
    }
}

#[test]
fn bases_are_valid() {
    for base in [ADAPTIVE, PID] {
        parse_case(base).unwrap_or_else(|e| panic!("base scenario does not parse: {e}"));
    }
}

#[test]
fn malformed_scenarios_give_the_expected_error() {
    assert!(CASES.len() >= 25);
    let mut failures = Vec::new();
    for c in CASES {
        assert_eq!(
            c.base.matches(c.from).count(),
            1,
            "case {:?}: edit source {:?} must be unique",
            c.name,
            c.from
        );
        let text = c.base.replacen(c.from, c.to, 1);
        let e = match parse_case(&text) {
            Ok(_) => {
                failures.push(format!("{}: parsed, expected an error on {}", c.name, c.key));
                continue;
            }
            Err(e) => e,
        };
        let line = match c.at {
            At::Line(marker) => match line_of(&text, marker) {
                Ok(line) => line,
                Err(why) => {
                    failures.push(format!("{}: {why}", c.name));
                    continue;
                }
            },
        };
        let display = e.to_string();
        if std::env::var_os("MALFORMED_PRINT").is_some() {
            println!("{:<40} {display}", c.name);
        }
        let mut wrong = Vec::new();
        if e.key != c.key {
            wrong.push(format!("key {:?} != {:?}", e.key, c.key));
        }
        if e.line != line {
            wrong.push(format!("line {} != {}", e.line, line));
        }
        if !e.reason.contains(c.reason) {
            wrong.push(format!("reason lacks {:?}", c.reason));
        }
        if e.reason.trim().is_empty() {
            wrong.push("empty reason".into());
        }
        // file:line:col: key.path: reason, always.
        let prefix = format!("{}:{}:{}: {}: ", e.file.display(), e.line, e.column, c.key);
        if !display.starts_with(&prefix) || e.column == 0 || c.key.is_empty() {
            wrong.push(format!("Display does not start with {prefix:?}"));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{}: {}\n    error: {display}\n    {e:?}",
                c.name,
                wrong.join("; ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases wrong:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

// Gaps of the parser found by tests/fuzz.rs, kept as regressions: each is the input and the error
// it must give.

#[test]
fn theta_scale_overflow_is_rejected() {
    // On the Lewis arm the inf happens to be caught (as "not positive definite"); on the
    // experimental arm controller.theta = [inf, 9e307, 5e307, 2e307] is accepted.
    let base = include_str!("../../../config/experiments/source000_experimental/fig05_pd_no_load.toml");
    let text = base.replacen("theta_scale = 1.0", "theta_scale = 1.7976931348623157e308", 1);
    let e = parse_case(&text).expect_err("controller theta [inf, ...] must be rejected");
    assert_eq!(e.key, "controller.theta_scale", "{e}");
}

#[test]
fn link_length_overflow_is_rejected() {
    let text = ADAPTIVE.replace("a1 = 1.0", "a1 = 1e200");
    let e = parse_case(&text).expect_err("a1 = 1e200 gives an inertia matrix of inf");
    assert_eq!(e.key, "arm.a1", "{e}");
}

#[test]
fn status_rate_error_is_located() {
    let text = ADAPTIVE.replace("status_rate_hz = 50", "status_rate_hz = 5000");
    let e = parse_case(&text).unwrap_err();
    assert_eq!(e.line, line_of(&text, "status_rate_hz").unwrap(), "{e}");
}

#[test]
fn invalid_utf8_is_located_at_the_first_bad_byte() {
    let text = ADAPTIVE.replacen("malformed-scenario base", "caf\u{e9} base", 1);
    let mut bytes = text.into_bytes();
    // "café" with its é cut to a lone lead byte, then a stray continuation byte.
    let at = bytes.windows(2).position(|w| w == [0xc3, 0xa9]).unwrap();
    bytes[at + 1] = b'!';
    let path = std::env::temp_dir().join(format!("scenario-utf8-{}.toml", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let e = scenario::load(&path).unwrap_err();
    let _ = std::fs::remove_file(&path);
    // Line 2 (`description = "caf…`), column of the bad byte in characters.
    let col = "description = \"caf".chars().count() + 1;
    assert_eq!((e.line, e.column), (2, col), "{e}");
    assert_eq!(e.key, "description", "{e}");
    assert!(e.reason.contains("invalid UTF-8 (byte 0xc3)"), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}:2:{col}: description: ", path.display())),
        "{e}"
    );
}

#[test]
fn a_huge_key_or_value_is_not_echoed_in_full() {
    let huge = "k".repeat(1 << 20);
    for (from, to, key_start) in [
        ("duration_s = 2", format!("duration_s = 2\n{huge} = 1"), "run.kkk"),
        ("law = \"slotine_li\"", format!("law = \"{huge}\""), "controller.law"),
        (
            "m1 = 0.0, m2 = 0.0",
            format!("m1 = 0.0, {huge} = 0.0"),
            "controller.theta.kkk",
        ),
        ("name = \"base\"", format!("name = \"{huge}\""), "name"),
    ] {
        let e = parse_case(&ADAPTIVE.replacen(from, &to, 1)).unwrap_err();
        let shown = e.to_string();
        assert!(shown.len() < 1500, "{} bytes echoed for {key_start}", shown.len());
        assert!(
            e.key.starts_with(key_start) && e.line > 0,
            "{}",
            &shown[..200.min(shown.len())]
        );
        assert!(!shown.contains(&huge[..66]), "echoed beyond 65 characters: {shown}");
    }
}

#[test]
fn a_file_past_16_mib_is_refused_without_reading_it_all() {
    // Sparse files: no disk used. One byte past the cap is refused as too large; at the cap it
    // is read (and is not a scenario: NUL bytes).
    let dir = std::env::temp_dir().join(format!("scenario-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (at_cap, past_cap) = (dir.join("at-cap.toml"), dir.join("past-cap.toml"));
    for (p, len) in [
        (&at_cap, scenario::MAX_FILE_BYTES),
        (&past_cap, scenario::MAX_FILE_BYTES + 1),
    ] {
        std::fs::File::create(p).unwrap().set_len(len).unwrap();
    }
    let e = scenario::load(&past_cap).unwrap_err();
    assert_eq!(e.to_string(), format!("{}: larger than 16 MiB", past_cap.display()));
    let e = scenario::load(&at_cap).unwrap_err();
    assert!(!e.to_string().contains("larger than"), "{e}");
    assert!(e.line > 0, "read and parsed, so located: {e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_symlink_to_dev_zero_is_refused_at_the_cap() {
    // An endless file: read up to the cap and refused (without the cap the process grows until
    // memory runs out).
    let dir = std::env::temp_dir().join(format!("scenario-zero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("zero.toml");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let e = scenario::load(&link).unwrap_err();
    assert_eq!(e.to_string(), format!("{}: larger than 16 MiB", link.display()));
    std::fs::remove_dir_all(&dir).ok();
}

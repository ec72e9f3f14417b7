//! Scenario files: one TOML file describes a run (arm, true plant, controller, trajectory,
//! timing); the plant's part (arm, true plant, conditions, rate) may be a file of its own, a
//! [`PlantDescription`] that simulators and bridges read alone. Parsing rejects unknown keys and
//! bad values with file:line:column, the key and the reason, before any process starts. The
//! validated [`Scenario`] builds the core objects.

mod adaptive;
mod arm;
mod build;
mod error;
pub mod files;
pub mod inertia;
pub mod laws;
mod limits;
mod locate;
mod plant;
pub mod precondition;
mod raw;
mod read;
mod table;
mod task;
mod task_arm;
pub mod task_model;
pub use read::{read_capped, ReadError, MAX_FILE_BYTES};
pub use table::Row as TableRow;
pub use task::{TaskSpec, TaskSpecKind};

pub use arm::{ArmSpec, ParameterSet, UrdfSpec};
pub use error::ConfigError;
pub use plant::{load_plant, load_plant_given, load_plant_of_scenario, parse_plant, PlantDescription, PLANT_SUFFIX};
pub use task_model::{serial_task_model, TaskKind};

use arm_core::law::{LawId, OnSaturation};
use error::Source;
use raw::{Gain, ParamTable, RawScenario};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Largest magnitude of a model parameter (beyond it the dynamics overflow).
pub const MAX_PARAM: f64 = 1e9;
/// Longest link accepted, m.
pub const MAX_LENGTH_M: f64 = 1000.0;

/// Highest loop rate accepted (a 10 us period).
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// Longest watchdog time accepted, ms (a watchdog slower than this protects nothing).
pub const MAX_TIMEOUT_MS: f64 = 60_000.0;
/// Oldest state a command may answer, ms: the wire contract's bound (docs/WIRE.md), which
/// `armctl conformance` checks.
pub const MAX_COMMAND_AGE_MS: f64 = 1000.0;

#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    /// True parameters of the simulated arm.
    pub theta: Vec<f64>,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub substeps: u32,
    /// Symmetric torque limits, N m (infinite = none).
    pub torque_limit: Vec<f64>,
    /// No fresh command for this long -> the watchdog action.
    pub command_timeout_s: f64,
    pub watchdog: WatchdogAction,
    /// Per joint, for `WatchdogAction::Damping`.
    pub watchdog_damping: Vec<f64>,
    /// Commands answering a state older than this are rejected, s.
    pub max_command_age_s: f64,
}

/// What a plant does when commands stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchdogAction {
    Zero,
    HoldLast,
    Damping,
}

/// The controller's protections (all limits infinite by default, the watchdog on).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetySpec {
    pub stale_periods: u32,
    /// Per-joint damping of the safe action; `None` = zero torque.
    pub damping: Option<Vec<f64>>,
    /// The safe action adds the controller model's gravity torque g^(q) (`safe_action =
    /// "gravity_damping"`, the default for a URDF arm): a real arm under gravity is held, not
    /// let fall, while the law is off.
    pub gravity_compensation: bool,
    /// `None` = never resume.
    pub resume_after: Option<u32>,
    pub q_min: Vec<f64>,
    pub q_max: Vec<f64>,
    pub qd_max: Vec<f64>,
    pub tau_max: Vec<f64>,
    pub tau_rate_max: Vec<f64>,
    pub estimate_norm_max: f64,
    /// Lower bound of each adaptive estimate (physical consistency; empty = none).
    pub estimate_lower: Vec<f64>,
}

impl SafetySpec {
    /// The controller's guard on the adaptive estimates.
    pub fn estimate_guard(&self) -> arm_core::safety::EstimateGuard {
        arm_core::safety::EstimateGuard {
            norm_max: self.estimate_norm_max,
            lower: self.estimate_lower.clone(),
        }
    }
}

/// Sizes of the neural-network basis that are compiled in.
pub const NN_HIDDEN: [usize; 4] = [8, 16, 32, 64];

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SwitchingForm {
    /// psi_i = theta0_i - alpha_i sat(w_i / phi), w = Y^T s.
    Parameter,
    /// tau = Y theta0 - K_D s - K sat(s / phi).
    Joint,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    pub law: LawId,
    /// The controller's model parameters (fixed laws), nominal model (robust laws) or initial
    /// estimates theta^(0) (adaptive laws).
    pub theta: Vec<f64>,
    /// The numeric keys of the law (see `laws::keys`), defaults filled in.
    pub values: BTreeMap<&'static str, Vec<f64>>,
    /// Projection box for adaptive estimates: the given `bounds`, with lower bound 0 for every
    /// physically non-negative parameter not given (adaptive laws only).
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// What the adaptation does while the command is clipped (adaptive laws).
    pub on_saturation: OnSaturation,
    pub switching: SwitchingForm,
    pub fixed_inertia_q: Option<Vec<f64>>,
    pub hidden: usize,
    pub rbf_width: f64,
    pub seed: u64,
    /// Approximate IDC: the fixed M^ = 2/(M_max + M_min) I of source 003 eq. 14, not M^_x(x).
    pub fixed_task_inertia: bool,
    /// Cartesian impedance: add g^(q).
    pub impedance_gravity: bool,
}

impl ControllerSpec {
    /// A numeric key of this law, through its constant in [`laws`] (so a misspelt key does not
    /// compile). Its values are validated and defaulted by the parser.
    ///
    /// # Panics
    /// If the key is not in this law's registry entry: a builder reading a key its law does not
    /// declare is a bug (`every_law_reads_exactly_its_keys` catches it).
    pub fn get(&self, key: laws::Key) -> &[f64] {
        #[cfg(test)]
        laws::note_read(key.name);
        match self.values.get(key.name) {
            Some(v) => v.as_slice(),
            None => panic!(
                "law {} does not declare key {} in the registry",
                self.law.name(),
                key.name
            ),
        }
    }
    /// A scalar key (see [`Self::get`]).
    pub fn scalar(&self, key: laws::Key) -> f64 {
        self.get(key)[0]
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum TrajectorySpec {
    Hold {
        q: Vec<f64>,
    },
    Sinusoid {
        amplitude: Vec<f64>,
        omega: Vec<f64>,
        phase: Vec<f64>,
        offset: Vec<f64>,
    },
    SadeghHorowitz,
    RaisedCosine {
        amplitude: Vec<f64>,
        omega: Vec<f64>,
        offset: Vec<f64>,
    },
    SquareAccel {
        amplitude: Vec<f64>,
        period: Vec<f64>,
        offset: Vec<f64>,
    },
    MinimumJerk {
        from: Vec<f64>,
        to: Vec<f64>,
        start: f64,
        duration: f64,
    },
    /// Rows (t, q_d, q'_d, q''_d) read from `file`.
    Table {
        file: PathBuf,
        samples: Vec<TableRow>,
    },
    /// Task space: a minimum-jerk move along the segment from `from` (the task coordinates
    /// the arm starts at, when not given) to `to`.
    Line {
        from: Option<Vec<f64>>,
        to: Vec<f64>,
        start: f64,
        duration: f64,
    },
    /// Task space: a circle in two coordinates (`axes`), at angular rate `omega`.
    Circle {
        center: Vec<f64>,
        radius: f64,
        omega: f64,
        phase: f64,
        axes: (usize, usize),
        ramp: f64,
    },
    /// Task space: a rectangle with blended corners in two coordinates (`axes`).
    Rectangle {
        center: Vec<f64>,
        size: (f64, f64),
        blend: f64,
        speed: f64,
        axes: (usize, usize),
        ramp: f64,
    },
    /// First motion: hold the pose of the first valid state for `hold` s, then a minimum-jerk
    /// move to the named pose `to` over `duration` s (the controller takes the start).
    MoveTo {
        pose: String,
        to: Vec<f64>,
        hold: f64,
        duration: f64,
    },
}

pub const TRAJECTORY_KINDS: [&str; 8] = [
    "hold",
    "sinusoid",
    "raised_cosine",
    "square_accel",
    "minimum_jerk",
    "move_to",
    "table",
    "sadegh_horowitz",
];

/// Conditions the simulated plant is put under (all off by default, seeded).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConditionsSpec {
    pub seed: u64,
    pub noise_q_std: f64,
    pub noise_qd_std: f64,
    pub disturbance: Option<DisturbanceSpec>,
    /// (time s, new true theta)
    pub parameter_change: Option<(f64, Vec<f64>)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum DisturbanceSpec {
    Constant { torque: Vec<f64> },
    Sinusoid { amplitude: Vec<f64>, omega: f64 },
    Noise { std: Vec<f64> },
}

/// What sets the pace of the real-time loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The controller's own timer on absolute deadlines.
    Timer,
    /// The arrival of each new state (the robot's clock).
    Plant,
}

impl std::str::FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "timer" => Ok(Self::Timer),
            "plant" => Ok(Self::Plant),
            other => Err(format!("unknown clock {other:?}: expected timer or plant")),
        }
    }
}

impl ClockMode {
    pub fn name(self) -> &'static str {
        match self {
            ClockMode::Timer => "timer",
            ClockMode::Plant => "plant",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeSpec {
    pub fifo_priority: Option<u8>,
    pub cpu_affinity: Vec<usize>,
    pub lock_memory: bool,
    /// Controller tick phase after the plant's state stamp, s (timer clock).
    pub phase_after_state_s: f64,
    /// What paces the controller's real-time loop.
    pub clock: ClockMode,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub file: PathBuf,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub status_rate_hz: f64,
    pub arm: ArmSpec,
    pub plant: PlantSpec,
    pub controller: ControllerSpec,
    pub trajectory: TrajectorySpec,
    pub realtime: RealtimeSpec,
    pub conditions: ConditionsSpec,
    pub safety: SafetySpec,
    /// The plant description file `[plant] description` names, if the plant is not inline.
    pub plant_file: Option<PathBuf>,
    /// `[poses]`: named joint configurations, each within the arm's joint limits.
    pub poses: BTreeMap<String, Vec<f64>>,
    /// The task of a task-space law (`[task]`; `None` for a joint-space law).
    pub task: Option<TaskSpec>,
}

impl Scenario {
    pub fn dof(&self) -> usize {
        self.arm.dof()
    }
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
    /// Number of periods in the run (the last state published has seq == ticks).
    pub fn ticks(&self) -> u64 {
        (self.duration_s * self.rate_hz).round() as u64
    }

    /// The plant's part of this scenario, as a plant reads it (with the run's duration).
    pub fn plant_description(&self) -> PlantDescription {
        let file = self.plant_file.clone().unwrap_or_else(|| self.file.clone());
        PlantDescription {
            name: match &self.plant_file {
                Some(f) => default_name(f),
                None => self.name.clone(),
            },
            description: self.description.clone(),
            file,
            rate_hz: self.rate_hz,
            duration_s: Some(self.duration_s),
            arm: self.arm.clone(),
            plant: self.plant.clone(),
            conditions: self.conditions.clone(),
        }
    }
}

/// Read and validate a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
    let text = read_text(path, "scenario file")?;
    parse(path, &text)
}

/// The text of `path` (`what` names the kind of file in messages): at most `MAX_FILE_BYTES`, and
/// UTF-8. An error reading it has line 0; invalid UTF-8 is located at the first bad byte.
pub(crate) fn read_text(path: &Path, what: &str) -> Result<String, ConfigError> {
    let bytes = read::read_capped(path).map_err(|e| ConfigError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        key: String::new(),
        reason: match e {
            read::ReadError::Io(e) => format!("cannot read {what}: {e}"),
            too_large => too_large.to_string(),
        },
    })?;
    String::from_utf8(bytes).map_err(|e| {
        // Located at the first bad byte, under the key being written there.
        let bytes = e.as_bytes();
        let valid = e.utf8_error().valid_up_to();
        let good = std::str::from_utf8(&bytes[..valid]).unwrap_or_default();
        let src = Source {
            file: path,
            text: good,
            doc: None,
        };
        let key = locate::key_at_line(good, good.len());
        src.error(
            Some(good.len()..good.len()),
            &key,
            format!("invalid UTF-8 (byte 0x{:02x}): a {what} is UTF-8 text", bytes[valid]),
        )
    })
}

/// Validate scenario text; `path` is used for messages and the default name.
pub fn parse(path: &Path, text: &str) -> Result<Scenario, ConfigError> {
    document(path, text, looks_like_a_plant_description, |v, raw: RawScenario| {
        v.scenario(raw)
    })
}

/// A file with `[arm]` but neither `[controller]` nor `[trajectory]` is most likely a plant
/// description given where a scenario is expected: say so rather than "missing field".
fn looks_like_a_plant_description(v: &Validator) -> R<()> {
    let Some(doc) = v.src.doc else { return Ok(()) };
    let t = doc.get_ref();
    if t.get("arm").is_some() && t.get("controller").is_none() && t.get("trajectory").is_none() {
        let what = if files::is_plant_description(v.src.file) {
            "this file is a plant description".to_string()
        } else {
            format!("this file looks like a plant description (name it *{PLANT_SUFFIX})")
        };
        return v.err(
            None,
            "controller",
            format!(
                "missing: a scenario has [controller] and [trajectory]; {what}: a scenario names it with [plant] description = \"FILE\", and plant-sim-node reads it with --plant"
            ),
        );
    }
    Ok(())
}

/// Parse TOML `text` into the raw structure `T` and validate it: syntax errors are located from
/// the text, type errors of the deserializer by their span in the document; `check` sees the
/// document first (for rules about which tables may appear at all).
fn document<T: serde::de::DeserializeOwned, U>(
    path: &Path,
    text: &str,
    check: impl FnOnce(&Validator) -> R<()>,
    validate: impl FnOnce(&Validator, T) -> R<U>,
) -> R<U> {
    let doc = toml::de::DeTable::parse(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let src = Source {
            file: path,
            text,
            doc: None,
        };
        src.error(
            Some(span.clone()),
            &locate::key_at_line(text, span.start),
            e.message().trim(),
        )
    })?;
    let src = Source {
        file: path,
        text,
        doc: Some(&doc),
    };
    let v = Validator { src };
    check(&v)?;
    let raw: T = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let message = e.message().trim();
        let mut key = locate::key_at(&doc, &span);
        // A missing field is reported at its table: name the field in the path.
        if let Some(field) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
        {
            key = table_key(&doc, &span);
            key = if key.is_empty() {
                field.to_string()
            } else {
                format!("{key}.{field}")
            };
        }
        src.error(Some(span), &key, message)
    })?;
    validate(&v, raw)
}

/// The path of the table whose span is exactly `span` (a missing field is reported there), the
/// root if none is.
fn table_key(doc: &locate::Doc<'_>, span: &std::ops::Range<usize>) -> String {
    let key = locate::key_at(doc, span);
    if locate::span_of(doc, &key) == *span {
        key
    } else {
        String::new()
    }
}

/// Longest scenario name, in characters.
pub const NAME_MAX: usize = 64;

/// Why `name` cannot name a run directory, if it cannot: it must be a plain file name
/// (`[A-Za-z0-9_.-]`, at most `NAME_MAX` characters, not starting with '.'), so that
/// `out/<name>-<mode>` stays inside `out/`.
pub fn name_defect(name: &str) -> Option<String> {
    let rule = "a name is 1 to 64 of A-Z a-z 0-9 _ . - and does not start with '.'";
    if name.is_empty() || name.chars().count() > NAME_MAX {
        return Some(format!("{rule}; got {} characters", name.chars().count()));
    }
    if name.starts_with('.') {
        return Some(format!("{rule}; got {name:?}"));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-')))
    {
        return Some(format!("{rule}; got {name:?} (character {c:?})"));
    }
    None
}

/// The name of a scenario without `name`: the file's stem, made a valid name.
fn default_name(file: &Path) -> String {
    let stem = file
        .file_stem()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '_'
            }
        })
        .take(NAME_MAX)
        .collect();
    let clean = clean.trim_start_matches('.');
    if clean.is_empty() {
        "scenario".into()
    } else {
        clean.to_string()
    }
}

struct Validator<'a> {
    src: Source<'a>,
}

type R<T> = Result<T, ConfigError>;

impl Validator<'_> {
    fn err<T>(&self, span: Option<std::ops::Range<usize>>, key: &str, reason: impl Into<String>) -> R<T> {
        Err(self.src.error(span, key, reason))
    }

    fn at_most(&self, v: f64, max: f64, key: &str, given: &Option<Spanned<f64>>) -> R<f64> {
        if v > max {
            return self.err(
                given.as_ref().map(|g| g.span()),
                key,
                format!("{v} is above the supported {max}"),
            );
        }
        Ok(v)
    }

    fn positive(&self, v: Option<Spanned<f64>>, key: &str, default: f64) -> R<f64> {
        match v {
            None => Ok(default),
            Some(s) if s.get_ref().is_finite() && *s.get_ref() > 0.0 => Ok(*s.get_ref()),
            Some(s) => self.err(
                Some(s.span()),
                key,
                format!("must be a finite number > 0, got {}", s.get_ref()),
            ),
        }
    }

    /// A watchdog time given in ms, returned in s. It must span at least one period (a shorter one
    /// trips between every two commands) and at most `max_ms`.
    fn timeout_ms(&self, v: Option<Spanned<f64>>, key: &str, default: f64, rate_hz: f64, max_ms: f64) -> R<f64> {
        let ms = self.positive(v.clone(), key, default)?;
        let period_ms = 1e3 / rate_hz;
        if ms < period_ms || ms > max_ms {
            let span = v.map(|s| s.span());
            return self.err(
                span,
                key,
                format!("{ms} ms is outside [{period_ms} ms (one period at run.rate_hz), {max_ms} ms]"),
            );
        }
        Ok(ms / 1e3)
    }

    fn vector(&self, v: Option<Spanned<Vec<f64>>>, key: &str, n: usize, default: f64) -> R<Vec<f64>> {
        let Some(v) = v else {
            return Ok(vec![default; n]);
        };
        if v.get_ref().len() != n {
            return self.err(
                Some(v.span()),
                key,
                format!("needs {n} entries (one per joint), got {}", v.get_ref().len()),
            );
        }
        if let Some(bad) = v.get_ref().iter().find(|x| !x.is_finite()) {
            return self.err(Some(v.span()), key, format!("entries must be finite, got {bad}"));
        }
        Ok(v.into_inner())
    }

    /// A gain: scalar (same for all n axes) or n entries, each finite and > 0 (>= 0 if `allow_zero`).
    fn gain(&self, g: Spanned<Gain>, key: &str, n: usize, what: &str, allow_zero: bool) -> R<Vec<f64>> {
        let span = g.span();
        let v = match g.into_inner() {
            Gain::Scalar(x) => vec![x; n],
            Gain::PerAxis(v) if v.len() == n => v,
            Gain::PerAxis(v) => {
                return self.err(
                    Some(span),
                    key,
                    format!("needs 1 or {n} entries (one per {what}), got {}", v.len()),
                )
            }
        };
        if let Some(bad) = v
            .iter()
            .find(|x| !x.is_finite() || **x < 0.0 || (!allow_zero && **x == 0.0))
        {
            let bound = if allow_zero { ">= 0" } else { "> 0" };
            let why = if key.starts_with("controller.") && !allow_zero {
                " (the gain matrix must be positive definite)"
            } else {
                ""
            };
            return self.err(
                Some(span),
                key,
                format!("every entry must be finite and {bound}{why}, got {bad}"),
            );
        }
        Ok(v)
    }

    /// Offsets: one number for every axis, or one per axis, each finite (any sign).
    fn offsets(&self, g: Spanned<Gain>, key: &str, n: usize, what: &str) -> R<Vec<f64>> {
        let span = g.span();
        let v = match g.into_inner() {
            Gain::Scalar(x) => vec![x; n],
            Gain::PerAxis(v) if v.len() == n => v,
            Gain::PerAxis(v) => {
                return self.err(
                    Some(span),
                    key,
                    format!("needs 1 or {n} entries (one per {what}), got {}", v.len()),
                )
            }
        };
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return self.err(Some(span), key, format!("every entry must be finite, got {bad}"));
        }
        Ok(v)
    }

    fn theta(&self, t: ParamTable, key: &str, arm: &ArmSpec) -> R<Vec<f64>> {
        let names = arm.param_names();
        let span = t.span();
        let table = t.into_inner();
        for (k, v) in &table {
            if !names.contains(&k.as_str()) {
                return self.err(
                    Some(v.span()),
                    &format!("{key}.{k}"),
                    format!(
                        "unknown parameter for arm {}; expected {}",
                        arm.name(),
                        names.join(", ")
                    ),
                );
            }
            if !v.get_ref().is_finite() {
                return self.err(Some(v.span()), &format!("{key}.{k}"), "must be finite");
            }
        }
        if arm.partial_tables() {
            // A URDF or parallel arm has tens of parameters: a table changes some, the file
            // (the reference values) gives the rest.
            let reference = arm.reference_theta();
            return Ok(names
                .iter()
                .zip(reference)
                .map(|(n, r)| table.get(*n).map_or(r, |v| *v.get_ref()))
                .collect());
        }
        let missing: Vec<_> = names.iter().filter(|n| !table.contains_key(**n)).copied().collect();
        if !missing.is_empty() {
            return self.err(
                Some(span),
                key,
                format!("missing parameter(s) {} for arm {}", missing.join(", "), arm.name()),
            );
        }
        Ok(names.iter().map(|n| *table[*n].get_ref()).collect())
    }

    /// Physical parameters: the inertia matrix must be positive definite at every q.
    fn physical(&self, theta: &[f64], arm: &ArmSpec, key: &str, span: Option<std::ops::Range<usize>>) -> R<()> {
        if let Some(x) = theta.iter().find(|x| !x.is_finite() || x.abs() > MAX_PARAM) {
            return self.err(
                span,
                key,
                format!("parameters {theta:?}: {x} is not a finite value of at most {MAX_PARAM:e} in magnitude"),
            );
        }
        if let ArmSpec::Urdf(u) = arm {
            // Every body must be one: m > 0, I_c positive semi-definite (point masses and thin
            // rods allowed), and the triangle inequality unless the arm allows it.
            for (i, j) in u.arm.model.joints.iter().enumerate() {
                let pi: &[f64; rbd::BODY_PARAMS] = theta[rbd::BODY_PARAMS * i..rbd::BODY_PARAMS * (i + 1)]
                    .try_into()
                    .expect("ten per body");
                let defect = match rbd::check_body(pi) {
                    Err(rbd::Inconsistency::TriangleInequality { .. }) if u.allow_triangle_violation => None,
                    Err(d) => Some(d),
                    Ok(()) => None,
                };
                if let Some(d) = defect {
                    return self.err(span, key, format!("body {} (moved by {}): {d}", j.body_name, j.name));
                }
            }
        }
        if let Some(q) = arm::first_non_pd_configuration(arm, theta) {
            let shown = if theta.len() <= 8 {
                format!("parameters {theta:?}")
            } else {
                "these parameters".into()
            };
            return self.err(span, key, format!("{shown} give an inertia matrix that is not positive definite (at q = {q:?}); masses and inertias must be positive"));
        }
        if arm.partial_tables() {
            let names = arm.param_names();
            let nonneg = arm.nonnegative();
            let friction = names.iter().zip(theta).zip(nonneg);
            if let Some(((n, x), _)) = friction
                .filter(|((n, _), _)| n.ends_with(".fv") || n.ends_with(".fc"))
                .find(|((_, x), neg)| *neg && **x < 0.0)
            {
                return self.err(span, &format!("{key}.{n}"), format!("friction must be >= 0, got {x}"));
            }
        }
        if let ArmSpec::Link1 = arm {
            if theta[1] < 0.0 {
                return self.err(
                    span,
                    &format!("{key}.F"),
                    format!("viscous friction must be >= 0, got {}", theta[1]),
                );
            }
        }
        Ok(())
    }

    fn scenario(&self, raw: RawScenario) -> R<Scenario> {
        let name = self.name(raw.name)?;
        // The plant's part: inline, or the description file [plant] description names.
        let pd = self.scenario_plant(raw.run.rate_hz, raw.arm, raw.plant, raw.conditions)?;
        let plant_file = (pd.file.as_path() != self.src.file).then(|| pd.file.clone());
        let PlantDescription {
            rate_hz,
            arm,
            plant,
            conditions,
            ..
        } = pd;
        let duration_s = self.positive(raw.run.duration_s, "run.duration_s", 10.0)?;
        let status_span = raw.run.status_rate_hz.as_ref().map(|r| r.span());
        let status_rate_hz = self.positive(raw.run.status_rate_hz, "run.status_rate_hz", 50.0)?;
        if status_rate_hz > rate_hz {
            return self.err(
                status_span,
                "run.status_rate_hz",
                format!(
                    "{status_rate_hz} Hz exceeds run.rate_hz {rate_hz} Hz{}",
                    if plant_file.is_some() {
                        " (the plant description's)"
                    } else {
                        ""
                    }
                ),
            );
        }
        let n = arm.dof();

        // A task-space law's task (its coordinates size the law's gains and the trajectory).
        let task_law = LawId::from_name(raw.controller.law.get_ref()).is_some_and(|l| l.is_task_space());
        let task = match (task_law, raw.task) {
            (true, t) => Some(self.task(t, &arm)?),
            (false, Some(t)) => {
                return self.err(
                    Some(t.span()),
                    "task",
                    format!(
                        "is only read for a task-space law (law {} works in joint space)",
                        raw.controller.law.get_ref()
                    ),
                )
            }
            (false, None) => None,
        };
        let m = task.as_ref().map_or(0, |t| t.dim());
        // The controller's parameters: the arm's, or its base parameters ([arm] parameters).
        let carm = arm.controller_arm();
        let truth = arm.controller_theta(&plant.theta);
        let controller = self.controller(raw.controller, &carm, &truth, n, m, carm.param_names().len())?;
        let poses = self.poses(raw.poses, &arm)?;
        let realtime = self.realtime(raw.realtime)?;
        let norm_given = raw.safety.estimate_norm_max.is_some();
        // Arms under gravity whose model the controller knows: the safe state holds them up.
        let holds = matches!(arm, ArmSpec::Urdf(_) | ArmSpec::Parallel(_));
        let mut safety = self.safety(raw.safety, n, &arm.limits(), holds)?;
        adaptive::guard_defaults(&mut safety, norm_given, &carm, &controller, &plant.torque_limit);
        // After the safety limits: a move to a pose is checked against them.
        let trajectory = match &task {
            Some(task) => self.task_trajectory(raw.trajectory, task)?,
            None => self.trajectory(raw.trajectory, &arm, &poses, &safety)?,
        };
        let s = Scenario {
            name,
            description: raw.description.unwrap_or_default(),
            file: self.src.file.to_path_buf(),
            rate_hz,
            duration_s,
            status_rate_hz,
            arm,
            plant,
            controller,
            trajectory,
            realtime,
            conditions,
            safety,
            plant_file,
            poses,
            task,
        };
        self.within_limits(&s)?;
        let mut s = s;
        self.task_checks(&mut s)?;
        Ok(s)
    }

    fn arm(&self, a: raw::RawArm) -> R<ArmSpec> {
        let model = match (&a.model, &a.urdf) {
            (Some(m), Some(_)) => {
                return self.err(
                    Some(m.span()),
                    "arm.model",
                    "give either arm.model (a hand-written arm) or arm.urdf, not both",
                )
            }
            (None, Some(_)) => return self.urdf_arm(a),
            (None, None) => {
                return self.err(
                    None,
                    "arm.model",
                    format!(
                        "missing: give arm.model (one of {}) or arm.urdf (a URDF file)",
                        ArmSpec::NAMES.join(", ")
                    ),
                )
            }
            (Some(m), None) => m.clone(),
        };
        let name = model.get_ref().as_str();
        let parallel = matches!(name, "five_bar" | "rrr3");
        for (k, given) in [
            ("arm.joints", a.joints.as_ref().map(|v| v.span())),
            ("arm.locked", a.locked.as_ref().map(|v| v.span())),
            (
                "arm.friction",
                a.friction.as_ref().filter(|_| !parallel).map(|v| v.span()),
            ),
            (
                "arm.allow_triangle_violation",
                a.allow_triangle_violation.as_ref().map(|v| v.span()),
            ),
            ("arm.parameters", a.parameters.as_ref().map(|v| v.span())),
        ] {
            if let Some(span) = given {
                return self.err(Some(span), k, "is only read for a URDF arm (arm.urdf)");
            }
        }
        if parallel {
            for (k, v) in [("arm.a1", &a.a1), ("arm.a2", &a.a2)] {
                if let Some(v) = v {
                    return self.err(Some(v.span()), k, format!("is not a parameter of arm {name}"));
                }
            }
            return self.parallel_arm(&a, name);
        }
        for (k, given) in [
            ("arm.l1", a.l1.as_ref().map(|v| v.span())),
            ("arm.l2", a.l2.as_ref().map(|v| v.span())),
            ("arm.base", a.base.as_ref().map(|v| v.span())),
            ("arm.base_radius", a.base_radius.as_ref().map(|v| v.span())),
            ("arm.platform_radius", a.platform_radius.as_ref().map(|v| v.span())),
            ("arm.elbows", a.elbows.as_ref().map(|v| v.span())),
            ("arm.assembly", a.assembly.as_ref().map(|v| v.span())),
            ("arm.plane", a.plane.as_ref().map(|v| v.span())),
            ("arm.type1_threshold", a.type1_threshold.as_ref().map(|v| v.span())),
            ("arm.type2_threshold", a.type2_threshold.as_ref().map(|v| v.span())),
        ] {
            if let Some(span) = given {
                return self.err(Some(span), k, "is only read for a parallel arm (five_bar, rrr3)");
            }
        }
        let arm = match name {
            "link1" => ArmSpec::Link1,
            "slotine_li" => ArmSpec::SlotineLi,
            "experimental_2dof" => ArmSpec::Experimental2Dof,
            "lewis" => ArmSpec::Lewis {
                a1: self.at_most(
                    self.positive(a.a1.clone(), "arm.a1", 1.0)?,
                    MAX_LENGTH_M,
                    "arm.a1",
                    &a.a1,
                )?,
                a2: self.at_most(
                    self.positive(a.a2.clone(), "arm.a2", 1.0)?,
                    MAX_LENGTH_M,
                    "arm.a2",
                    &a.a2,
                )?,
                gravity: self.gravity(&a.gravity, 9.8)?,
            },
            other => {
                return self.err(
                    Some(model.span()),
                    "arm.model",
                    format!(
                        "unknown arm {other:?}; expected one of {}, or give arm.urdf (any serial arm from its URDF)",
                        ArmSpec::NAMES.join(", ")
                    ),
                )
            }
        };
        if !matches!(arm, ArmSpec::Lewis { .. }) {
            for (k, v) in [("arm.a1", &a.a1), ("arm.a2", &a.a2), ("arm.gravity", &a.gravity)] {
                if let Some(v) = v {
                    return self.err(Some(v.span()), k, format!("is not a parameter of arm {name}"));
                }
            }
        }
        Ok(arm)
    }

    fn gravity(&self, g: &Option<Spanned<f64>>, default: f64) -> R<f64> {
        match g {
            None => Ok(default),
            Some(g) if g.get_ref().is_finite() && (0.0..=1000.0).contains(g.get_ref()) => Ok(*g.get_ref()),
            Some(g) => self.err(
                Some(g.span()),
                "arm.gravity",
                format!("must be finite and in 0..=1000 m/s^2, got {}", g.get_ref()),
            ),
        }
    }

    /// `[arm] urdf = ...`: the file (relative to the scenario's directory), the chain, the locked
    /// joints, the friction columns and the parameters the controller uses (`parameters`). The
    /// URDF's own errors keep its file:line:col.
    fn urdf_arm(&self, a: raw::RawArm) -> R<ArmSpec> {
        let file = a.urdf.expect("urdf given");
        for (k, v) in [("arm.a1", &a.a1), ("arm.a2", &a.a2)] {
            if let Some(v) = v {
                return self.err(Some(v.span()), k, "is not a parameter of a URDF arm");
            }
        }
        let dir = self.src.file.parent().unwrap_or(Path::new("."));
        let path = dir.join(file.get_ref());
        let opts = urdf_model::LoadOptions {
            joints: a.joints.map(|j| j.into_inner()),
            locked: a
                .locked
                .map(|l| l.into_inner().into_iter().map(|(k, v)| (k, v.into_inner())).collect())
                .unwrap_or_default(),
            allow_triangle_violation: a.allow_triangle_violation.is_some_and(|b| *b.get_ref()),
        };
        let mut loaded = match urdf_model::load_arm(&path, &opts) {
            Ok(l) => l,
            Err(e) => return self.err(Some(file.span()), "arm.urdf", e.to_string()),
        };
        if let Some(g) = &a.gravity {
            loaded.model.gravity = nalgebra::Vector3::new(0.0, 0.0, -self.gravity(&Some(g.clone()), 9.81)?);
        }
        let has_coulomb = loaded.model.joints.iter().any(|j| j.coulomb > 0.0);
        let friction = match a.friction {
            None if has_coulomb => rbd::FrictionColumns::ViscousCoulomb,
            None => rbd::FrictionColumns::Viscous,
            Some(f) => match f.get_ref().as_str() {
                "none" => rbd::FrictionColumns::None,
                "viscous" => rbd::FrictionColumns::Viscous,
                "viscous_coulomb" => rbd::FrictionColumns::ViscousCoulomb,
                other => {
                    return self.err(
                        Some(f.span()),
                        "arm.friction",
                        format!("expected \"none\", \"viscous\" or \"viscous_coulomb\", got {other:?}"),
                    )
                }
            },
        };
        let parameters = match a.parameters {
            None => ParameterSet::Full,
            Some(p) => match p.get_ref().as_str() {
                "full" => ParameterSet::Full,
                // Gautier's QR on the regressor stacked at random states, once, here.
                "base" => ParameterSet::Base(std::sync::Arc::new(rbd::base_parameters(
                    &loaded.model,
                    friction,
                    rbd::BaseOptions::default(),
                ))),
                other => {
                    return self.err(
                        Some(p.span()),
                        "arm.parameters",
                        format!("expected \"full\" or \"base\", got {other:?}"),
                    )
                }
            },
        };
        Ok(ArmSpec::Urdf(Box::new(UrdfSpec {
            file: path,
            arm: loaded,
            friction,
            allow_triangle_violation: opts.allow_triangle_violation,
            parameters,
            theta_is_base: false,
        })))
    }

    fn controller(
        &self,
        mut c: raw::RawController,
        arm: &ArmSpec,
        truth: &[f64],
        n: usize,
        m: usize,
        np: usize,
    ) -> R<ControllerSpec> {
        let law_name = c.law.get_ref().as_str();
        let Some(law) = LawId::from_name(law_name) else {
            let names: Vec<_> = LawId::ALL.iter().map(|l| l.name()).collect();
            return self.err(
                Some(c.law.span()),
                "controller.law",
                format!("unknown law {law_name:?}; expected one of {}", names.join(", ")),
            );
        };
        let use_ = laws::model_use(law);
        let theta =
            match (c.theta.take(), c.theta_scale.take(), use_) {
                (Some(t), _, laws::ModelUse::None) => {
                    return self.err(
                        Some(t.span()),
                        "controller.theta",
                        format!("law {} uses no model", law.name()),
                    )
                }
                (_, Some(s), laws::ModelUse::None) => {
                    return self.err(
                        Some(s.span()),
                        "controller.theta_scale",
                        format!("law {} uses no model", law.name()),
                    )
                }
                (None, None, laws::ModelUse::None) => vec![0.0; np],
                (Some(_), Some(s), _) => {
                    return self.err(
                        Some(s.span()),
                        "controller.theta_scale",
                        "give either controller.theta or controller.theta_scale, not both",
                    )
                }
                (Some(t), None, _) => {
                    let sp = t.span();
                    let th = self.theta(t, "controller.theta", arm)?;
                    if use_ == laws::ModelUse::Physical {
                        self.physical(&th, arm, "controller.theta", Some(sp))?;
                    }
                    th
                }
                (None, Some(s), _) if s.get_ref().is_finite() => {
                    let th: Vec<f64> = truth.iter().map(|x| x * s.get_ref()).collect();
                    if let Some(x) = th.iter().find(|x| !x.is_finite()) {
                        return self.err(
                            Some(s.span()),
                            "controller.theta_scale",
                            format!("{} times the plant's parameters overflows to {x}", s.get_ref()),
                        );
                    }
                    if use_ == laws::ModelUse::Physical {
                        self.physical(&th, arm, "controller.theta_scale", Some(s.span()))?;
                    }
                    th
                }
                (None, Some(s), _) => {
                    return self.err(
                        Some(s.span()),
                        "controller.theta_scale",
                        format!("must be finite, got {}", s.get_ref()),
                    )
                }
                // The controller of a URDF arm knows the URDF (which may be wrong: the plant's
                // `[plant] theta` is the truth).
                (None, None, _) if arm.partial_tables() => arm.reference_theta(),
                (None, None, _) => return self.err(
                    None,
                    "controller.theta",
                    "missing: give the controller's model parameters / initial estimates (or controller.theta_scale)",
                ),
            };

        // Numeric keys: each law takes its own set; any other given key is an error.
        let (spec, takes_bounds) = laws::keys(law);
        let accepted: Vec<&str> = spec.iter().map(|k| k.name).collect();
        let mut values = BTreeMap::new();
        for (name, given) in c.numeric() {
            let key = format!("controller.{name}");
            match (spec.iter().find(|k| k.name == name), given) {
                (Some(k), Some(g)) => {
                    let len = match k.dim {
                        laws::Dim::Joint => n,
                        laws::Dim::Param => np,
                        laws::Dim::Scalar => 1,
                        laws::Dim::Task => m,
                    };
                    let what = match k.dim {
                        laws::Dim::Joint => "joint",
                        laws::Dim::Param => "parameter",
                        laws::Dim::Scalar => "value",
                        laws::Dim::Task => "task coordinate",
                    };
                    if k.dim == laws::Dim::Scalar {
                        if let Gain::PerAxis(_) = g.get_ref() {
                            return self.err(Some(g.span()), &key, "must be a single number");
                        }
                    }
                    let v = if k.sign == laws::Sign::Any {
                        self.offsets(g, &key, len, what)?
                    } else {
                        self.gain(g, &key, len, what, k.sign == laws::Sign::NonNegative)?
                    };
                    values.insert(k.name, v);
                }
                (Some(k), None) => match k.default {
                    Some(d) => {
                        let len = match k.dim {
                            laws::Dim::Joint => n,
                            laws::Dim::Param => np,
                            laws::Dim::Scalar => 1,
                            laws::Dim::Task => m,
                        };
                        values.insert(k.name, vec![d; len]);
                    }
                    None => {
                        return self.err(
                            None,
                            &key,
                            format!("missing: law {} needs {} ({})", law.name(), name, k.doc),
                        )
                    }
                },
                (None, Some(g)) => {
                    return self.err(
                        Some(g.span()),
                        &key,
                        format!("is not used by law {} (it takes {})", law.name(), accepted.join(", ")),
                    )
                }
                (None, None) => {}
            }
        }
        let names = arm.param_names();
        let given_bounds = c
            .bounds
            .as_ref()
            .map(|b| b.get_ref().keys().cloned().collect::<Vec<_>>());
        let bounds = match c.bounds.take() {
            None => None,
            Some(b) if !takes_bounds => {
                return self.err(
                    Some(b.span()),
                    "controller.bounds",
                    format!("law {} does not adapt parameters", law.name()),
                )
            }
            Some(b) => {
                let mut lo = vec![f64::NEG_INFINITY; np];
                let mut hi = vec![f64::INFINITY; np];
                for (k, v) in b.get_ref() {
                    let key = format!("controller.bounds.{k}");
                    let Some(i) = names.iter().position(|n| n == k) else {
                        return self.err(
                            Some(v.span()),
                            &key,
                            format!("unknown parameter; expected {}", names.join(", ")),
                        );
                    };
                    match v.get_ref().as_slice() {
                        [l, h] if !l.is_nan() && !h.is_nan() && l <= h => (lo[i], hi[i]) = (*l, *h),
                        other => {
                            return self.err(
                                Some(v.span()),
                                &key,
                                format!("must be [lower, upper] with lower <= upper, got {other:?}"),
                            )
                        }
                    }
                    if !(lo[i]..=hi[i]).contains(&theta[i]) {
                        return self.err(
                            Some(v.span()),
                            &key,
                            format!(
                                "the initial estimate {} = {} lies outside [{}, {}]",
                                k, theta[i], lo[i], hi[i]
                            ),
                        );
                    }
                }
                Some((lo, hi))
            }
        };
        let bounds = self.physical_bounds(law, arm, &theta, bounds, given_bounds.as_deref().unwrap_or(&[]))?;
        let on_saturation = self.on_saturation(law, c.saturation.take())?;
        let switching = match (c.switching.take(), law) {
            (None, LawId::SlidingMode) => {
                if values[laws::K_SWITCH.name].iter().any(|x| *x > 0.0) {
                    SwitchingForm::Joint
                } else {
                    SwitchingForm::Parameter
                }
            }
            (None, _) => SwitchingForm::Parameter,
            (Some(sw), LawId::SlidingMode) => match sw.get_ref().as_str() {
                "parameter" => SwitchingForm::Parameter,
                "joint" => SwitchingForm::Joint,
                other => {
                    return self.err(
                        Some(sw.span()),
                        "controller.switching",
                        format!("expected \"parameter\" or \"joint\", got {other:?}"),
                    )
                }
            },
            (Some(sw), _) => {
                return self.err(
                    Some(sw.span()),
                    "controller.switching",
                    format!("is not used by law {}", law.name()),
                )
            }
        };
        let fixed_inertia_q = match (c.fixed_inertia_q.take(), law) {
            (v, LawId::ComputedTorqueFixedInertia) => Some(self.vector(v, "controller.fixed_inertia_q", n, 0.0)?),
            (Some(v), _) => {
                return self.err(
                    Some(v.span()),
                    "controller.fixed_inertia_q",
                    format!("is not used by law {}", law.name()),
                )
            }
            (None, _) => None,
        };
        let approx = matches!(law, LawId::TaskApproxIdcRobust | LawId::TaskApproxIdcHinf);
        let fixed_task_inertia = match (c.inertia.take(), approx) {
            (None, _) => false,
            (Some(i), true) => match i.get_ref().as_str() {
                "full" => false,
                "fixed" => true,
                other => {
                    return self.err(
                        Some(i.span()),
                        "controller.inertia",
                        format!("expected \"full\" (M^_x(x)) or \"fixed\" (2/(M_max + M_min) I), got {other:?}"),
                    )
                }
            },
            (Some(i), false) => {
                return self.err(
                    Some(i.span()),
                    "controller.inertia",
                    format!("is not used by law {}", law.name()),
                )
            }
        };
        let impedance_gravity = match (c.gravity.take(), law) {
            (None, _) => true,
            (Some(g), LawId::CartesianImpedance) => *g.get_ref(),
            (Some(g), _) => {
                return self.err(
                    Some(g.span()),
                    "controller.gravity",
                    format!("is not used by law {}", law.name()),
                )
            }
        };
        let nn_only = [
            ("controller.hidden", c.hidden.as_ref().map(|h| h.span())),
            ("controller.rbf_width", c.rbf_width.as_ref().map(|h| h.span())),
            ("controller.seed", c.seed.as_ref().map(|h| h.span())),
        ];
        if law != LawId::NeuralNetwork {
            if let Some((k, Some(sp))) = nn_only.iter().find(|(_, sp)| sp.is_some()) {
                return self.err(Some(sp.clone()), k, format!("is not used by law {}", law.name()));
            }
        }
        let hidden = match c.hidden.take() {
            None => 32,
            Some(h) if NN_HIDDEN.contains(&(*h.get_ref() as usize)) && *h.get_ref() > 0 => *h.get_ref() as usize,
            Some(h) => {
                return self.err(
                    Some(h.span()),
                    "controller.hidden",
                    format!("must be one of {NN_HIDDEN:?}, got {}", h.get_ref()),
                )
            }
        };
        let rbf_width = self.positive(c.rbf_width.take(), "controller.rbf_width", 1.0)?;
        let seed = match c.seed.take() {
            None => 1,
            Some(v) if *v.get_ref() >= 0 => *v.get_ref() as u64,
            Some(v) => {
                return self.err(
                    Some(v.span()),
                    "controller.seed",
                    format!("must be >= 0, got {}", v.get_ref()),
                )
            }
        };
        let spec = ControllerSpec {
            law,
            theta,
            values,
            bounds,
            on_saturation,
            switching,
            fixed_inertia_q,
            hidden,
            rbf_width,
            seed,
            fixed_task_inertia,
            impedance_gravity,
        };
        self.law_consistency(&spec)?;
        Ok(spec)
    }

    /// Cross-key rules of the control theory, checked before anything runs.
    fn law_consistency(&self, c: &ControllerSpec) -> R<()> {
        match c.law {
            LawId::ComputedTorquePid => {
                let (kp, kd, ki) = (c.get(laws::KP), c.get(laws::KD), c.get(laws::KI));
                if let Some(j) = (0..kp.len()).find(|&j| ki[j] >= kp[j] * kd[j]) {
                    return self.err(
                        None,
                        "controller.ki",
                        format!(
                            "joint {}: K_i = {} must be < K_p K_d = {} for stability",
                            j + 1,
                            ki[j],
                            kp[j] * kd[j]
                        ),
                    );
                }
            }
            LawId::SlidingMode => {
                let need = match c.switching {
                    SwitchingForm::Parameter => laws::ALPHA,
                    SwitchingForm::Joint => laws::K_SWITCH,
                };
                let adaptive = c.get(laws::SWITCHING_GAMMA).iter().any(|g| *g > 0.0);
                if !adaptive && c.get(need).iter().all(|x| *x == 0.0) {
                    return self.err(
                        None,
                        &format!("controller.{}", need.name),
                        "missing: the switching gains are all zero (set them, or adapt them with switching_gamma)",
                    );
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn trajectory(
        &self,
        t: raw::RawTrajectory,
        arm: &ArmSpec,
        poses: &BTreeMap<String, Vec<f64>>,
        safety: &SafetySpec,
    ) -> R<TrajectorySpec> {
        let n = arm.dof();
        let kind_name = t.kind.get_ref().clone();
        let kind = kind_name.as_str();
        let allowed: &[&str] = match kind {
            "hold" => &["q"],
            "sinusoid" => &["amplitude", "omega_rad_s", "phase_rad", "offset"],
            "raised_cosine" => &["amplitude", "omega_rad_s", "offset"],
            "square_accel" => &["amplitude", "period_s", "offset"],
            "minimum_jerk" => &["q_from", "q_to", "start_s", "move_s"],
            "move_to" => &["pose", "hold_s", "move_s"],
            "table" => &["file"],
            "sadegh_horowitz" => &[],
            other => {
                return self.err(
                    Some(t.kind.span()),
                    "trajectory.kind",
                    format!(
                        "unknown trajectory {other:?}; expected one of {}",
                        TRAJECTORY_KINDS.join(", ")
                    ),
                )
            }
        };
        let span_of = |v: &Option<Spanned<Vec<f64>>>| v.as_ref().map(|v| v.span());
        let given = [
            ("q", span_of(&t.q)),
            ("amplitude", span_of(&t.amplitude)),
            ("omega_rad_s", span_of(&t.omega_rad_s)),
            ("phase_rad", span_of(&t.phase_rad)),
            ("offset", span_of(&t.offset)),
            ("period_s", span_of(&t.period_s)),
            ("q_from", span_of(&t.q_from)),
            ("q_to", span_of(&t.q_to)),
            ("start_s", t.start_s.as_ref().map(|v| v.span())),
            ("move_s", t.move_s.as_ref().map(|v| v.span())),
            ("pose", t.pose.as_ref().map(|v| v.span())),
            ("hold_s", t.hold_s.as_ref().map(|v| v.span())),
            ("file", t.file.as_ref().map(|v| v.span())),
        ];
        for (k, sp) in given {
            if let (false, Some(sp)) = (allowed.contains(&k), sp) {
                return self.err(
                    Some(sp),
                    &format!("trajectory.{k}"),
                    format!("is not used by trajectory kind {kind}"),
                );
            }
        }
        let required = |v: Option<Spanned<Vec<f64>>>, key: &str| -> R<Vec<f64>> {
            if v.is_none() {
                return self.err(None, key, format!("missing: trajectory kind {kind} needs it"));
            }
            self.vector(v, key, n, 0.0)
        };
        Ok(match kind {
            "hold" => TrajectorySpec::Hold {
                q: self.vector(t.q, "trajectory.q", n, 0.0)?,
            },
            "sinusoid" => TrajectorySpec::Sinusoid {
                amplitude: self.vector(t.amplitude, "trajectory.amplitude", n, 1.0)?,
                omega: self.vector(t.omega_rad_s, "trajectory.omega_rad_s", n, 1.0)?,
                phase: self.vector(t.phase_rad, "trajectory.phase_rad", n, 0.0)?,
                offset: self.vector(t.offset, "trajectory.offset", n, 0.0)?,
            },
            "raised_cosine" => TrajectorySpec::RaisedCosine {
                amplitude: required(t.amplitude, "trajectory.amplitude")?,
                omega: required(t.omega_rad_s, "trajectory.omega_rad_s")?,
                offset: self.vector(t.offset, "trajectory.offset", n, 0.0)?,
            },
            "square_accel" => {
                let sp = t.period_s.as_ref().map(|p| p.span());
                let period = required(t.period_s, "trajectory.period_s")?;
                if let Some(p) = period.iter().find(|p| **p <= 0.0) {
                    return self.err(sp, "trajectory.period_s", format!("periods must be > 0, got {p}"));
                }
                TrajectorySpec::SquareAccel {
                    amplitude: required(t.amplitude, "trajectory.amplitude")?,
                    period,
                    offset: self.vector(t.offset, "trajectory.offset", n, 0.0)?,
                }
            }
            "minimum_jerk" => TrajectorySpec::MinimumJerk {
                from: required(t.q_from, "trajectory.q_from")?,
                to: required(t.q_to, "trajectory.q_to")?,
                start: match t.start_s {
                    None => 0.0,
                    Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 0.0 => *v.get_ref(),
                    Some(v) => {
                        return self.err(
                            Some(v.span()),
                            "trajectory.start_s",
                            format!("must be >= 0, got {}", v.get_ref()),
                        )
                    }
                },
                duration: match t.move_s {
                    None => {
                        return self.err(
                            None,
                            "trajectory.move_s",
                            "missing: minimum_jerk needs the move duration",
                        )
                    }
                    Some(v) => self.positive(Some(v), "trajectory.move_s", 1.0)?,
                },
            },
            "move_to" => self.move_to(t, arm, poses, safety)?,
            "table" => {
                let Some(f) = t.file else {
                    return self.err(None, "trajectory.file", "missing: table needs a CSV file");
                };
                let path = self.src.file.parent().unwrap_or(Path::new(".")).join(f.get_ref());
                let samples =
                    table::read(&path, n).map_err(|e| self.src.error(Some(f.span()), "trajectory.file", e))?;
                TrajectorySpec::Table { file: path, samples }
            }
            _ => {
                if n != 2 {
                    return self.err(
                        Some(t.kind.span()),
                        "trajectory.kind",
                        format!("sadegh_horowitz is defined for 2 joints, the arm has {n}"),
                    );
                }
                TrajectorySpec::SadeghHorowitz
            }
        })
    }

    /// `[poses]`: one entry per joint, finite, within the joint limits the arm declares (a
    /// URDF's `<limit>`).
    fn poses(
        &self,
        p: Option<Spanned<BTreeMap<String, Spanned<Vec<f64>>>>>,
        arm: &ArmSpec,
    ) -> R<BTreeMap<String, Vec<f64>>> {
        let (n, limits, joints) = (arm.dof(), arm.limits(), arm.joint_names());
        let mut out = BTreeMap::new();
        for (name, v) in p.map(|p| p.into_inner()).unwrap_or_default() {
            let (key, span) = (format!("poses.{name}"), v.span());
            let q = self.vector(Some(v), &key, n, 0.0)?;
            if let Some(j) = (0..n).find(|&j| q[j] < limits[j].q_min || q[j] > limits[j].q_max) {
                return self.err(
                    Some(span),
                    &key,
                    format!(
                        "joint {} ({}): {} is outside the arm's joint limits [{}, {}]",
                        j + 1,
                        joints[j],
                        q[j],
                        limits[j].q_min,
                        limits[j].q_max
                    ),
                );
            }
            out.insert(name, q);
        }
        Ok(out)
    }

    /// `kind = "move_to"`: the named pose must lie within the controller's position limits
    /// (else the state at the target is rejected), and the move's peak speed, 15/8 |q_to - q_0| /
    /// move_s, within `safety.qd_max` for every start q_0 the controller accepts: the first
    /// valid state lies in `safety.q_min..q_max`, so |q_to - q_0| <= max(q_to - q_min, q_max - q_to).
    fn move_to(
        &self,
        t: raw::RawTrajectory,
        arm: &ArmSpec,
        poses: &BTreeMap<String, Vec<f64>>,
        safety: &SafetySpec,
    ) -> R<TrajectorySpec> {
        let joints = arm.joint_names();
        let Some(pose) = t.pose else {
            return self.err(
                None,
                "trajectory.pose",
                "missing: move_to needs the name of a pose in [poses]",
            );
        };
        let Some(to) = poses.get(pose.get_ref()) else {
            let known: Vec<&str> = poses.keys().map(|k| k.as_str()).collect();
            let have = if known.is_empty() {
                "no pose is defined in [poses]".to_string()
            } else {
                format!("[poses] has {}", known.join(", "))
            };
            return self.err(
                Some(pose.span()),
                "trajectory.pose",
                format!("unknown pose {:?}; {have}", pose.get_ref()),
            );
        };
        let (lo, hi) = (&safety.q_min, &safety.q_max);
        if let Some(j) = (0..to.len()).find(|&j| to[j] < lo[j] || to[j] > hi[j]) {
            return self.err(
                Some(pose.span()),
                "trajectory.pose",
                format!(
                    "pose {:?}: joint {} ({}): {} is outside safety.q_min..q_max [{}, {}] (the state at the target would be rejected)",
                    pose.get_ref(),
                    j + 1,
                    joints[j],
                    to[j],
                    lo[j],
                    hi[j]
                ),
            );
        }
        let hold = match t.hold_s {
            None => 2.0,
            Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 0.0 => *v.get_ref(),
            Some(v) => {
                return self.err(
                    Some(v.span()),
                    "trajectory.hold_s",
                    format!("must be finite and >= 0, got {}", v.get_ref()),
                )
            }
        };
        let Some(move_s) = t.move_s else {
            return self.err(None, "trajectory.move_s", "missing: move_to needs the move duration");
        };
        let span = move_s.span();
        let duration = self.positive(Some(move_s), "trajectory.move_s", 1.0)?;
        for (j, &q) in to.iter().enumerate() {
            let qd_max = safety.qd_max[j];
            if !qd_max.is_finite() {
                continue;
            }
            let far = (q - lo[j]).max(hi[j] - q);
            if !far.is_finite() {
                return self.err(
                    Some(span),
                    "trajectory.move_s",
                    format!(
                        "joint {} ({}): safety.qd_max = {qd_max} rad/s bounds the move's speed, but with no finite safety.q_min/q_max the distance from the measured start has no bound; set them",
                        j + 1,
                        joints[j]
                    ),
                );
            }
            let peak = arm_core::trajectory::minimum_jerk_peak_speed(far, duration);
            if peak > qd_max {
                return self.err(
                    Some(span),
                    "trajectory.move_s",
                    format!(
                        "joint {} ({}): the move's peak speed 15/8 x {far:.4} / {duration} s = {peak:.4} rad/s exceeds safety.qd_max = {qd_max} rad/s (a start anywhere in safety.q_min..q_max [{}, {}] is accepted); make move_s >= {:.2} s or narrow safety.q_min/q_max",
                        j + 1,
                        joints[j],
                        lo[j],
                        hi[j],
                        15.0 / 8.0 * far / qd_max
                    ),
                );
            }
        }
        Ok(TrajectorySpec::MoveTo {
            pose: pose.into_inner(),
            to: to.clone(),
            hold,
            duration,
        })
    }

    fn conditions(&self, c: raw::RawConditions, arm: &ArmSpec, truth: &[f64], n: usize) -> R<ConditionsSpec> {
        let non_neg = |v: Option<Spanned<f64>>, key: &str| -> R<f64> {
            match v {
                None => Ok(0.0),
                Some(x) if x.get_ref().is_finite() && *x.get_ref() >= 0.0 => Ok(*x.get_ref()),
                Some(x) => self.err(
                    Some(x.span()),
                    key,
                    format!("must be finite and >= 0, got {}", x.get_ref()),
                ),
            }
        };
        let seed = match c.seed {
            None => 1,
            Some(v) if *v.get_ref() >= 0 => *v.get_ref() as u64,
            Some(v) => {
                return self.err(
                    Some(v.span()),
                    "conditions.seed",
                    format!("must be >= 0, got {}", v.get_ref()),
                )
            }
        };
        let disturbance = match c.disturbance {
            None => None,
            Some(d) => {
                let kind = d.kind.get_ref().as_str();
                let unused = |k: &str, sp: Option<std::ops::Range<usize>>| -> R<()> {
                    match sp {
                        Some(sp) => self.err(
                            Some(sp),
                            &format!("conditions.disturbance.{k}"),
                            format!("is not used by kind {kind}"),
                        ),
                        None => Ok(()),
                    }
                };
                let need = |v: Option<Spanned<Vec<f64>>>, k: &str| -> R<Vec<f64>> {
                    if v.is_none() {
                        return self.err(
                            None,
                            &format!("conditions.disturbance.{k}"),
                            format!("missing: kind {kind} needs it"),
                        );
                    }
                    self.vector(v, &format!("conditions.disturbance.{k}"), n, 0.0)
                };
                Some(match kind {
                    "constant" => {
                        unused("amplitude", d.amplitude.as_ref().map(|v| v.span()))?;
                        unused("omega_rad_s", d.omega_rad_s.as_ref().map(|v| v.span()))?;
                        unused("std", d.std.as_ref().map(|v| v.span()))?;
                        DisturbanceSpec::Constant {
                            torque: need(d.torque, "torque")?,
                        }
                    }
                    "sinusoid" => {
                        unused("torque", d.torque.as_ref().map(|v| v.span()))?;
                        unused("std", d.std.as_ref().map(|v| v.span()))?;
                        let omega = match d.omega_rad_s {
                            None => {
                                return self.err(
                                    None,
                                    "conditions.disturbance.omega_rad_s",
                                    "missing: kind sinusoid needs it",
                                )
                            }
                            Some(w) if w.get_ref().is_finite() => *w.get_ref(),
                            Some(w) => {
                                return self.err(Some(w.span()), "conditions.disturbance.omega_rad_s", "must be finite")
                            }
                        };
                        DisturbanceSpec::Sinusoid {
                            amplitude: need(d.amplitude, "amplitude")?,
                            omega,
                        }
                    }
                    "noise" => {
                        unused("torque", d.torque.as_ref().map(|v| v.span()))?;
                        unused("amplitude", d.amplitude.as_ref().map(|v| v.span()))?;
                        unused("omega_rad_s", d.omega_rad_s.as_ref().map(|v| v.span()))?;
                        let sp = d.std.as_ref().map(|v| v.span());
                        let std = need(d.std, "std")?;
                        if let Some(b) = std.iter().find(|x| **x < 0.0) {
                            return self.err(sp, "conditions.disturbance.std", format!("must be >= 0, got {b}"));
                        }
                        DisturbanceSpec::Noise { std }
                    }
                    other => {
                        return self.err(
                            Some(d.kind.span()),
                            "conditions.disturbance.kind",
                            format!("unknown disturbance {other:?}; expected constant, sinusoid or noise"),
                        )
                    }
                })
            }
        };
        let change = match c.parameter_change {
            None => None,
            Some(ch) => {
                let at = match ch.at_s.get_ref() {
                    x if x.is_finite() && *x >= 0.0 => *x,
                    x => {
                        return self.err(
                            Some(ch.at_s.span()),
                            "conditions.parameter_change.at_s",
                            format!("must be >= 0, got {x}"),
                        )
                    }
                };
                let names = arm.param_names();
                let mut theta = truth.to_vec();
                let span = ch.theta.span();
                for (k, v) in ch.theta.get_ref() {
                    let key = format!("conditions.parameter_change.theta.{k}");
                    let Some(i) = names.iter().position(|n| n == k) else {
                        return self.err(
                            Some(v.span()),
                            &key,
                            format!("unknown parameter; expected {}", names.join(", ")),
                        );
                    };
                    theta[i] = *v.get_ref();
                }
                self.physical(&theta, arm, "conditions.parameter_change.theta", Some(span))?;
                Some((at, theta))
            }
        };
        let change = match (change, c.payload) {
            (change, None) => change,
            (Some(_), Some(p)) => {
                return self.err(
                    Some(p.span()),
                    "conditions.payload",
                    "give either conditions.parameter_change or conditions.payload, not both",
                )
            }
            (None, Some(p)) => Some(self.payload(p, arm, truth)?),
        };
        Ok(ConditionsSpec {
            seed,
            noise_q_std: non_neg(c.noise_q_std, "conditions.noise_q_std")?,
            noise_qd_std: non_neg(c.noise_qd_std, "conditions.noise_qd_std")?,
            disturbance,
            parameter_change: change,
        })
    }

    /// A point mass `mass_kg` at `com` in `link`'s frame, added at `at_s` to the body that link
    /// moves with: m to its mass, m c to its first moment, m (|c|^2 1 - c c^T) to its inertia
    /// about the body's origin (the parallel-axis theorem for a point).
    fn payload(&self, p: Spanned<raw::RawPayload>, arm: &ArmSpec, truth: &[f64]) -> R<(f64, Vec<f64>)> {
        let span = p.span();
        let p = p.into_inner();
        let ArmSpec::Urdf(u) = arm else {
            return self.err(
                Some(span),
                "conditions.payload",
                format!(
                    "needs a URDF arm (its links are named); for arm {} use conditions.parameter_change",
                    arm.name()
                ),
            );
        };
        let at = *p.at_s.get_ref();
        if !(at.is_finite() && at >= 0.0) {
            return self.err(
                Some(p.at_s.span()),
                "conditions.payload.at_s",
                format!("must be >= 0, got {at}"),
            );
        }
        let m = *p.mass_kg.get_ref();
        if !(m.is_finite() && m > 0.0 && m <= MAX_PARAM) {
            return self.err(
                Some(p.mass_kg.span()),
                "conditions.payload.mass_kg",
                format!("must be finite and > 0, got {m}"),
            );
        }
        let com = match p.com {
            None => nalgebra::Vector3::zeros(),
            Some(c) => match c.get_ref().as_slice() {
                [x, y, z] if [x, y, z].iter().all(|v| v.is_finite() && v.abs() <= MAX_LENGTH_M) => {
                    nalgebra::Vector3::new(*x, *y, *z)
                }
                other => {
                    return self.err(
                        Some(c.span()),
                        "conditions.payload.com",
                        format!("must be [x, y, z], finite, m, got {other:?}"),
                    )
                }
            },
        };
        let link = p.link.get_ref();
        let Some(frame) = u.arm.frame(link) else {
            let names: Vec<&str> = u.arm.frames.iter().map(|f| f.name.as_str()).collect();
            return self.err(
                Some(p.link.span()),
                "conditions.payload.link",
                format!("no link {link:?} in {}; links: {}", u.file.display(), names.join(", ")),
            );
        };
        let Some(body) = frame.body else {
            return self.err(
                Some(p.link.span()),
                "conditions.payload.link",
                format!("link {link:?} is fixed to the base: a payload there does not load the joints"),
            );
        };
        let c = (frame.placement * nalgebra::Point3::from(com)).coords;
        let point = rbd::Inertial::from_com(m, c, nalgebra::Matrix3::zeros());
        let mut theta = truth.to_vec();
        for (t, add) in theta[rbd::BODY_PARAMS * body..rbd::BODY_PARAMS * (body + 1)]
            .iter_mut()
            .zip(point.pi)
        {
            *t += add;
        }
        Ok((at, theta))
    }

    /// `urdf`: the arm is a URDF arm (a real arm: its safe action compensates gravity by default).
    fn safety(&self, r: raw::RawSafety, n: usize, limits: &[rbd::Limits], urdf: bool) -> R<SafetySpec> {
        let count = |v: Option<Spanned<i64>>, key: &str, default: u32| -> R<u32> {
            match v {
                None => Ok(default),
                Some(x) if (1..=1_000_000).contains(x.get_ref()) => Ok(*x.get_ref() as u32),
                Some(x) => self.err(
                    Some(x.span()),
                    key,
                    format!("must be an integer in 1..=1000000, got {}", x.get_ref()),
                ),
            }
        };
        let stale_periods = count(r.stale_periods, "safety.stale_periods", 5)?;
        let action = r.safe_action.as_ref().map(|a| (a.get_ref().as_str(), a.span()));
        let gravity_compensation = match action {
            None => urdf,
            Some((a, _)) => a == "gravity_damping",
        };
        let damping = match action {
            None | Some(("damping" | "gravity_damping", _)) => match r.damping {
                Some(g) => Some(self.gain(g, "safety.damping", n, "joint", false)?),
                None => Some(vec![2.0; n]),
            },
            Some(("zero", _)) => {
                if let Some(g) = r.damping {
                    return self.err(
                        Some(g.span()),
                        "safety.damping",
                        "is only used with safe_action = \"damping\" or \"gravity_damping\"",
                    );
                }
                None
            }
            Some((other, sp)) => {
                return self.err(
                    Some(sp),
                    "safety.safe_action",
                    format!("expected \"gravity_damping\", \"damping\" or \"zero\", got {other:?}"),
                )
            }
        };
        let resume_after = match r.resume.as_ref().map(|a| (a.get_ref().as_str(), a.span())) {
            None | Some(("auto", _)) => Some(count(r.resume_after, "safety.resume_after", 10)?),
            Some(("never", _)) => {
                if let Some(x) = r.resume_after {
                    return self.err(
                        Some(x.span()),
                        "safety.resume_after",
                        "is only used with resume = \"auto\"",
                    );
                }
                None
            }
            Some((other, sp)) => {
                return self.err(
                    Some(sp),
                    "safety.resume",
                    format!("expected \"auto\" or \"never\", got {other:?}"),
                )
            }
        };
        let (qmin_span, qmax_span) = (r.q_min.as_ref().map(|v| v.span()), r.q_max.as_ref().map(|v| v.span()));
        // Defaults: the arm's own limits (a URDF's <limit>), infinite where it declares none.
        let declared = |f: fn(&rbd::Limits) -> f64| -> Vec<f64> { limits.iter().map(f).collect() };
        let q_min = match r.q_min {
            None => declared(|l| l.q_min),
            v => self.vector(v, "safety.q_min", n, 0.0)?,
        };
        let q_max = match r.q_max {
            None => declared(|l| l.q_max),
            v => self.vector(v, "safety.q_max", n, 0.0)?,
        };
        if let Some(j) = (0..n).find(|&j| q_min[j] >= q_max[j]) {
            return self.err(
                qmin_span.or(qmax_span),
                "safety.q_min",
                format!(
                    "joint {}: q_min = {} must be below q_max = {}",
                    j + 1,
                    q_min[j],
                    q_max[j]
                ),
            );
        }
        let inf = |g: Option<Spanned<Gain>>, key: &str| -> R<Vec<f64>> {
            match g {
                None => Ok(vec![f64::INFINITY; n]),
                Some(g) => self.gain(g, key, n, "joint", false),
            }
        };
        Ok(SafetySpec {
            stale_periods,
            damping,
            gravity_compensation,
            resume_after,
            q_min,
            q_max,
            qd_max: match r.qd_max {
                None => declared(|l| l.qd_max),
                g => inf(g, "safety.qd_max")?,
            },
            tau_max: match r.tau_max {
                None => declared(|l| l.tau_max),
                g => inf(g, "safety.tau_max")?,
            },
            tau_rate_max: inf(r.tau_rate_max, "safety.tau_rate_max")?,
            estimate_norm_max: self.positive(r.estimate_norm_max, "safety.estimate_norm_max", f64::INFINITY)?,
            estimate_lower: Vec::new(),
        })
    }

    fn realtime(&self, r: raw::RawRealtime) -> R<RealtimeSpec> {
        let fifo_priority = match r.fifo_priority {
            None => None,
            Some(p) if (1..=99).contains(p.get_ref()) => Some(*p.get_ref() as u8),
            Some(p) => {
                return self.err(
                    Some(p.span()),
                    "realtime.fifo_priority",
                    format!("must be in 1..=99, got {}", p.get_ref()),
                )
            }
        };
        let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
        let cpu_affinity = match r.cpu_affinity {
            None => vec![],
            Some(c) => {
                if let Some(bad) = c.get_ref().iter().find(|x| **x < 0 || **x >= 1024) {
                    return self.err(
                        Some(c.span()),
                        "realtime.cpu_affinity",
                        format!("CPU index must be in 0..1024, got {bad} (this machine has {ncpu})"),
                    );
                }
                c.into_inner().into_iter().map(|x| x as usize).collect()
            }
        };
        let phase_after_state_s = match r.phase_after_state_us {
            None => msgs::DEFAULT_PHASE_AFTER_STATE_NS as f64 * 1e-9,
            Some(p) if p.get_ref().is_finite() && *p.get_ref() >= 0.0 => *p.get_ref() * 1e-6,
            Some(p) => {
                return self.err(
                    Some(p.span()),
                    "realtime.phase_after_state_us",
                    format!("must be finite and >= 0, got {}", p.get_ref()),
                )
            }
        };
        let clock = match r.clock {
            None => ClockMode::Timer,
            Some(c) => c
                .get_ref()
                .parse()
                .map_err(|e: String| self.src.error(Some(c.span()), "realtime.clock", e))?,
        };
        Ok(RealtimeSpec {
            fifo_priority,
            cpu_affinity,
            lock_memory: r.lock_memory.unwrap_or(false),
            phase_after_state_s,
            clock,
        })
    }
}

#[cfg(test)]
mod tests;

//! Scenario files: one TOML file describes a run (arm, true plant, controller, trajectory,
//! timing). Parsing rejects unknown keys and bad values with file:line:column, the key and the
//! reason, before any process starts. The validated [`Scenario`] builds the core objects.

mod build;
mod error;
mod raw;

pub use build::ModelVisitor;
pub use error::ConfigError;

use arm_core::law::LawId;
use error::Source;
use raw::{Gain, ParamTable, RawScenario};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Highest loop rate accepted (a 10 us period).
pub const MAX_RATE_HZ: f64 = 100_000.0;

/// Which arm, with its fixed geometry.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmSpec {
    /// 1-DOF link under gravity, theta = (I, F, mgd).
    Link1,
    /// Lewis 2-link point-mass arm, theta = (m1, m2).
    Lewis { a1: f64, a2: f64, gravity: f64 },
    /// Slotine-Li 2-link horizontal arm, theta = (a1, a2, a3, a4).
    SlotineLi,
}

impl ArmSpec {
    pub const NAMES: [&'static str; 3] = ["link1", "lewis", "slotine_li"];

    pub fn name(&self) -> &'static str {
        match self {
            ArmSpec::Link1 => "link1",
            ArmSpec::Lewis { .. } => "lewis",
            ArmSpec::SlotineLi => "slotine_li",
        }
    }
    pub fn dof(&self) -> usize {
        match self {
            ArmSpec::Link1 => 1,
            _ => 2,
        }
    }
    pub fn param_names(&self) -> &'static [&'static str] {
        match self {
            ArmSpec::Link1 => &["I", "F", "mgd"],
            ArmSpec::Lewis { .. } => &["m1", "m2"],
            ArmSpec::SlotineLi => &["a1", "a2", "a3", "a4"],
        }
    }
    /// The reference values of the design sources, used when the plant's theta is not given.
    pub fn reference_theta(&self) -> Vec<f64> {
        use arm_core::model::{ArmModel, LewisArm, Link1, SlotineLiArm};
        match self {
            ArmSpec::Link1 => Link1::course().theta().as_slice().to_vec(),
            ArmSpec::Lewis { .. } => LewisArm::lecture().theta().as_slice().to_vec(),
            ArmSpec::SlotineLi => SlotineLiArm::textbook().theta().as_slice().to_vec(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    /// True parameters of the simulated arm.
    pub theta: Vec<f64>,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub substeps: u32,
    /// Symmetric torque limits, N m (infinite = none).
    pub torque_limit: Vec<f64>,
    /// No fresh command for this long -> zero torque.
    pub command_timeout_s: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    pub law: LawId,
    /// The controller's model parameters (fixed laws) or initial estimates theta^(0) (adaptive).
    pub theta: Vec<f64>,
    pub kp: Option<Vec<f64>>,
    pub kd: Option<Vec<f64>>,
    pub lambda: Option<Vec<f64>>,
    /// Diagonal of the adaptation gain Gamma, one entry per parameter.
    pub gamma: Option<Vec<f64>>,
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
}

#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeSpec {
    pub fifo_priority: Option<u8>,
    pub cpu_affinity: Vec<usize>,
    pub lock_memory: bool,
    /// Controller tick phase after the plant's state stamp, s.
    pub phase_after_state_s: f64,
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
}

/// Read and validate a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        key: String::new(),
        reason: format!("cannot read scenario file: {e}"),
    })?;
    parse(path, &text)
}

/// Validate scenario text; `path` is used for messages and the default name.
pub fn parse(path: &Path, text: &str) -> Result<Scenario, ConfigError> {
    let src = Source { file: path, text };
    let raw: RawScenario = toml::from_str(text).map_err(|e| src.error(e.span(), "", e.message().trim().to_string()))?;
    Validator { src }.scenario(raw)
}

struct Validator<'a> {
    src: Source<'a>,
}

type R<T> = Result<T, ConfigError>;

impl Validator<'_> {
    fn err<T>(&self, span: Option<std::ops::Range<usize>>, key: &str, reason: impl Into<String>) -> R<T> {
        Err(self.src.error(span, key, reason))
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
            return self.err(
                Some(span),
                key,
                format!(
                    "every entry must be finite and {bound} (the gain matrix must be positive definite), got {bad}"
                ),
            );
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
        if let Some(q) = build::first_non_pd_configuration(arm, theta) {
            return self.err(span, key, format!("parameters {theta:?} give an inertia matrix that is not positive definite (at q = {q:?}); masses and inertias must be positive"));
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
        let name = match raw.name {
            Some(n) => n,
            None => self
                .src
                .file
                .file_stem()
                .map_or("scenario".into(), |s| s.to_string_lossy().into_owned()),
        };
        let rate_span = raw.run.rate_hz.as_ref().map(|r| r.span());
        let rate_hz = self.positive(raw.run.rate_hz, "run.rate_hz", 1000.0)?;
        if rate_hz > MAX_RATE_HZ {
            return self.err(
                rate_span,
                "run.rate_hz",
                format!("{rate_hz} Hz is above the supported {MAX_RATE_HZ} Hz"),
            );
        }
        let duration_s = self.positive(raw.run.duration_s, "run.duration_s", 10.0)?;
        let status_rate_hz = self.positive(raw.run.status_rate_hz, "run.status_rate_hz", 50.0)?;
        if status_rate_hz > rate_hz {
            return self.err(
                None,
                "run.status_rate_hz",
                format!("{status_rate_hz} Hz exceeds run.rate_hz {rate_hz} Hz"),
            );
        }

        let arm = self.arm(raw.arm)?;
        let n = arm.dof();
        let np = arm.param_names().len();

        let p = raw.plant;
        let (theta_span, plant_theta) = match p.theta {
            Some(t) => (Some(t.span()), self.theta(t, "plant.theta", &arm)?),
            None => (None, arm.reference_theta()),
        };
        self.physical(&plant_theta, &arm, "plant.theta", theta_span)?;
        let substeps = match p.substeps {
            None => 4,
            Some(s) if (1..=1000).contains(s.get_ref()) => *s.get_ref() as u32,
            Some(s) => {
                return self.err(
                    Some(s.span()),
                    "plant.substeps",
                    format!("must be an integer in 1..=1000, got {}", s.get_ref()),
                )
            }
        };
        let torque_limit = match p.torque_limit {
            None => vec![f64::INFINITY; n],
            Some(g) => self.gain(g, "plant.torque_limit", n, "joint", false)?,
        };
        let plant = PlantSpec {
            q0: self.vector(p.q0, "plant.q0", n, 0.0)?,
            qd0: self.vector(p.qd0, "plant.qd0", n, 0.0)?,
            theta: plant_theta,
            substeps,
            torque_limit,
            command_timeout_s: self.positive(p.command_timeout_ms, "plant.command_timeout_ms", 50.0)? / 1e3,
        };

        let controller = self.controller(raw.controller, &arm, &plant.theta, n, np)?;
        let trajectory = self.trajectory(raw.trajectory, n)?;
        let realtime = self.realtime(raw.realtime)?;
        Ok(Scenario {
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
        })
    }

    fn arm(&self, a: raw::RawArm) -> R<ArmSpec> {
        let model = a.model.get_ref().as_str();
        let arm = match model {
            "link1" => ArmSpec::Link1,
            "slotine_li" => ArmSpec::SlotineLi,
            "lewis" => ArmSpec::Lewis {
                a1: self.positive(a.a1.clone(), "arm.a1", 1.0)?,
                a2: self.positive(a.a2.clone(), "arm.a2", 1.0)?,
                gravity: match a.gravity.clone() {
                    None => 9.8,
                    Some(g) if g.get_ref().is_finite() && *g.get_ref() >= 0.0 => *g.get_ref(),
                    Some(g) => {
                        return self.err(
                            Some(g.span()),
                            "arm.gravity",
                            format!("must be finite and >= 0, got {}", g.get_ref()),
                        )
                    }
                },
            },
            other => {
                return self.err(
                    Some(a.model.span()),
                    "arm.model",
                    format!("unknown arm {other:?}; expected one of {}", ArmSpec::NAMES.join(", ")),
                )
            }
        };
        if !matches!(arm, ArmSpec::Lewis { .. }) {
            for (k, v) in [("arm.a1", &a.a1), ("arm.a2", &a.a2), ("arm.gravity", &a.gravity)] {
                if let Some(v) = v {
                    return self.err(Some(v.span()), k, format!("is not a parameter of arm {model}"));
                }
            }
        }
        Ok(arm)
    }

    fn controller(
        &self,
        c: raw::RawController,
        arm: &ArmSpec,
        truth: &[f64],
        n: usize,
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
        let (theta, theta_span) =
            match (c.theta, c.theta_scale) {
                (Some(_), Some(s)) => {
                    return self.err(
                        Some(s.span()),
                        "controller.theta_scale",
                        "give either controller.theta or controller.theta_scale, not both",
                    )
                }
                (Some(t), None) => {
                    let sp = t.span();
                    (self.theta(t, "controller.theta", arm)?, Some(sp))
                }
                (None, Some(s)) if s.get_ref().is_finite() => {
                    (truth.iter().map(|x| x * s.get_ref()).collect(), Some(s.span()))
                }
                (None, Some(s)) => {
                    return self.err(
                        Some(s.span()),
                        "controller.theta_scale",
                        format!("must be finite, got {}", s.get_ref()),
                    )
                }
                (None, None) => return self.err(
                    None,
                    "controller.theta",
                    "missing: give the controller's model parameters / initial estimates (or controller.theta_scale)",
                ),
            };
        // Which gains each law takes; any other given gain is an error, not silently ignored.
        let (needs, adaptive): (&[&str], bool) = match law {
            LawId::PdGravity | LawId::ComputedTorque => (&["kp", "kd"], false),
            LawId::SlotineLi => (&["kd", "lambda", "gamma"], true),
            other => {
                return self.err(
                    Some(c.law.span()),
                    "controller.law",
                    format!("law {} is not wired into scenario files yet", other.name()),
                )
            }
        };
        if !adaptive {
            // The model of a fixed law is used as is (M^ inverted implicitly by the plant): it
            // must be physical.
            self.physical(&theta, arm, "controller.theta", theta_span)?;
        }
        let take = |key: &str, g: Option<Spanned<Gain>>, len: usize, what: &str| -> R<Option<Vec<f64>>> {
            let full = format!("controller.{key}");
            match (needs.contains(&key), g) {
                (true, Some(g)) => self.gain(g, &full, len, what, false).map(Some),
                (true, None) => self.err(
                    None,
                    &full,
                    format!("missing: law {} needs {}", law.name(), needs.join(", ")),
                ),
                (false, Some(g)) => self.err(
                    Some(g.span()),
                    &full,
                    format!("is not used by law {} (it takes {})", law.name(), needs.join(", ")),
                ),
                (false, None) => Ok(None),
            }
        };
        Ok(ControllerSpec {
            law,
            kp: take("kp", c.kp, n, "joint")?,
            kd: take("kd", c.kd, n, "joint")?,
            lambda: take("lambda", c.lambda, n, "joint")?,
            gamma: take("gamma", c.gamma, np, "parameter")?,
            theta,
        })
    }

    fn trajectory(&self, t: raw::RawTrajectory, n: usize) -> R<TrajectorySpec> {
        let kind = t.kind.get_ref().as_str();
        let allowed: &[&str] = match kind {
            "hold" => &["q"],
            "sinusoid" => &["amplitude", "omega_rad_s", "phase_rad", "offset"],
            "sadegh_horowitz" => &[],
            other => {
                return self.err(
                    Some(t.kind.span()),
                    "trajectory.kind",
                    format!("unknown trajectory {other:?}; expected hold, sinusoid or sadegh_horowitz"),
                )
            }
        };
        let given = [
            ("q", &t.q),
            ("amplitude", &t.amplitude),
            ("omega_rad_s", &t.omega_rad_s),
            ("phase_rad", &t.phase_rad),
            ("offset", &t.offset),
        ];
        for (k, v) in given {
            if let (false, Some(v)) = (allowed.contains(&k), v) {
                return self.err(
                    Some(v.span()),
                    &format!("trajectory.{k}"),
                    format!("is not used by trajectory kind {kind}"),
                );
            }
        }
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
            None => 250e-6,
            Some(p) if p.get_ref().is_finite() && *p.get_ref() >= 0.0 => *p.get_ref() * 1e-6,
            Some(p) => {
                return self.err(
                    Some(p.span()),
                    "realtime.phase_after_state_us",
                    format!("must be finite and >= 0, got {}", p.get_ref()),
                )
            }
        };
        Ok(RealtimeSpec {
            fifo_priority,
            cpu_affinity,
            lock_memory: r.lock_memory.unwrap_or(false),
            phase_after_state_s,
        })
    }
}

#[cfg(test)]
mod tests;

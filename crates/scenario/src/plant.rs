//! The plant's description: the arm (`[arm]`), the true plant (`[plant]`), the conditions it
//! runs under (`[conditions]`) and its rate (`[run] rate_hz`), with nothing of the controller.
//! It is written either inline in a scenario or in a file of its own that a scenario names with
//! `[plant] description = "FILE"`; a simulator or a bridge reads only this part, so it never
//! parses (nor fails on) the controller's gains.

use crate::raw::{self, RawArm, RawConditions, RawPlant, RawPlantDescription, RawScenarioPlant};
use crate::{
    ArmSpec, ConditionsSpec, ConfigError, DisturbanceSpec, PlantSpec, Validator, WatchdogAction, MAX_COMMAND_AGE_MS,
    MAX_RATE_HZ, MAX_TIMEOUT_MS, R,
};
use arm_core::conditions::{Conditions, Disturbance, MeasurementNoise, ParameterChange};
use arm_core::model::dynamic::pad_with;
use arm_core::model::{pad, pad_params, Arm, ArmModel};
use arm_core::rng::SplitMix64;
use arm_core::sim::Plant;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// How a plant description file is named, so that a directory of scenarios can hold the
/// descriptions they point at (`files::expand` skips them).
pub const PLANT_SUFFIX: &str = ".plant.toml";

/// What a plant (simulator or bridge) needs to know: the arm, the truth, the conditions, the rate.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantDescription {
    pub name: String,
    pub description: String,
    /// The file it was read from (a plant description, or the scenario that holds it inline).
    pub file: PathBuf,
    pub rate_hz: f64,
    /// The run's length, when read from a scenario (a lockstep plant's last state is there); a
    /// plant description file has none (the controller's run ends it).
    pub duration_s: Option<f64>,
    pub arm: ArmSpec,
    pub plant: PlantSpec,
    pub conditions: ConditionsSpec,
}

impl PlantDescription {
    pub fn dof(&self) -> usize {
        self.arm.dof()
    }
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// The plant's true model: the arm at `[plant] theta`.
    pub fn plant_model(&self) -> Arm {
        self.arm.model(&self.plant.theta)
    }

    /// The simulated plant: `truth` from q0, q0' with the torque limits, RK4 substeps and
    /// conditions of `[plant]`/`[conditions]`.
    pub fn build_plant<const N: usize, const P: usize, M: ArmModel<N, P>>(&self, truth: M) -> Plant<N, P, M> {
        build_plant(&self.plant, &self.conditions, truth)
    }

    pub fn build_conditions<const N: usize, const P: usize>(&self) -> Conditions<N, P> {
        build_conditions(&self.conditions)
    }
}

/// The simulated plant of `[plant]` and `[conditions]` on the true model `truth`.
pub(crate) fn build_plant<const N: usize, const P: usize, M: ArmModel<N, P>>(
    p: &PlantSpec,
    c: &ConditionsSpec,
    truth: M,
) -> Plant<N, P, M> {
    let mut plant = Plant::new(
        truth,
        pad::<N>(&p.q0),
        pad::<N>(&p.qd0),
        pad_with::<N>(&p.torque_limit, f64::INFINITY),
        p.substeps,
    );
    plant.conditions = build_conditions::<N, P>(c);
    plant
}

/// The conditions of `[conditions]` for an N-DOF, P-parameter arm.
pub(crate) fn build_conditions<const N: usize, const P: usize>(c: &ConditionsSpec) -> Conditions<N, P> {
    let v = |x: &[f64]| pad::<N>(x);
    Conditions {
        noise: (c.noise_q_std > 0.0 || c.noise_qd_std > 0.0)
            .then(|| MeasurementNoise::new(c.noise_q_std, c.noise_qd_std, c.seed)),
        disturbance: c.disturbance.as_ref().map(|d| match d {
            DisturbanceSpec::Constant { torque } => Disturbance::Constant { torque: v(torque) },
            DisturbanceSpec::Sinusoid { amplitude, omega } => Disturbance::Sinusoid {
                amplitude: v(amplitude),
                omega: *omega,
            },
            // A stream of its own, so adding noise does not change the disturbance sequence.
            DisturbanceSpec::Noise { std } => Disturbance::Noise {
                std: v(std),
                rng: SplitMix64::new(c.seed ^ 0x5eed_d157),
            },
        }),
        change: c.parameter_change.as_ref().map(|(at, theta)| ParameterChange {
            at: *at,
            theta: pad_params::<P>(theta),
        }),
    }
}

/// Read and validate a plant description file.
pub fn load_plant(path: &Path) -> Result<PlantDescription, ConfigError> {
    let text = crate::read_text(path, "plant description")?;
    parse_plant(path, &text)
}

/// Validate plant description text; `path` is used for messages, the default name and the
/// files it names (a URDF is relative to it).
pub fn parse_plant(path: &Path, text: &str) -> Result<PlantDescription, ConfigError> {
    crate::document(path, text, refuse_scenario_keys, |v, raw: RawPlantDescription| {
        v.plant_description(raw)
    })
}

/// The plant of a process started with `--plant DESCRIPTION` or `--config SCENARIO` (exactly one
/// given; the argument parser enforces it): every plant-side executable reads its plant so.
pub fn load_plant_given(plant: Option<&Path>, scenario: Option<&Path>) -> Result<PlantDescription, ConfigError> {
    match (plant, scenario) {
        (Some(p), _) => load_plant(p),
        (None, Some(c)) => load_plant_of_scenario(c),
        (None, None) => Err(ConfigError {
            file: Default::default(),
            line: 0,
            column: 0,
            key: String::new(),
            reason: "give --plant DESCRIPTION or --config SCENARIO".into(),
        }),
    }
}

/// The plant's part of a scenario file, as a plant reads it: its `[arm]`, `[plant]`,
/// `[conditions]` and `[run]`, or the description file `[plant] description` names. The
/// controller's tables are skipped unparsed.
pub fn load_plant_of_scenario(path: &Path) -> Result<PlantDescription, ConfigError> {
    let text = crate::read_text(path, "scenario file")?;
    crate::document(
        path,
        &text,
        |_| Ok(()),
        |v, raw: RawScenarioPlant| {
            let name = v.name(raw.name)?;
            let mut p = v.scenario_plant(raw.run.rate_hz, raw.arm, raw.plant, raw.conditions)?;
            if p.file.as_path() == v.src.file {
                (p.name, p.description) = (name, raw.description.unwrap_or_default());
            }
            p.duration_s = Some(v.positive(raw.run.duration_s, "run.duration_s", 10.0)?);
            Ok(p)
        },
    )
}

/// Keys of a scenario that have no place in a plant description, and what they are.
const SCENARIO_ONLY: [(&str, &str); 7] = [
    ("controller", "the control law and its gains"),
    ("trajectory", "the desired motion"),
    ("poses", "the named poses of the desired motion"),
    ("safety", "the controller's protections"),
    ("realtime", "the controller's scheduling"),
    ("run.duration_s", "the run's length"),
    ("run.status_rate_hz", "the controller's status rate"),
];

/// A plant description holds the plant only: a table or key of the controller's scenario is
/// refused with where it belongs (checked before the file is deserialized, so the reason is
/// this rather than "unknown field").
fn refuse_scenario_keys(v: &Validator) -> R<()> {
    let Some(doc) = v.src.doc else { return Ok(()) };
    let has = |key: &str| {
        let mut table = doc.get_ref();
        let mut parts = key.split('.').peekable();
        while let Some(k) = parts.next() {
            match (table.get(k).map(|v| v.get_ref()), parts.peek()) {
                (None, _) => return false,
                (Some(_), None) => return true,
                (Some(toml::de::DeValue::Table(t)), Some(_)) => table = t,
                (Some(_), Some(_)) => return false,
            }
        }
        false
    };
    for (key, what) in SCENARIO_ONLY {
        if has(key) {
            return v.err(
                None,
                key,
                format!(
                    "belongs in the scenario ({what}), not in a plant description: a plant never reads the controller's settings"
                ),
            );
        }
    }
    if has("plant.description") {
        return v.err(
            None,
            "plant.description",
            "a plant description cannot name another one: this file is the plant's description",
        );
    }
    Ok(())
}

impl Validator<'_> {
    /// `name`: validated as a file name, else the file's stem.
    pub(crate) fn name(&self, n: Option<Spanned<String>>) -> R<String> {
        match n {
            Some(n) => match crate::name_defect(n.get_ref()) {
                None => Ok(n.into_inner()),
                Some(why) => self.err(Some(n.span()), "name", why),
            },
            None => Ok(crate::default_name(self.src.file)),
        }
    }

    /// `run.rate_hz`: > 0 and at most `MAX_RATE_HZ`, 1 kHz by default.
    pub(crate) fn rate(&self, r: Option<Spanned<f64>>) -> R<f64> {
        let span = r.as_ref().map(|r| r.span());
        let rate_hz = self.positive(r, "run.rate_hz", 1000.0)?;
        if rate_hz > MAX_RATE_HZ {
            return self.err(
                span,
                "run.rate_hz",
                format!("{rate_hz} Hz is above the supported {MAX_RATE_HZ} Hz"),
            );
        }
        Ok(rate_hz)
    }

    fn plant_description(&self, raw: RawPlantDescription) -> R<PlantDescription> {
        let name = self.name(raw.name)?;
        let rate_hz = self.rate(raw.run.rate_hz)?;
        let (arm, plant, conditions) = self.plant_part(rate_hz, raw.arm, raw.plant, raw.conditions)?;
        Ok(PlantDescription {
            name,
            description: raw.description.unwrap_or_default(),
            file: self.src.file.to_path_buf(),
            rate_hz,
            duration_s: None,
            arm,
            plant,
            conditions,
        })
    }

    /// A scenario's plant: its own `[arm]`, `[plant]`, `[conditions]` and `run.rate_hz`, or the
    /// description file `plant.description` names (relative to the scenario), which then holds
    /// all of them. Name and description are the scenario's for an inline plant (the caller's
    /// to fill in); `duration_s` is left to the caller.
    pub(crate) fn scenario_plant(
        &self,
        rate: Option<Spanned<f64>>,
        arm: Option<RawArm>,
        mut plant: RawPlant,
        conditions: Option<RawConditions>,
    ) -> R<PlantDescription> {
        let Some(file) = plant.description.take() else {
            let Some(arm) = arm else {
                return self.err(
                    None,
                    "arm",
                    "missing field `arm`: give [arm] (the arm the scenario runs), or name a plant description file with [plant] description = \"FILE\"",
                );
            };
            let rate_hz = self.rate(rate)?;
            let (arm, plant, conditions) = self.plant_part(rate_hz, arm, plant, conditions.unwrap_or_default())?;
            return Ok(PlantDescription {
                name: String::new(),
                description: String::new(),
                file: self.src.file.to_path_buf(),
                rate_hz,
                duration_s: None,
                arm,
                plant,
                conditions,
            });
        };
        let named = file.get_ref();
        let there = format!("the plant description {named:?} has it (plant.description names it)");
        if let Some(r) = rate {
            return self.err(Some(r.span()), "run.rate_hz", format!("the plant's rate: {there}"));
        }
        if arm.is_some() {
            return self.err(None, "arm", format!("the plant's arm: {there}"));
        }
        if conditions.is_some() {
            return self.err(None, "conditions", format!("the plant's conditions: {there}"));
        }
        if let Some((k, span)) = plant.given().into_iter().next() {
            return self.err(
                Some(span),
                &format!("plant.{k}"),
                format!("the plant's own key: {there}; with plant.description, [plant] has no other key"),
            );
        }
        let path = self.src.file.parent().unwrap_or(Path::new(".")).join(named);
        let text = crate::read_text(&path, "plant description").map_err(|e| {
            // Not read at all: said at the key that names it. A located error (invalid UTF-8)
            // is the description's own.
            if e.line == 0 {
                self.src.error(
                    Some(file.span()),
                    "plant.description",
                    format!("{}: {}", path.display(), e.reason),
                )
            } else {
                e
            }
        })?;
        parse_plant(&path, &text)
    }

    /// `[arm]`, `[plant]` and `[conditions]` at `rate_hz`.
    fn plant_part(
        &self,
        rate_hz: f64,
        arm: RawArm,
        plant: RawPlant,
        conditions: RawConditions,
    ) -> R<(ArmSpec, PlantSpec, ConditionsSpec)> {
        let arm = self.arm(arm)?;
        let plant = self.plant_spec(plant, &arm, rate_hz)?;
        let conditions = self.conditions(conditions, &arm, &plant.theta, arm.dof())?;
        Ok((arm, plant, conditions))
    }

    fn plant_spec(&self, p: raw::RawPlant, arm: &ArmSpec, rate_hz: f64) -> R<PlantSpec> {
        let n = arm.dof();
        let (theta_span, plant_theta) = match p.theta {
            Some(t) => (Some(t.span()), self.theta(t, "plant.theta", arm)?),
            None => (None, arm.reference_theta()),
        };
        self.physical(&plant_theta, arm, "plant.theta", theta_span)?;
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
            // The actuators' effort limits (a URDF's <limit effort>), else none.
            None => arm.limits().iter().map(|l| l.tau_max).collect(),
            Some(g) => self.gain(g, "plant.torque_limit", n, "joint", false)?,
        };
        let watchdog = match p.watchdog {
            None => WatchdogAction::Zero,
            Some(w) => match w.get_ref().as_str() {
                "zero" => WatchdogAction::Zero,
                "hold" => WatchdogAction::HoldLast,
                "damping" => WatchdogAction::Damping,
                other => {
                    return self.err(
                        Some(w.span()),
                        "plant.watchdog",
                        format!("expected \"zero\", \"hold\" or \"damping\", got {other:?}"),
                    )
                }
            },
        };
        let watchdog_damping = match (p.watchdog_damping, watchdog) {
            (Some(g), WatchdogAction::Damping) => self.gain(g, "plant.watchdog_damping", n, "joint", false)?,
            (Some(g), _) => {
                return self.err(
                    Some(g.span()),
                    "plant.watchdog_damping",
                    "is only used with watchdog = \"damping\"",
                )
            }
            (None, WatchdogAction::Damping) => vec![2.0; n],
            (None, _) => vec![0.0; n],
        };
        // A parallel arm starts at its central pose unless told, and only where it assembles.
        let q0_span = p.q0.as_ref().map(|v| v.span());
        let q0 = match (&p.q0, arm) {
            (None, ArmSpec::Parallel(s)) => s.home().1,
            _ => self.vector(p.q0, "plant.q0", n, 0.0)?,
        };
        self.parallel_q0(arm, &plant_theta, &q0, q0_span)?;
        Ok(PlantSpec {
            q0,
            qd0: self.vector(p.qd0, "plant.qd0", n, 0.0)?,
            theta: plant_theta,
            substeps,
            torque_limit,
            command_timeout_s: self.timeout_ms(
                p.command_timeout_ms,
                "plant.command_timeout_ms",
                5.0,
                rate_hz,
                MAX_TIMEOUT_MS,
            )?,
            watchdog,
            watchdog_damping,
            max_command_age_s: self.timeout_ms(
                p.max_command_age_ms,
                "plant.max_command_age_ms",
                100.0,
                rate_hz,
                MAX_COMMAND_AGE_MS,
            )?,
        })
    }
}

//! The scenario file as written: serde structures that reject unknown keys. Values that get
//! checked after parsing carry their span so errors can point at them.

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    /// Names the run directory (`out/<name>-<mode>`): validated as a file name.
    pub name: Option<Spanned<String>>,
    pub description: Option<String>,
    #[serde(default)]
    pub run: RawRun,
    /// Absent when `plant.description` names a plant description file (which has it).
    pub arm: Option<RawArm>,
    #[serde(default)]
    pub plant: RawPlant,
    pub controller: RawController,
    pub trajectory: RawTrajectory,
    #[serde(default)]
    pub realtime: RawRealtime,
    /// Absent when `plant.description` names a plant description file (which has them).
    pub conditions: Option<RawConditions>,
    #[serde(default)]
    pub safety: RawSafety,
    /// Named joint configurations (`ready = [...]`), one entry per joint, rad or m.
    pub poses: Option<Spanned<BTreeMap<String, Spanned<Vec<f64>>>>>,
    /// The task of a task-space law.
    pub task: Option<Spanned<RawTask>>,
}

/// A plant description file: the arm, the true plant and its conditions, and the rate, with
/// nothing of the controller's (the tables that belong in a scenario are refused before this is
/// read, with a reason that says so).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlantDescription {
    pub name: Option<Spanned<String>>,
    pub description: Option<String>,
    #[serde(default)]
    pub run: RawPlantRun,
    pub arm: RawArm,
    #[serde(default)]
    pub plant: RawPlant,
    #[serde(default)]
    pub conditions: RawConditions,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlantRun {
    pub rate_hz: Option<Spanned<f64>>,
}

/// A scenario as its plant reads it: the plant's tables (or `plant.description`) and the run's
/// rate and length; the controller's tables are skipped unparsed, so a plant never fails on (or
/// depends on) the controller's gains.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenarioPlant {
    pub name: Option<Spanned<String>>,
    pub description: Option<String>,
    #[serde(default)]
    pub run: RawRun,
    pub arm: Option<RawArm>,
    #[serde(default)]
    pub plant: RawPlant,
    pub conditions: Option<RawConditions>,
    // Accepted and skipped (never read), so that a scenario's own tables are not unknown keys.
    #[allow(dead_code)]
    pub controller: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    pub trajectory: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    pub realtime: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    pub safety: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    pub poses: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    pub task: Option<serde::de::IgnoredAny>,
}

/// The controller's protections.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    /// Periods without a fresh state before the safe state.
    pub stale_periods: Option<Spanned<i64>>,
    /// "gravity_damping" (tau = g^(q) - K q'; the default for a URDF arm), "damping"
    /// (tau = -K q'; the default for the hand-written arms) or "zero".
    pub safe_action: Option<Spanned<String>>,
    pub damping: Option<Spanned<Gain>>,
    /// "auto" (after `resume_after` good samples) or "never".
    pub resume: Option<Spanned<String>>,
    pub resume_after: Option<Spanned<i64>>,
    pub q_min: Option<Spanned<Vec<f64>>>,
    pub q_max: Option<Spanned<Vec<f64>>>,
    pub qd_max: Option<Spanned<Gain>>,
    /// Controller-side torque limit, N m.
    pub tau_max: Option<Spanned<Gain>>,
    /// Torque rate limit, N m/s.
    pub tau_rate_max: Option<Spanned<Gain>>,
    /// Adaptive laws: the estimates' Euclidean norm must stay below this.
    pub estimate_norm_max: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRun {
    pub rate_hz: Option<Spanned<f64>>,
    pub duration_s: Option<Spanned<f64>>,
    pub status_rate_hz: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawArm {
    /// A hand-written arm (`lewis`, ...); or `urdf`.
    pub model: Option<Spanned<String>>,
    /// Link lengths of the Lewis arm, m.
    pub a1: Option<Spanned<f64>>,
    pub a2: Option<Spanned<f64>>,
    /// Gravitational acceleration, m/s^2 (a URDF arm: along -z of its root link).
    pub gravity: Option<Spanned<f64>>,
    /// A URDF file, relative to the scenario's directory.
    pub urdf: Option<Spanned<String>>,
    /// The actuated chain (URDF joint names, base outwards); the other movable joints are locked.
    pub joints: Option<Spanned<Vec<String>>>,
    /// Positions of locked joints, rad or m (default: the joint it mimics, else 0).
    pub locked: Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
    /// Friction parameters of theta: "none", "viscous" or "viscous_coulomb".
    pub friction: Option<Spanned<String>>,
    /// Accept link inertias that break the triangle inequality (published sets such as the
    /// PUMA 560's do), each reported as a warning.
    pub allow_triangle_violation: Option<Spanned<bool>>,
    /// What the controller models and adapts: "full" (every parameter) or "base" (the
    /// identifiable combinations); the plant always simulates the full model.
    pub parameters: Option<Spanned<String>>,
    /// Parallel arms (five_bar, rrr3): link lengths, m.
    pub l1: Option<Spanned<f64>>,
    pub l2: Option<Spanned<f64>>,
    /// Five-bar: distance between the base joints, m.
    pub base: Option<Spanned<f64>>,
    /// 3-RRR: circumradii of the base and platform triangles, m.
    pub base_radius: Option<Spanned<f64>>,
    pub platform_radius: Option<Spanned<f64>>,
    /// Working mode per leg, e.g. "+++".
    pub elbows: Option<Spanned<String>>,
    /// Five-bar assembly mode: "up" or "down".
    pub assembly: Option<Spanned<String>>,
    /// "vertical" (gravity in the plane) or "horizontal".
    pub plane: Option<Spanned<String>>,
    /// Singularity thresholds of the dimensionless measures.
    pub type1_threshold: Option<Spanned<f64>>,
    pub type2_threshold: Option<Spanned<f64>>,
}

pub type ParamTable = Spanned<BTreeMap<String, Spanned<f64>>>;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    /// A plant description file (relative to the scenario) holding `[arm]`, `[plant]` and
    /// `[conditions]`; then no other `[plant]` key is given here.
    pub description: Option<Spanned<String>>,
    pub theta: Option<ParamTable>,
    pub q0: Option<Spanned<Vec<f64>>>,
    pub qd0: Option<Spanned<Vec<f64>>>,
    pub substeps: Option<Spanned<i64>>,
    pub torque_limit: Option<Spanned<Gain>>,
    pub command_timeout_ms: Option<Spanned<f64>>,
    /// What the plant does without fresh commands: "zero", "hold" (last torque) or "damping".
    pub watchdog: Option<Spanned<String>>,
    pub watchdog_damping: Option<Spanned<Gain>>,
    /// Commands answering a state older than this are rejected, ms.
    pub max_command_age_ms: Option<Spanned<f64>>,
}

impl RawPlant {
    /// The keys given other than `description`, with their spans.
    pub fn given(&self) -> Vec<(&'static str, std::ops::Range<usize>)> {
        let span = |s: Option<std::ops::Range<usize>>, k: &'static str| s.map(|s| (k, s));
        [
            span(self.theta.as_ref().map(|v| v.span()), "theta"),
            span(self.q0.as_ref().map(|v| v.span()), "q0"),
            span(self.qd0.as_ref().map(|v| v.span()), "qd0"),
            span(self.substeps.as_ref().map(|v| v.span()), "substeps"),
            span(self.torque_limit.as_ref().map(|v| v.span()), "torque_limit"),
            span(self.command_timeout_ms.as_ref().map(|v| v.span()), "command_timeout_ms"),
            span(self.watchdog.as_ref().map(|v| v.span()), "watchdog"),
            span(self.watchdog_damping.as_ref().map(|v| v.span()), "watchdog_damping"),
            span(self.max_command_age_ms.as_ref().map(|v| v.span()), "max_command_age_ms"),
        ]
        .into_iter()
        .flatten()
        .collect()
    }
}

/// A gain or limit: one number for every joint (or parameter), or one per joint.
#[derive(Debug, Clone)]
pub enum Gain {
    Scalar(f64),
    PerAxis(Vec<f64>),
}

const GAIN_EXPECTED: &str = "a number, or an array of numbers (one per joint or parameter)";

/// By hand rather than `untagged`, so that a wrong type is named ("invalid type: map, expected
/// a number, ...") like every other type error.
impl<'de> Deserialize<'de> for Gain {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Gain;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(GAIN_EXPECTED)
            }
            fn visit_f64<E>(self, v: f64) -> Result<Gain, E> {
                Ok(Gain::Scalar(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Gain, E> {
                Ok(Gain::Scalar(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Gain, E> {
                Ok(Gain::Scalar(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Gain, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Gain::PerAxis(v))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub law: Spanned<String>,
    /// The controller's model parameters / initial estimates theta^(0), by name.
    pub theta: Option<ParamTable>,
    /// Alternative to `theta`: the plant's true parameters times this factor.
    pub theta_scale: Option<Spanned<f64>>,
    /// Projection box of the adaptive estimates: name = [lower, upper].
    pub bounds: Option<Spanned<BTreeMap<String, Spanned<Vec<f64>>>>>,
    /// Adaptive laws: "freeze" (an update whose command was clipped is undone; the default) or
    /// "off" (adapt as if the full command had been applied).
    pub saturation: Option<Spanned<String>>,
    /// Sliding mode: "parameter" (per-parameter switching) or "joint" (K sat(s / phi)).
    pub switching: Option<Spanned<String>>,
    /// Fixed-inertia computed torque: the configuration M is evaluated at (default q0 = 0).
    pub fixed_inertia_q: Option<Spanned<Vec<f64>>>,
    /// Neural network: number of basis functions.
    pub hidden: Option<Spanned<i64>>,
    /// Neural network: width of the Gaussian basis functions.
    pub rbf_width: Option<Spanned<f64>>,
    /// Neural network: seed for the basis centres.
    pub seed: Option<Spanned<i64>>,
    pub kp: Option<Spanned<Gain>>,
    pub kd: Option<Spanned<Gain>>,
    pub kv: Option<Spanned<Gain>>,
    pub ki: Option<Spanned<Gain>>,
    pub integral_limit: Option<Spanned<Gain>>,
    pub lambda: Option<Spanned<Gain>>,
    pub gamma: Option<Spanned<Gain>>,
    pub kn: Option<Spanned<Gain>>,
    pub q_pos: Option<Spanned<Gain>>,
    pub q_vel: Option<Spanned<Gain>>,
    pub accel_cutoff_hz: Option<Spanned<Gain>>,
    pub min_inertia_eig: Option<Spanned<Gain>>,
    pub rho: Option<Spanned<Gain>>,
    pub eps: Option<Spanned<Gain>>,
    pub alpha: Option<Spanned<Gain>>,
    pub k_switch: Option<Spanned<Gain>>,
    pub phi: Option<Spanned<Gain>>,
    pub switching_gamma: Option<Spanned<Gain>>,
    pub sigma: Option<Spanned<Gain>>,
    pub e_mod: Option<Spanned<Gain>>,
    pub dead_zone: Option<Spanned<Gain>>,
    pub f_gain: Option<Spanned<Gain>>,
    pub kappa: Option<Spanned<Gain>>,
    pub kz: Option<Spanned<Gain>>,
    pub rbf_half_width: Option<Spanned<Gain>>,
    pub f0: Option<Spanned<Gain>>,
    pub mu2: Option<Spanned<Gain>>,
    pub v_b: Option<Spanned<Gain>>,
    pub f_b: Option<Spanned<Gain>>,
    pub h_c: Option<Spanned<Gain>>,
    pub r_u: Option<Spanned<Gain>>,
    pub hinf_gamma: Option<Spanned<Gain>>,
    pub stiffness_translational: Option<Spanned<Gain>>,
    pub stiffness_rotational: Option<Spanned<Gain>>,
    /// Approximate IDC: "full" (M^_x(x)) or "fixed" (M^ = 2/(M_max + M_min) I, source 003 eq. 14).
    pub inertia: Option<Spanned<String>>,
    /// Cartesian impedance: add g^(q) (the plant does not compensate gravity itself).
    pub gravity: Option<Spanned<bool>>,
}

impl RawController {
    /// The numeric keys, by name (taken out of the struct).
    pub fn numeric(&mut self) -> Vec<(&'static str, Option<Spanned<Gain>>)> {
        vec![
            ("kp", self.kp.take()),
            ("kd", self.kd.take()),
            ("kv", self.kv.take()),
            ("ki", self.ki.take()),
            ("integral_limit", self.integral_limit.take()),
            ("lambda", self.lambda.take()),
            ("gamma", self.gamma.take()),
            ("kn", self.kn.take()),
            ("q_pos", self.q_pos.take()),
            ("q_vel", self.q_vel.take()),
            ("accel_cutoff_hz", self.accel_cutoff_hz.take()),
            ("min_inertia_eig", self.min_inertia_eig.take()),
            ("rho", self.rho.take()),
            ("eps", self.eps.take()),
            ("alpha", self.alpha.take()),
            ("k_switch", self.k_switch.take()),
            ("phi", self.phi.take()),
            ("switching_gamma", self.switching_gamma.take()),
            ("sigma", self.sigma.take()),
            ("e_mod", self.e_mod.take()),
            ("dead_zone", self.dead_zone.take()),
            ("f_gain", self.f_gain.take()),
            ("kappa", self.kappa.take()),
            ("kz", self.kz.take()),
            ("rbf_half_width", self.rbf_half_width.take()),
            ("f0", self.f0.take()),
            ("mu2", self.mu2.take()),
            ("v_b", self.v_b.take()),
            ("f_b", self.f_b.take()),
            ("h_c", self.h_c.take()),
            ("r_u", self.r_u.take()),
            ("hinf_gamma", self.hinf_gamma.take()),
            ("stiffness_translational", self.stiffness_translational.take()),
            ("stiffness_rotational", self.stiffness_rotational.take()),
        ]
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrajectory {
    pub kind: Spanned<String>,
    pub q: Option<Spanned<Vec<f64>>>,
    pub amplitude: Option<Spanned<Vec<f64>>>,
    pub omega_rad_s: Option<Spanned<Vec<f64>>>,
    pub phase_rad: Option<Spanned<Vec<f64>>>,
    pub offset: Option<Spanned<Vec<f64>>>,
    pub period_s: Option<Spanned<Vec<f64>>>,
    pub q_from: Option<Spanned<Vec<f64>>>,
    pub q_to: Option<Spanned<Vec<f64>>>,
    pub start_s: Option<Spanned<f64>>,
    pub move_s: Option<Spanned<f64>>,
    /// move_to: the name of the target in `[poses]`.
    pub pose: Option<Spanned<String>>,
    /// move_to: how long the measured pose is held before the move, s.
    pub hold_s: Option<Spanned<f64>>,
    /// CSV of t, q_d (N), q'_d (N), q''_d (N); relative to the scenario file.
    pub file: Option<Spanned<String>>,
    /// Task space (a task-space law): the set point of `hold`.
    pub x: Option<Spanned<Vec<f64>>>,
    /// `line`: from (default: where the arm starts) and to, task coordinates.
    pub x_from: Option<Spanned<Vec<f64>>>,
    pub x_to: Option<Spanned<Vec<f64>>>,
    /// `circle` / `rectangle`: the centre, task coordinates.
    pub center: Option<Spanned<Vec<f64>>>,
    pub radius: Option<Spanned<f64>>,
    /// `rectangle`: its sides along the two coordinates of `plane`.
    pub size: Option<Spanned<Vec<f64>>>,
    /// `rectangle`: radius of the quarter circles blending its corners.
    pub blend: Option<Spanned<f64>>,
    /// `circle` / `rectangle`: speed along the path after the ramp, m/s (or coordinate units/s).
    pub speed: Option<Spanned<f64>>,
    /// `circle` / `rectangle`: the two task coordinates the path moves in (names).
    pub plane: Option<Spanned<Vec<String>>>,
    /// `circle` / `rectangle`: the speed ramps up from rest over this long, s.
    pub ramp_s: Option<Spanned<f64>>,
    /// `circle`: the angle of the start point on the circle, rad.
    pub start_angle_rad: Option<Spanned<f64>>,
}

/// `[task]`: the task a task-space law controls.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTask {
    /// Serial arms: the link whose frame is the task frame (a URDF link; the end point of a
    /// planar 2-link arm needs none).
    pub frame: Option<Spanned<String>>,
    /// A point fixed in that frame, m.
    pub point: Option<Spanned<Vec<f64>>>,
    /// "position" (3-D) or "pose" (position and orientation); planar arms: their own.
    pub kind: Option<Spanned<String>>,
    /// Redundant arms: the null-space posture q_n, tau_0 = -K_n (q - q_n) - D_n q'.
    pub posture: Option<Spanned<Vec<f64>>>,
    pub posture_kp: Option<Spanned<Gain>>,
    pub posture_kd: Option<Spanned<Gain>>,
    /// Override of the model's singularity threshold (its dimensionless measure).
    pub singularity_threshold: Option<Spanned<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConditions {
    pub seed: Option<Spanned<i64>>,
    /// Standard deviation of the measurement noise on q, rad.
    pub noise_q_std: Option<Spanned<f64>>,
    /// Standard deviation of the measurement noise on q', rad/s.
    pub noise_qd_std: Option<Spanned<f64>>,
    pub disturbance: Option<RawDisturbance>,
    pub parameter_change: Option<RawChange>,
    /// A payload picked up on a named link of a URDF arm.
    pub payload: Option<Spanned<RawPayload>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPayload {
    pub at_s: Spanned<f64>,
    /// The URDF link it is fixed to (a link merged into a body counts: e.g. the hand or flange).
    pub link: Spanned<String>,
    pub mass_kg: Spanned<f64>,
    /// Its centre of mass in the link's frame, m (default: the link's origin).
    pub com: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDisturbance {
    /// "constant", "sinusoid" or "noise".
    pub kind: Spanned<String>,
    pub torque: Option<Spanned<Vec<f64>>>,
    pub amplitude: Option<Spanned<Vec<f64>>>,
    pub omega_rad_s: Option<Spanned<f64>>,
    pub std: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawChange {
    pub at_s: Spanned<f64>,
    /// New values of some or all true parameters, by name.
    pub theta: ParamTable,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRealtime {
    /// SCHED_FIFO priority 1..=99 for the controller loop; absent = normal scheduling.
    pub fifo_priority: Option<Spanned<i64>>,
    /// CPUs the controller loop may run on; absent = any.
    pub cpu_affinity: Option<Spanned<Vec<i64>>>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) before the loop starts.
    pub lock_memory: Option<bool>,
    /// The controller ticks this long after the plant's state stamp (phase-locked to the
    /// plant), us.
    pub phase_after_state_us: Option<Spanned<f64>>,
    /// "timer" (own deadlines) or "plant" (wake on each new state).
    pub clock: Option<Spanned<String>>,
}

//! `[task]` and the task-space trajectories of a task-space law: which task coordinates it
//! controls (a serial arm's task frame and kind; a parallel manipulator's platform, its own),
//! the null-space posture of a redundant arm, and the paths in those coordinates.

use crate::raw::{self, Gain};
use crate::{ArmSpec, TrajectorySpec, Validator, R};
use toml::Spanned;

/// What a serial arm's task controls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskSpecKind {
    /// The task frame's origin (plus `point`): x in R^3 (a planar arm: R^2).
    Position,
    /// Position and orientation (x' = [p'; omega]).
    Pose,
    /// The arm's own task coordinates (a parallel manipulator's platform).
    Natural,
}

/// The task of a task-space law.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// The task frame: a URDF link (serial URDF arms; `None` for planar and parallel arms).
    pub frame: Option<String>,
    /// A point fixed in that frame, m.
    pub point: [f64; 3],
    pub kind: TaskSpecKind,
    /// Names of the task coordinates (m of them).
    pub coordinates: Vec<&'static str>,
    /// Redundant arms: (q_n, K_n, D_n) of the null-space posture torque.
    pub posture: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// Override of the model's singularity threshold.
    pub singularity_threshold: Option<f64>,
}

impl TaskSpec {
    pub fn dim(&self) -> usize {
        self.coordinates.len()
    }
}

/// The task coordinates of `arm` for a task of `kind`, or why it has none.
pub fn coordinates(arm: &ArmSpec, kind: TaskSpecKind) -> Result<Vec<&'static str>, String> {
    match (arm, kind) {
        (ArmSpec::Lewis { .. } | ArmSpec::SlotineLi, TaskSpecKind::Position | TaskSpecKind::Natural) => Ok(vec!["x", "y"]),
        (ArmSpec::Urdf(_), TaskSpecKind::Position) => Ok(vec!["x", "y", "z"]),
        (ArmSpec::Urdf(_), TaskSpecKind::Pose) => Ok(vec!["x", "y", "z", "rx", "ry", "rz"]),
        (ArmSpec::Urdf(_), TaskSpecKind::Natural) => Err("a URDF arm's task is \"position\" or \"pose\"".into()),
        (a, TaskSpecKind::Pose) => Err(format!("arm {} has no orientation task; use \"position\"", a.name())),
        (a, _) => a
            .natural_task_coordinates()
            .ok_or_else(|| format!("arm {} has no task-space model (task-space laws need a URDF arm, a planar 2-link arm or a parallel manipulator)", a.name())),
    }
}

impl Validator<'_> {
    /// `[task]` of a task-space law on `arm` (absent: the arm's natural task, if it has one).
    pub(crate) fn task(&self, t: Option<Spanned<raw::RawTask>>, arm: &ArmSpec) -> R<TaskSpec> {
        let span = t.as_ref().map(|t| t.span());
        let t = t.map(|t| t.into_inner()).unwrap_or_default();
        let kind = match &t.kind {
            None if matches!(arm, ArmSpec::Urdf(_)) => TaskSpecKind::Position,
            None => TaskSpecKind::Natural,
            Some(k) => match k.get_ref().as_str() {
                "position" => TaskSpecKind::Position,
                "pose" => TaskSpecKind::Pose,
                other => {
                    return self.err(
                        Some(k.span()),
                        "task.kind",
                        format!("expected \"position\" or \"pose\", got {other:?}"),
                    )
                }
            },
        };
        let coordinates = match coordinates(arm, kind) {
            Ok(c) => c,
            Err(why) => return self.err(t.kind.as_ref().map(|k| k.span()).or(span), "task", why),
        };
        let frame = match (t.frame, arm) {
            (Some(f), ArmSpec::Urdf(u)) => {
                if u.arm.frame(f.get_ref()).is_none_or(|fr| fr.body.is_none()) {
                    return self.err(
                        Some(f.span()),
                        "task.frame",
                        format!(
                            "{:?} is not a link moved by the chain; expected one of {}",
                            f.get_ref(),
                            moving_links(u)
                        ),
                    );
                }
                Some(f.into_inner())
            }
            (None, ArmSpec::Urdf(u)) => {
                return self.err(
                    span,
                    "task.frame",
                    format!("missing: a URDF arm's task frame, one of {}", moving_links(u)),
                )
            }
            (Some(f), a) => {
                return self.err(
                    Some(f.span()),
                    "task.frame",
                    format!("is only read for a URDF arm; arm {}'s task is its own", a.name()),
                )
            }
            (None, _) => None,
        };
        let point = match t.point {
            None => [0.0; 3],
            Some(p) if matches!(arm, ArmSpec::Urdf(_)) => {
                let v = self.vector(Some(p), "task.point", 3, 0.0)?;
                [v[0], v[1], v[2]]
            }
            Some(p) => return self.err(Some(p.span()), "task.point", "is only read for a URDF arm"),
        };
        let n = arm.dof();
        let m = coordinates.len();
        if let (false, Some(g)) = (n > m, t.posture_kp.as_ref().or(t.posture_kd.as_ref())) {
            return self.err(
                Some(g.span()),
                "task.posture_kp",
                "only a redundant task has a null-space posture",
            );
        }
        let posture = match (t.posture, n > m) {
            (Some(p), false) => {
                return self.err(
                    Some(p.span()),
                    "task.posture",
                    format!("the task has {m} coordinates for {n} joints: no null space to hold a posture in"),
                )
            }
            (p, true) => {
                let q = match p {
                    Some(p) => self.vector(Some(p), "task.posture", n, 0.0)?,
                    None => Vec::new(), // the start pose (filled by the builder)
                };
                let gain = |g: Option<Spanned<Gain>>, key: &str, default: f64| match g {
                    None => Ok(vec![default; n]),
                    Some(g) => self.gain(g, key, n, "joint", true),
                };
                let kp = gain(t.posture_kp, "task.posture_kp", 10.0)?;
                let kd = match t.posture_kd {
                    None => kp.iter().map(|k| 2.0 * k.sqrt()).collect(),
                    Some(g) => self.gain(g, "task.posture_kd", n, "joint", true)?,
                };
                Some((q, kp, kd))
            }
            (None, false) => None,
        };
        let singularity_threshold = match t.singularity_threshold {
            Some(s) if matches!(arm, ArmSpec::Parallel(_)) => {
                return self.err(
                    Some(s.span()),
                    "task.singularity_threshold",
                    "a parallel manipulator's thresholds are arm.type1_threshold and arm.type2_threshold",
                )
            }
            None => None,
            Some(s) if s.get_ref().is_finite() && *s.get_ref() > 0.0 && *s.get_ref() < 1.0 => Some(*s.get_ref()),
            Some(s) => {
                return self.err(
                    Some(s.span()),
                    "task.singularity_threshold",
                    format!("must be in (0, 1) (a dimensionless measure), got {}", s.get_ref()),
                )
            }
        };
        Ok(TaskSpec {
            frame,
            point,
            kind,
            coordinates,
            posture,
            singularity_threshold,
        })
    }

    /// A trajectory in task coordinates: `hold` (x), `line` (x_from, x_to, start_s, move_s: a
    /// minimum-jerk move along the segment), `circle` and `rectangle` (a path in two of the
    /// coordinates at `speed`, from rest over `ramp_s`), `sinusoid` (per coordinate).
    pub(crate) fn task_trajectory(&self, t: raw::RawTrajectory, task: &TaskSpec) -> R<TrajectorySpec> {
        let m = task.dim();
        let kind_name = t.kind.get_ref().clone();
        let kind = kind_name.as_str();
        let allowed: &[&str] = match kind {
            "hold" => &["x"],
            "line" => &["x_from", "x_to", "start_s", "move_s"],
            "circle" => &["center", "radius", "speed", "plane", "ramp_s", "start_angle_rad"],
            "rectangle" => &["center", "size", "blend", "speed", "plane", "ramp_s"],
            "sinusoid" => &["amplitude", "omega_rad_s", "phase_rad", "offset"],
            other => {
                return self.err(
                    Some(t.kind.span()),
                    "trajectory.kind",
                    format!(
                        "unknown task-space trajectory {other:?}; a task-space law takes one of hold, line, circle, rectangle, sinusoid (in task coordinates {})",
                        task.coordinates.join(", ")
                    ),
                )
            }
        };
        let sv = |v: &Option<Spanned<Vec<f64>>>| v.as_ref().map(|v| v.span());
        let sf = |v: &Option<Spanned<f64>>| v.as_ref().map(|v| v.span());
        let given = [
            ("q", sv(&t.q)),
            ("q_from", sv(&t.q_from)),
            ("q_to", sv(&t.q_to)),
            ("pose", t.pose.as_ref().map(|v| v.span())),
            ("hold_s", sf(&t.hold_s)),
            ("file", t.file.as_ref().map(|v| v.span())),
            ("period_s", sv(&t.period_s)),
            ("x", sv(&t.x)),
            ("x_from", sv(&t.x_from)),
            ("x_to", sv(&t.x_to)),
            ("center", sv(&t.center)),
            ("radius", sf(&t.radius)),
            ("size", sv(&t.size)),
            ("blend", sf(&t.blend)),
            ("speed", sf(&t.speed)),
            ("plane", t.plane.as_ref().map(|v| v.span())),
            ("ramp_s", sf(&t.ramp_s)),
            ("start_angle_rad", sf(&t.start_angle_rad)),
            ("amplitude", sv(&t.amplitude)),
            ("omega_rad_s", sv(&t.omega_rad_s)),
            ("phase_rad", sv(&t.phase_rad)),
            ("offset", sv(&t.offset)),
            ("start_s", sf(&t.start_s)),
            ("move_s", sf(&t.move_s)),
        ];
        for (k, sp) in given {
            if let (false, Some(sp)) = (allowed.contains(&k), sp) {
                let why = if k.starts_with('q') || k == "pose" || k == "hold_s" || k == "file" {
                    format!(
                        "is a joint-space key; a task-space law's trajectory is in task coordinates ({})",
                        task.coordinates.join(", ")
                    )
                } else {
                    format!("is not used by trajectory kind {kind}")
                };
                return self.err(Some(sp), &format!("trajectory.{k}"), why);
            }
        }
        let required = |v: Option<Spanned<Vec<f64>>>, key: &str| -> R<Vec<f64>> {
            if v.is_none() {
                return self.err(None, key, format!("missing: trajectory kind {kind} needs it"));
            }
            self.task_vector(v, key, task)
        };
        let positive = |v: Option<Spanned<f64>>, key: &str, default: Option<f64>| -> R<f64> {
            match (v, default) {
                (None, Some(d)) => Ok(d),
                (None, None) => self.err(None, key, format!("missing: trajectory kind {kind} needs it")),
                (Some(v), _) if v.get_ref().is_finite() && *v.get_ref() > 0.0 => Ok(*v.get_ref()),
                (Some(v), _) => self.err(
                    Some(v.span()),
                    key,
                    format!("must be a finite number > 0, got {}", v.get_ref()),
                ),
            }
        };
        let nonneg = |v: Option<Spanned<f64>>, key: &str, default: f64| -> R<f64> {
            match v {
                None => Ok(default),
                Some(v) if v.get_ref().is_finite() && *v.get_ref() >= 0.0 => Ok(*v.get_ref()),
                Some(v) => self.err(
                    Some(v.span()),
                    key,
                    format!("must be a finite number >= 0, got {}", v.get_ref()),
                ),
            }
        };
        let plane = |p: Option<Spanned<Vec<String>>>| -> R<(usize, usize)> {
            let Some(p) = p else {
                return Ok((0, 1));
            };
            let idx: Vec<Option<usize>> = p
                .get_ref()
                .iter()
                .map(|n| task.coordinates.iter().position(|c| c == n))
                .collect();
            match idx.as_slice() {
                [Some(a), Some(b)] if a != b && (task.kind != TaskSpecKind::Pose || (*a < 3 && *b < 3)) => Ok((*a, *b)),
                _ => self.err(
                    Some(p.span()),
                    "trajectory.plane",
                    format!(
                        "must name two different task coordinates (of {}; a pose task's path moves in position), got {:?}",
                        task.coordinates.join(", "),
                        p.get_ref()
                    ),
                ),
            }
        };
        Ok(match kind {
            "hold" => TrajectorySpec::Hold {
                q: required(t.x, "trajectory.x")?,
            },
            "line" => TrajectorySpec::Line {
                from: match t.x_from {
                    None => None,
                    v => Some(self.task_vector(v, "trajectory.x_from", task)?),
                },
                to: required(t.x_to, "trajectory.x_to")?,
                start: nonneg(t.start_s, "trajectory.start_s", 0.0)?,
                duration: positive(t.move_s, "trajectory.move_s", None)?,
            },
            "circle" => {
                let radius = positive(t.radius, "trajectory.radius", None)?;
                let speed_span = sf(&t.speed);
                let speed = positive(t.speed, "trajectory.speed", None)?;
                if !(speed / radius).is_finite() || radius > crate::MAX_LENGTH_M {
                    return self.err(
                        speed_span,
                        "trajectory.speed",
                        format!(
                            "{speed} along a circle of radius {radius} is no finite angular rate (radius at most {} m)",
                            crate::MAX_LENGTH_M
                        ),
                    );
                }
                TrajectorySpec::Circle {
                    center: required(t.center, "trajectory.center")?,
                    radius,
                    omega: speed / radius,
                    phase: match t.start_angle_rad {
                        None => 0.0,
                        Some(a) if a.get_ref().is_finite() => *a.get_ref(),
                        Some(a) => return self.err(Some(a.span()), "trajectory.start_angle_rad", "must be finite"),
                    },
                    axes: plane(t.plane)?,
                    ramp: nonneg(t.ramp_s, "trajectory.ramp_s", 1.0)?,
                }
            }
            "rectangle" => {
                let sp = sv(&t.size);
                let size = match t.size.map(|s| s.into_inner()) {
                    Some(s) if s.len() == 2 && s.iter().all(|x| x.is_finite() && *x > 0.0) => (s[0], s[1]),
                    Some(s) => return self.err(sp, "trajectory.size", format!("needs 2 finite sides > 0, got {s:?}")),
                    None => return self.err(None, "trajectory.size", "missing: trajectory kind rectangle needs it"),
                };
                if size.0.max(size.1) > crate::MAX_LENGTH_M {
                    return self.err(
                        sp,
                        "trajectory.size",
                        format!("sides at most {} m, got {size:?}", crate::MAX_LENGTH_M),
                    );
                }
                let blend_span = sf(&t.blend);
                let blend = nonneg(t.blend, "trajectory.blend", 0.1 * size.0.min(size.1))?;
                if blend > 0.5 * size.0.min(size.1) {
                    return self.err(
                        blend_span,
                        "trajectory.blend",
                        format!("{blend} is more than half the shorter side {}", size.0.min(size.1)),
                    );
                }
                TrajectorySpec::Rectangle {
                    center: required(t.center, "trajectory.center")?,
                    size,
                    blend,
                    speed: positive(t.speed, "trajectory.speed", None)?,
                    axes: plane(t.plane)?,
                    ramp: nonneg(t.ramp_s, "trajectory.ramp_s", 0.5)?,
                }
            }
            _ => TrajectorySpec::Sinusoid {
                amplitude: self
                    .task_vector(t.amplitude, "trajectory.amplitude", task)
                    .map(|v| or(v, m, 0.0))?,
                omega: self
                    .task_vector(t.omega_rad_s, "trajectory.omega_rad_s", task)
                    .map(|v| or(v, m, 1.0))?,
                phase: self
                    .task_vector(t.phase_rad, "trajectory.phase_rad", task)
                    .map(|v| or(v, m, 0.0))?,
                offset: required(t.offset, "trajectory.offset")?,
            },
        })
    }

    /// A vector of one entry per task coordinate (empty if not given).
    fn task_vector(&self, v: Option<Spanned<Vec<f64>>>, key: &str, task: &TaskSpec) -> R<Vec<f64>> {
        let Some(v) = v else {
            return Ok(Vec::new());
        };
        let m = task.dim();
        if v.get_ref().len() != m {
            return self.err(
                Some(v.span()),
                key,
                format!(
                    "needs {m} entries (one per task coordinate: {}), got {}",
                    task.coordinates.join(", "),
                    v.get_ref().len()
                ),
            );
        }
        if let Some(bad) = v.get_ref().iter().find(|x| !x.is_finite()) {
            return self.err(Some(v.span()), key, format!("entries must be finite, got {bad}"));
        }
        Ok(v.into_inner())
    }
}

fn moving_links(u: &crate::UrdfSpec) -> String {
    let names: Vec<&str> = u
        .arm
        .frames
        .iter()
        .filter(|f| f.body.is_some())
        .map(|f| f.name.as_str())
        .collect();
    names.join(", ")
}

fn or(v: Vec<f64>, m: usize, default: f64) -> Vec<f64> {
    if v.is_empty() {
        vec![default; m]
    } else {
        v
    }
}

impl Validator<'_> {
    /// The load-time checks of a task-space law's scenario, once everything else is valid:
    /// the line's start (where the arm starts, when not given), the start of the trajectory on
    /// the arm's start, the whole trajectory reachable and away from singularities, and the
    /// law itself (its construction checks: Routh, H-infinity feasibility, ...).
    pub(crate) fn task_checks(&self, s: &mut crate::Scenario) -> R<()> {
        let Some(task) = s.task.clone() else {
            return Ok(());
        };
        if let ArmSpec::Urdf(u) = &s.arm {
            if !matches!(u.parameters, crate::ParameterSet::Full) {
                return self.err(
                    None,
                    "arm.parameters",
                    "task-space laws use the full parameters (\"full\")",
                );
            }
        }
        let m = task.dim();
        let mut truth = match s.task_model(&s.plant.theta) {
            Ok(t) => t,
            Err(e) => return self.err(None, "task", e),
        };
        let q0 = arm_core::model::pad::<{ arm_core::model::MAX_DOF }>(&s.plant.q0);
        let x0 = match truth.forward_kinematics(&q0) {
            Ok(x) => x,
            Err(e) => return self.err(None, "plant.q0", format!("the arm starts {}", e.describe())),
        };
        let x0v = x0.as_slice()[..m].to_vec();
        if let TrajectorySpec::Line { from: from @ None, .. } = &mut s.trajectory {
            *from = Some(x0v.clone());
        }
        let d0 = arm_core::task::task_desired(&s.build_trajectory::<{ arm_core::model::MAX_DOF }>().eval(0.0));
        let mut gap = (0..m.min(3)).map(|i| (d0.q[i] - x0[i]).abs()).fold(0.0, f64::max);
        if task.kind == TaskSpecKind::Pose {
            // The orientation gap is the angle of R_0 R_d^T: rotation vectors are not unique
            // (a rotation of pi has two), their difference is no distance.
            use arm_core::task::serial::{rotation_from_vector, rotation_vector};
            let r = |x: &arm_core::task::TaskVec| rotation_from_vector(&x.fixed_rows::<3>(3).into_owned());
            gap = gap.max(rotation_vector(&(r(&x0) * r(&d0.q).transpose())).norm());
        } else {
            gap = (0..m).map(|i| (d0.q[i] - x0[i]).abs()).fold(gap, f64::max);
        }
        if gap > START_GAP {
            let hint = match truth.inverse_kinematics(&d0.q, &q0) {
                Ok(q) => format!(
                    "; the joints that start on it: plant.q0 = {:?}",
                    round(&q.as_slice()[..s.dof()])
                ),
                Err(e) => format!(" (and it is out of reach from there: {e})"),
            };
            return self.err(
                None,
                "trajectory",
                format!(
                    "starts at x_d(0) = {:?}, {gap:.3} from where plant.q0 puts the task ({:?}; at most {START_GAP} apart){hint}",
                    round(&d0.q.as_slice()[..m]),
                    round(&x0v)
                ),
            );
        }
        let samples = match s.task_samples(truth.as_mut()) {
            Ok(v) => v,
            Err(e) => return self.err(None, "trajectory", e),
        };
        let limits = s.arm.limits();
        let names = s.arm.joint_names();
        for (t, q) in &samples {
            for (j, l) in limits.iter().enumerate() {
                if q[j] < l.q_min || q[j] > l.q_max {
                    return self.err(
                        None,
                        "trajectory",
                        format!(
                            "at t = {t:.3} s the task needs joint {} ({}) at {:.4}, outside [{}, {}] (the arm's limits)",
                            j + 1,
                            names[j],
                            q[j],
                            l.q_min,
                            l.q_max
                        ),
                    );
                }
            }
        }
        if let Err(e) = s.controller_law() {
            return self.err(None, "controller", e);
        }
        Ok(())
    }
}

/// Largest distance between the trajectory's start and the arm's, in task coordinates (m or
/// rad): beyond it the first tick would see a step error.
pub const START_GAP: f64 = 0.02;

fn round(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
}

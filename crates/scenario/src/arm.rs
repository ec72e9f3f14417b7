//! `[arm]`: which arm a scenario runs, hand-written (the arms of the design sources) or any
//! serial arm from its URDF, and the one model type every node runs it as ([`Arm`]).
//!
//! A URDF arm's controller may model it on its base parameters (`[arm] parameters = "base"`):
//! theta_b = K theta, the identifiable combinations ([`BaseParamArm`]). The plant always
//! simulates the full, physical model; [`ArmSpec::controller_arm`] is the arm in the
//! controller's parameters and [`ArmSpec::controller_theta`] maps the plant's theta there.

use crate::inertia::JointRange;
use crate::Scenario;
use arm_core::model::dynamic::intern;
use arm_core::model::{
    Arm, ArmModel, BaseParamArm, Experimental2Dof, FiveBar, LewisArm, Link1, PlanarParallel, Plane, RigidBodyArm, Rrr3,
    SlotineLiArm,
};
use arm_core::task::TaskModel;
use rbd::{BaseParameters, FrictionColumns};
use std::path::PathBuf;
use std::sync::Arc;

/// Which arm, with its fixed geometry.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmSpec {
    /// 1-DOF link under gravity, theta = (I, F, mgd).
    Link1,
    /// Lewis 2-link point-mass arm, theta = (m1, m2).
    Lewis { a1: f64, a2: f64, gravity: f64 },
    /// Slotine-Li 2-link horizontal arm, theta = (a1, a2, a3, a4).
    SlotineLi,
    /// The experimental 2-DOF arm of source 000 (absolute angles), theta = (a1, a2, a3, a4).
    Experimental2Dof,
    /// Any serial arm from its URDF (`[arm] urdf = ...`), theta = ten dynamic parameters per
    /// body plus the friction columns.
    Urdf(Box<UrdfSpec>),
    /// A planar parallel manipulator of source 003 (`model = "five_bar"` or `"rrr3"`), theta =
    /// four planar parameters per body (`leg1.proximal.m`, ..., `platform.I`), then `joint1.fv`,
    /// ... if `friction = "viscous"`.
    Parallel(ParallelSpec),
}

/// The geometry of a parallel arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParallelGeometry {
    FiveBar(FiveBar),
    Rrr3(Rrr3),
}

/// A planar parallel arm as loaded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParallelSpec {
    pub geometry: ParallelGeometry,
    pub plane: Plane,
    pub friction: bool,
    /// Singularity thresholds (`[arm] type1_threshold`, `type2_threshold`).
    pub thresholds: arm_core::model::parallel::Thresholds,
}

impl ParallelSpec {
    /// The arm at `theta`.
    pub fn model(&self, theta: &[f64]) -> PlanarParallel {
        let mut m = match self.geometry {
            ParallelGeometry::FiveBar(g) => g.model(self.plane, self.friction, theta),
            ParallelGeometry::Rrr3(g) => g.model(self.plane, self.friction, theta),
        };
        m.thresholds = self.thresholds;
        m
    }

    pub fn reference_theta(&self) -> Vec<f64> {
        match self.geometry {
            ParallelGeometry::FiveBar(g) => g.reference_theta(self.friction),
            ParallelGeometry::Rrr3(g) => g.reference_theta(self.friction),
        }
    }

    /// The central pose of the workspace and its joints (IK in the working modes).
    pub fn home(&self) -> (Vec<f64>, Vec<f64>) {
        let m = self.model(&self.reference_theta());
        let x = m.home();
        let q = m
            .inverse(&x, &nalgebra::Vector3::zeros())
            .expect("the central pose is reachable");
        let n = m.n();
        (x.as_slice()[..n].to_vec(), q.as_slice()[..n].to_vec())
    }
}

/// A URDF arm as loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfSpec {
    /// The URDF file, resolved against the scenario's directory.
    pub file: PathBuf,
    /// The model, its link frames and the joints locked.
    pub arm: urdf_model::UrdfArm,
    /// Which friction parameters theta carries.
    pub friction: FrictionColumns,
    /// Bodies may break the triangle inequality (published sets such as the PUMA 560's do).
    pub allow_triangle_violation: bool,
    /// The parameters the controller models and adapts (`[arm] parameters`).
    pub parameters: ParameterSet,
    /// Whether this spec's theta is the base parameters theta_b (the controller's view of an
    /// arm with `parameters = "base"`, [`ArmSpec::controller_arm`]) rather than the full theta.
    pub theta_is_base: bool,
}

/// `[arm] parameters`: what the controller's theta is.
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterSet {
    /// Ten inertial parameters per body plus the friction columns (the default).
    Full,
    /// The base parameters theta_b = K theta (Gautier's QR, made once at load and shared).
    Base(Arc<BaseParameters>),
}

impl ArmSpec {
    /// The hand-written arms.
    pub const NAMES: [&'static str; 6] = ["link1", "lewis", "slotine_li", "experimental_2dof", "five_bar", "rrr3"];

    /// The arm's name: the hand-written model's, or the URDF's robot name.
    pub fn name(&self) -> &'static str {
        match self {
            ArmSpec::Link1 => "link1",
            ArmSpec::Lewis { .. } => "lewis",
            ArmSpec::SlotineLi => "slotine_li",
            ArmSpec::Experimental2Dof => "experimental_2dof",
            ArmSpec::Urdf(u) => intern(&u.arm.model.name),
            ArmSpec::Parallel(p) => match p.geometry {
                ParallelGeometry::FiveBar(_) => "five_bar",
                ParallelGeometry::Rrr3(_) => "rrr3",
            },
        }
    }

    /// Parameter tables may be partial (the rest from the arm's reference values): URDF and
    /// parallel arms, whose theta has tens of entries.
    pub fn partial_tables(&self) -> bool {
        matches!(self, ArmSpec::Urdf(_) | ArmSpec::Parallel(_))
    }

    /// The arm as a task model (five-bar, 3-RRR) at `theta`; `None` for a serial arm.
    pub fn parallel_task_model(&self, theta: &[f64]) -> Option<Box<dyn TaskModel>> {
        match self {
            ArmSpec::Parallel(p) => Some(Box::new(p.model(theta))),
            _ => None,
        }
    }

    /// The task coordinates of an arm whose task is its own (a parallel manipulator's platform,
    /// a planar arm's end point), for a task-space law without `[task]`.
    pub fn natural_task_coordinates(&self) -> Option<Vec<&'static str>> {
        match self {
            ArmSpec::Lewis { .. } | ArmSpec::SlotineLi => Some(vec!["x", "y"]),
            ArmSpec::Parallel(p) => Some(match p.geometry {
                ParallelGeometry::FiveBar(_) => vec!["x", "y"],
                ParallelGeometry::Rrr3(_) => vec!["x", "y", "phi"],
            }),
            _ => None,
        }
    }

    pub fn dof(&self) -> usize {
        match self {
            ArmSpec::Link1 => 1,
            ArmSpec::Urdf(u) => u.arm.model.dof(),
            ArmSpec::Parallel(p) => p.model(&p.reference_theta()).n(),
            _ => 2,
        }
    }

    /// The names of theta's entries: `m1`, `a3`, ..., or for a URDF arm `link3.m`, `link3.mc_x`,
    /// ..., `joint3.fv` from the file (on base parameters: `link3.Izz`, `link2.IzzR`, ...,
    /// see [`BaseParamArm`]).
    pub fn param_names(&self) -> Vec<&'static str> {
        match self {
            ArmSpec::Link1 => vec!["I", "F", "mgd"],
            ArmSpec::Lewis { .. } => vec!["m1", "m2"],
            ArmSpec::SlotineLi | ArmSpec::Experimental2Dof => vec!["a1", "a2", "a3", "a4"],
            ArmSpec::Urdf(u) => match u.base_arm() {
                Some(b) => b.param_names().to_vec(),
                None => u.arm.model.param_names(u.friction).iter().map(|n| intern(n)).collect(),
            },
            ArmSpec::Parallel(p) => ArmModel::param_names(&p.model(&p.reference_theta())).to_vec(),
        }
    }

    /// The arm in the parameters its controller uses: itself, or for a URDF arm with
    /// `parameters = "base"` the same arm with theta = theta_b.
    pub fn controller_arm(&self) -> ArmSpec {
        match self {
            ArmSpec::Urdf(u) if matches!(u.parameters, ParameterSet::Base(_)) => ArmSpec::Urdf(Box::new(UrdfSpec {
                theta_is_base: true,
                ..(**u).clone()
            })),
            other => other.clone(),
        }
    }

    /// A theta of this arm (the plant's, full) in the controller's parameters: itself, or
    /// theta_b = K theta.
    pub fn controller_theta(&self, theta: &[f64]) -> Vec<f64> {
        match self {
            ArmSpec::Urdf(u) if !u.theta_is_base => match &u.parameters {
                ParameterSet::Base(base) => {
                    let mut out = vec![0.0; base.rank];
                    base.base_theta(theta, &mut out);
                    out
                }
                ParameterSet::Full => theta.to_vec(),
            },
            _ => theta.to_vec(),
        }
    }

    /// Each base parameter as its combination of the full parameters (in the controller's
    /// theta order), for an arm with `parameters = "base"`; empty otherwise.
    pub fn base_expressions(&self) -> Vec<String> {
        match self {
            ArmSpec::Urdf(u) => match &u.parameters {
                ParameterSet::Base(_) => u.base_arm_of(true).map(|b| b.expressions()).unwrap_or_default(),
                ParameterSet::Full => Vec::new(),
            },
            _ => Vec::new(),
        }
    }

    /// The joints' names: the URDF's, or `q1`, `q2`, ... for the hand-written arms.
    pub fn joint_names(&self) -> Vec<String> {
        match self {
            ArmSpec::Urdf(u) => u.arm.model.joints.iter().map(|j| j.name.clone()).collect(),
            _ => (1..=self.dof()).map(|i| format!("q{i}")).collect(),
        }
    }

    /// The reference parameters: the design sources' values, or the URDF's.
    pub fn reference_theta(&self) -> Vec<f64> {
        match self {
            ArmSpec::Link1 => Link1::course().theta().as_slice().to_vec(),
            ArmSpec::Lewis { .. } => LewisArm::lecture().theta().as_slice().to_vec(),
            ArmSpec::SlotineLi => SlotineLiArm::textbook().theta().as_slice().to_vec(),
            ArmSpec::Experimental2Dof => Experimental2Dof::illustrative().theta().as_slice().to_vec(),
            ArmSpec::Urdf(u) => match u.base_arm() {
                Some(b) => b.theta().as_slice()[..b.n_params()].to_vec(),
                None => u.arm.model.theta(u.friction),
            },
            ArmSpec::Parallel(p) => p.reference_theta(),
        }
    }

    /// The joint limits the arm declares (the URDF's `<limit>`), per joint
    /// (q_min, q_max, qd_max, tau_max), infinite where none; all infinite for the hand-written.
    pub fn limits(&self) -> Vec<rbd::Limits> {
        match self {
            ArmSpec::Urdf(u) => u.arm.model.joints.iter().map(|j| j.limits).collect(),
            // The central pose's joints +- 1.2 rad (the working modes' useful range), 10 rad/s,
            // 10 N m (a lab direct-drive motor's peak).
            ArmSpec::Parallel(p) => p
                .home()
                .1
                .iter()
                .map(|q| rbd::Limits {
                    q_min: q - 1.2,
                    q_max: q + 1.2,
                    qd_max: 10.0,
                    tau_max: 10.0,
                })
                .collect(),
            _ => vec![rbd::Limits::default(); self.dof()],
        }
    }

    /// The arm at parameters `theta` (of length `param_names().len()`), as the nodes run it.
    pub fn model(&self, theta: &[f64]) -> Arm {
        let arm = match self {
            ArmSpec::Link1 => Arm::padded(Link1::course()),
            ArmSpec::Lewis { a1, a2, gravity } => Arm::padded(LewisArm {
                a1: *a1,
                a2: *a2,
                gravity: *gravity,
                ..LewisArm::lecture()
            }),
            ArmSpec::SlotineLi => Arm::padded(SlotineLiArm::textbook()),
            ArmSpec::Experimental2Dof => Arm::padded(Experimental2Dof::illustrative()),
            ArmSpec::Urdf(u) => match u.base_arm() {
                Some(b) => Arm::new(b),
                None => Arm::new(RigidBodyArm::new(u.arm.model.clone(), u.friction)),
            },
            ArmSpec::Parallel(p) => Arm::new(p.model(&p.reference_theta())),
        };
        arm.with_theta(theta)
    }

    /// Which entries of theta are physically non-negative (`ArmModel::nonnegative`).
    pub fn nonnegative(&self) -> Vec<bool> {
        let m = self.model(&self.reference_theta());
        m.nonnegative()[..m.n_params()].to_vec()
    }

    /// The range of each joint the inertia check sweeps: its limits, or a full turn.
    fn sweep_ranges(&self) -> Vec<JointRange> {
        self.limits()
            .iter()
            .map(|l| {
                if l.q_min.is_finite() && l.q_max.is_finite() {
                    JointRange::Between(l.q_min, l.q_max)
                } else {
                    JointRange::Turn
                }
            })
            .collect()
    }
}

impl UrdfSpec {
    /// The model on base parameters, at the URDF's, if this spec's theta is theta_b.
    fn base_arm(&self) -> Option<BaseParamArm> {
        self.base_arm_of(self.theta_is_base)
    }

    fn base_arm_of(&self, base: bool) -> Option<BaseParamArm> {
        match (&self.parameters, base) {
            (ParameterSet::Base(k), true) => Some(BaseParamArm::with_base(
                RigidBodyArm::new(self.arm.model.clone(), self.friction),
                k.clone(),
            )),
            _ => None,
        }
    }
}

impl Scenario {
    /// The plant's true parameters in the controller's parameters (what its estimates are
    /// compared with): `[plant] theta`, or its base parameters K theta.
    pub fn controller_truth(&self) -> Vec<f64> {
        self.arm.controller_theta(&self.plant.theta)
    }
}

/// For a parallel arm: M = J^T (sum_b J_b^T D_b J_b) J is positive definite wherever the
/// chain is regular if every body's D_b is (m > 0 and I_o m > |m c|^2, the inertia about
/// the centre of mass positive) and the proximal links' J_b = e_i^T J^-1 give full rank;
/// otherwise it is checked at the central pose.
fn parallel_non_pd(p: &ParallelSpec, theta: &[f64]) -> Option<Vec<f64>> {
    let bodies = p.model(theta).n_bodies();
    let psd = |b: &[f64]| b[0] >= 0.0 && b[3] >= 0.0 && b[3] * b[0] >= b[1] * b[1] + b[2] * b[2];
    let pd = |b: &[f64]| b[0] > 0.0 && b[3] * b[0] > b[1] * b[1] + b[2] * b[2];
    let (_, q) = p.home();
    // A body with negative mass or inertia about its centre of mass is never physical.
    if !theta[..4 * bodies].chunks_exact(4).all(psd) {
        return Some(q);
    }
    if (0..p.model(theta).n()).all(|i| pd(&theta[8 * i..8 * i + 4])) {
        return None;
    }
    let m = p.model(theta).mass_matrix(&arm_core::model::pad(&q));
    let n = q.len();
    let block = nalgebra::DMatrix::from_fn(n, n, |r, c| m[(r, c)]);
    if block.cholesky().is_some() {
        None
    } else {
        Some(q)
    }
}

/// A configuration where M(q; theta) is not positive definite, if any, found by the sweep of
/// [`crate::inertia`] over every joint (within its limits, or a full turn).
pub(crate) fn first_non_pd_configuration(arm: &ArmSpec, theta: &[f64]) -> Option<Vec<f64>> {
    let n = arm.dof();
    if let ArmSpec::Parallel(p) = arm {
        return parallel_non_pd(p, theta);
    }
    // A chain whose every body has m > 0 and a positive definite inertia about its centre of
    // mass has M(q) = sum_i J_i^T I_i J_i positive definite at every q (each spatial inertia
    // I_i is, and the stacked body Jacobians are block lower triangular with the joint axes
    // on the diagonal, so of full rank): no sweep needed. Point masses and bodies accepted
    // under allow_triangle_violation are swept.
    if let ArmSpec::Urdf(_) = arm {
        let strictly_pd = |pi: &[f64]| {
            let pi: &[f64; rbd::BODY_PARAMS] = pi.try_into().expect("ten per body");
            pi[0] > 0.0
                && rbd::consistency::symmetric_eigenvalues3(&rbd::consistency::inertia_about_com(pi))
                    .iter()
                    .all(|e| *e > 0.0)
        };
        if theta[..rbd::BODY_PARAMS * n]
            .chunks_exact(rbd::BODY_PARAMS)
            .all(strictly_pd)
        {
            return None;
        }
    }
    let model = arm.model(theta);
    let ranges = arm.sweep_ranges();
    // The sweep is generic over the number of joints (fixed-size configurations); only the
    // arm's own n x n block is factorised (the padding is the identity).
    macro_rules! sweep {
        ($n:literal) => {{
            let r: [JointRange; $n] = core::array::from_fn(|i| ranges[i]);
            crate::inertia::first_indefinite(r, |q: &[f64; $n]| {
                let m = model.mass_matrix(&arm_core::model::pad(q));
                m.fixed_view::<$n, $n>(0, 0).into_owned().cholesky().is_some()
            })
            .map(|q| q.to_vec())
        }};
    }
    match n {
        1 => sweep!(1),
        2 => sweep!(2),
        3 => sweep!(3),
        4 => sweep!(4),
        5 => sweep!(5),
        6 => sweep!(6),
        _ => sweep!(7),
    }
}

impl crate::Validator<'_> {
    /// `[arm] model = "five_bar" | "rrr3"`: geometry keys (each optional, the lab values of
    /// `arm_core::model::parallel` by default), `elbows` (one `+`/`-` per leg), the five-bar's
    /// `assembly = "up" | "down"`, `plane = "vertical" | "horizontal"` (then `gravity`),
    /// `friction = "none" | "viscous"` and the singularity thresholds.
    pub(crate) fn parallel_arm(&self, a: &crate::raw::RawArm, name: &str) -> crate::R<ArmSpec> {
        let len = |v: &Option<toml::Spanned<f64>>, key: &str, default: f64| -> crate::R<f64> {
            let x = self.positive(v.clone(), key, default)?;
            self.at_most(x, crate::MAX_LENGTH_M, key, v)
        };
        let five = name == "five_bar";
        let legs = if five { 2 } else { 3 };
        let elbows = |default: &[f64]| -> crate::R<Vec<f64>> {
            let Some(e) = &a.elbows else {
                return Ok(default.to_vec());
            };
            let s = e.get_ref();
            let v: Option<Vec<f64>> = s
                .chars()
                .map(|c| match c {
                    '+' => Some(1.0),
                    '-' => Some(-1.0),
                    _ => None,
                })
                .collect();
            match v {
                Some(v) if v.len() == legs => Ok(v),
                _ => self.err(
                    Some(e.span()),
                    "arm.elbows",
                    format!("expected {legs} of '+' (elbow counterclockwise from proximal to distal link) or '-', one per leg, got {s:?}"),
                ),
            }
        };
        let only = |v: Option<std::ops::Range<usize>>, key: &str| -> crate::R<()> {
            match v {
                Some(sp) => self.err(Some(sp), key, format!("is not a parameter of arm {name}")),
                None => Ok(()),
            }
        };
        let geometry = if five {
            only(a.base_radius.as_ref().map(|v| v.span()), "arm.base_radius")?;
            only(a.platform_radius.as_ref().map(|v| v.span()), "arm.platform_radius")?;
            let d = FiveBar::lab();
            let e = elbows(&d.elbows)?;
            let assembly = match a.assembly.as_ref().map(|s| (s.get_ref().as_str(), s.span())) {
                None | Some(("up", _)) => 1.0,
                Some(("down", _)) => -1.0,
                Some((other, sp)) => {
                    return self.err(
                        Some(sp),
                        "arm.assembly",
                        format!(
                            "expected \"up\" (the end point left of elbow 1 -> elbow 2) or \"down\", got {other:?}"
                        ),
                    )
                }
            };
            ParallelGeometry::FiveBar(FiveBar {
                base: len(&a.base, "arm.base", d.base)?,
                l1: len(&a.l1, "arm.l1", d.l1)?,
                l2: len(&a.l2, "arm.l2", d.l2)?,
                elbows: [e[0], e[1]],
                assembly,
            })
        } else {
            only(a.base.as_ref().map(|v| v.span()), "arm.base")?;
            only(a.assembly.as_ref().map(|v| v.span()), "arm.assembly")?;
            let d = Rrr3::lab();
            let e = elbows(&d.elbows)?;
            ParallelGeometry::Rrr3(Rrr3 {
                base_radius: len(&a.base_radius, "arm.base_radius", d.base_radius)?,
                platform_radius: len(&a.platform_radius, "arm.platform_radius", d.platform_radius)?,
                l1: len(&a.l1, "arm.l1", d.l1)?,
                l2: len(&a.l2, "arm.l2", d.l2)?,
                elbows: [e[0], e[1], e[2]],
            })
        };
        let plane = match a.plane.as_ref().map(|s| (s.get_ref().as_str(), s.span())) {
            None | Some(("vertical", _)) => Plane::Vertical {
                g: self.gravity(&a.gravity, 9.81)?,
            },
            Some(("horizontal", sp)) => {
                if let Some(g) = &a.gravity {
                    return self.err(
                        Some(g.span()),
                        "arm.gravity",
                        "a horizontal arm has no gravity in its plane (plane = \"vertical\" for one)",
                    );
                }
                let _ = sp;
                Plane::Horizontal
            }
            Some((other, sp)) => {
                return self.err(
                    Some(sp),
                    "arm.plane",
                    format!("expected \"vertical\" (gravity (0, -g) in the plane) or \"horizontal\", got {other:?}"),
                )
            }
        };
        let friction = match a.friction.as_ref().map(|s| (s.get_ref().as_str(), s.span())) {
            None | Some(("none", _)) => false,
            Some(("viscous", _)) => true,
            Some((other, sp)) => {
                return self.err(
                    Some(sp),
                    "arm.friction",
                    format!("expected \"none\" or \"viscous\" for arm {name}, got {other:?}"),
                )
            }
        };
        let d = arm_core::model::parallel::Thresholds::default();
        let unit = |v: &Option<toml::Spanned<f64>>, key: &str, default: f64| -> crate::R<f64> {
            match v {
                None => Ok(default),
                Some(x) if (0.0..1.0).contains(x.get_ref()) => Ok(*x.get_ref()),
                Some(x) => self.err(
                    Some(x.span()),
                    key,
                    format!(
                        "must be in [0, 1) (a dimensionless singularity measure), got {}",
                        x.get_ref()
                    ),
                ),
            }
        };
        let spec = ParallelSpec {
            geometry,
            plane,
            friction,
            thresholds: arm_core::model::parallel::Thresholds {
                type1: unit(&a.type1_threshold, "arm.type1_threshold", d.type1)?,
                type2: unit(&a.type2_threshold, "arm.type2_threshold", d.type2)?,
            },
        };
        // The central pose must be reachable and regular in these working modes.
        let m = spec.model(&spec.reference_theta());
        let x = m.home();
        let reason = match m.inverse(&x, &nalgebra::Vector3::zeros()) {
            Err(e) => Some(e.to_string()),
            Ok(q) => match m.geometry.kin(&x, &q) {
                Err(e) => Some(e.to_string()),
                Ok(k) => arm_core::task::parallel::classify(&k.measures, &spec.thresholds).map(|s| {
                    format!(
                        "{} (type-1 measure {:.3}, type-2 {:.3})",
                        s.describe(),
                        k.measures.type1,
                        k.measures.type2
                    )
                }),
            },
        };
        if let Some(r) = reason {
            return self.err(
                a.model.as_ref().map(|m| m.span()),
                "arm.model",
                format!(
                    "{name} with this geometry: the central pose {:?} is unusable: {r}",
                    &x.as_slice()[..m.n()]
                ),
            );
        }
        Ok(ArmSpec::Parallel(spec))
    }

    /// A parallel arm's start joints must assemble away from its singularities.
    pub(crate) fn parallel_q0(
        &self,
        arm: &ArmSpec,
        theta: &[f64],
        q0: &[f64],
        span: Option<std::ops::Range<usize>>,
    ) -> crate::R<()> {
        let ArmSpec::Parallel(p) = arm else { return Ok(()) };
        let m = p.model(theta);
        let q = nalgebra::Vector3::from_fn(|i, _| q0.get(i).copied().unwrap_or(0.0));
        let reason = match m.kin_at_joints(&q) {
            Err(e) => Some(e.to_string()),
            Ok(k) => arm_core::task::parallel::classify(&k.measures, &p.thresholds).map(|s| {
                format!(
                    "{} (type-1 measure {:.3}, type-2 {:.3})",
                    s.describe(),
                    k.measures.type1,
                    k.measures.type2
                )
            }),
        };
        match reason {
            Some(r) => self.err(span, "plant.q0", format!("{q0:?}: {r}")),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod parallel_tests {
    use crate::{parse, ArmSpec, ConfigError, Scenario};
    use std::path::Path;

    /// The central pose's joints of the lab geometry.
    fn home(name: &str) -> Vec<f64> {
        use arm_core::model::{FiveBar, Plane, Rrr3};
        let m = if name == "five_bar" {
            FiveBar::lab().model(Plane::Horizontal, false, &FiveBar::lab().reference_theta(false))
        } else {
            Rrr3::lab().model(Plane::Horizontal, false, &Rrr3::lab().reference_theta(false))
        };
        let q = m.inverse(&m.home(), &nalgebra::Vector3::zeros()).unwrap();
        q.as_slice()[..m.n()].to_vec()
    }

    fn scenario(arm: &str, plant: &str) -> String {
        let q = home(if arm.contains("rrr3") { "rrr3" } else { "five_bar" });
        let z = vec![0.0; q.len()];
        let (lewis, off) = (arm.contains("lewis"), format!("{q:?}"));
        let (amp, omega, off) = if lewis {
            ("[0.0, 0.0]".to_string(), "[1, 1]".to_string(), "[0.0, 0.0]".to_string())
        } else {
            (format!("{z:?}"), format!("{:?}", vec![1.0; q.len()]), off)
        };
        format!(
            r#"
name = "t"
[run]
rate_hz = 1000
duration_s = 1
[arm]
{arm}
[plant]
{plant}
[controller]
law = "computed_torque"
kp = 100
kd = 20
[trajectory]
kind = "sinusoid"
amplitude = {amp}
omega_rad_s = {omega}
offset = {off}
"#
        )
    }

    fn parse_str(text: &str) -> Result<Scenario, ConfigError> {
        parse(Path::new("test.toml"), text)
    }

    #[test]
    fn parallel_arms_load_with_partial_parameter_tables() {
        let s = parse_str(&scenario(
            "model = \"five_bar\"\nplane = \"horizontal\"",
            "theta = { \"leg1.distal.m\" = 0.5 }",
        ))
        .unwrap();
        assert_eq!(s.arm.name(), "five_bar");
        assert_eq!(s.arm.dof(), 2);
        let names = s.arm.param_names();
        let i = names.iter().position(|n| *n == "leg1.distal.m").unwrap();
        assert_eq!(s.plant.theta[i], 0.5);
        assert_eq!(s.plant.theta[0], s.arm.reference_theta()[0]);
        // q0 defaults to the central pose's joints, which assemble.
        let ArmSpec::Parallel(p) = &s.arm else { panic!() };
        assert_eq!(s.plant.q0, p.home().1);
        let tm = s.arm.parallel_task_model(&s.plant.theta).unwrap();
        assert_eq!(tm.task_dim(), 2);
        println!("five_bar home {:?}", p.home());
    }

    #[test]
    fn rrr3_loads_and_names_its_platform() {
        let text = scenario(
            "model = \"rrr3\"\nelbows = \"+++\"\nfriction = \"viscous\"",
            "theta = { \"platform.m\" = 1.2 }",
        );
        let s = parse_str(&text).unwrap();
        assert_eq!(s.arm.dof(), 3);
        let names = s.arm.param_names();
        assert_eq!(names.len(), 31);
        assert_eq!(names[24], "platform.m");
        assert_eq!(s.plant.theta[24], 1.2);
        assert_eq!(names[30], "joint3.fv");
        let ArmSpec::Parallel(p) = &s.arm else { panic!() };
        println!("rrr3 home {:?}", p.home());
        assert!(ArmSpec::Lewis {
            a1: 1.0,
            a2: 1.0,
            gravity: 9.8
        }
        .parallel_task_model(&[0.8, 2.3])
        .is_none());
    }

    #[test]
    fn bad_parallel_keys_name_file_line_column_and_key() {
        let cases = [
            ("model = \"rrr3\"\nelbows = \"++\"", "", "arm.elbows"),
            ("model = \"five_bar\"\nplane = \"sideways\"", "", "arm.plane"),
            ("model = \"five_bar\"\nbase_radius = 0.3", "", "arm.base_radius"),
            ("model = \"rrr3\"\nl1 = -1", "", "arm.l1"),
            (
                "model = \"lewis\"\nelbows = \"++\"",
                "theta = { m1 = 1, m2 = 1 }",
                "arm.elbows",
            ),
            ("model = \"five_bar\"\nl2 = 0.02", "", "arm.model"),
            (
                "model = \"five_bar\"",
                "theta = { \"platform.m\" = 1 }",
                "plant.theta.platform.m",
            ),
            ("model = \"five_bar\"", "q0 = [0.0, 0.0]", "plant.q0"),
            (
                "model = \"five_bar\"",
                "theta = { \"leg1.proximal.m\" = -1 }",
                "plant.theta",
            ),
        ];
        for (arm, plant, key) in cases {
            let e = parse_str(&scenario(arm, plant)).expect_err(arm).to_string();
            assert!(e.starts_with("test.toml:"), "{e}");
            assert!(e.contains(&format!(" {key}: ")), "{arm} / {plant}: {e}");
        }
    }
}

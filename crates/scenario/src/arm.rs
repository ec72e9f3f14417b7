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
use arm_core::model::{Arm, ArmModel, BaseParamArm, Experimental2Dof, LewisArm, Link1, RigidBodyArm, SlotineLiArm};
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
    pub const NAMES: [&'static str; 4] = ["link1", "lewis", "slotine_li", "experimental_2dof"];

    /// The arm's name: the hand-written model's, or the URDF's robot name.
    pub fn name(&self) -> &'static str {
        match self {
            ArmSpec::Link1 => "link1",
            ArmSpec::Lewis { .. } => "lewis",
            ArmSpec::SlotineLi => "slotine_li",
            ArmSpec::Experimental2Dof => "experimental_2dof",
            ArmSpec::Urdf(u) => intern(&u.arm.model.name),
        }
    }

    /// The task coordinates of an arm whose task is its own (a parallel manipulator's platform,
    /// a planar arm's end point), for a task-space law without `[task]`.
    pub fn natural_task_coordinates(&self) -> Option<Vec<&'static str>> {
        match self {
            ArmSpec::Lewis { .. } | ArmSpec::SlotineLi => Some(vec!["x", "y"]),
            _ => None,
        }
    }

    pub fn dof(&self) -> usize {
        match self {
            ArmSpec::Link1 => 1,
            ArmSpec::Urdf(u) => u.arm.model.dof(),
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
        }
    }

    /// The joint limits the arm declares (the URDF's `<limit>`), per joint
    /// (q_min, q_max, qd_max, tau_max), infinite where none; all infinite for the hand-written.
    pub fn limits(&self) -> Vec<rbd::Limits> {
        match self {
            ArmSpec::Urdf(u) => u.arm.model.joints.iter().map(|j| j.limits).collect(),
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

/// A configuration where M(q; theta) is not positive definite, if any, found by the sweep of
/// [`crate::inertia`] over every joint (within its limits, or a full turn).
pub(crate) fn first_non_pd_configuration(arm: &ArmSpec, theta: &[f64]) -> Option<Vec<f64>> {
    let n = arm.dof();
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

//! From a validated scenario to the core objects, monomorphised per arm.

use crate::{ArmSpec, Scenario, TrajectorySpec};
use arm_core::law::{diag, ComputedTorque, ControlLaw, LawId, PdGravity, SlotineLi};
use arm_core::model::{ArmModel, LewisArm, Link1, SlotineLiArm, VecN};
use arm_core::trajectory::Trajectory;
use nalgebra::{SMatrix, SVector};

/// Code that runs generically over the scenario's arm: `visit` is called with N (DOF), P
/// (parameters) and the model type fixed, so everything after dispatch is static and
/// allocation-free.
pub trait ModelVisitor {
    type Output;
    /// `plant` evaluates the true parameters, `controller` the controller's.
    fn visit<const N: usize, const P: usize, M: ArmModel<N, P>>(self, plant: M, controller: M) -> Self::Output;
}

fn with_theta<const N: usize, const P: usize, M: ArmModel<N, P>>(mut m: M, theta: &[f64]) -> M {
    m.set_theta(&SVector::<f64, P>::from_column_slice(theta));
    m
}

fn models<const N: usize, const P: usize, M: ArmModel<N, P>, V: ModelVisitor>(
    base: M,
    plant: &[f64],
    controller: &[f64],
    v: V,
) -> V::Output {
    v.visit(with_theta(base.clone(), plant), with_theta(base, controller))
}

impl ArmSpec {
    /// Run `v` with this arm's model at the two parameter vectors.
    pub fn dispatch<V: ModelVisitor>(&self, plant_theta: &[f64], controller_theta: &[f64], v: V) -> V::Output {
        let (p, c) = (plant_theta, controller_theta);
        match *self {
            ArmSpec::Link1 => models(Link1::course(), p, c, v),
            ArmSpec::Lewis { a1, a2, gravity } => models(
                LewisArm {
                    a1,
                    a2,
                    gravity,
                    ..LewisArm::lecture()
                },
                p,
                c,
                v,
            ),
            ArmSpec::SlotineLi => models(SlotineLiArm::textbook(), p, c, v),
        }
    }
}

impl Scenario {
    /// Run `v` with the arm of this scenario: the plant's true model and the controller's model.
    pub fn dispatch<V: ModelVisitor>(&self, v: V) -> V::Output {
        self.arm.dispatch(&self.plant.theta, &self.controller.theta, v)
    }

    /// The control law of this scenario on the controller's model.
    pub fn build_law<const N: usize, const P: usize, M: ArmModel<N, P>>(&self, model: M) -> Box<dyn ControlLaw<N>> {
        let c = &self.controller;
        let vec_n = |v: &Option<Vec<f64>>| diag(&VecN::<N>::from_column_slice(v.as_deref().expect("validated")));
        match c.law {
            LawId::PdGravity => Box::new(PdGravity {
                model,
                kp: vec_n(&c.kp),
                kd: vec_n(&c.kd),
            }),
            LawId::ComputedTorque => Box::new(ComputedTorque {
                model,
                kp: vec_n(&c.kp),
                kd: vec_n(&c.kd),
            }),
            LawId::SlotineLi => {
                let gamma = SMatrix::<f64, P, P>::from_diagonal(&SVector::<f64, P>::from_column_slice(
                    c.gamma.as_deref().expect("validated"),
                ));
                let theta0 = model.theta();
                Box::new(SlotineLi::new(model, vec_n(&c.kd), vec_n(&c.lambda), gamma, theta0))
            }
            other => unreachable!("law {} rejected by validation", other.name()),
        }
    }

    pub fn build_trajectory<const N: usize>(&self) -> Trajectory<N> {
        let v = |x: &[f64]| VecN::<N>::from_column_slice(x);
        match &self.trajectory {
            TrajectorySpec::Hold { q } => Trajectory::Hold { q: v(q) },
            TrajectorySpec::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => Trajectory::Sinusoid {
                amplitude: v(amplitude),
                omega: v(omega),
                phase: v(phase),
                offset: v(offset),
            },
            TrajectorySpec::SadeghHorowitz => Trajectory::SadeghHorowitz,
        }
    }
}

/// A configuration where M(q; theta) is not positive definite, if any (checked on a grid; the
/// inertia of these arms depends on q2 only).
pub(crate) fn first_non_pd_configuration(arm: &ArmSpec, theta: &[f64]) -> Option<Vec<f64>> {
    struct Check;
    impl ModelVisitor for Check {
        type Output = Option<Vec<f64>>;
        fn visit<const N: usize, const P: usize, M: ArmModel<N, P>>(self, plant: M, _: M) -> Self::Output {
            (0..72).find_map(|k| {
                let mut q = VecN::<N>::zeros();
                q[N - 1] = k as f64 * std::f64::consts::TAU / 72.0;
                plant
                    .mass_matrix(&q)
                    .cholesky()
                    .is_none()
                    .then(|| q.as_slice().to_vec())
            })
        }
    }
    arm.dispatch(theta, theta, Check)
}

//! From a validated scenario to the core objects. Every arm runs as one model type ([`Arm`],
//! padded to MAX_DOF joints and MAX_PARAMS parameters), so each law is compiled once; the
//! builders stay generic over the sizes so the laws' own tests can use small ones. Joint
//! vectors are padded with zeros, gains with ones (see `arm_core::model::dynamic`).

use crate::laws::*;
use crate::{Scenario, SwitchingForm, TrajectorySpec};
use arm_core::conditions::Conditions;
use arm_core::law::task::{
    inverse_inertia_bounds, task_gains, ApproxInertia, CartesianImpedance, RobustBound, TaskAdaptiveIdc,
    TaskAdaptivePassivity, TaskApproxIdcHinf, TaskApproxIdcRobust, TaskIdcPid, TaskPassivity, TaskPd, TaskPdGravity,
    TaskRobustPassivity,
};
use arm_core::law::{
    diag, Adaptation, AdaptiveComputedTorque, AdaptiveGain, AdaptiveInverseDynamics, ComputedTorque,
    ComputedTorqueFixedInertia, ComputedTorquePid, ControlLaw, DesiredCompensation, LawId, NeuralNetwork, PdGravity,
    PdPlus, RbfBasis, RobustInverseDynamics, RobustPassivity, RobustSaturation, SaturationGate, SlidingMode, SlotineLi,
    Switching, UncertaintyBound, NN_INPUT_BLOCKS,
};
use arm_core::model::dynamic::pad_with;
use arm_core::model::dynamic::{Joints, MAX_DOF, MAX_PARAMS};
use arm_core::model::{pad, pad_params, Arm, ArmModel, VecN};
use arm_core::sim::Plant;
use arm_core::task::{task_desired, Posture, Singularity, TaskLaw, TaskModel, TaskSpace, TaskState, TaskVec, MAX_TASK};
use arm_core::trajectory::{Desired, Trajectory};
use nalgebra::SVector;

impl Scenario {
    /// The plant's true model: the arm at `[plant] theta`.
    pub fn plant_model(&self) -> Arm {
        self.arm.model(&self.plant.theta)
    }

    /// The controller's model: the arm at `[controller] theta` (its parameters, nominal model
    /// or initial estimates), on base parameters if `[arm] parameters = "base"`.
    pub fn controller_model(&self) -> Arm {
        self.arm.controller_arm().model(&self.controller.theta)
    }

    /// The control law of this scenario on the controller's model.
    pub fn build_law<const N: usize, const P: usize, M: ArmModel<N, P>>(&self, model: M) -> Box<dyn ControlLaw<N>> {
        let c = &self.controller;
        let n = model.dof();
        // Gains pad with 1 (a padded joint sees no error, and no gain matrix turns singular).
        let jv = |k: Key| pad_with::<N>(c.get(k), 1.0);
        let jm = |k: Key| diag(&jv(k));
        let theta0 = pad_params::<P>(&c.theta);
        match c.law {
            LawId::PdGravity => Box::new(PdGravity {
                model,
                kp: jm(KP),
                kd: jm(KD),
            }),
            LawId::ComputedTorque => Box::new(ComputedTorque {
                model,
                kp: jm(KP),
                kd: jm(KD),
            }),
            LawId::SlotineLi => Box::new(SlotineLi::with_adaptation(
                model,
                jm(KD),
                jm(LAMBDA),
                self.adaptation::<P>(),
                theta0,
            )),
            LawId::PdPlus => Box::new(PdPlus {
                model,
                kp: jm(KP),
                kd: jm(KD),
            }),
            LawId::ComputedTorquePid => Box::new(ComputedTorquePid::new(
                model,
                jm(KP),
                jm(KD),
                jm(KI),
                jv(INTEGRAL_LIMIT),
            )),
            LawId::ComputedTorqueFixedInertia => {
                let q_fixed = pad::<N>(c.fixed_inertia_q.as_deref().unwrap_or(&[]));
                Box::new(ComputedTorqueFixedInertia::new(model, jm(KP), jm(KD), q_fixed))
            }
            LawId::DesiredCompensation => Box::new(DesiredCompensation::new(
                model,
                jm(KP),
                jm(KV),
                jm(LAMBDA),
                c.scalar(KN),
                self.adaptation::<P>(),
                theta0,
            )),
            LawId::AdaptiveComputedTorque => Box::new(AdaptiveComputedTorque::new(
                model,
                jv(KP),
                jv(KD),
                jv(Q_POS),
                jv(Q_VEL),
                self.adaptation::<P>(),
                theta0,
                c.scalar(ACCEL_CUTOFF_HZ),
                c.scalar(MIN_INERTIA_EIG),
            )),
            LawId::AdaptiveInverseDynamics => Box::new(AdaptiveInverseDynamics::new(
                model,
                jv(KP),
                jv(KD),
                jv(Q_POS),
                jv(Q_VEL),
                self.adaptation::<P>(),
                theta0,
                c.scalar(ACCEL_CUTOFF_HZ),
            )),
            LawId::RobustInverseDynamics => Box::new(RobustInverseDynamics::new(
                model,
                jv(KP),
                jv(KD),
                jv(Q_POS),
                jv(Q_VEL),
                c.scalar(RHO),
                c.scalar(EPS),
            )),
            LawId::NeuralNetwork => {
                let (kv, lambda, f, kappa, kz) = (jm(KV), jm(LAMBDA), c.scalar(F_GAIN), c.scalar(KAPPA), c.scalar(KZ));
                let half = [c.scalar(RBF_HALF_WIDTH); NN_INPUT_BLOCKS];
                macro_rules! nn {
                    ($l:literal) => {{
                        let mut nn = NeuralNetwork::<N, $l>::new(
                            kv,
                            lambda,
                            f,
                            kappa,
                            kz,
                            RbfBasis::symmetric(half, c.rbf_width, true, c.seed, n),
                            n,
                        );
                        nn.gate = SaturationGate::new(c.on_saturation);
                        Box::new(nn)
                    }};
                }
                // The sizes of NN_HIDDEN, each compiled in (static sizes, no allocation per tick).
                match c.hidden {
                    8 => nn!(8),
                    16 => nn!(16),
                    32 => nn!(32),
                    _ => nn!(64),
                }
            }
            LawId::SlidingMode => {
                let pv = |k: Key| pad_params::<P>(c.get(k));
                let phi = c.scalar(PHI);
                let switching = match c.switching {
                    SwitchingForm::Parameter => Switching::Parameter {
                        alpha: pv(ALPHA),
                        phi: SVector::repeat(phi),
                    },
                    SwitchingForm::Joint => Switching::Joint {
                        k: pad::<N>(c.get(K_SWITCH)),
                        phi: VecN::repeat(phi),
                    },
                };
                let (rate, dead_zone) = (pv(SWITCHING_GAMMA), c.scalar(DEAD_ZONE));
                let adaptive = (rate.iter().any(|g| *g > 0.0)).then_some(AdaptiveGain { gamma: rate, dead_zone });
                let mut smc = SlidingMode::new(model, jm(KD), jm(LAMBDA), theta0, switching, adaptive);
                smc.gate = SaturationGate::new(c.on_saturation);
                Box::new(smc)
            }
            LawId::RobustPassivity => Box::new(RobustPassivity::new(
                model,
                jm(KD),
                jm(LAMBDA),
                theta0,
                c.scalar(RHO),
                c.scalar(EPS),
            )),
            LawId::RobustSaturation => Box::new(RobustSaturation::new(
                model,
                jm(KV),
                jm(LAMBDA),
                UncertaintyBound {
                    f0: c.scalar(F0),
                    mu2: c.scalar(MU2),
                    v_b: c.scalar(V_B),
                    f_b: c.scalar(F_B),
                },
                c.scalar(EPS),
            )),
            id => unreachable!("{} is a task-space law (built by build_task_law)", id.name()),
        }
    }

    /// Gamma and the drift protections of an adaptive law.
    pub fn adaptation<const P: usize>(&self) -> Adaptation<P> {
        let c = &self.controller;
        // Padded parameters get Gamma = 0: they never move.
        let mut a = Adaptation::plain(pad_params::<P>(c.get(GAMMA)));
        a.sigma = c.scalar(SIGMA);
        a.e_mod = c.scalar(E_MOD);
        a.dead_zone = c.scalar(DEAD_ZONE);
        if let Some((lo, hi)) = &c.bounds {
            a.lower = pad_params::<P>(lo);
            a.upper = pad_params::<P>(hi);
        }
        a.gate = SaturationGate::new(c.on_saturation);
        a
    }

    /// The true plant of this scenario: `truth` (the arm with the plant's parameters) from
    /// q0, q0' with the torque limits, RK4 substeps and conditions of `[plant]`/`[conditions]`.
    pub fn build_plant<const N: usize, const P: usize, M: ArmModel<N, P>>(&self, truth: M) -> Plant<N, P, M> {
        crate::plant::build_plant(&self.plant, &self.conditions, truth)
    }

    /// The plant conditions of this scenario for an N-DOF, P-parameter arm.
    pub fn build_conditions<const N: usize, const P: usize>(&self) -> Conditions<N, P> {
        crate::plant::build_conditions(&self.conditions)
    }

    pub fn build_trajectory<const N: usize>(&self) -> Trajectory<N> {
        let v = |x: &[f64]| pad::<N>(x);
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
            TrajectorySpec::RaisedCosine {
                amplitude,
                omega,
                offset,
            } => Trajectory::RaisedCosine {
                amplitude: v(amplitude),
                omega: v(omega),
                offset: v(offset),
            },
            TrajectorySpec::SquareAccel {
                amplitude,
                period,
                offset,
            } => Trajectory::SquareAccel {
                amplitude: v(amplitude),
                // Padded joints: amplitude 0 over any non-zero period.
                period: pad_with::<N>(period, 1.0),
                offset: v(offset),
            },
            TrajectorySpec::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => Trajectory::MinimumJerk {
                from: v(from),
                to: v(to),
                start: *start,
                duration: *duration,
            },
            TrajectorySpec::Line {
                from,
                to,
                start,
                duration,
            } => Trajectory::MinimumJerk {
                // Resolved at load (the task coordinates at the plant's start) when not given.
                from: v(from.as_deref().unwrap_or(to)),
                to: v(to),
                start: *start,
                duration: *duration,
            },
            TrajectorySpec::Circle {
                center,
                radius,
                omega,
                phase,
                axes,
                ramp,
            } => Trajectory::Circle {
                center: v(center),
                radius: *radius,
                omega: *omega,
                phase: *phase,
                axes: *axes,
                ramp: *ramp,
            },
            TrajectorySpec::Rectangle {
                center,
                size,
                blend,
                speed,
                axes,
                ramp,
            } => Trajectory::Rectangle {
                center: v(center),
                size: *size,
                blend: *blend,
                speed: *speed,
                axes: *axes,
                ramp: *ramp,
            },
            // Not started: the controller gives it the first valid state (`start_from`).
            TrajectorySpec::MoveTo { to, hold, duration, .. } => Trajectory::MoveTo {
                to: v(to),
                hold: *hold,
                duration: *duration,
                start: None,
            },
            TrajectorySpec::Table { samples, .. } => Trajectory::Table {
                samples: samples
                    .iter()
                    .map(|(t, q, qd, qdd)| {
                        (
                            *t,
                            Desired {
                                q: v(q),
                                qd: v(qd),
                                qdd: v(qdd),
                            },
                        )
                    })
                    .collect(),
            },
        }
    }
}

/// The task-space side: the controller's model seen in task space, the task-space law on it,
/// and the two as one joint-space law for the controller node ([`TaskSpace`]).
impl Scenario {
    /// The controller's law, in joint space or task space (built and checked at load, so an
    /// error here is a bug of the loader).
    pub fn controller_law(&self) -> Result<Box<dyn ControlLaw<MAX_DOF>>, String> {
        if !self.controller.law.is_task_space() {
            return Ok(self.build_law(self.controller_model()));
        }
        let task = self.task.as_ref().ok_or("a task-space law without [task]")?;
        let mut model = self.task_model(&self.controller.theta)?;
        let law = self.build_task_law(model.as_mut())?;
        let posture = task.posture.as_ref().map(|(q, kp, kd)| Posture {
            // Not given: the start pose.
            q: pad::<MAX_DOF>(if q.is_empty() { &self.plant.q0 } else { q }),
            kp: pad::<MAX_DOF>(kp),
            kd: pad::<MAX_DOF>(kd),
        });
        Ok(Box::new(TaskSpace::new(model, law, posture)))
    }

    /// The arm in task space at parameters `theta` (the controller's, or the plant's truth).
    pub fn task_model(&self, theta: &[f64]) -> Result<Box<dyn TaskModel>, String> {
        let task = self.task.as_ref().ok_or("the law works in joint space: no task")?;
        crate::task_arm::build(&self.arm, theta, task)
    }

    /// The task-space law of this scenario on `model` (the controller's).
    pub fn build_task_law(&self, model: &mut dyn TaskModel) -> Result<Box<dyn TaskLaw>, String> {
        let c = &self.controller;
        let tv = |k: Key| task_gains(c.get(k));
        let theta0 = pad_params::<MAX_PARAMS>(&c.theta);
        Ok(match c.law {
            LawId::TaskPd => Box::new(TaskPd::new(tv(T_KP), tv(T_KD))),
            LawId::TaskPdGravity => Box::new(TaskPdGravity::new(tv(T_KP), tv(T_KD))),
            LawId::TaskIdcPid => Box::new(TaskIdcPid::new(
                model,
                tv(T_KP),
                tv(T_KD),
                tv(T_KI),
                tv(T_INTEGRAL_LIMIT),
            )?),
            LawId::TaskApproxIdcRobust => {
                let inertia = self.approx_inertia(model)?;
                Box::new(TaskApproxIdcRobust::new(
                    tv(T_KP),
                    tv(T_KD),
                    tv(T_Q_POS),
                    tv(T_Q_VEL),
                    inertia,
                    pad::<MAX_TASK>(c.get(H_C)),
                    RobustBound::Constant(c.scalar(RHO)),
                    c.scalar(EPS),
                )?)
            }
            LawId::TaskPassivity => Box::new(TaskPassivity::new(tv(T_KD), tv(T_LAMBDA))),
            LawId::TaskRobustPassivity => Box::new(TaskRobustPassivity::new(
                model,
                tv(T_KD),
                tv(T_LAMBDA),
                theta0,
                c.scalar(RHO),
                c.scalar(EPS),
            )),
            LawId::TaskAdaptivePassivity => Box::new(TaskAdaptivePassivity::with_adaptation(
                model,
                tv(T_KD),
                tv(T_LAMBDA),
                self.adaptation::<MAX_PARAMS>(),
                theta0,
            )),
            LawId::TaskApproxIdcHinf => {
                let inertia = self.approx_inertia(model)?;
                let gamma = c.scalar(HINF_GAMMA);
                Box::new(TaskApproxIdcHinf::new(
                    model,
                    tv(T_Q_POS),
                    tv(T_Q_VEL),
                    tv(R_U),
                    (gamma > 0.0).then_some(gamma),
                    inertia,
                    pad::<MAX_TASK>(c.get(H_C)),
                )?)
            }
            LawId::TaskAdaptiveIdc => Box::new(TaskAdaptiveIdc::new(
                model,
                &pad::<MAX_DOF>(&self.plant.q0),
                tv(T_KP),
                tv(T_KD),
                tv(T_Q_POS),
                tv(T_Q_VEL),
                self.adaptation::<MAX_PARAMS>(),
                theta0,
                c.scalar(ACCEL_CUTOFF_HZ),
                c.scalar(MIN_INERTIA_EIG),
            )?),
            LawId::CartesianImpedance => {
                let (kt, kr) = (c.scalar(STIFFNESS_T), c.scalar(STIFFNESS_R));
                let k = TaskVec::from_column_slice(&[kt, kt, kt, kr, kr, kr]);
                Box::new(CartesianImpedance::new(
                    model,
                    Some(k),
                    None,
                    c.impedance_gravity,
                    None,
                )?)
            }
            id => return Err(format!("law {} works in joint space", id.name())),
        })
    }

    /// Approximate IDC's inertia: the model's M^_x(x), or source 003's fixed
    /// M^ = 2/(M_max + M_min) I with the bounds of eig(M_x^-1) over the trajectory's states.
    fn approx_inertia(&self, model: &mut dyn TaskModel) -> Result<ApproxInertia, String> {
        if !self.controller.fixed_task_inertia {
            return Ok(ApproxInertia::Full);
        }
        let samples: Vec<_> = self.task_samples(model)?.into_iter().map(|(_, q)| q).collect();
        let (m_min, m_max) = inverse_inertia_bounds(model, &samples)?;
        Ok(ApproxInertia::Fixed { m_min, m_max })
    }

    /// The desired task trajectory at `TASK_CHECKS_PER_S` instants, each with the joints that
    /// realise it: inverse kinematics continued from the plant's start pose (the branch the arm
    /// is in). Errors name the time and why (out of reach, near a singularity).
    pub fn task_samples(&self, model: &mut dyn TaskModel) -> Result<Vec<(f64, Joints)>, String> {
        let traj = self.build_trajectory::<MAX_DOF>();
        let steps = (self.duration_s * TASK_CHECKS_PER_S).ceil().clamp(1.0, 2000.0) as usize;
        let mut seed = pad::<MAX_DOF>(&self.plant.q0);
        let mut st = TaskState::default();
        let mut out = Vec::with_capacity(steps + 1);
        for k in 0..=steps {
            let t = self.duration_s * k as f64 / steps as f64;
            let d = task_desired(&traj.eval(t));
            if !(d.q.iter().chain(d.qd.iter()).chain(d.qdd.iter()).all(|v| v.is_finite())) {
                return Err(format!(
                    "the trajectory at t = {t:.3} s is not finite (x_d = {:?})",
                    self.task_coords(&d.q)
                ));
            }
            let q = model.inverse_kinematics(&d.q, &seed).map_err(|e| {
                format!(
                    "the trajectory at t = {t:.3} s, x_d = {:?}: {e}",
                    self.task_coords(&d.q)
                )
            })?;
            if let Err(s) = model.evaluate(&q, &Joints::zeros(), &mut st) {
                return Err(format!(
                    "the trajectory at t = {t:.3} s, x_d = {:?}, comes {} ({})",
                    self.task_coords(&d.q),
                    s.describe(),
                    match s {
                        Singularity::Type1 { measure, threshold } | Singularity::Type2 { measure, threshold } =>
                            format!("measure {measure:.3e} below {threshold:.3e}"),
                        Singularity::NoAssembly => "no assembly".into(),
                    }
                ));
            }
            out.push((t, q));
            seed = q;
        }
        Ok(out)
    }

    fn task_coords(&self, x: &TaskVec) -> Vec<f64> {
        let m = self.task.as_ref().map_or(0, |t| t.dim());
        x.as_slice()[..m].to_vec()
    }
}

/// How densely a task trajectory is checked (and sampled for the fixed inertia's bounds).
pub const TASK_CHECKS_PER_S: f64 = 50.0;

//! From a validated scenario to the core objects. Every arm runs as one model type ([`Arm`],
//! padded to MAX_DOF joints and MAX_PARAMS parameters), so each law is compiled once; the
//! builders stay generic over the sizes so the laws' own tests can use small ones. Joint
//! vectors are padded with zeros, gains with ones (see `arm_core::model::dynamic`).

use crate::{DisturbanceSpec, Scenario, SwitchingForm, TrajectorySpec};
use arm_core::conditions::{Conditions, Disturbance, MeasurementNoise, ParameterChange};
use arm_core::law::{
    diag, Adaptation, AdaptiveComputedTorque, AdaptiveGain, AdaptiveInverseDynamics, ComputedTorque,
    ComputedTorqueFixedInertia, ComputedTorquePid, ControlLaw, DesiredCompensation, LawId, NeuralNetwork, PdGravity,
    PdPlus, RbfBasis, RobustInverseDynamics, RobustPassivity, RobustSaturation, SaturationGate, SlidingMode, SlotineLi,
    Switching, UncertaintyBound, NN_INPUT_BLOCKS,
};
use arm_core::model::dynamic::pad_with;
use arm_core::model::{pad, pad_params, Arm, ArmModel, VecN};
use arm_core::rng::SplitMix64;
use arm_core::sim::Plant;
use arm_core::trajectory::{Desired, Trajectory};
use nalgebra::SVector;

impl Scenario {
    /// The plant's true model: the arm at `[plant] theta`.
    pub fn plant_model(&self) -> Arm {
        self.arm.model(&self.plant.theta)
    }

    /// The controller's model: the arm at `[controller] theta` (its parameters, nominal model
    /// or initial estimates).
    pub fn controller_model(&self) -> Arm {
        self.arm.model(&self.controller.theta)
    }

    /// The control law of this scenario on the controller's model.
    pub fn build_law<const N: usize, const P: usize, M: ArmModel<N, P>>(&self, model: M) -> Box<dyn ControlLaw<N>> {
        let c = &self.controller;
        let n = model.dof();
        // Gains pad with 1 (a padded joint sees no error, and no gain matrix turns singular).
        let jv = |k: &str| pad_with::<N>(c.get(k), 1.0);
        let jm = |k: &str| diag(&jv(k));
        let theta0 = pad_params::<P>(&c.theta);
        match c.law {
            LawId::PdGravity => Box::new(PdGravity {
                model,
                kp: jm("kp"),
                kd: jm("kd"),
            }),
            LawId::ComputedTorque => Box::new(ComputedTorque {
                model,
                kp: jm("kp"),
                kd: jm("kd"),
            }),
            LawId::SlotineLi => Box::new(SlotineLi::with_adaptation(
                model,
                jm("kd"),
                jm("lambda"),
                self.adaptation::<P>(),
                theta0,
            )),
            LawId::PdPlus => Box::new(PdPlus {
                model,
                kp: jm("kp"),
                kd: jm("kd"),
            }),
            LawId::ComputedTorquePid => Box::new(ComputedTorquePid::new(
                model,
                jm("kp"),
                jm("kd"),
                jm("ki"),
                jv("integral_limit"),
            )),
            LawId::ComputedTorqueFixedInertia => {
                let q_fixed = pad::<N>(c.fixed_inertia_q.as_deref().unwrap_or(&[]));
                Box::new(ComputedTorqueFixedInertia::new(model, jm("kp"), jm("kd"), q_fixed))
            }
            LawId::DesiredCompensation => Box::new(DesiredCompensation::new(
                model,
                jm("kp"),
                jm("kv"),
                jm("lambda"),
                c.scalar("kn"),
                self.adaptation::<P>(),
                theta0,
            )),
            LawId::AdaptiveComputedTorque => Box::new(AdaptiveComputedTorque::new(
                model,
                jv("kp"),
                jv("kd"),
                jv("q_pos"),
                jv("q_vel"),
                self.adaptation::<P>(),
                theta0,
                c.scalar("accel_cutoff_hz"),
                c.scalar("min_inertia_eig"),
            )),
            LawId::AdaptiveInverseDynamics => Box::new(AdaptiveInverseDynamics::new(
                model,
                jv("kp"),
                jv("kd"),
                jv("q_pos"),
                jv("q_vel"),
                self.adaptation::<P>(),
                theta0,
                c.scalar("accel_cutoff_hz"),
            )),
            LawId::RobustInverseDynamics => Box::new(RobustInverseDynamics::new(
                model,
                jv("kp"),
                jv("kd"),
                jv("q_pos"),
                jv("q_vel"),
                c.scalar("rho"),
                c.scalar("eps"),
            )),
            LawId::NeuralNetwork => {
                let (kv, lambda, f, kappa, kz) = (
                    jm("kv"),
                    jm("lambda"),
                    c.scalar("f_gain"),
                    c.scalar("kappa"),
                    c.scalar("kz"),
                );
                let half = [c.scalar("rbf_half_width"); NN_INPUT_BLOCKS];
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
                let pv = |k: &str| pad_params::<P>(c.get(k));
                let phi = c.scalar("phi");
                let switching = match c.switching {
                    SwitchingForm::Parameter => Switching::Parameter {
                        alpha: pv("alpha"),
                        phi: SVector::repeat(phi),
                    },
                    SwitchingForm::Joint => Switching::Joint {
                        k: pad::<N>(c.get("k_switch")),
                        phi: VecN::repeat(phi),
                    },
                };
                let rate = pv("switching_gamma");
                let adaptive = (rate.iter().any(|g| *g > 0.0)).then(|| AdaptiveGain {
                    gamma: rate,
                    dead_zone: c.scalar("dead_zone"),
                });
                let mut smc = SlidingMode::new(model, jm("kd"), jm("lambda"), theta0, switching, adaptive);
                smc.gate = SaturationGate::new(c.on_saturation);
                Box::new(smc)
            }
            LawId::RobustPassivity => Box::new(RobustPassivity::new(
                model,
                jm("kd"),
                jm("lambda"),
                theta0,
                c.scalar("rho"),
                c.scalar("eps"),
            )),
            LawId::RobustSaturation => Box::new(RobustSaturation::new(
                model,
                jm("kv"),
                jm("lambda"),
                UncertaintyBound {
                    f0: c.scalar("f0"),
                    mu2: c.scalar("mu2"),
                    v_b: c.scalar("v_b"),
                    f_b: c.scalar("f_b"),
                },
                c.scalar("eps"),
            )),
        }
    }

    /// Gamma and the drift protections of an adaptive law.
    pub fn adaptation<const P: usize>(&self) -> Adaptation<P> {
        let c = &self.controller;
        // Padded parameters get Gamma = 0: they never move.
        let mut a = Adaptation::plain(pad_params::<P>(c.get("gamma")));
        a.sigma = c.scalar("sigma");
        a.e_mod = c.scalar("e_mod");
        a.dead_zone = c.scalar("dead_zone");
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
        let v = |x: &[f64]| pad::<N>(x);
        let mut plant = Plant::new(
            truth,
            v(&self.plant.q0),
            v(&self.plant.qd0),
            pad_with::<N>(&self.plant.torque_limit, f64::INFINITY),
            self.plant.substeps,
        );
        plant.conditions = self.build_conditions::<N, P>();
        plant
    }

    /// The plant conditions of this scenario for an N-DOF, P-parameter arm.
    pub fn build_conditions<const N: usize, const P: usize>(&self) -> Conditions<N, P> {
        let c = &self.conditions;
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

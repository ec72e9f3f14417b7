//! The simulated plant shared by plant-sim-node and in-process simulations: the true model,
//! integrated with fixed-step RK4 under a zero-order-hold torque, saturated at the limits.

use crate::conditions::Conditions;
use crate::integrator::{rk4_hold, SingularInertia};
use crate::law::{ControlLaw, LawInput};
use crate::model::{ArmModel, VecN};
use crate::trajectory::Trajectory;

#[derive(Debug, Clone)]
pub struct Plant<const N: usize, const P: usize, M: ArmModel<N, P>> {
    pub model: M,
    pub q: VecN<N>,
    pub qd: VecN<N>,
    /// Symmetric torque limits |tau_i| <= limit_i (infinite = none).
    pub tau_limit: VecN<N>,
    pub substeps: u32,
    /// Noise, disturbance and parameter change (none by default).
    pub conditions: Conditions<N, P>,
    /// Simulated time integrated so far, s (the clock the conditions follow).
    pub t: f64,
}

/// What one plant step did to the commanded torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport<const N: usize> {
    /// The torque actually applied (after saturation).
    pub applied: VecN<N>,
    pub saturated: bool,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> Plant<N, P, M> {
    pub fn new(model: M, q0: VecN<N>, qd0: VecN<N>, tau_limit: VecN<N>, substeps: u32) -> Self {
        Self {
            model,
            q: q0,
            qd: qd0,
            tau_limit,
            substeps: substeps.max(1),
            conditions: Conditions::default(),
            t: 0.0,
        }
    }

    /// Saturate tau at the limits; report whether any joint was clipped.
    pub fn saturate(&self, tau: &VecN<N>) -> (VecN<N>, bool) {
        let mut out = *tau;
        let mut clipped = false;
        for i in 0..N {
            let l = self.tau_limit[i];
            if out[i] > l || out[i] < -l {
                out[i] = out[i].clamp(-l, l);
                clipped = true;
            }
        }
        (out, clipped)
    }

    /// Advance by `period` with `tau` held constant (zero-order hold), in `self.substeps` steps.
    pub fn step(&mut self, tau: &VecN<N>, period: f64) -> Result<StepReport<N>, SingularInertia> {
        self.step_with(tau, period, self.substeps)
    }

    /// Advance by `dt` with `tau` held constant, in `substeps` RK4 steps. The disturbance is
    /// evaluated at the start of the step and held over it; a parameter change takes effect at
    /// the first step that starts at or after its time.
    pub fn step_with(&mut self, tau: &VecN<N>, dt: f64, substeps: u32) -> Result<StepReport<N>, SingularInertia> {
        if let Some(change) = &self.conditions.change {
            if self.t >= change.at && self.model.theta() != change.theta {
                self.model.set_theta(&change.theta);
            }
        }
        let (applied, saturated) = self.saturate(tau);
        let tau_d = self
            .conditions
            .disturbance
            .as_mut()
            .map_or(VecN::<N>::zeros(), |d| d.at(self.t));
        (self.q, self.qd) = rk4_hold(&self.model, &self.q, &self.qd, &(applied - tau_d), dt, substeps)?;
        self.t += dt;
        Ok(StepReport { applied, saturated })
    }

    /// The state as a sensor reports it (with measurement noise, if configured).
    pub fn measured(&mut self) -> (VecN<N>, VecN<N>) {
        match self.conditions.noise.as_mut() {
            Some(n) => n.measure(&self.q, &self.qd),
            None => (self.q, self.qd),
        }
    }
}

/// One recorded tick of an in-process simulation.
#[derive(Debug, Clone, Copy)]
pub struct SimSample<const N: usize> {
    pub t: f64,
    /// True tracking error q - q_d (not the measured one).
    pub q_err: VecN<N>,
    pub tau: VecN<N>,
}

/// Run `law` against `plant` in lockstep at `rate_hz` for `duration` seconds, the same protocol
/// the two nodes follow across processes (state n -> torque n -> integrate -> state n+1).
pub fn simulate<const N: usize, const P: usize, M: ArmModel<N, P>>(
    plant: &mut Plant<N, P, M>,
    law: &mut dyn ControlLaw<N>,
    traj: &Trajectory<N>,
    rate_hz: f64,
    duration: f64,
    mut on_tick: impl FnMut(&SimSample<N>, &dyn ControlLaw<N>),
) -> Result<(), SingularInertia> {
    let dt = 1.0 / rate_hz;
    let ticks = (duration * rate_hz).round() as u64;
    for n in 0..=ticks {
        let t = n as f64 * dt;
        let (q, qd) = plant.measured();
        let input = LawInput {
            t,
            q,
            qd,
            desired: traj.eval(t),
        };
        let out = law.compute(&input, if n == 0 { 0.0 } else { dt });
        on_tick(
            &SimSample {
                t,
                q_err: plant.q - input.desired.q,
                tau: out.tau,
            },
            law,
        );
        plant.step(&out.tau, dt)?;
    }
    Ok(())
}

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

/// Why the plant could not advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimError {
    /// M(q) is not invertible at the current q.
    SingularInertia,
    /// q or q' became non-finite.
    Diverged,
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SimError::SingularInertia => "singular inertia matrix",
            SimError::Diverged => "state diverged (non-finite q or q')",
        })
    }
}

impl std::error::Error for SimError {}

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

    /// Advance over `dt_ns` of wall-clock time under `tau`, in RK4 steps no longer than
    /// `max_step_ns` (a plant on the wall clock integrates whatever interval passed). An empty
    /// interval only saturates `tau`. Fails on a singular inertia matrix or a non-finite state.
    pub fn advance_ns(&mut self, dt_ns: u64, tau: &VecN<N>, max_step_ns: u64) -> Result<StepReport<N>, SimError> {
        if dt_ns == 0 {
            let (applied, saturated) = self.saturate(tau);
            return Ok(StepReport { applied, saturated });
        }
        let steps = dt_ns.div_ceil(max_step_ns.max(1)).min(u32::MAX as u64) as u32;
        let r = self
            .step_with(tau, dt_ns as f64 * 1e-9, steps)
            .map_err(|_| SimError::SingularInertia)?;
        if !self.q.iter().chain(self.qd.iter()).all(|x| x.is_finite()) {
            return Err(SimError::Diverged);
        }
        Ok(r)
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
/// the two nodes follow across processes (state n -> torque n -> integrate -> state n+1). After
/// each step the law learns what the plant applied (`ControlLaw::saturated`: the plant's
/// `tau_limit` is the only limit here).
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
        let applied = plant.step(&out.tau, dt)?;
        law.saturated(&out.tau, &applied.applied, applied.saturated);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advance_ns_splits_the_interval_and_reports_divergence() {
        let link = crate::model::Link1::course();
        let lim = VecN::<1>::from_element(100.0);
        let mut a = Plant::new(link.clone(), VecN::<1>::from_element(0.5), VecN::<1>::zeros(), lim, 4);
        let mut b = a.clone();
        let tau = VecN::<1>::from_element(1.0);
        // 2.5 ms in steps of at most 0.25 ms: ten steps, as step_with with 10 substeps.
        a.advance_ns(2_500_000, &tau, 250_000).unwrap();
        b.step_with(&tau, 2.5e-3, 10).unwrap();
        assert_eq!((a.q, a.qd), (b.q, b.qd));
        // An empty interval moves nothing.
        let before = (a.q, a.qd);
        a.advance_ns(0, &tau, 250_000).unwrap();
        assert_eq!((a.q, a.qd), before);
        // A non-finite torque makes the state non-finite: reported, not returned as a state.
        let mut c = Plant::new(
            link,
            VecN::<1>::zeros(),
            VecN::<1>::zeros(),
            VecN::<1>::from_element(f64::INFINITY),
            1,
        );
        let err = c
            .advance_ns(1_000_000, &VecN::<1>::from_element(f64::NAN), 1_000_000)
            .unwrap_err();
        assert_eq!(err, SimError::Diverged);
    }
}

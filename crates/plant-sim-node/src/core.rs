//! The simulated plant without its ports: the integration step, the sensor reading, and the
//! lockstep protocol's state -> command -> step, one implementation for the node (over
//! iceoryx2, `run`) and the in-process engine (crates/engine).

use crate::run::PlantSummary;
use anyhow::{bail, Result};
use arm_core::model::{pad, Arm, ArmModel, VecN, MAX_DOF, MAX_PARAMS};
use arm_core::sim::Plant;
use bridge_kit::CommandCheck;
use msgs::{command_flags, pack, state_flags, JointState, TorqueCommand};
use scenario::PlantDescription;

/// The arm and what only the simulator counts.
pub struct PlantCore<const N: usize, const P: usize, M: ArmModel<N, P>> {
    pub plant: Plant<N, P, M>,
    /// The arm's joints, <= N (the rest is padding).
    pub dof: usize,
    pub period_s: f64,
    /// Steps and saturated steps; the ports' counts are added at the end.
    pub summary: PlantSummary,
}

/// Every arm as one model type, padded to MAX_DOF joints (`arm_core::model::dynamic`).
pub type ArmPlant = PlantCore<MAX_DOF, MAX_PARAMS, Arm>;
/// The lockstep cursor of an [`ArmPlant`].
pub type ArmLockstep = Lockstep<MAX_DOF>;

impl ArmPlant {
    /// The plant of a description, at its initial state.
    pub fn from_description(s: &PlantDescription) -> Self {
        let truth = s.plant_model();
        let dof = truth.dof();
        Self {
            plant: s.build_plant::<MAX_DOF, MAX_PARAMS, Arm>(truth),
            dof,
            period_s: s.period_s(),
            summary: PlantSummary::default(),
        }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> PlantCore<N, P, M> {
    /// The state as the sensors report it (with the scenario's measurement noise, if any).
    pub fn state(&mut self, seq: u64, stamp_ns: u64, flags: u32, applied: &VecN<N>) -> JointState {
        let (q, qd) = self.plant.measured();
        JointState {
            seq,
            stamp_ns,
            dof: self.dof as u32,
            flags: flags | state_flags::HAS_MEASURED_TORQUE,
            q: pack(q.as_slice()),
            qd: pack(qd.as_slice()),
            tau_measured: pack(applied.as_slice()),
        }
    }

    /// One period under `tau`: the torque applied (after saturation) and whether it saturated.
    pub fn step(&mut self, tau: &VecN<N>) -> Result<(VecN<N>, bool)> {
        let r = self
            .plant
            .step(tau, self.period_s)
            .map_err(|e| anyhow::anyhow!("integration failed at q = {:?}: {e}", self.plant.q.as_slice()))?;
        if !self.plant.q.iter().chain(self.plant.qd.iter()).all(|x| x.is_finite()) {
            bail!(
                "plant state diverged (non-finite q or q') after applying tau = {:?}",
                r.applied.as_slice()
            );
        }
        self.summary.steps += 1;
        self.summary.saturated_steps += u64::from(r.saturated);
        Ok((r.applied, r.saturated))
    }

    /// Lockstep state `n` (stamped n periods), flagged as the protocol says, and recorded in
    /// `check` as published: commands may answer it from now on.
    pub fn lockstep_state(&mut self, ls: &Lockstep<N>, n: u64, check: &mut CommandCheck) -> JointState {
        let mut flags = state_flags::LOCKSTEP;
        if ls.saturated {
            flags |= state_flags::TORQUE_SATURATED;
        }
        if ls.ticks == Some(n) {
            flags |= state_flags::END_OF_RUN;
        }
        let stamp = n * ls.period_ns;
        let state = self.state(n, stamp, flags, &ls.applied);
        check.published(n, stamp);
        state
    }

    /// A command answering the current lockstep state, if `check` accepts it: its torque and
    /// whether it is the controller's FINAL one. A rejection is counted in `check`.
    #[inline]
    pub fn accept(&self, check: &mut CommandCheck, c: &TorqueCommand) -> Option<(VecN<N>, bool)> {
        check
            .validate(c)
            .ok()
            .map(|_| (pad::<N>(&c.tau[..self.dof]), c.flags & command_flags::FINAL != 0))
    }

    /// Integrate one period under the accepted torque; the next state reports what it applied.
    pub fn lockstep_step(&mut self, ls: &mut Lockstep<N>, tau: &VecN<N>) -> Result<()> {
        (ls.applied, ls.saturated) = self.step(tau)?;
        Ok(())
    }
}

/// What a lockstep run carries from one state to the next.
pub struct Lockstep<const N: usize> {
    applied: VecN<N>,
    saturated: bool,
    /// The state flagged END_OF_RUN (none: until the controller's FINAL command).
    ticks: Option<u64>,
    period_ns: u64,
}

impl<const N: usize> Lockstep<N> {
    pub fn new(ticks: Option<u64>, period_ns: u64) -> Self {
        Self {
            applied: VecN::<N>::zeros(),
            saturated: false,
            ticks,
            period_ns,
        }
    }

    /// Whether the answer to state `n` ends the run (`final_`: it was flagged FINAL).
    #[inline]
    pub fn last(&self, n: u64, final_: bool) -> bool {
        self.ticks == Some(n) || (self.ticks.is_none() && final_)
    }
}

/// The lockstep run's length in states: the duration (the command line's, else the
/// description's) at the plant's rate; none: until the controller's FINAL command.
pub fn lockstep_ticks(s: &PlantDescription, duration: Option<f64>) -> Option<u64> {
    duration.or(s.duration_s).map(|d| (d * s.rate_hz).round() as u64)
}

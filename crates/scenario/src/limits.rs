//! Before anything moves: the start and the whole desired trajectory must lie within the arm's
//! own limits (a URDF's `<limit>`s). Otherwise the guard would trip mid-run, with the arm in
//! motion; a load error names the joint and the time. Tighter `[safety]` limits are the
//! scenario's own choice and are not checked here: a run that crosses them ends in the safe
//! state, which is what they are for (and what the safety tests do on purpose).

use crate::{Scenario, TrajectorySpec, Validator, R};
use arm_core::model::MAX_DOF;

/// Samples of the desired trajectory checked per second of run (at most one per period).
const CHECKS_PER_S: f64 = 1000.0;
/// At most this many samples, however long the run (a day-long soak is checked at 1 Hz, its
/// trajectories are periodic or end in a hold).
const MAX_CHECKS: f64 = 100_000.0;

impl Validator<'_> {
    /// `plant.q0` and q_d(t), q'_d(t) over the run within the arm's position and velocity
    /// limits.
    pub(crate) fn within_limits(&self, s: &Scenario) -> R<()> {
        let limits = s.arm.limits();
        let lo: Vec<f64> = limits.iter().map(|l| l.q_min).collect();
        let hi: Vec<f64> = limits.iter().map(|l| l.q_max).collect();
        let vmax: Vec<f64> = limits.iter().map(|l| l.qd_max).collect();
        if lo.iter().chain(&hi).chain(&vmax).all(|x| x.is_infinite()) {
            return Ok(());
        }
        let names = s.arm.joint_names();
        let joint = |j: usize| format!("joint {} ({})", j + 1, names[j]);
        for (j, q) in s.plant.q0.iter().enumerate() {
            if *q < lo[j] || *q > hi[j] {
                return self.err(
                    None,
                    "plant.q0",
                    format!(
                        "{} starts at {q}, outside [{}, {}] (the arm's limits)",
                        joint(j),
                        lo[j],
                        hi[j]
                    ),
                );
            }
        }
        if s.task.is_some() {
            // A task-space trajectory is checked through the joints that realise it
            // (`task_checks`).
            return Ok(());
        }
        let traj = s.build_trajectory::<MAX_DOF>();
        let steps = (s.duration_s * CHECKS_PER_S.min(s.rate_hz))
            .ceil()
            .clamp(1.0, MAX_CHECKS) as u64;
        for k in 0..=steps {
            let t = s.duration_s * k as f64 / steps as f64;
            let d = traj.eval(t);
            for j in 0..s.dof() {
                let (q, qd) = (d.q[j], d.qd[j]);
                if q < lo[j] || q > hi[j] {
                    return self.err(
                        None,
                        "trajectory",
                        format!(
                            "q_d of {} is {q:.4} at t = {t:.3} s, outside [{}, {}] (the arm's limits)",
                            joint(j),
                            lo[j],
                            hi[j]
                        ),
                    );
                }
                if qd.abs() > vmax[j] {
                    return self.err(
                        None,
                        "trajectory",
                        format!(
                            "q'_d of {} is {qd:.4} rad/s at t = {t:.3} s, above the arm's limit {}",
                            joint(j),
                            vmax[j]
                        ),
                    );
                }
            }
        }
        // A table is also checked at its own samples (between them it is interpolated).
        if let TrajectorySpec::Table { samples, .. } = &s.trajectory {
            for (t, q, _, _) in samples {
                for (j, q) in q.iter().enumerate() {
                    if *q < lo[j] || *q > hi[j] {
                        return self.err(
                            None,
                            "trajectory.file",
                            format!(
                                "q_d of {} is {q} at t = {t} s, outside [{}, {}]",
                                joint(j),
                                lo[j],
                                hi[j]
                            ),
                        );
                    }
                }
            }
        }
        Ok(())
    }
}

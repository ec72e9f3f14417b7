//! PD+ (Paden-Panja) tracking control:
//!   tau = M(q) q''_d + C(q,q') q'_d + F q'_d + g(q) - K_p q~ - K_d q~'.
//! The feedforward is the model's inverse dynamics with xi = q'_d, zeta = q''_d (no q'' and no
//! M^-1 needed). With an exact model, V = 1/2 q~'^T M q~' + 1/2 q~^T K_p q~ gives
//! V' = -q~'^T K_d q~' (skew-symmetry of M' - 2C), and the error -> 0 globally (Paden-Panja),
//! where PD + gravity only keeps a tracking error bounded. Reports s = q~' (no Lambda).

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN};

#[derive(Debug, Clone)]
pub struct PdPlus<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The controller's model (M^, C^, F^, g^ at its theta).
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for PdPlus<N, P, M> {
    fn id(&self) -> LawId {
        LawId::PdPlus
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        // M(q) q''_d + (C(q,q') + F) q'_d + g(q): C is evaluated at the measured q' and
        // multiplies the desired velocity.
        let ff = self.model.inverse_dynamics(&x.q, &x.qd, &x.desired.qd, &x.desired.qdd);
        let tau = ff - self.kp * e - self.kd * ed;
        LawOutput { tau, s: ed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::test_support::sin_cos_traj as sin_cos;
    use crate::law::{diag, PdGravity};
    use crate::model::{LewisArm, VecN};
    use crate::sim::{simulate, Plant};
    use crate::trajectory::Trajectory;

    /// Max |q~_i| over the last 20 % of a 1 kHz ZOH run on the true Lewis arm from rest at 0, one RK4
    /// step per tick (same numbers as 4 substeps to ~1e-11 here, 4x cheaper in debug).
    fn tail_max(law: &mut dyn ControlLaw<2>, traj: &Trajectory<2>, duration: f64) -> f64 {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            1,
        );
        let mut worst = 0.0f64;
        simulate(&mut plant, law, traj, 1000.0, duration, |s, _| {
            if s.t >= 0.8 * duration {
                worst = worst.max(s.q_err.amax());
            }
        })
        .unwrap();
        worst
    }

    #[test]
    fn pd_plus_exact_model_reaches_discrete_floor_pd_gravity_does_not() {
        let (kp, kd) = (diag(&VecN::<2>::repeat(100.0)), diag(&VecN::<2>::repeat(20.0)));
        let mut pdp = PdPlus {
            model: LewisArm::lecture(),
            kp,
            kd,
        };
        let pd_plus = tail_max(&mut pdp, &sin_cos(), 10.0);
        let mut pdg = PdGravity {
            model: LewisArm::lecture(),
            kp,
            kd,
        };
        let pd_gravity = tail_max(&mut pdg, &sin_cos(), 10.0);
        assert!(pd_plus < 1e-3, "PD+ tail max |q~| = {pd_plus}");
        assert!(pd_gravity > 10.0 * pd_plus, "PD+gravity {pd_gravity} vs PD+ {pd_plus}");
    }

    #[test]
    fn pd_plus_torque_is_feedforward_minus_pd() {
        // At zero error the torque is exactly the inverse dynamics along q_d; an error adds
        // exactly -K_p q~ - K_d q~' on top of the feedforward evaluated at the measured state.
        let m = LewisArm::lecture();
        let mut law = PdPlus {
            model: m.clone(),
            kp: diag(&VecN::<2>::new(100.0, 50.0)),
            kd: diag(&VecN::<2>::new(20.0, 10.0)),
        };
        let d = sin_cos().eval(0.4);
        let on = LawInput {
            t: 0.4,
            q: d.q,
            qd: d.qd,
            desired: d,
        };
        let tau = law.compute(&on, 0.0).tau;
        let ff = m.mass_matrix(&d.q) * d.qdd + m.coriolis(&d.q, &d.qd) * d.qd + m.gravity(&d.q);
        assert!((tau - ff).amax() < 1e-12, "{tau:?} vs {ff:?}");
        let (dq, dqd) = (VecN::<2>::new(0.01, -0.02), VecN::<2>::new(-0.3, 0.1));
        let off = LawInput {
            q: d.q + dq,
            qd: d.qd + dqd,
            ..on
        };
        let out = law.compute(&off, 0.0);
        let (q, qd) = (off.q, off.qd);
        let expect =
            m.mass_matrix(&q) * d.qdd + m.coriolis(&q, &qd) * d.qd + m.gravity(&q) - law.kp * dq - law.kd * dqd;
        assert!((out.tau - expect).amax() < 1e-12);
        assert!((out.s - dqd).amax() < 1e-15, "s = q~'");
        assert_eq!(law.id(), LawId::PdPlus);
    }
}

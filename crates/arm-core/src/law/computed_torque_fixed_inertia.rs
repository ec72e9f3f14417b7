//! Approximate computed torque with a fixed inertia matrix (parallel-manipulator notes):
//!   tau = M_c [q''_d - K_d q~' - K_p q~] + C^(q,q') q' + F^ q' + g^(q),   M_c = M^(q_fixed).
//! M_c is evaluated once, so the configuration-dependent inertia is not recomputed each cycle.
//! With exact C, F, g the error obeys q~'' + K_d q~' + K_p q~ = (M^-1(q) M_c - I) v with
//! v = q''_d - K_d q~' - K_p q~: it vanishes where M(q) = M_c and is only bounded elsewhere.

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};

#[derive(Debug, Clone)]
pub struct ComputedTorqueFixedInertia<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// Supplies C^, F^, g^ (and M_c at construction).
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
    /// The fixed inertia M_c.
    pub m_fixed: MatN<N>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ComputedTorqueFixedInertia<N, P, M> {
    /// M_c = M^(q_fixed), evaluated once here.
    pub fn new(model: M, kp: MatN<N>, kd: MatN<N>, q_fixed: VecN<N>) -> Self {
        let m_fixed = model.mass_matrix(&q_fixed);
        Self { model, kp, kd, m_fixed }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for ComputedTorqueFixedInertia<N, P, M> {
    fn id(&self) -> LawId {
        LawId::ComputedTorqueFixedInertia
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let v = x.desired.qdd - self.kd * ed - self.kp * e;
        let tau = self.m_fixed * v
            + (self.model.coriolis(&x.q, &x.qd) + self.model.friction()) * x.qd
            + self.model.gravity(&x.q);
        LawOutput { tau, s: ed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::test_support::sin_cos_traj as sin_cos;
    use crate::law::{diag, ComputedTorque, PdGravity};
    use crate::model::LewisArm;
    use crate::sim::{simulate, Plant};

    /// (max |q~| after the initial transient (t >= 2 s), max |q~| over the last 20 %) on the true
    /// Lewis arm, starting at rest at 0 (q_d(0) = (0, 1)); 1 kHz ZOH, one RK4 step per tick.
    fn errors(law: &mut dyn ControlLaw<2>, duration: f64) -> (f64, f64) {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            1,
        );
        let (mut all, mut tail) = (0.0f64, 0.0f64);
        simulate(&mut plant, law, &sin_cos(), 1000.0, duration, |s, _| {
            if s.t >= 2.0 {
                all = all.max(s.q_err.amax());
            }
            if s.t >= 0.8 * duration {
                tail = tail.max(s.q_err.amax());
            }
        })
        .unwrap();
        (all, tail)
    }

    #[test]
    fn fixed_inertia_is_mass_matrix_at_q_fixed_and_exact_there() {
        let m = LewisArm::lecture();
        let (kp, kd) = (diag(&VecN::<2>::repeat(100.0)), diag(&VecN::<2>::repeat(20.0)));
        let mut fixed = ComputedTorqueFixedInertia::new(m.clone(), kp, kd, VecN::zeros());
        assert_eq!(fixed.m_fixed, m.mass_matrix(&VecN::zeros()));
        // At q = q_fixed the law coincides with full computed torque.
        let mut full = ComputedTorque { model: m, kp, kd };
        let d = sin_cos().eval(0.3);
        let x = LawInput {
            t: 0.3,
            q: VecN::zeros(),
            qd: VecN::<2>::new(0.4, -0.2),
            desired: d,
        };
        let (a, b) = (fixed.compute(&x, 1e-3).tau, full.compute(&x, 1e-3).tau);
        assert!((a - b).amax() < 1e-12, "{a:?} vs {b:?}");
        assert_eq!(fixed.id(), LawId::ComputedTorqueFixedInertia);
    }

    #[test]
    fn fixed_inertia_error_is_bounded_and_between_computed_torque_and_pd_gravity() {
        let (kp, kd) = (diag(&VecN::<2>::repeat(100.0)), diag(&VecN::<2>::repeat(20.0)));
        let m = LewisArm::lecture();
        let (fixed_all, fixed) = errors(
            &mut ComputedTorqueFixedInertia::new(m.clone(), kp, kd, VecN::zeros()),
            10.0,
        );
        let (_, full) = errors(
            &mut ComputedTorque {
                model: m.clone(),
                kp,
                kd,
            },
            10.0,
        );
        let (_, pdg) = errors(&mut PdGravity { model: m, kp, kd }, 10.0);
        // Bounded: after the start-up transient it stays in a small neighbourhood of q_d (|q_d| = 1).
        assert!(fixed_all < 0.05, "max |q~| for t >= 2 s: {fixed_all}");
        // Ordering of the tail errors: exact CT < fixed-inertia CT << PD + gravity.
        assert!(fixed > 3.0 * full, "fixed {fixed} vs full computed torque {full}");
        assert!(pdg > 5.0 * fixed, "PD+gravity {pdg} vs fixed {fixed}");
    }
}

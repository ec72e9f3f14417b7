//! Robust inverse dynamics (source 003 sec. 6.1.4 eqs. (7)-(20); docs/EQUATIONS.md, "Robust
//! inverse dynamics"); source 004's robust saturation controller is `robust_saturation`:
//!
//!   tau = M0 (q''_d - K_d q~' - K_p q~ + da) + C0 q' + F0 q' + g0,   w = B^T P x,
//!   da  = -rho w / ||w||   if ||w|| > eps,   -(rho / eps) w   otherwise,
//!
//! with the fixed nominal model (M0, C0, F0, g0) and x = [q~; q~'], A^T P + P A = -Q. The error is
//! x' = A x + B (eta + da) with eta = (M^-1 M0 - I) a + M^-1 (N0 - N), a = v + da. If
//! ||eta|| <= rho (which needs ||M^-1 M0 - I|| <= alpha < 1, then rho >= gamma / (1 - alpha) with
//! gamma bounding the rest), V = x^T P x decreases outside a layer around w = 0 whose size scales
//! with eps: x is uniformly ultimately bounded and the bound shrinks with eps; eps -> 0 gives the
//! discontinuous unit-vector law (18), which chatters at the sampling rate.
//!
//! Source 003 eq. (20) prints the inner branch as -rho B^T P e; the continuous form used here
//! (and in source 004 and docs/EQUATIONS.md) is -(rho / eps) w, which matches the outer branch at
//! ||w|| = eps. rho is a constant here (the sources allow rho(e, t)). `s` reports q~'.

use super::{diag, ControlLaw, ErrorLyapunov, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};

#[derive(Debug, Clone)]
pub struct RobustInverseDynamics<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The fixed nominal model (M0, C0, F0, g0).
    pub nominal: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
    /// P of the error system for (K_p, K_d, Q).
    pub lyap: ErrorLyapunov<N>,
    /// Uncertainty bound rho >= ||eta|| (rad/s^2).
    pub rho: f64,
    /// Boundary-layer width on ||B^T P x|| (> 0).
    pub eps: f64,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> RobustInverseDynamics<N, P, M> {
    /// Diagonal gains `kp`, `kd` (> 0); Q = diag(`q_pos`, `q_vel`).
    pub fn new(nominal: M, kp: VecN<N>, kd: VecN<N>, q_pos: VecN<N>, q_vel: VecN<N>, rho: f64, eps: f64) -> Self {
        Self {
            nominal,
            kp: diag(&kp),
            kd: diag(&kd),
            lyap: ErrorLyapunov::solve(&kp, &kd, &q_pos, &q_vel),
            rho,
            eps,
        }
    }

    /// The robust term da for w = B^T P x.
    #[inline]
    pub fn robust_term(&self, w: &VecN<N>) -> VecN<N> {
        let n = w.norm();
        if n > self.eps {
            w * (-self.rho / n)
        } else {
            w * (-self.rho / self.eps)
        }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for RobustInverseDynamics<N, P, M> {
    fn id(&self) -> LawId {
        LawId::RobustInverseDynamics
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let da = self.robust_term(&self.lyap.bt_p_x(&e, &ed));
        let a = x.desired.qdd - self.kd * ed - self.kp * e + da;
        let tau = self.nominal.inverse_dynamics(&x.q, &x.qd, &x.qd, &a);
        LawOutput { tau, s: ed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::test_support::sin_cos_traj;
    use crate::law::ComputedTorque;
    use crate::model::LewisArm;
    use crate::sim::{simulate, Plant};

    const K: f64 = 1.5;

    fn nominal() -> LewisArm {
        let mut m = LewisArm::lecture();
        m.set_theta(&(m.theta() * K));
        m
    }

    /// rho from the theory for M0 = K M (every term of the Lewis arm is linear in the masses):
    /// eta = (K - 1)(a + M^-1 N), alpha = K - 1 = 0.5 < 1, so ||eta|| <= rho holds when
    /// rho >= (K - 1) / (1 - alpha) max ||v + M^-1 N|| = max ||q''_d + M^-1 N(q_d, q'_d)|| near the
    /// path; 20 % margin for the (small) tracking error.
    fn rho_from_bound() -> f64 {
        let (truth, traj) = (LewisArm::lecture(), sin_cos_traj());
        let alpha = K - 1.0;
        let worst = (0..630)
            .map(|k| {
                let d = traj.eval(k as f64 * 0.01);
                let n = truth.coriolis(&d.q, &d.qd) * d.qd + truth.gravity(&d.q);
                (d.qdd + truth.mass_matrix(&d.q).cholesky().unwrap().solve(&n)).norm()
            })
            .fold(0.0, f64::max);
        1.2 * alpha / (1.0 - alpha) * worst
    }

    /// Tail (last 20 %) max |q~| and total variation sum ||tau_k - tau_(k-1)||_1 over the tail.
    fn run(law: &mut dyn ControlLaw<2>, duration: f64) -> (f64, f64) {
        // Start on the path: only the model error drives the loop.
        let d0 = sin_cos_traj().eval(0.0);
        let mut plant = Plant::new(LewisArm::lecture(), d0.q, d0.qd, VecN::repeat(f64::INFINITY), 4);
        let (mut tail, mut tv, mut prev) = (0.0f64, 0.0f64, None::<VecN<2>>);
        simulate(&mut plant, law, &sin_cos_traj(), 1000.0, duration, |s, _| {
            if s.t >= 0.8 * duration {
                tail = tail.max(s.q_err.amax());
                if let Some(p) = prev {
                    tv += (s.tau - p).abs().sum();
                }
                prev = Some(s.tau);
            }
        })
        .unwrap();
        (tail, tv)
    }

    /// Kp = 100, Kd = 20 (critically damped, poles at -10), Q = diag(100 I, I):
    /// w = B^T P x = 0.05 (q~' + 10 q~).
    fn rid(rho: f64, eps: f64) -> RobustInverseDynamics<2, 2, LewisArm> {
        RobustInverseDynamics::new(
            nominal(),
            VecN::repeat(100.0),
            VecN::repeat(20.0),
            VecN::repeat(100.0),
            VecN::repeat(1.0),
            rho,
            eps,
        )
    }

    #[test]
    fn robust_term_is_continuous_and_bounded_by_rho() {
        let law = rid(10.0, 0.1);
        let inside = law.robust_term(&VecN::<2>::new(0.06, -0.08)); // ||w|| = 0.1 exactly
        let outside = law.robust_term(&VecN::<2>::new(0.0600001, -0.0800001));
        assert!((inside - outside).norm() < 1e-4 && (inside.norm() - 10.0).abs() < 1e-9);
        assert!((law.robust_term(&VecN::<2>::new(3.0, 4.0)).norm() - 10.0).abs() < 1e-12);
        assert_eq!(law.robust_term(&VecN::<2>::zeros()), VecN::<2>::zeros());
    }

    #[test]
    fn robust_id_bound_shrinks_with_eps_and_beats_computed_torque() {
        let rho = rho_from_bound();
        let mut ct = ComputedTorque {
            model: nominal(),
            kp: diag(&VecN::repeat(100.0)),
            kd: diag(&VecN::repeat(20.0)),
        };
        let (ct_tail, _) = run(&mut ct, 5.0);
        let (wide, _) = run(&mut rid(rho, 0.02), 5.0);
        let (narrow, _) = run(&mut rid(rho, 0.004), 5.0);
        eprintln!("RID rho {rho:.2}: tail eps=0.02 {wide:.3e}, eps=0.004 {narrow:.3e}, CT {ct_tail:.3e}");
        assert!(
            wide < 0.15 * ct_tail && narrow < 0.05 * ct_tail,
            "eps 0.02: {wide}, 0.004: {narrow}, CT {ct_tail}"
        );
        // The layer is 5x thinner; the tail error roughly scales with it.
        assert!(narrow < 0.35 * wide, "bound must shrink with eps: {narrow} vs {wide}");
    }

    #[test]
    fn robust_id_chatters_without_a_boundary_layer() {
        let rho = rho_from_bound();
        let (wide, tv_wide) = run(&mut rid(rho, 0.02), 3.0);
        let (tiny, tv_tiny) = run(&mut rid(rho, 1e-7), 3.0);
        eprintln!("RID chattering: eps=0.02 tail {wide:.3e} TV {tv_wide:.1}; eps=1e-7 tail {tiny:.3e} TV {tv_tiny:.1}");
        assert!(tv_tiny > 10.0 * tv_wide, "TV eps tiny {tv_tiny} vs wide {tv_wide}");
        // Still ultimately bounded (the unit-vector law is sampled, not unstable).
        assert!(tiny < 0.1, "tail {tiny}");
    }
}

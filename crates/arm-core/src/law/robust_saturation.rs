//! Robust saturation controller, the "robust PD" example (source 004, Lewis; docs/EQUATIONS.md,
//! "Robust saturation"), in the project's sign convention (Lewis's r = e' + Lambda e is -s):
//!
//!   tau = g^(q) - K_v s - v,   v = F(x) s / ||s||   if ||s|| >= eps,   F(x) s / eps   otherwise,
//!   F(x) = f_0 + mu_2 ||q''_r|| + v_B ||q'|| ||q'_r|| + f_B ||q'||,
//!
//! with q'_r = q'_d - Lambda q~, q''_r = q''_d - Lambda q~', s = q~' + Lambda q~. Source 004
//! writes tau = K_v r + G(q) - v with v = -F r / ||r||: the same law. f^ = g^(q) is the only model
//! term (Lewis's choice f^ = G(q)); the rest of Lewis's nonlinear robot function
//! f(x) = M q''_r + C q'_r + F_v q' + g is left to the robust term, and F(x) must bound
//! f~ = f - f^: mu_2 >= ||M(q)||, v_B ||q'|| >= ||C(q, q')||, f_B >= ||F_v|| and
//! f_0 >= ||g(q) - g^(q)|| (the source's bounding function P(x), its k_B and friction terms).
//!
//! Closed loop: M s' + C s = -K_v s - v - f~. With V = 1/2 s^T M s (M' - 2C skew):
//!   V' = -s^T K_v s - s^T v - s^T f~ <= -k ||s||^2 - s^T v + F ||s||,
//! so outside the layer V' <= -k ||s||^2, and inside it V' <= -k ||s||^2 + F ||s|| (1 - ||s|| / eps)
//! <= -k ||s||^2 + F eps / 4: s is uniformly ultimately bounded, V' < 0 once
//! ||s|| > eps F / (k eps + F) < eps. The robust term never exceeds F(x) in norm.
//!
//! Sampling: inside the layer v is the gain F / eps on s; at 1 kHz keep K_v + F / eps well below
//! about 2 M_min / dt, or the loop chatters as with eps = 0.

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};

/// The coefficients of the bounding function F(x) on ||f~||.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UncertaintyBound {
    /// Constant part f_0 (gravity-model error, Coulomb friction, disturbance).
    pub f0: f64,
    /// mu_2 >= sup_q ||M(q)||.
    pub mu2: f64,
    /// v_B with ||C(q, q')|| <= v_B ||q'||.
    pub v_b: f64,
    /// f_B >= ||F_v|| (viscous friction).
    pub f_b: f64,
}

impl UncertaintyBound {
    /// F(x) = f_0 + mu_2 ||q''_r|| + v_B ||q'|| ||q'_r|| + f_B ||q'||.
    #[inline]
    pub fn eval<const N: usize>(&self, qd: &VecN<N>, qr_d: &VecN<N>, qr_dd: &VecN<N>) -> f64 {
        let w = qd.norm();
        self.f0 + self.mu2 * qr_dd.norm() + self.v_b * w * qr_d.norm() + self.f_b * w
    }
}

#[derive(Debug, Clone)]
pub struct RobustSaturation<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The controller's model; only g^(q) is used.
    pub model: M,
    pub kv: MatN<N>,
    pub lambda: MatN<N>,
    pub bound: UncertaintyBound,
    /// Width of the saturation layer on ||s|| (0 = pure unit-vector switching).
    pub eps: f64,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> RobustSaturation<N, P, M> {
    pub fn new(model: M, kv: MatN<N>, lambda: MatN<N>, bound: UncertaintyBound, eps: f64) -> Self {
        Self {
            model,
            kv,
            lambda,
            bound,
            eps,
        }
    }

    /// The robust term v for s at the bound value `f`.
    #[inline]
    pub fn robust_term(&self, s: &VecN<N>, f: f64) -> VecN<N> {
        let n = s.norm();
        if n >= self.eps && n > 0.0 {
            s * (f / n)
        } else if self.eps > 0.0 {
            s * (f / self.eps)
        } else {
            VecN::zeros()
        }
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for RobustSaturation<N, P, M> {
    fn id(&self) -> LawId {
        LawId::RobustSaturation
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let s = ed + self.lambda * e;
        let qr_d = x.desired.qd - self.lambda * e;
        let qr_dd = x.desired.qdd - self.lambda * ed;
        let f = self.bound.eval(&x.qd, &qr_d, &qr_dd);
        let tau = self.model.gravity(&x.q) - self.kv * s - self.robust_term(&s, f);
        LawOutput { tau, s }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::diag;
    use crate::law::test_support::sin_cos_traj;
    use crate::model::LewisArm;
    use crate::sim::Plant;

    const DT: f64 = 1e-3;
    const KV: f64 = 20.0;
    const LAMBDA: f64 = 5.0;

    /// (min, max) eigenvalue of M(q) over all q and max ||C(q, q')||_2 / ||q'|| of the true
    /// Lewis arm, on a grid (both depend on q2 only; C is linear in q'); the upper bounds with
    /// 1 % margin for the grid.
    fn arm_bounds() -> (f64, f64, f64) {
        let m = LewisArm::lecture();
        let (mut lo, mut hi, mut vb) = (f64::INFINITY, 0.0f64, 0.0f64);
        for k in 0..=360 {
            let q = VecN::<2>::new(0.0, std::f64::consts::PI * (k as f64 / 180.0 - 1.0));
            let ev = m.mass_matrix(&q).symmetric_eigenvalues();
            (lo, hi) = (lo.min(ev.min()), hi.max(ev.max()));
            for j in 0..360 {
                let a = std::f64::consts::TAU * j as f64 / 360.0;
                let c = m.coriolis(&q, &VecN::<2>::new(a.cos(), a.sin()));
                vb = vb.max(c.singular_values().max());
            }
        }
        (lo, 1.01 * hi, 1.01 * vb)
    }

    /// max_q ||g(q) - g^(q)|| for g^ from `model`, on a grid.
    fn gravity_error(model: &LewisArm) -> f64 {
        let truth = LewisArm::lecture();
        let mut worst = 0.0f64;
        for i in 0..72 {
            for j in 0..72 {
                let q = VecN::<2>::new(i as f64, j as f64) * (std::f64::consts::TAU / 72.0);
                worst = worst.max((truth.gravity(&q) - model.gravity(&q)).norm());
            }
        }
        worst
    }

    fn law(model: LewisArm, bound: UncertaintyBound, eps: f64) -> RobustSaturation<2, 2, LewisArm> {
        RobustSaturation::new(
            model,
            diag(&VecN::<2>::repeat(KV)),
            diag(&VecN::<2>::repeat(LAMBDA)),
            bound,
            eps,
        )
    }

    /// The controller's model with masses x 1.5 (true (0.8, 2.3)).
    fn heavy() -> LewisArm {
        let mut m = LewisArm::lecture();
        m.set_theta(&(m.theta() * 1.5));
        m
    }

    /// Over t >= tail_from of a 1 kHz ZOH run on the true Lewis arm from rest at q = 0:
    /// (max |q~_i|, max ||s||, max of ||f~|| - F(x) over the whole run, torque total variation).
    fn run(law: &mut RobustSaturation<2, 2, LewisArm>, duration: f64, tail_from: f64) -> (f64, f64, f64, f64) {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            4,
        );
        let traj = sin_cos_traj();
        let (mut q_err, mut s_max, mut excess, mut tv) = (0.0f64, 0.0f64, f64::NEG_INFINITY, 0.0);
        let mut prev: Option<VecN<2>> = None;
        for n in 0..=(duration / DT).round() as u64 {
            let t = n as f64 * DT;
            let x = LawInput {
                t,
                q: plant.q,
                qd: plant.qd,
                desired: traj.eval(t),
            };
            let o = law.compute(&x, DT);
            // f~ = M q''_r + C q'_r + g - g^ at this state: F(x) must bound it.
            let (qr_d, qr_dd) = (x.desired.qd - x.q_err() * LAMBDA, x.desired.qdd - x.qd_err() * LAMBDA);
            let m = &plant.model;
            let f_tilde = m.mass_matrix(&x.q) * qr_dd + m.coriolis(&x.q, &x.qd) * qr_d + m.gravity(&x.q)
                - law.model.gravity(&x.q);
            excess = excess.max(f_tilde.norm() - law.bound.eval(&x.qd, &qr_d, &qr_dd));
            if t >= tail_from {
                q_err = q_err.max(x.q_err().amax());
                s_max = s_max.max(o.s.norm());
                if let Some(p) = prev {
                    tv += (o.tau - p).abs().sum();
                }
                prev = Some(o.tau);
            }
            plant.step(&o.tau, DT).unwrap();
        }
        (q_err, s_max, excess, tv)
    }

    #[test]
    fn formula_at_a_point_and_term_bounded_by_f() {
        let x = LawInput {
            t: 0.0,
            q: VecN::<2>::new(0.3, -0.7),
            qd: VecN::<2>::new(1.0, -2.0),
            desired: sin_cos_traj().eval(0.4),
        };
        let (e, ed) = (x.q_err(), x.qd_err());
        let s = ed + e * LAMBDA;
        let (qr_d, qr_dd) = (x.desired.qd - e * LAMBDA, x.desired.qdd - ed * LAMBDA);
        let b = UncertaintyBound {
            f0: 1.5,
            mu2: 2.0,
            v_b: 0.5,
            f_b: 0.25,
        };
        let f = 1.5 + 2.0 * qr_dd.norm() + 0.5 * x.qd.norm() * qr_d.norm() + 0.25 * x.qd.norm();
        assert!((b.eval(&x.qd, &qr_d, &qr_dd) - f).abs() < 1e-12);
        // ||s|| here is far outside eps = 0.1: v = F s / ||s||.
        let mut l = law(heavy(), b, 0.1);
        let o = l.compute(&x, 0.0);
        let expect = heavy().gravity(&x.q) - s * KV - s * (f / s.norm());
        assert!((o.tau - expect).norm() < 1e-9 && (o.s - s).norm() < 1e-15, "{o:?}");
        assert_eq!(l.id(), LawId::RobustSaturation);
        assert!(l.estimates().is_empty());
        // F = 0: PD on s plus gravity, no robust term.
        let o = law(heavy(), UncertaintyBound::default(), 0.1).compute(&x, 0.0);
        assert!((o.tau - (heavy().gravity(&x.q) - s * KV)).norm() < 1e-9);
        // ||v|| = F min(||s|| / eps, 1): continuous at the layer, never above F; v(0) = 0.
        let u = VecN::<2>::new(0.6, -0.8);
        for r in [10.0, 1.0, 0.1 + 1e-12, 0.1, 0.05, 0.0] {
            let v = l.robust_term(&(u * r), 7.0);
            let expect = u * (7.0 * (r / 0.1).min(1.0));
            assert!((v - expect).norm() < 1e-9 && v.norm() <= 7.0 + 1e-12, "r {r}: {v:?}");
        }
        assert_eq!(
            law(heavy(), b, 0.0).robust_term(&VecN::zeros(), 7.0),
            VecN::<2>::zeros()
        );
    }

    #[test]
    fn wrong_model_error_ends_in_the_ball_and_the_robust_term_beats_pd() {
        // Source 004's example (Lambda = 5, K_v = 20) on the Lewis arm, here with a gravity model
        // 50 % too heavy: F(x) from the arm's bounds with f_0 >= ||g - g^|| reaches about 45, so
        // eps = 0.5 keeps the layer gain K_v + F / eps below M_min / dt (eps = 0.1 chatters).
        let (m_min, m_max, v_b) = arm_bounds();
        let bound = UncertaintyBound {
            f0: 1.05 * gravity_error(&heavy()),
            mu2: m_max,
            v_b,
            f_b: 0.0,
        };
        let eps = 0.5;
        let (q_err, s_max, excess, tv) = run(&mut law(heavy(), bound, eps), 10.0, 5.0);
        assert!(excess <= 0.0, "F(x) does not bound ||f~|| (by {excess})");
        // V' < 0 for ||s|| > eps: the level set of V through the sphere ||s|| = eps bounds s, so
        // ||s|| -> <= eps sqrt(m_max / m_min) and |q~_i| -> <= that / lambda.
        let s_bound = eps * (m_max / m_min).sqrt();
        assert!(s_max <= s_bound, "tail ||s|| {s_max} > {s_bound}");
        assert!(q_err <= s_bound / LAMBDA, "tail |q~| {q_err} > {}", s_bound / LAMBDA);
        // Without the robust term (F = 0) the same loop is PD + wrong gravity: much worse, with
        // a smooth torque to compare the robust run's torque variation against.
        let (pd, _, _, tv_pd) = run(&mut law(heavy(), UncertaintyBound::default(), eps), 10.0, 5.0);
        assert!(pd > 5.0 * q_err, "F = 0: tail |q~| {pd} vs robust {q_err}");
        assert!(
            tv < 1.5 * tv_pd,
            "chattering: TV {tv} vs {tv_pd} without the robust term"
        );
        eprintln!(
            "tail |q~| {q_err:.3e} (bound {:.3e}), F = 0: {pd:.3e}; TV {tv:.1} vs {tv_pd:.1}",
            s_bound / LAMBDA
        );
    }

    #[test]
    fn ball_shrinks_with_eps() {
        // Exact gravity (the source's f^ = G(q)); the ultimate bound scales with eps. F(x) is
        // about 16 on this trajectory, so eps = 0.1 (the source's) is still below M_min / dt.
        let (_, m_max, v_b) = arm_bounds();
        let bound = UncertaintyBound {
            f0: 0.0,
            mu2: m_max,
            v_b,
            f_b: 0.0,
        };
        let (_, _, _, tv_pd) = run(
            &mut law(LewisArm::lecture(), UncertaintyBound::default(), 1.0),
            8.0,
            4.0,
        );
        let mut prev = f64::INFINITY;
        for eps in [1.0, 0.3, 0.1] {
            let (q_err, _, excess, tv) = run(&mut law(LewisArm::lecture(), bound, eps), 8.0, 4.0);
            assert!(excess <= 0.0, "eps {eps}: F(x) does not bound ||f~|| (by {excess})");
            assert!(
                q_err < 0.6 * prev,
                "eps {eps}: tail |q~| {q_err} not below 0.6 x {prev}"
            );
            assert!(tv < 1.5 * tv_pd, "eps {eps}: chattering, TV {tv} vs {tv_pd} for PD");
            eprintln!("eps {eps}: tail |q~| {q_err:.3e}, TV {tv:.1} (PD {tv_pd:.1})");
            prev = q_err;
        }
    }
}

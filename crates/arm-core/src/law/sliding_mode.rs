//! Variable-structure (sliding-mode) control on the Slotine-Li structure (source 000: "design a
//! variable structure control by using the controller structure of (*) without estimating the
//! parameters"; docs/EQUATIONS.md, "Variable structure / sliding mode").
//!
//! q~ = q - q_d, q'_r = q'_d - Lambda q~, q''_r = q''_d - Lambda q~', s = q~' + Lambda q~,
//! Y = Y(q, q', q'_r, q''_r) with Y theta = M q''_r + C q'_r + F q'_r + g, so that the plant obeys
//!   M s' + C s + F s = tau - Y theta.
//!
//! **Parameter form** (per-parameter switching, source 000 eqs. (2)-(5)), w = Y^T s:
//!   psi_i = theta0_i - alpha_i sgn(w_i),   tau = Y psi - K_D s.
//! With V = 1/2 s^T M s and M' - 2C skew,
//!   V' = -s^T (K_D + F) s + sum_i [w_i (theta0_i - theta_i) - alpha_i |w_i|] <= -s^T K_D s
//! whenever alpha_i >= |theta_i - theta0_i|. On s = 0 (sliding mode) q~' = -Lambda q~: n uncoupled
//! first-order systems that do not depend on the parameters. (Source 000 writes
//! psi_i = -alpha_i sgn(sum_j s_j Y_ji), i.e. theta0 = 0 and alpha_i >= |theta_i|.)
//!
//! **Boundary layer**: sgn(w_i) -> sat(w_i / phi_i) (phi_i = 0 keeps the pure sgn). Inside the
//! layer w_i (theta0_i - theta_i) - alpha_i w_i^2 / phi_i <= phi_i (theta_i - theta0_i)^2 / (4 alpha_i),
//! so V' <= -s^T K_D s + c with c = sum_i phi_i (theta_i - theta0_i)^2 / (4 alpha_i) <= sum_i phi_i alpha_i / 4,
//! and s is uniformly ultimately bounded: V -> <= c m_max / (2 k_D,min) (m_max = max eigenvalue of M).
//!
//! **Adaptive switching gains** (source 000, "estimating alpha^"): alpha^_i' = gamma_i |w_i| while
//! ||s|| > dead_zone, frozen inside. With V = 1/2 s^T M s + 1/2 sum_i (alpha*_i - alpha^_i)^2 / gamma_i
//! (alpha*_i >= |theta_i - theta0_i|), V' <= -s^T K_D s for the sgn law. With a boundary layer the
//! residual error inside the layer keeps |w_i| > 0 (as does noise), so without the dead zone the
//! gains ratchet up without bound; they only apply to the parameter form (`adaptive` is ignored
//! with [`Switching::Joint`]).
//!
//! **Joint-space form**: tau = Y theta0 - K_D s - K sat(s / Phi) per joint (Phi_i = 0: sgn).
//! With d = Y (theta0 - theta), each term s_i d_i - k_i s_i sat(s_i / Phi_i) is <= 0 outside the
//! layer when k_i >= |d_i| and <= k_i Phi_i / 4 inside, so again V' <= -s^T K_D s + c. With k_i
//! above |d_i| the error settles in the layer |s_i| <= Phi_i, and q~_i' + lambda_i q~_i = s_i then
//! gives |q~_i| -> <= Phi_i / lambda_i.
//!
//! **Sampling (1 kHz, zero-order hold)**: inside the layer the switching term is a linear gain on
//! s, K/Phi (joint form) or Y diag(alpha/phi) Y^T (parameter form), on top of K_D. The sampled loop
//! s_{k+1} ~ (I - dt M^-1 K_eff) s_k is well damped only while K_eff stays well below about
//! M_min / dt (M_min the smallest eigenvalue of M(q): about 0.15 kg m^2 on the Lewis arm at
//! q2 = 0, i.e. 150 N m s/rad at 1 kHz). A thinner layer chatters like sgn. Adaptive gains raise
//! alpha^/phi as they grow: size the dead zone so they stop well before that.

use super::{ControlLaw, LawId, LawInput, LawOutput, SaturationGate};
use crate::model::dynamic::intern;
use crate::model::{ArmModel, MatN, VecN};
use nalgebra::SVector;

/// Where the switching acts.
#[derive(Debug, Clone, PartialEq)]
pub enum Switching<const N: usize, const P: usize> {
    /// psi_i = theta0_i - alpha_i sat(w_i / phi_i), w = Y^T s; phi_i = 0 is the pure sgn.
    Parameter {
        alpha: SVector<f64, P>,
        phi: SVector<f64, P>,
    },
    /// -k_i sat(s_i / phi_i) added per joint to Y theta0 - K_D s; phi_i = 0 is the pure sgn.
    Joint { k: VecN<N>, phi: VecN<N> },
}

/// Adaptive switching gains alpha^_i' = gamma_i |w_i| while ||s|| > dead_zone.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveGain<const P: usize> {
    pub gamma: SVector<f64, P>,
    pub dead_zone: f64,
}

#[derive(Debug, Clone)]
pub struct SlidingMode<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// Supplies the regressor only.
    pub model: M,
    pub kd: MatN<N>,
    pub lambda: MatN<N>,
    /// Fixed nominal parameters.
    pub theta0: SVector<f64, P>,
    pub switching: Switching<N, P>,
    /// Adaptive switching gains (parameter form only).
    pub adaptive: Option<AdaptiveGain<P>>,
    /// Conditional integration of alpha^ under saturation: a clipped command keeps s large, and
    /// alpha^' = gamma |w| would ratchet the gains up for as long as it lasts.
    pub gate: SaturationGate,
    alpha_hat: SVector<f64, P>,
    /// alpha^ before this tick's step, if one was taken.
    alpha_before: Option<SVector<f64, P>>,
    names: Vec<&'static str>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> SlidingMode<N, P, M> {
    pub fn new(
        model: M,
        kd: MatN<N>,
        lambda: MatN<N>,
        theta0: SVector<f64, P>,
        switching: Switching<N, P>,
        adaptive: Option<AdaptiveGain<P>>,
    ) -> Self {
        let alpha_hat = match &switching {
            Switching::Parameter { alpha, .. } => *alpha,
            Switching::Joint { .. } => SVector::zeros(),
        };
        let names = model
            .param_names()
            .iter()
            .map(|n| intern(&format!("alpha_{n}")))
            .collect();
        Self {
            model,
            kd,
            lambda,
            theta0,
            switching,
            adaptive,
            gate: SaturationGate::default(),
            alpha_hat,
            alpha_before: None,
            names,
        }
    }

    /// The switching gains in use: alpha^ when adaptive, else the configured alpha (zeros for
    /// the joint form).
    pub fn alpha_hat(&self) -> SVector<f64, P> {
        match (&self.switching, &self.adaptive) {
            (Switching::Parameter { .. }, Some(_)) => self.alpha_hat,
            (Switching::Parameter { alpha, .. }, None) => *alpha,
            (Switching::Joint { .. }, _) => SVector::zeros(),
        }
    }

    fn adapts(&self) -> bool {
        self.adaptive.is_some() && matches!(self.switching, Switching::Parameter { .. })
    }
}

/// sat(x / phi), or sgn(x) (with sgn(0) = 0) for phi <= 0.
#[inline]
fn switch(x: f64, phi: f64) -> f64 {
    if phi > 0.0 {
        (x / phi).clamp(-1.0, 1.0)
    } else if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for SlidingMode<N, P, M> {
    fn id(&self) -> LawId {
        LawId::SlidingMode
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let qr_d = x.desired.qd - self.lambda * e;
        let qr_dd = x.desired.qdd - self.lambda * ed;
        let s = ed + self.lambda * e;
        let y = self.model.regressor(&x.q, &x.qd, &qr_d, &qr_dd);
        let tau = match &self.switching {
            Switching::Parameter { alpha, phi } => {
                let w = y.transpose() * s;
                let gains = match &self.adaptive {
                    Some(a) => {
                        // Explicit Euler over the real elapsed time, this sample's w first.
                        self.alpha_before = None;
                        if dt > 0.0 && s.norm() > a.dead_zone {
                            self.alpha_before = Some(self.alpha_hat);
                            for i in 0..P {
                                self.alpha_hat[i] += a.gamma[i] * w[i].abs() * dt;
                            }
                        }
                        self.alpha_hat
                    }
                    None => *alpha,
                };
                let mut psi = self.theta0;
                for i in 0..P {
                    psi[i] -= gains[i] * switch(w[i], phi[i]);
                }
                y * psi - self.kd * s
            }
            Switching::Joint { k, phi } => {
                let mut robust = VecN::<N>::zeros();
                for i in 0..N {
                    robust[i] = k[i] * switch(s[i], phi[i]);
                }
                y * self.theta0 - self.kd * s - robust
            }
        };
        LawOutput { tau, s }
    }
    fn estimates(&self) -> &[f64] {
        if self.adapts() {
            &self.alpha_hat.as_slice()[..self.model.n_params()]
        } else {
            &[]
        }
    }
    fn estimate_names(&self) -> &[&'static str] {
        if self.adapts() {
            &self.names
        } else {
            &[]
        }
    }
    fn saturated(&mut self, asked: &VecN<N>, applied: &VecN<N>, plant_saturated: bool) {
        if let Some(b) = self.alpha_before.take() {
            if self.gate.discard(asked.as_slice(), applied.as_slice(), plant_saturated) {
                self.alpha_hat = b;
            }
        }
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
    const KD: f64 = 20.0;
    const LAMBDA: f64 = 5.0;

    /// The controller's nominal parameters: masses x 0.5 (true (0.8, 2.3)).
    fn theta0() -> SVector<f64, 2> {
        LewisArm::lecture().theta() * 0.5
    }

    fn law(switching: Switching<2, 2>, adaptive: Option<AdaptiveGain<2>>) -> SlidingMode<2, 2, LewisArm> {
        SlidingMode::new(
            LewisArm::lecture(),
            diag(&VecN::<2>::repeat(KD)),
            diag(&VecN::<2>::repeat(LAMBDA)),
            theta0(),
            switching,
            adaptive,
        )
    }

    /// (min, max) eigenvalue of the Lewis arm's M(q) over all configurations (M depends on q2 only).
    fn inertia_bounds() -> (f64, f64) {
        let m = LewisArm::lecture();
        (0..=600).fold((f64::INFINITY, 0.0f64), |(lo, hi), k| {
            let ev = m
                .mass_matrix(&VecN::<2>::new(0.0, std::f64::consts::PI * (k as f64 / 300.0 - 1.0)))
                .symmetric_eigenvalues();
            (lo.min(ev.min()), hi.max(ev.max()))
        })
    }

    /// Statistics over t >= tail_from of a 1 kHz ZOH run on the true Lewis arm from rest at q = 0.
    #[derive(Debug, Default)]
    struct Tail {
        /// max |q~_i|
        q_err: VecN<2>,
        /// max |s_i|
        s: VecN<2>,
        /// max ||s||
        s_norm: f64,
        /// max V = 1/2 s^T M s
        v: f64,
        /// torque total variation sum_k |tau_k - tau_(k-1)|, summed over joints
        tv: f64,
    }

    fn run(
        law: &mut dyn ControlLaw<2>,
        duration: f64,
        tail_from: f64,
        mut each: impl FnMut(f64, &dyn ControlLaw<2>),
    ) -> Tail {
        let mut plant = Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            4,
        );
        let traj = sin_cos_traj();
        let mut out = Tail::default();
        let mut prev: Option<VecN<2>> = None;
        let ticks = (duration / DT).round() as u64;
        for n in 0..=ticks {
            let t = n as f64 * DT;
            let input = LawInput {
                t,
                q: plant.q,
                qd: plant.qd,
                desired: traj.eval(t),
            };
            let o = law.compute(&input, if n == 0 { 0.0 } else { DT });
            if t >= tail_from {
                out.q_err = out.q_err.zip_map(&input.q_err(), |a, b| a.max(b.abs()));
                out.s = out.s.zip_map(&o.s, |a, b| a.max(b.abs()));
                out.s_norm = out.s_norm.max(o.s.norm());
                out.v = out.v.max(0.5 * o.s.dot(&(plant.model.mass_matrix(&plant.q) * o.s)));
                if let Some(p) = prev {
                    out.tv += (o.tau - p).abs().sum();
                }
                prev = Some(o.tau);
            }
            each(t, law);
            plant.step(&o.tau, DT).unwrap();
        }
        out
    }

    /// c = sum_i phi_i (theta_i - theta0_i)^2 / (4 alpha_i): the most the layer can add to V'.
    fn layer_excess(alpha: &SVector<f64, 2>, phi: &SVector<f64, 2>) -> f64 {
        let d = LewisArm::lecture().theta() - theta0();
        (0..2).map(|i| phi[i] * d[i] * d[i] / (4.0 * alpha[i])).sum()
    }

    #[test]
    fn formula_at_a_point() {
        // Zero gains reduce both forms to Y theta0 - K_D s; a saturated parameter layer adds
        // -Y diag(alpha) sgn(Y^T s); sgn(0) = 0.
        let x = LawInput {
            t: 0.0,
            q: VecN::<2>::new(0.3, -0.7),
            qd: VecN::<2>::new(1.0, -2.0),
            desired: sin_cos_traj().eval(0.4),
        };
        let (e, ed) = (x.q_err(), x.qd_err());
        let s = ed + e * LAMBDA;
        let y = LewisArm::lecture().regressor(
            &x.q,
            &x.qd,
            &(x.desired.qd - e * LAMBDA),
            &(x.desired.qdd - ed * LAMBDA),
        );
        let base = y * theta0() - s * KD;
        let zero = SVector::<f64, 2>::zeros();
        for sw in [
            Switching::Parameter { alpha: zero, phi: zero },
            Switching::Joint { k: zero, phi: zero },
        ] {
            let o = law(sw, None).compute(&x, 0.0);
            assert!((o.tau - base).norm() < 1e-12 && (o.s - s).norm() < 1e-15, "{o:?}");
        }
        let alpha = SVector::<f64, 2>::new(0.3, 0.7);
        let w = y.transpose() * s;
        let sgn = w.map(|v| v.signum());
        let o = law(
            Switching::Parameter {
                alpha,
                phi: SVector::repeat(1e-9),
            },
            None,
        )
        .compute(&x, 0.0);
        assert!((o.tau - (base - y * alpha.component_mul(&sgn))).norm() < 1e-9);
        let k = VecN::<2>::new(3.0, 4.0);
        let o = law(Switching::Joint { k, phi: zero }, None).compute(&x, 0.0);
        assert!((o.tau - (base - k.component_mul(&s.map(|v| v.signum())))).norm() < 1e-12);
        assert_eq!(switch(0.0, 0.0), 0.0);
        assert_eq!(switch(0.5, 2.0), 0.25);
        // Estimates: only the adaptive parameter form reports alpha^.
        let l = law(Switching::Parameter { alpha, phi: zero }, None);
        assert!(l.estimates().is_empty() && l.estimate_names().is_empty());
        let ag = AdaptiveGain {
            gamma: SVector::repeat(1.0),
            dead_zone: 0.0,
        };
        let l = law(Switching::Parameter { alpha, phi: zero }, Some(ag.clone()));
        assert_eq!(l.estimates(), alpha.as_slice());
        assert_eq!(l.estimate_names(), &["alpha_m1", "alpha_m2"]);
        assert!(law(Switching::Joint { k, phi: zero }, Some(ag)).estimates().is_empty());
        assert_eq!(l.id(), LawId::SlidingMode);
    }

    #[test]
    fn parameter_switching_layer_bounds_error_and_sgn_chatters() {
        // alpha_i >= |theta_i - theta0_i| = (0.4, 1.15). Layer phi = 3: slope Y diag(alpha/phi) Y^T
        // stays below M_min/dt. Theory: V -> <= c m_max / (2 k_D), c = layer_excess.
        let alpha = SVector::<f64, 2>::new(0.6, 1.5);
        let phi = SVector::<f64, 2>::repeat(3.0);
        let (m_min, m_max) = inertia_bounds();
        let v_bound = layer_excess(&alpha, &phi) * m_max / (2.0 * KD);
        // ||s|| <= sqrt(2 V / m_min), and q~_i' + lambda q~_i = s_i gives |q~_i| -> <= ||s|| / lambda.
        let s_bound = (2.0 * v_bound / m_min).sqrt();
        let layer = run(&mut law(Switching::Parameter { alpha, phi }, None), 5.0, 3.0, |_, _| {});
        let sgn = run(
            &mut law(
                Switching::Parameter {
                    alpha,
                    phi: SVector::zeros(),
                },
                None,
            ),
            5.0,
            3.0,
            |_, _| {},
        );
        assert!(layer.v <= v_bound, "V tail {} > bound {v_bound}: {layer:?}", layer.v);
        assert!(layer.s_norm <= s_bound, "{layer:?} vs ||s|| bound {s_bound}");
        assert!(
            layer.q_err.amax() <= s_bound / LAMBDA,
            "{layer:?} vs |q~| bound {}",
            s_bound / LAMBDA
        );
        // Pure sgn: V' <= -s^T K_D s in continuous time, so it tracks tighter, but at 1 kHz it chatters.
        assert!(
            sgn.q_err.amax() < 0.2 * layer.q_err.amax(),
            "sgn {sgn:?} vs layer {layer:?}"
        );
        assert!(sgn.tv >= 5.0 * layer.tv, "TV sgn {} vs layer {}", sgn.tv, layer.tv);
    }

    #[test]
    fn joint_switching_layer_bounds_error_and_sgn_chatters() {
        // k = 30 exceeds |Y (theta0 - theta)| along this motion (about 25 N m); slope K/Phi = 60
        // is well below M_min/dt (about 150). Theory: |s_i| -> <= Phi_i, |q~_i| -> <= Phi_i / lambda_i.
        let k = VecN::<2>::repeat(30.0);
        let phi = VecN::<2>::repeat(0.5);
        let layer = run(&mut law(Switching::Joint { k, phi }, None), 5.0, 3.0, |_, _| {});
        let sgn = run(
            &mut law(Switching::Joint { k, phi: VecN::zeros() }, None),
            5.0,
            3.0,
            |_, _| {},
        );
        let none = run(
            &mut law(Switching::Joint { k: VecN::zeros(), phi }, None),
            5.0,
            3.0,
            |_, _| {},
        );
        for i in 0..2 {
            assert!(layer.s[i] <= phi[i], "joint {i}: |s| {layer:?} vs layer {phi:?}");
            assert!(
                layer.q_err[i] <= phi[i] / LAMBDA,
                "joint {i}: |q~| {layer:?} vs {}",
                phi[i] / LAMBDA
            );
        }
        // Without the switching term (Y theta0 - K_D s) the bound is violated: the test can fail.
        assert!(none.q_err.amax() > phi.amax() / LAMBDA, "no switching: {none:?}");
        assert!(sgn.tv >= 5.0 * layer.tv, "TV sgn {} vs layer {}", sgn.tv, layer.tv);
    }

    #[test]
    fn adaptive_switching_gains_grow_then_stop() {
        let alpha0 = SVector::<f64, 2>::repeat(0.05);
        let phi = SVector::<f64, 2>::repeat(3.0);
        let sw = Switching::Parameter { alpha: alpha0, phi };
        let dead_zone = 0.2;
        let adaptive = |dead_zone| {
            Some(AdaptiveGain {
                gamma: SVector::repeat(0.2),
                dead_zone,
            })
        };
        let (duration, tail_from, midway) = (6.0, 3.0, 4.5);
        let gains_at = |l: &mut SlidingMode<2, 2, LewisArm>| {
            let mut mid = SVector::<f64, 2>::zeros();
            let tail = run(l, duration, tail_from, |t, law| {
                if (t - midway).abs() < 0.5 * DT {
                    mid = SVector::from_column_slice(law.estimates());
                }
            });
            (tail, mid, l.alpha_hat())
        };
        let mut l = law(sw.clone(), adaptive(dead_zone));
        let (tail, mid, fin) = gains_at(&mut l);
        assert!(fin.min() > 10.0 * alpha0.max(), "gains did not grow: {fin:?}");
        assert!(
            (fin - mid).norm() <= 1e-3 * fin.norm(),
            "still growing: midway {mid:?}, final {fin:?}"
        );
        // Converged into the dead zone, and into the layer bound of the final gains.
        assert!(tail.s_norm <= dead_zone, "{tail:?}");
        let v_bound = layer_excess(&fin, &phi) * inertia_bounds().1 / (2.0 * KD);
        assert!(tail.v <= v_bound, "V tail {} > {v_bound}", tail.v);
        // Without the dead zone the residual error inside the layer keeps the gains ratcheting up.
        let mut l = law(sw, adaptive(0.0));
        let (_, mid0, fin0) = gains_at(&mut l);
        assert!(
            (fin0 - mid0).min() > 0.01 * fin0.min(),
            "no dead zone: midway {mid0:?}, final {fin0:?}"
        );
    }
}

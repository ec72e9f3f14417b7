//! Neural-network adaptive control (source 004, Lewis; docs/EQUATIONS.md, "Neural-network
//! adaptive"), in the project's sign convention q~ = q - q_d, s = q~' + Lambda q~ (Lewis's
//! r = e' + Lambda e is -s):
//!
//!   tau = W^^T phi(x) - K_v s - v,   v = k_z ||W^||_F s,
//!   W^' = -F phi(x) s^T - kappa F ||s|| W^        (kappa = 0: plain law; kappa > 0: e-modification).
//!
//! With M s' = -C s + tau - f(x), f(x) = M(q) q''_r + C(q, q') q'_r + F_v q' + g(q) (Lewis's
//! "nonlinear robot function"), the one-layer net W^^T phi approximates f; V = 1/2 s^T M s +
//! 1/2 tr(W~^T F^-1 W~) gives V' = -s^T (K_v + k_z ||W^||) s for the plain law and an ideal net.
//!
//! The net input is Lewis's x = [e; e'; q_d; q'_d; q''_d] (here with q~ = -e in place of e, which
//! only mirrors the centres): f depends on q, q', q'_r, q''_r, all functions of x, and x is
//! available without q''. The basis is a fixed layer of Gaussian RBFs over x with seeded random
//! centres (a grid is infeasible in 5 N dimensions), optionally with a constant bias unit.
//!
//! Robustifying term: Lewis's v = -K_z (||Z^||_F + Z_B) r becomes v = k_z (||W^||_F + Z_B) s here;
//! the Z_B part is a constant extra damping k_z Z_B s, folded into K_v, so only k_z ||W^||_F s is
//! kept (k_z = 0 turns it off).
//!
//! Tuning (Lewis arm, lecture gains, 1 kHz): along one trajectory the RBF features are strongly
//! collinear, so only a few directions of W^ are excited; f_gain = 50 learns them in a few
//! periods, f_gain >= 100 made the loop diverge from q(0) = 0 in simulation. e-modification has to
//! be gentle (its leakage rate is kappa f_gain ||s||, and ||W^|| ends up of order ||phi|| / kappa):
//! kappa = 0.003 bounded the weights and kept tracking, kappa = 0.1 already undid the learning.
//!
//! The weights are integrated by explicit Euler over the real `dt` of each tick, with this tick's
//! phi and s first (as in Slotine-Li). `compute` does not allocate: everything is fixed-size.

use super::{ControlLaw, LawId, LawInput, LawOutput, SaturationGate};
use crate::model::{MatN, VecN};
use crate::rng::SplitMix64;
use nalgebra::{SMatrix, SVector};

/// Number of N-vectors stacked in the net input x = [q~; q~'; q_d; q'_d; q''_d].
pub const NN_INPUT_BLOCKS: usize = 5;

/// The net input x as an N x 5 matrix; column b is block b of [q~; q~'; q_d; q'_d; q''_d].
pub type NnInput<const N: usize> = SMatrix<f64, N, NN_INPUT_BLOCKS>;

/// Names of the per-joint weight norms, for up to 7 joints.
const W_NORM_NAMES: [&str; 7] = [
    "W_norm_1", "W_norm_2", "W_norm_3", "W_norm_4", "W_norm_5", "W_norm_6", "W_norm_7",
];

/// L Gaussian radial basis functions phi_k(x) = exp(-||x - c_k||^2 / (2 sigma^2)) over the net
/// input x; with `bias`, the last unit is the constant 1 instead (L - 1 Gaussians).
#[derive(Debug, Clone, PartialEq)]
pub struct RbfBasis<const N: usize, const L: usize> {
    /// Centre c_k of unit k, in the layout of [`NnInput`].
    pub centers: [NnInput<N>; L],
    /// Common width sigma > 0.
    pub sigma: f64,
    /// Whether unit L - 1 is the constant 1.
    pub bias: bool,
}

impl<const N: usize, const L: usize> RbfBasis<N, L> {
    /// Centres drawn uniformly in the box lo <= c <= hi (per block and joint, in the layout of
    /// [`NnInput`]) by SplitMix64 from `seed`, so the same arguments give the same basis.
    /// Only the first `dof` rows are drawn (in the same order for any N); the rows of padded
    /// joints are 0, where their input always is, so padding does not change phi.
    pub fn new(lo: NnInput<N>, hi: NnInput<N>, sigma: f64, bias: bool, seed: u64, dof: usize) -> Self {
        assert!(sigma > 0.0, "RBF width must be positive");
        let mut rng = SplitMix64::new(seed);
        let centers = core::array::from_fn(|_| {
            NnInput::<N>::from_fn(|i, b| {
                if i < dof {
                    rng.uniform(lo[(i, b)], hi[(i, b)])
                } else {
                    0.0
                }
            })
        });
        Self { centers, sigma, bias }
    }

    /// Same box for every joint: block b of the centre in [-half_width[b], half_width[b]].
    pub fn symmetric(half_width: [f64; NN_INPUT_BLOCKS], sigma: f64, bias: bool, seed: u64, dof: usize) -> Self {
        let hi = NnInput::<N>::from_fn(|_, b| half_width[b]);
        Self::new(-hi, hi, sigma, bias, seed, dof)
    }

    /// The net input x = [q~; q~'; q_d; q'_d; q''_d] of one tick.
    pub fn input(x: &LawInput<N>) -> NnInput<N> {
        NnInput::<N>::from_columns(&[x.q_err(), x.qd_err(), x.desired.q, x.desired.qd, x.desired.qdd])
    }

    /// phi(x).
    pub fn eval(&self, x: &NnInput<N>) -> SVector<f64, L> {
        let k = -0.5 / (self.sigma * self.sigma);
        let gaussians = if self.bias { L.saturating_sub(1) } else { L };
        let mut phi = SVector::<f64, L>::zeros();
        let x = x.as_slice();
        for (p, c) in phi.as_mut_slice().iter_mut().zip(self.centers.iter()).take(gaussians) {
            let mut d2 = 0.0;
            for (a, b) in x.iter().zip(c.as_slice()) {
                d2 += (a - b) * (a - b);
            }
            *p = (k * d2).exp();
        }
        if self.bias && L > 0 {
            phi[L - 1] = 1.0;
        }
        phi
    }
}

/// One-layer NN adaptive controller with L basis units; W^(0) = 0.
#[derive(Debug, Clone)]
pub struct NeuralNetwork<const N: usize, const L: usize> {
    pub kv: MatN<N>,
    pub lambda: MatN<N>,
    /// Weight-tuning gain, F = f_gain I (0 freezes W^, leaving the PD part K_v s).
    pub f_gain: f64,
    /// e-modification gain (0 = plain law).
    pub kappa: f64,
    /// Robustifying-term gain k_z in v = k_z ||W^||_F s (0 = off).
    pub kz: f64,
    pub basis: RbfBasis<N, L>,
    /// Conditional integration of W^ under saturation (the gradient phi s^T integrates a clipped
    /// s just like a parameter estimate; the e-modification leak is held with it).
    pub gate: SaturationGate,
    /// W^, L x N: tau_j gets column j of W^ dotted with phi.
    w: SMatrix<f64, L, N>,
    /// W^ before this tick's step, if one was taken.
    w_before: Option<SMatrix<f64, L, N>>,
    /// Frobenius norm of each column of W^ (the `estimates`: the first `dof`).
    w_norms: [f64; N],
    /// Joints in use (the rest is padding).
    dof: usize,
}

impl<const N: usize, const L: usize> NeuralNetwork<N, L> {
    /// `dof` joints in use, the rest padding (see `model::dynamic`).
    pub fn new(
        kv: MatN<N>,
        lambda: MatN<N>,
        f_gain: f64,
        kappa: f64,
        kz: f64,
        basis: RbfBasis<N, L>,
        dof: usize,
    ) -> Self {
        assert!(
            dof <= N.min(W_NORM_NAMES.len()),
            "estimate names exist for up to 7 joints"
        );
        Self {
            kv,
            lambda,
            f_gain,
            kappa,
            kz,
            basis,
            gate: SaturationGate::default(),
            w: SMatrix::zeros(),
            w_before: None,
            w_norms: [0.0; N],
            dof,
        }
    }

    /// W^ (L x N).
    pub fn weights(&self) -> &SMatrix<f64, L, N> {
        &self.w
    }

    /// ||W^||_F.
    pub fn weight_norm(&self) -> f64 {
        self.w.norm()
    }

    /// Back to W^ = 0.
    pub fn reset_weights(&mut self) {
        self.w.fill(0.0);
        self.w_before = None;
        self.w_norms = [0.0; N];
    }
}

impl<const N: usize, const L: usize> ControlLaw<N> for NeuralNetwork<N, L> {
    fn id(&self) -> LawId {
        LawId::NeuralNetwork
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let s: VecN<N> = x.qd_err() + self.lambda * x.q_err();
        let phi = self.basis.eval(&RbfBasis::<N, L>::input(x));
        self.w_before = None;
        if dt > 0.0 && self.f_gain != 0.0 {
            self.w_before = Some(self.w);
            // W^ += dt F (-phi s^T - kappa ||s|| W^), explicit Euler over the real elapsed time.
            let leak = 1.0 - dt * self.f_gain * self.kappa * s.norm();
            let step = dt * self.f_gain;
            let phi = phi.as_slice();
            // Column-major storage: column j (joint j) is w[j L .. (j + 1) L].
            for (wj, sj) in self.w.as_mut_slice().chunks_exact_mut(L).zip(s.iter()) {
                for (w, p) in wj.iter_mut().zip(phi) {
                    *w = leak * *w - step * p * sj;
                }
            }
        }
        for (n, wj) in self.w_norms.iter_mut().zip(self.w.as_slice().chunks_exact(L)) {
            *n = wj.iter().map(|w| w * w).sum::<f64>().sqrt();
        }
        let w_norm = self.w_norms.iter().map(|n| n * n).sum::<f64>().sqrt();
        let tau = self.w.tr_mul(&phi) - self.kv * s - s * (self.kz * w_norm);
        LawOutput { tau, s }
    }
    fn estimates(&self) -> &[f64] {
        &self.w_norms[..self.dof]
    }
    fn estimate_names(&self) -> &[&'static str] {
        &W_NORM_NAMES[..self.dof]
    }
    fn saturated(&mut self, asked: &VecN<N>, applied: &VecN<N>, plant_saturated: bool) {
        if let Some(b) = self.w_before.take() {
            if self.gate.discard(asked.as_slice(), applied.as_slice(), plant_saturated) {
                self.w = b;
                for (n, wj) in self.w_norms.iter_mut().zip(self.w.as_slice().chunks_exact(L)) {
                    *n = wj.iter().map(|w| w * w).sum::<f64>().sqrt();
                }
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
    use crate::rng::SplitMix64;
    use crate::sim::{simulate, Plant};

    /// 63 Gaussians + bias over x in R^10 (2 joints x 5 blocks).
    const L: usize = 64;
    const SIGMA: f64 = 1.5;
    const F_GAIN: f64 = 50.0;

    /// The true arm, starting at rest at q = 0 (q~(0) = (0, -1), q~'(0) = (-1, 0)). One RK4 step
    /// per 1 ms tick is far inside the discrete-time floor here and keeps the debug tests fast.
    fn lewis_plant() -> Plant<2, 2, LewisArm> {
        Plant::new(
            LewisArm::lecture(),
            VecN::zeros(),
            VecN::zeros(),
            VecN::repeat(f64::INFINITY),
            1,
        )
    }

    /// Centres uniform in [-1, 1] on every coordinate of x: the range q_d, q'_d, q''_d of the test
    /// trajectory and of the initial errors.
    fn basis() -> RbfBasis<2, L> {
        RbfBasis::symmetric([1.0; NN_INPUT_BLOCKS], SIGMA, true, 1, 2)
    }

    /// Lecture gains K_v = 20 I, Lambda = 5 I; no model of the arm anywhere.
    fn nn(f_gain: f64, kappa: f64, kz: f64) -> NeuralNetwork<2, L> {
        NeuralNetwork::new(
            diag(&VecN::<2>::repeat(20.0)),
            diag(&VecN::<2>::repeat(5.0)),
            f_gain,
            kappa,
            kz,
            basis(),
            2,
        )
    }

    /// Max |q~_i| over the last 20 % of a 1 kHz ZOH run.
    fn tail_max(law: &mut dyn ControlLaw<2>, duration: f64) -> f64 {
        let mut worst = 0.0f64;
        simulate(&mut lewis_plant(), law, &sin_cos_traj(), 1000.0, duration, |s, _| {
            if s.t >= 0.8 * duration {
                worst = worst.max(s.q_err.amax());
            }
        })
        .unwrap();
        worst
    }

    /// Standard normal sample (Box-Muller on SplitMix64).
    fn gauss(rng: &mut SplitMix64) -> f64 {
        let (u1, u2) = (rng.unit().max(1e-300), rng.unit());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// 1 kHz loop with white noise of std `noise` on the measured q'; returns ||W^||_F at the
    /// middle and at the end, and the max |q~| over the last 20 %.
    fn noisy_run(law: &mut NeuralNetwork<2, L>, duration: f64, noise: f64) -> (f64, f64, f64) {
        let (mut plant, traj, dt) = (lewis_plant(), sin_cos_traj(), 1e-3);
        let mut rng = SplitMix64::new(17);
        let ticks = (duration / dt).round() as u64;
        let (mut mid, mut tail) = (0.0, 0.0f64);
        for n in 0..=ticks {
            let t = n as f64 * dt;
            let qd = plant.qd + VecN::<2>::new(noise * gauss(&mut rng), noise * gauss(&mut rng));
            let input = LawInput {
                t,
                q: plant.q,
                qd,
                desired: traj.eval(t),
            };
            let out = law.compute(&input, if n == 0 { 0.0 } else { dt });
            if n == ticks / 2 {
                mid = law.weight_norm();
            }
            if t >= 0.8 * duration {
                tail = tail.max(input.q_err().amax());
            }
            plant.step(&out.tau, dt).unwrap();
        }
        (mid, law.weight_norm(), tail)
    }

    #[test]
    fn basis_is_reproducible_and_bounded() {
        let a = basis();
        assert_eq!(a, basis());
        assert_ne!(
            a,
            RbfBasis::<2, L>::symmetric([1.0; NN_INPUT_BLOCKS], SIGMA, true, 2, 2)
        );
        assert!(a.centers.iter().all(|c| c.amax() <= 1.0));
        let x = NnInput::<2>::from_fn(|i, b| 0.1 * (i + b) as f64);
        let phi = a.eval(&x);
        assert!(phi.iter().all(|p| *p > 0.0 && *p <= 1.0));
        assert_eq!(phi[L - 1], 1.0);
        assert!((a.eval(&a.centers[3])[3] - 1.0).abs() < 1e-15);
        let d2 = (x - a.centers[0]).norm_squared();
        assert!((phi[0] - (-d2 / (2.0 * SIGMA * SIGMA)).exp()).abs() < 1e-15);
    }

    #[test]
    fn one_tick_is_the_euler_step_of_the_law() {
        let mut law = nn(F_GAIN, 0.2, 0.5);
        let desired = sin_cos_traj().eval(0.3);
        let input = LawInput {
            t: 0.3,
            q: desired.q + VecN::<2>::new(0.1, -0.2),
            qd: desired.qd + VecN::<2>::new(-0.3, 0.05),
            desired,
        };
        let (dt, kv, lambda) = (1e-3, 20.0, 5.0);
        let s = input.qd_err() + input.q_err() * lambda;
        let phi = law.basis.eval(&RbfBasis::<2, L>::input(&input));
        // First tick (dt = 0): no update, W^ = 0, tau is the PD part only.
        let out = law.compute(&input, 0.0);
        assert_eq!(law.weight_norm(), 0.0);
        assert!((out.tau + s * kv).amax() < 1e-12 && (out.s - s).amax() < 1e-15);
        // W^1 = -dt F phi s^T (leak acts on W^0 = 0).
        let out = law.compute(&input, dt);
        let w1 = -(phi * s.transpose()) * (dt * F_GAIN);
        assert!((law.weights() - w1).amax() < 1e-15);
        let tau = w1.transpose() * phi - s * kv - s * (0.5 * w1.norm());
        assert!((out.tau - tau).amax() < 1e-12, "{:?} vs {tau:?}", out.tau);
        // e-modification: W^2 = W^1 + dt F (-phi s^T - kappa ||s|| W^1).
        law.compute(&input, dt);
        let w2 = w1 + (-(phi * s.transpose()) - w1 * (0.2 * s.norm())) * (dt * F_GAIN);
        assert!((law.weights() - w2).amax() < 1e-14);
        let est = law.estimates();
        assert_eq!(law.estimate_names(), ["W_norm_1", "W_norm_2"]);
        assert!((est[0] - w2.column(0).norm()).abs() < 1e-14 && (est[1] - w2.column(1).norm()).abs() < 1e-14);
        assert_eq!(law.id(), LawId::NeuralNetwork);
        law.reset_weights();
        assert_eq!(law.weight_norm(), 0.0);
    }

    #[test]
    fn nn_tracks_far_better_than_its_pd_part() {
        // Same K_v, Lambda; f_gain = 0 freezes W^ = 0, leaving tau = -K_v s.
        let dur = 20.0;
        let pd = tail_max(&mut nn(0.0, 0.0, 0.0), dur);
        let mut law = nn(F_GAIN, 0.0, 0.0);
        let net = tail_max(&mut law, dur);
        eprintln!(
            "tail max |q~|: PD {pd:.3e}, NN {net:.3e} (x{:.0}); ||W^|| {:.1}",
            pd / net,
            law.weight_norm()
        );
        assert!(pd > 0.3, "PD alone should leave a large error: {pd}");
        assert!(pd > 10.0 * net, "PD tail {pd}, NN tail {net}");
    }

    #[test]
    fn e_modification_stops_weight_drift_under_velocity_noise() {
        // Noise on q' enters both s and the net input (q~'), so phi(x + n) n^T has a nonzero
        // mean: with kappa = 0, ||W^|| keeps growing; e-modification bounds it.
        let (dur, noise) = (40.0, 0.3);
        let (mid0, end0, tail0) = noisy_run(&mut nn(F_GAIN, 0.0, 0.0), dur, noise);
        let (mid1, end1, tail1) = noisy_run(&mut nn(F_GAIN, 0.003, 0.0), dur, noise);
        eprintln!(
            "||W^|| mid -> end: kappa 0: {mid0:.1} -> {end0:.1}; kappa 0.003: {mid1:.1} -> {end1:.1}; \
             tail max |q~| {tail0:.3e} / {tail1:.3e}"
        );
        let (grow0, grow1) = (end0 - mid0, end1 - mid1);
        assert!(grow0 > 0.15 * mid0, "plain law did not drift: {mid0} -> {end0}");
        assert!(grow1 < 0.05 * mid1, "e-modification drifted: {mid1} -> {end1}");
        assert!(end1 < 0.5 * end0, "kappa 0: {end0}, kappa > 0: {end1}");
        assert!(tail1 < 0.1, "e-modification lost tracking: {tail1}");
    }
}

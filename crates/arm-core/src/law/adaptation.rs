//! The parameter update shared by every adaptive law, with the standard protections against
//! parameter drift (docs/EQUATIONS.md, "Keeping adaptation honest"):
//!
//!   theta^' = -Gamma (g + sigma theta^ + e ||s|| theta^)   while ||s|| > dead_zone, else 0,
//!
//! followed by projection onto the box lo <= theta^ <= hi. `g` is the law's gradient term
//! (Y^T s for Slotine-Li, Phi^T B^T P x for the inverse-dynamics laws). All protections are off by
//! default (sigma = e = dead_zone = 0, unbounded box): then this is exactly the plain law.
//!
//! **Saturation** ([`SaturationGate`]): with the actuator at its limit the applied torque is
//! tau + dtau instead of the law's tau, and the error system gains the term dtau. For the
//! Slotine-Li family (M s' + C s + K_D s = Y theta~ + dtau) this makes
//! V = 1/2 s^T M s + 1/2 theta~^T Gamma^-1 theta~ obey V' = -s^T K_D s + s^T dtau: the gradient
//! keeps pushing theta^ along Y^T s while s cannot shrink, and theta^ winds up without bound
//! (the inverse-dynamics laws likewise, with V = x^T P x + ...). The gate implements
//! *conditional integration*, the classical anti-windup that stops an integrator while the
//! actuator saturates (Astrom & Hagglund, "PID Controllers: Theory, Design and Tuning", 2nd ed.,
//! 1995, on integrator windup; applied to the parameter integrator of an adaptive law, cf.
//! Astrom & Wittenmark, "Adaptive Control", 2nd ed., 1995, on practical issues): the update of a
//! tick stands only if the command formed from it went out unclipped (not cut by the
//! controller's output limits, not reported saturated by the plant); otherwise it is undone. On
//! every tick that stands the applied torque is the law's own, so the discrete V decreases to
//! first order exactly as in the unconstrained proof; on a clipped tick theta~ does not move.
//! Gating on the previous tick instead is not enough: an update followed by a clipped command
//! loses the cancellation of s^T Y theta~ and pumps theta^ up (seen on the Lewis arm: x10^4).
//! The augmented-error alternative (Karason & Annaswamy, "Adaptive control in the presence of
//! input constraints", IEEE TAC 39(11), 1994: adapt on e - e_dtau, e_dtau the reference model's
//! response to dtau) needs the response of the error system to dtau, which for an
//! arm is M^-1-dependent (M z' + (C + K_D) z = dtau); Slotine-Li deliberately uses neither M^-1
//! nor q'', and M(theta^) is singular from theta^(0) = 0, so conditional integration is the
//! scheme that keeps the law's own stability argument intact.

use nalgebra::SVector;

/// What an adaptive update does while the command is clipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnSaturation {
    /// Conditional integration: hold the estimates (the default).
    #[default]
    Freeze,
    /// Keep adapting as if the full command had been applied (the unconstrained law; winds up).
    Off,
}

impl OnSaturation {
    pub const NAMES: [&'static str; 2] = ["freeze", "off"];
    pub fn name(self) -> &'static str {
        match self {
            OnSaturation::Freeze => "freeze",
            OnSaturation::Off => "off",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "freeze" => Some(OnSaturation::Freeze),
            "off" => Some(OnSaturation::Off),
            _ => None,
        }
    }
}

/// Decides whether the update of this tick stands, once the law knows what its command became.
/// Allocation-free; shared by every adaptive law (parameters, switching gains, NN weights).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SaturationGate {
    pub mode: OnSaturation,
}

impl SaturationGate {
    pub fn new(mode: OnSaturation) -> Self {
        Self { mode }
    }

    /// The law asked `asked`, `applied` went out (after the controller's limits, or what the
    /// plant applied) and the plant reported saturation (`plant_saturated`): whether this tick's
    /// update must be undone. NaN compares unequal, so a non-finite request counts as clipped.
    #[inline]
    pub fn discard(&self, asked: &[f64], applied: &[f64], plant_saturated: bool) -> bool {
        let clipped = plant_saturated || asked.iter().zip(applied).any(|(a, b)| a != b);
        clipped && self.mode == OnSaturation::Freeze
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Adaptation<const P: usize> {
    /// Adaptation gain Gamma = diag(gamma), gamma_i > 0 (a diagonal Gamma keeps the box
    /// projection a Euclidean projection in the Gamma^-1 metric, and the update O(P)).
    pub gamma: SVector<f64, P>,
    /// sigma-modification: leakage towards zero, sigma >= 0.
    pub sigma: f64,
    /// e-modification: leakage scaled by ||s||, e >= 0.
    pub e_mod: f64,
    /// Adapt only while ||s|| exceeds this (>= 0).
    pub dead_zone: f64,
    /// Projection box (lower, upper); infinite bounds = no projection.
    pub lower: SVector<f64, P>,
    pub upper: SVector<f64, P>,
    /// Conditional integration under saturation (see the module doc).
    pub gate: SaturationGate,
    /// The estimate before this tick's step, if a step was taken (to undo it).
    before: Option<SVector<f64, P>>,
}

impl<const P: usize> Adaptation<P> {
    /// The plain law theta^' = -Gamma g, no protection.
    pub fn plain(gamma: SVector<f64, P>) -> Self {
        Self {
            gamma,
            sigma: 0.0,
            e_mod: 0.0,
            dead_zone: 0.0,
            lower: SVector::repeat(f64::NEG_INFINITY),
            upper: SVector::repeat(f64::INFINITY),
            gate: SaturationGate::default(),
            before: None,
        }
    }

    /// Forward of [`super::ControlLaw::saturated`]: undo this tick's step on `theta` if its
    /// command was clipped (and the gate freezes). Returns whether `theta` was restored.
    #[inline]
    pub fn command_sent(
        &mut self,
        theta: &mut SVector<f64, P>,
        asked: &[f64],
        applied: &[f64],
        plant_saturated: bool,
    ) -> bool {
        match self.before.take() {
            Some(b) if self.gate.discard(asked, applied, plant_saturated) => {
                *theta = b;
                true
            }
            _ => false,
        }
    }

    /// One explicit-Euler step of length `dt` (the real elapsed time of the tick).
    /// `error_norm` is ||s|| (or ||x||): the signal the dead zone and e-modification look at.
    /// The estimate before the step is kept until [`Self::command_sent`] decides on it.
    #[inline]
    pub fn step(&mut self, theta: &mut SVector<f64, P>, gradient: &SVector<f64, P>, error_norm: f64, dt: f64) {
        self.step_active(theta, gradient, error_norm, dt, P)
    }

    /// [`Self::step`] on the first `active` entries only, for a padded model whose entries past
    /// its p parameters are zero in theta and in the gradient (they would not move: the rate
    /// there is -gamma (0 + 0 leak) = 0, and the box contains 0). The same arithmetic per entry,
    /// so the result is that of `step`.
    #[inline]
    pub fn step_active(
        &mut self,
        theta: &mut SVector<f64, P>,
        gradient: &SVector<f64, P>,
        error_norm: f64,
        dt: f64,
        active: usize,
    ) {
        self.before = None;
        if error_norm <= self.dead_zone || dt <= 0.0 {
            return;
        }
        self.before = Some(*theta);
        let leak = self.sigma + self.e_mod * error_norm;
        for i in 0..active.min(P) {
            let rate = -(self.gamma[i] * (gradient[i] + theta[i] * leak));
            theta[i] = (theta[i] + rate * dt).clamp(self.lower[i], self.upper[i]);
        }
    }

    /// Clamp onto the box (the Euclidean projection for a box, so V does not increase when the
    /// true parameters lie inside it and Gamma is diagonal).
    #[inline]
    pub fn project(&self, theta: &mut SVector<f64, P>) {
        for i in 0..P {
            theta[i] = theta[i].clamp(self.lower[i], self.upper[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_step_is_minus_gamma_gradient() {
        let mut a = Adaptation::<2>::plain(SVector::<f64, 2>::new(2.0, 3.0));
        let mut th = SVector::<f64, 2>::new(1.0, 1.0);
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 1.0, 0.1);
        assert!((th - SVector::<f64, 2>::new(0.8, 1.3)).norm() < 1e-15);
    }

    #[test]
    fn dead_zone_freezes_and_projection_clamps() {
        let mut a = Adaptation::<2>::plain(SVector::repeat(10.0));
        a.dead_zone = 0.5;
        a.lower = SVector::<f64, 2>::new(0.0, 0.0);
        a.upper = SVector::<f64, 2>::new(1.0, 1.0);
        let mut th = SVector::<f64, 2>::new(0.5, 0.5);
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 0.4, 1.0);
        assert_eq!(
            th,
            SVector::<f64, 2>::new(0.5, 0.5),
            "inside the dead zone nothing moves"
        );
        a.step(&mut th, &SVector::<f64, 2>::new(1.0, -1.0), 0.6, 1.0);
        assert_eq!(th, SVector::<f64, 2>::new(0.0, 1.0), "projected onto the box");
    }

    #[test]
    fn sigma_modification_leaks_towards_zero() {
        let mut a = Adaptation::<1>::plain(SVector::repeat(1.0));
        a.sigma = 1.0;
        let mut th = SVector::<f64, 1>::new(1.0);
        for _ in 0..1000 {
            a.step(&mut th, &SVector::zeros(), 1.0, 1e-3);
        }
        assert!((th[0] - (-1.0f64).exp()).abs() < 1e-3, "{}", th[0]);
    }

    #[test]
    fn a_step_whose_command_was_clipped_is_undone_unless_off() {
        let g = SVector::<f64, 1>::new(1.0);
        for (mode, moves) in [(OnSaturation::Freeze, true), (OnSaturation::Off, false)] {
            let mut a = Adaptation::<1>::plain(SVector::repeat(1.0));
            a.gate = SaturationGate::new(mode);
            let mut th = SVector::<f64, 1>::new(0.0);
            // Controller clipping: asked 5, applied 3.
            a.step(&mut th, &g, 1.0, 0.1);
            assert_eq!(a.command_sent(&mut th, &[5.0], &[3.0], false), moves);
            assert_eq!(th[0] == 0.0, moves, "{mode:?} after a clipped command: {th:?}");
            // Plant-reported saturation alone counts too.
            let before = th;
            a.step(&mut th, &g, 1.0, 0.1);
            assert_eq!(a.command_sent(&mut th, &[3.0], &[3.0], true), moves);
            assert_eq!(th == before, moves, "{mode:?} after plant saturation");
            // An unclipped command keeps the step; a second report cannot undo it.
            let before = th;
            a.step(&mut th, &g, 1.0, 0.1);
            assert!(!a.command_sent(&mut th, &[3.0], &[3.0], false));
            assert!(!a.command_sent(&mut th, &[5.0], &[3.0], false));
            assert!((th[0] - (before[0] - 0.1)).abs() < 1e-15);
        }
        let gate = SaturationGate::default();
        assert!(
            gate.discard(&[f64::NAN], &[f64::NAN], false),
            "a NaN request counts as clipped"
        );
        assert_eq!(OnSaturation::from_name("freeze"), Some(OnSaturation::default()));
        assert!(OnSaturation::NAMES
            .iter()
            .all(|n| OnSaturation::from_name(n).unwrap().name() == *n));
    }
}

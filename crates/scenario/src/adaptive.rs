//! Defaults that keep adaptation physical: the projection onto non-negative masses and inertias,
//! the saturation scheme (`controller.saturation`) and the estimate guard's bounds.

use crate::{ArmSpec, ControllerSpec, SafetySpec, Validator, R};
use arm_core::law::{LawId, OnSaturation};
use arm_core::safety::ESTIMATE_NORM_FACTOR;
use toml::Spanned;

/// Laws whose estimates are model parameters: those that take `bounds` (the law table says).
fn adapts_parameters(law: LawId) -> bool {
    crate::laws::keys(law).1
}

/// Laws with an adaptive update of any kind (parameters, switching gains, NN weights).
pub fn adapts(law: LawId) -> bool {
    adapts_parameters(law) || matches!(law, LawId::SlidingMode | LawId::NeuralNetwork)
}

fn norm(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl Validator<'_> {
    /// The projection box of a parameter-adaptive law: the given `bounds`, and lower bound 0 for
    /// each physically non-negative parameter not given. `given` names the parameters given.
    pub(crate) fn physical_bounds(
        &self,
        law: LawId,
        arm: &ArmSpec,
        theta0: &[f64],
        bounds: Option<(Vec<f64>, Vec<f64>)>,
        given: &[String],
    ) -> R<Option<(Vec<f64>, Vec<f64>)>> {
        if !adapts_parameters(law) {
            return Ok(bounds);
        }
        let names = arm.param_names();
        let np = names.len();
        let (mut lo, hi) = bounds.unwrap_or_else(|| (vec![f64::NEG_INFINITY; np], vec![f64::INFINITY; np]));
        for (i, nonneg) in arm.nonnegative().into_iter().enumerate() {
            if !nonneg || given.iter().any(|g| g == names[i]) {
                continue;
            }
            if theta0[i] < 0.0 {
                return self.err(
                    None,
                    &format!("controller.theta.{}", names[i]),
                    format!(
                        "the initial estimate {} = {} is negative, but {} is a mass, inertia or friction (the adaptation keeps it >= 0); give controller.bounds.{} to allow it",
                        names[i], theta0[i], names[i], names[i]
                    ),
                );
            }
            lo[i] = 0.0;
        }
        Ok(Some((lo, hi)))
    }

    /// `controller.saturation`: only for adaptive laws; "freeze" by default.
    pub(crate) fn on_saturation(&self, law: LawId, v: Option<Spanned<String>>) -> R<OnSaturation> {
        let Some(v) = v else {
            return Ok(OnSaturation::default());
        };
        if !adapts(law) {
            return self.err(
                Some(v.span()),
                "controller.saturation",
                format!("is not used by law {} (it does not adapt)", law.name()),
            );
        }
        match OnSaturation::from_name(v.get_ref()) {
            Some(m) => Ok(m),
            None => self.err(
                Some(v.span()),
                "controller.saturation",
                format!(
                    "expected one of {}, got {:?}",
                    OnSaturation::NAMES.map(|n| format!("\"{n}\"")).join(", "),
                    v.get_ref()
                ),
            ),
        }
    }
}

/// The estimate guard's defaults (see `arm_core::safety::EstimateGuard`): lower bounds from
/// physical consistency, and unless `safety.estimate_norm_max` was given, a norm bound of
/// `ESTIMATE_NORM_FACTOR` x the estimates' scale.
pub(crate) fn guard_defaults(
    safety: &mut SafetySpec,
    norm_given: bool,
    arm: &ArmSpec,
    c: &ControllerSpec,
    plant_torque_limit: &[f64],
) {
    // Parameter scale: the arm's reference theta, the initial / nominal theta, the box corners.
    let corners = c.bounds.as_ref().map_or(0.0, |(lo, hi)| {
        norm(lo.iter().zip(hi).map(|(l, h)| {
            [l.abs(), h.abs()]
                .into_iter()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max)
        }))
    });
    let theta_scale = norm(arm.reference_theta())
        .max(norm(c.theta.iter().copied()))
        .max(corners);
    let (scale, lower) = match c.law {
        law if adapts_parameters(law) => (theta_scale, c.bounds.as_ref().map_or(Vec::new(), |b| b.0.clone())),
        // alpha^ bounds |theta - theta0|: parameter-sized, and >= 0.
        LawId::SlidingMode => (
            theta_scale.max(norm(c.get(crate::laws::ALPHA).iter().copied())),
            vec![0.0; c.theta.len()],
        ),
        // ||W^_j||: the bias unit alone turns a weight w into w N m, so the weights are
        // torque-sized: the torque limit (plant or controller, the tighter) is their scale.
        LawId::NeuralNetwork => {
            let lim = safety.tau_max.iter().zip(plant_torque_limit).map(|(a, b)| a.min(*b));
            (norm(lim), Vec::new())
        }
        _ => (theta_scale, Vec::new()),
    };
    if !norm_given {
        safety.estimate_norm_max = ESTIMATE_NORM_FACTOR * scale;
    }
    safety.estimate_lower = lower;
}

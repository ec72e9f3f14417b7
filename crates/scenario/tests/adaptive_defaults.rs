//! The defaults that keep adaptation physical: `controller.saturation`, the projection onto
//! non-negative masses and inertias, and the estimate guard's bounds, on every shipped scenario.

use arm_core::law::{ControlLaw, OnSaturation};
use arm_core::model::MAX_DOF;
use arm_core::safety::ESTIMATE_NORM_FACTOR;
use arm_core::sim::simulate;
use scenario::Scenario;
use std::path::{Path, PathBuf};

fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

fn base() -> String {
    std::fs::read_to_string(config().join("lewis_slotine_li.toml")).unwrap()
}

fn parse(text: &str) -> Result<Scenario, scenario::ConfigError> {
    scenario::parse(Path::new("t.toml"), text)
}

#[test]
fn saturation_key_defaults_to_freeze_and_is_checked() {
    let s = parse(&base()).unwrap();
    assert_eq!(s.controller.on_saturation, OnSaturation::Freeze);
    let with = |v: &str| base().replace("gamma = 10.0\n", &format!("gamma = 10.0\nsaturation = {v}\n"));
    assert_eq!(
        parse(&with("\"off\"")).unwrap().controller.on_saturation,
        OnSaturation::Off
    );
    let e = parse(&with("\"frezee\"")).unwrap_err();
    assert_eq!(e.key, "controller.saturation", "{e}");
    assert!(e.line > 0 && e.column > 0, "{e}");
    assert!(e.reason.contains("\"freeze\", \"off\""), "{e}");
    let pd = std::fs::read_to_string(config().join("lewis_pd.toml")).unwrap();
    let pd = pd.replace("[controller]\n", "[controller]\nsaturation = \"freeze\"\n");
    let e = parse(&pd).unwrap_err();
    assert_eq!(e.key, "controller.saturation", "{e}");
    assert!(e.reason.contains("does not adapt"), "{e}");
}

#[test]
fn masses_are_projected_onto_non_negative_values_unless_bounds_say_otherwise() {
    let s = parse(&base()).unwrap();
    let (lo, hi) = s.controller.bounds.clone().expect("default projection");
    assert_eq!(lo, vec![0.0, 0.0]);
    assert!(hi.iter().all(|h| h.is_infinite()));
    assert_eq!(s.safety.estimate_lower, vec![0.0, 0.0]);
    // Given bounds win for their parameter; the other keeps the physical default.
    let b = base().replace("gamma = 10.0\n", "gamma = 10.0\nbounds = { m1 = [-1.0, 5.0] }\n");
    assert_eq!(parse(&b).unwrap().controller.bounds.unwrap().0, vec![-1.0, 0.0]);
    let neg = base().replace("m1 = 0.0, m2 = 0.0 }   # theta^(0)", "m1 = -0.5, m2 = 0.0 }");
    let e = parse(&neg).unwrap_err();
    assert_eq!(e.key, "controller.theta.m1", "{e}");
    assert!(e.reason.contains("negative"), "{e}");
}

#[test]
fn the_estimate_guard_is_finite_by_default_and_scaled_by_the_nominal_parameters() {
    let s = parse(&base()).unwrap();
    let scale = (0.8f64 * 0.8 + 2.3 * 2.3).sqrt(); // the Lewis arm's reference masses
    assert!((s.safety.estimate_norm_max - ESTIMATE_NORM_FACTOR * scale).abs() < 1e-9);
    let given = base().replace("[trajectory]", "[safety]\nestimate_norm_max = 7.0\n\n[trajectory]");
    assert_eq!(parse(&given).unwrap().safety.estimate_norm_max, 7.0);
    let g = s.safety.estimate_guard();
    assert!(g.check(&[0.8, 2.3]) && !g.check(&[-0.1, 2.3]) && !g.check(&[300.0, 0.0]));
}

/// Runs a shipped scenario in process against its simulated plant and reports the extremes of
/// its estimates relative to the default guard:
/// (largest ||estimates|| / norm_max, smallest estimate - its lower bound, guard tripped).
fn probe(s: &Scenario) -> (f64, f64, bool) {
    let mut plant = s.build_plant(s.plant_model());
    let mut law: Box<dyn ControlLaw<MAX_DOF>> = s.controller_law().unwrap();
    let traj = s.build_trajectory::<MAX_DOF>();
    let guard = s.safety.estimate_guard();
    let (mut ratio, mut margin, mut tripped) = (0.0f64, f64::INFINITY, false);
    simulate(&mut plant, law.as_mut(), &traj, s.rate_hz, s.duration_s, |_, l| {
        let e = l.estimates();
        ratio = ratio.max(e.iter().map(|x| x * x).sum::<f64>().sqrt() / guard.norm_max);
        for (x, lo) in e.iter().zip(&guard.lower) {
            margin = margin.min(x - lo);
        }
        tripped |= !guard.check(e);
    })
    .unwrap();
    (ratio, margin, tripped)
}

/// Whether the scenario's law reports estimates.
fn adapts(s: &Scenario) -> bool {
    !s.controller_law().unwrap().estimates().is_empty()
}

#[test]
fn the_default_estimate_guard_trips_only_on_the_shipped_wind_up() {
    for path in scenario::files::shipped(&config()).unwrap() {
        let s = scenario::load(&path).unwrap();
        if !adapts(&s) {
            continue;
        }
        let (ratio, margin, tripped) = probe(&s);
        eprintln!(
            "{}: {} max ||est|| / norm_max = {ratio:.4}, min margin to the lower bounds {margin:.3e}",
            path.display(),
            s.controller.law.name()
        );
        // The shipped runs without the saturation scheme exist to show the wind-up the guard stops.
        let winds_up = s.controller.on_saturation == OnSaturation::Off;
        assert_eq!(
            tripped,
            winds_up,
            "{}: the default guard {} trip",
            path.display(),
            if winds_up { "did not" } else { "did" }
        );
    }
}

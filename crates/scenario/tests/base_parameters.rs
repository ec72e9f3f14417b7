//! `[arm] parameters = "base"`: the controller models and adapts the base parameters
//! theta_b = K theta of a URDF arm while the plant simulates the full model; the shipped
//! Panda scenario on them, in process.

use arm_core::law::ControlLaw;
use arm_core::model::{pad, ArmModel, MAX_DOF};
use arm_core::sim::simulate;
use scenario::{ArmSpec, ParameterSet, Scenario};
use std::path::{Path, PathBuf};

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/experiments/panda_base/panda_slotine_li_base.toml")
}

fn text() -> String {
    std::fs::read_to_string(shipped()).unwrap()
}

/// Parsed as if it were the shipped file (its URDF path is relative to it).
fn parse(text: &str) -> Result<Scenario, scenario::ConfigError> {
    scenario::parse(&shipped(), text)
}

#[test]
fn the_controller_is_on_base_parameters_and_the_plant_on_all_of_them() {
    let s = scenario::load(&shipped()).unwrap();
    let ArmSpec::Urdf(u) = &s.arm else { panic!("a URDF arm") };
    let ParameterSet::Base(k) = &u.parameters else {
        panic!("base parameters")
    };
    // The Panda's 70 inertial parameters have 43 identifiable combinations (Pinocchio's rank),
    // plus one viscous coefficient per joint, each identifiable alone.
    assert_eq!((k.columns, k.rank), (77, 50));
    let (plant, controller) = (s.plant_model(), s.controller_model());
    assert_eq!((plant.n_params(), controller.n_params()), (77, 50));
    assert_eq!(s.plant.theta.len(), 77);
    assert_eq!(s.arm.param_names().len(), 77, "the arm as the plant sees it");
    let names = s.arm.controller_arm().param_names();
    assert_eq!(names.len(), 50);
    assert!(
        names.contains(&"panda_link2.IzzR") || names.iter().any(|n| n.ends_with('R')),
        "{names:?}"
    );
    assert!(names.contains(&"panda_joint7.fv"));
    // theta_scale is 0.6 x the truth's base parameters, and the truth is K theta.
    let truth = s.controller_truth();
    let mut kt = vec![0.0; 50];
    k.base_theta(&s.plant.theta, &mut kt);
    assert_eq!(truth, kt);
    for (c, t) in s.controller.theta.iter().zip(&truth) {
        assert!((c - 0.6 * t).abs() <= 1e-15 * t.abs(), "{c} vs 0.6 x {t}");
    }
    assert_eq!(s.arm.base_expressions().len(), 50);
    // At the truth's base parameters the controller's model is the plant's, whatever the
    // full theta it runs on.
    let exact = controller.with_theta(&truth);
    let (q, qd) = (
        pad::<MAX_DOF>(&[0.1, -0.7, 0.3, -2.0, 0.2, 1.4, 0.5]),
        pad::<MAX_DOF>(&[0.5, -0.4, 0.3, 1.0, -2.0, 0.7, 1.5]),
    );
    let (xi, zeta) = (qd * 0.7, pad::<MAX_DOF>(&[1.0, 2.0, -1.0, 0.5, 3.0, -2.0, 1.0]));
    let want = plant.inverse_dynamics(&q, &qd, &xi, &zeta);
    for got in [
        exact.inverse_dynamics(&q, &qd, &xi, &zeta),
        exact.regressor(&q, &qd, &xi, &zeta) * exact.theta(),
    ] {
        assert!((got - want).norm() < 1e-9 * want.norm(), "{got} vs {want}");
    }
    // The guard's norm bound is scaled by the base parameters, not the full ones.
    let scale = truth.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((s.safety.estimate_norm_max - arm_core::safety::ESTIMATE_NORM_FACTOR * scale).abs() < 1e-9 * scale);
}

#[test]
fn the_key_is_checked() {
    let e = parse(&text().replace("parameters = \"base\"", "parameters = \"bsae\"")).unwrap_err();
    assert_eq!(e.key, "arm.parameters", "{e}");
    assert!(
        e.line > 0 && e.column > 0 && e.reason.contains("\"full\" or \"base\""),
        "{e}"
    );
    // "full" is the default and the same scenario as without the key.
    let full = parse(&text().replace("parameters = \"base\"", "parameters = \"full\"")).unwrap();
    let none = parse(&text().replace("parameters = \"base\"", "")).unwrap();
    assert_eq!(full.controller.theta, none.controller.theta);
    assert_eq!(full.controller_model().n_params(), 77);
    // A hand-written arm has no base parameters to choose.
    let lewis =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_slotine_li.toml"))
            .unwrap()
            .replace("[arm]\n", "[arm]\nparameters = \"base\"\n");
    let e = scenario::parse(Path::new("t.toml"), &lewis).unwrap_err();
    assert_eq!(e.key, "arm.parameters", "{e}");
    assert!(e.reason.contains("URDF"), "{e}");
}

#[test]
fn theta_and_bounds_name_base_parameters() {
    // A partial table sets some base parameters; the others are the URDF's.
    let t = text().replace(
        "theta_scale = 0.6          # every base parameter 40 % low (0.6 x the truth's K theta)",
        "theta = { \"panda_link7.Izz\" = 0.01 }\nbounds = { \"panda_link7.Izz\" = [0.0, 0.1] }",
    );
    let s = parse(&t).unwrap();
    let names = s.arm.controller_arm().param_names();
    let i = names
        .iter()
        .position(|n| *n == "panda_link7.Izz")
        .expect("an unregrouped base parameter");
    assert_eq!(s.controller.theta[i], 0.01);
    let truth = s.controller_truth();
    assert!((0..50).filter(|&k| k != i).all(|k| s.controller.theta[k] == truth[k]));
    assert_eq!(s.controller.bounds.as_ref().unwrap().1[i], 0.1);
    // A full parameter that is regrouped into others is not one of them.
    let bad = text().replace(
        "theta_scale = 0.6          # every base parameter 40 % low (0.6 x the truth's K theta)",
        "theta = { \"panda_link1.m\" = 3.0 }",
    );
    let e = parse(&bad).unwrap_err();
    assert_eq!(e.key, "controller.theta.panda_link1.m", "{e}");
    assert!(e.reason.contains("unknown parameter"), "{e}");
}

/// Runs the shipped scenario for `duration` s in process (the nodes' protocol) with adaptation
/// gain `gamma`; returns the tail max |q~| per joint (last 20 %) and ||theta^_b - K theta||
/// at the start and the end.
fn run(s: &Scenario, duration: f64) -> (Vec<f64>, f64, f64) {
    let mut plant = s.build_plant(s.plant_model());
    let mut law: Box<dyn ControlLaw<MAX_DOF>> = s.build_law(s.controller_model());
    let traj = s.build_trajectory::<MAX_DOF>();
    let truth = s.controller_truth();
    let err = |l: &dyn ControlLaw<MAX_DOF>| {
        l.estimates()
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
    };
    let e0 = err(law.as_ref());
    let (mut tail, mut e1) = (vec![0.0f64; s.dof()], e0);
    simulate(&mut plant, law.as_mut(), &traj, s.rate_hz, duration, |x, l| {
        if x.t >= 0.8 * duration {
            for (m, e) in tail.iter_mut().zip(x.q_err.iter()) {
                *m = m.max(e.abs());
            }
        }
        e1 = err(l);
    })
    .unwrap();
    (tail, e0, e1)
}

/// Slotine-Li on the base parameters tracks and learns them: in 1 s (debug builds take ~20 ms
/// a tick on 7 joints) the error in the identifiable combinations falls, and the tracking
/// beats the same law frozen at the wrong start (gamma ~ 0: a fixed model 40 % low, the same
/// gains) by far. (Release, the whole 10 s: `armctl run` of the file, tail 3.5e-3 rad.)
#[test]
fn slotine_li_on_base_parameters_tracks_the_panda() {
    let s = scenario::load(&shipped()).unwrap();
    let (tail, e0, e1) = run(&s, 1.0);
    let frozen = parse(&text().replace("gamma = 2.0", "gamma = 1e-12")).unwrap();
    let (tail_frozen, ..) = run(&frozen, 1.0);
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "base: tail max |q~| {:.2e} rad (frozen {:.2e}), ||theta^_b - theta_b|| {e0:.3} -> {e1:.3}",
        worst(&tail),
        worst(&tail_frozen)
    );
    assert!(worst(&tail) < 1e-2, "tail {tail:?}");
    assert!(
        worst(&tail) < 0.2 * worst(&tail_frozen),
        "{tail:?} vs frozen {tail_frozen:?}"
    );
    assert!(e1 < 0.95 * e0, "the base-parameter error went {e0} -> {e1}");
}

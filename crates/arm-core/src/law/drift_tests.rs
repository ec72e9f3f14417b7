//! Parameter drift: under measurement noise and disturbance, on a set point that does not excite
//! the parameters (the horizontal Slotine-Li arm has no gravity to anchor them), the plain gradient law lets theta^ wander without bound; each standard
//! protection keeps it bounded (docs/EQUATIONS.md, "Keeping adaptation honest").

use super::*;
use crate::conditions::{Conditions, Disturbance, MeasurementNoise};
use crate::model::{ArmModel, SlotineLiArm, VecN};
use crate::rng::SplitMix64;
use crate::sim::{simulate, Plant};
use crate::trajectory::Trajectory;
use nalgebra::SVector;

const T: f64 = 40.0;

/// Run Slotine-Li with `adapt` on a noisy, disturbed set-point task; return (how far theta^
/// wanders over the second half: max ||theta^(t) - theta^(T/2)||, max ||theta^|| over the run,
/// tail max |q~|).
fn run(adapt: Adaptation<4>) -> (f64, f64, f64) {
    let mut plant = Plant::new(
        SlotineLiArm::textbook(),
        VecN::<2>::new(0.5, -0.3),
        VecN::zeros(),
        VecN::repeat(f64::INFINITY),
        1,
    );
    plant.conditions = Conditions {
        noise: Some(MeasurementNoise::new(1e-3, 0.05, 11)),
        disturbance: Some(Disturbance::Noise {
            std: VecN::<2>::new(1.0, 0.5),
            rng: SplitMix64::new(12),
        }),
        change: None,
    };
    let theta0 = plant.model.theta();
    let mut law = SlotineLi::with_adaptation(
        SlotineLiArm::textbook(),
        diag(&VecN::repeat(20.0)),
        diag(&VecN::repeat(5.0)),
        adapt,
        theta0,
    );
    let hold = Trajectory::Hold {
        q: VecN::<2>::new(0.5, -0.3),
    };
    let (mut at_quarter, mut max_norm, mut tail, mut wander) = (None, 0.0f64, 0.0f64, 0.0f64);
    let mut last = SVector::<f64, 4>::zeros();
    simulate(&mut plant, &mut law, &hold, 1000.0, T, |s, l| {
        let th = SVector::<f64, 4>::from_column_slice(l.estimates());
        max_norm = max_norm.max(th.norm());
        if s.t >= T / 2.0 {
            let a = *at_quarter.get_or_insert(th);
            wander = wander.max((th - a).norm());
        }
        if s.t >= 0.8 * T {
            tail = tail.max(s.q_err.amax());
        }
        last = th;
    })
    .unwrap();
    let _ = last;
    (wander, max_norm, tail)
}

fn gamma() -> Adaptation<4> {
    Adaptation::plain(SVector::<f64, 4>::repeat(2.0))
}

#[test]
fn every_protection_bounds_the_drift_of_the_plain_law() {
    let (plain_drift, plain_max, _) = run(gamma());
    let mut sigma = gamma();
    sigma.sigma = 0.5;
    let mut emod = gamma();
    emod.e_mod = 5.0;
    let mut dead = gamma();
    dead.dead_zone = 0.25;
    let mut proj = gamma();
    // A box around the textbook values a = (3.34, 0.97, 1.04, 0.60), +-50 %.
    let a = SlotineLiArm::textbook().theta();
    proj.lower = a * 0.5;
    proj.upper = a * 1.5;
    eprintln!("plain: drift {plain_drift:.3}, max |theta^| {plain_max:.3}");
    assert!(
        plain_drift > 1.0,
        "the plain law should drift under noise here: {plain_drift}"
    );
    for (name, a) in [
        ("sigma", sigma),
        ("e-mod", emod),
        ("dead zone", dead),
        ("projection", proj.clone()),
    ] {
        let (drift, max, tail) = run(a);
        eprintln!("{name}: drift {drift:.3}, max |theta^| {max:.3}, tail |q~| {tail:.2e}");
        assert!(
            drift < 0.5 * plain_drift,
            "{name}: drift {drift} vs plain {plain_drift}"
        );
        assert!(max < plain_max, "{name}: max |theta^| {max} vs plain {plain_max}");
        assert!(tail < 0.05, "{name}: the loop must still regulate (tail |q~| {tail})");
    }
    // Projection keeps the estimates inside the box by construction.
    let (_, max, _) = run(proj);
    assert!(max <= (SlotineLiArm::textbook().theta() * 1.5).norm() + 1e-12);
}

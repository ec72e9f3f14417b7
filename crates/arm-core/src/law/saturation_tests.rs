//! Adaptation under actuator saturation: the Lewis arm on a path that is infeasible within the
//! torque limits for its first 3 s (omega = 3 rad/s: ~120 N m on joint 1 from the start on the
//! path, ~1400 N m for Slotine-Li from rest and theta^(0) = 0) and feasible after (omega = 1).
//! With the limit at 80 N m, conditional integration keeps every estimate bounded and physical
//! and the laws track and identify once the path is feasible; the same runs with the scheme off
//! wind the estimates up to hundreds or thousands of times the true masses.

use super::*;
use crate::model::{ArmModel, LewisArm, VecN};
use crate::sim::{simulate, Plant};
use crate::trajectory::{Desired, Trajectory};
use nalgebra::SVector;

/// q_d_j = A_j sin(phi(t) + ph_j), phi' = omega(t): fast until t1, a linear ramp of omega down to
/// the slow value over [t1, t1 + ramp], then slow. Sampled at 1 kHz (exact at the ticks).
fn fast_then_slow(fast: f64, slow: f64, t1: f64, ramp: f64, duration: f64) -> Trajectory<2> {
    let amp = VecN::<2>::new(1.0, 1.0);
    let ph = VecN::<2>::new(0.0, std::f64::consts::FRAC_PI_2);
    let omega = |t: f64| {
        if t < t1 {
            (fast, 0.0)
        } else if t < t1 + ramp {
            (fast + (slow - fast) * (t - t1) / ramp, (slow - fast) / ramp)
        } else {
            (slow, 0.0)
        }
    };
    let n = (duration * 1000.0).round() as usize + 1;
    let mut phi = 0.0;
    let mut samples = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * 1e-3;
        let (w, wd) = omega(t);
        let a = ph.map(|p| phi + p);
        samples.push((
            t,
            Desired {
                q: amp.component_mul(&a.map(f64::sin)),
                qd: amp.component_mul(&a.map(f64::cos)) * w,
                qdd: -amp.component_mul(&a.map(f64::sin)) * (w * w) + amp.component_mul(&a.map(f64::cos)) * wd,
            },
        ));
        // Trapezoid on omega for the next tick.
        phi += 0.5 * (w + omega(t + 1e-3).0) * 1e-3;
    }
    Trajectory::Table {
        samples: samples.into(),
    }
}

/// Extremes of one 1 kHz run on the true Lewis arm with symmetric torque limits `limit`.
#[derive(Debug)]
struct Run {
    /// max |tau| the law asked for
    peak_tau: f64,
    /// max ||estimates|| and min estimate over the run
    max_norm: f64,
    min_est: f64,
    /// max |q~| over the last 20 %
    tail: f64,
    fin: Vec<f64>,
}

fn run(law: &mut dyn ControlLaw<2>, traj: &Trajectory<2>, limit: f64, duration: f64, on_path: bool) -> Run {
    let d0 = traj.eval(0.0);
    let (q0, qd0) = if on_path {
        (d0.q, d0.qd)
    } else {
        (VecN::zeros(), VecN::zeros())
    };
    let mut plant = Plant::new(LewisArm::lecture(), q0, qd0, VecN::repeat(limit), 1);
    let mut r = Run {
        peak_tau: 0.0,
        max_norm: 0.0,
        min_est: f64::INFINITY,
        tail: 0.0,
        fin: vec![],
    };
    simulate(&mut plant, law, traj, 1000.0, duration, |s, l| {
        r.peak_tau = r.peak_tau.max(s.tau.amax());
        let e = l.estimates();
        r.max_norm = r.max_norm.max(e.iter().map(|x| x * x).sum::<f64>().sqrt());
        r.min_est = e.iter().fold(r.min_est, |m, x| m.min(*x));
        if s.t >= 0.8 * duration {
            r.tail = r.tail.max(s.q_err.amax());
        }
    })
    .unwrap();
    r.fin = law.estimates().to_vec();
    r
}

/// Gamma, the shipped default projection onto non-negative masses, and the saturation scheme.
fn adaptation(gamma: f64, mode: OnSaturation) -> Adaptation<2> {
    let mut a = Adaptation::plain(SVector::<f64, 2>::repeat(gamma));
    a.lower = SVector::zeros();
    a.gate = SaturationGate::new(mode);
    a
}

fn truth() -> SVector<f64, 2> {
    LewisArm::lecture().theta()
}

type Make = Box<dyn Fn(OnSaturation) -> Box<dyn ControlLaw<2>>>;

/// Every parameter-adaptive law with the gains of its own tests; (name, law, start on the path).
fn laws() -> Vec<(&'static str, Make, bool)> {
    let j = |x: f64| diag(&VecN::<2>::repeat(x));
    vec![
        (
            "slotine_li",
            Box::new(move |m| -> Box<dyn ControlLaw<2>> {
                Box::new(SlotineLi::with_adaptation(
                    LewisArm::lecture(),
                    j(20.0),
                    j(5.0),
                    adaptation(10.0, m),
                    SVector::zeros(),
                ))
            }),
            false,
        ),
        (
            "desired_compensation",
            Box::new(move |m| -> Box<dyn ControlLaw<2>> {
                Box::new(DesiredCompensation::new(
                    LewisArm::lecture(),
                    j(100.0),
                    j(100.0),
                    j(10.0),
                    50.0,
                    adaptation(20.0, m),
                    SVector::zeros(),
                ))
            }),
            false,
        ),
        (
            "adaptive_computed_torque",
            Box::new(move |m| -> Box<dyn ControlLaw<2>> {
                let r = VecN::<2>::repeat;
                Box::new(AdaptiveComputedTorque::new(
                    LewisArm::lecture(),
                    r(100.0),
                    r(20.0),
                    r(100.0),
                    r(1.0),
                    adaptation(500.0, m),
                    truth() * 0.5,
                    50.0,
                    0.01,
                ))
            }),
            true,
        ),
        (
            "adaptive_inverse_dynamics",
            Box::new(move |m| -> Box<dyn ControlLaw<2>> {
                let r = VecN::<2>::repeat;
                let mut nominal = LewisArm::lecture();
                nominal.set_theta(&(truth() * 1.5));
                Box::new(AdaptiveInverseDynamics::new(
                    nominal,
                    r(100.0),
                    r(20.0),
                    r(100.0),
                    r(1.0),
                    adaptation(500.0, m),
                    truth() * 1.5,
                    50.0,
                ))
            }),
            true,
        ),
    ]
}

const LIMIT: f64 = 80.0;
const DURATION: f64 = 20.0;

#[test]
fn every_parameter_adaptive_law_survives_saturation_and_winds_up_without_the_scheme() {
    let traj = fast_then_slow(3.0, 1.0, 3.0, 1.0, DURATION);
    let scale = truth().norm();
    for (name, make, on_path) in laws() {
        let free = run(
            make(OnSaturation::Off).as_mut(),
            &traj,
            f64::INFINITY,
            DURATION,
            on_path,
        );
        let frozen = run(make(OnSaturation::Freeze).as_mut(), &traj, LIMIT, DURATION, on_path);
        let off = run(make(OnSaturation::Off).as_mut(), &traj, LIMIT, DURATION, on_path);
        eprintln!(
            "{name}: unconstrained peak |tau| {:.0} N m; limit {LIMIT} N m: max ||theta^|| freeze {:.2} / off {:.1} (true {scale:.2}), \
             tail |q~| freeze {:.2e} / off {:.2e}, final theta^ freeze {:?} / off {:?}",
            free.peak_tau, frozen.max_norm, off.max_norm, frozen.tail, off.tail, frozen.fin, off.fin
        );
        assert!(
            free.peak_tau > 1.5 * LIMIT,
            "{name}: test premise, the limit must bind: {free:?}"
        );
        // Physical and bounded: masses >= 0 (projection), norm within 25 x the true one (the
        // unconstrained transient of Slotine-Li from zero reaches ~18 x).
        assert!(frozen.min_est >= 0.0, "{name}: {frozen:?}");
        assert!(frozen.max_norm < 25.0 * scale, "{name}: {frozen:?}");
        // Tracks once the path is feasible, and identifies the masses (the path is exciting).
        assert!(frozen.tail < 1e-4, "{name}: {frozen:?}");
        let fin = SVector::<f64, 2>::from_column_slice(&frozen.fin);
        assert!((fin - truth()).amax() < 0.02, "{name}: {frozen:?}");
        // Without the scheme: wind-up. (Adaptive computed torque does not wind up on this path:
        // its update stays small while clipped; it is held to the bounds above only.)
        if name != "adaptive_computed_torque" {
            assert!(
                off.max_norm > 100.0 * scale,
                "{name}: no wind-up without the scheme: {off:?}"
            );
            assert!(off.tail > 1.0, "{name}: {off:?}");
        }
    }
}

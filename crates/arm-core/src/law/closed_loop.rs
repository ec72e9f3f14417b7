//! Closed-loop tests of the laws against the true plant, in process, at 1 kHz with ZOH.

use super::*;
use crate::law::test_support::sin_cos_traj;
use crate::model::{ArmModel, LewisArm, Link1, SlotineLiArm, VecN};
use crate::sim::{simulate, Plant};
use crate::trajectory::Trajectory;
use nalgebra::SVector;

fn lewis_plant() -> Plant<2, 2, LewisArm> {
    Plant::new(
        LewisArm::lecture(),
        VecN::zeros(),
        VecN::zeros(),
        VecN::repeat(f64::INFINITY),
        4,
    )
}

/// Max |q~_i| over the last 20 % of the run, per joint.
fn tail_max(
    plant: &mut Plant<2, 2, LewisArm>,
    law: &mut dyn ControlLaw<2>,
    traj: &Trajectory<2>,
    duration: f64,
) -> VecN<2> {
    let mut worst = VecN::<2>::zeros();
    simulate(plant, law, traj, 1000.0, duration, |s, _| {
        if s.t >= 0.8 * duration {
            worst = worst.zip_map(&s.q_err, |w, e| w.max(e.abs()));
        }
    })
    .unwrap();
    worst
}

fn slotine_li_lewis(theta0: SVector<f64, 2>) -> SlotineLi<2, 2, LewisArm> {
    SlotineLi::new(
        LewisArm::lecture(),
        diag(&VecN::<2>::repeat(20.0)),
        diag(&VecN::<2>::repeat(5.0)),
        SVector::<f64, 2>::repeat(10.0),
        theta0,
    )
}

#[test]
fn slotine_li_converges_from_zero_estimates_and_identifies_masses() {
    let mut plant = lewis_plant();
    let mut law = slotine_li_lewis(SVector::zeros());
    let tail = tail_max(&mut plant, &mut law, &sin_cos_traj(), 10.0);
    assert!(tail.amax() < 1e-3, "tail max |q~| = {tail:?}");
    let th = law.theta_hat();
    assert!(
        (th[0] - 0.8).abs() < 0.05 && (th[1] - 2.3).abs() < 0.05,
        "theta^ = {th:?}"
    );
}

#[test]
fn slotine_li_lyapunov_function_decreases() {
    // V = 1/2 s^T M s + 1/2 theta~^T Gamma^-1 theta~ must not grow (up to discretisation).
    let mut plant = lewis_plant();
    let mut law = slotine_li_lewis(SVector::<f64, 2>::new(2.0, 0.5));
    let traj = sin_cos_traj();
    let truth = plant.model.theta();
    let dt = 1e-3;
    let mut v_prev = f64::INFINITY;
    let mut v_first = None;
    for n in 0..5000u64 {
        let t = n as f64 * dt;
        let input = LawInput {
            t,
            q: plant.q,
            qd: plant.qd,
            desired: traj.eval(t),
        };
        let out = law.compute(&input, if n == 0 { 0.0 } else { dt });
        let th_err = law.theta_hat() - truth;
        let v = 0.5 * out.s.dot(&(plant.model.mass_matrix(&plant.q) * out.s)) + 0.5 * th_err.dot(&(th_err / 10.0));
        assert!(
            v <= v_prev + 1e-6 * (1.0 + v_prev.min(1e6)),
            "V grew at t={t}: {v_prev} -> {v}"
        );
        v_first.get_or_insert(v);
        v_prev = v;
        plant.step(&out.tau, dt).unwrap();
    }
    assert!(
        v_prev < 0.5 * v_first.unwrap(),
        "V did not decrease: {v_first:?} -> {v_prev}"
    );
}

#[test]
fn pd_gravity_error_is_much_larger_than_adaptive() {
    let mut law = PdGravity {
        model: LewisArm::lecture(),
        kp: diag(&VecN::<2>::repeat(100.0)),
        kd: diag(&VecN::<2>::repeat(20.0)),
    };
    let pd = tail_max(&mut lewis_plant(), &mut law, &sin_cos_traj(), 10.0);
    let mut sl = slotine_li_lewis(SVector::zeros());
    let ad = tail_max(&mut lewis_plant(), &mut sl, &sin_cos_traj(), 10.0);
    assert!(pd.amax() > 10.0 * ad.amax(), "PD {pd:?} vs Slotine-Li {ad:?}");
}

#[test]
fn pd_gravity_regulates_a_set_point() {
    // Constant q_d: PD + exact gravity is GAS (Takegaki-Arimoto).
    let mut law = PdGravity {
        model: LewisArm::lecture(),
        kp: diag(&VecN::<2>::repeat(100.0)),
        kd: diag(&VecN::<2>::repeat(20.0)),
    };
    let hold = Trajectory::Hold {
        q: VecN::<2>::new(0.5, -0.3),
    };
    let tail = tail_max(&mut lewis_plant(), &mut law, &hold, 20.0);
    assert!(tail.amax() < 1e-5, "{tail:?}");
}

#[test]
fn computed_torque_exact_model_reaches_discrete_floor_wrong_model_does_not() {
    let ct = |model: LewisArm| ComputedTorque {
        model,
        kp: diag(&VecN::<2>::repeat(100.0)),
        kd: diag(&VecN::<2>::repeat(20.0)),
    };
    let exact = tail_max(&mut lewis_plant(), &mut ct(LewisArm::lecture()), &sin_cos_traj(), 10.0);
    let mut wrong_model = LewisArm::lecture();
    wrong_model.set_theta(&(wrong_model.theta() * 1.3));
    let wrong = tail_max(&mut lewis_plant(), &mut ct(wrong_model), &sin_cos_traj(), 10.0);
    assert!(exact.amax() < 1e-3, "exact model: {exact:?}");
    assert!(
        wrong.amax() > 5.0 * exact.amax(),
        "wrong model {wrong:?} vs exact {exact:?}"
    );
}

#[test]
fn slotine_li_on_link1_and_textbook_arm() {
    // 1-DOF link, q_d = A sin w t, from theta^(0) = 0.
    let mut plant = Plant::new(
        Link1::course(),
        VecN::<1>::zeros(),
        VecN::zeros(),
        VecN::repeat(f64::INFINITY),
        4,
    );
    let mut law = SlotineLi::new(
        Link1::course(),
        diag(&VecN::<1>::new(10.0)),
        diag(&VecN::<1>::new(5.0)),
        SVector::<f64, 3>::repeat(10.0),
        SVector::zeros(),
    );
    let traj = Trajectory::Sinusoid {
        amplitude: VecN::<1>::new(1.0),
        omega: VecN::<1>::new(2.0),
        phase: VecN::zeros(),
        offset: VecN::zeros(),
    };
    let mut tail = 0.0f64;
    simulate(&mut plant, &mut law, &traj, 1000.0, 30.0, |s, _| {
        if s.t > 24.0 {
            tail = tail.max(s.q_err[0].abs())
        }
    })
    .unwrap();
    assert!(tail < 1e-3, "link1 tail {tail}");
    // Slotine-Li arm, textbook trajectory and gains.
    let truth = SlotineLiArm::textbook();
    let mut plant = Plant::new(
        truth.clone(),
        VecN::<2>::zeros(),
        VecN::zeros(),
        VecN::repeat(f64::INFINITY),
        4,
    );
    let mut law = SlotineLi::new(
        truth,
        diag(&VecN::<2>::repeat(100.0)),
        diag(&VecN::<2>::repeat(20.0)),
        SVector::<f64, 4>::repeat(1.0),
        SVector::zeros(),
    );
    let w = 2.0 * std::f64::consts::PI;
    let traj = Trajectory::Sinusoid {
        amplitude: VecN::<2>::new(-30f64.to_radians(), -45f64.to_radians()),
        omega: VecN::<2>::repeat(w),
        phase: VecN::<2>::repeat(std::f64::consts::FRAC_PI_2),
        offset: VecN::<2>::new(30f64.to_radians(), 45f64.to_radians()),
    };
    let (mut head, mut tail) = (0.0f64, 0.0f64);
    simulate(&mut plant, &mut law, &traj, 1000.0, 10.0, |s, _| {
        if s.t < 2.0 {
            head = head.max(s.q_err.amax());
        } else if s.t > 8.0 {
            tail = tail.max(s.q_err.amax());
        }
    })
    .unwrap();
    assert!(
        tail < 5e-3 && tail < 0.1 * head,
        "slotine-li arm: first 2 s {head}, last 2 s {tail}"
    );
}

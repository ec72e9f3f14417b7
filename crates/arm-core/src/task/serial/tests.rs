//! The planar 2-link arms as task models: kinematics against finite differences, the
//! operational-space terms against their definitions, and the dynamics they promise.

use super::checks::*;
use super::*;
use crate::model::{pad, LewisArm, SlotineLiArm};
use crate::rng::SplitMix64;

fn lewis() -> SerialTask<Planar2Link> {
    let arm = LewisArm::lecture();
    let kin = Planar2Link::end_point(arm.a1, arm.a2);
    SerialTask::new(Arm::padded(arm), kin)
}

fn slotine_li() -> SerialTask<Planar2Link> {
    // The textbook gives l1 = 1 and no second length: the task point is the end effector's
    // centre of mass, lce = 0.6 at delta_e = 30 deg in link 2's frame.
    let d = 30f64.to_radians();
    let kin = Planar2Link {
        a1: 1.0,
        point: [0.6 * d.cos(), 0.6 * d.sin()],
    };
    SerialTask::new(Arm::padded(SlotineLiArm::textbook()), kin)
}

/// Random states away from the stretched/folded arm of either task point (the Slotine-Li
/// point sits 30 deg off link 2's axis).
fn states(seed: u64, count: usize) -> Vec<(Joints, Joints)> {
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let q = pad(&[rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)]);
        if q[1].sin().abs() > 0.3 && (q[1] + 30f64.to_radians()).sin().abs() > 0.3 {
            out.push((q, pad(&[rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0)])));
        }
    }
    out
}

fn task(rng: &mut SplitMix64) -> TaskVec {
    crate::task::task_vec(&[rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)])
}

#[test]
fn planar_kinematics_match_finite_differences() {
    for mut t in [lewis(), slotine_li()] {
        for (q, qd) in states(1, 50) {
            let (rj, rjd, rjdq) = kinematics_residuals(&mut t, &q, &qd);
            assert!(
                rj < 1e-8 && rjd < 1e-7 && rjdq < 1e-7,
                "{}: J {rj:e}, J' {rjd:e}, J'q' {rjdq:e}",
                t.kind()
            );
            assert!(padding_residual(&mut t, &q, &qd) == 0.0);
        }
    }
}

#[test]
fn lewis_end_point_is_the_textbook_one() {
    // Independent of the Jacobian code: the end point at q = (pi/2, -pi/2) is (a2, a1).
    let mut t = lewis();
    let x = t
        .forward_kinematics(&pad(&[std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2]))
        .unwrap();
    assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15, "{x}");
}

#[test]
fn task_inertia_is_the_inverse_of_j_minv_jt() {
    for mut t in [lewis(), slotine_li()] {
        for (q, qd) in states(2, 50) {
            let r = inertia_residual(&mut t, &q, &qd);
            assert!(r < 1e-9, "{}: {r:e}", t.kind());
        }
    }
}

#[test]
fn task_skew_property_and_c_x_xd_is_mu() {
    for mut t in [lewis(), slotine_li()] {
        for (q, qd) in states(3, 50) {
            let (skew, mu) = skew_residual(&mut t, &q, &qd);
            assert!(
                skew < 1e-6 && mu < 1e-10,
                "{}: skew {skew:e}, C_x x' - mu {mu:e}",
                t.kind()
            );
        }
    }
}

#[test]
fn skew_check_sees_a_wrong_c_x() {
    // The check can fail: C_x without its - M_x J' J# term breaks the skew property.
    let mut t = lewis();
    let (q, qd) = (pad(&[0.3, 1.1]), pad(&[1.0, -2.0]));
    let mut st = TaskState::default();
    t.evaluate(&q, &qd, &mut st).unwrap();
    let wrong = t.jsharp().transpose() * t.arm.coriolis(&q, &qd) * t.jsharp();
    let mut a = TaskState::default();
    let mut b = TaskState::default();
    t.evaluate(&(q + qd * 1e-6), &qd, &mut a).unwrap();
    t.evaluate(&(q - qd * 1e-6), &qd, &mut b).unwrap();
    let mdot = (a.m - b.m) / 2e-6;
    let quad = st.xd.dot(&((mdot - 2.0 * wrong) * st.xd));
    assert!(quad.abs() > 1e-2, "{quad}");
}

#[test]
fn task_regressor_is_the_task_model_at_any_theta() {
    let mut rng = SplitMix64::new(4);
    for mut t in [lewis(), slotine_li()] {
        let (p, theta0) = (t.n_params(), t.theta());
        for (k, (q, qd)) in states(5, 40).into_iter().enumerate() {
            if k % 2 == 1 {
                // Another theta: Y_x does not depend on it, the model does.
                let theta: Vec<f64> = theta0.as_slice()[..p]
                    .iter()
                    .map(|v| v * rng.uniform(0.8, 1.2))
                    .collect();
                t.set_theta(&crate::model::pad_params(&theta));
            }
            let (xi, zeta) = (task(&mut rng), task(&mut rng));
            let r = task_regressor_residual(&mut t, &q, &qd, &xi, &zeta);
            assert!(r < 1e-10, "{}: {r:e}", t.kind());
        }
    }
}

#[test]
fn reference_lift_is_exact_and_its_regressor_is_the_task_model() {
    let mut rng = SplitMix64::new(6);
    for mut t in [lewis(), slotine_li()] {
        for (q, qd) in states(7, 40) {
            let (v, a) = (task(&mut rng), task(&mut rng));
            let (rv, ra, ry) = lift_residuals(&mut t, &q, &qd, &v, &a, &pad(&[0.4, -0.2]));
            assert!(
                rv < 1e-12 && ra < 1e-10 && ry < 1e-10,
                "{}: {rv:e} {ra:e} {ry:e}",
                t.kind()
            );
        }
    }
}

#[test]
fn operational_space_torque_gives_the_commanded_acceleration() {
    let mut rng = SplitMix64::new(8);
    for mut t in [lewis(), slotine_li()] {
        for (q, qd) in states(9, 40) {
            let a = task(&mut rng);
            // Non-redundant: N^T = 0, a tau_0 does nothing.
            let (r, moved) = operational_space_residuals(&mut t, &q, &qd, &a, &pad(&[3.0, -1.0]));
            assert!(r < 1e-9 && moved == 0.0, "{}: {r:e} {moved:e}", t.kind());
        }
    }
}

#[test]
fn stretched_and_folded_arms_are_type_1_singular() {
    let mut t = lewis();
    let mut st = TaskState::default();
    for q2 in [0.0, 1e-3, -1e-3, std::f64::consts::PI] {
        match t.evaluate(&pad(&[0.4, q2]), &pad(&[0.1, 0.1]), &mut st) {
            Err(Singularity::Type1 { measure, threshold }) => assert!(measure < threshold),
            other => panic!("q2 = {q2}: {other:?}"),
        }
    }
    assert!(t.evaluate(&pad(&[0.4, 0.3]), &Joints::zeros(), &mut st).is_ok());
    // The threshold is the model's: a stricter one refuses q2 = 0.3 too.
    let mut strict = lewis().with_singularity_threshold(0.5);
    assert!(matches!(
        strict.evaluate(&pad(&[0.4, 0.3]), &Joints::zeros(), &mut st),
        Err(Singularity::Type1 { .. })
    ));
}

#[test]
fn inverse_kinematics_round_trips_and_refuses_the_unreachable() {
    let mut t = lewis();
    for (q, _) in states(10, 20) {
        let x = t.forward_kinematics(&q).unwrap();
        // Seeded near the answer: the same elbow branch.
        let seed = q + pad(&[0.2, 0.1 * q[1].signum()]);
        let found = t.inverse_kinematics(&x, &seed).unwrap();
        let back = t.forward_kinematics(&found).unwrap();
        assert!((back - x).norm() < 1e-9, "{x} -> {found} -> {back}");
        assert!(found[1].signum() == q[1].signum(), "branch changed: {q} -> {found}");
    }
    let err = t
        .inverse_kinematics(&crate::task::task_vec(&[2.5, 0.0]), &pad(&[0.1, 0.5]))
        .unwrap_err();
    assert!(err.contains("did not converge"), "{err}");
}

#[test]
fn rotation_vector_is_accurate_near_zero_and_round_trips() {
    for v in [
        Vector3::new(1e-9, -2e-9, 3e-10),
        Vector3::new(0.3, -1.2, 0.4),
        Vector3::new(0.0, 0.0, 3.1),
    ] {
        let back = rotation_vector(&rotation_from_vector(&v));
        assert!((back - v).norm() < 1e-15 + 1e-14 * v.norm(), "{v} -> {back}");
    }
}

#[test]
fn closed_form_3x3_eigenvalues_match_the_iterative_ones() {
    let mut rng = SplitMix64::new(12);
    for k in 0..200 {
        let b = Matrix3::from_fn(|_, _| rng.uniform(-1.0, 1.0));
        // Symmetric positive semi-definite, some nearly singular (a rank-deficient J J^T).
        let mut a = b * b.transpose();
        if k % 3 == 0 {
            a = b.fixed_columns::<2>(0) * b.fixed_columns::<2>(0).transpose();
        }
        let e = a.symmetric_eigenvalues();
        let (lo, hi) = sym3_extremes(&a);
        assert!(
            (lo - e.min()).abs() < 1e-12 && (hi - e.max()).abs() < 1e-12,
            "{a}: {lo} {hi} vs {e}"
        );
    }
}

/// Task-space computed torque, u = M_x (x''_d - K_d x~' - K_p x~) + C_x x' + g_x: only to drive
/// the adapter in the closed-loop test below (the project's task laws live in `law/task/`).
struct TaskComputedTorque;

impl crate::task::TaskLaw for TaskComputedTorque {
    fn id(&self) -> crate::law::LawId {
        crate::law::LawId::TaskIdcPid
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &crate::task::TaskInput, _dt: f64) -> crate::task::TaskOutput {
        let (kp, kd) = (100.0, 20.0);
        let (e, ed) = (x.x_err(), x.xd_err());
        let st = x.st;
        let u = st.m * (x.desired.qdd - ed * kd - e * kp) + st.c * st.xd + st.g;
        crate::task::TaskOutput {
            tau: model.joint_torque(st, &u, &Joints::zeros()),
            r: ed,
        }
    }
}

#[test]
fn lewis_tracks_a_task_space_circle_through_the_adapter_and_faults_when_stretched() {
    use crate::law::{ControlLaw, LawInput};
    use crate::task::TaskSpace;
    use crate::trajectory::Desired;
    let plant = LewisArm::lecture();
    let mut law = TaskSpace::new(Box::new(lewis()), Box::new(TaskComputedTorque), None);
    // A circle of radius 0.3 m about (1.0, 0.8), started 5 cm off.
    let (c, r, w) = ([1.0, 0.8], 0.3, 2.0);
    let desired = |t: f64| {
        let (s, co) = (w * t).sin_cos();
        Desired::<MAX_DOF> {
            q: pad(&[c[0] + r * co, c[1] + r * s]),
            qd: pad(&[-r * w * s, r * w * co]),
            qdd: pad(&[-r * w * w * co, -r * w * w * s]),
        }
    };
    let mut ik = lewis();
    let start = ik
        .inverse_kinematics(&crate::task::task_vec(&[c[0] + r + 0.05, c[1]]), &pad(&[0.2, 1.2]))
        .unwrap();
    let (mut q, mut qd) = (start.fixed_rows::<2>(0).into_owned(), crate::model::VecN::<2>::zeros());
    let dt = 1e-3;
    let mut err = 0.0;
    for k in 0..3000 {
        let t = k as f64 * dt;
        let d = desired(t);
        let out = law.compute(
            &LawInput {
                t,
                q: pad(q.as_slice()),
                qd: pad(qd.as_slice()),
                desired: d,
            },
            dt,
        );
        assert!(law.fault().is_none(), "fault at t = {t}");
        err = (law.state().x - d.q.fixed_rows::<6>(0)).norm();
        (q, qd) = crate::integrator::rk4_step(&plant, &q, &qd, &out.tau.fixed_rows::<2>(0).into_owned(), dt).unwrap();
    }
    // Exact model: the 5 cm start decays as the PD's e^-10t; what remains after 3 s is the
    // torque held over each 1 ms period (1.4e-5 m here), not the initial error.
    assert!(err < 5e-5, "task error after 3 s: {err}");
    // Stretched out: the adapter reports the model's singularity and commands nothing.
    let out = law.compute(
        &LawInput {
            t: 0.0,
            q: pad(&[0.3, 0.0]),
            qd: Joints::zeros(),
            desired: desired(0.0),
        },
        dt,
    );
    let f = law.fault().expect("a fault at q2 = 0");
    assert!(f.reason.contains("type-1") && f.measure < f.threshold, "{f:?}");
    assert_eq!(out.tau, Joints::zeros());
}

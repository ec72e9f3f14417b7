//! The shipped robots load into the models their published numbers describe: the ten
//! parameters per body (Pinocchio's, about each joint frame), joint names and limits, the
//! flange where the kinematics put it, and M(q), g(q) at Pinocchio's seeded states through the
//! textbook oracle of `common` (no dynamics algorithm involved).

mod common;

use arm_core::model::ArmModel;
use arm_core::model::VecN;
use arm_core::model::{LewisArm, Link1, SlotineLiArm};
use common::*;
use nalgebra::{Isometry3, Vector3};
use rbd::{FrictionColumns, JointMatrix, Regressor, SerialModel, Workspace};
use urdf_model::{load, load_arm, LoadOptions};

const TOL: f64 = 1e-9;

fn names(model: &SerialModel) -> Vec<String> {
    model.joints.iter().map(|j| j.name.clone()).collect()
}

fn chain(names: &serde_json::Value) -> LoadOptions {
    LoadOptions {
        joints: Some(
            names
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap().to_string())
                .collect(),
        ),
        ..Default::default()
    }
}

/// M and g at every seeded state of `arm` equal Pinocchio's.
fn check_vectors(model: &SerialModel, arm: &serde_json::Value) {
    for (k, v) in arm["vectors"].as_array().unwrap().iter().enumerate() {
        let q = f64s(&v["q"]);
        let m = mass_matrix(model, &q);
        let dm = (m - matrix(&v["M"])).abs().max();
        assert!(dm < TOL, "state {k}: |M - M_pinocchio| = {dm:e}");
        let g = gravity(model, &q);
        let dg = max_abs_diff(g.as_slice(), &f64s(&v["g"]));
        assert!(dg < TOL, "state {k}: |g - g_pinocchio| = {dg:e}");
    }
}

/// Limits of each joint equal the URDF facts.
fn check_limits(model: &SerialModel, arm: &serde_json::Value) {
    for j in &model.joints {
        let l = &arm["limits"][&j.name];
        let f = |k: &str| l[k].as_f64().unwrap();
        assert_eq!(
            (j.limits.q_min, j.limits.q_max, j.limits.qd_max, j.limits.tau_max),
            (f("lower"), f("upper"), f("velocity"), f("effort")),
            "{}",
            j.name
        );
    }
}

fn flange(arm: &urdf_model::UrdfArm, link: &str, q: &[f64]) -> Isometry3<f64> {
    let f = arm.frame(link).unwrap();
    let x = fk(&arm.model, q);
    f.body.map(|b| x[b]).unwrap_or_else(Isometry3::identity) * f.placement
}

fn assert_close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) {
    assert!((a - b).norm() < tol, "{a:?} vs {b:?}");
}

#[test]
fn panda_with_fingers_locked_matches_pinocchio() {
    let v = vectors();
    let arm_v = &v["arms"]["panda"];
    let arm = load_arm(robot("panda.urdf"), &chain(&arm_v["joint_names"])).unwrap();
    let model = &arm.model;
    assert_eq!(model.dof(), 7);
    assert_eq!(names(model), f64s_names(&arm_v["joint_names"]));
    assert_eq!(
        arm.locked,
        vec![
            ("panda_finger_joint1".to_string(), 0.0),
            ("panda_finger_joint2".to_string(), 0.0)
        ]
    );
    let d = max_abs_diff(&model.pi(), &f64s(&arm_v["pi"]));
    assert!(d < TOL, "|pi - pi_pinocchio| = {d:e}");
    // The hand and both fingers are part of body 7.
    assert!((model.joints[6].inertial.mass() - (0.735522 + 0.73 + 2.0 * 0.015)).abs() < 1e-12);
    check_limits(model, arm_v);
    check_vectors(model, arm_v);
    // At q = 0 the flange (link 8) is 0.088 m out and 0.333 + 0.316 + 0.384 - 0.107 m up,
    // pointing down; the tool centre point 0.1034 m further down.
    let q0 = [0.0; 7];
    let fl = flange(&arm, "panda_link8", &q0);
    assert_close(&fl.translation.vector, &Vector3::new(0.088, 0.0, 0.926), 1e-12);
    assert_close(&(fl.rotation * Vector3::z()), &Vector3::new(0.0, 0.0, -1.0), 1e-12);
    let tcp = flange(&arm, "panda_hand_tcp", &q0);
    assert_close(
        &tcp.translation.vector,
        &Vector3::new(0.088, 0.0, 0.926 - 0.1034),
        1e-12,
    );
}

fn f64s_names(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn panda_fingers_locked_open_move_mass_outwards() {
    let v = vectors();
    let names = chain(&v["arms"]["panda"]["joint_names"]);
    let closed = load(robot("panda.urdf"), &names).unwrap();
    let d = 0.04;
    let open = load(
        robot("panda.urdf"),
        &LoadOptions {
            locked: vec![("panda_finger_joint1".into(), d), ("panda_finger_joint2".into(), d)],
            ..names
        },
    )
    .unwrap();
    let (a, b) = (closed.joints[6].inertial, open.joints[6].inertial);
    // The fingers open symmetrically along the hand's y axis u (the hand is turned -45 deg
    // about z from link 7): mass and first moment stay, the inertia about the origin grows by
    // sum m (d^2 1 - d^2 u u^T) over the two fingers.
    assert_eq!(a.mass(), b.mass());
    assert_close(&a.first_moment(), &b.first_moment(), 1e-15);
    let u = urdf_model::rpy(0.0, 0.0, -std::f64::consts::FRAC_PI_4) * Vector3::y();
    let want = 2.0 * 0.015 * d * d * (nalgebra::Matrix3::identity() - u * u.transpose());
    let got = b.inertia_origin() - a.inertia_origin();
    assert!((got - want).abs().max() < 1e-15, "{got} vs {want}");
}

#[test]
fn panda_without_a_named_chain_is_refused() {
    let e = load(robot("panda.urdf"), &LoadOptions::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("panda.urdf: the movable joints do not form one chain"),
        "{s}"
    );
    assert!(
        s.ends_with(
            "joints = [\"panda_joint1\", \"panda_joint2\", \"panda_joint3\", \"panda_joint4\", \
             \"panda_joint5\", \"panda_joint6\", \"panda_joint7\"] (the movable joints before \
             the branch)"
        ),
        "{s}"
    );
}

#[test]
fn ur5_matches_pinocchio() {
    let v = vectors();
    let arm_v = &v["arms"]["ur5"];
    // The UR5's movable joints form one chain: no options needed.
    let arm = load_arm(robot("ur5.urdf"), &LoadOptions::default()).unwrap();
    let model = &arm.model;
    assert_eq!(model.dof(), 6);
    assert_eq!(names(model), f64s_names(&arm_v["joint_names"]));
    assert!(arm.locked.is_empty());
    let d = max_abs_diff(&model.pi(), &f64s(&arm_v["pi"]));
    assert!(d < TOL, "|pi - pi_pinocchio| = {d:e}");
    check_limits(model, arm_v);
    check_vectors(model, arm_v);
    // At q = 0 the arm is stretched along +x: tool0 at x = 0.425 + 0.39225,
    // y = 0.13585 - 0.1197 + 0.093 + 0.0823, z = 0.089159 - 0.09465.
    let t = flange(&arm, "tool0", &[0.0; 6]);
    assert_close(
        &t.translation.vector,
        &Vector3::new(0.81725, 0.19145, 0.089159 - 0.09465),
        1e-9,
    );
}

/// Standard DH: A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
fn dh(rows: &serde_json::Value, q: &[f64]) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    for (r, &qi) in rows.as_array().unwrap().iter().zip(q) {
        let (d, a, al) = (
            r["d"].as_f64().unwrap(),
            r["a"].as_f64().unwrap(),
            r["alpha"].as_f64().unwrap(),
        );
        t = t
            * Isometry3::rotation(Vector3::z() * qi)
            * Isometry3::translation(a, 0.0, d)
            * Isometry3::rotation(Vector3::x() * al);
    }
    t
}

#[test]
fn puma560_matches_its_dh_table_and_pinocchio() {
    let v = vectors();
    let arm_v = &v["arms"]["puma560"];
    // Links 1 and 3 violate the triangle inequality as published: refused by default, and
    // accepted with a warning each when asked.
    let e = load(robot("puma560.urdf"), &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("link \"link1\""), "{e}");
    let opts = LoadOptions {
        allow_triangle_violation: true,
        ..Default::default()
    };
    let arm = load_arm(robot("puma560.urdf"), &opts).unwrap();
    assert_eq!(arm.warnings.len(), 2, "{:?}", arm.warnings);
    assert!(arm.warnings[0].contains("link \"link1\""), "{}", arm.warnings[0]);
    assert!(arm.warnings[1].contains("link \"link3\""), "{}", arm.warnings[1]);
    let model = &arm.model;
    assert_eq!(model.dof(), 6);
    let d = max_abs_diff(&model.pi(), &f64s(&arm_v["pi"]));
    assert!(d < TOL, "|pi - pi_pinocchio| = {d:e}");
    check_vectors(model, arm_v);
    for (j, lim) in model.joints.iter().zip(arm_v["qlim"].as_array().unwrap()) {
        let l = f64s(lim);
        assert_eq!((j.limits.q_min, j.limits.q_max), (l[0], l[1]));
        assert_eq!((j.limits.qd_max, j.limits.tau_max), (f64::INFINITY, f64::INFINITY));
    }
    // The flange is DH frame 6, at any q.
    for q in [
        [0.0; 6],
        f64s(&arm_v["vectors"][0]["q"]).try_into().unwrap(),
        [0.3, -1.2, 2.0, 0.7, -0.4, 2.5],
    ] {
        let a = flange(&arm, "flange", &q);
        let b = dh(&arm_v["dh"], &q);
        assert_close(&a.translation.vector, &b.translation.vector, 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    }
}

#[test]
fn iiwa14_loads_with_its_limits_and_damping() {
    let arm = load_arm(robot("iiwa14.urdf"), &LoadOptions::default()).unwrap();
    let model = &arm.model;
    assert_eq!(model.dof(), 7);
    let effort = [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0];
    let vel_deg = [85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0];
    for (i, j) in model.joints.iter().enumerate() {
        assert_eq!(j.name, format!("iiwa_joint_{}", i + 1));
        assert_eq!((j.viscous, j.coulomb), (0.5, 0.0));
        assert_eq!(j.limits.tau_max, effort[i]);
        assert!((j.limits.qd_max - f64::to_radians(vel_deg[i])).abs() < 1e-12);
        assert_eq!(j.limits.q_min, -j.limits.q_max);
    }
    let masses: Vec<f64> = model.joints.iter().map(|j| j.inertial.mass()).collect();
    assert_eq!(masses, [5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2]);
    // Upright at q = 0: the flange is 0.36 + 0.42 + 0.40 + 0.126 m above the base.
    let f = flange(&arm, "iiwa_link_ee", &[0.0; 7]);
    assert_close(&f.translation.vector, &Vector3::new(0.0, 0.0, 1.306), 1e-12);
    // Joint 1 is vertical: gravity has no moment about it, whatever the pose; bent at joint 2,
    // the arm above it (m = 19.65 kg, its centre of mass some 0.3 m out) loads joint 2 by about
    // m g r sin(1) ~ 50 N m.
    for q in [[0.0; 7], [0.3, 1.0, -0.5, 1.2, 0.4, -0.8, 2.0]] {
        assert!(gravity(model, &q)[0].abs() < 1e-12);
    }
    let g = gravity(model, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(g[1].abs() > 30.0 && g[1].abs() < 100.0, "{g}");
}

/// `robots/NAME` against the hand-written model `hand` (arm-core), at random states: M, the
/// Christoffel C and g by rbd's algorithms on the URDF, and Y theta both ways (the
/// hand-written regressor at its own theta against rbd's two-velocity RNEA plus friction, and
/// rbd's regressor with the URDF's pi), each to 1e-12 (absolute; the entries are of order 1 to
/// 60). Returns the largest difference of each over 200 states.
fn differences<const N: usize, const P: usize>(name: &str, hand: &impl ArmModel<N, P>) -> [f64; 4] {
    let arm = load_arm(robot(name), &LoadOptions::default()).unwrap();
    let model = &arm.model;
    assert_eq!(model.dof(), N);
    assert!(arm.warnings.is_empty(), "{:?}", arm.warnings);
    // The URDF's bodies are rigid bodies for rbd too (the Lewis arm's are point masses).
    model.check_physical().unwrap_or_else(|e| panic!("{name}: {e}"));
    let friction = if model.joints.iter().any(|j| j.viscous != 0.0) {
        FrictionColumns::Viscous
    } else {
        FrictionColumns::None
    };
    let theta = model.theta(friction);
    let mut ws = Workspace::new(model);
    let mut reg = Regressor::new(model, friction);
    let mut rng = rbd::sample::Rng::new(0x1da4);
    let mut worst = [0.0f64; 4];
    for _ in 0..200 {
        let mut v = [[0.0; N]; 4];
        rng.fill(&mut v[0], std::f64::consts::PI);
        for x in &mut v[1..] {
            rng.fill(x, 3.0);
        }
        let [q, qd, xi, zeta] = v;
        let vq = |x: &[f64; N]| VecN::<N>::from_column_slice(x);
        let mut m = JointMatrix::zeros();
        rbd::crba(model, &mut ws, &q, &mut m);
        let mut c = JointMatrix::zeros();
        rbd::coriolis_matrix(model, &mut ws, &q, &qd, &mut c);
        let mut g = [0.0; N];
        rbd::gravity(model, &mut ws, &q, &mut g);
        let (hm, hc, hg) = (
            hand.mass_matrix(&vq(&q)),
            hand.coriolis(&vq(&q), &vq(&qd)),
            hand.gravity(&vq(&q)),
        );
        let hy = hand.regressor(&vq(&q), &vq(&qd), &vq(&xi), &vq(&zeta)) * hand.theta();
        // M zeta + C xi + g + F xi from rbd, and Y(q, q', xi, zeta) pi.
        let (mut tau, mut tau_f, mut y_pi) = ([0.0; N], [0.0; N], [0.0; N]);
        rbd::rnea_two_velocity(model, &mut ws, &q, &qd, &xi, &zeta, &mut tau);
        rbd::friction(model, &xi, &mut tau_f);
        rbd::regressor(model, &mut ws, &q, &qd, &xi, &zeta, &mut reg);
        reg.mul(&theta, &mut y_pi);
        let d = [
            (m.fixed_view::<N, N>(0, 0) - hm).abs().max(),
            (c.fixed_view::<N, N>(0, 0) - hc).abs().max(),
            max_abs_diff(&g, hg.as_slice()),
            (0..N)
                .map(|i| ((tau[i] + tau_f[i]) - hy[i]).abs().max((y_pi[i] - hy[i]).abs()))
                .fold(0.0, f64::max),
        ];
        for (w, d) in worst.iter_mut().zip(d) {
            *w = w.max(d);
        }
    }
    worst
}

fn reproduces<const N: usize, const P: usize>(name: &str, hand: &impl ArmModel<N, P>) -> [f64; 4] {
    let d = differences(name, hand);
    println!(
        "{name}: max |dM| {:.1e}, |dC| {:.1e}, |dg| {:.1e}, |dY theta| {:.1e}",
        d[0], d[1], d[2], d[3]
    );
    assert!(
        d.iter().all(|&d| d < 1e-12),
        "{name}: |dM|, |dC|, |dg|, |dY theta| = {d:?}"
    );
    d
}

#[test]
fn lewis_arm_reproduces_the_hand_written_model() {
    let hand = LewisArm {
        gravity: 9.81,
        ..LewisArm::lecture()
    };
    reproduces("lewis.urdf", &hand);
    let model = load(robot("lewis.urdf"), &LoadOptions::default()).unwrap();
    assert!(model
        .joints
        .iter()
        .all(|j| j.viscous == 0.0 && j.limits.q_max.is_infinite()));
    // The comparison sees a wrong mass: 0.1 kg more at the tip.
    let d = differences("lewis.urdf", &LewisArm { m2: 2.4, ..hand });
    assert!(d.iter().all(|&d| d > 0.01), "{d:?}");
}

#[test]
fn slotine_li_arm_reproduces_the_hand_written_model() {
    // Horizontal: g compares zero with zero; M, C and Y theta carry the comparison.
    reproduces("slotine_li.urdf", &SlotineLiArm::textbook());
}

#[test]
fn link1_reproduces_the_hand_written_model() {
    let hand = Link1::course();
    let model = load(robot("link1.urdf"), &LoadOptions::default()).unwrap();
    assert_eq!(model.joints[0].viscous, hand.friction);
    // Y theta includes the viscous friction F xi on both sides.
    reproduces("link1.urdf", &hand);
}

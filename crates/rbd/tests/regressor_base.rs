//! Base parameters: Pinocchio's ranks for the PUMA 560, the Panda and the UR5, the textbook
//! regrouping of the planar arm, and Y_b theta_b = Y theta at states they were not computed from.

mod common;
#[path = "common/facts.rs"]
mod facts;
#[path = "common/puma.rs"]
mod puma;

use common::*;
use nalgebra::{DVector, Isometry3, Matrix3, Vector3};
use rbd::sample::Rng;
use rbd::{
    base_parameters, regressor, BaseOptions, FrictionColumns, Inertial, Joint, JointKind, Limits, Regressor,
    SerialModel, Workspace,
};

const LAYOUTS: [FrictionColumns; 3] = [
    FrictionColumns::None,
    FrictionColumns::Viscous,
    FrictionColumns::ViscousCoulomb,
];

fn arms() -> Vec<(SerialModel, serde_json::Value)> {
    let data = puma::vectors();
    let arms = &data["arms"];
    vec![
        (puma::puma(&arms["puma560"]), arms["puma560"].clone()),
        (facts::from_urdf_facts("panda", &arms["panda"]), arms["panda"].clone()),
        (facts::from_urdf_facts("ur5", &arms["ur5"]), arms["ur5"].clone()),
    ]
}

/// Y_b theta_b = Y theta at states the base parameters were not computed from.
fn assert_base_reproduces(model: &SerialModel, friction: FrictionColumns, base: &rbd::BaseParameters, seed: u64) {
    let n = model.dof();
    let mut ws = Workspace::new(model);
    let mut y = Regressor::new(model, friction);
    let theta = model.theta(friction);
    let mut theta_b = vec![0.0; base.rank];
    base.base_theta(&theta, &mut theta_b);
    let mut yb = rbd::RegressorMatrix::zeros();
    let mut rng = Rng::new(seed);
    for _ in 0..6 {
        let [q, qd, xi, zeta] = [3.0, 2.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
        regressor(model, &mut ws, &q, &qd, &xi, &zeta, &mut y);
        base.select(&y, &mut yb);
        let mut full = vec![0.0; n];
        y.mul(&theta, &mut full);
        let reduced: Vec<f64> = (0..n)
            .map(|j| (0..base.rank).map(|b| yb[(j, b)] * theta_b[b]).sum())
            .collect();
        assert_close(
            &reduced,
            &full,
            1e-9,
            &format!("{} {friction:?} Y_b theta_b", model.name),
        );
    }
    // Lifting theta_b back about another body set gives a theta of the same torques.
    let other = rbd::sample::random_chain(seed, n).theta(friction);
    let mut lifted = vec![0.0; base.columns];
    base.lift(&theta_b, &other, &mut lifted);
    let mut lifted_b = vec![0.0; base.rank];
    base.base_theta(&lifted, &mut lifted_b);
    assert_close(&lifted_b, &theta_b, 1e-12, "K lift(theta_b) = theta_b");
    let mut moved = model.clone();
    moved.set_theta(&lifted, friction);
    let [q, qd, xi, zeta] = [3.0, 2.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
    let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
    rbd::rnea_two_velocity(model, &mut ws, &q, &qd, &xi, &zeta, &mut a);
    rbd::rnea_two_velocity(&moved, &mut ws, &q, &qd, &xi, &zeta, &mut b);
    assert_close(&b, &a, 1e-9, &format!("{}: the lifted model's torques", model.name));
    // K is the identity on the independent columns.
    for (r, &c) in base.independent.iter().enumerate() {
        for (r2, _) in base.independent.iter().enumerate() {
            assert_eq!(base.combination[(r2, c)], if r == r2 { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn base_parameter_ranks_are_pinocchios_and_reproduce_the_torques() {
    for (model, arm) in arms() {
        let expect = arm["base_parameter_rank"].as_u64().unwrap() as usize;
        let n = model.dof();
        for friction in LAYOUTS {
            let base = base_parameters(&model, friction, BaseOptions::default());
            // Friction columns are each identifiable on their own.
            assert_eq!(
                base.rank,
                expect + friction.per_joint() * n,
                "{} {friction:?}: |R_kk| {:?}",
                model.name,
                base.diagonal
            );
            // A clear numerical gap at the rank: what is kept is far above the tolerance, the
            // first column left is round-off.
            let d = &base.diagonal;
            assert!(
                d[base.rank - 1] / d[0] > 1e-7,
                "{}: kept |R_kk| / |R_00| {:e}",
                model.name,
                d[base.rank - 1] / d[0]
            );
            assert!(
                d[base.rank] / d[0] < 1e-12,
                "{}: left |R_kk| / |R_00| {:e}",
                model.name,
                d[base.rank] / d[0]
            );
            assert_base_reproduces(&model, friction, &base, 99);
        }
        let names = model.param_names(FrictionColumns::None);
        let base = base_parameters(&model, FrictionColumns::None, BaseOptions::default());
        assert_eq!(base.expressions(&names).len(), expect);
    }
}

#[test]
fn base_parameters_of_random_chains_reproduce_the_torques() {
    for model in chains(1) {
        let base = base_parameters(&model, FrictionColumns::Viscous, BaseOptions::default());
        assert!(base.rank <= base.columns && base.rank >= model.dof());
        assert_base_reproduces(&model, FrictionColumns::Viscous, &base, 7);
    }
}

fn revolute(axis: Vector3<f64>, at: Vector3<f64>, inertial: Inertial, i: usize) -> Joint {
    Joint {
        name: format!("joint{i}"),
        kind: JointKind::Revolute,
        axis,
        placement: Isometry3::translation(at.x, at.y, at.z),
        limits: Limits::default(),
        viscous: 0.0,
        coulomb: 0.0,
        body_name: format!("link{i}"),
        inertial,
    }
}

/// The planar two-link arm (axes z, link 2 at l_1 along x): Izz_1 + l_1² m_2 and
/// mc_x,1 + l_1 m_2 regroup (Gautier & Khalil 1990), so the base parameters are those two,
/// mc_y,1, Izz_2, mc_x,2, mc_y,2: six with gravity in the plane, four without it (a first
/// link's first moment only meets gravity), one for a single link turning about the vertical.
#[test]
fn planar_arm_regroups_as_the_textbook_says() {
    let l1 = 0.6;
    let body =
        |m: f64, c: [f64; 3]| Inertial::from_com(m, c.into(), Matrix3::from_diagonal(&[0.01, 0.02, 0.03].into()));
    let planar = |gravity: Vector3<f64>| SerialModel {
        name: "planar 2R".into(),
        joints: vec![
            revolute(Vector3::z(), Vector3::zeros(), body(1.3, [0.25, 0.02, 0.0]), 1),
            revolute(
                Vector3::z(),
                Vector3::new(l1, 0.0, 0.0),
                body(0.8, [0.3, -0.01, 0.0]),
                2,
            ),
        ],
        gravity,
    };
    let options = BaseOptions::default();
    for (gravity, rank) in [(Vector3::new(0.0, -9.81, 0.0), 6), (Vector3::zeros(), 4)] {
        let model = planar(gravity);
        let base = base_parameters(&model, FrictionColumns::None, options);
        assert_eq!(base.rank, rank, "gravity {gravity:?}");
        assert_base_reproduces(&model, FrictionColumns::None, &base, 3);
        // Moving mass onto link 2's origin while taking its share off link 1 changes no torque:
        // d(m_2) = 1, d(mc_x,1) = -l_1, d(Izz_1) = -l_1², so K d = 0 (and so does Y d).
        let mut d = DVector::zeros(20);
        d[10] = 1.0;
        d[1] = -l1;
        d[9] = -l1 * l1;
        let kd = &base.combination * &d;
        assert!(kd.norm() < 1e-10, "K d = {kd}");
        // And a parameter the torques depend on is kept: Izz_2 in some base parameter.
        assert!(base.combination.column(19).norm() > 0.5);
    }
    let turntable = SerialModel {
        name: "turntable".into(),
        joints: vec![revolute(Vector3::z(), Vector3::zeros(), body(1.0, [0.2, 0.1, 0.3]), 1)],
        gravity: Vector3::new(0.0, 0.0, -9.81),
    };
    let base = base_parameters(&turntable, FrictionColumns::None, options);
    assert_eq!(base.rank, 1);
    assert_eq!(base.independent, vec![9], "{:?}", base.combination);
    // A pendulum (horizontal axis): Izz, and the first moment's two components normal to the axis.
    let mut pendulum = turntable.clone();
    pendulum.gravity = Vector3::new(0.0, -9.81, 0.0);
    let base = base_parameters(&pendulum, FrictionColumns::None, options);
    assert_eq!((base.rank, base.independent.clone()), (3, vec![1, 2, 9]));
}

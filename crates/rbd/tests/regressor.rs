//! The regressor and the parameters' names. Y is checked column by column against RNEA run on
//! a unit parameter vector (RNEA is linear in theta), against the model's own torque on random
//! chains n = 1..=MAX_DOF, and against Pinocchio's joint-torque regressor of the PUMA 560, the
//! Panda and the UR5.

mod common;
#[path = "common/facts.rs"]
mod facts;
#[path = "common/puma.rs"]
mod puma;

use common::*;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rbd::sample::{random_chain, Rng};
use rbd::{regressor, FrictionColumns, Regressor, SerialModel, Workspace};

const LAYOUTS: [FrictionColumns; 3] = [
    FrictionColumns::None,
    FrictionColumns::Viscous,
    FrictionColumns::ViscousCoulomb,
];

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x7e_9e),
        ..ProptestConfig::default()
    }
}

fn dense(y: &Regressor) -> DMatrix<f64> {
    DMatrix::from_fn(y.dof(), y.columns(), |j, k| y.y[(j, k)])
}

/// The friction the layout's columns stand for, at velocity v: F_v v [+ F_c sign v].
fn layout_friction(model: &SerialModel, friction: FrictionColumns, v: &[f64]) -> Vec<f64> {
    let mut m = model.clone();
    for j in &mut m.joints {
        match friction {
            FrictionColumns::None => (j.viscous, j.coulomb) = (0.0, 0.0),
            FrictionColumns::Viscous => j.coulomb = 0.0,
            FrictionColumns::ViscousCoulomb => {}
        }
    }
    let mut tf = vec![0.0; v.len()];
    rbd::friction(&m, v, &mut tf);
    tf
}

/// M zeta + C xi + g + [F_v xi [+ F_c sign xi]] of the model, from the two-velocity RNEA.
fn model_torque(
    model: &SerialModel,
    ws: &mut Workspace,
    friction: FrictionColumns,
    [q, qd, xi, zeta]: [&[f64]; 4],
) -> Vec<f64> {
    let mut tau = vec![0.0; model.dof()];
    rbd::rnea_two_velocity(model, ws, q, qd, xi, zeta, &mut tau);
    let tf = layout_friction(model, friction, xi);
    tau.iter().zip(&tf).map(|(a, b)| a + b).collect()
}

proptest! {
    #![proptest_config(config(128))]

    /// Y theta is the model's M zeta + C xi + g (+ friction) with the model's own theta and with
    /// any other theta, and with xi = q', zeta = q'' it is RNEA's inverse dynamics.
    #[test]
    fn y_theta_is_the_two_velocity_dynamics_on_random_chains(seed in 0u64..1_000_000, n in 1usize..=rbd::MAX_DOF) {
        let model = random_chain(seed, n);
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(seed ^ 0xabc);
        let [q, qd, xi, zeta, qdd] = [3.0, 2.0, 2.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
        for friction in LAYOUTS {
            let mut y = Regressor::new(&model, friction);
            regressor(&model, &mut ws, &q, &qd, &xi, &zeta, &mut y);
            let theta = model.theta(friction);
            prop_assert_eq!(theta.len(), y.columns());
            let mut tau = vec![0.0; n];
            y.mul(&theta, &mut tau);
            let expect = model_torque(&model, &mut ws, friction, [&q, &qd, &xi, &zeta]);
            assert_close(&tau, &expect, 1e-10, &format!("{} {friction:?} Y theta", model.name));
            // Another body set on the same chain: Y does not depend on theta.
            let other = random_chain(seed + 1, n);
            let mut moved = model.clone();
            moved.set_theta(&other.theta(friction), friction);
            y.mul(&moved.theta(friction), &mut tau);
            let expect = model_torque(&moved, &mut ws, friction, [&q, &qd, &xi, &zeta]);
            assert_close(&tau, &expect, 1e-10, &format!("{} {friction:?} Y theta'", model.name));
            // One velocity: the inverse-dynamics regressor.
            regressor(&model, &mut ws, &q, &qd, &qd, &qdd, &mut y);
            y.mul(&theta, &mut tau);
            let expect = rnea(&model, &mut ws, &q, &qd, &qdd) + DVector::from_vec(layout_friction(&model, friction, &qd));
            assert_close(&tau, expect.as_slice(), 1e-10, &format!("{} {friction:?} Y(q, q', q'')", model.name));
            // Yᵀ s is the transpose's product.
            let s = vector(&mut rng, n, 1.0);
            let mut yts = vec![0.0; y.columns()];
            y.tr_mul(&s, &mut yts);
            let expect = dense(&y).transpose() * DVector::from_vec(s);
            assert_close(&yts, expect.as_slice(), 1e-12, "Yᵀ s");
        }
    }
}

/// Column k of Y is the torque of the parameter vector e_k (RNEA and friction are linear in
/// theta): every column is right on its own, not only their sum with the model's theta.
#[test]
fn every_column_is_the_torque_of_its_unit_parameter() {
    for n in [1, 3, 7] {
        let model = random_chain(77 + n as u64, n);
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(5);
        let [q, qd, xi, zeta] = [3.0, 2.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
        let friction = FrictionColumns::ViscousCoulomb;
        let mut y = Regressor::new(&model, friction);
        regressor(&model, &mut ws, &q, &qd, &xi, &zeta, &mut y);
        let p = y.columns();
        assert_eq!(p, 12 * n);
        let mut unit = model.clone();
        for k in 0..p {
            let mut e = vec![0.0; p];
            e[k] = 1.0;
            unit.set_theta(&e, friction);
            let expect = model_torque(&unit, &mut ws, friction, [&q, &qd, &xi, &zeta]);
            let col: Vec<f64> = (0..n).map(|j| y.y[(j, k)]).collect();
            assert_close(&col, &expect, 1e-12, &format!("n = {n} column {k}"));
        }
        // Outside the top-left n x p the matrix stays zero.
        assert!(y.y.iter().enumerate().all(|(idx, &v)| {
            let (j, k) = (idx % rbd::MAX_DOF, idx / rbd::MAX_DOF);
            (j < n && k < p) || v == 0.0
        }));
    }
}

fn arms() -> Vec<(SerialModel, serde_json::Value)> {
    let data = puma::vectors();
    let arms = &data["arms"];
    vec![
        (puma::puma(&arms["puma560"]), arms["puma560"].clone()),
        (facts::from_urdf_facts("panda", &arms["panda"]), arms["panda"].clone()),
        (facts::from_urdf_facts("ur5", &arms["ur5"]), arms["ur5"].clone()),
    ]
}

/// The reference file's `regressor_Y` is Pinocchio's joint-torque regressor Y(q, q', q'') (its
/// product with pi is the file's RNEA, not its Slotine-Li form): ours at xi = q', zeta = q''.
#[test]
fn pinocchio_joint_torque_regressor_of_the_puma_panda_and_ur5() {
    for (model, arm) in arms() {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut y = Regressor::new(&model, FrictionColumns::None);
        let pi = puma::f64s(&arm["pi"]);
        for (k, v) in arm["vectors"].as_array().unwrap().iter().enumerate() {
            let [q, qd, qdd, xi, zeta] = ["q", "qd", "qdd", "xi", "zeta"].map(|key| puma::f64s(&v[key]));
            let reference = puma::rows(&v["regressor_Y"]);
            assert_eq!((reference.len(), reference[0].len()), (n, 10 * n));
            let ref_tau: Vec<f64> = reference
                .iter()
                .map(|row| row.iter().zip(&pi).map(|(a, b)| a * b).sum())
                .collect();
            assert_close(&ref_tau, &puma::f64s(&v["rnea"]), 1e-9, "the file's Y pi is RNEA");
            regressor(&model, &mut ws, &q, &qd, &qd, &qdd, &mut y);
            for (j, row) in reference.iter().enumerate() {
                let ours: Vec<f64> = (0..10 * n).map(|c| y.y[(j, c)]).collect();
                assert_close(&ours, row, 1e-9, &format!("{} case {k} Y row {j}", model.name));
            }
            // The two-velocity regressor gives the file's Slotine-Li form.
            regressor(&model, &mut ws, &q, &qd, &xi, &zeta, &mut y);
            let mut tau = vec![0.0; n];
            y.mul(&pi, &mut tau);
            assert_close(
                &tau,
                &puma::f64s(&v["slotine_li_M_zeta_plus_C_xi_plus_g"]),
                1e-9,
                &format!("{} case {k} Y(q, q', xi, zeta) pi", model.name),
            );
        }
    }
}

#[test]
fn parameter_names_come_from_the_model() {
    let (panda, _) = arms().remove(1);
    let friction = FrictionColumns::ViscousCoulomb;
    let names = panda.param_names(friction);
    assert_eq!(names.len(), 84);
    assert_eq!(
        &names[..4],
        [
            "panda_link1.m",
            "panda_link1.mc_x",
            "panda_link1.mc_y",
            "panda_link1.mc_z"
        ]
    );
    assert_eq!(names[2 * 10 + 9], "panda_link3.Izz");
    assert_eq!(names[20 + 5], "panda_link3.Ixy");
    assert_eq!(names[70 + 2], "panda_joint3.fv");
    assert_eq!(names[77 + 2], "panda_joint3.fc");
    for (k, name) in names.iter().enumerate() {
        assert_eq!(panda.param_index(name, friction), Some(k), "{name}");
    }
    assert_eq!(panda.param_index("panda_joint3.fc", FrictionColumns::Viscous), None);
    assert_eq!(panda.param_index("panda_link3.mass", friction), None);
    assert_eq!(panda.param_index("panda_link9.m", friction), None);
    // The DH arm's names are the generated ones, and theta round-trips through set_theta.
    let (puma, _) = arms().remove(0);
    assert_eq!(puma.param_names(FrictionColumns::Viscous)[10 * 2 + 4], "link3.Ixx");
    assert_eq!(puma.param_names(FrictionColumns::Viscous)[60 + 2], "joint3.fv");
    let mut m = puma.clone();
    let mut theta = puma.theta(friction);
    theta[62] = 0.7;
    m.set_theta(&theta, friction);
    assert_eq!(m.theta(friction), theta);
    assert_eq!(m.joints[2].viscous, 0.7);
}

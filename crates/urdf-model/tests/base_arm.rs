//! The shipped Panda, UR5 and PUMA 560 on their base parameters (arm-core's `BaseParamArm`):
//! Pinocchio's ranks, Y_b theta_b = M zeta + C xi + g of the full model at random states, at the
//! URDF's parameters and at other ones, and the skew property of the lifted model.

mod common;

use arm_core::model::{pad, pad_params, ArmModel, BaseParamArm, Joints, RigidBodyArm, MAX_DOF};
use common::*;
use rbd::sample::Rng;
use rbd::FrictionColumns;
use urdf_model::{load_arm, LoadOptions};

/// (file, options, Pinocchio's base-parameter rank of the inertial parameters).
fn arms() -> Vec<(&'static str, LoadOptions, usize)> {
    let v = vectors();
    let panda: Vec<String> = v["arms"]["panda"]["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let rank = |a: &str| v["arms"][a]["base_parameter_rank"].as_u64().unwrap() as usize;
    vec![
        (
            "panda.urdf",
            LoadOptions {
                joints: Some(panda),
                ..Default::default()
            },
            rank("panda"),
        ),
        ("ur5.urdf", LoadOptions::default(), rank("ur5")),
        (
            "puma560.urdf",
            LoadOptions {
                allow_triangle_violation: true,
                ..Default::default()
            },
            rank("puma560"),
        ),
    ]
}

fn state(rng: &mut Rng, n: usize, w: f64) -> Joints {
    let mut v = vec![0.0; n];
    rng.fill(&mut v, w);
    pad::<MAX_DOF>(&v)
}

#[test]
fn base_parameters_reproduce_the_full_model_of_each_shipped_arm() {
    assert_eq!(arms().iter().map(|a| a.2).collect::<Vec<_>>(), [43, 36, 36]);
    for (file, opts, rank) in arms() {
        let model = load_arm(robot(file), &opts).unwrap().model;
        let n = model.dof();
        for friction in [FrictionColumns::None, FrictionColumns::Viscous] {
            let full = RigidBodyArm::new(model.clone(), friction);
            let mut b = BaseParamArm::new(full.clone());
            assert_eq!(b.n_params(), rank + friction.per_joint() * n, "{file} {friction:?}");
            let mut rng = Rng::new(17);
            let mut worst = 0.0f64;
            // At the URDF's parameters, then at another theta_b (any theta_b is some
            // arm's, the lifted one).
            for round in 0..2 {
                if round == 1 {
                    let t = b.theta();
                    let r = b.n_params();
                    let other: Vec<f64> = (0..r).map(|k| t[k] * rng.range(0.5, 1.5)).collect();
                    b.set_theta(&pad_params(&other));
                }
                for _ in 0..20 {
                    let (q, qd) = (state(&mut rng, n, 3.0), state(&mut rng, n, 2.0));
                    let (xi, zeta) = (state(&mut rng, n, 2.0), state(&mut rng, n, 2.0));
                    let y_b = b.regressor(&q, &qd, &xi, &zeta) * b.theta();
                    let model_tau =
                        b.mass_matrix(&q) * zeta + (b.coriolis(&q, &qd) + b.friction()) * xi + b.gravity(&q);
                    let rnea = b.inverse_dynamics(&q, &qd, &xi, &zeta);
                    let scale = 1.0 + rnea.norm();
                    let d = (y_b - rnea).norm().max((model_tau - rnea).norm()) / scale;
                    worst = worst.max(d);
                    assert!(
                        d < 1e-10,
                        "{file} {friction:?} round {round}: |Y_b theta_b - tau| / |tau| = {d:e}"
                    );
                    if round == 0 {
                        // The URDF's own model, through all 10 n (+ friction) parameters.
                        let tau = full.inverse_dynamics(&q, &qd, &xi, &zeta);
                        assert!(
                            (y_b - tau).norm() < 1e-10 * (1.0 + tau.norm()),
                            "{file}: {y_b} vs {tau}"
                        );
                    }
                }
            }
            println!(
                "{file} {friction:?}: rank {} of {}, max |Y_b theta_b - tau| / (1 + |tau|) = {worst:.1e}",
                b.n_params(),
                full.n_params()
            );
        }
    }
}

/// x^T (M' - 2C) x = 0 on the lifted model at a theta_b other than the URDF's (M' by central
/// differences), so the passivity-based laws keep their property on base parameters.
#[test]
fn the_lifted_model_keeps_the_skew_property() {
    for (file, opts, _) in arms() {
        let model = load_arm(robot(file), &opts).unwrap().model;
        let n = model.dof();
        let mut b = BaseParamArm::new(RigidBodyArm::new(model, FrictionColumns::None));
        let t = b.theta();
        b.set_theta(&(t * 1.3));
        let mut rng = Rng::new(5);
        let h = 1e-6;
        for _ in 0..20 {
            let (q, qd, x) = (
                state(&mut rng, n, 3.0),
                state(&mut rng, n, 2.0),
                state(&mut rng, n, 1.0),
            );
            let mdot = (b.mass_matrix(&(q + qd * h)) - b.mass_matrix(&(q - qd * h))) / (2.0 * h);
            let nn = mdot - 2.0 * b.coriolis(&q, &qd);
            let quad = x.dot(&(nn * x));
            assert!(
                quad.abs() < 1e-6 * (1.0 + mdot.norm()),
                "{file}: x^T(M' - 2C)x = {quad}"
            );
            assert!(
                (nn + nn.transpose()).norm() < 1e-6 * (1.0 + mdot.norm()),
                "{file}: M' - 2C not skew"
            );
        }
    }
}

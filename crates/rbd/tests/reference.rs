//! Reference vectors computed with Pinocchio 4.1.0 (tests/data/serial-arm-vectors.json, a copy
//! of the project's shared reference): the PUMA 560 built from its standard DH table with
//! [`rbd::SerialModel::from_dh`] must reproduce M, C, g, RNEA, ABA and the Slotine-Li form at the
//! seeded states, and its ten parameters per body must be Pinocchio's.

mod common;
#[path = "common/facts.rs"]
mod facts;
#[path = "common/puma.rs"]
mod puma;

use common::*;
use puma::{f64s, puma, rows, vectors};
use rbd::{SerialModel, Workspace};
use serde_json::Value;

const TOL: f64 = 1e-9;

#[test]
fn puma560_from_dh_reproduces_pinocchio() {
    let data = vectors();
    let arm = &data["arms"]["puma560"];
    let model = puma(arm);
    assert_eq!(model.dof(), 6);
    check_arm(&model, arm);
}

#[test]
fn panda_and_ur5_from_their_urdf_numbers_reproduce_pinocchio() {
    let data = vectors();
    for (name, dof) in [("panda", 7), ("ur5", 6)] {
        let arm = &data["arms"][name];
        let model = facts::from_urdf_facts(name, arm);
        assert_eq!(model.dof(), dof);
        check_arm(&model, arm);
    }
}

/// pi, then M, C, g, RNEA, the Slotine-Li form and ABA at every seeded state.
fn check_arm(model: &SerialModel, arm: &Value) {
    model.check().unwrap();
    let n = model.dof();
    let name = &model.name;
    assert_close(&model.pi(), &f64s(&arm["pi"]), TOL, &format!("{name} pi"));
    let mut ws = Workspace::new(model);
    let cases = arm["vectors"].as_array().unwrap();
    assert!(cases.len() >= 4);
    for (k, v) in cases.iter().enumerate() {
        let [q, qd, qdd, xi, zeta, tau_in] = ["q", "qd", "qdd", "xi", "zeta", "tau_in"].map(|key| f64s(&v[key]));
        let m = mass_matrix(model, &mut ws, &q);
        let c = coriolis(model, &mut ws, &q, &qd);
        for i in 0..n {
            assert_close(
                m.row(i).transpose().as_slice(),
                &rows(&v["M"])[i],
                TOL,
                &format!("{name} case {k} M row {i}"),
            );
            assert_close(
                c.row(i).transpose().as_slice(),
                &rows(&v["C"])[i],
                TOL,
                &format!("{name} case {k} C row {i}"),
            );
        }
        assert_close(
            gravity(model, &mut ws, &q).as_slice(),
            &f64s(&v["g"]),
            TOL,
            &format!("{name} case {k} g"),
        );
        assert_close(
            rnea(model, &mut ws, &q, &qd, &qdd).as_slice(),
            &f64s(&v["rnea"]),
            TOL,
            &format!("{name} case {k} rnea"),
        );
        let mut sl = vec![0.0; n];
        rbd::rnea_two_velocity(model, &mut ws, &q, &qd, &xi, &zeta, &mut sl);
        assert_close(
            &sl,
            &f64s(&v["slotine_li_M_zeta_plus_C_xi_plus_g"]),
            TOL,
            &format!("{name} case {k} slotine-li"),
        );
        let qdd_out = aba(model, &mut ws, &q, &qd, &tau_in);
        assert_close(
            qdd_out.as_slice(),
            &f64s(&v["aba_qdd"]),
            TOL,
            &format!("{name} case {k} aba"),
        );
    }
}

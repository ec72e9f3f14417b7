//! Reference vectors computed with Pinocchio 4.1.0 (tests/data/serial-arm-vectors.json, a copy
//! of the project's shared reference): the PUMA 560 built from its standard DH table with
//! [`rbd::SerialModel::from_dh`] must reproduce M, C, g, RNEA, ABA and the Slotine-Li form at the
//! seeded states, and its ten parameters per body must be Pinocchio's.

mod common;

use common::*;
use nalgebra::{Matrix3, Vector3};
use rbd::{DhLink, Inertial, JointKind, Limits, SerialModel, Workspace};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn vectors() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/serial-arm-vectors.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(f64s).collect()
}

fn puma(arm: &Value) -> SerialModel {
    let facts = &arm["dh_facts"];
    assert!(facts["convention"].as_str().unwrap().starts_with("standard DH"));
    let links: Vec<DhLink> = facts["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            let c = f64s(&l["r_com_in_frame_i"]);
            let i = rows(&l["I_about_com_in_frame_i"]);
            let qlim = f64s(&l["qlim"]);
            DhLink {
                kind: JointKind::Revolute,
                d: l["d"].as_f64().unwrap(),
                a: l["a"].as_f64().unwrap(),
                alpha: l["alpha"].as_f64().unwrap(),
                theta: 0.0,
                inertial: Inertial::from_com(
                    l["m"].as_f64().unwrap(),
                    Vector3::new(c[0], c[1], c[2]),
                    Matrix3::from_fn(|r, k| i[r][k]),
                ),
                limits: Limits {
                    q_min: qlim[0],
                    q_max: qlim[1],
                    ..Limits::default()
                },
                viscous: 0.0,
                coulomb: 0.0,
            }
        })
        .collect();
    SerialModel::from_dh("puma560", &links, Vector3::new(0.0, 0.0, -9.81))
}

#[test]
fn puma560_from_dh_reproduces_pinocchio() {
    let data = vectors();
    let arm = &data["arms"]["puma560"];
    let model = puma(arm);
    model.check().unwrap();
    let n = model.dof();
    assert_eq!(n, 6);
    assert_close(&model.pi(), &f64s(&arm["pi"]), TOL, "pi");
    let mut ws = Workspace::new(&model);
    let cases = arm["vectors"].as_array().unwrap();
    assert!(cases.len() >= 4);
    for (k, v) in cases.iter().enumerate() {
        let [q, qd, qdd, xi, zeta, tau_in] = ["q", "qd", "qdd", "xi", "zeta", "tau_in"].map(|key| f64s(&v[key]));
        let m = mass_matrix(&model, &mut ws, &q);
        let c = coriolis(&model, &mut ws, &q, &qd);
        for i in 0..n {
            assert_close(
                m.row(i).transpose().as_slice(),
                &rows(&v["M"])[i],
                TOL,
                &format!("case {k} M row {i}"),
            );
            assert_close(
                c.row(i).transpose().as_slice(),
                &rows(&v["C"])[i],
                TOL,
                &format!("case {k} C row {i}"),
            );
        }
        assert_close(
            gravity(&model, &mut ws, &q).as_slice(),
            &f64s(&v["g"]),
            TOL,
            &format!("case {k} g"),
        );
        assert_close(
            rnea(&model, &mut ws, &q, &qd, &qdd).as_slice(),
            &f64s(&v["rnea"]),
            TOL,
            &format!("case {k} rnea"),
        );
        let mut sl = vec![0.0; n];
        rbd::rnea_two_velocity(&model, &mut ws, &q, &qd, &xi, &zeta, &mut sl);
        assert_close(
            &sl,
            &f64s(&v["slotine_li_M_zeta_plus_C_xi_plus_g"]),
            TOL,
            &format!("case {k} slotine-li"),
        );
        let qdd_out = aba(&model, &mut ws, &q, &qd, &tau_in);
        assert_close(qdd_out.as_slice(), &f64s(&v["aba_qdd"]), TOL, &format!("case {k} aba"));
    }
}

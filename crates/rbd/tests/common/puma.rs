//! The PUMA 560 of the reference vectors, from its standard DH table (shared by the reference
//! test and the benchmark example).
#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};
use rbd::{DhLink, Inertial, JointKind, Limits, SerialModel};
use serde_json::Value;

pub fn vectors() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/serial-arm-vectors.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

pub fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(f64s).collect()
}

pub fn puma(arm: &Value) -> SerialModel {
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

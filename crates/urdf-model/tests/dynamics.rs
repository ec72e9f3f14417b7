//! The shipped URDF files through rbd's algorithms reproduce Pinocchio's reference vectors
//! (Pinocchio 4.1 on the robots' published URDFs): M, C, g, RNEA, the Slotine-Li form
//! M zeta + C xi + g and ABA, at every seeded state, to 1e-9. This is the loader and the
//! dynamics together, as a user's `[arm] urdf = ...` will use them.

use rbd::{JointMatrix, SerialModel, Workspace};
use serde_json::Value;
use std::path::{Path, PathBuf};
use urdf_model::{load, LoadOptions};

const TOL: f64 = 1e-9;

fn robot(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots").join(name)
}

fn vectors() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../rbd/tests/data/serial-arm-vectors.json");
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn matrix_diff(m: &JointMatrix, want: &Value, n: usize) -> f64 {
    let rows = want.as_array().unwrap();
    assert_eq!(rows.len(), n);
    let mut d = 0.0f64;
    for (i, r) in rows.iter().enumerate() {
        for (j, x) in f64s(r).iter().enumerate() {
            d = d.max((m[(i, j)] - x).abs());
        }
    }
    d
}

fn check(model: &SerialModel, arm: &Value) {
    let n = model.dof();
    let mut ws = Workspace::new(model);
    let states = arm["vectors"].as_array().unwrap();
    assert!(!states.is_empty());
    for (k, v) in states.iter().enumerate() {
        let (q, qd, qdd) = (f64s(&v["q"]), f64s(&v["qd"]), f64s(&v["qdd"]));
        let (xi, zeta) = (f64s(&v["xi"]), f64s(&v["zeta"]));
        let mut m = JointMatrix::zeros();
        rbd::crba(model, &mut ws, &q, &mut m);
        let dm = matrix_diff(&m, &v["M"], n);
        let mut c = JointMatrix::zeros();
        rbd::coriolis_matrix(model, &mut ws, &q, &qd, &mut c);
        let dc = matrix_diff(&c, &v["C"], n);
        let mut out = vec![0.0; n];
        rbd::gravity(model, &mut ws, &q, &mut out);
        let dg = max_diff(&out, &f64s(&v["g"]));
        rbd::rnea(model, &mut ws, &q, &qd, &qdd, &mut out);
        let dr = max_diff(&out, &f64s(&v["rnea"]));
        rbd::rnea_two_velocity(model, &mut ws, &q, &qd, &xi, &zeta, &mut out);
        let ds = max_diff(&out, &f64s(&v["slotine_li_M_zeta_plus_C_xi_plus_g"]));
        rbd::aba(model, &mut ws, &q, &qd, &f64s(&v["tau_in"]), &mut out);
        let da = max_diff(&out, &f64s(&v["aba_qdd"]));
        eprintln!(
            "{} state {k}: |dM| {dm:.1e} |dC| {dc:.1e} |dg| {dg:.1e} |dRNEA| {dr:.1e} |dSL| {ds:.1e} |dABA| {da:.1e}",
            model.name
        );
        for (what, d) in [
            ("M", dm),
            ("C", dc),
            ("g", dg),
            ("RNEA", dr),
            ("M zeta + C xi + g", ds),
            ("ABA", da),
        ] {
            assert!(
                d < TOL,
                "{} state {k}: {what} differs from Pinocchio's by {d:e}",
                model.name
            );
        }
    }
}

fn chain(arm: &Value) -> LoadOptions {
    LoadOptions {
        joints: Some(
            arm["reduced_joint_names"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap().to_string())
                .collect(),
        ),
        ..Default::default()
    }
}

#[test]
fn panda_urdf_reproduces_pinocchio_through_rbd() {
    let v = vectors();
    let arm = &v["arms"]["panda"];
    check(&load(robot("panda.urdf"), &chain(arm)).unwrap(), arm);
}

#[test]
fn ur5_urdf_reproduces_pinocchio_through_rbd() {
    let v = vectors();
    let arm = &v["arms"]["ur5"];
    check(&load(robot("ur5.urdf"), &chain(arm)).unwrap(), arm);
}

#[test]
fn puma560_urdf_reproduces_pinocchio_through_rbd() {
    let v = vectors();
    let opts = LoadOptions {
        allow_triangle_violation: true,
        ..Default::default()
    };
    check(&load(robot("puma560.urdf"), &opts).unwrap(), &v["arms"]["puma560"]);
}

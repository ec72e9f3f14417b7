//! `armctl dynamics` on the shipped URDFs prints Pinocchio's numbers, and refuses bad input with
//! exit code 2 and a message naming it.

mod common;
use common::*;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn reference() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/rbd/tests/data/serial-arm-vectors.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn csv(v: &Value) -> String {
    let xs: Vec<String> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{:e}", x.as_f64().unwrap()))
        .collect();
    xs.join(",")
}

fn robot(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("robots")
        .join(name)
        .display()
        .to_string()
}

fn max_diff(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).map(|(p, q)| max_diff(p, q)).fold(0.0, f64::max)
        }
        _ => (a.as_f64().unwrap() - b.as_f64().unwrap()).abs(),
    }
}

#[test]
fn dynamics_of_the_panda_urdf_prints_pinocchios_numbers() {
    let r = reference();
    let arm = &r["arms"]["panda"];
    let v = &arm["vectors"][0];
    let joints: Vec<&str> = arm["reduced_joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let o = Command::new(ARMCTL)
        .args([
            "dynamics",
            &robot("panda.urdf"),
            "--json",
            "--joints",
            &joints.join(","),
        ])
        .args(["--q", &csv(&v["q"]), "--qd", &csv(&v["qd"]), "--qdd", &csv(&v["qdd"])])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let got: Value = serde_json::from_slice(&o.stdout).unwrap();
    for (key, want) in [("M", "M"), ("C", "C"), ("g", "g"), ("rnea", "rnea")] {
        let d = max_diff(&got[key], &v[want]);
        assert!(d < 1e-9, "{key}: differs from Pinocchio's by {d:e}");
    }
    assert!(max_diff(&got["aba_qdd"], &v["qdd"]) < 1e-9, "ABA does not invert RNEA");
    let d = max_diff(&got["regressor_Y"], &v["regressor_Y"]);
    assert!(d < 1e-9, "regressor differs from Pinocchio's by {d:e}");
    assert_eq!(got["base_parameter_rank"], arm["base_parameter_rank"]);
    assert_eq!(got["locked"][0][0], "panda_finger_joint1");
}

#[test]
fn dynamics_refuses_bad_input_with_exit_code_2() {
    let ur5 = robot("ur5.urdf");
    for (args, want) in [
        (vec!["--q", "0,0,0,0,0"], "--q: 5 values given for 6 actuated joints"),
        (
            vec!["--q", "0,0,0,0,0,0", "--qd", "0,0,0,0,0,inf"],
            "--qd: value inf of joint 6 is not finite",
        ),
        (vec!["--q", "0,0,0,0,0,0", "--joints", "nope"], "nope"),
    ] {
        let o = Command::new(ARMCTL)
            .args(["dynamics", &ur5])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o)
        );
    }
    let o = Command::new(ARMCTL)
        .args(["dynamics", "no/such.urdf", "--q", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no/such.urdf"),
        "{}",
        text(&o)
    );
}

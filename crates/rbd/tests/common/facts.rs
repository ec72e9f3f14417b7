//! The Panda and the UR5 of the reference vectors, built from the URDF numbers the reference
//! file lists (`urdf_facts`): a minimal stand-in for the URDF loader, enough to check the
//! algorithms on URDF-style frames (rpy placements, inertial frames, fixed and locked joints
//! merged into their parent body).
#![allow(dead_code)]

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rbd::{Inertial, Joint, JointKind, Limits, SerialModel};
use serde_json::Value;

use super::puma::f64s;

fn origin(xyz: &Value, rpy: &Value) -> Isometry3<f64> {
    let (t, r) = (f64s(xyz), f64s(rpy));
    // URDF rpy: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll), nalgebra's Euler order.
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
    )
}

pub fn from_urdf_facts(name: &str, arm: &Value) -> SerialModel {
    let facts = &arm["urdf_facts"];
    let actuated: Vec<String> = arm["reduced_joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let joints = facts["joints"].as_array().unwrap();
    let children: Vec<&str> = joints.iter().map(|j| j["child"].as_str().unwrap()).collect();
    let links = facts["links"].as_array().unwrap();
    // Each link belongs to a body (None: the base) at a fixed pose in that body's frame.
    let mut owner: HashMap<String, (Option<usize>, Isometry3<f64>)> = HashMap::new();
    for l in links {
        let n = l["name"].as_str().unwrap();
        if !children.contains(&n) {
            owner.insert(n.to_string(), (None, Isometry3::identity()));
        }
    }
    let mut out: Vec<Joint> = Vec::new();
    let mut done = vec![false; joints.len()];
    while done.iter().any(|d| !d) {
        let mut progressed = false;
        for (k, j) in joints.iter().enumerate() {
            let Some(&(body, pose)) = (!done[k]).then(|| owner.get(j["parent"].as_str().unwrap())).flatten() else {
                continue;
            };
            done[k] = true;
            progressed = true;
            let placement = pose * origin(&j["origin_xyz"], &j["origin_rpy"]);
            let jname = j["name"].as_str().unwrap();
            let child = j["child"].as_str().unwrap().to_string();
            if let Some(index) = actuated.iter().position(|a| a == jname) {
                assert_eq!(index, out.len(), "joints listed in chain order");
                assert_eq!(body, index.checked_sub(1), "{jname}: a serial chain");
                let a = f64s(&j["axis"]);
                let lim = &j["limit"];
                out.push(Joint {
                    name: jname.to_string(),
                    kind: if j["type"] == "prismatic" {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    axis: Vector3::new(a[0], a[1], a[2]).normalize(),
                    placement,
                    limits: Limits {
                        q_min: lim["lower"].as_f64().unwrap(),
                        q_max: lim["upper"].as_f64().unwrap(),
                        qd_max: lim["velocity"].as_f64().unwrap(),
                        tau_max: lim["effort"].as_f64().unwrap(),
                    },
                    viscous: 0.0,
                    coulomb: 0.0,
                    body_name: child.clone(),
                    inertial: Inertial { pi: [0.0; 10] },
                });
                owner.insert(child, (Some(index), Isometry3::identity()));
            } else {
                // Fixed, or locked at zero: part of the parent's body.
                owner.insert(child, (body, placement));
            }
        }
        assert!(progressed, "joints whose parent is no link");
    }
    for l in links {
        let (Some(body), pose) = owner[l["name"].as_str().unwrap()] else {
            continue;
        };
        let inertial = &l["inertial"];
        if inertial.is_null() {
            continue;
        }
        let i = &inertial["inertia"];
        let v = |k: &str| i[k].as_f64().unwrap();
        let frame = origin(&inertial["origin_xyz"], &inertial["origin_rpy"]);
        let r = frame.rotation.to_rotation_matrix().into_inner();
        let i_c = Matrix3::new(
            v("ixx"),
            v("ixy"),
            v("ixz"),
            v("ixy"),
            v("iyy"),
            v("iyz"),
            v("ixz"),
            v("iyz"),
            v("izz"),
        );
        let b = Inertial::from_com(
            inertial["mass"].as_f64().unwrap(),
            frame.translation.vector,
            r * i_c * r.transpose(),
        );
        out[body].inertial = out[body].inertial.plus(&b.transformed(&pose));
    }
    SerialModel {
        name: name.to_string(),
        joints: out,
        gravity: Vector3::new(0.0, 0.0, -9.81),
    }
}

//! Serial models from a standard (distal) Denavit-Hartenberg table, as robotics textbooks and
//! the Robotics Toolbox give arms like the PUMA 560.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::model::{Inertial, Joint, JointKind, Limits, SerialModel};

/// One row of a standard DH table: ^{i-1}T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), with
/// theta_i = q_i + `theta` for a revolute joint and d_i = q_i + `d` for a prismatic one.
#[derive(Debug, Clone, PartialEq)]
pub struct DhLink {
    pub kind: JointKind,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    /// The joint angle's offset (revolute) or the fixed angle (prismatic).
    pub theta: f64,
    /// Link i's dynamic parameters about DH frame i (the link's distal frame), as DH tables
    /// list them.
    pub inertial: Inertial,
    pub limits: Limits,
    pub viscous: f64,
    pub coulomb: f64,
}

impl SerialModel {
    /// The model of a standard DH chain. Body i's frame is DH frame i-1 after the joint's
    /// motion (rotated by theta_i about, or translated by d_i along, z_{i-1}); the rest of the
    /// row (Tz(d) for a revolute joint, Tx(a) Rx(alpha)) goes into the next joint's placement
    /// and into the transform of link i's inertia from frame i to the body frame. Joints are
    /// named `joint1..`, bodies `link1..`. The last frame (the flange, frame n) is body n's
    /// frame times that same rest-of-row transform, [`SerialModel::dh_tail`].
    pub fn from_dh(name: &str, links: &[DhLink], gravity: Vector3<f64>) -> SerialModel {
        let mut joints = Vec::with_capacity(links.len());
        let mut prev_tail = Isometry3::identity();
        for (i, l) in links.iter().enumerate() {
            let z = Vector3::z_axis();
            // The constant part of Rz(theta) Tz(d) before the joint's own motion.
            let offset = match l.kind {
                JointKind::Revolute => {
                    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&z, l.theta))
                }
                JointKind::Prismatic => Isometry3::from_parts(
                    Translation3::new(0.0, 0.0, l.d),
                    UnitQuaternion::from_axis_angle(&z, l.theta),
                ),
            };
            let tail = Self::dh_tail(l);
            joints.push(Joint {
                name: format!("joint{}", i + 1),
                kind: l.kind,
                axis: Vector3::z(),
                placement: prev_tail * offset,
                limits: l.limits,
                viscous: l.viscous,
                coulomb: l.coulomb,
                body_name: format!("link{}", i + 1),
                inertial: l.inertial.transformed(&tail),
            });
            prev_tail = tail;
        }
        SerialModel {
            name: name.to_string(),
            joints,
            gravity,
        }
    }

    /// DH frame i in body i's frame: Tz(d_i) Tx(a_i) Rx(alpha_i) for a revolute joint,
    /// Tx(a_i) Rx(alpha_i) for a prismatic one.
    pub fn dh_tail(l: &DhLink) -> Isometry3<f64> {
        let dz = if l.kind == JointKind::Revolute { l.d } else { 0.0 };
        Isometry3::from_parts(
            Translation3::new(l.a, 0.0, dz),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), l.alpha),
        )
    }
}

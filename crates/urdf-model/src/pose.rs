//! URDF poses as rigid transforms.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// URDF's roll-pitch-yaw: fixed-axis rotations about x, then y, then z of the parent frame,
/// R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy(r: f64, p: f64, y: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r)
}

/// `<origin xyz rpy>`: maps coordinates in the child frame to the parent frame,
/// x_parent = R x_child + xyz.
pub fn origin(o: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *o.xyz;
    let [r, p, w] = *o.rpy;
    Isometry3::from_parts(Translation3::new(x, y, z), rpy(r, p, w))
}

/// The motion of a 1-DOF joint at position `q` about/along its unit `axis`.
pub fn motion(prismatic: bool, axis: &Vector3<f64>, q: f64) -> Isometry3<f64> {
    if prismatic {
        Isometry3::from_parts(Translation3::from(axis * q), UnitQuaternion::identity())
    } else {
        let axis = nalgebra::Unit::new_unchecked(*axis);
        Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn rpy_is_fixed_axis_xyz() {
        let (r, p, y): (f64, f64, f64) = (0.3, -0.5, 1.2);
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
        let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
        let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
        let want = rz * ry * rx;
        let got = rpy(r, p, y).to_rotation_matrix().into_inner();
        assert!((got - want).norm() < 1e-15, "{got} vs {want}");
        // nalgebra's Euler angles are the same convention.
        let ne = UnitQuaternion::from_euler_angles(r, p, y);
        assert!(ne.angle_to(&rpy(r, p, y)) < 1e-15);
    }
}

//! A link's `<inertial>`: its physical consistency, and its ten parameters in a body frame.

use nalgebra::{Isometry3, Matrix3};
use rbd::Inertial;

/// Why a rotational inertia about the centre of mass is no rigid body's.
#[derive(Debug, Clone, PartialEq)]
pub enum InertiaDefect {
    NotFinite,
    /// An eigenvalue below zero: not positive semi-definite.
    NotPositive([f64; 3]),
    /// One principal moment larger than the sum of the other two.
    Triangle([f64; 3]),
}

impl std::fmt::Display for InertiaDefect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotFinite => write!(f, "inertia must be finite"),
            Self::NotPositive(l) => write!(
                f,
                "inertia about the centre of mass must be positive semi-definite \
                 (principal moments {:.6e}, {:.6e}, {:.6e})",
                l[0], l[1], l[2]
            ),
            Self::Triangle(l) => write!(
                f,
                "inertia violates the triangle inequality: principal moments {:.6e} + {:.6e} < \
                 {:.6e} (no rigid body has them; published parameter sets sometimes do, and \
                 the loader's allow_triangle_violation accepts them)",
                l[0], l[1], l[2]
            ),
        }
    }
}

/// The rotational inertia about the centre of mass of a real body: symmetric positive
/// semi-definite (a point mass has zero inertia) with principal moments that satisfy the
/// triangle inequality I_a + I_b >= I_c (each I_k = sum of m r^2 over the two other axes).
/// Both boundaries (a point mass, a thin rod, a flat plate) are allowed, to a relative
/// `rbd::consistency::INERTIA_TOLERANCE` of the trace: the decision is rbd's
/// ([`rbd::consistency::check_rotational_inertia`]), so every body loaded here passes
/// `rbd::check_body`, the check the drift protections use.
pub fn check_inertia(i_c: &Matrix3<f64>) -> Result<(), InertiaDefect> {
    use rbd::Inconsistency;
    match rbd::consistency::check_rotational_inertia(i_c, 0.0) {
        Ok(()) => Ok(()),
        Err(Inconsistency::InertiaNotPositiveSemiDefinite { principal }) => Err(InertiaDefect::NotPositive(principal)),
        Err(Inconsistency::TriangleInequality { principal }) => Err(InertiaDefect::Triangle(principal)),
        // Not finite (the mass is not part of the tensor).
        Err(_) => Err(InertiaDefect::NotFinite),
    }
}

/// The URDF's tensor: `<inertia ixx ixy ixz iyy iyz izz>`, about the centre of mass, in the
/// `<inertial><origin>` frame.
pub fn tensor(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
}

/// A body of mass `m` and inertia `i_c` about its centre of mass, both in the frame `com`
/// (the centre of mass is com's origin), as ten parameters about the origin of the frame in
/// which `com` is expressed.
pub fn in_frame(m: f64, i_c: &Matrix3<f64>, com: &Isometry3<f64>) -> Inertial {
    let r = com.rotation.to_rotation_matrix().into_inner();
    Inertial::from_com(m, com.translation.vector, r * i_c * r.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consistency_accepts_real_bodies_and_rejects_others() {
        // A solid box, a thin rod (0, I, I), a flat plate (a, b, a + b), a point mass.
        let box_ = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.2, 0.25));
        for ok in [
            box_,
            Matrix3::from_diagonal(&nalgebra::Vector3::new(0.0, 0.3, 0.3)),
            Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.2, 0.3)),
            Matrix3::zeros(),
        ] {
            assert_eq!(check_inertia(&ok), Ok(()), "{ok}");
        }
        // The same box rotated is still a box.
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -1.0, 2.0).into_inner();
        assert_eq!(check_inertia(&(rot * box_ * rot.transpose())), Ok(()));
        let neg = Matrix3::from_diagonal(&nalgebra::Vector3::new(-0.1, 0.2, 0.25));
        assert!(matches!(check_inertia(&neg), Err(InertiaDefect::NotPositive(_))));
        let tri = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.1, 0.3));
        assert!(matches!(check_inertia(&tri), Err(InertiaDefect::Triangle(_))));
        let mut nan = box_;
        nan[(0, 1)] = f64::NAN;
        assert_eq!(check_inertia(&nan), Err(InertiaDefect::NotFinite));
    }
}

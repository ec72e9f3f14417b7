//! What a serial arm is: its joints and bodies, constant during a run.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Largest number of actuated joints a model has (the wire's `msgs::MAX_DOF`).
pub const MAX_DOF: usize = 7;

/// The ten dynamic parameters of a rigid body about its frame's origin, in Pinocchio's order
/// `[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`: mass, first moment of mass
/// (c is the centre of mass) and the rotational inertia about the frame's origin (not about
/// the centre of mass), expressed in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    pub pi: [f64; 10],
}

impl Inertial {
    /// From mass `m`, centre of mass `c` and the inertia `i_c` about the centre of mass, all in
    /// the body frame (parallel axis theorem: I_o = I_c + m (c^T c 1 - c c^T)).
    pub fn from_com(m: f64, c: Vector3<f64>, i_c: Matrix3<f64>) -> Self {
        let i_o = i_c + m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
        Self {
            pi: [
                m,
                m * c.x,
                m * c.y,
                m * c.z,
                i_o[(0, 0)],
                i_o[(0, 1)],
                i_o[(1, 1)],
                i_o[(0, 2)],
                i_o[(1, 2)],
                i_o[(2, 2)],
            ],
        }
    }

    pub fn mass(&self) -> f64 {
        self.pi[0]
    }

    /// m c, the first moment of mass.
    pub fn first_moment(&self) -> Vector3<f64> {
        Vector3::new(self.pi[1], self.pi[2], self.pi[3])
    }

    /// The rotational inertia about the frame's origin.
    pub fn inertia_origin(&self) -> Matrix3<f64> {
        let p = &self.pi;
        Matrix3::new(p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9])
    }

    /// The parameters of the same body seen from another frame: `x` maps this body's frame to
    /// the new one (for merging a fixed child into its parent: x = the fixed joint's placement).
    pub fn transformed(&self, x: &Isometry3<f64>) -> Self {
        let m = self.mass();
        if m == 0.0 && self.inertia_origin() == Matrix3::zeros() {
            return *self;
        }
        let r = x.rotation.to_rotation_matrix().into_inner();
        let p = x.translation.vector;
        // About the centre of mass, rotated, then shifted to the new origin.
        let h = self.first_moment();
        let c = if m > 0.0 { h / m } else { Vector3::zeros() };
        let i_c = self.inertia_origin() - m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
        Self::from_com(m, r * c + p, r * i_c * r.transpose())
    }

    /// The sum of two bodies rigidly joined, both about the same frame.
    pub fn plus(&self, other: &Self) -> Self {
        let mut pi = self.pi;
        for (a, b) in pi.iter_mut().zip(other.pi) {
            *a += b;
        }
        Self { pi }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// Limits of one joint; infinite where unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub q_min: f64,
    pub q_max: f64,
    /// |q'| <= qd_max.
    pub qd_max: f64,
    /// |tau| <= tau_max (effort).
    pub tau_max: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            q_min: f64::NEG_INFINITY,
            q_max: f64::INFINITY,
            qd_max: f64::INFINITY,
            tau_max: f64::INFINITY,
        }
    }
}

/// One actuated joint and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Unit axis in the joint's own frame.
    pub axis: Vector3<f64>,
    /// Body i-1's frame (the base for the first joint) to this joint's frame at q = 0.
    pub placement: Isometry3<f64>,
    pub limits: Limits,
    /// Viscous friction coefficient F_v (tau_f = F_v q' + F_c sign(q')), N m s/rad.
    pub viscous: f64,
    /// Coulomb friction F_c, N m.
    pub coulomb: f64,
    /// Name of the body (link) this joint moves.
    pub body_name: String,
    /// That body's dynamic parameters about the joint's (= body's) frame.
    pub inertial: Inertial,
}

/// A serial arm: joints 1..=n from the base outwards, each moving one body.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialModel {
    pub name: String,
    pub joints: Vec<Joint>,
    /// Gravitational acceleration in the base frame, m/s^2 (e.g. (0, 0, -9.81)).
    pub gravity: Vector3<f64>,
}

impl SerialModel {
    /// Number of actuated joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The inertial parameters of every body, stacked: theta = [pi_1, ..., pi_n] (10 n).
    pub fn pi(&self) -> Vec<f64> {
        self.joints.iter().flat_map(|j| j.inertial.pi).collect()
    }

    /// Why this model cannot be used: n outside 1..=MAX_DOF, an axis that is not a unit vector,
    /// a non-finite number.
    pub fn check(&self) -> Result<(), String> {
        let n = self.dof();
        if n == 0 || n > MAX_DOF {
            return Err(format!("{n} actuated joints; 1..={MAX_DOF} are supported"));
        }
        for j in &self.joints {
            if !(j.axis.iter().all(|x| x.is_finite()) && (j.axis.norm() - 1.0).abs() < 1e-9) {
                return Err(format!(
                    "joint {}: axis {:?} is not a unit vector",
                    j.name,
                    j.axis.as_slice()
                ));
            }
            if !j.inertial.pi.iter().all(|x| x.is_finite()) {
                return Err(format!(
                    "joint {}: body {} has non-finite inertial parameters",
                    j.name, j.body_name
                ));
            }
        }
        if !self.gravity.iter().all(|x| x.is_finite()) {
            return Err("gravity is not finite".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_axis_and_transforms_keep_the_body() {
        let c = Vector3::new(0.1, -0.2, 0.3);
        let i_c = Matrix3::new(0.5, 0.01, 0.02, 0.01, 0.4, 0.03, 0.02, 0.03, 0.3);
        let b = Inertial::from_com(2.0, c, i_c);
        assert_eq!(b.first_moment(), 2.0 * c);
        // A transform and its inverse give the body back.
        let x = Isometry3::new(Vector3::new(0.3, 0.1, -0.5), Vector3::new(0.2, -0.4, 1.1));
        let back = b.transformed(&x).transformed(&x.inverse());
        for (a, b) in back.pi.iter().zip(b.pi) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }
}

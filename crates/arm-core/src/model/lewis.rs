//! Lewis 2-link planar arm with point masses at the link ends (docs/EQUATIONS.md, "Lewis arm").
//! Joints about +z, gravity along -y, q measured from the horizontal.

use super::{ArmModel, MatN, VecN};
use nalgebra::{SMatrix, SVector};

/// theta = (m1, m2): the link-end masses; a1, a2 and g are geometry. Frictionless (F = 0), as in
/// the lecture.
#[derive(Debug, Clone, PartialEq)]
pub struct LewisArm {
    pub a1: f64,
    pub a2: f64,
    pub gravity: f64,
    pub m1: f64,
    pub m2: f64,
}

impl LewisArm {
    /// The lecture values: m1 = 0.8, m2 = 2.3 kg, a1 = a2 = 1 m, g = 9.8, no friction.
    pub fn lecture() -> Self {
        Self {
            a1: 1.0,
            a2: 1.0,
            gravity: 9.8,
            m1: 0.8,
            m2: 2.3,
        }
    }
}

impl ArmModel<2, 2> for LewisArm {
    fn kind(&self) -> &'static str {
        "lewis"
    }
    fn param_names(&self) -> &[&'static str] {
        &["m1", "m2"]
    }
    /// The two masses.
    fn nonnegative(&self) -> [bool; 2] {
        [true, true]
    }
    fn theta(&self) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(self.m1, self.m2)
    }
    fn set_theta(&mut self, t: &SVector<f64, 2>) {
        (self.m1, self.m2) = (t[0], t[1]);
    }
    // M11 = (m1+m2) a1^2 + m2 a2^2 + 2 m2 a1 a2 c2, M12 = m2 a2^2 + m2 a1 a2 c2, M22 = m2 a2^2
    fn mass_matrix(&self, q: &VecN<2>) -> MatN<2> {
        let (a1, a2, m1, m2) = (self.a1, self.a2, self.m1, self.m2);
        let c2 = q[1].cos();
        let m12 = m2 * a2 * a2 + m2 * a1 * a2 * c2;
        MatN::<2>::new(
            (m1 + m2) * a1 * a1 + m2 * a2 * a2 + 2.0 * m2 * a1 * a2 * c2,
            m12,
            m12,
            m2 * a2 * a2,
        )
    }
    // Christoffel form with h = m2 a1 a2 sin q2: C = [[-h q2', -h (q1'+q2')], [h q1', 0]]
    fn coriolis(&self, q: &VecN<2>, qd: &VecN<2>) -> MatN<2> {
        let h = self.m2 * self.a1 * self.a2 * q[1].sin();
        MatN::<2>::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
    }
    // g1 = (m1+m2) g a1 c1 + m2 g a2 c12, g2 = m2 g a2 c12
    fn gravity(&self, q: &VecN<2>) -> VecN<2> {
        let (c1, c12) = (q[0].cos(), (q[0] + q[1]).cos());
        let g = self.gravity;
        VecN::<2>::new(
            (self.m1 + self.m2) * g * self.a1 * c1 + self.m2 * g * self.a2 * c12,
            self.m2 * g * self.a2 * c12,
        )
    }
    fn friction(&self) -> MatN<2> {
        MatN::<2>::zeros()
    }
    fn potential_energy(&self, q: &VecN<2>) -> f64 {
        let g = self.gravity;
        (self.m1 + self.m2) * g * self.a1 * q[0].sin() + self.m2 * g * self.a2 * (q[0] + q[1]).sin()
    }
    fn regressor(&self, q: &VecN<2>, qd: &VecN<2>, xi: &VecN<2>, zeta: &VecN<2>) -> SMatrix<f64, 2, 2> {
        let (a1, a2, g) = (self.a1, self.a2, self.gravity);
        let (c1, c2, s2, c12) = (q[0].cos(), q[1].cos(), q[1].sin(), (q[0] + q[1]).cos());
        let hs = a1 * a2 * s2; // h / m2
                               // column m1: only the a1^2 inertia and the a1 c1 gravity of the first joint
        let y11 = a1 * a1 * zeta[0] + g * a1 * c1;
        // column m2
        let y12 = (a1 * a1 + a2 * a2 + 2.0 * a1 * a2 * c2) * zeta[0] + (a2 * a2 + a1 * a2 * c2) * zeta[1]
            - hs * qd[1] * xi[0]
            - hs * (qd[0] + qd[1]) * xi[1]
            + g * (a1 * c1 + a2 * c12);
        let y22 = (a2 * a2 + a1 * a2 * c2) * zeta[0] + a2 * a2 * zeta[1] + hs * qd[0] * xi[0] + g * a2 * c12;
        SMatrix::<f64, 2, 2>::new(y11, y12, 0.0, y22)
    }
}

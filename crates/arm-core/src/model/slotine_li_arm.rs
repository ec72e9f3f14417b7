//! Slotine-Li 2-link arm in a horizontal plane (no gravity), written in the lumped parameters
//! a1..a4 (Slotine and Li, Applied Nonlinear Control, example 9.1; docs/EQUATIONS.md).

use super::{ArmModel, MatN, VecN};
use nalgebra::{SMatrix, SVector};

/// theta = (a1, a2, a3, a4). Frictionless (F = 0), as in the textbook example.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotineLiArm {
    pub a: [f64; 4],
}

impl SlotineLiArm {
    /// Textbook values: m1 = 1, l1 = 1, me = 2, delta_e = 30 deg, I1 = 0.12, lc1 = 0.5,
    /// Ie = 0.25, lce = 0.6, giving a = (3.34, 0.97, 1.0392, 0.60).
    pub fn textbook() -> Self {
        let (m1, l1, me, de, i1, lc1, ie, lce) = (1.0f64, 1.0f64, 2.0f64, 30f64.to_radians(), 0.12, 0.5, 0.25, 0.6);
        Self {
            a: [
                i1 + m1 * lc1 * lc1 + ie + me * lce * lce + me * l1 * l1,
                ie + me * lce * lce,
                me * l1 * lce * de.cos(),
                me * l1 * lce * de.sin(),
            ],
        }
    }
}

impl ArmModel<2, 4> for SlotineLiArm {
    fn kind(&self) -> &'static str {
        "slotine_li"
    }
    fn param_names(&self) -> &[&'static str] {
        &["a1", "a2", "a3", "a4"]
    }
    /// A1, a2 (inertias); a3, a4 carry cos/sin of the offset angle.
    fn nonnegative(&self) -> [bool; 4] {
        [true, true, false, false]
    }
    fn theta(&self) -> SVector<f64, 4> {
        SVector::<f64, 4>::from_column_slice(&self.a)
    }
    fn set_theta(&mut self, t: &SVector<f64, 4>) {
        self.a = [t[0], t[1], t[2], t[3]];
    }
    // H11 = a1 + 2 a3 c2 + 2 a4 s2, H12 = a2 + a3 c2 + a4 s2, H22 = a2
    fn mass_matrix(&self, q: &VecN<2>) -> MatN<2> {
        let [a1, a2, a3, a4] = self.a;
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let h12 = a2 + a3 * c2 + a4 * s2;
        MatN::<2>::new(a1 + 2.0 * a3 * c2 + 2.0 * a4 * s2, h12, h12, a2)
    }
    // h = a3 s2 - a4 c2, C = [[-h q2', -h (q1' + q2')], [h q1', 0]]
    fn coriolis(&self, q: &VecN<2>, qd: &VecN<2>) -> MatN<2> {
        let h = self.a[2] * q[1].sin() - self.a[3] * q[1].cos();
        MatN::<2>::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
    }
    fn gravity(&self, _q: &VecN<2>) -> VecN<2> {
        VecN::<2>::zeros()
    }
    fn friction(&self) -> MatN<2> {
        MatN::<2>::zeros()
    }
    fn potential_energy(&self, _q: &VecN<2>) -> f64 {
        0.0
    }
    fn regressor(&self, q: &VecN<2>, qd: &VecN<2>, xi: &VecN<2>, zeta: &VecN<2>) -> SMatrix<f64, 2, 4> {
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let (w1, w12) = (qd[0], qd[0] + qd[1]);
        // d(h)/d(a3) = s2, d(h)/d(a4) = -c2
        let y13 = 2.0 * c2 * zeta[0] + c2 * zeta[1] - s2 * qd[1] * xi[0] - s2 * w12 * xi[1];
        let y14 = 2.0 * s2 * zeta[0] + s2 * zeta[1] + c2 * qd[1] * xi[0] + c2 * w12 * xi[1];
        let y23 = c2 * zeta[0] + s2 * w1 * xi[0];
        let y24 = s2 * zeta[0] - c2 * w1 * xi[0];
        SMatrix::<f64, 2, 4>::from_row_slice(&[
            zeta[0],
            zeta[1],
            y13,
            y14, //
            0.0,
            zeta[0] + zeta[1],
            y23,
            y24,
        ])
    }
}

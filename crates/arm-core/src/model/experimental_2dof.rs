//! The experimental 2-DOF arm of source 000 (horizontal, absolute joint angles): with
//! c21 = cos(q2 - q1), s21 = sin(q2 - q1),
//!   a1 q1'' + (a3 c21 + a4 s21) q2'' - a3 s21 q2'^2 + a4 c21 q2'^2 = tau1,
//!   (a3 c21 + a4 s21) q1'' + a2 q2'' + a3 s21 q1'^2 - a4 c21 q1'^2 = tau2,
//! C(1,2) = (a4 c21 - a3 s21) q2', C(2,1) = (a3 s21 - a4 c21) q1', C(1,1) = C(2,2) = 0.

use super::{ArmModel, MatN, VecN};
use nalgebra::{SMatrix, SVector};

/// theta = (a1, a2, a3, a4); the load is part of the second link.
#[derive(Debug, Clone, PartialEq)]
pub struct Experimental2Dof {
    pub a: [f64; 4],
}

impl Experimental2Dof {
    /// Illustrative values (the source gives none): a = (2.0, 0.5, 0.3, 0.1).
    pub fn illustrative() -> Self {
        Self {
            a: [2.0, 0.5, 0.3, 0.1],
        }
    }
}

impl ArmModel<2, 4> for Experimental2Dof {
    fn kind(&self) -> &'static str {
        "experimental_2dof"
    }
    fn param_names(&self) -> &[&'static str] {
        &["a1", "a2", "a3", "a4"]
    }
    /// A1, a2 (diagonal of M); a3, a4 coupling terms of either sign.
    fn nonnegative(&self) -> [bool; 4] {
        [true, true, false, false]
    }
    fn theta(&self) -> SVector<f64, 4> {
        SVector::<f64, 4>::from_column_slice(&self.a)
    }
    fn set_theta(&mut self, t: &SVector<f64, 4>) {
        self.a = [t[0], t[1], t[2], t[3]];
    }
    fn mass_matrix(&self, q: &VecN<2>) -> MatN<2> {
        let [a1, a2, a3, a4] = self.a;
        let (s21, c21) = (q[1] - q[0]).sin_cos();
        let m12 = a3 * c21 + a4 * s21;
        MatN::<2>::new(a1, m12, m12, a2)
    }
    fn coriolis(&self, q: &VecN<2>, qd: &VecN<2>) -> MatN<2> {
        let [_, _, a3, a4] = self.a;
        let (s21, c21) = (q[1] - q[0]).sin_cos();
        let h = a4 * c21 - a3 * s21; // d(M12)/d(q2 - q1)
        MatN::<2>::new(0.0, h * qd[1], -h * qd[0], 0.0)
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
    // Y of (11): Y11 = zeta1, Y13 = c21 zeta2 - s21 q2' xi2, Y14 = s21 zeta2 + c21 q2' xi2,
    // Y22 = zeta2, Y23 = c21 zeta1 + s21 q1' xi1, Y24 = s21 zeta1 - c21 q1' xi1.
    fn regressor(&self, q: &VecN<2>, qd: &VecN<2>, xi: &VecN<2>, zeta: &VecN<2>) -> SMatrix<f64, 2, 4> {
        let (s21, c21) = (q[1] - q[0]).sin_cos();
        SMatrix::<f64, 2, 4>::from_row_slice(&[
            zeta[0],
            0.0,
            c21 * zeta[1] - s21 * qd[1] * xi[1],
            s21 * zeta[1] + c21 * qd[1] * xi[1],
            0.0,
            zeta[1],
            c21 * zeta[0] + s21 * qd[0] * xi[0],
            s21 * zeta[0] - c21 * qd[0] * xi[0],
        ])
    }
}

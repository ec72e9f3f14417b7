//! 1-DOF link under gravity (source 001): I q'' + F q' + m g d sin q = tau.
//! q is measured from the hanging-down position.

use super::{ArmModel, MatN, VecN};
use nalgebra::{SMatrix, SVector};

/// theta = (I, F, m g d).
#[derive(Debug, Clone, PartialEq)]
pub struct Link1 {
    pub inertia: f64,
    pub friction: f64,
    pub mgd: f64,
}

impl Link1 {
    /// Course values of source 001: I = 0.3, F = 0.1, m g d = 2.943.
    pub fn course() -> Self {
        Self {
            inertia: 0.3,
            friction: 0.1,
            mgd: 2.943,
        }
    }
}

impl ArmModel<1, 3> for Link1 {
    fn kind(&self) -> &'static str {
        "link1"
    }
    fn param_names(&self) -> &[&'static str] {
        &["I", "F", "mgd"]
    }
    /// I and F; mgd may take either sign.
    fn nonnegative(&self) -> [bool; 3] {
        [true, true, false]
    }
    fn theta(&self) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(self.inertia, self.friction, self.mgd)
    }
    fn set_theta(&mut self, theta: &SVector<f64, 3>) {
        self.inertia = theta[0];
        self.friction = theta[1];
        self.mgd = theta[2];
    }
    fn mass_matrix(&self, _q: &VecN<1>) -> MatN<1> {
        MatN::<1>::new(self.inertia)
    }
    fn coriolis(&self, _q: &VecN<1>, _qd: &VecN<1>) -> MatN<1> {
        MatN::<1>::zeros()
    }
    fn gravity(&self, q: &VecN<1>) -> VecN<1> {
        VecN::<1>::new(self.mgd * q[0].sin())
    }
    fn friction(&self) -> MatN<1> {
        MatN::<1>::new(self.friction)
    }
    fn potential_energy(&self, q: &VecN<1>) -> f64 {
        self.mgd * (1.0 - q[0].cos())
    }
    // Y = [zeta, xi, sin q]
    fn regressor(&self, q: &VecN<1>, _qd: &VecN<1>, xi: &VecN<1>, zeta: &VecN<1>) -> SMatrix<f64, 1, 3> {
        SMatrix::<f64, 1, 3>::new(zeta[0], xi[0], q[0].sin())
    }
}

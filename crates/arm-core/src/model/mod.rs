//! Rigid-body arm models: M(q) q'' + C(q,q') q' + F q' + g(q) = tau, linear in a parameter
//! vector theta through the regressor Y(q, q', xi, zeta) theta = M zeta + C xi + F xi + g.
//!
//! Every model is parameterised by its base parameters theta (plus fixed geometry), so the same
//! type gives the true plant (theta) and the controller's model at an estimate (theta^).
//!
//! Two kinds implement [`ArmModel`]: the hand-written arms of the design sources, at their own
//! static sizes, and [`RigidBodyArm`], any serial arm of up to [`MAX_DOF`] joints (from a URDF)
//! on the `rbd` algorithms. The nodes run every arm as one type, [`Arm`]: a boxed model padded
//! to `MAX_DOF` joints and [`MAX_PARAMS`] parameters ([`dynamic`]), so each law is compiled once,
//! not once per arm and DOF.

mod base;
pub mod dynamic;
mod experimental_2dof;
mod lewis;
mod link1;
pub mod parallel;
mod rigid_body;
mod slotine_li_arm;

pub use base::BaseParamArm;
pub use dynamic::{pad, pad_params, Arm, Joints, Padded, Params, MAX_DOF, MAX_PARAMS};
pub use experimental_2dof::Experimental2Dof;
pub use lewis::LewisArm;
pub use link1::Link1;
pub use parallel::{FiveBar, PlanarParallel, Plane, Rrr3};
pub use rigid_body::RigidBodyArm;
pub use slotine_li_arm::SlotineLiArm;

use nalgebra::{SMatrix, SVector};

/// Joint-space vector of an N-DOF arm.
pub type VecN<const N: usize> = SVector<f64, N>;
/// N x N joint-space matrix.
pub type MatN<const N: usize> = SMatrix<f64, N, N>;

/// An N-DOF serial arm whose dynamics are linear in P base parameters.
///
/// Sizes are static so that no call allocates. A model may use fewer joints and parameters than
/// its static sizes ([`ArmModel::dof`] <= N, [`ArmModel::n_params`] <= P): the rest is padding,
/// zero in every vector, with M = I there (see [`dynamic`]). The control laws only ever see
/// this trait.
pub trait ArmModel<const N: usize, const P: usize>: Clone + Send + 'static {
    /// Short identifier, e.g. `"lewis"`.
    fn kind(&self) -> &'static str;
    /// Joints in use, n <= N (the rest is padding).
    fn dof(&self) -> usize {
        N
    }
    /// Parameters in use, p <= P (the rest is padding).
    fn n_params(&self) -> usize {
        P
    }
    /// Names of the entries of theta in use, in order (`n_params` of them).
    fn param_names(&self) -> &[&'static str];
    /// Which entries of theta are physically non-negative (masses, inertias, friction): the
    /// diagonal of a positive definite M needs them > 0. Adaptive laws project their estimates
    /// onto theta_i >= 0 for these by default, and the estimate guard checks it.
    fn nonnegative(&self) -> [bool; P];
    /// The parameter vector this instance evaluates its dynamics at.
    fn theta(&self) -> SVector<f64, P>;
    /// Evaluate the dynamics at another parameter vector (true values or an estimate).
    fn set_theta(&mut self, theta: &SVector<f64, P>);

    /// Inertia matrix M(q), symmetric positive definite for physical theta.
    fn mass_matrix(&self, q: &VecN<N>) -> MatN<N>;
    /// Coriolis/centrifugal matrix in Christoffel form, so that M' - 2C is skew-symmetric.
    fn coriolis(&self, q: &VecN<N>, qd: &VecN<N>) -> MatN<N>;
    /// Gravity torque g(q) = dU/dq.
    fn gravity(&self, q: &VecN<N>) -> VecN<N>;
    /// Viscous friction matrix F (diagonal; zero for models without friction parameters).
    fn friction(&self) -> MatN<N>;
    /// Potential energy U(q), with g(q) = dU/dq.
    fn potential_energy(&self, q: &VecN<N>) -> f64;

    /// Regressor Y(q, q', xi, zeta), N x P, with Y theta = M(q) zeta + C(q,q') xi + F xi + g(q).
    fn regressor(&self, q: &VecN<N>, qd: &VecN<N>, xi: &VecN<N>, zeta: &VecN<N>) -> SMatrix<f64, N, P>;

    /// Inverse dynamics M zeta + C(q,q') xi + F xi + g from the model matrices.
    fn inverse_dynamics(&self, q: &VecN<N>, qd: &VecN<N>, xi: &VecN<N>, zeta: &VecN<N>) -> VecN<N> {
        self.mass_matrix(q) * zeta + (self.coriolis(q, qd) + self.friction()) * xi + self.gravity(q)
    }

    /// Forward dynamics q'' = M^-1 (tau - C q' - F q' - g). `None` if M is not invertible.
    fn forward_dynamics(&self, q: &VecN<N>, qd: &VecN<N>, tau: &VecN<N>) -> Option<VecN<N>> {
        let rhs = tau - (self.coriolis(q, qd) + self.friction()) * qd - self.gravity(q);
        self.mass_matrix(q).cholesky().map(|c| c.solve(&rhs))
    }

    /// Total energy 1/2 q'^T M q' + U(q).
    fn energy(&self, q: &VecN<N>, qd: &VecN<N>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd)) + self.potential_energy(q)
    }
}

#[cfg(test)]
pub(crate) mod properties;

#[cfg(test)]
mod tests {
    use super::properties::*;
    use super::*;

    fn all_checks<const N: usize, const P: usize>(m: &impl ArmModel<N, P>) {
        check_mass_matrix_spd(m);
        check_skew_symmetry(m);
        check_regressor(m);
        check_gravity_is_potential_gradient(m);
    }

    #[test]
    fn structural_properties_hold_for_every_model() {
        all_checks(&Link1::course());
        all_checks(&LewisArm::lecture());
        all_checks(&LewisArm {
            m1: 1.0,
            m2: 1.0,
            ..LewisArm::lecture()
        });
        all_checks(&SlotineLiArm::textbook());
        all_checks(&Experimental2Dof::illustrative());
        all_checks(&Experimental2Dof {
            a: [1.2, 0.9, -0.4, 0.5],
        });
    }

    // Test vectors of docs/EQUATIONS.md (checked there against Pinocchio and MuJoCo).
    const Q: [f64; 2] = [0.3, -0.7];
    const QD: [f64; 2] = [1.0, -2.0];

    #[test]
    fn lewis_arm_matches_reference_vectors() {
        let m = LewisArm {
            gravity: 9.81,
            ..LewisArm::lecture()
        };
        let (q, qd) = (VecN::<2>::from(Q), VecN::<2>::from(QD));
        assert_close(&m.mass_matrix(&q), &[8.918274, 4.059137, 4.059137, 2.3], 1e-6, "M");
        assert_close(&m.coriolis(&q, &qd), &[-2.963401, -1.481701, -1.481701, 0.0], 1e-6, "C");
        assert_close(&m.gravity(&q), &[49.834637, 20.781899], 1e-6, "g");
    }

    #[test]
    fn unit_point_mass_arm_matches_reference_vectors() {
        let m = LewisArm {
            gravity: 9.81,
            m1: 1.0,
            m2: 1.0,
            ..LewisArm::lecture()
        };
        let q = VecN::<2>::from(Q);
        assert_close(&m.mass_matrix(&q), &[4.529684, 1.764842, 1.764842, 1.0], 1e-6, "M");
        assert_close(&m.gravity(&q), &[27.779310, 9.035608], 1e-6, "g");
    }

    #[test]
    fn slotine_li_arm_matches_reference_vectors() {
        let m = SlotineLiArm::textbook();
        let t = m.theta();
        assert_close(
            &t.fixed_rows::<4>(0).into_owned(),
            &[3.34, 0.97, 1.0392, 0.60],
            1e-4,
            "a",
        );
        let (q, qd) = (VecN::<2>::from(Q), VecN::<2>::from(QD));
        assert_close(&m.mass_matrix(&q), &[4.156633, 1.378317, 1.378317, 0.97], 1e-4, "M");
        assert_close(&m.coriolis(&q, &qd), &[-2.256792, -1.128396, -1.128396, 0.0], 1e-4, "C");
    }

    #[test]
    fn energy_is_conserved_in_free_motion() {
        // At the plant's default step (1 ms / 4 substeps) the drift over 5 s is tiny, and halving
        // the step shrinks it by about 2^4: the integrator is fourth order.
        let (q0, qd0) = (VecN::<2>::new(0.3, -0.7), VecN::<2>::new(1.0, -2.0));
        let lewis = LewisArm::lecture();
        let (d1, d2) = (
            energy_drift_free_motion(&lewis, q0, qd0, 2.5e-4),
            energy_drift_free_motion(&lewis, q0, qd0, 5e-4),
        );
        assert!(d1 < 1e-8, "Lewis arm relative energy drift {d1}");
        assert!(
            d2 / d1 > 10.0,
            "Lewis arm drift ratio {} (expected ~16 for RK4)",
            d2 / d1
        );
        let ex = Experimental2Dof::illustrative();
        let d = energy_drift_free_motion(&ex, q0, qd0, 2.5e-4);
        assert!(d < 1e-8, "experimental arm relative energy drift {d}");
        let sl = SlotineLiArm::textbook();
        let d = energy_drift_free_motion(&sl, q0, qd0, 2.5e-4);
        assert!(d < 1e-8, "Slotine-Li arm relative energy drift {d}");
        let l1 = Link1 {
            friction: 0.0,
            ..Link1::course()
        };
        let d = energy_drift_free_motion(&l1, VecN::<1>::new(2.0), VecN::<1>::new(0.5), 2.5e-4);
        assert!(d < 1e-8, "link relative energy drift {d}");
    }

    #[test]
    fn friction_dissipates_energy() {
        // With viscous friction and no torque the energy must decrease monotonically.
        let m = Link1::course();
        let (mut q, mut qd) = (VecN::<1>::new(2.0), VecN::<1>::new(-1.0));
        let mut e = m.energy(&q, &qd);
        for _ in 0..2000 {
            (q, qd) = crate::integrator::rk4_step(&m, &q, &qd, &VecN::zeros(), 1e-3).unwrap();
            let e2 = m.energy(&q, &qd);
            assert!(e2 <= e + 1e-9, "energy rose {e} -> {e2}");
            e = e2;
        }
    }
}

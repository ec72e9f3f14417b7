//! A serial arm on its base parameters: the identifiable combinations theta_b = K theta of the
//! full parameters (Gautier & Khalil 1990; numerically by QR with column pivoting on stacked
//! regressors, Gautier 1991: `rbd::base_params`), so that adaptation runs on what the torques
//! can tell apart.
//!
//! The full regressor has dependent columns (the Panda's 77 parameters give rank 43 + 7
//! friction): Y = Y_b K, Y_b its r independent columns. theta^' = -Gamma Yᵀ s then moves theta^
//! along directions the torques never see, and the estimate drifts in the null space of Y. On
//! theta_b every direction is seen: Y_b(q, q', xi, zeta) theta_b = M zeta + C xi + F xi + g, and
//! with a persistently exciting trajectory theta^_b converges to the truth's K theta.
//!
//! M, C and g depend on theta only through K theta, so they are evaluated by the rigid-body
//! algorithms at a full theta with that K theta: theta = lift(theta_b) = theta_ref +
//! E (theta_b - K theta_ref), E putting entry k at the k-th independent column
//! (`rbd::BaseParameters::lift`), theta_ref the arm's own parameters (its URDF). The bodies of
//! that theta need not be rigid bodies; the torques are right. The potential energy U(q) is
//! right up to a constant (what gravity cannot see: U of a body on a vertical first axis).
//!
//! Names: the k-th base parameter is named after its independent column, `panda_link3.Izz`,
//! with `R` appended when other columns regroup onto it (`panda_link2.IzzR`), as in Khalil &
//! Dombre (*Modeling, Identification and Control of Robots*, 2002); [`BaseParamArm::expressions`]
//! gives each as its combination, e.g. `panda_link2.Izz + panda_link3.Iyy + ...`.

use super::dynamic::{intern, Joints, Params, MAX_DOF, MAX_PARAMS};
use super::{ArmModel, MatN, RigidBodyArm};
use nalgebra::SMatrix;
use rbd::{BaseOptions, BaseParameters, Regressor, RegressorMatrix, Workspace};
use std::cell::RefCell;
use std::sync::Arc;

/// A [`RigidBodyArm`] parameterised by its base parameters. Evaluating it allocates nothing
/// (the factorisation is made once, in [`BaseParamArm::new`], and shared by clones).
#[derive(Debug, Clone)]
pub struct BaseParamArm {
    /// The full model, at lift(theta_b).
    full: RigidBodyArm,
    base: Arc<BaseParameters>,
    /// theta_ref, the full parameters theta_b lifts about, and K theta_ref.
    reference: Params,
    k_reference: Params,
    theta_b: Params,
    names: Vec<&'static str>,
    nonnegative: [bool; MAX_PARAMS],
    ws: RefCell<Workspace>,
    reg: RefCell<Regressor>,
}

impl BaseParamArm {
    /// The base parameters of `full` (its regressor sampled at random states, see
    /// `rbd::base_parameters`), at theta_b = K theta of `full`'s parameters.
    pub fn new(full: RigidBodyArm) -> Self {
        let base = rbd::base_parameters(full.model(), full.friction_columns(), BaseOptions::default());
        Self::with_base(full, base)
    }

    /// As [`BaseParamArm::new`] with a given factorisation (of `full`'s column layout).
    ///
    /// # Panics
    /// If `base` has another number of columns than `full` has parameters.
    pub fn with_base(full: RigidBodyArm, base: impl Into<Arc<BaseParameters>>) -> Self {
        let base = base.into();
        let p = full.n_params();
        assert_eq!(
            base.columns, p,
            "base parameters of {} columns for {p} parameters",
            base.columns
        );
        let reference = full.theta();
        let mut k_reference = Params::zeros();
        base.base_theta(&reference.as_slice()[..p], &mut k_reference.as_mut_slice()[..base.rank]);
        let full_names = full.param_names();
        let full_nonneg = full.nonnegative();
        let mut names = Vec::with_capacity(base.rank);
        let mut nonnegative = [false; MAX_PARAMS];
        for (k, &c) in base.independent.iter().enumerate() {
            let row = base.combination.row(k);
            let regrouped = (0..p).any(|j| j != c && row[j] != 0.0);
            names.push(if regrouped {
                intern(&format!("{}R", full_names[c]))
            } else {
                full_names[c]
            });
            // A sum of non-negative parameters with positive weights is non-negative; anything
            // else (a first moment or product of inertia in it, a difference) may not be.
            nonnegative[k] = (0..p).all(|j| row[j] == 0.0 || (row[j] > 0.0 && full_nonneg[j]));
        }
        Self {
            ws: RefCell::new(Workspace::new(full.model())),
            reg: RefCell::new(Regressor::new(full.model(), full.friction_columns())),
            full,
            base,
            reference,
            k_reference,
            theta_b: k_reference,
            names,
            nonnegative,
        }
    }

    /// The factorisation: rank, independent columns, K.
    pub fn base(&self) -> &BaseParameters {
        &self.base
    }

    /// The full model at lift(theta_b).
    pub fn full(&self) -> &RigidBodyArm {
        &self.full
    }

    /// Each base parameter as its combination of the full parameters, in theta_b's order.
    pub fn expressions(&self) -> Vec<String> {
        let names: Vec<String> = self.full.param_names().iter().map(|n| n.to_string()).collect();
        self.base.expressions(&names)
    }

    /// theta_b = K theta of a full parameter vector (of length `full().n_params()`).
    pub fn base_theta(&self, theta: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.base.rank];
        self.base.base_theta(theta, &mut out);
        out
    }
}

impl ArmModel<MAX_DOF, MAX_PARAMS> for BaseParamArm {
    fn kind(&self) -> &'static str {
        self.full.kind()
    }
    fn dof(&self) -> usize {
        self.full.dof()
    }
    fn n_params(&self) -> usize {
        self.base.rank
    }
    fn param_names(&self) -> &[&'static str] {
        &self.names
    }
    /// The friction coefficients and the base parameters that are positive combinations of
    /// masses and diagonal inertias only (see the constructor).
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        self.nonnegative
    }
    fn theta(&self) -> Params {
        self.theta_b
    }
    /// theta_b, and the full model at theta_ref + E (theta_b - K theta_ref): O(r), no
    /// allocation (K theta_ref is kept; `rbd::BaseParameters::lift` computes it each time).
    fn set_theta(&mut self, theta_b: &Params) {
        let r = self.base.rank;
        self.theta_b = Params::zeros();
        self.theta_b.rows_mut(0, r).copy_from(&theta_b.rows(0, r));
        let mut lifted = self.reference;
        for (k, &c) in self.base.independent.iter().enumerate() {
            lifted[c] += theta_b[k] - self.k_reference[k];
        }
        self.full.set_theta(&lifted);
    }
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        self.full.mass_matrix(q)
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        self.full.coriolis(q, qd)
    }
    fn gravity(&self, q: &Joints) -> Joints {
        self.full.gravity(q)
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        self.full.friction()
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        self.full.potential_energy(q)
    }
    /// Y_b, the independent columns of the full regressor.
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        let n = self.dof();
        let mut reg = self.reg.borrow_mut();
        rbd::regressor(
            self.full.model(),
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            &xi.as_slice()[..n],
            &zeta.as_slice()[..n],
            &mut reg,
        );
        let mut out = RegressorMatrix::zeros();
        self.base.select(&reg, &mut out);
        out
    }
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        self.full.inverse_dynamics(q, qd, xi, zeta)
    }
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        self.full.forward_dynamics(q, qd, tau)
    }
}

#[cfg(test)]
mod tests {
    use super::super::dynamic::pad;
    use super::super::properties::*;
    use super::*;
    use rbd::FrictionColumns;

    fn chain(seed: u64, n: usize, friction: FrictionColumns) -> RigidBodyArm {
        let mut m = rbd::sample::random_chain(seed, n);
        for j in &mut m.joints {
            j.viscous = 0.3;
            j.coulomb = 0.1;
        }
        RigidBodyArm::new(m, friction)
    }

    #[test]
    fn structural_properties_hold_on_the_base_parameters() {
        for (n, friction) in [
            (2, FrictionColumns::None),
            (4, FrictionColumns::Viscous),
            (6, FrictionColumns::ViscousCoulomb),
        ] {
            let full = chain(n as u64 + 20, n, friction);
            let b = BaseParamArm::new(full.clone());
            assert!(b.n_params() < full.n_params(), "{n} joints: rank {}", b.n_params());
            assert_eq!(b.param_names().len(), b.n_params());
            check_mass_matrix_spd(&b);
            check_skew_symmetry(&b);
            // Y_b theta_b = the model, at theta_b and at random theta_b (lifted).
            check_regressor(&b);
            check_gravity_is_potential_gradient(&b);
        }
    }

    /// At construction the base arm is the full arm; after set_theta it is the full arm at any
    /// theta with the same K theta, and the kept K theta_ref gives rbd's lift.
    #[test]
    fn the_base_arm_is_the_full_arm_at_every_theta_with_the_same_base_parameters() {
        let full = chain(7, 5, FrictionColumns::Viscous);
        let mut b = BaseParamArm::new(full.clone());
        let (p, r) = (full.n_params(), b.n_params());
        let mut rng = crate::rng::SplitMix64::new(8);
        let s = |rng: &mut crate::rng::SplitMix64| pad::<MAX_DOF>(random_vec::<5>(rng, 2.0).as_slice());
        let (q, qd, xi, zeta) = (s(&mut rng), s(&mut rng), s(&mut rng), s(&mut rng));
        let want = full.inverse_dynamics(&q, &qd, &xi, &zeta);
        assert!((b.inverse_dynamics(&q, &qd, &xi, &zeta) - want).norm() < 1e-12 * want.norm());
        assert!((b.regressor(&q, &qd, &xi, &zeta) * b.theta() - want).norm() < 1e-9 * want.norm());
        // Another full theta: its base parameters give the base arm the same torques.
        // (The same geometry: K depends on the kinematics only.)
        let mut other = full.clone();
        other.set_theta(&chain(9, 5, FrictionColumns::Viscous).theta());
        let theta_b = b.base_theta(&other.theta().as_slice()[..p]);
        b.set_theta(&crate::model::pad_params(&theta_b));
        let mut lifted = vec![0.0; p];
        b.base().lift(&theta_b, &full.theta().as_slice()[..p], &mut lifted);
        assert_eq!(
            &b.full().theta().as_slice()[..p],
            &lifted[..],
            "set_theta is rbd's lift"
        );
        // The same torques as the other arm, through a theta that is neither its nor the truth's.
        let tau = other.inverse_dynamics(&q, &qd, &xi, &zeta);
        assert!((b.inverse_dynamics(&q, &qd, &xi, &zeta) - tau).norm() < 1e-9 * tau.norm());
        assert!((b.mass_matrix(&q) - other.mass_matrix(&q)).norm() < 1e-9);
        assert_eq!(b.theta().rows(r, MAX_PARAMS - r).norm(), 0.0, "padding stays zero");
    }

    /// Names follow the independent columns; friction is never regrouped and stays non-negative.
    #[test]
    fn names_and_non_negative_entries() {
        let full = chain(3, 3, FrictionColumns::ViscousCoulomb);
        let b = BaseParamArm::new(full.clone());
        let r = b.n_params();
        let names = b.param_names();
        for (k, &c) in b.base().independent.iter().enumerate() {
            assert!(
                names[k].starts_with(full.param_names()[c]),
                "{} for {}",
                names[k],
                full.param_names()[c]
            );
        }
        for j in &full.model().joints {
            for suffix in ["fv", "fc"] {
                let name = format!("{}.{suffix}", j.name);
                let k = names
                    .iter()
                    .position(|n| *n == name)
                    .unwrap_or_else(|| panic!("{name} in {names:?}"));
                assert!(b.nonnegative()[k], "{name}");
            }
        }
        assert!(
            names.iter().any(|n| n.ends_with('R')),
            "something regroups on a 3-joint chain: {names:?}"
        );
        assert_eq!(b.expressions().len(), r);
        // The truth satisfies every sign the model claims.
        let t = b.theta();
        assert!((0..r).all(|k| !b.nonnegative()[k] || t[k] >= 0.0));
    }
}

//! Any arm as one type, so that each control law is compiled once.
//!
//! The laws are generic over `ArmModel<N, P>` with static sizes (nothing allocates per tick).
//! Instantiating them per arm and DOF would compile models x laws x DOF copies; instead the
//! nodes run every arm at N = [`MAX_DOF`] and P = [`MAX_PARAMS`] through [`Arm`], a boxed
//! model behind the object-safe [`DynModel`]. An arm with n < N joints and p < P parameters is
//! *padded*: joint vectors and theta are zero past n and p, M(q) is the identity on the padded
//! joints, C, g, F and the regressor's padded rows and columns are zero. A padded joint is
//! welded: forward dynamics gives it q'' = 0, so with zero state and zero torque it stays
//! there, and every law sees q~ = 0, s = 0 on it and answers tau = 0 (gains are padded with 1,
//! so no gain matrix is singular). The first n joints see exactly the unpadded equations:
//! M = blockdiag(M_n, I) decouples them.

use super::{ArmModel, MatN, VecN};
use nalgebra::{SMatrix, SVector};

/// Most joints of any arm (the wire's `msgs::MAX_DOF`, rbd's).
pub const MAX_DOF: usize = rbd::MAX_DOF;
/// Most parameters of any arm: 10 inertial per body, viscous and Coulomb friction per joint.
pub const MAX_PARAMS: usize = rbd::MAX_PARAMS;

/// A joint-space vector of any arm, padded to [`MAX_DOF`].
pub type Joints = VecN<MAX_DOF>;
/// A parameter vector of any arm, padded to [`MAX_PARAMS`].
pub type Params = SVector<f64, MAX_PARAMS>;

/// `v` padded with zeros to N entries (entries past N are an error of the caller).
pub fn pad<const N: usize>(v: &[f64]) -> VecN<N> {
    pad_with(v, 0.0)
}

/// `v` padded with `fill` to N entries.
pub fn pad_with<const N: usize>(v: &[f64], fill: f64) -> VecN<N> {
    assert!(v.len() <= N, "{} entries for at most {N}", v.len());
    VecN::<N>::from_fn(|i, _| v.get(i).copied().unwrap_or(fill))
}

/// `v` padded with zeros to P entries.
pub fn pad_params<const P: usize>(v: &[f64]) -> SVector<f64, P> {
    assert!(v.len() <= P, "{} parameters for at most {P}", v.len());
    SVector::<f64, P>::from_fn(|i, _| v.get(i).copied().unwrap_or(0.0))
}

/// The object-safe face of `ArmModel<MAX_DOF, MAX_PARAMS>` (which is `Clone`, hence not a trait
/// object); every such model is one through the blanket impl.
pub trait DynModel: Send {
    fn kind(&self) -> &'static str;
    fn dof(&self) -> usize;
    fn n_params(&self) -> usize;
    fn param_names(&self) -> &[&'static str];
    fn nonnegative(&self) -> [bool; MAX_PARAMS];
    fn theta(&self) -> Params;
    fn set_theta(&mut self, theta: &Params);
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF>;
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF>;
    fn gravity(&self, q: &Joints) -> Joints;
    fn friction(&self) -> MatN<MAX_DOF>;
    fn potential_energy(&self, q: &Joints) -> f64;
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS>;
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints;
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints>;
    fn energy(&self, q: &Joints, qd: &Joints) -> f64;
    fn boxed_clone(&self) -> Box<dyn DynModel>;
}

impl<T: ArmModel<MAX_DOF, MAX_PARAMS>> DynModel for T {
    fn kind(&self) -> &'static str {
        ArmModel::kind(self)
    }
    fn dof(&self) -> usize {
        ArmModel::dof(self)
    }
    fn n_params(&self) -> usize {
        ArmModel::n_params(self)
    }
    fn param_names(&self) -> &[&'static str] {
        ArmModel::param_names(self)
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        ArmModel::nonnegative(self)
    }
    fn theta(&self) -> Params {
        ArmModel::theta(self)
    }
    fn set_theta(&mut self, theta: &Params) {
        ArmModel::set_theta(self, theta)
    }
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        ArmModel::mass_matrix(self, q)
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        ArmModel::coriolis(self, q, qd)
    }
    fn gravity(&self, q: &Joints) -> Joints {
        ArmModel::gravity(self, q)
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        ArmModel::friction(self)
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        ArmModel::potential_energy(self, q)
    }
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        ArmModel::regressor(self, q, qd, xi, zeta)
    }
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        ArmModel::inverse_dynamics(self, q, qd, xi, zeta)
    }
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        ArmModel::forward_dynamics(self, q, qd, tau)
    }
    fn energy(&self, q: &Joints, qd: &Joints) -> f64 {
        ArmModel::energy(self, q, qd)
    }
    fn boxed_clone(&self) -> Box<dyn DynModel> {
        Box::new(self.clone())
    }
}

/// Any arm, padded to [`MAX_DOF`] joints and [`MAX_PARAMS`] parameters: what the nodes run.
pub struct Arm(Box<dyn DynModel>);

impl Arm {
    pub fn new(model: impl ArmModel<MAX_DOF, MAX_PARAMS>) -> Self {
        Self(Box::new(model))
    }

    /// A hand-written N-DOF, P-parameter model, padded.
    pub fn padded<const N: usize, const P: usize, M: ArmModel<N, P>>(model: M) -> Self {
        Self::new(Padded::<N, P, M>(model))
    }

    /// theta in use (the first `n_params` entries), as a vector.
    pub fn theta_vec(&self) -> Vec<f64> {
        self.0.theta().as_slice()[..self.0.n_params()].to_vec()
    }

    /// This arm at another parameter vector of length `n_params`.
    pub fn with_theta(mut self, theta: &[f64]) -> Self {
        assert_eq!(
            theta.len(),
            self.0.n_params(),
            "theta of {} for {} parameters",
            theta.len(),
            self.0.n_params()
        );
        self.0.set_theta(&pad_params(theta));
        self
    }
}

impl Clone for Arm {
    fn clone(&self) -> Self {
        Self(self.0.boxed_clone())
    }
}

impl std::fmt::Debug for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Arm({}, {} joints, {} parameters)",
            self.0.kind(),
            self.0.dof(),
            self.0.n_params()
        )
    }
}

impl ArmModel<MAX_DOF, MAX_PARAMS> for Arm {
    fn kind(&self) -> &'static str {
        self.0.kind()
    }
    fn dof(&self) -> usize {
        self.0.dof()
    }
    fn n_params(&self) -> usize {
        self.0.n_params()
    }
    fn param_names(&self) -> &[&'static str] {
        self.0.param_names()
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        self.0.nonnegative()
    }
    fn theta(&self) -> Params {
        self.0.theta()
    }
    fn set_theta(&mut self, theta: &Params) {
        self.0.set_theta(theta)
    }
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        self.0.mass_matrix(q)
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        self.0.coriolis(q, qd)
    }
    fn gravity(&self, q: &Joints) -> Joints {
        self.0.gravity(q)
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        self.0.friction()
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        self.0.potential_energy(q)
    }
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        self.0.regressor(q, qd, xi, zeta)
    }
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        self.0.inverse_dynamics(q, qd, xi, zeta)
    }
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        self.0.forward_dynamics(q, qd, tau)
    }
    fn energy(&self, q: &Joints, qd: &Joints) -> f64 {
        self.0.energy(q, qd)
    }
}

/// An N-DOF, P-parameter model seen at the padded sizes (see the module doc).
#[derive(Debug, Clone)]
pub struct Padded<const N: usize, const P: usize, M: ArmModel<N, P>>(pub M);

impl<const N: usize, const P: usize, M: ArmModel<N, P>> Padded<N, P, M> {
    #[inline]
    fn head(v: &Joints) -> VecN<N> {
        v.fixed_rows::<N>(0).into_owned()
    }
    #[inline]
    fn joints(v: &VecN<N>) -> Joints {
        let mut out = Joints::zeros();
        out.fixed_rows_mut::<N>(0).copy_from(v);
        out
    }
    #[inline]
    fn matrix(m: &MatN<N>, fill_diagonal: f64) -> MatN<MAX_DOF> {
        let mut out = MatN::<MAX_DOF>::from_diagonal_element(fill_diagonal);
        out.fixed_view_mut::<N, N>(0, 0).copy_from(m);
        out
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ArmModel<MAX_DOF, MAX_PARAMS> for Padded<N, P, M> {
    fn kind(&self) -> &'static str {
        self.0.kind()
    }
    fn dof(&self) -> usize {
        N
    }
    fn n_params(&self) -> usize {
        P
    }
    fn param_names(&self) -> &[&'static str] {
        self.0.param_names()
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        let mut out = [false; MAX_PARAMS];
        out[..P].copy_from_slice(&self.0.nonnegative());
        out
    }
    fn theta(&self) -> Params {
        pad_params(self.0.theta().as_slice())
    }
    fn set_theta(&mut self, theta: &Params) {
        self.0.set_theta(&theta.fixed_rows::<P>(0).into_owned())
    }
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        Self::matrix(&self.0.mass_matrix(&Self::head(q)), 1.0)
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        Self::matrix(&self.0.coriolis(&Self::head(q), &Self::head(qd)), 0.0)
    }
    fn gravity(&self, q: &Joints) -> Joints {
        Self::joints(&self.0.gravity(&Self::head(q)))
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        Self::matrix(&self.0.friction(), 0.0)
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        self.0.potential_energy(&Self::head(q))
    }
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        let y = self
            .0
            .regressor(&Self::head(q), &Self::head(qd), &Self::head(xi), &Self::head(zeta));
        let mut out = SMatrix::<f64, MAX_DOF, MAX_PARAMS>::zeros();
        out.fixed_view_mut::<N, P>(0, 0).copy_from(&y);
        out
    }
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        Self::joints(
            &self
                .0
                .inverse_dynamics(&Self::head(q), &Self::head(qd), &Self::head(xi), &Self::head(zeta)),
        )
    }
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        self.0
            .forward_dynamics(&Self::head(q), &Self::head(qd), &Self::head(tau))
            .map(|a| Self::joints(&a))
    }
    fn energy(&self, q: &Joints, qd: &Joints) -> f64 {
        self.0.energy(&Self::head(q), &Self::head(qd))
    }
}

/// Leak-once interning of names made at run time (from a URDF, from a law's settings), so that
/// they can be `&'static str` like the hand-written ones. Called from constructors only, never
/// per tick; the same name is stored once however often it is asked for.
pub fn intern(s: &str) -> &'static str {
    use std::sync::Mutex;
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(n) = names.iter().find(|n| **n == s) {
        return n;
    }
    let n: &'static str = Box::leak(s.to_owned().into_boxed_str());
    names.push(n);
    n
}

#[cfg(test)]
mod tests {
    use super::super::properties::*;
    use super::super::{LewisArm, Link1, SlotineLiArm};
    use super::{intern, pad, Arm, ArmModel, Joints, MatN, VecN, MAX_DOF, MAX_PARAMS};

    fn at<const N: usize>(v: &VecN<N>) -> Joints {
        pad(v.as_slice())
    }

    /// The padded arm reproduces the model on its joints, and is inert on the padding.
    fn same_as_unpadded<const N: usize, const P: usize, M: ArmModel<N, P>>(m: M) {
        let arm = Arm::padded(m.clone());
        let (q, qd) = (
            VecN::<N>::from_fn(|i, _| 0.3 - 0.4 * i as f64),
            VecN::<N>::from_fn(|i, _| 1.0 + i as f64),
        );
        let (xi, zeta) = (qd * 0.5, VecN::<N>::from_fn(|i, _| 0.7 - i as f64));
        let (pq, pqd, pxi, pzeta) = (at(&q), at(&qd), at(&xi), at(&zeta));
        let big = arm.mass_matrix(&pq);
        assert_eq!(big.fixed_view::<N, N>(0, 0), m.mass_matrix(&q));
        assert_eq!(
            big.view((N, N), (MAX_DOF - N, MAX_DOF - N)),
            MatN::<MAX_DOF>::identity().view((N, N), (MAX_DOF - N, MAX_DOF - N))
        );
        let y = arm.regressor(&pq, &pqd, &pxi, &pzeta);
        let theta = arm.theta();
        let want = m.inverse_dynamics(&q, &qd, &xi, &zeta);
        assert!(((y * theta).fixed_rows::<N>(0) - want).norm() < 1e-12);
        assert_eq!((y * theta).rows(N, MAX_DOF - N).norm(), 0.0, "padded rows are zero");
        assert_eq!(arm.theta_vec(), m.theta().as_slice());
        assert_eq!(arm.param_names(), m.param_names());
        let qdd = arm.forward_dynamics(&pq, &pqd, &Joints::repeat(1.0)).unwrap();
        assert_eq!(qdd.rows(N, MAX_DOF - N).norm(), 0.0, "a padded joint is welded");
        check_mass_matrix_spd(&arm);
        check_skew_symmetry(&arm);
        check_regressor(&arm);
    }

    #[test]
    fn padding_keeps_every_hand_written_arm() {
        same_as_unpadded(Link1::course());
        same_as_unpadded(LewisArm::lecture());
        same_as_unpadded(SlotineLiArm::textbook());
    }

    #[test]
    fn with_theta_sets_the_parameters_in_use() {
        let arm = Arm::padded(LewisArm::lecture()).with_theta(&[3.0, 4.0]);
        assert_eq!(arm.theta_vec(), vec![3.0, 4.0]);
        assert_eq!(arm.theta().rows(2, MAX_PARAMS - 2).norm(), 0.0);
    }

    #[test]
    fn interned_names_are_stored_once() {
        let a = intern("link3.m");
        let b = intern(&format!("link{}.m", 3));
        assert!(std::ptr::eq(a, b));
    }
}

//! Any serial arm of up to [`MAX_DOF`] joints (from a URDF) as an [`ArmModel`], on the `rbd`
//! algorithms (Featherstone's RNEA, CRBA, ABA and the two-velocity regressor).
//!
//! theta = [pi_1, ..., pi_n, F_v, F_c] in rbd's order (ten dynamic parameters per body about its
//! frame, `[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`, then the friction
//! columns asked for), named from the URDF: `link3.m`, `link3.Izz`, `joint3.fv`. The model is
//! exactly Y theta: friction outside the chosen columns is not modelled (it is zeroed), so
//! M zeta + C xi + F_v xi + F_c sign(xi) + g = Y(q, q', xi, zeta) theta holds to rounding.

use super::dynamic::{intern, pad_params, Joints, Params, MAX_DOF, MAX_PARAMS};
use super::{ArmModel, MatN};
use nalgebra::SMatrix;
use rbd::{FrictionColumns, Regressor, SerialModel, Workspace, BODY_PARAMS};
use std::cell::RefCell;

/// A serial arm on rbd. Evaluating it needs scratch space; the workspace lives inside (one per
/// model, borrowed per call), so `&self` methods allocate nothing.
#[derive(Debug, Clone)]
pub struct RigidBodyArm {
    model: SerialModel,
    friction: FrictionColumns,
    kind: &'static str,
    names: Vec<&'static str>,
    ws: RefCell<Workspace>,
    reg: RefCell<Regressor>,
}

impl RigidBodyArm {
    /// `model` with the friction parameters `friction` (friction of the model outside those
    /// columns is dropped, see the module doc).
    ///
    /// # Panics
    /// If the model fails [`SerialModel::check`] (validate it first; the URDF loader does).
    pub fn new(mut model: SerialModel, friction: FrictionColumns) -> Self {
        if let Err(e) = model.check() {
            panic!("RigidBodyArm::new: {e}");
        }
        for j in &mut model.joints {
            if friction.per_joint() < 1 {
                j.viscous = 0.0;
            }
            if friction.per_joint() < 2 {
                j.coulomb = 0.0;
            }
        }
        let names = model.param_names(friction).iter().map(|n| intern(n)).collect();
        let ws = RefCell::new(Workspace::new(&model));
        let reg = RefCell::new(Regressor::new(&model, friction));
        Self {
            kind: intern(&model.name),
            model,
            friction,
            names,
            ws,
            reg,
        }
    }

    pub fn model(&self) -> &SerialModel {
        &self.model
    }

    pub fn friction_columns(&self) -> FrictionColumns {
        self.friction
    }

    #[inline]
    fn n(&self) -> usize {
        self.model.dof()
    }

    /// tau_f = F_v x + F_c sign(x) (the friction in the model) on the first n joints.
    #[inline]
    fn friction_torque(&self, x: &Joints) -> Joints {
        let mut out = Joints::zeros();
        rbd::friction(
            &self.model,
            &x.as_slice()[..self.n()],
            &mut out.as_mut_slice()[..self.n()],
        );
        out
    }
}

impl ArmModel<MAX_DOF, MAX_PARAMS> for RigidBodyArm {
    fn kind(&self) -> &'static str {
        self.kind
    }
    fn dof(&self) -> usize {
        self.n()
    }
    fn n_params(&self) -> usize {
        self.friction.columns(self.n())
    }
    fn param_names(&self) -> &[&'static str] {
        &self.names
    }
    /// Masses, the diagonal inertias and the friction coefficients (first moments and products
    /// of inertia take either sign).
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        let mut out = [false; MAX_PARAMS];
        let n = self.n();
        for i in 0..n {
            for k in [0, 4, 6, 9] {
                out[BODY_PARAMS * i + k] = true;
            }
        }
        for flag in &mut out[BODY_PARAMS * n..self.friction.columns(n)] {
            *flag = true;
        }
        out
    }
    fn theta(&self) -> Params {
        let mut out = pad_params::<MAX_PARAMS>(&[]);
        let n = self.n();
        for (i, j) in self.model.joints.iter().enumerate() {
            out.as_mut_slice()[BODY_PARAMS * i..BODY_PARAMS * (i + 1)].copy_from_slice(&j.inertial.pi);
            if self.friction.per_joint() >= 1 {
                out[BODY_PARAMS * n + i] = j.viscous;
            }
            if self.friction.per_joint() >= 2 {
                out[BODY_PARAMS * n + n + i] = j.coulomb;
            }
        }
        out
    }
    fn set_theta(&mut self, theta: &Params) {
        let p = self.n_params();
        self.model.set_theta(&theta.as_slice()[..p], self.friction);
    }
    fn mass_matrix(&self, q: &Joints) -> MatN<MAX_DOF> {
        let mut m = MatN::<MAX_DOF>::identity();
        let n = self.n();
        for i in 0..n {
            m[(i, i)] = 0.0;
        }
        rbd::crba(&self.model, &mut self.ws.borrow_mut(), &q.as_slice()[..n], &mut m);
        m
    }
    fn coriolis(&self, q: &Joints, qd: &Joints) -> MatN<MAX_DOF> {
        let mut c = MatN::<MAX_DOF>::zeros();
        let n = self.n();
        rbd::coriolis_matrix(
            &self.model,
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            &mut c,
        );
        c
    }
    fn gravity(&self, q: &Joints) -> Joints {
        let mut g = Joints::zeros();
        let n = self.n();
        rbd::gravity(
            &self.model,
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &mut g.as_mut_slice()[..n],
        );
        g
    }
    fn friction(&self) -> MatN<MAX_DOF> {
        let mut f = MatN::<MAX_DOF>::zeros();
        for (i, j) in self.model.joints.iter().enumerate() {
            f[(i, i)] = j.viscous;
        }
        f
    }
    fn potential_energy(&self, q: &Joints) -> f64 {
        rbd::potential_energy(&self.model, &mut self.ws.borrow_mut(), &q.as_slice()[..self.n()])
    }
    fn regressor(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> SMatrix<f64, MAX_DOF, MAX_PARAMS> {
        let n = self.n();
        let mut reg = self.reg.borrow_mut();
        rbd::regressor(
            &self.model,
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            &xi.as_slice()[..n],
            &zeta.as_slice()[..n],
            &mut reg,
        );
        reg.y
    }
    /// M zeta + C(q, q') xi + g + F_v xi + F_c sign(xi): the two-velocity RNEA plus friction,
    /// equal to Y theta.
    fn inverse_dynamics(&self, q: &Joints, qd: &Joints, xi: &Joints, zeta: &Joints) -> Joints {
        let mut tau = self.friction_torque(xi);
        let mut rnea = Joints::zeros();
        let n = self.n();
        rbd::rnea_two_velocity(
            &self.model,
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            &xi.as_slice()[..n],
            &zeta.as_slice()[..n],
            &mut rnea.as_mut_slice()[..n],
        );
        tau += rnea;
        tau
    }
    /// q'' = M^-1 (tau - F_v q' - F_c sign(q') - C q' - g) by ABA; `None` if it is not finite
    /// (an inertia that is not positive definite).
    fn forward_dynamics(&self, q: &Joints, qd: &Joints, tau: &Joints) -> Option<Joints> {
        let n = self.n();
        let rhs = tau - self.friction_torque(qd);
        let mut qdd = Joints::zeros();
        rbd::aba(
            &self.model,
            &mut self.ws.borrow_mut(),
            &q.as_slice()[..n],
            &qd.as_slice()[..n],
            &rhs.as_slice()[..n],
            &mut qdd.as_mut_slice()[..n],
        );
        qdd.iter().all(|x| x.is_finite()).then_some(qdd)
    }
}

#[cfg(test)]
mod tests {
    use super::super::properties::*;
    use super::*;

    fn arm(seed: u64, n: usize, friction: FrictionColumns) -> RigidBodyArm {
        let mut m = rbd::sample::random_chain(seed, n);
        for (i, j) in m.joints.iter_mut().enumerate() {
            j.viscous = 0.1 + 0.05 * i as f64;
            j.coulomb = 0.2;
        }
        RigidBodyArm::new(m, friction)
    }

    #[test]
    fn structural_properties_hold_for_random_chains_of_every_size() {
        for n in 1..=MAX_DOF {
            let a = arm(n as u64, n, FrictionColumns::Viscous);
            check_mass_matrix_spd(&a);
            check_skew_symmetry(&a);
            check_gravity_is_potential_gradient(&a);
        }
    }

    #[test]
    fn y_theta_is_the_model_with_every_friction_layout() {
        for friction in [
            FrictionColumns::None,
            FrictionColumns::Viscous,
            FrictionColumns::ViscousCoulomb,
        ] {
            let a = arm(11, 5, friction);
            assert_eq!(a.n_params(), friction.columns(5));
            assert_eq!(a.param_names().len(), a.n_params());
            // Random theta only on the parameters in use: the padding stays zero.
            let mut rng = crate::rng::SplitMix64::new(5);
            let (q, qd, xi, zeta) = (
                pad::<MAX_DOF>(random_vec::<5>(&mut rng, 2.0).as_slice()),
                pad::<MAX_DOF>(random_vec::<5>(&mut rng, 2.0).as_slice()),
                pad::<MAX_DOF>(random_vec::<5>(&mut rng, 2.0).as_slice()),
                pad::<MAX_DOF>(random_vec::<5>(&mut rng, 2.0).as_slice()),
            );
            let y = a.regressor(&q, &qd, &xi, &zeta);
            let want = a.inverse_dynamics(&q, &qd, &xi, &zeta);
            assert!(
                (y * a.theta() - want).norm() < 1e-10 * (1.0 + want.norm()),
                "{friction:?}"
            );
            // Forward dynamics inverts inverse dynamics (xi = q', zeta = q'').
            let qdd = a.forward_dynamics(&q, &qd, &want).unwrap();
            let back = a.inverse_dynamics(&q, &qd, &qd, &qdd);
            let tau = a.inverse_dynamics(&q, &qd, &qd, &zeta);
            let again = a.forward_dynamics(&q, &qd, &tau).unwrap();
            assert!((again - zeta).norm() < 1e-8, "ABA inverts RNEA: {again} vs {zeta}");
            assert!(back.iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn set_theta_round_trips_and_names_follow_the_bodies() {
        let mut a = arm(3, 3, FrictionColumns::ViscousCoulomb);
        let mut t = a.theta();
        t[0] *= 2.0;
        t[BODY_PARAMS * 3 + 3] = 0.7;
        a.set_theta(&t);
        assert_eq!(a.theta(), t);
        let body = a.model().joints[2].body_name.clone();
        assert_eq!(a.param_names()[20], format!("{body}.m"));
        assert!(a.nonnegative()[20] && !a.nonnegative()[21], "m >= 0, m c_x either sign");
    }

    use super::super::dynamic::pad;
}

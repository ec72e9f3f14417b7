//! Scratch space of the algorithms, made once per model: every array is fixed-size, so no
//! algorithm allocates (Pinocchio's `Data`).

use nalgebra::{Matrix3, SMatrix};

use crate::model::{JointKind, SerialModel, MAX_DOF};
use crate::spatial::{ArticulatedInertia, Force, Inertia, Motion, Transform};

/// An n x n joint-space matrix (M, C) in the top-left corner of a MAX_DOF x MAX_DOF one.
pub type JointMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;

/// A 6 x n Jacobian in the first n columns.
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;

/// The per-model scratch space. Body i's quantities are in body i's frame unless said otherwise.
///
/// A workspace belongs to one model: it caches the joints' placements and axes (constant), so
/// build a new one if those change. Inertial parameters, friction and gravity are read from the
/// model at every call, so a model whose bodies change (a payload, an estimate) can reuse it.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) n: usize,
    /// Body i-1 to joint i at q = 0 (constant).
    pub(crate) placement: [Transform; MAX_DOF],
    /// Joint i's motion subspace S_i in body i's frame (constant for 1-DOF joints, §4.4).
    pub(crate) s: [Motion; MAX_DOF],
    pub(crate) kind: [JointKind; MAX_DOF],
    /// R_p a× and R_p a×², R_p the placement's rotation: by Rodrigues a revolute joint's
    /// R_p R(a, q) = R_p + sin q R_p a× + (1 - cos q) R_p a×² (constant).
    pub(crate) rot_sin: [Matrix3<f64>; MAX_DOF],
    pub(crate) rot_vers: [Matrix3<f64>; MAX_DOF],
    /// Pose of body i in body i-1 (the base for i = 0) at the current q: ^{i-1}M_i.
    pub(crate) x: [Transform; MAX_DOF],
    /// Pose of body i in the base frame (forward kinematics): ^0M_i.
    pub(crate) o: [Transform; MAX_DOF],
    /// Body velocities v_i, accelerations a_i, the second (reference) velocity w_i.
    pub(crate) v: [Motion; MAX_DOF],
    pub(crate) a: [Motion; MAX_DOF],
    pub(crate) w: [Motion; MAX_DOF],
    /// ABA's velocity-product accelerations c_i = v_i × S_i q'_i.
    pub(crate) c: [Motion; MAX_DOF],
    /// Forces on the bodies f_i; ABA's bias forces pᴬ_i and U_i = Iᴬ_i S_i; I_i v_i.
    pub(crate) f: [Force; MAX_DOF],
    pub(crate) pa: [Force; MAX_DOF],
    pub(crate) u: [Force; MAX_DOF],
    pub(crate) h: [Force; MAX_DOF],
    /// The bodies' inertias (read from the model per call) and CRBA's composite inertias.
    pub(crate) inertia: [Inertia; MAX_DOF],
    pub(crate) ic: [Inertia; MAX_DOF],
    /// ABA's articulated inertias, 1 / D_i and u_i.
    pub(crate) ia: [ArticulatedInertia; MAX_DOF],
    pub(crate) dinv: [f64; MAX_DOF],
    pub(crate) uu: [f64; MAX_DOF],
    /// The q (bit patterns) that `x` was made for, when `x_valid`; `o` is of that q when
    /// `o_valid`. The algorithms of one control tick run at one q: the first computes the joint
    /// transforms (n sin/cos) and the forward kinematics, the later ones reuse them.
    q_bits: [u64; MAX_DOF],
    x_valid: bool,
    o_valid: bool,
}

impl Workspace {
    /// The scratch space for `model`.
    ///
    /// # Panics
    /// If the model has no joint or more than [`MAX_DOF`]: validate it first with
    /// [`SerialModel::check`], which reports that as bad input.
    pub fn new(model: &SerialModel) -> Self {
        let n = model.dof();
        assert!(
            (1..=MAX_DOF).contains(&n),
            "{n} joints; rbd supports 1..={MAX_DOF} (SerialModel::check)"
        );
        let mut ws = Self {
            n,
            placement: [Transform::IDENTITY; MAX_DOF],
            s: [Motion::ZERO; MAX_DOF],
            kind: [JointKind::Revolute; MAX_DOF],
            rot_sin: [Matrix3::zeros(); MAX_DOF],
            rot_vers: [Matrix3::zeros(); MAX_DOF],
            x: [Transform::IDENTITY; MAX_DOF],
            o: [Transform::IDENTITY; MAX_DOF],
            v: [Motion::ZERO; MAX_DOF],
            a: [Motion::ZERO; MAX_DOF],
            w: [Motion::ZERO; MAX_DOF],
            c: [Motion::ZERO; MAX_DOF],
            f: [Force::ZERO; MAX_DOF],
            pa: [Force::ZERO; MAX_DOF],
            u: [Force::ZERO; MAX_DOF],
            h: [Force::ZERO; MAX_DOF],
            inertia: [Inertia::ZERO; MAX_DOF],
            ic: [Inertia::ZERO; MAX_DOF],
            ia: [ArticulatedInertia::default(); MAX_DOF],
            dinv: [0.0; MAX_DOF],
            uu: [0.0; MAX_DOF],
            q_bits: [0; MAX_DOF],
            x_valid: false,
            o_valid: false,
        };
        for (i, j) in model.joints.iter().enumerate() {
            ws.placement[i] = Transform::from_isometry(&j.placement);
            ws.kind[i] = j.kind;
            let ax = j.axis.cross_matrix();
            ws.rot_sin[i] = ws.placement[i].rot * ax;
            ws.rot_vers[i] = ws.placement[i].rot * ax * ax;
            ws.s[i] = match j.kind {
                JointKind::Revolute => Motion::new(j.axis, nalgebra::Vector3::zeros()),
                JointKind::Prismatic => Motion::new(nalgebra::Vector3::zeros(), j.axis),
            };
        }
        ws
    }

    /// Number of joints of the model this workspace was made for.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Pose of body i in the base frame, as left by the last algorithm that computed it
    /// ([`crate::forward_kinematics`], [`crate::jacobian`], [`crate::potential_energy`]).
    pub fn body_pose(&self, i: usize) -> &Transform {
        &self.o[i]
    }

    /// Pose of body i in body i-1 (the base for i = 0) at the q of the last algorithm.
    pub fn joint_pose(&self, i: usize) -> &Transform {
        &self.x[i]
    }

    /// Velocity of body i in its own frame after [`crate::rnea`], [`crate::aba`] or the energies.
    pub fn body_velocity(&self, i: usize) -> &Motion {
        &self.v[i]
    }

    /// The model is the one this workspace was made for; returns n.
    #[inline]
    pub(crate) fn begin(&self, model: &SerialModel) -> usize {
        assert_eq!(model.dof(), self.n, "workspace made for another model");
        self.n
    }

    /// ^{i-1}M_i(q_i) = placement_i · (rotation about / translation along the axis by q_i), and
    /// the bodies' inertias from the model. The transforms are kept while q stays the same bit
    /// for bit (they depend on q and the constant placements alone); the inertias are read
    /// every call, since an estimate may change them between two calls at one q.
    #[inline]
    pub(crate) fn update_joints(&mut self, model: &SerialModel, q: &[f64]) {
        let n = self.n;
        assert_eq!(q.len(), n, "q has {} entries for {n} joints", q.len());
        for i in 0..n {
            self.inertia[i] = Inertia::from_pi(&model.joints[i].inertial.pi);
        }
        if self.x_valid && q.iter().zip(&self.q_bits).all(|(a, b)| a.to_bits() == *b) {
            return;
        }
        for i in 0..n {
            let pl = &self.placement[i];
            self.x[i] = match self.kind[i] {
                JointKind::Revolute => {
                    let (s, c) = q[i].sin_cos();
                    Transform::new(pl.rot + self.rot_sin[i] * s + self.rot_vers[i] * (1.0 - c), pl.pos)
                }
                JointKind::Prismatic => Transform::new(pl.rot, pl.pos + pl.rot * (self.s[i].lin * q[i])),
            };
            self.q_bits[i] = q[i].to_bits();
        }
        self.x_valid = true;
        self.o_valid = false;
    }

    /// Forward kinematics from `x`: ^0M_i = ^0M_{i-1} ^{i-1}M_i (kept while `x` is).
    #[inline]
    pub(crate) fn update_poses(&mut self) {
        if self.o_valid {
            return;
        }
        self.o[0] = self.x[0];
        for i in 1..self.n {
            self.o[i] = self.o[i - 1].compose(&self.x[i]);
        }
        self.o_valid = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::random_chain;

    /// Every algorithm on a workspace that has seen other q's (and, at one q, other inertial
    /// parameters) gives bit for bit what a fresh workspace gives: the kept transforms and
    /// poses are those of the current q, the inertias those of the current model.
    #[test]
    fn kept_transforms_give_a_fresh_workspaces_results() {
        let mut model = random_chain(11, 7);
        let n = model.dof();
        let q1 = [0.3, -0.5, 0.7, -1.1, 0.4, 0.9, -0.2];
        let q2 = [-0.8, 0.2, 1.3, 0.6, -0.9, 0.1, 0.5];
        let qd = [0.5, -0.3, 0.8, 0.2, -0.6, 0.4, 0.1];
        let p = nalgebra::Vector3::new(0.0, 0.05, 0.1);
        let mut ws = Workspace::new(&model);
        let (mut m, mut y) = (JointMatrix::zeros(), crate::Regressor::new(&model, Default::default()));
        let (mut j, mut jd) = (crate::Jacobian::zeros(), crate::Jacobian::zeros());
        crate::crba(&model, &mut ws, &q1, &mut m);
        crate::jacobian(&model, &mut ws, &q2, n - 1, &p, &mut j);
        crate::regressor(&model, &mut ws, &q1, &qd, &qd, &qd, &mut y);
        // Same q, new parameters: CRBA must see them.
        let mut pi = model.joints[3].inertial.pi;
        pi[0] *= 2.0;
        pi[9] *= 1.5;
        model.joints[3].inertial.pi = pi;
        crate::crba(&model, &mut ws, &q1, &mut m);
        let bias = crate::jacobian_derivative(&model, &mut ws, &q1, &qd, n - 1, &p, &mut j, &mut jd);
        let mut fresh = Workspace::new(&model);
        let mut m_f = JointMatrix::zeros();
        let (mut j_f, mut jd_f) = (crate::Jacobian::zeros(), crate::Jacobian::zeros());
        crate::crba(&model, &mut fresh, &q1, &mut m_f);
        let mut fresh2 = Workspace::new(&model);
        let bias_f = crate::jacobian_derivative(&model, &mut fresh2, &q1, &qd, n - 1, &p, &mut j_f, &mut jd_f);
        assert_eq!(m, m_f);
        assert_eq!((j, jd, bias.ang, bias.lin), (j_f, jd_f, bias_f.ang, bias_f.lin));
        for i in 0..n {
            assert_eq!(ws.body_pose(i).rot, fresh2.body_pose(i).rot);
            assert_eq!(ws.body_pose(i).pos, fresh2.body_pose(i).pos);
        }
        // The mass matrix changed with the parameters (the test can tell).
        let mut m_old = JointMatrix::zeros();
        crate::crba(&random_chain(11, 7), &mut fresh, &q1, &mut m_old);
        assert_ne!(m, m_old);
    }
}

//! Inverse dynamics: the recursive Newton-Euler algorithm (Featherstone Table 5.1), its
//! two-velocity Slotine-Li form, gravity, the Christoffel-consistent Coriolis matrix and joint
//! friction. Rigid-body terms only: friction is separate ([`friction`]), as in Pinocchio.

use crate::model::SerialModel;
use crate::spatial::{Force, Inertia, Motion};
use crate::workspace::{JointMatrix, Workspace};

/// The base's spatial acceleration that stands for gravity: a_0 = -a_g (Featherstone §5.3).
#[inline]
fn base_acceleration(model: &SerialModel) -> Motion {
    Motion::new(nalgebra::Vector3::zeros(), -model.gravity)
}

/// Featherstone's backward pass: tau_i = S_iᵀ f_i, f_{i-1} += ^{i-1}X*_i f_i.
#[inline]
fn backward(ws: &mut Workspace, tau: &mut [f64]) {
    for i in (0..ws.n).rev() {
        tau[i] = ws.s[i].dot(&ws.f[i]);
        if i > 0 {
            let fp = ws.x[i].act_force(&ws.f[i]);
            ws.f[i - 1] += fp;
        }
    }
}

#[inline]
fn check_len(n: usize, name: &str, x: &[f64]) {
    assert_eq!(x.len(), n, "{name} has {} entries for {n} joints", x.len());
}

/// tau = M(q) q'' + C(q, q') q' + g(q), the torques that give acceleration q'' at (q, q')
/// (RNEA, Table 5.1: v_i = ^iX_{i-1} v_{i-1} + S_i q'_i, a_i = ^iX_{i-1} a_{i-1} + S_i q''_i +
/// v_i × S_i q'_i, f_i = I_i a_i + v_i ×* I_i v_i).
pub fn rnea(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
    let n = ws.begin(model);
    for (name, x) in [("qd", qd), ("qdd", qdd), ("tau", &*tau)] {
        check_len(n, name, x);
    }
    ws.update_joints(model, q);
    let a0 = base_acceleration(model);
    for i in 0..n {
        let (vp, ap) = if i == 0 {
            (Motion::ZERO, a0)
        } else {
            (ws.v[i - 1], ws.a[i - 1])
        };
        let x = &ws.x[i];
        let s = ws.s[i];
        let vj = s * qd[i];
        let v = x.act_inv_motion(&vp) + vj;
        let a = x.act_inv_motion(&ap) + s * qdd[i] + v.cross(&vj);
        let inertia = &ws.inertia[i];
        ws.f[i] = inertia.mul_motion(&a) + v.cross_force(&inertia.mul_motion(&v));
        ws.v[i] = v;
        ws.a[i] = a;
    }
    backward(ws, tau);
}

/// The Slotine-Li form M(q) zeta + C(q, q') xi + g(q) with the Christoffel-consistent C, for a
/// reference velocity xi and acceleration zeta (xi = q'_r, zeta = q''_r).
///
/// RNEA run on two velocities (after Niemeyer & Slotine 1991): body velocities v_i = J_i q'
/// and w_i = J_i xi, the reference acceleration a_i = J_i zeta + J'_i(q') xi, recursively
/// a_i = ^iX_{i-1} a_{i-1} + S_i zeta_i + v_i × S_i xi_i, and the body force
/// f_i = I_i a_i + B_i(v_i) w_i with the symmetric split of the velocity products
/// B(v) w = ½ [v ×* (I w) + w ×* (I v) - I (v × w)] (Echeandia & Wensing 2021). With xi = q'
/// it is RNEA's v ×* I v; the split makes C(q, x) y = C(q, y) x and M' = C + Cᵀ.
#[allow(clippy::too_many_arguments)]
pub fn rnea_two_velocity(
    model: &SerialModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    xi: &[f64],
    zeta: &[f64],
    tau: &mut [f64],
) {
    let n = ws.begin(model);
    for (name, x) in [("qd", qd), ("xi", xi), ("zeta", zeta), ("tau", &*tau)] {
        check_len(n, name, x);
    }
    ws.update_joints(model, q);
    let a0 = base_acceleration(model);
    for i in 0..n {
        let (vp, wp, ap) = if i == 0 {
            (Motion::ZERO, Motion::ZERO, a0)
        } else {
            (ws.v[i - 1], ws.w[i - 1], ws.a[i - 1])
        };
        let x = &ws.x[i];
        let s = ws.s[i];
        let wj = s * xi[i];
        let v = x.act_inv_motion(&vp) + s * qd[i];
        let w = x.act_inv_motion(&wp) + wj;
        let a = x.act_inv_motion(&ap) + s * zeta[i] + v.cross(&wj);
        let inertia = &ws.inertia[i];
        ws.f[i] = inertia.mul_motion(&a) + velocity_product(inertia, &v, &inertia.mul_motion(&v), &w);
        ws.v[i] = v;
        ws.w[i] = w;
        ws.a[i] = a;
    }
    backward(ws, tau);
}

/// B(v) w = ½ [v ×* (I w) + w ×* (I v) - I (v × w)], given h = I v.
#[inline]
fn velocity_product(inertia: &Inertia, v: &Motion, h: &Force, w: &Motion) -> Force {
    (v.cross_force(&inertia.mul_motion(w)) + w.cross_force(h) - inertia.mul_motion(&v.cross(w))) * 0.5
}

/// g(q) = ∂U/∂q, the torques that hold the arm still against gravity.
pub fn gravity(model: &SerialModel, ws: &mut Workspace, q: &[f64], g: &mut [f64]) {
    let n = ws.begin(model);
    check_len(n, "g", g);
    ws.update_joints(model, q);
    let mut a = base_acceleration(model);
    for i in 0..n {
        a = ws.x[i].act_inv_motion(&a);
        ws.f[i] = ws.inertia[i].mul_motion(&a);
    }
    backward(ws, g);
}

/// The Christoffel-consistent Coriolis matrix C(q, q') (C_kj = Σ_l Γ_kjl q'_l with the
/// Christoffel symbols of M), so that M' = C + Cᵀ (x ᵀ (M' - 2C) x = 0), written in the
/// top-left n x n of `c`. Column j is [`rnea_two_velocity`]'s C(q, q') e_j, computed from body
/// j outwards on kinematics shared by all columns: O(n²).
pub fn coriolis_matrix(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64], c: &mut JointMatrix) {
    let n = ws.begin(model);
    check_len(n, "qd", qd);
    ws.update_joints(model, q);
    for i in 0..n {
        let vp = if i == 0 { Motion::ZERO } else { ws.v[i - 1] };
        ws.v[i] = ws.x[i].act_inv_motion(&vp) + ws.s[i] * qd[i];
        ws.h[i] = ws.inertia[i].mul_motion(&ws.v[i]);
    }
    for j in 0..n {
        // xi = e_j, zeta = 0, no gravity: w and a vanish on the bodies before j.
        let mut w = ws.s[j];
        let mut a = ws.v[j].cross(&w);
        for i in j..n {
            if i > j {
                w = ws.x[i].act_inv_motion(&w);
                a = ws.x[i].act_inv_motion(&a);
            }
            let inertia = &ws.inertia[i];
            ws.f[i] = inertia.mul_motion(&a) + velocity_product(inertia, &ws.v[i], &ws.h[i], &w);
        }
        for i in (0..n).rev() {
            if i < j {
                // Nothing of its own: only what its children pass on.
                let fp = ws.x[i + 1].act_force(&ws.f[i + 1]);
                ws.f[i] = fp;
            } else if i + 1 < n {
                let fp = ws.x[i + 1].act_force(&ws.f[i + 1]);
                ws.f[i] += fp;
            }
            c[(i, j)] = ws.s[i].dot(&ws.f[i]);
        }
    }
}

/// Joint friction tau_f = F_v q' + F_c sign(q') (sign 0 = 0), the model's viscous and Coulomb
/// coefficients; the plant's M q'' + C q' + g + tau_f = tau.
pub fn friction(model: &SerialModel, qd: &[f64], tau_f: &mut [f64]) {
    let n = model.dof();
    check_len(n, "qd", qd);
    check_len(n, "tau_f", tau_f);
    for ((t, j), &v) in tau_f.iter_mut().zip(&model.joints).zip(qd) {
        let sign = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        *t = j.viscous * v + j.coulomb * sign;
    }
}

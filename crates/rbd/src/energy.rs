//! Kinetic and potential energy (for tests of the dynamics: g = ∂U/∂q, T + U conserved).

use crate::model::SerialModel;
use crate::spatial::Motion;
use crate::workspace::Workspace;

/// T = ½ Σ v_iᵀ I_i v_i (= ½ q'ᵀ M q').
pub fn kinetic_energy(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64]) -> f64 {
    let n = ws.begin(model);
    assert_eq!(qd.len(), n, "qd has {} entries for {n} joints", qd.len());
    ws.update_joints(model, q);
    let mut t = 0.0;
    for i in 0..n {
        let vp = if i == 0 { Motion::ZERO } else { ws.v[i - 1] };
        let v = ws.x[i].act_inv_motion(&vp) + ws.s[i] * qd[i];
        t += 0.5 * v.dot(&ws.inertia[i].mul_motion(&v));
        ws.v[i] = v;
    }
    t
}

/// U = -Σ m_i a_gᵀ c_i, c_i the centre of mass of body i in the base frame (zero at the base
/// origin); leaves the forward kinematics in the workspace.
pub fn potential_energy(model: &SerialModel, ws: &mut Workspace, q: &[f64]) -> f64 {
    let n = ws.begin(model);
    ws.update_joints(model, q);
    ws.update_poses();
    let mut u = 0.0;
    for i in 0..n {
        let o = &ws.o[i];
        let b = &ws.inertia[i];
        // m c in the base frame = R h + m p.
        u -= model.gravity.dot(&(o.rot * b.h + o.pos * b.m));
    }
    u
}

//! Forward dynamics by the articulated-body algorithm (Featherstone Table 7.1), O(n).

use crate::model::SerialModel;
use crate::spatial::{ArticulatedInertia, Motion};
use crate::workspace::Workspace;

/// q'' = M(q)⁻¹ (tau - C(q, q') q' - g(q)), rigid-body terms only (subtract [`crate::friction`]
/// from tau first). Three passes:
/// 1. v_i = ^iX_{i-1} v_{i-1} + S_i q'_i, c_i = v_i × S_i q'_i, Iᴬ_i = I_i, pᴬ_i = v_i ×* I_i v_i;
/// 2. from the tip: U_i = Iᴬ_i S_i, D_i = S_iᵀ U_i, u_i = tau_i - S_iᵀ pᴬ_i, and the parent
///    receives Iᵃ = Iᴬ_i - U_i D_i⁻¹ U_iᵀ and pᵃ = pᴬ_i + Iᵃ c_i + U_i D_i⁻¹ u_i;
/// 3. from the base (a_0 = -a_g): a' = ^iX_{i-1} a_{i-1} + c_i, q''_i = D_i⁻¹ (u_i - U_iᵀ a'),
///    a_i = a' + S_i q''_i.
///
/// A body chain that cannot move a joint (D_i = 0) gives non-finite accelerations.
pub fn aba(model: &SerialModel, ws: &mut Workspace, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) {
    let n = ws.begin(model);
    for (name, x) in [("qd", qd), ("tau", tau), ("qdd", &*qdd)] {
        assert_eq!(x.len(), n, "{name} has {} entries for {n} joints", x.len());
    }
    ws.update_joints(model, q);
    for i in 0..n {
        let vp = if i == 0 { Motion::ZERO } else { ws.v[i - 1] };
        let vj = ws.s[i] * qd[i];
        let v = ws.x[i].act_inv_motion(&vp) + vj;
        let inertia = &ws.inertia[i];
        ws.c[i] = v.cross(&vj);
        ws.ia[i] = ArticulatedInertia::from(*inertia);
        ws.pa[i] = v.cross_force(&inertia.mul_motion(&v));
        ws.v[i] = v;
    }
    for i in (0..n).rev() {
        let u = ws.ia[i].mul_motion(&ws.s[i]);
        let dinv = 1.0 / ws.s[i].dot(&u);
        let ui = tau[i] - ws.s[i].dot(&ws.pa[i]);
        ws.u[i] = u;
        ws.dinv[i] = dinv;
        ws.uu[i] = ui;
        if i > 0 {
            let ia = ws.ia[i].sub_outer(&u, 1.0 / dinv);
            let pa = ws.pa[i] + ia.mul_motion(&ws.c[i]) + u * (dinv * ui);
            let x = &ws.x[i];
            let ia_p = x.act_articulated(&ia);
            let pa_p = x.act_force(&pa);
            ws.ia[i - 1] += ia_p;
            ws.pa[i - 1] += pa_p;
        }
    }
    let mut ap = Motion::new(nalgebra::Vector3::zeros(), -model.gravity);
    for i in 0..n {
        let a = ws.x[i].act_inv_motion(&ap) + ws.c[i];
        let qddi = ws.dinv[i] * (ws.uu[i] - a.dot(&ws.u[i]));
        qdd[i] = qddi;
        ap = a + ws.s[i] * qddi;
        ws.a[i] = ap;
    }
}

//! Approximate inverse dynamics in task space with an H-infinity state-feedback outer loop
//! (source 003, "Approximate IDC + a robust H-infinity controller": a fixed H_c in place of
//! H(x, x') = C_x x', M^ the full M^_x(x) or the fixed 2 / (M_max + M_min) I of section 6.1.4):
//!
//!   u = M^ a + H_c + g^_x(x),   tau = J^T u,   a = x''_d + v,
//!
//! which leaves, per task coordinate, e = [x~; x~'] with
//!
//!   e' = A_0 e + B_1 eta + B_2 v,   A_0 = [[0, 1], [0, 0]],   B_1 = B_2 = B = [0; 1],
//!   z = [c_p x~; c_v x~'; r_u v],
//!
//! eta = (M_x^-1 M^ - I) a + M_x^-1 (H_c - C_x x' + g^_x - g_x) the disturbance. The state-feedback
//! H-infinity design (Doyle, Glover, Khargonekar & Francis, "State-space solutions to standard
//! H2 and H-infinity control problems", IEEE TAC 1989; with v~ = r_u v so that D_12^T D_12 = I,
//! B_2 = B / r_u): for gamma > 0, if the Riccati equation
//!
//!   A_0^T X + X A_0 + X (gamma^-2 B_1 B_1^T - B_2 B_2^T) X + C_1^T C_1 = 0,  C_1 = diag(c_p, c_v),
//!
//! has a stabilizing solution X >= 0, then v = -(1 / r_u) B_2^T X e = -(1 / r_u^2) B^T X e =
//! -k_p x~ - k_d x~' makes the L2 gain from eta to z at most gamma (V = e^T X e:
//! V' + |z|^2 - gamma^2 |eta|^2 <= 0). X is found at construction from the stable invariant
//! subspace of the Hamiltonian [[A_0, R], [-C_1^T C_1, -A_0^T]] (matrix sign function, Roberts'
//! Newton iteration with determinant scaling); the smallest feasible gamma by bisection; the
//! design gamma is 1.1 times it unless given. (With the disturbance matched to the control,
//! B_1 = B_2 r_u, the infimum is gamma = r_u, not attained: the gains grow without bound as
//! gamma -> r_u; the tests check the bisection against that.) Not per tick: compute is a PD on
//! the fixed gains.

use super::ApproxInertia;
use crate::law::LawId;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec, MAX_TASK};
use nalgebra::{Matrix2, Matrix4, SMatrix};

type M2 = Matrix2<f64>;
type M4 = Matrix4<f64>;

/// The weights of one coordinate's performance output z = [c_p x~; c_v x~'; r_u v].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HinfWeights {
    pub c_pos: f64,
    pub c_vel: f64,
    pub r_u: f64,
}

impl HinfWeights {
    fn check(&self) -> Result<(), String> {
        if !(self.c_pos > 0.0 && self.c_pos.is_finite() && self.c_vel >= 0.0 && self.r_u > 0.0) {
            return Err(format!(
                "need c_pos > 0, c_vel >= 0, r_u > 0, got {}, {}, {}",
                self.c_pos, self.c_vel, self.r_u
            ));
        }
        Ok(())
    }
}

/// One coordinate's design at the chosen gamma.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HinfAxis {
    pub weights: HinfWeights,
    /// The stabilizing X >= 0 of the Riccati equation.
    pub x: M2,
    /// v = -kp x~ - kd x~'.
    pub kp: f64,
    pub kd: f64,
    /// The smallest feasible gamma of this coordinate (bisection).
    pub gamma_min: f64,
}

/// The stabilizing solution X >= 0 of the H-infinity Riccati equation of one coordinate at
/// `gamma`, or `None` where none exists (gamma not feasible). Not real-time.
pub fn hinf_riccati(w: &HinfWeights, gamma: f64) -> Option<M2> {
    if !(gamma > 0.0 && gamma.is_finite()) {
        return None;
    }
    let a = M2::new(0.0, 1.0, 0.0, 0.0);
    // gamma^-2 B1 B1^T - B2 B2^T with B1 = B, B2 = B / r_u.
    let r = M2::new(0.0, 0.0, 0.0, gamma.powi(-2) - w.r_u.powi(-2));
    let q = M2::new(w.c_pos * w.c_pos, 0.0, 0.0, w.c_vel * w.c_vel);
    let mut h = M4::zeros();
    h.fixed_view_mut::<2, 2>(0, 0).copy_from(&a);
    h.fixed_view_mut::<2, 2>(0, 2).copy_from(&r);
    h.fixed_view_mut::<2, 2>(2, 0).copy_from(&(-q));
    h.fixed_view_mut::<2, 2>(2, 2).copy_from(&(-a.transpose()));
    // sign(H) by Z <- (c Z + (c Z)^-1) / 2, c = |det Z|^(-1/4): fails (singular or no
    // convergence) when H has eigenvalues on the imaginary axis.
    let mut z = h;
    let mut converged = false;
    for _ in 0..200 {
        let det = z.determinant().abs();
        if !(det > 0.0 && det.is_finite()) {
            return None;
        }
        let c = det.powf(-0.25);
        let next = (z * c + z.try_inverse()? / c) * 0.5;
        let step = (next - z).norm();
        z = next;
        if step <= 1e-13 * z.norm() {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    // The stable subspace ker(sign(H) + I) = span [I; X]: [W12; W22 + I] X = -[W11 + I; W21].
    let i2 = M2::identity();
    let mut lhs = SMatrix::<f64, 4, 2>::zeros();
    let mut rhs = SMatrix::<f64, 4, 2>::zeros();
    lhs.fixed_view_mut::<2, 2>(0, 0).copy_from(&z.fixed_view::<2, 2>(0, 2));
    lhs.fixed_view_mut::<2, 2>(2, 0)
        .copy_from(&(z.fixed_view::<2, 2>(2, 2) + i2));
    rhs.fixed_view_mut::<2, 2>(0, 0)
        .copy_from(&(-(z.fixed_view::<2, 2>(0, 0) + i2)));
    rhs.fixed_view_mut::<2, 2>(2, 0)
        .copy_from(&(-z.fixed_view::<2, 2>(2, 0)));
    let x = (lhs.transpose() * lhs).try_inverse()? * (lhs.transpose() * rhs);
    let x = (x + x.transpose()) * 0.5;
    // X >= 0, the equation holds, A + R X Hurwitz (2x2: trace < 0, det > 0).
    let res = a.transpose() * x + x * a + x * r * x + q;
    let scale = q.norm() + x.norm() * x.norm() * r.norm() + 2.0 * x.norm();
    let acl = a + r * x;
    let (ev_min, tr, det) = (x.symmetric_eigenvalues().min(), acl.trace(), acl.determinant());
    let ok = x.iter().all(|v| v.is_finite())
        && res.norm() <= 1e-8 * scale
        && ev_min >= -1e-9 * x.norm()
        && tr < 0.0
        && det > 0.0;
    ok.then_some(x)
}

/// The smallest gamma with a stabilizing X >= 0 (to a relative 1e-9) by bisection on
/// [0, hi], hi doubled from 1 until feasible. Not real-time.
pub fn hinf_gamma_min(w: &HinfWeights) -> Result<f64, String> {
    w.check()?;
    let mut hi = 1.0;
    while hinf_riccati(w, hi).is_none() {
        hi *= 2.0;
        if hi > 1e12 {
            return Err(format!("no feasible gamma up to 1e12 for {w:?}"));
        }
    }
    let mut lo = 0.0;
    while hi - lo > 1e-9 * hi {
        let mid = 0.5 * (lo + hi);
        if hinf_riccati(w, mid).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

/// gamma = GAMMA_MARGIN x the smallest feasible one, unless given.
pub const GAMMA_MARGIN: f64 = 1.1;

#[derive(Debug, Clone)]
pub struct TaskApproxIdcHinf {
    pub inertia: ApproxInertia,
    /// The fixed H_c standing in for C_x x' (0 by default).
    pub h_c: TaskVec,
    /// The design gamma, common to the coordinates (the task's L2 gain is their largest).
    pub gamma: f64,
    /// The per-coordinate designs (the model's m coordinates; the rest unused).
    pub axes: [Option<HinfAxis>; MAX_TASK],
    pub kp: TaskVec,
    pub kd: TaskVec,
    names: Vec<&'static str>,
}

impl TaskApproxIdcHinf {
    /// Weights c_pos > 0, c_vel >= 0, r_u > 0 per task coordinate; `gamma` None = 1.1 x the
    /// smallest feasible over the coordinates, Some(g) = g (must be feasible on every one).
    pub fn new(
        model: &dyn TaskModel,
        c_pos: TaskVec,
        c_vel: TaskVec,
        r_u: TaskVec,
        gamma: Option<f64>,
        inertia: ApproxInertia,
        h_c: TaskVec,
    ) -> Result<Self, String> {
        if let ApproxInertia::Fixed { m_min, m_max } = inertia {
            if !(m_min > 0.0 && m_max >= m_min) {
                return Err(format!("need 0 < m_min <= m_max, got {m_min}, {m_max}"));
            }
        }
        let m = model.task_dim().min(MAX_TASK);
        let names = model.coordinate_names().to_vec();
        let name = |i: usize| names.get(i).copied().unwrap_or("?");
        let mut weights = [None; MAX_TASK];
        let mut gamma_min = [0.0; MAX_TASK];
        for i in 0..m {
            let w = HinfWeights {
                c_pos: c_pos[i],
                c_vel: c_vel[i],
                r_u: r_u[i],
            };
            gamma_min[i] = hinf_gamma_min(&w).map_err(|e| format!("coordinate {}: {e}", name(i)))?;
            weights[i] = Some(w);
        }
        let worst = gamma_min.iter().copied().fold(0.0, f64::max);
        let gamma = match gamma {
            None => GAMMA_MARGIN * worst,
            Some(g) if g > worst && g.is_finite() => g,
            Some(g) => return Err(format!("gamma = {g} not above the smallest feasible {worst}")),
        };
        let (mut kp, mut kd) = (TaskVec::zeros(), TaskVec::zeros());
        let mut axes = [None; MAX_TASK];
        for i in 0..m {
            let w = weights[i].expect("set above");
            let x = hinf_riccati(&w, gamma)
                .ok_or_else(|| format!("coordinate {}: no Riccati solution at gamma = {gamma}", name(i)))?;
            // v = -(1 / r_u^2) B^T X e.
            kp[i] = x[(1, 0)] / (w.r_u * w.r_u);
            kd[i] = x[(1, 1)] / (w.r_u * w.r_u);
            axes[i] = Some(HinfAxis {
                weights: w,
                x,
                kp: kp[i],
                kd: kd[i],
                gamma_min: gamma_min[i],
            });
        }
        Ok(Self {
            inertia,
            h_c,
            gamma,
            axes,
            kp,
            kd,
            names,
        })
    }

    /// gamma and the gains, for the controller's report.
    pub fn summary(&self) -> String {
        let mut s = format!("gamma {:.4}", self.gamma);
        for (i, a) in self.axes.iter().enumerate() {
            if let Some(a) = a {
                let name = self.names.get(i).copied().unwrap_or("?");
                s += &format!("; {name}: kp {:.4} kd {:.4} (gamma_min {:.4})", a.kp, a.kd, a.gamma_min);
            }
        }
        s
    }
}

impl TaskLaw for TaskApproxIdcHinf {
    fn id(&self) -> LawId {
        LawId::TaskApproxIdcHinf
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let (e, ed) = (x.x_err(), x.xd_err());
        let a = x.desired.qdd - self.kp.component_mul(&e) - self.kd.component_mul(&ed);
        super::approx_idc(model, x, &self.inertia, &self.h_c, &a)
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use nalgebra::{Complex, Vector2};

    /// kp = c_p / (r_u^2 sqrt(beta)) = 100 at gamma = 1.1 r_u, r_u = 1 (beta = 1 - 1 / 1.21).
    const C_POS: f64 = 41.66;
    const C_VEL: f64 = 5.0;

    fn law(model: &LewisTask, inertia: ApproxInertia) -> TaskApproxIdcHinf {
        TaskApproxIdcHinf::new(
            model,
            task_gains(&[C_POS, C_POS]),
            task_gains(&[C_VEL, C_VEL]),
            task_gains(&[1.0, 1.0]),
            None,
            inertia,
            TaskVec::zeros(),
        )
        .unwrap()
    }

    /// |G(jw)| of one coordinate's closed loop eta -> z: e' = (A_0 - B [kp kd]) e + B eta,
    /// z = [c_p e1; c_v e2; -r_u (kp e1 + kd e2)].
    fn gain_at(a: &HinfAxis, w: f64) -> f64 {
        let s = Complex::new(0.0, w);
        // (s I - A_cl)^-1 B = [1; s] / (s^2 + kd s + kp).
        let den = s * s + s * a.kd + a.kp;
        let e1 = Complex::new(1.0, 0.0) / den;
        let e2 = s / den;
        let z3 = (e1 * a.kp + e2 * a.kd) * a.weights.r_u;
        ((e1 * a.weights.c_pos).norm_sqr() + (e2 * a.weights.c_vel).norm_sqr() + z3.norm_sqr()).sqrt()
    }

    #[test]
    fn bisection_finds_the_analytic_infimum_and_x_matches_the_closed_form() {
        // Matched disturbance: gamma_min = r_u; at gamma, beta = r_u^-2 - gamma^-2 and
        // x12 = c_p / sqrt(beta), x22 = sqrt((2 x12 + c_v^2) / beta), x11 = beta x12 x22.
        for w in [
            HinfWeights {
                c_pos: C_POS,
                c_vel: C_VEL,
                r_u: 1.0,
            },
            HinfWeights {
                c_pos: 3.0,
                c_vel: 0.0,
                r_u: 0.2,
            },
        ] {
            let g_min = hinf_gamma_min(&w).unwrap();
            eprintln!(
                "task_approx_idc_hinf: {w:?}: bisection gamma_min {g_min:.8} (analytic {})",
                w.r_u
            );
            assert!((g_min / w.r_u - 1.0).abs() < 1e-4, "gamma_min {g_min} vs r_u {}", w.r_u);
            assert!(hinf_riccati(&w, 0.99 * w.r_u).is_none());
            let gamma = GAMMA_MARGIN * g_min;
            let x = hinf_riccati(&w, gamma).unwrap();
            let beta = w.r_u.powi(-2) - gamma.powi(-2);
            let x12 = w.c_pos / beta.sqrt();
            let x22 = ((2.0 * x12 + w.c_vel * w.c_vel) / beta).sqrt();
            let closed = M2::new(beta * x12 * x22, x12, x12, x22);
            assert!((x - closed).norm() < 1e-8 * closed.norm(), "{x} vs {closed}");
        }
    }

    #[test]
    fn the_closed_loop_l2_gain_from_eta_to_z_is_below_gamma() {
        let model = LewisTask::new(lewis(true));
        let l = law(&model, ApproxInertia::Full);
        eprintln!("task_approx_idc_hinf: {}", l.summary());
        assert!((l.gamma - GAMMA_MARGIN).abs() < 1e-3);
        for a in l.axes.iter().flatten() {
            // Log sweep 1e-3 .. 1e4 rad/s, 20 000 points, and w = 0.
            let peak = (0..=20_000)
                .map(|k| 10f64.powf(-3.0 + 7.0 * f64::from(k) / 20_000.0))
                .chain([0.0])
                .map(|w| gain_at(a, w))
                .fold(0.0, f64::max);
            eprintln!(
                "task_approx_idc_hinf: kp {:.3} kd {:.3}: peak |G(jw)| {peak:.5} <= gamma {:.5} (infimum {:.5})",
                a.kp, a.kd, l.gamma, a.gamma_min
            );
            assert!(peak <= l.gamma, "peak {peak} above gamma {}", l.gamma);
            // No feedback reaches below the infimum.
            assert!(peak >= a.gamma_min * (1.0 - 1e-6), "peak {peak} below {}", a.gamma_min);
        }
        // A gamma below the infimum is refused.
        let bad = TaskApproxIdcHinf::new(
            &model,
            task_gains(&[C_POS, C_POS]),
            task_gains(&[C_VEL, C_VEL]),
            task_gains(&[1.0, 1.0]),
            Some(0.9),
            ApproxInertia::Full,
            TaskVec::zeros(),
        );
        assert!(bad.is_err());
    }

    /// eta = x~'' - v from the true dynamics at the tick: x'' = M_x^-1 (J^-T tau - C_x x' - g_x).
    fn eta_z(k: &Tick, l: &TaskApproxIdcHinf) -> (Vector2<f64>, f64) {
        let st = k.st;
        let j = st.j.fixed_view::<2, 2>(0, 0).into_owned();
        let u = j.transpose().try_inverse().unwrap() * k.tau;
        let mx = st.m.fixed_view::<2, 2>(0, 0).into_owned();
        let cx = st.c.fixed_view::<2, 2>(0, 0).into_owned();
        let xd = Vector2::new(st.xd[0], st.xd[1]);
        let xdd = mx.try_inverse().unwrap() * (u - cx * xd - Vector2::new(st.g[0], st.g[1]));
        let d = test_circle().eval(k.t);
        let ed = Vector2::new(xd[0] - d.qd[0], xd[1] - d.qd[1]);
        let mut eta = Vector2::zeros();
        let mut z2 = 0.0;
        for i in 0..2 {
            let a = l.axes[i].unwrap();
            let v = -a.kp * k.x_err[i] - a.kd * ed[i];
            eta[i] = xdd[i] - d.qdd[i] - v;
            z2 += (a.weights.c_pos * k.x_err[i]).powi(2) + (a.weights.c_vel * ed[i]).powi(2) + v * v;
        }
        (eta, z2)
    }

    #[test]
    fn tracks_the_circle_with_the_fixed_inertia_and_attenuates_eta_by_gamma() {
        let (m_min, m_max) = {
            let mut samples = Vec::new();
            for i in 0..24 {
                for rad in [0.0, 0.15, 0.3] {
                    let phi = f64::from(i) * std::f64::consts::TAU / 24.0;
                    let q = ik([1.0 + rad * phi.cos(), 0.8 + rad * phi.sin()]);
                    samples.push(crate::model::pad(&[q[0], q[1]]));
                }
            }
            super::super::inverse_inertia_bounds(&mut LewisTask::new(lewis(true)), &samples).unwrap()
        };
        let fixed = ApproxInertia::Fixed { m_min, m_max };
        let model = LewisTask::new(lewis(true));
        // From x = x_d(0), x' = x'_d(0) (e(0) = 0): int |z|^2 <= gamma^2 int |eta|^2 over the run.
        let l = law(&model, fixed);
        let (mut ez, mut ee, mut worst) = (0.0, 0.0, 0.0f64);
        run_from(
            Box::new(l.clone()),
            LewisTask::new(lewis(true)),
            lewis(true),
            on_trajectory(&test_circle()),
            &test_circle(),
            6.0,
            |k| {
                let (eta, z2) = eta_z(k, &l);
                ee += eta.norm_squared() * 1e-3;
                ez += z2 * 1e-3;
                worst = worst.max(k.x_err.amax());
            },
        );
        let ratio = (ez / ee).sqrt();
        eprintln!(
            "task_approx_idc_hinf: fixed M^ on the circle: ||z||_2 / ||eta||_2 = {ratio:.4} (gamma {:.4}), ||eta||_2 {:.3}, max |x~| {worst:.3e} m",
            l.gamma,
            ee.sqrt()
        );
        assert!(ee > 1e-2, "eta too small to test anything: {ee}");
        assert!(ratio <= l.gamma, "L2 ratio {ratio} above gamma {}", l.gamma);
        // From rest 0.1 m inside the circle: the error decays to the eta-driven floor.
        let (mut head, mut tail) = (0.0f64, 0.0f64);
        run(
            Box::new(l.clone()),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            6.0,
            |k| {
                if k.t < 0.5 {
                    head = head.max(k.x_err.amax());
                }
                if k.t >= 4.0 {
                    tail = tail.max(k.x_err.amax());
                }
            },
        );
        eprintln!("task_approx_idc_hinf: fixed M^ from off the circle: |x~| first 0.5 s {head:.3e}, tail {tail:.3e} m (on-circle start max {worst:.3e})");
        assert!(tail < 0.05 * head, "head {head}, tail {tail}");
        // The tail is the forced response of the on-circle run, not the transient.
        assert!(tail < 2.0 * worst, "tail {tail} vs on-circle max {worst}");
    }
}

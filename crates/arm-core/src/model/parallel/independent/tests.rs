//! The model (Jacobian projection, in the actuated joints) against the independent constrained
//! formulation, at random assembled states, velocities and torques: both arms, vertical and
//! horizontal, with and without friction, reference and random physical parameters.

use super::super::tests::{five_bar, rrr3, VERTICAL};
use super::super::{FiveBar, PlanarParallel, Plane, Rrr3};
use super::*;
use crate::model::dynamic::Joints;
use crate::model::ArmModel;
use crate::rng::SplitMix64;

/// Tolerance of the model/independent agreement (relative, the brief's ~1e-8).
const TOL: f64 = 1e-8;

fn pad(v: &Vector3<f64>) -> Joints {
    Joints::from_fn(|i, _| if i < 3 { v[i] } else { 0.0 })
}

fn head(v: &Joints) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// A physical body: mass centre at (c_x, c_y) from the reference point, radius of gyration r_g.
fn random_body(rng: &mut SplitMix64, cx: (f64, f64), cy: f64) -> [f64; 4] {
    let m = rng.uniform(0.1, 1.0);
    let (x, y, rg) = (rng.uniform(cx.0, cx.1), rng.uniform(-cy, cy), rng.uniform(0.02, 0.08));
    [m, m * x, m * y, m * (x * x + y * y + rg * rg)]
}

fn random_theta(arm: &PlanarParallel, rng: &mut SplitMix64) -> Vec<f64> {
    let n = arm.n();
    let leg = arm.geometry.legs[0];
    let mut t = Vec::new();
    for _ in 0..n {
        t.extend(random_body(rng, (0.0, leg.l1), 0.03));
        t.extend(random_body(rng, (0.0, leg.l2), 0.03));
    }
    if n == 3 {
        t.extend(random_body(rng, (-0.03, 0.03), 0.03));
    }
    if arm.friction {
        t.extend((0..n).map(|_| rng.uniform(0.005, 0.05)));
    }
    t
}

/// Every combination of arm, plane, friction and parameters (reference or random).
fn cases() -> Vec<(String, PlanarParallel)> {
    let mut rng = SplitMix64::new(31);
    let mut out = Vec::new();
    for plane in [VERTICAL, Plane::Horizontal] {
        for friction in [false, true] {
            for arm in [five_bar(plane, friction), rrr3(plane, friction)] {
                let name = format!("{} {:?} friction={friction}", arm.kind(), plane);
                let theta = random_theta(&arm, &mut rng);
                let random = match arm.n() {
                    2 => FiveBar::lab().model(plane, friction, &theta),
                    _ => Rrr3::lab().model(plane, friction, &theta),
                };
                out.push((format!("{name} reference"), arm));
                out.push((format!("{name} random"), random));
            }
        }
    }
    out
}

fn chain_of(arm: &PlanarParallel) -> ClosedChain {
    ClosedChain::new(&arm.geometry, arm.plane.g(), arm.theta_slice(), arm.friction)
}

/// An assembled state away from singularities: pose, z, z' (admissible), torques.
struct Sample {
    x: Vector3<f64>,
    z: DVector<f64>,
    zd: DVector<f64>,
    tau: Vector3<f64>,
}

fn sample(arm: &PlanarParallel, chain: &ClosedChain, rng: &mut SplitMix64) -> Sample {
    let n = arm.n();
    let c = arm.home();
    let r = if n == 2 { [0.1, 0.1, 0.0] } else { [0.06, 0.06, 0.3] };
    loop {
        let x = Vector3::from_fn(|i, _| if i < n { c[i] + rng.uniform(-r[i], r[i]) } else { 0.0 });
        let Some(z) = chain.assemble(&x) else { continue };
        let q = chain.actuated(&z);
        let Ok(k) = arm.geometry.kin(&x, &q) else { continue };
        if k.measures.type1 < 0.25 || k.measures.type2 < 0.2 {
            continue;
        }
        assert!(
            chain.constraint(&z).amax() < 1e-12,
            "{}: z does not assemble",
            arm.kind()
        );
        // The model finds the same pose from these joints (same working and assembly modes).
        arm.set_seed(x);
        let xf = arm.forward(&q).expect("assembles");
        assert!((xf - x).amax() < 1e-10, "{}: FK(q) = {xf}, x = {x}", arm.kind());
        let raw = DVector::from_fn(chain.nz(), |_, _| rng.uniform(-2.0, 2.0));
        let zd = chain.admissible_velocity(&z, &raw).expect("full-rank constraints");
        assert!((chain.constraint_jacobian(&z) * &zd).amax() < 1e-12);
        let tau = Vector3::from_fn(|i, _| if i < n { rng.uniform(-1.0, 1.0) } else { 0.0 });
        return Sample { x, z, zd, tau };
    }
}

/// Worst relative differences over the samples of one case.
#[derive(Debug, Default, Clone, Copy)]
struct Worst {
    /// (1) |q''_constrained - q''_model| / |q''_model|.
    qdd: f64,
    /// (2) the constrained system's dE/dt against tau . q' - q'^T F q' ...
    power_own: f64,
    /// ... and the same with z'' lifted from the model's q''.
    power_model: f64,
    /// E of the independent formulation against the model's energy(q, q').
    energy: f64,
    /// (3) the constrained x'' against J q''_model + J' q'.
    xdd: f64,
}

fn compare(arm: &PlanarParallel, chain: &ClosedChain, samples: usize, seed: u64) -> Worst {
    let mut rng = SplitMix64::new(seed);
    let mut w = Worst::default();
    let n = arm.n();
    for _ in 0..samples {
        let s = sample(arm, chain, &mut rng);
        let q = chain.actuated(&s.z);
        let qd = chain.actuated(&s.zd);
        let (zdd, _) = chain.accelerations(&s.z, &s.zd, &s.tau).expect("regular KKT system");
        let qdd_c = chain.actuated(&zdd);
        arm.set_seed(s.x);
        let qdd_m = head(
            &arm.forward_dynamics(&pad(&q), &pad(&qd), &pad(&s.tau))
                .expect("model assembles"),
        );
        w.qdd = w.qdd.max((qdd_c - qdd_m).amax() / qdd_m.amax());

        let fric: f64 = (0..n).map(|i| chain.legs[i].fv * qd[i] * qd[i]).sum();
        let power = s.tau.dot(&qd) - fric;
        let (m, md, _, g) = chain.terms(&s.z, &s.zd);
        let scale = |zdd: &DVector<f64>| {
            s.zd.dot(&(&m * zdd)).abs() + 0.5 * s.zd.dot(&(&md * &s.zd)).abs() + g.dot(&s.zd).abs() + power.abs()
        };
        let rate = chain.energy_rate(&s.z, &s.zd, &zdd);
        w.power_own = w.power_own.max((rate - power).abs() / scale(&zdd));
        let lifted = chain
            .lift_accelerations(&s.z, &s.zd, &qdd_m)
            .expect("regular passive block");
        let rate_m = chain.energy_rate(&s.z, &s.zd, &lifted);
        w.power_model = w.power_model.max((rate_m - power).abs() / scale(&lifted));

        arm.set_seed(s.x);
        let e_m = arm.energy(&pad(&q), &pad(&qd));
        let e_c = chain.energy(&s.z, &s.zd);
        w.energy = w.energy.max((e_c - e_m).abs() / e_m.abs().max(e_c.abs()));

        let k = arm.geometry.kin(&s.x, &q).unwrap();
        let xd = k.j * qd;
        let jdot = -k.j * arm.jinv_dot(&k, &xd) * k.j;
        let xdd_m = k.j * qdd_m + jdot * qd;
        let xdd_c = chain.task_acceleration(&s.z, &s.zd, &zdd);
        w.xdd = w.xdd.max((xdd_c - xdd_m).amax() / xdd_c.amax());
        assert!((chain.task(&s.z) - s.x).amax() < 1e-12);
    }
    w
}

#[test]
fn serial_leg_is_the_lagrangian_of_a_point_cloud() {
    // Point masses (m, along, across) on each link: T and U summed over the points are the
    // leg's 1/2 th'^T M th' and U; g = dU/dth, M' = dM/dt and C th' = M' th' - dT/dth by
    // central differences.
    let l1 = 0.3;
    let link1 = [(0.4, 0.1, 0.02), (0.3, 0.25, -0.03)];
    let link2 = [(0.2, 0.05, -0.01), (0.5, 0.18, 0.04)];
    let params = |pts: &[(f64, f64, f64)]| -> [f64; 4] {
        [
            pts.iter().map(|p| p.0).sum(),
            pts.iter().map(|p| p.0 * p.1).sum(),
            pts.iter().map(|p| p.0 * p.2).sum(),
            pts.iter().map(|p| p.0 * (p.1 * p.1 + p.2 * p.2)).sum(),
        ]
    };
    let leg = SerialLeg {
        base: Vector2::new(0.1, -0.2),
        l1,
        l2: 0.25,
        link1: params(&link1),
        link2: params(&link2),
        fv: 0.0,
    };
    let g = 9.81;
    // Each point's world position as a function of th.
    let points = |th: &Vector2<f64>| -> Vec<(f64, Vector2<f64>)> {
        let mut out: Vec<_> = link1
            .iter()
            .map(|p| (p.0, leg.base + rot(th[0], Vector2::new(p.1, p.2))))
            .collect();
        let elbow = leg.base + u(th[0]) * l1;
        out.extend(
            link2
                .iter()
                .map(|p| (p.0, elbow + rot(th[0] + th[1], Vector2::new(p.1, p.2)))),
        );
        out
    };
    let h = 1e-6;
    let cloud_t = |th: &Vector2<f64>, thd: &Vector2<f64>| -> f64 {
        let (a, b) = (points(&(th + thd * h)), points(&(th - thd * h)));
        a.iter()
            .zip(&b)
            .map(|(p, r)| 0.5 * p.0 * ((p.1 - r.1) / (2.0 * h)).norm_squared())
            .sum()
    };
    let cloud_u = |th: &Vector2<f64>| -> f64 { points(th).iter().map(|p| g * p.0 * p.1[1]).sum() };
    let mut rng = SplitMix64::new(32);
    for _ in 0..20 {
        let th = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
        let thd = Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        let t = 0.5 * thd.dot(&(leg.mass(&th) * thd));
        assert!(
            (t - cloud_t(&th, &thd)).abs() < 1e-8 * t.max(1e-3),
            "T {t} vs {}",
            cloud_t(&th, &thd)
        );
        assert!((leg.potential(&th, g) - cloud_u(&th)).abs() < 1e-12);
        let d = |k: usize| Vector2::from_fn(|i, _| if i == k { h } else { 0.0 });
        let grad_u = Vector2::from_fn(|k, _| (cloud_u(&(th + d(k))) - cloud_u(&(th - d(k)))) / (2.0 * h));
        assert!((grad_u - leg.gravity(&th, g)).amax() < 1e-7);
        let md = (leg.mass(&(th + thd * h)) - leg.mass(&(th - thd * h))) / (2.0 * h);
        assert!((md - leg.mass_rate(&th, &thd)).amax() < 1e-8);
        let t_of = |th: &Vector2<f64>| 0.5 * thd.dot(&(leg.mass(th) * thd));
        let dt_dth = Vector2::from_fn(|k, _| (t_of(&(th + d(k))) - t_of(&(th - d(k)))) / (2.0 * h));
        let want = md * thd - dt_dth;
        assert!((leg.velocity_products(&th, &thd) - want).amax() < 1e-7, "{want}");
    }
}

#[test]
fn free_body_terms_are_its_lagrangian() {
    // The platform: M' by differences, C z' = M' z' - dT/dz (only phi enters), g = dU/dz.
    let body = FreeBody {
        pi: [0.6, 0.02, -0.015, 0.004],
    };
    let (p, v) = (Vector3::new(0.1, -0.05, 0.7), Vector3::new(0.4, -0.3, 2.5));
    let h = 1e-6;
    let md = (body.mass(p[2] + h * v[2]) - body.mass(p[2] - h * v[2])) / (2.0 * h);
    assert!((md - body.mass_rate(p[2], v[2])).amax() < 1e-8);
    let t_of = |phi: f64| 0.5 * v.dot(&(body.mass(phi) * v));
    let dt_dphi = (t_of(p[2] + h) - t_of(p[2] - h)) / (2.0 * h);
    let want = md * v - Vector3::new(0.0, 0.0, dt_dphi);
    assert!((body.velocity_products(p[2], v[2]) - want).amax() < 1e-8, "{want}");
    let d = |k: usize| Vector3::from_fn(|i, _| if i == k { h } else { 0.0 });
    let grad =
        Vector3::from_fn(|k, _| (body.potential(&(p + d(k)), 9.81) - body.potential(&(p - d(k)), 9.81)) / (2.0 * h));
    assert!((grad - body.gravity(p[2], 9.81)).amax() < 1e-7);
}

#[test]
fn constraint_jacobian_and_bias_match_differences_of_the_loop_closure() {
    let mut rng = SplitMix64::new(33);
    let h = 1e-5;
    for (name, arm) in cases().into_iter().take(2) {
        let chain = chain_of(&arm);
        for _ in 0..20 {
            let s = sample(&arm, &chain, &mut rng);
            let a = chain.constraint_jacobian(&s.z);
            for k in 0..chain.nz() {
                let mut d = DVector::zeros(chain.nz());
                d[k] = h;
                let col = (chain.constraint(&(&s.z + &d)) - chain.constraint(&(&s.z - &d))) / (2.0 * h);
                assert!((col - a.column(k)).amax() < 1e-8, "{name}: A column {k}");
            }
            // Phi(z + t z'), second derivative at t = 0 is A' z' (z'' = 0).
            let hd = &s.zd * h;
            let second = (chain.constraint(&(&s.z + &hd)) - chain.constraint(&s.z) * 2.0
                + chain.constraint(&(&s.z - &hd)))
                / (h * h);
            let bias = chain.constraint_bias(&s.z, &s.zd);
            assert!(
                (&second - &bias).amax() < 1e-4 * (1.0 + bias.amax()),
                "{name}: A'z' {bias} vs {second}"
            );
        }
    }
}

#[test]
fn actuated_accelerations_match_the_models_forward_dynamics() {
    for (name, arm) in cases() {
        let w = compare(&arm, &chain_of(&arm), 40, 34);
        println!("{name}: max relative |q''_c - q''_model| = {:.2e}", w.qdd);
        assert!(w.qdd < TOL, "{name}: {w:?}");
    }
}

#[test]
fn energy_rate_is_the_actuator_power_less_friction() {
    for (name, arm) in cases() {
        let w = compare(&arm, &chain_of(&arm), 40, 35);
        println!(
            "{name}: dE/dt vs tau.q' - q'Fq': constrained {:.2e}, model q'' {:.2e}; E vs model energy {:.2e}",
            w.power_own, w.power_model, w.energy
        );
        assert!(
            w.power_own < TOL && w.power_model < TOL && w.energy < TOL,
            "{name}: {w:?}"
        );
    }
}

#[test]
fn task_acceleration_is_the_models_j_qdd_plus_jdot_qd() {
    for (name, arm) in cases() {
        let w = compare(&arm, &chain_of(&arm), 40, 36);
        println!("{name}: max relative |x''_c - (J q'' + J' q')| = {:.2e}", w.xdd);
        assert!(w.xdd < TOL, "{name}: {w:?}");
    }
}

#[test]
fn a_one_percent_parameter_error_fails_the_comparison() {
    // Each parameter of the independent formulation in turn 1 % off (random physical
    // parameters, so every first moment is nonzero): checks (1) and (3) must see it, far above
    // their tolerance. Not the proximal links' masses: a link turning about a fixed joint
    // moves only through its first moment and its inertia about that joint (its mass adds the
    // constant g m A_y to U), so no dynamics can see them.
    for (name, arm) in cases()
        .into_iter()
        .filter(|(n, _)| n.contains("random") && n.contains("Vertical"))
    {
        let theta = arm.theta_slice().to_vec();
        let mut least = Worst {
            qdd: f64::INFINITY,
            power_model: f64::INFINITY,
            energy: f64::INFINITY,
            xdd: f64::INFINITY,
            power_own: 0.0,
        };
        let proximal_mass = |k: usize| k < 8 * arm.n() && k.is_multiple_of(8);
        for k in (0..theta.len()).filter(|k| !proximal_mass(*k)) {
            let mut t = theta.clone();
            t[k] *= 1.01;
            let chain = ClosedChain::new(&arm.geometry, arm.plane.g(), &t, arm.friction);
            let w = compare(&arm, &chain, 10, 37);
            // The perturbed formulation is still a consistent mechanism: its own energy balance holds.
            assert!(w.power_own < TOL, "{name}: parameter {k}: {w:?}");
            assert!(
                w.qdd > 100.0 * TOL,
                "{name}: parameter {k} 1 % off unseen by q'': {w:?}"
            );
            assert!(
                w.xdd > 100.0 * TOL,
                "{name}: parameter {k} 1 % off unseen by x'': {w:?}"
            );
            least.qdd = least.qdd.min(w.qdd);
            least.xdd = least.xdd.min(w.xdd);
            least.power_model = least.power_model.min(w.power_model);
            least.energy = least.energy.min(w.energy);
        }
        println!(
            "{name}: smallest effect of a 1 % parameter error: q'' {:.2e}, x'' {:.2e}, power {:.2e}, energy {:.2e}",
            least.qdd, least.xdd, least.power_model, least.energy
        );
    }
}

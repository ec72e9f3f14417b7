//! Kinematics and joint-space model checks of the five-bar and the 3-RRR.

use super::*;
use crate::model::properties::*;
use crate::model::VecN;
use crate::rng::SplitMix64;

pub(crate) fn five_bar(plane: Plane, friction: bool) -> PlanarParallel {
    let g = FiveBar::lab();
    g.model(plane, friction, &g.reference_theta(friction))
}

pub(crate) fn rrr3(plane: Plane, friction: bool) -> PlanarParallel {
    let g = Rrr3::lab();
    g.model(plane, friction, &g.reference_theta(friction))
}

pub(crate) const VERTICAL: Plane = Plane::Vertical { g: 9.81 };

/// Random poses around the arm's central one (within `r` m and `r` rad).
pub(crate) fn random_pose(arm: &PlanarParallel, rng: &mut SplitMix64, r: f64) -> Vector3<f64> {
    let c = arm.home();
    Vector3::from_fn(|i, _| if i < arm.n() { c[i] + rng.uniform(-r, r) } else { 0.0 })
}

pub(crate) fn joints(v: &Vector3<f64>, n: usize) -> Joints {
    pad_vec(v, n)
}

fn arms() -> [PlanarParallel; 2] {
    [five_bar(VERTICAL, false), rrr3(VERTICAL, false)]
}

#[test]
fn inverse_of_forward_kinematics_is_the_identity() {
    let mut rng = SplitMix64::new(21);
    for arm in arms() {
        let c = arm.home();
        for _ in 0..200 {
            let x = random_pose(&arm, &mut rng, 0.05);
            let q = arm.inverse(&x, &Vector3::zeros()).expect("reachable");
            // FK from the central pose's seed finds x again (same assembly mode) ...
            arm.set_seed(c);
            let xf = arm.forward(&q).expect("assembles");
            assert!((xf - x).amax() < 1e-12, "{}: FK(IK(x)) = {xf} for x = {x}", arm.kind);
            // ... and IK of it gives q back, in each leg's working mode.
            let q2 = arm.inverse(&xf, &q).unwrap();
            assert!((q2 - q).amax() < 1e-12, "{}: IK(FK(q)) = {q2} for q = {q}", arm.kind);
            let k = arm.geometry.kin(&x, &q).unwrap();
            for i in 0..arm.n() {
                let leg = &arm.geometry.legs[i];
                let cross = k.u[i][0] * k.w[i][1] - k.u[i][1] * k.w[i][0];
                assert_eq!(cross.signum(), leg.elbow, "{}: leg {i} left its working mode", arm.kind);
            }
        }
    }
}

#[test]
fn three_rrr_forward_kinematics_reports_no_assembly() {
    let arm = rrr3(VERTICAL, false);
    // Proximal links pointing radially outward: the elbows are 1.13 m apart, the distal links
    // cannot bring the platform joints within its 0.17 m sides.
    let q = Vector3::from_fn(|i, _| arm.geometry.legs[i].a[1].atan2(arm.geometry.legs[i].a[0]));
    assert_eq!(arm.geometry.forward(&q, &arm.home()), Err(ChainError::NoAssembly));
    // The five-bar's closed form: elbows further apart than the two distal links reach.
    let fb = five_bar(VERTICAL, false);
    assert_eq!(
        fb.geometry
            .forward(&Vector3::new(std::f64::consts::PI, 0.0, 0.0), &fb.home()),
        Err(ChainError::NoAssembly)
    );
}

/// x(q) by forward kinematics from the central seed.
fn fk(arm: &PlanarParallel, q: &Vector3<f64>) -> Vector3<f64> {
    arm.geometry.forward(q, &arm.home()).unwrap()
}

#[test]
fn jacobian_matches_central_differences_of_the_forward_kinematics() {
    let mut rng = SplitMix64::new(22);
    let h = 1e-6;
    for arm in arms() {
        for _ in 0..50 {
            let x = random_pose(&arm, &mut rng, 0.05);
            let q = arm.inverse(&x, &Vector3::zeros()).unwrap();
            let k = arm.geometry.kin(&x, &q).unwrap();
            for c in 0..arm.n() {
                let mut e = Vector3::zeros();
                e[c] = h;
                let col = (fk(&arm, &(q + e)) - fk(&arm, &(q - e))) / (2.0 * h);
                let want = k.j.column(c);
                assert!(
                    (col - want).amax() < 1e-7 * (1.0 + want.amax()),
                    "{}: J col {c}: {col} vs {want}",
                    arm.kind
                );
            }
            assert!((k.j * k.jinv - Matrix3::identity()).amax() < 1e-10);
        }
    }
}

#[test]
fn jacobian_rate_matches_differences_of_j_along_the_joint_velocity() {
    let mut rng = SplitMix64::new(23);
    let h = 1e-6;
    for arm in arms() {
        for _ in 0..50 {
            let x = random_pose(&arm, &mut rng, 0.05);
            let q = arm.inverse(&x, &Vector3::zeros()).unwrap();
            let qd = Vector3::from_fn(|i, _| if i < arm.n() { rng.uniform(-2.0, 2.0) } else { 0.0 });
            let k = arm.geometry.kin(&x, &q).unwrap();
            let xd = k.j * qd;
            let jdot = -k.j * arm.jinv_dot(&k, &xd) * k.j;
            let jq = |q: Vector3<f64>| arm.geometry.kin(&fk(&arm, &q), &q).unwrap().j;
            let fd = (jq(q + qd * h) - jq(q - qd * h)) / (2.0 * h);
            assert!(
                (fd - jdot).amax() < 1e-6 * (1.0 + jdot.amax()),
                "{}: J' {jdot} vs {fd}",
                arm.kind
            );
            // J' q' is the task acceleration at q'' = 0: x(q + t q') = x + t J q' + t^2/2 J' q' + ...
            let acc = (fk(&arm, &(q + qd * h * 100.0)) - 2.0 * x + fk(&arm, &(q - qd * h * 100.0))) / (1e-8);
            assert!(
                (acc - jdot * qd).amax() < 1e-4 * (1.0 + acc.amax()),
                "{}: J'q' {} vs {acc}",
                arm.kind,
                jdot * qd
            );
        }
    }
}

/// The arm in local coordinates u around q0, q = q0 + s u, every equation multiplied by 1/s^2
/// (still an arm: M_u = M, C_u = C(q, s u'), F_u = F, g_u = g / s, U_u = U / s^2,
/// Y_u = Y(q, s u', s xi, s zeta) / s), so the project's property checks, which sample q in
/// [-3, 3], stay where the closed chain assembles.
#[derive(Clone)]
struct Local<const N: usize> {
    arm: PlanarParallel,
    q0: Joints,
    s: f64,
}

impl<const N: usize> Local<N> {
    fn q(&self, u: &VecN<N>) -> Joints {
        Joints::from_fn(|i, _| if i < N { self.q0[i] + self.s * u[i] } else { 0.0 })
    }
    fn v(&self, u: &VecN<N>) -> Joints {
        Joints::from_fn(|i, _| if i < N { self.s * u[i] } else { 0.0 })
    }
    fn mat(m: &MatN<MAX_DOF>) -> MatN<N> {
        m.fixed_view::<N, N>(0, 0).into_owned()
    }
    fn vec(v: &Joints) -> VecN<N> {
        v.fixed_rows::<N>(0).into_owned()
    }
}

impl<const N: usize> ArmModel<N, MAX_PARAMS> for Local<N> {
    fn kind(&self) -> &'static str {
        "local"
    }
    fn param_names(&self) -> &[&'static str] {
        self.arm.param_names()
    }
    fn nonnegative(&self) -> [bool; MAX_PARAMS] {
        self.arm.nonnegative()
    }
    fn theta(&self) -> Params {
        self.arm.theta()
    }
    fn set_theta(&mut self, t: &Params) {
        self.arm.set_theta(t)
    }
    fn mass_matrix(&self, u: &VecN<N>) -> MatN<N> {
        Self::mat(&self.arm.mass_matrix(&self.q(u)))
    }
    fn coriolis(&self, u: &VecN<N>, ud: &VecN<N>) -> MatN<N> {
        Self::mat(&self.arm.coriolis(&self.q(u), &self.v(ud)))
    }
    fn gravity(&self, u: &VecN<N>) -> VecN<N> {
        Self::vec(&self.arm.gravity(&self.q(u))) / self.s
    }
    fn friction(&self) -> MatN<N> {
        Self::mat(&self.arm.friction())
    }
    fn potential_energy(&self, u: &VecN<N>) -> f64 {
        self.arm.potential_energy(&self.q(u)) / (self.s * self.s)
    }
    fn regressor(&self, u: &VecN<N>, ud: &VecN<N>, xi: &VecN<N>, zeta: &VecN<N>) -> SMatrix<f64, N, MAX_PARAMS> {
        let y = self.arm.regressor(&self.q(u), &self.v(ud), &self.v(xi), &self.v(zeta)) / self.s;
        y.fixed_rows::<N>(0).into_owned()
    }
}

fn local<const N: usize>(arm: PlanarParallel) -> Local<N> {
    assert_eq!(arm.n(), N);
    let q0 = arm.inverse(&arm.home(), &Vector3::zeros()).unwrap();
    Local {
        q0: joints(&q0, arm.n()),
        arm,
        s: 0.04,
    }
}

#[test]
fn joint_space_model_has_the_rigid_body_properties() {
    for plane in [VERTICAL, Plane::Horizontal] {
        for friction in [false, true] {
            let m = local::<2>(five_bar(plane, friction));
            // Every configuration the checks sample assembles.
            assert!(m.mass_matrix(&VecN::from_element(3.0)).iter().all(|v| v.is_finite()));
            check_mass_matrix_spd(&m);
            check_skew_symmetry(&m);
            check_regressor(&m);
            check_gravity_is_potential_gradient(&m);
            let m = local::<3>(rrr3(plane, friction));
            assert!(m.mass_matrix(&VecN::from_element(3.0)).iter().all(|v| v.is_finite()));
            check_mass_matrix_spd(&m);
            check_skew_symmetry(&m);
            check_regressor(&m);
            check_gravity_is_potential_gradient(&m);
        }
    }
}

#[test]
fn energy_is_conserved_in_free_motion_with_rk4() {
    for arm in [five_bar(VERTICAL, false), rrr3(VERTICAL, false)] {
        let n = arm.n();
        let q0 = joints(&arm.inverse(&arm.home(), &Vector3::zeros()).unwrap(), n);
        let qd0 = joints(&Vector3::new(0.3, -0.2, 0.2), n);
        let (d1, d2) = (energy_drift(&arm, q0, qd0, 2.5e-4), energy_drift(&arm, q0, qd0, 5e-4));
        assert!(d1 < 1e-8, "{}: relative energy drift {d1}", arm.kind);
        assert!(d2 / d1 > 10.0, "{}: drift ratio {} (RK4: ~16)", arm.kind, d2 / d1);
    }
}

/// As `properties::energy_drift_free_motion`, over 0.15 s: the free fall stays away from the
/// singularities (the five-bar falls through its type-1 and type-2 ones at ~0.2 s, where RK4
/// at a fixed step cannot follow).
fn energy_drift(m: &PlanarParallel, q0: Joints, qd0: Joints, dt: f64) -> f64 {
    let (mut q, mut qd) = (q0, qd0);
    let e0 = m.energy(&q, &qd);
    let scale = e0.abs().max(1.0);
    let mut worst = 0.0f64;
    for _ in 0..(0.15 / dt).round() as usize {
        (q, qd) = crate::integrator::rk4_step(m, &q, &qd, &Joints::zeros(), dt).expect("assembles");
        worst = worst.max((m.energy(&q, &qd) - e0).abs() / scale);
    }
    worst
}

#[test]
fn forward_dynamics_inverts_the_inverse_dynamics() {
    let mut rng = SplitMix64::new(24);
    for arm in [five_bar(VERTICAL, true), rrr3(VERTICAL, true)] {
        let n = arm.n();
        for _ in 0..50 {
            let x = random_pose(&arm, &mut rng, 0.05);
            let q = joints(&arm.inverse(&x, &Vector3::zeros()).unwrap(), n);
            let qd = joints(&Vector3::from_fn(|_, _| rng.uniform(-2.0, 2.0)), n);
            let tau = joints(&Vector3::from_fn(|_, _| rng.uniform(-2.0, 2.0)), n);
            let a = arm.forward_dynamics(&q, &qd, &tau).unwrap();
            let back = arm.inverse_dynamics(&q, &qd, &qd, &a);
            assert!((back - tau).amax() < 1e-10, "{}: {back} vs {tau}", arm.kind);
        }
    }
}

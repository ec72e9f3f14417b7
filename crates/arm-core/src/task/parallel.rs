//! The planar parallel manipulators ([`PlanarParallel`]: five-bar, 3-RRR) as task models: their
//! task coordinates are the platform's (or end point's), J = A^-1 B is square and invertible
//! away from the singularities, so the reference lift is exact (q'_r = J^-1 v,
//! q''_r = J^-1 (a - J' q'_r)) and there is no null space.

use super::{JointRegressor, Singularity, TaskModel, TaskRegressor, TaskState, TaskVec};
use crate::model::dynamic::{Joints, Params, MAX_PARAMS};
use crate::model::parallel::{ChainError, Kin, Measures, PlanarParallel, Thresholds};
use crate::model::ArmModel;
#[cfg(test)]
use nalgebra::Matrix3;
use nalgebra::Vector3;

fn head(v: &Joints) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn task3(v: &TaskVec) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// The singularity the measures fall below, type 2 first (the platform would lose its
/// stiffness, the worse of the two).
pub fn classify(m: &Measures, t: &Thresholds) -> Option<Singularity> {
    if m.type2 < t.type2 {
        Some(Singularity::Type2 {
            measure: m.type2,
            threshold: t.type2,
        })
    } else if m.type1 < t.type1 {
        Some(Singularity::Type1 {
            measure: m.type1,
            threshold: t.type1,
        })
    } else {
        None
    }
}

fn chain_error(e: ChainError) -> Singularity {
    match e {
        // A or B not invertible: exactly at a singularity, measure 0.
        ChainError::Singular => Singularity::Type2 {
            measure: 0.0,
            threshold: 0.0,
        },
        _ => Singularity::NoAssembly,
    }
}

/// Where a task trajectory comes too close to a singularity (or out of reach).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryViolation {
    pub t: f64,
    pub x: [f64; 3],
    pub singularity: Singularity,
}

impl std::fmt::Display for TrajectoryViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = |v: f64| format!("{v:.4}");
        write!(
            f,
            "at t = {:.3} s, x = [{}, {}, {}]: ",
            self.t,
            n(self.x[0]),
            n(self.x[1]),
            n(self.x[2])
        )?;
        match self.singularity {
            Singularity::Type1 { measure, threshold } | Singularity::Type2 { measure, threshold } => write!(
                f,
                "{} (measure {measure:.4} < threshold {threshold})",
                self.singularity.describe()
            ),
            Singularity::NoAssembly => write!(f, "out of reach of a leg"),
        }
    }
}

impl PlanarParallel {
    /// Kinematics at a pose and the joints of its working modes, checked against the thresholds.
    fn checked_pose(&self, x: &Vector3<f64>, seed: &Vector3<f64>) -> Result<Kin, Singularity> {
        let q = self.inverse(x, seed).map_err(|_| Singularity::NoAssembly)?;
        let k = self.geometry.kin(x, &q).map_err(chain_error)?;
        match classify(&k.measures, &self.thresholds) {
            Some(s) => Err(s),
            None => Ok(k),
        }
    }

    /// Checks a task trajectory given as samples (t, x(t)): the first sample whose pose is out
    /// of reach or whose singularity measures fall below the thresholds. The joints follow
    /// each leg's working mode (IK by continuity from sample to sample).
    pub fn check_task_trajectory(&self, samples: &[(f64, [f64; 3])]) -> Result<(), TrajectoryViolation> {
        let mut seed = Vector3::zeros();
        for (t, x) in samples {
            let xv = Vector3::from(*x);
            match self.checked_pose(&xv, &seed) {
                Ok(k) => seed = k.q,
                Err(singularity) => {
                    return Err(TrajectoryViolation {
                        t: *t,
                        x: *x,
                        singularity,
                    })
                }
            }
        }
        Ok(())
    }

    /// Kinematics at a consistent (x from the task state, q).
    fn kin_of(&self, st: &TaskState, q: &Joints) -> Option<Kin> {
        self.geometry.kin(&task3(&st.x), &head(q)).ok()
    }
}

fn to_task_vec(v: &Vector3<f64>, n: usize) -> TaskVec {
    TaskVec::from_fn(|i, _| if i < n { v[i] } else { 0.0 })
}

fn to_joints(v: &Vector3<f64>, n: usize) -> Joints {
    Joints::from_fn(|i, _| if i < n { v[i] } else { 0.0 })
}

impl TaskModel for PlanarParallel {
    fn kind(&self) -> &'static str {
        ArmModel::kind(self)
    }
    fn dof(&self) -> usize {
        self.n()
    }
    fn task_dim(&self) -> usize {
        self.n()
    }
    fn coordinate_names(&self) -> &[&'static str] {
        self.task_names()
    }
    fn n_params(&self) -> usize {
        self.param_count()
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

    /// C_x includes the joints' viscous friction seen in task space, J^-T F J^-1 (zero unless
    /// the arm has friction parameters), so that M_x x'' + C_x x' + g_x = u holds.
    fn evaluate(&mut self, q: &Joints, qd: &Joints, st: &mut TaskState) -> Result<(), Singularity> {
        let n = self.n();
        let k = self.kin_at_joints(&head(q)).map_err(chain_error)?;
        if let Some(s) = classify(&k.measures, &self.thresholds) {
            return Err(s);
        }
        let xd = k.j * head(qd);
        let (mx, cx, gx) = self.task_dynamics(&k, &xd);
        let cx = cx + self.task_friction(&k);
        let jdot_qd = -k.j * self.geometry.q_hessian(&k, &xd, &xd);
        *st = TaskState::default();
        st.x = to_task_vec(&k.x, n);
        st.xd = to_task_vec(&xd, n);
        st.jdot_qd = to_task_vec(&jdot_qd, n);
        st.g = to_task_vec(&gx, n);
        let mq = k.j.transpose() * mx * k.j;
        for r in 0..n {
            for c in 0..n {
                st.j[(r, c)] = k.j[(r, c)];
                st.m[(r, c)] = mx[(r, c)];
                st.c[(r, c)] = cx[(r, c)];
                st.m_q[(r, c)] = mq[(r, c)];
            }
        }
        Ok(())
    }

    fn task_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        _qd: &Joints,
        xi: &TaskVec,
        zeta: &TaskVec,
    ) -> Option<TaskRegressor> {
        let k = self.kin_of(st, q)?;
        let y = self.task_regressor_at(&k, &task3(&st.xd), &task3(xi), &task3(zeta));
        let mut out = TaskRegressor::zeros();
        for r in 0..self.n() {
            for c in 0..self.param_count() {
                out[(r, c)] = y[(r, c)];
            }
        }
        Some(out)
    }

    /// q'_r = J^-1 v and q''_r = J^-1 (a - J' q'_r) = J^-1 a + (J^-1)' v; then
    /// Y(q, q', q'_r, q''_r) = J^T Y_x(x, x', v, a).
    fn reference_regressor(
        &self,
        st: &TaskState,
        q: &Joints,
        _qd: &Joints,
        v: &TaskVec,
        a: &TaskVec,
        _null_v: &Joints,
    ) -> (JointRegressor, Joints) {
        let n = self.n();
        let Some(k) = self.kin_of(st, q) else {
            return (JointRegressor::from_element(f64::NAN), Joints::from_element(f64::NAN));
        };
        let (v3, a3) = (task3(v), task3(a));
        let qr = k.jinv * v3;
        let y = k.j.transpose() * self.task_regressor_at(&k, &task3(&st.xd), &v3, &a3);
        let mut out = JointRegressor::zeros();
        for r in 0..n {
            for c in 0..self.param_count() {
                out[(r, c)] = y[(r, c)];
            }
        }
        (out, to_joints(&qr, n))
    }

    fn joint_torque(&self, st: &TaskState, u: &TaskVec, _tau0: &Joints) -> Joints {
        st.j.transpose() * u
    }

    fn forward_kinematics(&mut self, q: &Joints) -> Result<TaskVec, Singularity> {
        let k = self.kin_at_joints(&head(q)).map_err(chain_error)?;
        match classify(&k.measures, &self.thresholds) {
            Some(s) => Err(s),
            None => Ok(to_task_vec(&k.x, self.n())),
        }
    }

    fn inverse_kinematics(&mut self, x: &TaskVec, seed: &Joints) -> Result<Joints, String> {
        let q = self.inverse(&task3(x), &head(seed)).map_err(|e| e.to_string())?;
        Ok(to_joints(&q, self.n()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parallel::{FiveBar, Geometry, Plane, Rrr3};
    use crate::rng::SplitMix64;

    const VERTICAL: Plane = Plane::Vertical { g: 9.81 };

    fn arms(friction: bool) -> [PlanarParallel; 2] {
        let (f, r) = (FiveBar::lab(), Rrr3::lab());
        [
            f.model(VERTICAL, friction, &f.reference_theta(friction)),
            r.model(VERTICAL, friction, &r.reference_theta(friction)),
        ]
    }

    fn rand3(rng: &mut SplitMix64, n: usize, s: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| if i < n { rng.uniform(-s, s) } else { 0.0 })
    }

    /// A state near the central pose: (q, q', the evaluated task state).
    fn state(arm: &mut PlanarParallel, rng: &mut SplitMix64) -> (Joints, Joints, TaskState) {
        let n = arm.n();
        let x = arm.home() + rand3(rng, n, 0.04);
        let q = to_joints(&arm.inverse(&x, &Vector3::zeros()).unwrap(), n);
        let qd = to_joints(&rand3(rng, n, 2.0), n);
        let mut st = TaskState::default();
        arm.evaluate(&q, &qd, &mut st).expect("regular");
        (q, qd, st)
    }

    #[test]
    fn task_regressor_reproduces_the_task_dynamics() {
        let mut rng = SplitMix64::new(31);
        for friction in [false, true] {
            for mut arm in arms(friction) {
                let n = arm.n();
                for i in 0..50 {
                    if i % 2 == 1 {
                        let t: Vec<f64> = (0..arm.param_count()).map(|_| rng.uniform(0.05, 1.0)).collect();
                        arm.set_theta_slice(&t);
                    }
                    let (q, qd, st) = state(&mut arm, &mut rng);
                    let xi = to_task_vec(&rand3(&mut rng, n, 1.0), n);
                    let zeta = to_task_vec(&rand3(&mut rng, n, 5.0), n);
                    let y = arm.task_regressor(&st, &q, &qd, &xi, &zeta).unwrap();
                    let lhs = y * TaskModel::theta(&arm);
                    let rhs = st.m * zeta + st.c * xi + st.g;
                    // M_x = I on the padded coordinates; Y_x has no rows there.
                    let rhs = TaskVec::from_fn(|r, _| if r < n { rhs[r] } else { 0.0 });
                    assert!(
                        (lhs - rhs).amax() < 1e-10 * (1.0 + rhs.amax()),
                        "{}: {lhs} vs {rhs}",
                        ArmModel::kind(&arm)
                    );
                }
            }
        }
    }

    #[test]
    fn task_space_inertia_and_coriolis_are_skew_consistent() {
        // x'^T (M_x' - 2 C_x) x' = 0 and M_x' - 2 C_x skew, M_x' by central differences of
        // M_x along x' (the joints from IK at each pose).
        let mut rng = SplitMix64::new(32);
        let h = 1e-6;
        for arm in arms(false) {
            let n = arm.n();
            for _ in 0..50 {
                let x = arm.home() + rand3(&mut rng, n, 0.04);
                let xd = rand3(&mut rng, n, 1.0);
                let mx = |x: Vector3<f64>| {
                    let q = arm.inverse(&x, &Vector3::zeros()).unwrap();
                    arm.task_dynamics(&arm.geometry.kin(&x, &q).unwrap(), &Vector3::zeros())
                        .0
                };
                let mdot = (mx(x + xd * h) - mx(x - xd * h)) / (2.0 * h);
                let q = arm.inverse(&x, &Vector3::zeros()).unwrap();
                let k = arm.geometry.kin(&x, &q).unwrap();
                let (_, c, _) = arm.task_dynamics(&k, &xd);
                let s = mdot - 2.0 * c;
                let s = s.fixed_view::<2, 2>(0, 0).into_owned();
                let s = if n == 3 {
                    mdot - 2.0 * c
                } else {
                    Matrix3::from_fn(|r, cc| if r < 2 && cc < 2 { s[(r, cc)] } else { 0.0 })
                };
                assert!(
                    (s + s.transpose()).amax() < 1e-6 * (1.0 + mdot.amax()),
                    "{}: M_x' - 2 C_x = {s}",
                    ArmModel::kind(&arm)
                );
                assert!(
                    c.amax() > 1e-3,
                    "{}: C_x vanishes, the test would prove nothing",
                    ArmModel::kind(&arm)
                );
            }
        }
    }

    #[test]
    fn reference_lift_gives_the_task_equation_in_the_joints() {
        let mut rng = SplitMix64::new(33);
        for friction in [false, true] {
            for mut arm in arms(friction) {
                let n = arm.n();
                for _ in 0..50 {
                    let (q, qd, st) = state(&mut arm, &mut rng);
                    let v = to_task_vec(&rand3(&mut rng, n, 1.0), n);
                    let a = to_task_vec(&rand3(&mut rng, n, 5.0), n);
                    let (y, qr) = arm.reference_regressor(&st, &q, &qd, &v, &a, &Joints::zeros());
                    // J q'_r = v and J q''_r + J' q'_r = a, q''_r from the model's own J'.
                    assert!((st.j * qr - v).amax() < 1e-10);
                    let want = arm.joint_torque(&st, &(st.m * a + st.c * v + st.g), &Joints::zeros());
                    let got = y * TaskModel::theta(&arm);
                    assert!(
                        (got - want).amax() < 1e-9 * (1.0 + want.amax()),
                        "{}: {got} vs {want}",
                        ArmModel::kind(&arm)
                    );
                    // The same as the joint-space model at (q, q', q'_r, q''_r).
                    let k = arm.geometry.kin(&task3(&st.x), &head(&q)).unwrap();
                    let qrr = to_joints(&(k.jinv * task3(&a) + arm.jinv_dot(&k, &task3(&st.xd)) * task3(&v)), n);
                    let joint = ArmModel::inverse_dynamics(&arm, &q, &qd, &qr, &qrr);
                    assert!(
                        (joint - want).amax() < 1e-9 * (1.0 + want.amax()),
                        "{}: {joint} vs {want}",
                        ArmModel::kind(&arm)
                    );
                    let jdot = -k.j * arm.jinv_dot(&k, &task3(&st.xd)) * k.j;
                    let acc = k.j * head(&qrr) + jdot * head(&qr);
                    assert!(
                        (acc - task3(&a)).amax() < 1e-9 * (1.0 + a.amax()),
                        "J q''_r + J' q'_r = {acc}, a = {a}"
                    );
                }
            }
        }
    }

    #[test]
    fn evaluate_fills_the_joint_inertia_and_j_dot_q_dot() {
        let mut rng = SplitMix64::new(34);
        for mut arm in arms(false) {
            let n = arm.n();
            let (q, qd, st) = state(&mut arm, &mut rng);
            let m = ArmModel::mass_matrix(&arm, &q);
            assert!((st.m_q - m).amax() < 1e-12);
            // x'' = J q'' + J' q' at q'' = 0, by the model's forward kinematics of q + t q'.
            let h = 1e-4;
            let mut x = |t: f64| TaskModel::forward_kinematics(&mut arm, &(q + qd * t)).unwrap();
            let acc = (x(h) - 2.0 * x(0.0) + x(-h)) / (h * h);
            assert!(
                (acc - st.jdot_qd).amax() < 1e-4 * (1.0 + acc.amax()),
                "n = {n}: {acc} vs {}",
                st.jdot_qd
            );
        }
    }

    #[test]
    fn a_stretched_five_bar_leg_is_a_type_1_singularity() {
        let f = FiveBar::lab();
        let mut arm = f.model(VERTICAL, false, &f.reference_theta(false));
        // Straight up from A_1 until leg 1 is almost stretched: the type-1 measure is the sine
        // of its elbow angle and falls below the threshold before the leg is straight.
        let a1 = arm.geometry.legs[0].a;
        let mut seen = None;
        let mut seed = Vector3::zeros();
        for i in 0..1000 {
            let r = 0.3 + 0.2 * i as f64 / 1000.0;
            // P right of A_1 so that leg 1 is the more stretched of the two.
            let x = Vector3::new(a1[0] + 0.25, (r * r - 0.0625f64).sqrt(), 0.0);
            let Ok(q) = arm.inverse(&x, &seed) else { break };
            seed = q;
            let mut st = TaskState::default();
            let k = arm.geometry.kin(&x, &q).unwrap();
            if let Err(s) = arm.evaluate(&to_joints(&q, 2), &Joints::zeros(), &mut st) {
                seen = Some((r, s, k.measures.type1));
                break;
            }
        }
        let (r, s, m) = seen.expect("a singularity before the leg is straight");
        assert!(
            matches!(s, Singularity::Type1 { threshold, .. } if threshold == 0.2),
            "{s:?}"
        );
        // sin of the elbow angle at |A_1 P| = r (law of cosines) is the measure.
        let (l1, l2) = (f.l1, f.l2);
        let cos = (l1 * l1 + l2 * l2 - r * r) / (2.0 * l1 * l2);
        assert!(((1.0 - cos * cos).sqrt() - m).abs() < 1e-9, "measure {m} at r = {r}");
        assert!(r < l1 + l2);
    }

    #[test]
    fn distal_lines_through_the_platform_centre_are_a_type_2_singularity() {
        // Legs whose distal links at x = 0 point radially at the platform's centre: elbows B_i
        // at 0.35 m, 40 degrees past A_i, platform joints on the same rays at r_p. The three
        // lines of action meet at the centre, A's angle column vanishes, det A = 0.
        let r = Rrr3::lab();
        let mut g: Geometry = r.geometry();
        for leg in g.legs.iter_mut() {
            let ang = leg.a[1].atan2(leg.a[0]) + 40f64.to_radians();
            let dir = nalgebra::Vector2::new(ang.cos(), ang.sin());
            let b = dir * (r.platform_radius + r.l2);
            leg.c = dir * r.platform_radius;
            leg.l1 = (b - leg.a).norm();
            let u = (b - leg.a) / leg.l1;
            let w = (leg.c - b) / leg.l2;
            leg.elbow = (u[0] * w[1] - u[1] * w[0]).signum();
        }
        let arm = PlanarParallel::from_parts_for_tests(g, Vector3::zeros());
        let x0 = Vector3::zeros();
        let q = arm.inverse(&x0, &Vector3::zeros()).unwrap();
        let k = arm.geometry.kin(&x0, &q);
        // Exactly there: A singular (the J solve fails) or its measure is 0.
        match k {
            Ok(k) => assert!(k.measures.type2 < 1e-12, "{:?}", k.measures),
            Err(e) => assert_eq!(e, ChainError::Singular),
        }
        // Approaching it by turning the platform, the measure falls to 0 and J blows up.
        let mut last = f64::INFINITY;
        for phi in [0.2, 0.1, 0.05, 0.02] {
            let x = Vector3::new(0.0, 0.0, phi);
            let q = arm.inverse(&x, &Vector3::zeros()).unwrap();
            let k = arm.geometry.kin(&x, &q).unwrap();
            assert!(
                k.measures.type2 < last,
                "type-2 measure {} at phi = {phi}",
                k.measures.type2
            );
            last = k.measures.type2;
        }
        let mut arm = arm;
        arm.thresholds.type2 = 0.05;
        let q = arm.inverse(&Vector3::new(0.0, 0.0, 0.01), &Vector3::zeros()).unwrap();
        let mut st = TaskState::default();
        let e = arm.evaluate(&to_joints(&q, 3), &Joints::zeros(), &mut st);
        assert!(matches!(e, Err(Singularity::Type2 { .. })), "{e:?}");
    }

    #[test]
    fn trajectory_check_says_when_and_why() {
        let r = Rrr3::lab();
        let arm = r.model(VERTICAL, false, &r.reference_theta(false));
        // A small circle around the centre is fine.
        let circle: Vec<(f64, [f64; 3])> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.01;
                (t, [0.03 * t.cos(), 0.03 * t.sin(), 0.1 * t.sin()])
            })
            .collect();
        assert_eq!(arm.check_task_trajectory(&circle), Ok(()));
        // A straight line towards base joint 1 ends near a stretched or folded leg.
        let line: Vec<(f64, [f64; 3])> = (0..400)
            .map(|i| (i as f64 * 0.01, [0.0, 0.001 * i as f64, 0.0]))
            .collect();
        let v = arm.check_task_trajectory(&line).unwrap_err();
        assert!(v.t > 0.0 && v.t < 4.0, "{v}");
        // The sample before it was fine, the one reported is not.
        let before = line.iter().position(|s| s.0 == v.t).unwrap() - 1;
        assert_eq!(arm.check_task_trajectory(&line[..=before]), Ok(()));
        assert!(matches!(
            v.singularity,
            Singularity::Type1 { .. } | Singularity::Type2 { .. } | Singularity::NoAssembly
        ));
        assert!(v.to_string().contains("at t = "), "{v}");
    }
}

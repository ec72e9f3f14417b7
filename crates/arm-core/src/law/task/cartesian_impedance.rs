//! Cartesian impedance on a 6-D pose task, as libfranka's example
//! `cartesian_impedance_control.cpp` (Franka Emika) computes it: a spring-damper about the
//! desired pose without inertia shaping,
//!
//!   e = [p - p_d; e_o],   e_o = -R vec(Q^-1 Q_d)   (Q, Q_d the current and desired orientation
//!                                                   quaternions, Q flipped to Q_d's hemisphere),
//!   tau = J^T (-K e - D x') + C(q, q') q' (+ g^(q) with `gravity`),   x' = [p'; omega].
//!
//! Defaults K = 150 N/m translational, 10 N m/rad rotational, D = 2 sqrt(K). e_o = sin(phi/2) n
//! for a rotation of phi about n (world frame) from the desired to the current orientation: for
//! small angles the rotational spring is K/2 per radian, and a static torque n_ext is held at
//! e_o = n_ext / K_rot, an angle of 2 asin(|n_ext| / K_rot). libfranka adds only C q' because the
//! robot compensates gravity itself; a plant here does not, so g^(q) is added unless
//! `gravity = false`. The damping acts on x' (an impedance about a pose at rest, as libfranka's),
//! not on x' - x'_d. The desired position is the reference x_d (its first three coordinates); the
//! desired orientation is given or, if not, the orientation R of the first tick (held). The
//! redundant arm's null-space posture is the adapter's. C q' + g^ come from the model's reference
//! lift at q'_r = q', q''_r = 0: Y(q, q', q', 0) theta^ (v = x', a = J' q', null_v = q').

use super::jt;
use crate::law::LawId;
use crate::model::dynamic::Joints;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// libfranka's example stiffness: translational N/m, rotational N m/rad.
pub const TRANSLATIONAL_STIFFNESS: f64 = 150.0;
pub const ROTATIONAL_STIFFNESS: f64 = 10.0;

#[derive(Debug, Clone, PartialEq)]
pub struct CartesianImpedance {
    /// Diagonal K: [x, y, z, rx, ry, rz].
    pub stiffness: TaskVec,
    /// Diagonal D.
    pub damping: TaskVec,
    /// Add g^(q) (the plant does not compensate gravity).
    pub gravity: bool,
    /// Q_d; None until the first tick when not given.
    orientation_d: Option<UnitQuaternion<f64>>,
}

fn quaternion(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

impl CartesianImpedance {
    /// `stiffness` K > 0 (None: libfranka's 150 N/m, 10 N m/rad), `damping` D >= 0 (None:
    /// 2 sqrt(K)), `orientation` R_d (None: the first tick's). Fails unless the task is a 6-D
    /// pose or R_d is not a rotation.
    pub fn new(
        model: &dyn TaskModel,
        stiffness: Option<TaskVec>,
        damping: Option<TaskVec>,
        gravity: bool,
        orientation: Option<Matrix3<f64>>,
    ) -> Result<Self, String> {
        if model.task_dim() != 6 {
            return Err(format!(
                "cartesian_impedance needs a 6-D pose task, {} has {} coordinates",
                model.kind(),
                model.task_dim()
            ));
        }
        let k = stiffness.unwrap_or_else(|| {
            TaskVec::from_fn(|i, _| {
                if i < 3 {
                    TRANSLATIONAL_STIFFNESS
                } else {
                    ROTATIONAL_STIFFNESS
                }
            })
        });
        if k.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("stiffness must be > 0, got {:?}", k.as_slice()));
        }
        let d = damping.unwrap_or_else(|| k.map(|v| 2.0 * v.sqrt()));
        if d.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!("damping must be >= 0, got {:?}", d.as_slice()));
        }
        let orientation_d = match orientation {
            None => None,
            Some(r) => {
                if (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
                    return Err(format!("orientation {r} is not a rotation matrix"));
                }
                Some(quaternion(&r))
            }
        };
        Ok(Self {
            stiffness: k,
            damping: d,
            gravity,
            orientation_d,
        })
    }

    /// The desired orientation (after the first tick, or as given).
    pub fn orientation_d(&self) -> Option<Matrix3<f64>> {
        self.orientation_d.map(|q| *q.to_rotation_matrix().matrix())
    }

    /// e_o = -R vec(Q^-1 Q_d), Q taken in Q_d's hemisphere.
    #[inline]
    pub fn orientation_error(r: &Matrix3<f64>, q_d: &UnitQuaternion<f64>) -> Vector3<f64> {
        let mut q = quaternion(r);
        if q.coords.dot(&q_d.coords) < 0.0 {
            q = UnitQuaternion::new_unchecked(-q.into_inner());
        }
        let err = q.inverse() * q_d;
        -(r * err.imag())
    }
}

impl TaskLaw for CartesianImpedance {
    fn id(&self) -> LawId {
        LawId::CartesianImpedance
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, _dt: f64) -> TaskOutput {
        let st = x.st;
        let q_d = *self.orientation_d.get_or_insert_with(|| quaternion(&st.rot));
        let mut e = x.x_err();
        e.fixed_rows_mut::<3>(3)
            .copy_from(&Self::orientation_error(&st.rot, &q_d));
        let u = -self.stiffness.component_mul(&e) - self.damping.component_mul(&st.xd);
        // C q' + g^ = Y(q, q', q', 0) theta^; without gravity minus g^ = Y(q, q', 0, 0) theta^.
        let theta = model.theta();
        let (y, _) = model.reference_regressor(st, x.q, x.qd, &st.xd, &st.jdot_qd, x.qd);
        let mut bias: Joints = y * theta;
        if !self.gravity {
            let (y0, _) =
                model.reference_regressor(st, x.q, x.qd, &TaskVec::zeros(), &TaskVec::zeros(), &Joints::zeros());
            bias -= y0 * theta;
        }
        let mut r = st.xd;
        for i in 0..3 {
            r[i] -= x.desired.qd[i];
        }
        TaskOutput {
            tau: jt(model, st, &u) + bias,
            r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::pose_test_model::*;
    use super::*;
    use crate::law::{ControlLaw, LawInput};
    use crate::task::{TaskSpace, TaskState};
    use crate::trajectory::Trajectory;

    const THETA: [f64; 4] = [2.0, 0.02, 0.03, 0.04];

    fn body() -> GimbalBody {
        GimbalBody::new(THETA)
    }

    fn plant_at(p: Vector3<f64>, orient: UnitQuaternion<f64>) -> BodyPlant {
        BodyPlant {
            theta: THETA,
            p,
            v: Vector3::zeros(),
            orient,
            w: Vector3::zeros(),
        }
    }

    fn hold(p: &Vector3<f64>) -> Trajectory<{ crate::model::dynamic::MAX_DOF }> {
        Trajectory::Hold {
            q: crate::model::pad(&[p[0], p[1], p[2]]),
        }
    }

    /// Run at 1 kHz (4 RK4 substeps) under the world wrench ext(t); calls back with (t, e, law).
    fn run(
        law: CartesianImpedance,
        mut plant: BodyPlant,
        p_d: Vector3<f64>,
        duration: f64,
        ext: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
        mut on_tick: impl FnMut(f64, &TaskState, &CartesianImpedance),
    ) -> BodyPlant {
        let mut ctrl = TaskSpace::new(Box::new(body()), Box::new(law.clone()), None);
        let traj = hold(&p_d);
        let dt = 1e-3;
        // The law's state (Q_d) lives in the adapter; a twin sees the same first tick.
        let mut twin = law;
        for n in 0..=(duration / dt).round() as u64 {
            let t = n as f64 * dt;
            let input = LawInput {
                t,
                q: plant.joints(),
                qd: plant.joint_velocities(),
                desired: traj.eval(t),
            };
            let out = ctrl.compute(&input, if n == 0 { 0.0 } else { dt });
            assert!(ctrl.fault().is_none(), "t {t}: {:?}", ctrl.fault());
            let st = *ctrl.state();
            if n == 0 {
                twin.orientation_d.get_or_insert_with(|| quaternion(&st.rot));
            }
            on_tick(t, &st, &twin);
            let (f, m) = ext(t);
            for _ in 0..4 {
                plant.step(&out.tau, (&f, &m), dt / 4.0);
            }
        }
        plant
    }

    #[test]
    fn orientation_error_is_sin_half_angle_about_the_axis_and_takes_the_short_way() {
        let r_d = *UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0)
            .to_rotation_matrix()
            .matrix();
        let q_d = quaternion(&r_d);
        let n = Vector3::new(1.0, 2.0, -0.5).normalize();
        for phi in [0.7f64, 3.5] {
            // Current = Rot(n, phi) R_d: rotated by phi about the world axis n from the desired.
            let r = *UnitQuaternion::from_scaled_axis(n * phi).to_rotation_matrix().matrix() * r_d;
            let e = CartesianImpedance::orientation_error(&r, &q_d);
            // Past pi the short way is 2 pi - phi about -n: sin((2 pi - phi) / 2) (-n).
            let expect = n * ((phi / 2.0).sin() * (phi / 2.0).cos().signum());
            eprintln!(
                "cartesian_impedance: phi {phi}: e_o {:.4?} (sin(phi/2) n = {:.4?})",
                e.as_slice(),
                expect.as_slice()
            );
            assert!((e - expect).norm() < 1e-12, "{e} vs {expect}");
        }
    }

    #[test]
    fn a_constant_wrench_displaces_the_pose_by_k_inverse_w_and_it_springs_back() {
        let p0 = Vector3::new(0.2, -0.1, 0.5);
        let o0 = UnitQuaternion::from_euler_angles(0.1, 0.2, -0.3);
        let law = CartesianImpedance::new(&body(), None, None, true, None).unwrap();
        let k = law.stiffness;
        let (f, n) = (Vector3::new(3.0, -1.5, 2.0), Vector3::new(0.8, -0.5, 0.3));
        let ext = |t: f64| {
            if t < 15.0 {
                (f, n)
            } else {
                (Vector3::zeros(), Vector3::zeros())
            }
        };
        let (mut e_held, mut e_end, mut rot_held) = (TaskVec::zeros(), TaskVec::zeros(), 0.0);
        let (mut r_first, mut r_end) = (Matrix3::zeros(), Matrix3::zeros());
        run(law, plant_at(p0, o0), p0, 30.0, ext, |t, st, l| {
            let q_d = l.orientation_d.unwrap();
            let mut e = TaskVec::zeros();
            e.fixed_rows_mut::<3>(0).copy_from(&(st.x.fixed_rows::<3>(0) - p0));
            e.fixed_rows_mut::<3>(3)
                .copy_from(&CartesianImpedance::orientation_error(&st.rot, &q_d));
            if t == 0.0 {
                r_first = st.rot;
            }
            if (t - 14.999).abs() < 1e-9 {
                e_held = e;
                rot_held = (q_d.inverse() * quaternion(&st.rot)).angle();
            }
            e_end = e;
            r_end = st.rot;
        });
        // Held: K e = w exactly (J^T (-K e) + J^T w = 0 at rest, gravity compensated).
        let w = crate::task::task_vec(&[f[0], f[1], f[2], n[0], n[1], n[2]]);
        let expect = w.component_div(&k);
        let angle = 2.0 * (n.norm() / ROTATIONAL_STIFFNESS).asin();
        eprintln!(
            "cartesian_impedance: wrench {:?}: e {:.5?}, K^-1 w {:.5?}; rotation {rot_held:.5} rad (2 asin(|n|/K) = {angle:.5}); after release |e| {:.2e}",
            w.as_slice(),
            e_held.as_slice(),
            expect.as_slice(),
            e_end.norm()
        );
        assert!((e_held - expect).amax() < 1e-4 * expect.amax(), "{e_held} vs {expect}");
        assert!((rot_held - angle).abs() < 1e-4, "rotation {rot_held} vs {angle}");
        // Released: back to the pose of the first tick.
        assert!(
            e_end.norm() < 1e-3 * expect.norm(),
            "|e| after release {}",
            e_end.norm()
        );
        assert!((r_end - r_first).amax() < 1e-3);
    }

    #[test]
    fn without_gravity_compensation_the_body_sags_by_m_g_over_k_and_a_given_orientation_is_reached() {
        let p0 = Vector3::new(0.0, 0.0, 1.0);
        let r_d = *UnitQuaternion::from_euler_angles(0.4, -0.3, 0.6)
            .to_rotation_matrix()
            .matrix();
        let law = CartesianImpedance::new(&body(), None, None, false, Some(r_d)).unwrap();
        let mut last = (Vector3::zeros(), Matrix3::zeros());
        let end = run(
            law,
            plant_at(p0, UnitQuaternion::identity()),
            p0,
            20.0,
            |_| (Vector3::zeros(), Vector3::zeros()),
            |_, st, _| last = (st.x.fixed_rows::<3>(0).into_owned(), st.rot),
        );
        let sag = THETA[0] * G0 / TRANSLATIONAL_STIFFNESS;
        eprintln!(
            "cartesian_impedance: gravity = false: z {:.5} (p_d - m g / K = {:.5}); |R - R_d| {:.2e}",
            end.p[2],
            p0[2] - sag,
            (last.1 - r_d).amax()
        );
        assert!(
            (last.0[2] - (p0[2] - sag)).abs() < 1e-5,
            "z {} vs {}",
            last.0[2],
            p0[2] - sag
        );
        assert!((last.1 - r_d).amax() < 1e-3, "R {} vs R_d {r_d}", last.1);
    }

    #[test]
    fn refuses_a_task_that_is_not_a_pose() {
        let lewis = super::super::test_model::LewisTask::new(super::super::test_model::lewis(true));
        assert!(CartesianImpedance::new(&lewis, None, None, true, None).is_err());
        let bad = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(CartesianImpedance::new(&body(), None, None, true, Some(bad)).is_err());
    }
}

//! The URDF arms as task models: the Panda (7 joints) with a position task (redundant, a null
//! space) and the UR5 (6 joints) with a pose task (square): kinematics against finite
//! differences and a known pose, the operational-space terms, the lift, the dynamics.

use super::*;
use crate::arm::{ParameterSet, UrdfSpec};
use arm_core::model::{pad, Joints, RigidBodyArm};
use arm_core::rng::SplitMix64;
use arm_core::task::serial::checks::*;
use arm_core::task::{task_vec, Singularity, TaskState, TaskVec};
use rbd::FrictionColumns;
use std::path::PathBuf;

fn spec(file: &str, joints: Option<Vec<String>>) -> UrdfSpec {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots")
        .join(file);
    let opts = urdf_model::LoadOptions {
        joints,
        ..Default::default()
    };
    UrdfSpec {
        arm: urdf_model::load_arm(&path, &opts).unwrap(),
        file: path,
        friction: FrictionColumns::None,
        allow_triangle_violation: false,
        parameters: ParameterSet::Full,
        theta_is_base: false,
    }
}

fn panda_spec() -> UrdfSpec {
    spec("panda.urdf", Some((1..=7).map(|i| format!("panda_joint{i}")).collect()))
}

fn ur5_spec() -> UrdfSpec {
    spec("ur5.urdf", None)
}

fn arm_of(u: &UrdfSpec) -> Arm {
    Arm::new(RigidBodyArm::new(u.arm.model.clone(), u.friction))
}

fn panda(frame: &str, kind: TaskKind) -> SerialTask<RbdPoint> {
    let u = panda_spec();
    urdf_task(&u, arm_of(&u), Some(frame), [0.0; 3], kind).unwrap()
}

fn ur5_pose() -> SerialTask<RbdPoint> {
    let u = ur5_spec();
    urdf_task(&u, arm_of(&u), Some("tool0"), [0.0; 3], TaskKind::Pose).unwrap()
}

/// Random states in the joint limits' middle, where the model is well away from singular
/// (measure above 0.05; the rest are skipped, and must be few).
fn states(t: &mut SerialTask<RbdPoint>, seed: u64, count: usize) -> Vec<(Joints, Joints)> {
    let n = t.dof();
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    let mut tries = 0;
    let mut st = TaskState::default();
    while out.len() < count {
        tries += 1;
        assert!(tries < 20 * count, "too few regular states");
        let q: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let qd: Vec<f64> = (0..n).map(|_| rng.uniform(-1.5, 1.5)).collect();
        let (q, qd) = (pad(&q), pad(&qd));
        let strict = t.singularity_threshold;
        t.singularity_threshold = 0.05;
        let ok = t.evaluate(&q, &qd, &mut st).is_ok();
        t.singularity_threshold = strict;
        if ok {
            out.push((q, qd));
        }
    }
    out
}

fn task(rng: &mut SplitMix64, m: usize) -> TaskVec {
    let v: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
    task_vec(&v)
}

#[test]
fn panda_flange_at_zero_is_the_datasheet_pose() {
    // Franka's kinematics: at q = 0 the flange (panda_link8) is at (0.088, 0, 0.926) m, its z
    // axis pointing down.
    let mut t = panda("panda_link8", TaskKind::Pose);
    let x = t.forward_kinematics(&Joints::zeros()).unwrap();
    for (got, want) in x.iter().zip([0.088, 0.0, 0.926]) {
        assert!((got - want).abs() < 1e-12, "{x}");
    }
    let (_, rot, _) = arm_core::task::serial::TaskKinematics::pose_jacobian(&mut t.kinematics, &Joints::zeros());
    assert!((rot.column(2) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "{rot}");
    // The hand's TCP is 0.1034 m further along that axis.
    let mut tcp = panda("panda_hand_tcp", TaskKind::Position);
    let x = tcp.forward_kinematics(&Joints::zeros()).unwrap();
    assert!(
        (x[2] - (0.926 - 0.1034)).abs() < 1e-12 && (x[0] - 0.088).abs() < 1e-12,
        "{x}"
    );
}

#[test]
fn kinematics_match_finite_differences() {
    for mut t in [
        panda("panda_hand_tcp", TaskKind::Position),
        panda("panda_link8", TaskKind::Pose),
        ur5_pose(),
    ] {
        for (q, qd) in states(&mut t, 1, 20) {
            let (rj, rjd, rjdq) = kinematics_residuals(&mut t, &q, &qd);
            assert!(
                rj < 1e-8 && rjd < 1e-7 && rjdq < 1e-7,
                "{} m={}: J {rj:e}, J' {rjd:e}, J'q' {rjdq:e}",
                t.kind(),
                t.task_dim()
            );
            assert!(padding_residual(&mut t, &q, &qd) == 0.0);
        }
    }
}

#[test]
fn task_inertia_is_the_inverse_of_j_minv_jt() {
    for mut t in [panda("panda_hand_tcp", TaskKind::Position), ur5_pose()] {
        for (q, qd) in states(&mut t, 2, 20) {
            let r = inertia_residual(&mut t, &q, &qd);
            assert!(r < 1e-8, "{}: {r:e}", t.kind());
        }
    }
}

#[test]
fn ur5_pose_task_skew_property_and_task_regressor() {
    let mut t = ur5_pose();
    let mut rng = SplitMix64::new(3);
    for (q, qd) in states(&mut t, 3, 20) {
        let (skew, mu) = skew_residual(&mut t, &q, &qd);
        assert!(skew < 1e-5 && mu < 1e-9, "skew {skew:e}, C_x x' - mu {mu:e}");
        let (xi, zeta) = (task(&mut rng, 6), task(&mut rng, 6));
        let r = task_regressor_residual(&mut t, &q, &qd, &xi, &zeta);
        assert!(r < 1e-9, "Y_x theta: {r:e}");
    }
}

#[test]
fn redundant_panda_has_no_task_regressor_but_an_exact_lift() {
    let mut t = panda("panda_hand_tcp", TaskKind::Position);
    let mut rng = SplitMix64::new(4);
    for (q, qd) in states(&mut t, 4, 20) {
        let mut st = TaskState::default();
        t.evaluate(&q, &qd, &mut st).unwrap();
        assert!(t
            .task_regressor(&st, &q, &qd, &TaskVec::zeros(), &TaskVec::zeros())
            .is_none());
        let (v, a) = (task(&mut rng, 3), task(&mut rng, 3));
        let null_v = pad(&(0..7).map(|_| rng.uniform(-1.0, 1.0)).collect::<Vec<_>>());
        let (rv, ra, _) = lift_residuals(&mut t, &q, &qd, &v, &a, &null_v);
        assert!(
            rv < 1e-10 && ra < 1e-9,
            "J q'_r - v {rv:e}, J q''_r + J' q'_r - a {ra:e}"
        );
    }
}

#[test]
fn ur5_lift_regressor_is_the_task_model() {
    let mut t = ur5_pose();
    let mut rng = SplitMix64::new(5);
    for (q, qd) in states(&mut t, 5, 20) {
        let (v, a) = (task(&mut rng, 6), task(&mut rng, 6));
        let (rv, ra, ry) = lift_residuals(&mut t, &q, &qd, &v, &a, &Joints::zeros());
        assert!(rv < 1e-9 && ra < 1e-8 && ry < 1e-9, "{rv:e} {ra:e} {ry:e}");
    }
}

#[test]
fn operational_space_dynamics_and_a_null_space_that_moves_no_task() {
    let mut rng = SplitMix64::new(6);
    for mut t in [panda("panda_hand_tcp", TaskKind::Position), ur5_pose()] {
        let m = t.task_dim();
        for (q, qd) in states(&mut t, 7, 20) {
            let a = task(&mut rng, m);
            let tau0 = pad(&(0..t.dof()).map(|_| rng.uniform(-5.0, 5.0)).collect::<Vec<_>>());
            let (r, moved) = operational_space_residuals(&mut t, &q, &qd, &a, &tau0);
            assert!(
                r < 1e-8 && moved < 1e-10,
                "{}: x'' - a {r:e}, J M^-1 N^T tau0 {moved:e}",
                t.kind()
            );
        }
    }
    // The null space of the Panda is not empty: tau0 does move the joints.
    let mut t = panda("panda_hand_tcp", TaskKind::Position);
    let (q, qd) = states(&mut t, 8, 1)[0];
    let mut st = TaskState::default();
    t.evaluate(&q, &qd, &mut st).unwrap();
    let null = t.joint_torque(&st, &TaskVec::zeros(), &pad(&[1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]));
    assert!(null.norm() > 0.1, "{null}");
}

#[test]
fn inverse_kinematics_round_trips_within_the_limits() {
    for mut t in [panda("panda_hand_tcp", TaskKind::Position), ur5_pose()] {
        let limits = arm_core::task::serial::TaskKinematics::joint_limits(&t.kinematics);
        let mut rng = SplitMix64::new(9);
        for (q, _) in states(&mut t, 10, 10) {
            // In the limits, seeded 0.1 rad off the answer.
            let q = pad(&(0..t.dof())
                .map(|i| q[i].clamp(limits[i].0 + 0.2, limits[i].1 - 0.2))
                .collect::<Vec<_>>());
            let x = t.forward_kinematics(&q).unwrap();
            let seed = q + pad(&(0..t.dof()).map(|_| rng.uniform(-0.1, 0.1)).collect::<Vec<_>>());
            let found = t.inverse_kinematics(&x, &seed).unwrap();
            let back = t.forward_kinematics(&found).unwrap();
            assert!((back - x).norm() < 1e-8, "{}: {x} -> {back}", t.kind());
            for i in 0..t.dof() {
                assert!(
                    found[i] >= limits[i].0 && found[i] <= limits[i].1,
                    "joint {i} out of its limits"
                );
            }
        }
        // Out of reach: 3 m away.
        let err = t
            .inverse_kinematics(&task_vec(&[3.0, 0.0, 0.5]), &Joints::zeros())
            .unwrap_err();
        assert!(err.contains("did not converge"), "{err}");
    }
}

#[test]
fn outstretched_ur5_is_type_1_singular() {
    // q = 0: the UR5's upper arm and forearm in line (elbow singularity).
    let mut t = ur5_pose();
    let mut st = TaskState::default();
    match t.evaluate(&Joints::zeros(), &Joints::zeros(), &mut st) {
        Err(Singularity::Type1 { measure, threshold }) => assert!(measure < threshold, "{measure}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn builder_names_unknown_links_and_refuses_what_has_no_task() {
    let u = panda_spec();
    let arm = ArmSpec::Urdf(Box::new(u.clone()));
    let err = serial_task_model(&arm, arm_of(&u), Some("panda_flange"), [0.0; 3], TaskKind::Position)
        .err()
        .unwrap();
    assert!(
        err.contains("panda_flange") && err.contains("panda_hand_tcp") && err.contains("panda_link8"),
        "{err}"
    );
    let err = serial_task_model(&arm, arm_of(&u), Some("panda_link0"), [0.0; 3], TaskKind::Position)
        .err()
        .unwrap();
    assert!(err.contains("fixed to the base"), "{err}");
    let t = serial_task_model(
        &arm,
        arm_of(&u),
        Some("panda_hand"),
        [0.0, 0.0, 0.1034],
        TaskKind::Position,
    )
    .unwrap();
    assert_eq!(
        (t.dof(), t.task_dim(), t.coordinate_names()),
        (7, 3, &["x", "y", "z"][..])
    );
    let lewis = ArmSpec::Lewis {
        a1: 1.0,
        a2: 1.0,
        gravity: 9.8,
    };
    let model = lewis.model(&lewis.reference_theta());
    assert!(serial_task_model(&lewis, model.clone(), Some("link2"), [0.0; 3], TaskKind::Position).is_err());
    assert!(serial_task_model(&lewis, model.clone(), None, [0.0; 3], TaskKind::Pose).is_err());
    let mut t = serial_task_model(&lewis, model, None, [0.0; 3], TaskKind::Position).unwrap();
    let x = t.forward_kinematics(&pad(&[0.0, 0.0])).unwrap();
    assert!((x[0] - 2.0).abs() < 1e-15 && x[1].abs() < 1e-15, "{x}");
    let link1 = ArmSpec::Link1;
    let err = serial_task_model(
        &link1,
        link1.model(&link1.reference_theta()),
        None,
        [0.0; 3],
        TaskKind::Position,
    )
    .err()
    .unwrap();
    assert!(err.contains("no task model"), "{err}");
}

#[test]
fn hand_tcp_point_equals_the_hand_frame_with_an_offset() {
    // The link frame and the point offset compose: panda_hand + 0.1034 z = panda_hand_tcp.
    let u = panda_spec();
    let mut a = urdf_task(
        &u,
        arm_of(&u),
        Some("panda_hand"),
        [0.0, 0.0, 0.1034],
        TaskKind::Position,
    )
    .unwrap();
    let mut b = panda("panda_hand_tcp", TaskKind::Position);
    let q = pad(&[0.3, -0.5, 0.2, -2.0, 0.4, 1.6, -0.7]);
    let (xa, xb) = (a.forward_kinematics(&q).unwrap(), b.forward_kinematics(&q).unwrap());
    assert!((xa - xb).norm() < 1e-12, "{xa} vs {xb}");
}

//! The kinematic evaluation path (`TaskNeeds::KINEMATICS`, taken by the regressor laws) gives
//! those laws exactly what the full evaluation gives them: on the Panda's redundant position
//! task (null-space posture included) and the Lewis arm's square one, the torque of
//! task-space Slotine-Li and of the robust passivity law is the same bit for bit whichever
//! path the adapter takes, and the kinematic path really leaves C_x and g_x out.

use std::path::PathBuf;

use arm_core::law::task::{task_gains, TaskAdaptivePassivity, TaskRobustPassivity};
use arm_core::law::{Adaptation, ControlLaw, LawId, LawInput};
use arm_core::model::{pad, pad_params, Arm, Joints, Params, RigidBodyArm, MAX_DOF};
use arm_core::rng::SplitMix64;
use arm_core::task::{Posture, TaskInput, TaskLaw, TaskModel, TaskNeeds, TaskOutput, TaskSpace, TaskState, TaskVec};
use arm_core::trajectory::Desired;
use scenario::{serial_task_model, ArmSpec, ParameterSet, TaskKind, UrdfSpec};

fn panda() -> (ArmSpec, Arm) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda.urdf");
    let opts = urdf_model::LoadOptions {
        joints: Some((1..=7).map(|i| format!("panda_joint{i}")).collect()),
        ..Default::default()
    };
    let arm = urdf_model::load_arm(&path, &opts).unwrap();
    let model = Arm::new(RigidBodyArm::new(arm.model.clone(), rbd::FrictionColumns::None));
    let spec = ArmSpec::Urdf(Box::new(UrdfSpec {
        file: path,
        arm,
        friction: rbd::FrictionColumns::None,
        allow_triangle_violation: false,
        parameters: ParameterSet::Full,
        theta_is_base: false,
    }));
    (spec, model)
}

fn panda_task() -> Box<dyn TaskModel> {
    let (spec, model) = panda();
    serial_task_model(&spec, model, Some("panda_hand_tcp"), [0.0; 3], TaskKind::Position).unwrap()
}

fn lewis_task() -> Box<dyn TaskModel> {
    let spec = ArmSpec::Lewis {
        a1: 1.0,
        a2: 1.0,
        gravity: 9.8,
    };
    serial_task_model(
        &spec,
        spec.model(&spec.reference_theta()),
        None,
        [0.0; 3],
        TaskKind::Position,
    )
    .unwrap()
}

/// States about `q0`, with velocities.
fn states(q0: &[f64], seed: u64, count: usize) -> Vec<(Joints, Joints)> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            let q: Vec<f64> = q0.iter().map(|q| q + rng.uniform(-0.2, 0.2)).collect();
            let qd: Vec<f64> = q0.iter().map(|_| rng.uniform(-1.0, 1.0)).collect();
            (pad(&q), pad(&qd))
        })
        .collect()
}

/// A task model's constructor, its start pose, and whether it is redundant.
type Case = (fn() -> Box<dyn TaskModel>, Vec<f64>, bool);

/// The same law, made to ask for the full evaluation.
struct Full(Box<dyn TaskLaw>);

impl TaskLaw for Full {
    fn id(&self) -> LawId {
        self.0.id()
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, dt: f64) -> TaskOutput {
        self.0.compute(model, x, dt)
    }
    fn needs(&self) -> TaskNeeds {
        TaskNeeds::FULL
    }
    fn estimates(&self) -> &[f64] {
        self.0.estimates()
    }
}

#[test]
fn the_kinematic_path_keeps_what_the_regressor_laws_read_and_drops_c_x_and_g_x() {
    for (mut t, q0) in [
        (panda_task(), vec![0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8]),
        (lewis_task(), vec![0.3, 1.2]),
    ] {
        let v = TaskVec::from_fn(|i, _| 0.1 * (i as f64 + 1.0));
        let (mut full, mut kin) = (TaskState::default(), TaskState::default());
        for (q, qd) in states(&q0, 7, 20) {
            t.evaluate(&q, &qd, &mut full).unwrap();
            let lift_full = t.reference_regressor(&full, &q, &qd, &v, &v, &qd);
            let tau_full = t.joint_torque(&full, &v, &qd);
            t.evaluate_kinematics(&q, &qd, &mut kin).unwrap();
            let lift_kin = t.reference_regressor(&kin, &q, &qd, &v, &v, &qd);
            let tau_kin = t.joint_torque(&kin, &v, &qd);
            let kind = t.kind();
            assert_eq!(
                (kin.x, kin.xd, kin.rot, kin.j),
                (full.x, full.xd, full.rot, full.j),
                "{kind}"
            );
            assert_eq!(
                (kin.jdot_qd, kin.m, kin.m_q),
                (full.jdot_qd, full.m, full.m_q),
                "{kind}"
            );
            assert_eq!(lift_kin, lift_full, "{kind}: the lift (J#, J')");
            assert_eq!(tau_kin, tau_full, "{kind}: J^T u + N^T tau_0");
            // What was skipped: the full path has velocity and gravity terms here.
            assert!(full.c.norm() > 0.0 && full.g.norm() > 0.0, "{kind}");
            assert_eq!((kin.c.norm(), kin.g.norm()), (0.0, 0.0), "{kind}");
        }
    }
}

fn regressor_laws(model: &dyn TaskModel, m: usize) -> Vec<Box<dyn TaskLaw>> {
    let (k, lambda) = (task_gains(&vec![40.0; m]), task_gains(&vec![10.0; m]));
    // Wrong initial estimates: the adaptive law keeps adapting.
    let theta0: Params = pad_params(&vec![0.5; model.n_params()]) + model.theta() * 0.5;
    vec![
        Box::new(TaskAdaptivePassivity::with_adaptation(
            model,
            k,
            lambda,
            Adaptation::plain(Params::repeat(0.1)),
            theta0,
        )),
        Box::new(TaskRobustPassivity::new(model, k, lambda, theta0, 1.0, 0.1)),
    ]
}

#[test]
fn regressor_laws_torque_is_the_same_on_either_path_through_the_adapter() {
    let posture = |q0: &[f64]| Posture {
        q: pad(q0),
        kp: Joints::repeat(5.0),
        kd: Joints::repeat(1.0),
    };
    let cases: [Case; 2] = [
        (panda_task, vec![0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8], true),
        (lewis_task, vec![0.3, 1.2], false),
    ];
    for (make, q0, redundant) in cases {
        let probe = make();
        let m = probe.task_dim();
        let laws = regressor_laws(probe.as_ref(), m)
            .into_iter()
            .zip(regressor_laws(probe.as_ref(), m));
        for (kin_law, full_law) in laws {
            assert_eq!(kin_law.needs(), TaskNeeds::KINEMATICS, "{:?}", kin_law.id());
            let p = redundant.then(|| posture(&q0));
            let mut a = TaskSpace::new(make(), kin_law, p);
            let mut b = TaskSpace::new(make(), Box::new(Full(full_law)), p);
            let mut fk = make();
            let mut st = TaskState::default();
            for (k, (q, qd)) in states(&q0, 11, 200).into_iter().enumerate() {
                fk.evaluate(&q, &qd, &mut st).unwrap();
                // A reference near the state: x_d = x + 1 cm, moving.
                let off = |c: f64| pad::<MAX_DOF>(&vec![c; m]);
                let desired = Desired::<MAX_DOF> {
                    q: pad::<MAX_DOF>(&st.x.as_slice()[..m]) + off(0.01),
                    qd: off(0.05),
                    qdd: off(0.1),
                };
                let input = LawInput {
                    t: k as f64 * 1e-3,
                    q,
                    qd,
                    desired,
                };
                let (ta, tb) = (a.compute(&input, 1e-3).tau, b.compute(&input, 1e-3).tau);
                assert!(ta.norm() > 0.0);
                assert_eq!(ta, tb, "{:?} on {} at tick {k}", a.id(), probe.kind());
            }
            assert_eq!(a.estimates(), b.estimates());
            assert_eq!(a.estimates().is_empty(), a.id() != LawId::TaskAdaptivePassivity);
        }
    }
}

//! The serial task models' per-tick calls allocate nothing (counted by a global allocator):
//! evaluate (full and kinematic), the reference lift with its regressor, the task regressor and J^T u + N^T tau0,
//! on the Panda (position task, redundant), the UR5 (pose task) and the Lewis arm.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use arm_core::model::{pad, Arm, Joints, RigidBodyArm};
use arm_core::task::{TaskModel, TaskState, TaskVec};
use scenario::{serial_task_model, ArmSpec, ParameterSet, TaskKind, UrdfSpec};

struct Counting;
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; the thread-locals are const-initialised and never
// allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted(f: impl FnOnce()) -> u64 {
    ALLOCS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.with(|a| a.get())
}

fn urdf(file: &str, joints: Option<Vec<String>>) -> (ArmSpec, Arm) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots")
        .join(file);
    let opts = urdf_model::LoadOptions {
        joints,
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

fn ticks(t: &mut dyn TaskModel, q: &Joints, qd: &Joints) -> u64 {
    let mut st = TaskState::default();
    let v = TaskVec::from_fn(|i, _| 0.1 * i as f64);
    // Warm up once outside the count (nothing is lazily made, but say so by measuring after).
    t.evaluate(q, qd, &mut st).unwrap();
    counted(|| {
        for _ in 0..10 {
            t.evaluate(q, qd, &mut st).unwrap();
            t.evaluate_kinematics(q, qd, &mut st).unwrap();
            let (y, qd_r) = t.reference_regressor(&st, q, qd, &v, &v, qd);
            let tau = t.joint_torque(&st, &v, &qd_r);
            let yx = t.task_regressor(&st, q, qd, &v, &v);
            std::hint::black_box((y, tau, yx));
        }
    })
}

#[test]
fn serial_task_models_do_not_allocate_per_tick() {
    // The counter counts: a Vec is seen.
    assert_eq!(counted(|| drop(std::hint::black_box(vec![1.0f64; 4]))), 1);
    let (panda, model) = urdf("panda.urdf", Some((1..=7).map(|i| format!("panda_joint{i}")).collect()));
    let mut t = serial_task_model(&panda, model, Some("panda_hand_tcp"), [0.0; 3], TaskKind::Position).unwrap();
    let (q, qd) = (pad(&[0.3, -0.5, 0.2, -2.0, 0.4, 1.6, -0.7]), pad(&[0.2; 7]));
    assert_eq!(ticks(t.as_mut(), &q, &qd), 0, "panda position task");
    let (ur5, model) = urdf("ur5.urdf", None);
    let mut t = serial_task_model(&ur5, model, Some("tool0"), [0.0; 3], TaskKind::Pose).unwrap();
    let (q, qd) = (pad(&[0.3, -1.0, 1.5, -0.5, 1.2, 0.4]), pad(&[0.2; 6]));
    assert_eq!(ticks(t.as_mut(), &q, &qd), 0, "ur5 pose task");
    let lewis = ArmSpec::Lewis {
        a1: 1.0,
        a2: 1.0,
        gravity: 9.8,
    };
    let model = lewis.model(&lewis.reference_theta());
    let mut t = serial_task_model(&lewis, model, None, [0.0; 3], TaskKind::Position).unwrap();
    assert_eq!(ticks(t.as_mut(), &pad(&[0.3, 1.0]), &pad(&[0.5, -0.5])), 0, "lewis");
}

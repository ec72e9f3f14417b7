//! The task laws' `compute` allocates nothing: counted by a per-thread counting allocator
//! around a number of closed-loop ticks (after construction, which may allocate).

use super::test_model::*;
use super::*;
use crate::law::{ControlLaw, LawInput};
use crate::model::dynamic::{Joints, Params};
use crate::model::pad_params;
use crate::task::{TaskLaw, TaskSpace, TaskVec};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|a| a.get())
}

/// Allocations made by 200 ticks of `law` (adapter included) on the circle, off it at the start.
fn allocations_of(law: Box<dyn TaskLaw>) -> u64 {
    let mut ctrl = TaskSpace::new(Box::new(LewisTask::new(lewis(true))), law, None);
    let traj = test_circle();
    let q0 = off_circle_start();
    let (mut q, mut qd) = (Joints::zeros(), Joints::zeros());
    q[0] = q0[0];
    q[1] = q0[1];
    let before = allocations();
    for n in 0..200u32 {
        let t = f64::from(n) * 1e-3;
        let input = LawInput {
            t,
            q,
            qd,
            desired: traj.eval(t),
        };
        let out = ctrl.compute(&input, if n == 0 { 0.0 } else { 1e-3 });
        ctrl.saturated(&out.tau, &out.tau, false);
        // A crude step, enough to move the state each tick.
        qd += out.tau * 1e-4;
        q += qd * 1e-3;
    }
    allocations() - before
}

/// Every task law, built as the scenario builder would.
pub(super) fn every_law() -> Vec<Box<dyn TaskLaw>> {
    let model = LewisTask::new(lewis(true));
    let (k, l) = (task_gains(&[30.0, 30.0]), task_gains(&[8.0, 8.0]));
    let robust = |inertia| {
        TaskApproxIdcRobust::new(k, l, l, l, inertia, TaskVec::zeros(), RobustBound::Constant(5.0), 0.1).unwrap()
    };
    vec![
        Box::new(TaskPd::new(k, l)),
        Box::new(robust(ApproxInertia::Full)),
        Box::new(robust(ApproxInertia::Fixed { m_min: 0.1, m_max: 1.0 })),
        Box::new(TaskIdcPid::new(&model, k, l, task_gains(&[10.0, 10.0]), task_gains(&[0.1, 0.1])).unwrap()),
        Box::new(
            TaskApproxIdcHinf::new(
                &model,
                k,
                l,
                task_gains(&[1.0, 1.0]),
                None,
                ApproxInertia::Fixed { m_min: 0.1, m_max: 1.0 },
                TaskVec::zeros(),
            )
            .unwrap(),
        ),
        Box::new(
            TaskAdaptiveIdc::new(
                &mut LewisTask::new(lewis(true)),
                &crate::model::pad(&[off_circle_start()[0], off_circle_start()[1]]),
                k,
                l,
                l,
                l,
                crate::law::Adaptation::plain(Params::repeat(5.0)),
                pad_params(&[0.5, 1.5]),
                50.0,
                0.01,
            )
            .unwrap(),
        ),
        Box::new(TaskPd::industrial(k, l)),
        Box::new(TaskPdGravity::new(k, l)),
        Box::new(TaskPassivity::new(k, l)),
        Box::new(TaskAdaptivePassivity::new(
            &model,
            k,
            l,
            Params::repeat(5.0),
            pad_params(&[0.1, 0.2]),
        )),
        Box::new(TaskRobustPassivity::new(
            &model,
            k,
            l,
            pad_params(&[0.4, 1.1]),
            1.3,
            0.5,
        )),
    ]
}

#[test]
fn compute_allocates_nothing() {
    // The counter must see an allocation when one happens.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(allocations() > before, "the counting allocator is not installed");
    for law in every_law() {
        let id = law.id();
        assert_eq!(allocations_of(law), 0, "{} allocated in compute", id.name());
    }
}

#[test]
fn cartesian_impedance_allocates_nothing() {
    use super::pose_test_model::GimbalBody;
    let model = GimbalBody::new([2.0, 0.02, 0.03, 0.04]);
    for gravity in [true, false] {
        let law = CartesianImpedance::new(&model, None, None, gravity, None).unwrap();
        let mut ctrl = TaskSpace::new(Box::new(model.clone()), Box::new(law), None);
        let mut q = crate::model::pad(&[0.1, 0.2, 0.3, 0.2, -0.1, 0.3]);
        let mut qd = crate::model::pad(&[0.1, 0.0, -0.1, 0.3, 0.2, -0.2]);
        let desired = crate::trajectory::Trajectory::Hold { q: Joints::zeros() };
        let before = allocations();
        for n in 0..200u32 {
            let t = f64::from(n) * 1e-3;
            let out = ctrl.compute(
                &LawInput {
                    t,
                    q,
                    qd,
                    desired: desired.eval(t),
                },
                if n == 0 { 0.0 } else { 1e-3 },
            );
            qd += out.tau * 1e-4;
            q += qd * 1e-3;
        }
        assert_eq!(allocations() - before, 0, "cartesian_impedance allocated in compute");
    }
}

//! The regressor and what a law does with it every tick (Y theta, Yᵀ s, the base-parameter
//! selection, the physical-consistency check) do not allocate once made: every call runs
//! under a counting global allocator, counted on this thread only.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rbd::sample::random_chain;
use rbd::{base_parameters, regressor, BaseOptions, FrictionColumns, Regressor, RegressorMatrix, Workspace};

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

#[test]
fn regressor_and_its_uses_do_not_allocate() {
    assert_eq!(counted(|| drop(std::hint::black_box(vec![1.0f64; 4]))), 1);
    for n in [1, 2, 6, 7] {
        let mut model = random_chain(7 + n as u64, n);
        let friction = FrictionColumns::ViscousCoulomb;
        let base = base_parameters(&model, friction, BaseOptions::default());
        let mut ws = Workspace::new(&model);
        let mut y = Regressor::new(&model, friction);
        let theta = model.theta(friction);
        let mut theta_b = vec![0.0; base.rank];
        let mut yb = RegressorMatrix::zeros();
        let mut yts = vec![0.0; y.columns()];
        let mut lifted = vec![0.0; y.columns()];
        let (q, qd, xi, zeta, s) = ([0.3; 7], [-0.2; 7], [0.4; 7], [0.5; 7], [0.1; 7]);
        let mut tau = [0.0; 7];
        let mut ok = true;
        let calls = counted(|| {
            regressor(&model, &mut ws, &q[..n], &qd[..n], &xi[..n], &zeta[..n], &mut y);
            y.mul(&theta, &mut tau[..n]);
            y.tr_mul(&s[..n], &mut yts);
            base.base_theta(&theta, &mut theta_b);
            base.select(&y, &mut yb);
            base.lift(&theta_b, &theta, &mut lifted);
            ok &= rbd::check_bodies(&theta, n).is_ok();
            ok &= model.check_physical().is_ok();
            model.set_theta(&theta, friction);
        });
        assert_eq!(calls, 0, "n = {n}: allocated");
        assert!(ok && tau.iter().chain(&yts).all(|x| x.is_finite()));
    }
}

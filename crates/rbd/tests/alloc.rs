//! No algorithm allocates once the workspace exists (the 1 kHz hot path must not): every call
//! runs under a counting global allocator. Counted on this thread only, so that the test
//! harness's own threads do not disturb the count. The regressor and what a law does with it
//! every tick (Y theta, Y^T s, the base-parameter selection, the physical-consistency check)
//! are counted the same way.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use rbd::sample::random_chain;
use rbd::{base_parameters, regressor, BaseOptions, FrictionColumns, Regressor, RegressorMatrix};
use rbd::{Jacobian, JointMatrix, Workspace};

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

/// Everything a call reads or writes, made before counting.
struct Bench {
    model: rbd::SerialModel,
    ws: Workspace,
    n: usize,
    q: [f64; 7],
    qd: [f64; 7],
    qdd: [f64; 7],
    out: [f64; 7],
    m: JointMatrix,
    jac: Jacobian,
    sum: f64,
}

type Call = fn(&mut Bench);

const CALLS: [(&str, Call); 16] = [
    ("rnea", |b| {
        rbd::rnea(
            &b.model,
            &mut b.ws,
            &b.q[..b.n],
            &b.qd[..b.n],
            &b.qdd[..b.n],
            &mut b.out[..b.n],
        )
    }),
    ("rnea_two_velocity", |b| {
        let n = b.n;
        rbd::rnea_two_velocity(
            &b.model,
            &mut b.ws,
            &b.q[..n],
            &b.qd[..n],
            &b.qdd[..n],
            &b.qd[..n],
            &mut b.out[..n],
        )
    }),
    ("gravity", |b| {
        rbd::gravity(&b.model, &mut b.ws, &b.q[..b.n], &mut b.out[..b.n])
    }),
    ("coriolis_matrix", |b| {
        rbd::coriolis_matrix(&b.model, &mut b.ws, &b.q[..b.n], &b.qd[..b.n], &mut b.m)
    }),
    ("crba", |b| rbd::crba(&b.model, &mut b.ws, &b.q[..b.n], &mut b.m)),
    ("aba", |b| {
        rbd::aba(
            &b.model,
            &mut b.ws,
            &b.q[..b.n],
            &b.qd[..b.n],
            &b.qdd[..b.n],
            &mut b.out[..b.n],
        )
    }),
    ("forward_dynamics_cholesky", |b| {
        let n = b.n;
        rbd::forward_dynamics_cholesky(&b.model, &mut b.ws, &b.q[..n], &b.qd[..n], &b.qdd[..n], &mut b.out[..n])
            .unwrap()
    }),
    ("cholesky", |b| {
        rbd::crba(&b.model, &mut b.ws, &b.q[..b.n], &mut b.m);
        rbd::cholesky_in_place(&mut b.m, b.n).unwrap();
        rbd::cholesky_solve(&b.m, b.n, &mut b.out[..b.n]);
    }),
    ("forward_kinematics", |b| {
        rbd::forward_kinematics(&b.model, &mut b.ws, &b.q[..b.n])
    }),
    ("jacobian", |b| {
        rbd::jacobian(
            &b.model,
            &mut b.ws,
            &b.q[..b.n],
            b.n - 1,
            &Vector3::new(0.1, 0.0, 0.2),
            &mut b.jac,
        )
    }),
    ("jacobian_derivative", |b| {
        let mut jd = Jacobian::zeros();
        let a = rbd::jacobian_derivative(
            &b.model,
            &mut b.ws,
            &b.q[..b.n],
            &b.qd[..b.n],
            b.n - 1,
            &Vector3::new(0.1, 0.0, 0.2),
            &mut b.jac,
            &mut jd,
        );
        b.sum += a.lin.x + jd[(0, 0)];
    }),
    ("point_bias_acceleration", |b| {
        let a = rbd::point_bias_acceleration(
            &b.model,
            &mut b.ws,
            &b.q[..b.n],
            &b.qd[..b.n],
            b.n - 1,
            &Vector3::new(0.1, 0.0, 0.2),
        );
        b.sum += a.lin.x;
    }),
    ("kinetic_energy", |b| {
        b.sum += rbd::kinetic_energy(&b.model, &mut b.ws, &b.q[..b.n], &b.qd[..b.n])
    }),
    ("potential_energy", |b| {
        b.sum += rbd::potential_energy(&b.model, &mut b.ws, &b.q[..b.n])
    }),
    ("friction", |b| rbd::friction(&b.model, &b.qd[..b.n], &mut b.out[..b.n])),
    ("poses", |b| {
        b.sum += b.ws.body_pose(b.n - 1).pos.x + b.ws.joint_pose(0).pos.y
    }),
];

#[test]
fn no_algorithm_allocates_after_the_workspace() {
    // The counter counts: a Vec is seen.
    assert_eq!(counted(|| drop(std::hint::black_box(vec![1.0f64; 4]))), 1);
    for n in [1, 2, 6, 7] {
        let model = random_chain(42 + n as u64, n);
        let ws = Workspace::new(&model);
        let mut b = Bench {
            model,
            ws,
            n,
            q: [0.3; 7],
            qd: [-0.2; 7],
            qdd: [0.5; 7],
            out: [0.0; 7],
            m: JointMatrix::zeros(),
            jac: Jacobian::zeros(),
            sum: 0.0,
        };
        for (name, call) in CALLS {
            assert_eq!(counted(|| call(&mut b)), 0, "{name} allocated (n = {n})");
        }
        assert!(b.sum.is_finite() && b.out.iter().all(|x| x.is_finite()));
    }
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

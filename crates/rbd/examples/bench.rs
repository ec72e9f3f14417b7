//! Nanoseconds per call of the algorithms (best of several batches, no spinning), on the
//! PUMA 560 (6 DOF, from its DH table), the Panda (7, from its URDF numbers) and random 7- and
//! 2-DOF chains. Run in release mode:
//!
//!     cargo run -p rbd --release --example bench
//!
//! A micro-benchmark, not a test: nothing is asserted; same-run ratios are what compare.

#[path = "../tests/common/facts.rs"]
mod facts;
#[path = "../tests/common/puma.rs"]
mod puma;

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector3;
use rbd::{Jacobian, JointMatrix, SerialModel, Workspace};

/// One algorithm call on (workspace, q, vector out, matrix out, Jacobian out).
type Call<'a> = dyn FnMut(&mut Workspace, &[f64], &mut [f64], &mut JointMatrix, &mut Jacobian) + 'a;

const BATCHES: usize = 7;
const CALLS: usize = 20_000;

/// Best per-call time over the batches, ns. The state changes a little at each call so that
/// nothing is hoisted out of the loop.
fn time(mut f: impl FnMut(f64)) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..BATCHES {
        let start = Instant::now();
        for k in 0..CALLS {
            f(black_box(k as f64 * 1e-6));
        }
        best = best.min(start.elapsed().as_nanos() as f64 / CALLS as f64);
    }
    best
}

fn bench(model: &SerialModel) {
    let n = model.dof();
    let mut ws = Workspace::new(model);
    let mut q = [0.3, -0.5, 0.7, -1.1, 0.4, 0.9, -0.2];
    let qd = [0.5, -0.3, 0.8, 0.2, -0.6, 0.4, 0.1];
    let qdd = [-0.4, 0.6, 0.3, -0.7, 0.5, -0.2, 0.9];
    let mut out = [0.0; 7];
    let mut m = JointMatrix::zeros();
    let mut jac = Jacobian::zeros();
    let point = Vector3::new(0.0, 0.0, 0.1);
    let mut row = Vec::new();
    let mut run = |name: &str, f: &mut Call| {
        let ns = time(|dq| {
            q[0] += dq;
            f(&mut ws, &q[..n], &mut out[..n], &mut m, &mut jac);
            black_box((&out, &m, &jac));
        });
        row.push(format!("{name} {ns:.0}"));
    };
    run("rnea", &mut |ws, q, o, _, _| {
        rbd::rnea(model, ws, q, &qd[..n], &qdd[..n], o)
    });
    run("rnea2v", &mut |ws, q, o, _, _| {
        rbd::rnea_two_velocity(model, ws, q, &qd[..n], &qdd[..n], &qd[..n], o)
    });
    run("gravity", &mut |ws, q, o, _, _| rbd::gravity(model, ws, q, o));
    run("crba", &mut |ws, q, _, m, _| rbd::crba(model, ws, q, m));
    run("aba", &mut |ws, q, o, _, _| {
        rbd::aba(model, ws, q, &qd[..n], &qdd[..n], o)
    });
    run("crba+chol", &mut |ws, q, o, _, _| {
        rbd::forward_dynamics_cholesky(model, ws, q, &qd[..n], &qdd[..n], o).unwrap()
    });
    run("coriolis", &mut |ws, q, _, m, _| {
        rbd::coriolis_matrix(model, ws, q, &qd[..n], m)
    });
    let mut y = rbd::Regressor::new(model, rbd::FrictionColumns::None);
    run("regressor", &mut |ws, q, _, _, _| {
        rbd::regressor(model, ws, q, &qd[..n], &qd[..n], &qdd[..n], &mut y);
        black_box(&y);
    });
    run("jacobian", &mut |ws, q, _, _, j| {
        rbd::jacobian(model, ws, q, n - 1, &point, j)
    });
    println!("{:<14} n={n}  ns/call: {}", model.name, row.join("  "));
}

fn main() {
    let data = puma::vectors();
    bench(&puma::puma(&data["arms"]["puma560"]));
    bench(&facts::from_urdf_facts("panda", &data["arms"]["panda"]));
    bench(&rbd::sample::random_chain(7, 7));
    bench(&rbd::sample::random_chain(2, 2));
}

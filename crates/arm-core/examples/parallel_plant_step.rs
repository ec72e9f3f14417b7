//! One plant period (RK4, 4 substeps, the forward kinematics inside every stage) of the
//! five-bar and the 3-RRR, timed once: `cargo run --release -p arm-core --example
//! parallel_plant_step`. Prints the mean; nothing is asserted.

use arm_core::integrator::rk4_step;
use arm_core::model::{ArmModel, FiveBar, Joints, PlanarParallel, Plane, Rrr3};
use std::time::Instant;

fn time(arm: &PlanarParallel) {
    let n = arm.n();
    let q0 = arm.inverse(&arm.home(), &nalgebra::Vector3::zeros()).unwrap();
    let mut q = Joints::from_fn(|i, _| if i < n { q0[i] } else { 0.0 });
    let mut qd = Joints::zeros();
    let tau = Joints::from_fn(|i, _| if i < n { 0.002 * (i as f64 + 1.0) } else { 0.0 });
    let steps = 20_000;
    let t = Instant::now();
    for k in 0..steps {
        // Reverse the torque every 0.1 s so the arm oscillates near the centre.
        let s = if (k / 100) % 2 == 0 { 1.0 } else { -1.0 };
        for _ in 0..4 {
            (q, qd) = rk4_step(arm, &q, &qd, &(tau * s), 2.5e-4).expect("assembles");
        }
    }
    let per = t.elapsed().as_secs_f64() / steps as f64;
    println!(
        "{}: plant step (RK4, 4 substeps) {:.2} us, final q {:?}",
        ArmModel::kind(arm),
        per * 1e6,
        &q.as_slice()[..n]
    );
}

fn main() {
    let f = FiveBar::lab();
    time(&f.model(Plane::Horizontal, false, &f.reference_theta(false)));
    let r = Rrr3::lab();
    time(&r.model(Plane::Horizontal, false, &r.reference_theta(false)));
}

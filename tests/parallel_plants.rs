//! The parallel manipulators of source 003 (five-bar, 3-RRR) as plants: armctl runs
//! plant-sim-node, controller-node and monitor as separate processes on each in lockstep, the
//! closed chain simulated in its actuated joints and a joint-space computed-torque law on it.
//! Proves the plant, the wire and the controller take the new arms unchanged.

mod common;
use common::*;

fn tracks(tag: &str, file: &str, arm: &str, n: usize, tail_max: f64) {
    let (_, s, o) = armctl_run(tag, file, &["--lockstep"]);
    assert_eq!(s.plant, arm, "{}", text(&o));
    assert_eq!(s.controller, "computed_torque");
    assert_eq!(s.ended_by, "end_of_run");
    assert_eq!(s.ticks, 4001);
    assert_eq!(s.safety.final_state, "normal");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains(&format!("computed_torque on {arm}")), "{stdout}");
    let (tail, rms) = (s.tracking.tail_max_abs_rad.clone(), s.tracking.rms_rad.clone());
    assert_eq!(tail.len(), n);
    // The law starts with q~' = -q'_d(0) (the chain at rest, q_d moving): a transient, then the
    // tail error of an exact model, far below the 0.05-0.1 rad amplitude of q_d.
    for (j, e) in tail.iter().enumerate() {
        assert!(*e < tail_max, "{arm} joint {}: tail max |q~| = {e} rad", j + 1);
    }
    assert!(
        rms.iter().any(|e| *e > 10.0 * tail_max),
        "{arm}: no transient at all? rms {rms:?}"
    );
}

#[test]
fn five_bar_tracks_under_computed_torque_across_processes() {
    tracks("fivebar", "five_bar_computed_torque.toml", "five_bar", 2, 1e-4);
}

#[test]
fn three_rrr_tracks_under_computed_torque_across_processes() {
    tracks("rrr3", "rrr3_computed_torque.toml", "rrr3", 3, 1e-4);
}

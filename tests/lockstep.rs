//! The separate-process loop in lockstep: plant-sim-node, controller-node and monitor as real
//! processes over iceoryx2, deterministic and faster than real time.

mod common;
use common::*;
use std::process::Command;

#[test]
fn slotine_li_converges_from_zero_estimates_across_processes() {
    let (out, s, o) = armctl_run("sl", "lewis_slotine_li.toml", &["--lockstep"]);
    assert_eq!(s.mode, "lockstep");
    assert_eq!(s.ticks, 10001);
    assert_eq!(s.ended_by, "end_of_run");
    assert_eq!(s.trace_records_dropped, 0);
    let tail = s.tracking.tail_max_abs_rad.clone();
    assert_eq!(tail.len(), 2);
    for (j, e) in tail.iter().enumerate() {
        assert!(*e < 1e-3, "joint {}: tail max |q~| = {e} rad", j + 1);
    }
    // Estimates from theta^(0) = 0 end close to the true masses (0.8, 2.3 kg).
    let (fin, truth) = (s.estimates.final_.clone(), s.estimates.truth.clone());
    assert_eq!(s.estimates.initial.clone(), vec![0.0, 0.0]);
    for k in 0..2 {
        assert!(
            (fin[k] - truth[k]).abs() < 0.05 * truth[k],
            "theta^_{k} = {} vs {}",
            fin[k],
            truth[k]
        );
    }
    // The trace has a header naming every column and one row per tick.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,seq,state_seq,q1,q2,qd1,qd2,q_des1,q_des2,qd_des1,qd_des2,tau1,tau2,theta_m1,theta_m2,flags"
    );
    assert_eq!(lines.count(), 10001);
    // The run summary went to stdout, and the monitor attached and reported.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("estimates (initial -> final, true)"), "{stdout}");
    assert!(stdout.contains("shared memory: clean"), "{stdout}");
    assert!(stdout.contains("[monitor "), "{stdout}");
}

#[test]
fn pd_gravity_leaves_an_error_ten_times_larger() {
    let (_, pd, _) = armctl_run("pd", "lewis_pd.toml", &["--lockstep"]);
    let (_, sl, _) = armctl_run("pd-vs-sl", "lewis_slotine_li.toml", &["--lockstep"]);
    let (pd_tail, sl_tail) = (
        pd.tracking.tail_max_abs_rad.clone(),
        sl.tracking.tail_max_abs_rad.clone(),
    );
    let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst(&pd_tail) > 10.0 * worst(&sl_tail),
        "PD {pd_tail:?} vs Slotine-Li {sl_tail:?}"
    );
    assert!(!pd.estimates.adaptive);
}

#[test]
fn computed_torque_with_a_wrong_model_settles_at_a_model_error_floor() {
    let (_, ct, _) = armctl_run("ct", "lewis_computed_torque.toml", &["--lockstep"]);
    let tail = ct.tracking.tail_max_abs_rad.clone();
    // Bounded (the loop is stable) but far above the discrete-time floor of ~1e-4 rad.
    assert!(tail.iter().all(|e| *e < 0.1), "{tail:?}");
    assert!(tail.iter().any(|e| *e > 1e-3), "{tail:?}");
    let (model, truth) = (ct.estimates.final_.clone(), ct.estimates.truth.clone());
    for (m, t) in model.iter().zip(&truth) {
        assert!(
            (m - 1.3 * t).abs() < 1e-12,
            "controller model {model:?} is not 1.3 x {truth:?}"
        );
    }
}

#[test]
fn one_dof_link_tracks_with_slotine_li() {
    let (_, s, _) = armctl_run("link1", "pendulum_slotine_li.toml", &["--lockstep"]);
    let tail = s.tracking.tail_max_abs_rad.clone();
    assert!(tail[0] < 1e-3, "{tail:?}");
}

/// The same scenario gives the same trace, bit for bit, whatever the wait strategy: through
/// armctl (blocking, hybrid), and with the two nodes started by hand (spinning).
#[test]
fn lockstep_runs_are_identical_bit_for_bit() {
    let (a, _, _) = armctl_run(
        "det-a",
        "lewis_slotine_li.toml",
        &["--lockstep", "--duration", "3", "--no-monitor"],
    );
    let (b, _, _) = armctl_run(
        "det-b",
        "lewis_slotine_li.toml",
        &["--lockstep", "--duration", "3", "--wait", "hybrid"],
    );

    let c = out_dir("det-c");
    let inst = instance("det-c");
    let cfg = scenario("lewis_slotine_li.toml");
    let mut plant = Command::new(PLANT)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--lockstep",
            "--wait",
            "spin",
            "--duration",
            "3",
        ])
        .spawn()
        .unwrap();
    let ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--lockstep",
            "--wait",
            "spin",
            "--duration",
            "3",
            "--out",
            c.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(ctl.status.success(), "{}", text(&ctl));
    assert!(plant.wait().unwrap().success());
    assert_no_leftovers(&inst);

    let read = |d: &std::path::Path| std::fs::read(d.join("trace.csv")).unwrap();
    let (ta, tb, tc) = (read(&a), read(&b), read(&c));
    assert!(ta.len() > 100_000, "trace too short: {} bytes", ta.len());
    assert!(ta == tb, "two armctl runs differ");
    assert!(ta == tc, "armctl run and hand-started nodes differ");
}

//! What `armctl run` says when a run ends badly, against the real binaries: the last line names
//! the cause (the controller's own one-line fault, the process that failed by itself), never a
//! process that armctl stopped, and no fault is announced after a Ctrl-C.

mod common;
use common::*;
use std::os::unix::process::CommandExt;
use std::process::{Command, Output, Stdio};
use std::time::Duration;
use transport::clock::now_ns;

fn last_stderr_line(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr)
        .lines()
        .last()
        .unwrap_or("")
        .to_string()
}

/// The Lewis Slotine-Li scenario with `extra` appended.
fn lewis_with(tag: &str, extra: &str) -> std::path::PathBuf {
    let dir = out_dir(&format!("{tag}-cfg"));
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let cfg = dir.join("s.toml");
    std::fs::write(&cfg, format!("{good}\n{extra}\n")).unwrap();
    cfg
}

#[test]
fn a_tripped_run_ends_with_the_controllers_fault_as_the_reason() {
    // q_d1 = sin t leaves q_max1 = 0.5 at t = 0.52 s; `resume = "never"` keeps it safe.
    let cfg = lewis_with(
        "reason-trip",
        "[safety]\ntau_max = [100, 100]\nq_min = [-3, -3]\nq_max = [0.5, 3]\nresume = \"never\"",
    );
    let (inst, out) = (instance("reason-trip"), out_dir("reason-trip"));
    let o = Command::new(ARMCTL)
        .args(["run", cfg.to_str().unwrap(), "--instance", &inst])
        .args([
            "--out",
            out.to_str().unwrap(),
            "--no-monitor",
            "--lockstep",
            "--duration",
            "2",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s = read_summary(&out);
    let fault = s.fault.as_deref().expect("the controller's fault").to_string();
    assert!(fault.starts_with("the run ended in the safe state"), "{fault}");
    assert_eq!(
        last_stderr_line(&o),
        format!("armctl: run failed: {fault}"),
        "{}",
        text(&o)
    );
    // The exit status is still reported, on its own line.
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("armctl: controller-node exited with code 1\n"),
        "{}",
        text(&o)
    );
    assert_no_leftovers(&inst);
}

#[test]
fn a_controller_killed_in_lockstep_is_the_reason_not_the_plant_armctl_stopped() {
    let out = out_dir("reason-kill-ctl-ls");
    let inst = instance("reason-kill-ctl-ls");
    let child = Command::new(ARMCTL)
        .args(["run", scenario("lewis_slotine_li.toml").to_str().unwrap()])
        .args(["--instance", &inst, "--out", out.to_str().unwrap()])
        .args(["--lockstep", "--duration", "600", "--no-monitor"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_until(within(60.0), || complete_lines(&out.join("trace.csv")) > 2000),
        "the run did not reach 2000 rows"
    );
    let pid = child_with(child.id(), "controller-node").expect("a controller under armctl");
    // SAFETY: kill(2) on a process of this test's own armctl.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(
        last_stderr_line(&o),
        "armctl: run failed: controller-node killed by signal 9; summary.json recovered by armctl",
        "{}",
        text(&o)
    );
    // armctl stopped the plant (its controller is gone): if that ended non-zero, it is said
    // on the plant's own line, as stopped by armctl.
    let err = String::from_utf8_lossy(&o.stderr);
    for l in err.lines().filter(|l| l.starts_with("armctl: plant-sim-node ")) {
        assert!(l.ends_with("after armctl stopped it"), "{l}\n{}", text(&o));
    }
    assert_no_leftovers(&inst);
}

#[test]
fn ctrl_c_of_a_realtime_run_announces_no_plant_fault() {
    // Ctrl-C reaches armctl and its nodes together (one process group); the plant often ends
    // before the controller, which used to print "plant-sim-node exited with code 0; the
    // controller records the fault ..." (2 runs in 3). A few rounds make that visible.
    for round in 0..3 {
        let tag = format!("reason-ctrl-c-{round}");
        let (inst, out) = (instance(&tag), out_dir(&tag));
        let mut cmd = Command::new(ARMCTL);
        cmd.args(["run", scenario("lewis_slotine_li.toml").to_str().unwrap()])
            .args(["--instance", &inst, "--out", out.to_str().unwrap(), "--duration", "60"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        let child = cmd.spawn().unwrap();
        assert!(
            wait_until(within(60.0), || complete_lines(&out.join("trace.csv")) > 500),
            "round {round}: the run did not reach 500 rows"
        );
        let t = now_ns();
        // SAFETY: kill(2) on the process group of this test's own armctl.
        unsafe { libc::kill(-(child.id() as libc::pid_t), libc::SIGINT) };
        let o = child.wait_with_output().unwrap();
        eprintln!(
            "round {round}: armctl ended {:.2} s after Ctrl-C",
            Duration::from_nanos(now_ns() - t).as_secs_f64()
        );
        assert_eq!(o.status.code(), Some(0), "round {round}\n{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("records the fault"), "round {round}\n{}", text(&o));
        assert_no_leftovers(&inst);
    }
}

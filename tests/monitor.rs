//! `armctl monitor` across processes over the local source: against a fake controller in this
//! test (its own instance), it prints the controller's status and ends on its FINISHED, and
//! while attached it has a receiver on the status but none on the 1 kHz joint state and torque
//! command (LOW_RATE: a viewer never adds work to the loop's hot path).

mod common;
use common::*;
use msgs::{names, status_flags, ControllerStatus, JointState, TorqueCommand};
use std::io::Read;
use std::process::{Child, Command, Stdio};
use transport::ipc::Endpoint;

/// Kills the monitor at the end, also when an assertion failed.
struct Guard(Child);
impl Drop for Guard {
    fn drop(&mut self) {
        kill9(&mut self.0);
    }
}

#[test]
fn armctl_monitor_reads_the_status_and_never_subscribes_to_the_1khz_streams() {
    let inst = instance("monitor-low-rate");
    let fake = Endpoint::new(&inst, "controller").unwrap();
    let js = fake.publisher::<JointState>(names::JOINT_STATE).unwrap();
    let tc = fake.publisher::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
    let cs = fake.publisher::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
    let child = Command::new(ARMCTL)
        .args([
            "monitor",
            "--instance",
            &inst,
            "--exit-when-finished",
            "--interval-ms",
            "10",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut mon = Guard(child);
    let status = |seq: u64, flags: u32| ControllerStatus {
        seq,
        t: seq as f64 * 0.01,
        flags,
        ..Default::default()
    };
    // The monitor has attached once the status reaches a subscriber.
    let mut seq = 0;
    assert!(
        wait_until(within(20.0), || {
            seq += 1;
            cs.send(status(seq, 0)).unwrap() > 0
        }),
        "the monitor never subscribed to the status"
    );
    for k in 0..100 {
        let reached = (
            js.send(JointState {
                seq: k,
                ..Default::default()
            })
            .unwrap(),
            tc.send(TorqueCommand {
                seq: k,
                ..Default::default()
            })
            .unwrap(),
        );
        assert_eq!(reached, (0, 0), "a viewer subscribed to a 1 kHz stream");
    }
    assert_eq!(cs.send(status(seq + 1, 0)).unwrap(), 1);
    // FINISHED ends it (sent until it has gone: a line is printed for the newest status).
    let mut code = None;
    assert!(
        wait_until(within(20.0), || {
            let _ = cs.send(status(seq + 2, status_flags::FINISHED));
            code = mon.0.try_wait().unwrap().map(|s| s.code());
            code.is_some()
        }),
        "the monitor did not end on FINISHED"
    );
    let mut out = String::new();
    mon.0.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let mut err = String::new();
    mon.0.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert_eq!(code, Some(Some(0)), "{out}\n{err}");
    assert!(
        out.contains(&format!("[monitor {inst}] attached (controller up)")),
        "{out}"
    );
    assert!(out.lines().any(|l| l.ends_with("[finished]")), "{out}");
}

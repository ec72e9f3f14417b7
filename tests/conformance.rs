//! `armctl conformance` against real plants: plant-sim-node passes; a bridge written here, with
//! one deliberate defect at a time, fails exactly the checks its defect breaks (and passes with
//! none, so the failures are the defects', not the harness's).

mod common;
use common::*;
use msgs::{name32, names, pack, state_flags, JointState, PlantInfo, PlantTiming, TorqueCommand};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use transport::clock::{now_ns, sleep_until};
use transport::ipc::Endpoint;

/// `armctl conformance` on `inst`; returns (passed, stdout, the JSON report).
fn conformance(inst: &str, tag: &str) -> (bool, String, serde_json::Value) {
    let json = out_dir(tag).join("conformance.json");
    let o = Command::new(ARMCTL)
        .args([
            "conformance",
            "--instance",
            inst,
            "--idle",
            "0.5",
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let report = std::fs::read_to_string(&json).unwrap_or_else(|e| panic!("no report ({e})\n{}", text(&o)));
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(
        v["pass"].as_bool(),
        Some(o.status.success()),
        "exit code and report disagree\n{}",
        text(&o)
    );
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned(), v)
}

fn failed_checks(v: &serde_json::Value) -> Vec<String> {
    v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["name"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn plant_sim_node_conforms() {
    let inst = instance("conf-sim");
    let mut plant = spawn(
        PLANT,
        &[
            "--config",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "30",
        ],
    );
    wait_alive(&inst, "plant");
    let (pass, out, v) = conformance(&inst, "conf-sim");
    let log = term(&mut plant);
    assert!(
        pass,
        "plant-sim-node fails the conformance check:\n{out}\nplant log:\n{log}"
    );
    assert!(v["checks"].as_array().unwrap().len() >= 16, "{out}");
    assert_no_leftovers(&inst);
}

/// What the hand-written bridge gets wrong.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Defect {
    None,
    /// Never engages a watchdog: keeps applying the last command and never flags it.
    NoWatchdog,
    /// Applies whatever arrives: NaN, wrong DOF, future and stale states.
    AcceptsEverything,
    /// Publishes every second period while declaring the full rate.
    HalfRate,
    /// Re-sends every 10th sequence number.
    RepeatsSeq,
}

/// A 1-DOF bridge speaking the contract from this test process, with `defect`.
fn bridge(inst: String, defect: Defect, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let ep = Endpoint::new(&inst, "plant").unwrap();
        let state = ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
        let info_pub = ep.publisher::<PlantInfo>(names::PLANT_INFO).unwrap();
        let timing = ep.publisher::<PlantTiming>(names::PLANT_TIMING).unwrap();
        let commands = ep.subscriber::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
        let period = 1_000_000u64;
        let timeout = 5 * period;
        let info = PlantInfo {
            wire_version: msgs::WIRE_VERSION,
            dof: 1,
            rate_hz: 1000.0,
            model: name32("link1"),
            command_timeout_ns: timeout,
            lockstep: 0,
            _reserved: 0,
        };
        let (mut q, mut qd, mut tau) = (0.0f64, 0.0f64, 0.0f64);
        let (mut seq, mut n, mut applied, mut rejected, mut timeouts) = (0u64, 0u64, 0u64, 0u64, 0u64);
        let mut last_valid: Option<u64> = None;
        let mut last = (0u64, 0u64);
        let mut t = now_ns() + period;
        while !stop.load(Ordering::Relaxed) {
            sleep_until(t);
            let now = now_ns();
            commands
                .drain(|c| {
                    let ok = c.dof == 1
                        && c.tau[1..].iter().all(|x| *x == 0.0)
                        && c.tau[0].is_finite()
                        && c.state_seq <= last.0
                        && c.state_stamp_ns <= last.1
                        && last.1 - c.state_stamp_ns <= 100_000_000;
                    if ok || defect == Defect::AcceptsEverything {
                        tau = c.tau[0];
                        last_valid = Some(now);
                        applied += 1;
                    } else {
                        rejected += 1;
                    }
                })
                .unwrap();
            let timed_out = defect != Defect::NoWatchdog && last_valid.is_none_or(|l| now - l > timeout);
            let u = if timed_out { 0.0 } else { tau };
            timeouts += u64::from(timed_out);
            // A damped unit mass: q'' = u - q'.
            qd += (u - qd) * 1e-3;
            q += qd * 1e-3;
            n += 1;
            if defect != Defect::HalfRate || n % 2 == 0 {
                let flags = state_flags::HAS_MEASURED_TORQUE | if timed_out { state_flags::COMMAND_TIMEOUT } else { 0 };
                let s = JointState {
                    seq,
                    stamp_ns: t,
                    dof: 1,
                    flags,
                    q: pack(&[q]),
                    qd: pack(&[if qd.is_finite() { qd } else { 0.0 }]),
                    tau_measured: pack(&[u]),
                };
                last = (seq, t);
                state.send_and_notify(s).unwrap();
                if !(defect == Defect::RepeatsSeq && n % 10 == 0) {
                    seq += 1;
                }
            }
            if n % 20 == 0 {
                info_pub.send(info).unwrap();
                timing
                    .send(PlantTiming {
                        seq: n / 20,
                        stamp_ns: now_ns(),
                        states: seq,
                        commands: applied,
                        rejected_commands: rejected,
                        timeout_periods: timeouts,
                        ..Default::default()
                    })
                    .unwrap();
            }
            t += period;
        }
    })
}

/// Run the conformance check on the bridge with `defect`; returns the names of failed checks.
fn check_bridge(defect: Defect) -> (Vec<String>, String) {
    let tag = format!("conf-{defect:?}").to_lowercase();
    let inst = instance(&tag);
    let stop = Arc::new(AtomicBool::new(false));
    let h = bridge(inst.clone(), defect, stop.clone());
    let (_, out, v) = conformance(&inst, &tag);
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
    assert_no_leftovers(&inst);
    (failed_checks(&v), out)
}

#[test]
fn a_conforming_bridge_passes() {
    let (failed, out) = check_bridge(Defect::None);
    assert!(failed.is_empty(), "failed {failed:?}\n{out}");
}

#[test]
fn a_bridge_without_watchdog_fails() {
    let (failed, out) = check_bridge(Defect::NoWatchdog);
    for c in [
        "no commands -> COMMAND_TIMEOUT",
        "watchdog engages within its declared time",
        "rejects: NaN torque",
    ] {
        assert!(failed.iter().any(|f| f == c), "{c:?} should fail: {failed:?}\n{out}");
    }
}

#[test]
fn a_bridge_that_applies_malformed_commands_fails() {
    let (failed, out) = check_bridge(Defect::AcceptsEverything);
    for m in [
        "NaN torque",
        "infinite torque",
        "wrong dof",
        "torque beyond dof",
        "answers a future state",
        "answers a state 2 s old",
    ] {
        assert!(
            failed.contains(&format!("rejects: {m}")),
            "rejects: {m} should fail: {failed:?}\n{out}"
        );
    }
    assert!(
        !failed
            .iter()
            .any(|f| f.starts_with("publishes") || f.starts_with("watchdog")),
        "{failed:?}\n{out}"
    );
}

#[test]
fn a_bridge_at_half_its_declared_rate_fails() {
    let (failed, out) = check_bridge(Defect::HalfRate);
    assert!(
        failed.iter().any(|f| f == "publishes at the declared rate"),
        "{failed:?}\n{out}"
    );
}

#[test]
fn a_bridge_that_repeats_sequence_numbers_fails() {
    let (failed, out) = check_bridge(Defect::RepeatsSeq);
    assert_eq!(failed, vec!["sequence numbers".to_string()], "{out}");
}

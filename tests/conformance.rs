//! `armctl conformance` against real plants: plant-sim-node passes; a bridge written in the test
//! (tests/common/fake_bridge.rs), with one deliberate defect at a time, fails exactly the checks
//! its defect breaks (and passes with none, so the failures are the defects', not the harness's).

mod common;
use common::fake_bridge::{link1_info, Defect};
use common::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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

#[test]
fn the_bridge_skeleton_conforms() {
    let inst = instance("conf-skeleton");
    let mut bridge = spawn(SKELETON, &["--instance", &inst, "--duration", "30"]);
    wait_alive(&inst, "plant");
    let (pass, out, _) = conformance(&inst, "conf-skeleton");
    let log = term(&mut bridge);
    assert!(
        pass,
        "bridge-skeleton fails the conformance check:
{out}
bridge log:
{log}"
    );
    assert_no_leftovers(&inst);
}

/// Run the conformance check on the bridge with `defect`; returns the names of failed checks.
fn check_bridge(defect: Defect) -> (Vec<String>, String) {
    let tag = format!("conf-{defect:?}").to_lowercase();
    let inst = instance(&tag);
    let stop = Arc::new(AtomicBool::new(false));
    let h = common::fake_bridge::spawn(inst.clone(), defect, |_| link1_info(), stop.clone());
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
        "dof 0",
        "torque beyond dof",
        "answers a future seq",
        "answers a future stamp",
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

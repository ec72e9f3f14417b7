//! A peer of another wire version is refused at the handshake, with both versions named: the
//! real controller-node and `armctl conformance` against a bridge (tests/common/fake_bridge.rs)
//! that is conforming in every respect but announcing the previous `WIRE_VERSION`.

mod common;
use common::fake_bridge::{link1_info, Defect};
use common::*;
use msgs::{PlantInfo, WIRE_VERSION};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The link1 bridge's announcement as a version-2 peer sends it (PlantInfo's layout is the same
/// in versions 2 and 3, so the controller reads the field it must refuse).
fn previous_version(_t: f64) -> PlantInfo {
    PlantInfo {
        wire_version: WIRE_VERSION - 1,
        ..link1_info()
    }
}

/// Run `f` against the fake bridge announcing `announce` on a fresh instance.
fn with_bridge<R>(tag: &str, announce: fn(f64) -> PlantInfo, f: impl FnOnce(&str) -> R) -> R {
    let inst = instance(tag);
    let stop = Arc::new(AtomicBool::new(false));
    let h = common::fake_bridge::spawn(inst.clone(), Defect::None, announce, stop.clone());
    let r = f(&inst);
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
    assert_no_leftovers(&inst);
    r
}

fn controller(inst: &str, out: &std::path::Path) -> std::process::Output {
    Command::new(CONTROLLER)
        .args([
            "--config",
            scenario("pendulum_slotine_li.toml").to_str().unwrap(),
            "--instance",
            inst,
            "--duration",
            "0.5",
            "--out",
            out.to_str().unwrap(),
            "--peer-timeout",
            "10",
        ])
        .output()
        .unwrap()
}

#[test]
fn the_controller_refuses_a_plant_of_the_previous_wire_version_naming_both() {
    assert_eq!(WIRE_VERSION, 3, "this test is about the step from version 2 to 3");
    let out = out_dir("wire-v2-ctl");
    let o = with_bridge("wire-v2-ctl", previous_version, |inst| controller(inst, &out));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    // The version is the only difference, and the whole line names nothing else.
    let want =
        "controller-node: refusing to control this plant: it announces wire version 2 (this controller speaks 3)";
    assert!(
        String::from_utf8_lossy(&o.stderr).lines().any(|l| l == want),
        "{want:?} not in\n{}",
        text(&o)
    );
    assert!(!out.join("summary.json").exists(), "a refused run left a summary");
}

/// The same bridge announcing this version is controlled: the refusal above is the version's.
#[test]
fn the_same_bridge_at_this_wire_version_is_controlled() {
    let out = out_dir("wire-v3-ctl");
    let o = with_bridge("wire-v3-ctl", |_| link1_info(), |inst| controller(inst, &out));
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    assert!(s.ticks > 0, "{s:?}");
}

#[test]
fn conformance_fails_the_handshake_of_the_previous_wire_version_naming_both() {
    let (pass, out, v) = with_bridge("wire-v2-conf", previous_version, |inst| {
        conformance(inst, "wire-v2-conf")
    });
    assert!(!pass, "a version-2 bridge passed:\n{out}");
    let hs = v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "handshake (PlantInfo)")
        .unwrap_or_else(|| panic!("no handshake check:\n{out}"));
    assert_eq!(hs["pass"], false, "{hs}");
    let detail = hs["detail"].as_str().unwrap();
    assert!(detail.contains("wire_version = 2 (this side speaks 3)"), "{detail}");
}

//! The safe state on an arm under gravity, against the real binaries: a URDF arm's safe action
//! compensates gravity by default (tau = g^(q) - K q'), so a controller that goes safe holds the
//! arm where it is; damping alone lets it fall.

mod common;
use common::*;
use std::process::Command;

/// The Panda at its ready pose under PD + gravity, with joint 4's `safety.q_max` below its start:
/// the first state is rejected and the safe state (never resumed) lasts the whole run.
fn held(tag: &str, action: Option<&str>) -> (f64, records::Summary) {
    let dir = out_dir(&format!("{tag}-cfg"));
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda.urdf");
    let action = action.map_or(String::new(), |a| format!("safe_action = \"{a}\"\n"));
    let text = format!(
        r#"name = "panda_safe_hold"
[run]
duration_s = 1
[arm]
urdf = "{}"
joints = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"]
[plant]
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[controller]
law = "pd_gravity"
kp = 50.0
kd = 5.0
[trajectory]
kind = "hold"
q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[safety]
q_max = [2.8, 1.7, 2.8, -2.5, 2.8, 3.7, 2.8]
resume = "never"
damping = [20.0, 20.0, 20.0, 20.0, 2.0, 2.0, 1.0]
{action}"#,
        urdf.display()
    );
    let cfg = dir.join("hold.toml");
    std::fs::write(&cfg, text).unwrap();
    let (inst, out) = (instance(tag), out_dir(tag));
    let o = Command::new(ARMCTL)
        .args(["run", cfg.to_str().unwrap(), "--instance", &inst, "--out"])
        .args([out.to_str().unwrap(), "--no-monitor", "--lockstep"])
        .output()
        .unwrap();
    // A run that ends in the safe state is a fault (exit 1), with its reason.
    assert_eq!(o.status.code(), Some(1), "{}", text_of(&o));
    let s = read_summary(&out);
    assert_eq!(s.safety.entered_safe, 1, "{:?}", s.fault);
    let (layout, rows) = records::csv::Reader::<records::TraceRow>::read_all(&out.join("trace.csv")).unwrap();
    assert!(layout.dof >= 4, "no q4 column: {layout:?}");
    assert!(rows.len() > 900, "{} rows", rows.len());
    let drift = (rows.last().unwrap().q[3] - rows[0].q[3]).abs();
    assert_no_leftovers(&inst);
    (drift, s)
}

fn text_of(o: &std::process::Output) -> String {
    text(o)
}

#[test]
fn a_urdf_arm_that_goes_safe_is_held_against_gravity() {
    // Default for a URDF arm: gravity_damping. The controller's model is the plant's here, so
    // g^ = g and the arm does not move at all (to rounding).
    let (held_drift, s) = held("safe-hold-gravity", None);
    assert!(held_drift < 1e-6, "joint 4 drifted {held_drift} rad in the safe state");
    assert!(
        s.fault.as_deref().unwrap_or("").contains("safe state"),
        "the reason is named: {:?}",
        s.fault
    );
    // Damping alone cannot hold it: joint 4 sinks (at first g/d = 22/20 ~ 1 rad/s).
    let (fell, _) = held("safe-hold-damping", Some("damping"));
    assert!(fell > 0.1, "damping alone held the arm? drift {fell} rad");
}

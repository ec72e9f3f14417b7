//! Bad input is rejected before anything starts, with the file, line, key and reason, exit 2.

mod common;
use common::*;
use std::process::Command;

fn write(tag: &str, text: &str) -> std::path::PathBuf {
    let p = out_dir(tag).join("bad.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn bad_scenario(tag: &str, from: &str, to: &str) -> std::path::PathBuf {
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    assert!(good.contains(from), "fixture changed: {from}");
    write(tag, &good.replacen(from, to, 1))
}

#[test]
fn every_binary_rejects_a_bad_scenario_with_its_location() {
    let p = bad_scenario("cli-kd", "kd = 20.0", "kd = -20.0");
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("kd = -20.0"))
        .unwrap()
        + 1;
    let inst = instance("cli");
    for (bin, args) in [
        (ARMCTL, vec!["run", p.to_str().unwrap(), "--instance", &inst]),
        (CONTROLLER, vec!["--config", p.to_str().unwrap(), "--instance", &inst]),
        (PLANT, vec!["--config", p.to_str().unwrap(), "--instance", &inst]),
    ] {
        let o = Command::new(bin).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{bin}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&format!("bad.toml:{line}:")), "{bin}: {err}");
        assert!(err.contains("controller.kd") && err.contains("-20"), "{bin}: {err}");
    }
    assert_no_leftovers(&inst);
}

#[test]
fn unknown_key_is_rejected_with_file_and_line() {
    let p = bad_scenario("cli-key", "lambda = 5.0", "lambda = 5.0\nlamda = 5.0");
    let o = Command::new(ARMCTL)
        .args(["check", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:") && err.contains("lamda"), "{err}");
}

#[test]
fn missing_file_and_bad_instance_are_clear_errors() {
    let o = Command::new(ARMCTL)
        .args(["run", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scenario.toml"));
    let o = Command::new(MONITOR).args(["--instance", "a/b"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("invalid instance name"));
}

#[test]
fn shipped_scenarios_validate() {
    let files: Vec<_> = [
        "lewis_slotine_li.toml",
        "lewis_pd.toml",
        "lewis_computed_torque.toml",
        "pendulum_slotine_li.toml",
    ]
    .iter()
    .map(|f| scenario(f))
    .collect();
    let o = Command::new(ARMCTL).arg("check").args(&files).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// `armctl run --plant udp|skeleton`: the same controller against a bridge chain, end to end,
/// with the summary and a clean instance (loose checks: real time on a shared machine).
#[test]
fn run_drives_the_udp_chain_and_the_skeleton_in_place_of_the_simulator() {
    for (plant, scenario_file) in [
        ("udp", "lewis_slotine_li.toml"),
        ("skeleton", "pendulum_slotine_li.toml"),
    ] {
        let tag = format!("run-plant-{plant}");
        let (_, s, o) = armctl_run(
            &tag,
            scenario_file,
            &["--plant", plant, "--duration", "2", "--no-monitor"],
        );
        assert_eq!(s["mode"], "realtime");
        assert_eq!(s["ended_by"], "duration", "{plant}");
        assert!(s["ticks"].as_u64().unwrap() > 1000, "{plant}: {}", s["ticks"]);
        assert_eq!(s["rejected_states"], 0, "{plant}");
        assert_plant_timing_reached(&s);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("shared memory: clean"),
            "{plant}"
        );
    }
}

#[test]
fn run_refuses_a_bridge_chain_in_lockstep_and_the_skeleton_on_another_arm() {
    for (args, want) in [
        (
            vec!["--plant", "udp", "--lockstep"],
            "--plant udp runs in real time only",
        ),
        (vec!["--plant", "skeleton"], "--plant skeleton is a 1 kHz link1 arm"),
    ] {
        let o = Command::new(ARMCTL)
            .args([
                "run",
                scenario("lewis_slotine_li.toml").to_str().unwrap(),
                "--instance",
                &instance("refuse"),
            ])
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

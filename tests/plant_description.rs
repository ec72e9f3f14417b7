//! The plant's description as a file of its own, across processes: plant-sim-node runs from it
//! alone under the controller, a description with the controller's settings is refused, and a
//! scenario that names one gives the same run as the scenario with the plant inline.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const UDP_SIM_DEVICE: &str = env!("CARGO_BIN_EXE_udp-sim-device");

/// `config/lewis_slotine_li.toml` split in two, in `dir`: `lewis.plant.toml` gets `[arm]`,
/// `[plant]`, `[conditions]` and `run.rate_hz` (with `edit` applied to it), `split.toml` the rest
/// and `[plant] description = "lewis.plant.toml"`. Returns (scenario, description).
fn split_lewis(dir: &Path, edit: impl Fn(String) -> String) -> (PathBuf, PathBuf) {
    let text = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let (mut ctl, mut plant) = (String::new(), String::from("[run]\n"));
    let mut table = String::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            table = t.trim_matches(['[', ']']).to_string();
            if table == "run" {
                ctl.push_str(line);
                ctl.push('\n');
                continue;
            }
        }
        let to_plant =
            matches!(table.as_str(), "arm" | "plant" | "conditions") || (table == "run" && t.starts_with("rate_hz"));
        let out = if to_plant { &mut plant } else { &mut ctl };
        out.push_str(line);
        out.push('\n');
    }
    assert!(
        plant.contains("[arm]") && plant.contains("theta = { m1 = 0.8, m2 = 2.3 }"),
        "{plant}"
    );
    assert!(
        !ctl.contains("rate_hz = 1000\n") && ctl.contains("[controller]"),
        "{ctl}"
    );
    let (s, p) = (dir.join("split.toml"), dir.join("lewis.plant.toml"));
    std::fs::write(&p, edit(plant)).unwrap();
    std::fs::write(&s, format!("{ctl}\n[plant]\ndescription = \"lewis.plant.toml\"\n")).unwrap();
    (s, p)
}

fn armctl_run_file(tag: &str, file: &Path, extra: &[&str]) -> (PathBuf, Output) {
    let out = out_dir(tag);
    let inst = instance(tag);
    let o = Command::new(ARMCTL)
        .args([
            "run",
            file.to_str().unwrap(),
            "--instance",
            &inst,
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .unwrap();
    assert_no_leftovers(&inst);
    (out, o)
}

#[test]
fn a_plant_description_alone_drives_plant_sim_node_under_the_controller() {
    let dir = out_dir("pd-alone-files");
    // A heavier second link than lewis_slotine_li's, so the estimates tell which truth the plant
    // simulated: the description's.
    let (split, desc) = split_lewis(&dir, |p| p.replace("m2 = 2.3", "m2 = 3.1"));
    let out = out_dir("pd-alone");
    let inst = instance("pd-alone");
    // No --duration: a lockstep plant from a description runs until the controller's FINAL command.
    let plant = Command::new(PLANT)
        .args(["--plant", desc.to_str().unwrap(), "--instance", &inst, "--lockstep"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            split.to_str().unwrap(),
            "--instance",
            &inst,
            "--lockstep",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let plant_end = plant.wait_with_output().unwrap();
    assert!(ctl.status.success(), "{}", text(&ctl));
    assert!(plant_end.status.success(), "plant: {}", text(&plant_end));
    assert_no_leftovers(&inst);
    let log = String::from_utf8_lossy(&plant_end.stderr);
    assert!(log.contains("m2 = 3.1"), "the plant's log names its truth: {log}");

    let s = read_summary(&out);
    assert_eq!(s.ticks, 10001);
    let tail = s.tracking.tail_max_abs_rad.clone();
    assert!(tail.iter().all(|e| *e < 1e-3), "tail max |q~| = {tail:?} rad");
    let (fin, truth) = (s.estimates.final_.clone(), s.estimates.truth.clone());
    assert_eq!(truth, vec![0.8, 3.1]);
    for k in 0..2 {
        assert!(
            (fin[k] - truth[k]).abs() < 0.05 * truth[k],
            "theta^ = {fin:?}, true {truth:?}"
        );
    }
}

#[test]
fn a_plant_description_with_the_controllers_settings_is_refused() {
    let dir = out_dir("pd-refused");
    let (split, desc) = split_lewis(&dir, |p| format!("{p}\n[controller]\nlaw = \"pd_gravity\"\nkp = 100\n"));
    let line = std::fs::read_to_string(&desc)
        .unwrap()
        .lines()
        .position(|l| l == "[controller]")
        .unwrap()
        + 1;
    let want = format!("{}:{line}:1: controller: ", desc.display());
    let inst = instance("pd-refused");
    let runs = [
        Command::new(PLANT)
            .args(["--plant", desc.to_str().unwrap(), "--instance", &inst, "--lockstep"])
            .output()
            .unwrap(),
        Command::new(UDP_SIM_DEVICE)
            .args([
                "--plant",
                desc.to_str().unwrap(),
                "--listen",
                "127.0.0.1:0",
                "--bridge",
                "127.0.0.1:9",
            ])
            .output()
            .unwrap(),
        armctl_run_file("pd-refused-run", &split, &["--lockstep"]).1,
    ];
    for o in runs {
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&want) && err.contains("belongs in the scenario"),
            "want {want:?}\n{}",
            text(&o)
        );
    }
    // --config and --plant are one input: both, or neither, is a usage error.
    for args in [
        vec!["--plant", desc.to_str().unwrap(), "--config", split.to_str().unwrap()],
        vec![],
    ] {
        let o = Command::new(PLANT)
            .args(&args)
            .args(["--instance", &inst])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    }
    assert_no_leftovers(&inst);
}

/// A plant started on a scenario whose controller gain is bad (`kd = -20`, which the controller
/// refuses) reads only the plant's part: it starts, and in lockstep without a controller ends
/// with its peer timeout (a runtime fault, exit 1), not with bad input.
#[test]
fn a_plant_never_parses_the_controllers_gains() {
    let dir = out_dir("pd-gains");
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let bad = dir.join("bad_kd.toml");
    std::fs::write(&bad, good.replacen("kd = 20.0", "kd = -20.0", 1)).unwrap();
    let inst = instance("pd-gains");
    let ctl = Command::new(CONTROLLER)
        .args(["--config", bad.to_str().unwrap(), "--instance", &inst, "--lockstep"])
        .output()
        .unwrap();
    assert_eq!(ctl.status.code(), Some(2), "{}", text(&ctl));
    let plant = Command::new(PLANT)
        .args([
            "--config",
            bad.to_str().unwrap(),
            "--instance",
            &inst,
            "--lockstep",
            "--peer-timeout",
            "0.5",
        ])
        .output()
        .unwrap();
    assert_eq!(plant.status.code(), Some(1), "{}", text(&plant));
    assert!(
        String::from_utf8_lossy(&plant.stderr).contains("no controller answered state 0"),
        "{}",
        text(&plant)
    );
    assert_no_leftovers(&inst);
}

#[test]
fn a_scenario_naming_a_description_gives_the_same_trace_as_the_inline_one() {
    let dir = out_dir("pd-same-files");
    let (split, _) = split_lewis(&dir, |p| p);
    let args = ["--lockstep", "--duration", "3", "--no-monitor"];
    let (a, oa) = armctl_run_file("pd-same-inline", &scenario("lewis_slotine_li.toml"), &args);
    let (b, ob) = armctl_run_file("pd-same-split", &split, &args);
    assert!(oa.status.success(), "{}", text(&oa));
    assert!(ob.status.success(), "{}", text(&ob));
    let (sa, sb) = (read_summary(&a), read_summary(&b));
    assert_eq!(
        (&sa.ended_by, &sb.ended_by),
        (&"end_of_run".into(), &"end_of_run".into())
    );
    let read = |d: &Path| std::fs::read(d.join("trace.csv")).unwrap();
    let (ta, tb) = (read(&a), read(&b));
    assert_eq!(
        String::from_utf8_lossy(&ta).lines().count(),
        3002,
        "header and 3001 ticks"
    );
    assert!(ta == tb, "the split scenario's trace differs from the inline one's");
    assert_eq!(sa.estimates, sb.estimates);
    // armctl run gave plant-sim-node the description, and the controller the scenario.
    let log = String::from_utf8_lossy(&ob.stderr);
    let plant_up = log
        .lines()
        .find(|l| l.contains("plant up"))
        .unwrap_or_else(|| panic!("{log}"));
    assert!(
        plant_up.contains(&format!("from={}", dir.join("lewis.plant.toml").display())),
        "{plant_up}"
    );
}

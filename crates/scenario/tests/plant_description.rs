//! The plant's description in a file of its own: a scenario that names it is the same scenario
//! as the inline one, a plant reads it without the controller's settings, and each file's errors
//! are located in that file.

use scenario::{load, load_plant, load_plant_of_scenario, ConfigError, Scenario};
use std::path::{Path, PathBuf};

/// The plant's part: arm, truth, watchdog, conditions (noise and a parameter change), rate.
const PLANT: &str = r#"name = "lewis"
description = "the Lewis arm, heavier second link at t = 1 s"

[run]
rate_hz = 500

[arm]
model = "lewis"
a1 = 1.0
a2 = 1.2
gravity = 9.8

[plant]
theta = { m1 = 0.8, m2 = 2.3 }
q0 = [0.1, 0.0]
substeps = 4
torque_limit = [300.0, 200.0]
command_timeout_ms = 10
watchdog = "damping"

[conditions]
seed = 7
noise_q_std = 1e-4
parameter_change = { at_s = 1.0, theta = { m2 = 3.0 } }
"#;

/// The controller's part.
const CONTROLLER: &str = r#"
[controller]
law = "slotine_li"
theta_scale = 0.5
kd = 20.0
lambda = 5.0
gamma = 10.0

[trajectory]
kind = "sinusoid"
amplitude = [1.0, 1.0]
omega_rad_s = [1.0, 1.0]

[safety]
tau_max = 250.0
"#;

/// The scenario naming the description (line 5: `description = ...`).
const SPLIT: &str = r#"name = "split"
[run]
duration_s = 2
[plant]
description = "lewis.plant.toml"
"#;

/// A fresh directory for one test's files.
fn dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plant-description-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The description and the scenario naming it, written to `d`; returns the scenario's path.
fn write_split(d: &Path, plant: &str, scenario: &str) -> PathBuf {
    std::fs::write(d.join("lewis.plant.toml"), plant).unwrap();
    let s = d.join("split.toml");
    std::fs::write(&s, format!("{scenario}{CONTROLLER}")).unwrap();
    s
}

/// The same scenario with the plant inline: the description's tables, the run's duration added.
fn write_inline(d: &Path) -> PathBuf {
    let text = PLANT
        .replace("name = \"lewis\"", "name = \"split\"")
        .replace("rate_hz = 500", "rate_hz = 500\nduration_s = 2");
    let f = d.join("inline.toml");
    std::fs::write(&f, format!("{text}{CONTROLLER}")).unwrap();
    f
}

fn err(r: Result<impl std::fmt::Debug, ConfigError>) -> ConfigError {
    r.expect_err("must be refused")
}

/// Every part a run is built from, for comparing two scenarios read differently.
fn parts(s: &Scenario) -> impl PartialEq + std::fmt::Debug + '_ {
    (
        (&s.name, s.rate_hz, s.duration_s, s.status_rate_hz),
        (&s.arm, &s.plant, &s.conditions),
        (&s.controller, &s.trajectory, &s.safety, &s.realtime),
    )
}

#[test]
fn a_scenario_naming_a_description_is_the_inline_scenario() {
    let d = dir("same");
    let split = load(&write_split(&d, PLANT, SPLIT)).unwrap_or_else(|e| panic!("{e}"));
    let inline = load(&write_inline(&d)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(parts(&split), parts(&inline));
    // The description's values arrived (not defaults): rate, geometry, truth, watchdog,
    // conditions, and theta_scale applied to the description's truth.
    assert_eq!(split.rate_hz, 500.0);
    assert_eq!(
        split.arm,
        scenario::ArmSpec::Lewis {
            a1: 1.0,
            a2: 1.2,
            gravity: 9.8
        }
    );
    assert_eq!(split.plant.torque_limit, vec![300.0, 200.0]);
    assert_eq!(split.plant.watchdog, scenario::WatchdogAction::Damping);
    assert_eq!(split.conditions.parameter_change, Some((1.0, vec![0.8, 3.0])));
    assert_eq!(split.controller.theta, vec![0.4, 1.15]);
    assert_eq!(split.plant_file.as_deref(), Some(d.join("lewis.plant.toml").as_path()));
    assert_eq!(inline.plant_file, None);

    // What a plant reads: the description itself, or the plant's part of either scenario.
    let desc = load_plant(&d.join("lewis.plant.toml")).unwrap();
    assert_eq!((desc.name.as_str(), desc.duration_s), ("lewis", None));
    for p in [
        load_plant_of_scenario(&d.join("split.toml")),
        load_plant_of_scenario(&write_inline(&d)),
    ] {
        let p = p.unwrap();
        assert_eq!(
            (&p.arm, &p.plant, &p.conditions, p.rate_hz),
            (&desc.arm, &desc.plant, &desc.conditions, 500.0)
        );
        assert_eq!(p.duration_s, Some(2.0));
    }
    assert_eq!(
        inline.plant_description(),
        load_plant_of_scenario(&write_inline(&d)).unwrap()
    );
}

#[test]
fn a_plant_description_refuses_what_belongs_in_the_scenario() {
    let d = dir("refuse");
    let f = d.join("arm.plant.toml");
    // (appended text, key, line of the key in the file)
    let base_lines = PLANT.lines().count();
    let cases = [
        (
            "[controller]\nlaw = \"pd_gravity\"\nkp = 100\n",
            "controller",
            base_lines + 1,
        ),
        ("[trajectory]\nkind = \"hold\"\n", "trajectory", base_lines + 1),
        ("[safety]\ntau_max = 10\n", "safety", base_lines + 1),
        ("[realtime]\nclock = \"plant\"\n", "realtime", base_lines + 1),
    ];
    for (extra, key, line) in cases {
        std::fs::write(&f, format!("{PLANT}{extra}")).unwrap();
        let e = err(load_plant(&f));
        assert_eq!(
            (e.key.as_str(), e.line, e.file.as_path()),
            (key, line, f.as_path()),
            "{e}"
        );
        assert!(e.reason.contains("belongs in the scenario"), "{e}");
        assert!(
            e.to_string().starts_with(&format!("{}:{line}:1: {key}: ", f.display())),
            "{e}"
        );
    }
    for (key, text) in [
        (
            "run.duration_s",
            PLANT.replace("rate_hz = 500", "rate_hz = 500\nduration_s = 3"),
        ),
        (
            "run.status_rate_hz",
            PLANT.replace("rate_hz = 500", "rate_hz = 500\nstatus_rate_hz = 5"),
        ),
    ] {
        std::fs::write(&f, text).unwrap();
        let e = err(load_plant(&f));
        assert_eq!((e.key.as_str(), e.line), (key, 6), "{e}");
        assert!(e.reason.contains("belongs in the scenario"), "{e}");
    }
    std::fs::write(&f, PLANT.replace("substeps = 4", "description = \"other.plant.toml\"")).unwrap();
    let e = err(load_plant(&f));
    assert_eq!((e.key.as_str(), e.line), ("plant.description", 16), "{e}");
    // Any other unknown key is the usual unknown field.
    std::fs::write(&f, PLANT.replace("substeps = 4", "substep = 4")).unwrap();
    let e = err(load_plant(&f));
    assert_eq!((e.key.as_str(), e.line), ("plant.substep", 16), "{e}");
    assert!(e.reason.contains("unknown field"), "{e}");
}

#[test]
fn a_scenario_naming_a_description_has_no_plant_of_its_own() {
    let d = dir("own");
    let cases = [
        ("[arm]\nmodel = \"lewis\"\n", "arm", 6),
        ("[conditions]\nseed = 2\n", "conditions", 6),
    ];
    for (extra, key, line) in cases {
        let s = write_split(&d, PLANT, &format!("{SPLIT}{extra}"));
        let e = err(load(&s));
        assert_eq!(
            (e.key.as_str(), e.line, e.file.as_path()),
            (key, line, s.as_path()),
            "{e}"
        );
        assert!(e.reason.contains("lewis.plant.toml"), "{e}");
    }
    let s = write_split(
        &d,
        PLANT,
        &SPLIT.replace("description =", "q0 = [0.0, 0.0]\ndescription ="),
    );
    let e = err(load(&s));
    assert_eq!((e.key.as_str(), e.line), ("plant.q0", 5), "{e}");
    let s = write_split(
        &d,
        PLANT,
        &SPLIT.replace("duration_s = 2", "duration_s = 2\nrate_hz = 500"),
    );
    let e = err(load(&s));
    assert_eq!((e.key.as_str(), e.line), ("run.rate_hz", 4), "{e}");
    // The controller's keys are still checked against the described plant.
    let s = write_split(&d, PLANT, SPLIT);
    std::fs::write(
        &s,
        format!(
            "{SPLIT}{}",
            CONTROLLER.replace("lambda = 5.0", "lambda = [5.0, 5.0, 5.0]")
        ),
    )
    .unwrap();
    let e = err(load(&s));
    assert_eq!(
        (e.key.as_str(), e.file.as_path()),
        ("controller.lambda", s.as_path()),
        "{e}"
    );
}

#[test]
fn each_files_errors_are_located_in_that_file() {
    let d = dir("located");
    // In the description: its own file, line and key.
    let s = write_split(&d, &PLANT.replace("m2 = 2.3", "m3 = 2.3"), SPLIT);
    let e = err(load(&s));
    assert_eq!(e.file, d.join("lewis.plant.toml"), "{e}");
    assert_eq!((e.key.as_str(), e.line), ("plant.theta.m3", 14), "{e}");
    // A description that cannot be read: at the scenario's key that names it.
    let s = write_split(&d, PLANT, &SPLIT.replace("lewis.plant.toml", "nope.plant.toml"));
    let e = err(load(&s));
    assert_eq!(
        (e.file.as_path(), e.key.as_str(), e.line),
        (s.as_path(), "plant.description", 5),
        "{e}"
    );
    assert!(e.reason.contains("cannot read plant description"), "{e}");
    // A URDF is relative to the description that names it (the shipped Panda pair).
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/experiments/panda");
    let split = load(&config.join("panda_slotine_li_split.toml")).unwrap_or_else(|e| panic!("{e}"));
    let inline = load(&config.join("panda_slotine_li.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(split.dof(), 7);
    assert_eq!(
        (
            &split.arm,
            &split.plant,
            &split.conditions,
            &split.controller,
            &split.trajectory,
            &split.safety
        ),
        (
            &inline.arm,
            &inline.plant,
            &inline.conditions,
            &inline.controller,
            &inline.trajectory,
            &inline.safety
        )
    );
}

#[test]
fn a_plant_never_parses_the_controllers_settings() {
    let d = dir("gains");
    let inline = write_inline(&d);
    let text = std::fs::read_to_string(&inline).unwrap();
    for bad in [
        text.replace("kd = 20.0", "kd = -1.0"),
        text.replace("kd = 20.0", "kdd = 20.0"),
    ] {
        std::fs::write(&inline, &bad).unwrap();
        let e = err(load(&inline));
        assert!(e.key.starts_with("controller.kd"), "{e}");
        let p = load_plant_of_scenario(&inline).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.plant.theta, vec![0.8, 2.3]);
    }
    // But its own part is checked, in the scenario.
    std::fs::write(&inline, text.replace("substeps = 4", "substeps = 0")).unwrap();
    let e = err(load_plant_of_scenario(&inline));
    assert_eq!((e.key.as_str(), e.line), ("plant.substeps", 17), "{e}");
    // A description given as a scenario is named as one.
    std::fs::write(d.join("lewis.plant.toml"), PLANT).unwrap();
    let e = err(load(&d.join("lewis.plant.toml")));
    assert!(e.reason.contains("this file is a plant description"), "{e}");
}

//! `armctl sweep` end to end, with the real binary: the grid, its outputs, physics that can
//! fail (a bigger K_D tracks better; seeds matter only when there is noise) and bad input.

mod common;
use common::*;
use std::path::Path;
use std::process::{Command, Output};

/// `armctl sweep SCENARIO ARGS --out <fresh dir>`; returns the directory and the output.
fn sweep(tag: &str, scenario_file: &str, args: &[&str]) -> (std::path::PathBuf, Output) {
    // The child's runtime directory (registry) is the test's own; the engine names its
    // instances after the sweep process's pid, so tests never share one.
    private_runtime_dir();
    let out = out_dir(tag);
    let o = Command::new(ARMCTL)
        .arg("sweep")
        .arg(scenario(scenario_file))
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("armctl runs");
    (out, o)
}

/// sweep.csv as a header and rows of fields (the tests' values have no quoted commas except
/// arrays, which these tests do not vary).
fn csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(str::to_owned).collect::<Vec<_>>());
    let head = lines.next().unwrap();
    (head, lines.collect())
}

fn col(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {head:?}"))
}

fn toml_f64(t: &toml::Table, table: &str, key: &str) -> f64 {
    let v = &t[table][key];
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap()
}

#[test]
fn a_2x2_grid_with_2_seeds_keeps_8_runs_whose_scenarios_match_the_table_and_more_kd_tracks_better() {
    let (out, o) = sweep(
        "sweep-grid",
        "lewis_slotine_li.toml",
        &[
            "--vary",
            "controller.kd=5,40",
            "--vary",
            "controller.lambda=2:5:2",
            "--vary",
            "conditions.noise_q_std=1e-4",
            "--seeds",
            "2",
            "--duration",
            "2",
            "--jobs",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let (head, rows) = csv(&out);
    assert_eq!(rows.len(), 8, "{head:?}");
    let (point, seed, kd, lambda) = (
        col(&head, "point"),
        col(&head, "seed"),
        col(&head, "controller.kd"),
        col(&head, "controller.lambda"),
    );
    let (tail, ticks, fault) = (col(&head, "tail_max"), col(&head, "ticks"), col(&head, "fault"));
    let mut summaries = 0;
    for r in &rows {
        let dir = out.join("runs").join(&r[point]).join(format!("seed-{}", r[seed]));
        // The kept scenario is the one that ran: its values are the row's.
        let kept: toml::Table = std::fs::read_to_string(dir.join("scenario.toml"))
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(toml_f64(&kept, "controller", "kd"), r[kd].parse::<f64>().unwrap());
        assert_eq!(
            toml_f64(&kept, "controller", "lambda"),
            r[lambda].parse::<f64>().unwrap()
        );
        assert_eq!(kept["conditions"]["seed"].as_integer().unwrap().to_string(), r[seed]);
        assert_eq!(toml_f64(&kept, "run", "duration_s"), 2.0);
        let s = read_summary(&dir);
        summaries += 1;
        assert_eq!(s.ticks.to_string(), r[ticks]);
        assert_eq!(s.fault, None);
        assert!(r[fault].is_empty());
        let max = s.tracking.tail_max_abs_rad.iter().copied().fold(0.0, f64::max);
        assert_eq!(max, r[tail].parse::<f64>().unwrap());
        // No --trace: summaries only.
        assert!(!dir.join("trace.csv").exists());
    }
    assert_eq!(summaries, 8);
    // The seeds are 1 and 2; each (kd, lambda) pair appears once per seed.
    let mut seen: Vec<(String, String, String)> = rows
        .iter()
        .map(|r| (r[kd].clone(), r[lambda].clone(), r[seed].clone()))
        .collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 8);
    // Physics: for every lambda and seed, K_D = 40 holds the tail error below K_D = 5's.
    for r in rows.iter().filter(|r| r[kd] == "5") {
        let stiff = rows
            .iter()
            .find(|q| q[kd] == "40" && q[lambda] == r[lambda] && q[seed] == r[seed])
            .unwrap();
        let (soft, hard): (f64, f64) = (r[tail].parse().unwrap(), stiff[tail].parse().unwrap());
        assert!(
            hard < soft,
            "kd 40 tail {hard} not below kd 5 tail {soft} (lambda {})",
            r[lambda]
        );
    }
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("| p003 |") && md.contains("Best point"), "{md}");
    let svg = std::fs::read_to_string(out.join("vs-controller-kd.svg")).unwrap();
    assert!(
        svg.contains("<circle") && svg.contains("controller.lambda=2"),
        "one series per lambda"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 8);
    assert_eq!(json["points"].as_array().unwrap().len(), 4);
    assert!(String::from_utf8_lossy(&o.stdout).contains("sweep.md"));
}

#[test]
fn seeds_change_the_result_with_noise_on_and_not_with_it_off() {
    let (out, o) = sweep(
        "sweep-seeds",
        "lewis_pd.toml",
        &[
            "--vary",
            "conditions.noise_q_std=0,1e-3",
            "--seeds",
            "2",
            "--duration",
            "1",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let (head, rows) = csv(&out);
    assert_eq!(rows.len(), 4);
    let (noise, seed, rms) = (
        col(&head, "conditions.noise_q_std"),
        col(&head, "seed"),
        col(&head, "rms"),
    );
    let by = |n: &str, s: &str| -> f64 {
        rows.iter().find(|r| r[noise] == n && r[seed] == s).unwrap()[rms]
            .parse()
            .unwrap()
    };
    assert_eq!(by("0", "1"), by("0", "2"), "no noise: the seed draws nothing");
    assert_ne!(by("0.001", "1"), by("0.001", "2"), "noise: another seed, another run");
    // Seeds alone, no grid: one point over three seeds, no figure.
    let (out, o) = sweep(
        "sweep-seeds-only",
        "lewis_pd.toml",
        &["--seeds", "3", "--duration", "0.5"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let (head, rows) = csv(&out);
    let seed = col(&head, "seed");
    assert_eq!(
        rows.iter().map(|r| r[seed].as_str()).collect::<Vec<_>>(),
        ["1", "2", "3"]
    );
    assert!(std::fs::read_dir(&out)
        .unwrap()
        .all(|e| e.unwrap().path().extension().is_none_or(|x| x != "svg")));
}

#[test]
fn an_unknown_key_is_bad_input_naming_the_key_and_nothing_runs() {
    let (out, o) = sweep(
        "sweep-unknown",
        "lewis_pd.toml",
        &["--vary", "controller.kp=50,100", "--vary", "controller.kdd=1,2"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("controller.kdd") && err.contains("unknown field"), "{err}");
    assert!(!out.join("runs").exists(), "validated before anything ran");
}

#[test]
fn a_negative_gain_is_bad_input_with_the_loaders_reason() {
    let (out, o) = sweep("sweep-negative", "lewis_pd.toml", &["--vary", "controller.kd=20,-5"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    // The argument, the key, the value and why.
    assert!(
        err.contains("controller.kd=20,-5") && err.contains("controller.kd = -5"),
        "{err}"
    );
    assert!(
        err.contains("> 0") || err.contains("positive") || err.contains(">= 0"),
        "{err}"
    );
    assert!(!out.join("runs").exists());
    // A bad range is refused by the VALUES parser, also exit 2.
    let (_, o) = sweep(
        "sweep-badrange",
        "lewis_pd.toml",
        &["--vary", "controller.kd=0:10:3:log"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("geometric"), "{}", text(&o));
}

#[test]
fn a_faulted_run_is_reported_failed_the_others_run_and_the_exit_code_is_1() {
    // The adaptive estimates from 0 toward (0.8, 2.3) leave a norm bound of 0.5: that run
    // ends latched in the safe state (a fault); with 100 it runs clean.
    let (out, o) = sweep(
        "sweep-fault",
        "lewis_slotine_li.toml",
        &["--vary", "safety.estimate_norm_max=0.5,100", "--duration", "1"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let (head, rows) = csv(&out);
    let (bound, fault) = (col(&head, "safety.estimate_norm_max"), col(&head, "fault"));
    let fault_of = |v: &str| rows.iter().find(|r| r[bound] == v).unwrap()[fault].clone();
    assert!(fault_of("0.5").contains("safe state"), "{rows:?}");
    assert!(fault_of("100").is_empty(), "{rows:?}");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("## Failed runs") && md.contains("p000 seed"), "{md}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("1 ok, 1 failed"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_plant_description_key_is_reached_by_writing_the_description_into_the_scenario() {
    // panda_slotine_li_split.toml names panda.plant.toml, which holds [plant] torque_limit.
    let (out, o) = sweep(
        "sweep-split",
        "experiments/panda/panda_slotine_li_split.toml",
        &["--vary", "plant.torque_limit=5,200", "--duration", "0.2"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let (head, rows) = csv(&out);
    let (limit, peak, point, seed) = (
        col(&head, "plant.torque_limit"),
        col(&head, "tau_peak"),
        col(&head, "point"),
        col(&head, "seed"),
    );
    let peak_of = |v: &str| -> f64 { rows.iter().find(|r| r[limit] == v).unwrap()[peak].parse().unwrap() };
    // The limit binds at 5 N m and not at 200 (the unclipped peak is above 5).
    assert!(peak_of("5") <= 5.0 + 1e-9, "{rows:?}");
    assert!(peak_of("200") > 5.0, "{rows:?}");
    let r = &rows[0];
    let kept = std::fs::read_to_string(
        out.join("runs")
            .join(&r[point])
            .join(format!("seed-{}", r[seed]))
            .join("scenario.toml"),
    )
    .unwrap();
    let kept: toml::Table = kept.parse().unwrap();
    assert!(kept["plant"].get("description").is_none());
    assert!(kept["arm"]["urdf"].as_str().unwrap().ends_with("robots/panda.urdf"));
}

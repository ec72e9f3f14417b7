//! `armctl replay`, `armctl export` and `armctl compare` on recordings that `armctl run
//! --record` made, cross-process with the real binaries.

mod common;

use common::{armctl_run, instance, out_dir, scenario, text, ARMCTL};
use msgs::{JointState, TorqueCommand};
use recording::Wire;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A 1 s lockstep run of Slotine-Li on the Lewis arm, recorded by `armctl run --record`, and
/// its recording.
fn recorded_run(tag: &str) -> (PathBuf, PathBuf) {
    let (dir, _, o) = armctl_run(
        tag,
        "lewis_slotine_li.toml",
        &["--lockstep", "--duration", "1", "--no-monitor", "--record"],
    );
    let mcap = dir.join("run.mcap");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(", lost 0)"),
        "the recorder lost messages: a bit-identical replay needs every state\n{}",
        text(&o)
    );
    (dir, mcap)
}

/// The joint names a recording's `names` record holds.
fn joint_names(mcap: &Path) -> Vec<String> {
    let rec = recording::read(mcap).unwrap();
    serde_json::from_str(rec.meta("names", "joints").expect("a names record")).unwrap()
}

fn replay(tag: &str, mcap: &Path, extra: &[&str]) -> (std::process::Output, serde_json::Value, PathBuf) {
    let out = out_dir(&format!("{tag}-replay"));
    let rt = out_dir(&format!("{tag}-rt"));
    let o = Command::new(ARMCTL)
        .args([
            "replay",
            mcap.to_str().unwrap(),
            "--instance",
            &instance(tag),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .output()
        .unwrap();
    let v = std::fs::read_to_string(out.join("replay.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (o, v, out)
}

#[test]
fn a_recorded_lockstep_run_replays_bit_identically() {
    let (_, mcap) = recorded_run("replay-same");
    let (o, v, out) = replay("replay-same", &mcap, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(v["verdict"], "identical", "{v:#}");
    assert_eq!(v["states"], 1001);
    assert_eq!(v["compared"], 1001);
    assert_eq!(v["identical"], 1001);
    assert_eq!(v["renumbered_states"], 0);
    assert_eq!(v["max_abs_diff_nm"], 0.0);
    // The replayed controller's own run: a full run directory.
    assert!(out.join("controller/trace.csv").is_file() && out.join("diff.csv").is_file());
}

#[test]
fn a_recorder_attached_to_an_instance_without_its_scenario_makes_a_file_that_replays_on_its_own() {
    // `armctl record` started by hand before a run, told only the instance: it takes the
    // scenario from the registry entry the run's controller writes, so the file replays alone.
    let tag = "replay-attached";
    let (inst, rt, dir) = (instance(tag), out_dir(&format!("{tag}-rt")), out_dir(tag));
    let mcap = dir.join("attached.mcap");
    let rec = Command::new(ARMCTL)
        .args(["record", "--instance", &inst, "--out", mcap.to_str().unwrap()])
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The recorder creates its file once it has subscribed.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !mcap.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "the recorder made no file in 30 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let run = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ])
        .args(["--lockstep", "--duration", "1", "--no-monitor", "--out"])
        .arg(dir.join("run"))
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    // It ends by itself once the controller reported FINISHED.
    let r = rec.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", text(&r));
    assert!(String::from_utf8_lossy(&r.stdout).contains("lost 0 "), "{}", text(&r));
    let file = recording::read(&mcap).unwrap();
    assert!(file.complete);
    assert!(
        file.meta("scenario", "text")
            .is_some_and(|t| t == std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap()),
        "the scenario's text is not in the file"
    );
    let (o, v, _) = replay(tag, &mcap, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(v["verdict"], "identical", "{v:#}");
    assert_eq!(v["compared"], 1001);
}

#[test]
fn a_changed_gain_shows_as_a_per_joint_difference_with_its_place() {
    let (_, mcap) = recorded_run("replay-kd");
    let (o, v, _) = replay("replay-kd", &mcap, &["--law-override", "kd=25.0"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(v["verdict"], "differs", "{v:#}");
    let joints = v["per_joint"].as_array().unwrap();
    assert_eq!(joints.len(), 2);
    for j in joints {
        // tau = Y theta^ - K_D s: a 25 % larger K_D changes the torque by 5 |s|, non-zero
        // wherever s is (s(0) = q~' + Lambda q~ = -(q_d'(0) + Lambda q_d(0)) != 0).
        assert!(j["max_abs_diff_nm"].as_f64().unwrap() > 1e-3, "{j}");
        assert!(j["at_state_seq"].as_u64().unwrap() <= 1000, "{j}");
    }
    // At the first state theta^ = 0, so tau = -K_D s(0): the difference there is exactly
    // (25 - 20) |s(0)| with s(0) = (-(1 + 0), -(0 + 5)) for q_d = (sin t, cos t), Lambda = 5.
    let f = &v["first_difference"];
    assert_eq!(f["state_seq"], 0, "{f}");
    let rec: Vec<f64> = serde_json::from_value(f["tau_recorded"].clone()).unwrap();
    let rep: Vec<f64> = serde_json::from_value(f["tau_replayed"].clone()).unwrap();
    for (j, s0) in [1.0, 5.0].iter().enumerate() {
        assert!((rec[j] - 20.0 * s0).abs() < 1e-9, "{rec:?}");
        assert!((rep[j] - 25.0 * s0).abs() < 1e-9, "{rep:?}");
    }
    // Within a tolerance larger than that difference the replay passes.
    let max = v["max_abs_diff_nm"].as_f64().unwrap();
    let (o, v, _) = replay(
        "replay-kd-tol",
        &mcap,
        &["--law-override", "kd=25.0", "--tolerance", &(2.0 * max).to_string()],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(v["verdict"], "within_tolerance");
}

#[test]
fn bad_input_to_replay_exits_2_with_the_reason() {
    let dir = out_dir("replay-bad");
    let not_mcap = dir.join("x.mcap");
    std::fs::write(&not_mcap, "not an mcap file").unwrap();
    let (o, _, _) = replay("replay-bad", &not_mcap, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.mcap"), "{}", text(&o));
    let (_, mcap) = recorded_run("replay-bad2");
    for (args, says) in [
        (&["--law-override", "kd"][..], "KEY=VALUE"),
        (&["--law-override", "no_such_key=1"][..], "no_such_key"),
        (
            &["--scenario", scenario("pendulum_slotine_li.toml").to_str().unwrap()][..],
            "does not fit",
        ),
    ] {
        let (o, _, _) = replay("replay-bad2", &mcap, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(says),
            "{args:?}: {}",
            text(&o)
        );
    }
}

#[test]
fn export_writes_csvs_whose_rows_are_the_recorded_messages() {
    let (_, mcap) = recorded_run("export");
    let dir = out_dir("export-csv");
    let o = Command::new(ARMCTL)
        .args(["export", mcap.to_str().unwrap(), "--csv", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let rec = recording::read(&mcap).unwrap();
    let read = |f: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let t = std::fs::read_to_string(dir.join(f)).unwrap();
        let mut l = t.lines();
        let h = l.next().unwrap().split(',').map(String::from).collect();
        (h, l.map(|r| r.split(',').map(String::from).collect()).collect())
    };
    let (h, rows) = read("joint_state.csv");
    let states: Vec<JointState> = rec
        .of("joint_state")
        .filter_map(|m| match m.wire {
            Wire::JointState(j) => Some(j),
            _ => None,
        })
        .collect();
    assert_eq!(rows.len(), states.len());
    // Named columns: the joints of the names record.
    let names = joint_names(&mcap);
    // A named joint's column is `<prefix>_<name>`; a generic one (`q1`) keeps trace.csv's `<prefix>1`.
    let column = |prefix: &str, j: usize| {
        if names[j] == format!("q{}", j + 1) {
            format!("{prefix}{}", j + 1)
        } else {
            format!("{prefix}_{}", names[j])
        }
    };
    let qc = h
        .iter()
        .position(|c| *c == column("q", 1))
        .unwrap_or_else(|| panic!("{h:?}"));
    for (r, s) in rows.iter().zip(&states) {
        assert_eq!(r[1].parse::<u64>().unwrap(), s.seq);
        assert_eq!(r[qc].parse::<f64>().unwrap().to_bits(), s.q[1].to_bits());
    }
    let (h, rows) = read("torque_command.csv");
    let cmds: Vec<TorqueCommand> = rec
        .of("torque_command")
        .filter_map(|m| match m.wire {
            Wire::TorqueCommand(c) => Some(c),
            _ => None,
        })
        .collect();
    assert_eq!(rows.len(), cmds.len());
    let tc = h.iter().position(|c| *c == column("tau", 0)).unwrap();
    for (r, c) in rows.iter().zip(&cmds) {
        assert_eq!(r[tc].parse::<f64>().unwrap().to_bits(), c.tau[0].to_bits());
    }
    // trace.csv at the status rate: q_des = q - q~ gives back the run's own q_des.
    let (h, rows) = read("trace.csv");
    assert_eq!(rows.len(), rec.of("controller_status").count());
    assert!(
        h.contains(&"q_des2".to_string()) && h.contains(&"theta_m1".to_string()),
        "{h:?}"
    );
    let (_, plant_info) = read("plant_info.csv");
    // Every announcement (at start, then every 20 states), each the Lewis arm's.
    assert_eq!(plant_info.len(), rec.of("plant_info").count());
    assert!(plant_info.len() > 1 && plant_info.iter().all(|r| r[4] == "lewis"));
    let s = records::RunSummary::read(&dir.join("summary.json")).unwrap();
    assert_eq!(s.controller(), "slotine_li");
    assert_eq!(s.mode(), "lockstep");
    assert_eq!(s.estimates().names, ["m1", "m2"]);
}

#[test]
fn compare_reads_a_run_directory_and_a_recording() {
    let (dir, mcap) = recorded_run("cmp-inputs");
    let out = out_dir("cmp-inputs-report");
    let o = Command::new(ARMCTL)
        .args([
            "compare",
            dir.to_str().unwrap(),
            mcap.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{report:#}");
    // The run directory is taken as it is (not re-run): its tail error is its summary's.
    let own = common::read_summary(&dir);
    assert_eq!(
        runs[0]["tracking"]["tail_max_abs_rad"],
        serde_json::json!(own.tracking.tail_max_abs_rad)
    );
    // The recording's rows are a subset of the run's ticks: its peak torque is at most the run's.
    let peak = |r: &serde_json::Value, j: usize| r["torque"]["peak_nm"][j].as_f64().unwrap();
    for j in 0..2 {
        assert!(
            peak(&runs[1], j) <= peak(&runs[0], j) && peak(&runs[1], j) > 0.0,
            "{report:#}"
        );
    }
    assert!(out.join("tracking_error.svg").is_file());
}

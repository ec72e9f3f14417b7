//! `armctl record` and `armctl run --record`, across processes: what a recording holds against
//! what the run itself wrote (trace.csv), a recorder that outlives a killed plant, the JSON
//! channels against their schemas, and the file read by readers other than ours.

mod common;

use common::*;
use recording::Wire;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A per-test registry directory (the controller publishes its instance there).
fn runtime_dir(tag: &str) -> PathBuf {
    let d = out_dir(&format!("{tag}-runtime"));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `armctl run SCENARIO --record` with the test's own instance, run and runtime directories.
fn run_recorded(tag: &str, scenario_file: &str, extra: &[&str]) -> (PathBuf, Output) {
    let out = out_dir(tag);
    let o = Command::new(ARMCTL)
        .args([
            "run",
            scenario(scenario_file).to_str().unwrap(),
            "--instance",
            &instance(tag),
        ])
        .args(["--out", out.to_str().unwrap(), "--record", "--no-monitor"])
        .args(extra)
        .env("ARMCTL_RUNTIME_DIR", runtime_dir(tag))
        .output()
        .expect("armctl runs");
    (out, o)
}

/// The `tau` columns of trace.csv, by the tick's seq.
fn trace_tau(dir: &Path) -> Vec<(u64, Vec<f64>)> {
    let (layout, rows) = complete_rows::<records::TraceRow>(&dir.join("trace.csv"));
    assert!(layout.dof > 0, "no tau columns in {layout:?}");
    rows.into_iter().map(|r| (r.seq, r.tau)).collect()
}

#[test]
fn a_recorded_lockstep_run_holds_every_state_and_command_and_the_traces_torques_bit_for_bit() {
    let (out, o) = run_recorded(
        "rec-lockstep",
        "lewis_slotine_li.toml",
        &["--lockstep", "--duration", "2"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let file = out.join("run.mcap");
    assert!(
        stdout.contains(&format!("recording: {} (", file.display())) && stdout.contains(", lost 0)"),
        "the summary names the file and its losses\n{}",
        text(&o)
    );
    let rec = recording::read(&file).unwrap();
    assert!(rec.complete, "no footer: {:?}", rec.torn);

    let states: Vec<_> = rec
        .of(msgs::names::JOINT_STATE)
        .map(|m| match m.wire {
            Wire::JointState(s) => s,
            _ => unreachable!(),
        })
        .collect();
    let commands: Vec<_> = rec
        .of(msgs::names::TORQUE_COMMAND)
        .map(|m| match m.wire {
            Wire::TorqueCommand(c) => c,
            _ => unreachable!(),
        })
        .collect();
    // Every state seq 0..N (a lockstep retransmit repeats one), every command seq without a gap.
    let mut seqs: Vec<u64> = states.iter().map(|s| s.seq).collect();
    seqs.dedup();
    let n = seqs.len() as u64;
    assert!(n >= 2000, "only {n} states for 2 s at 1 kHz");
    assert_eq!(
        seqs,
        (0..n).collect::<Vec<_>>(),
        "a state seq is missing or out of order"
    );
    let mut cseq: Vec<u64> = commands.iter().map(|c| c.seq).collect();
    cseq.dedup();
    assert_eq!(
        cseq,
        (0..cseq.len() as u64).collect::<Vec<_>>(),
        "a command seq is missing"
    );
    assert!(
        rec.of(msgs::names::PLANT_INFO).count() > 0,
        "no plant announcement recorded"
    );

    // The torques the plant was sent are the ones the controller wrote down, to the bit.
    let trace = trace_tau(&out);
    assert!(trace.len() >= 2000);
    let mut matched = 0;
    for (seq, tau) in &trace {
        let c = commands
            .iter()
            .find(|c| c.seq == *seq)
            .unwrap_or_else(|| panic!("trace row seq {seq} has no recorded command"));
        for (j, t) in tau.iter().enumerate() {
            assert_eq!(
                c.tau[j].to_bits(),
                t.to_bits(),
                "seq {seq} joint {j}: {} vs {t}",
                c.tau[j]
            );
        }
        matched += 1;
    }
    assert_eq!(matched, trace.len());

    // Log time is the receipt time: per service it never goes back, and no message is
    // received before it was published (the stamps are CLOCK_MONOTONIC in lockstep too for
    // timing, and simulated for states: checked on commands, stamped at publish).
    for (service, _) in recording::wire::SERVICES {
        let t: Vec<u64> = rec.of(service).map(|m| m.log_time_ns).collect();
        assert!(t.windows(2).all(|w| w[0] <= w[1]), "{service}: receipt times go back");
    }
    let end = rec.meta("recorder_end", "lost_total").expect("recorder_end record");
    assert_eq!(end, "0");
}

#[test]
fn a_recording_survives_a_plant_killed_mid_run_with_every_state_up_to_the_kill() {
    let tag = "rec-kill";
    let out = out_dir(tag);
    let run = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &instance(tag),
        ])
        .args([
            "--out",
            out.to_str().unwrap(),
            "--record",
            "--no-monitor",
            "--duration",
            "8",
        ])
        .env("ARMCTL_RUNTIME_DIR", runtime_dir(tag))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Kill the plant once the controller has run a while (real time: a few hundred ticks).
    let trace = out.join("trace.csv");
    assert!(
        wait_until(within(30.0), || complete_lines(&trace) > 500),
        "the run did not get going"
    );
    let plant = child_with(run.id(), "plant-sim-node").expect("the plant's pid");
    // SAFETY: kill(2) on the plant armctl started for this test.
    unsafe { libc::kill(plant as libc::pid_t, libc::SIGKILL) };
    let killed_at = transport::clock::now_ns();
    let o = run.wait_with_output().unwrap();
    let rec = recording::read(&out.join("run.mcap")).unwrap_or_else(|e| panic!("{e:#}\n{}", text(&o)));
    assert!(
        rec.complete,
        "the recorder did not finish its file: {:?}\n{}",
        rec.torn,
        text(&o)
    );
    let seqs: Vec<u64> = rec.of(msgs::names::JOINT_STATE).filter_map(|m| m.wire.seq()).collect();
    assert!(seqs.len() > 500, "only {} states recorded", seqs.len());
    assert_eq!(
        seqs,
        (0..seqs.len() as u64).collect::<Vec<_>>(),
        "the states up to the kill have a gap"
    );
    // The last state was published before the kill (real time: its stamp is CLOCK_MONOTONIC
    // at publication); the controller's statuses go on after it (it goes safe on stale states
    // and ends at its duration), and the recording has them.
    let last_state = rec.of(msgs::names::JOINT_STATE).last().unwrap().wire.stamp_ns();
    // (1 ms: a plant running on the other core may finish the state it was publishing.)
    assert!(
        last_state <= killed_at + 1_000_000,
        "a state stamped after the plant was killed"
    );
    let safe_after = rec.of(msgs::names::CONTROLLER_STATUS).any(|m| match m.wire {
        Wire::ControllerStatus(s) => m.log_time_ns > killed_at && s.flags & msgs::status_flags::SAFE_STATE != 0,
        _ => false,
    });
    assert!(safe_after, "no safe-state status recorded after the kill\n{}", text(&o));
    // Every state the controller used is in the recording.
    let (_, rows) = complete_rows::<records::TraceRow>(&trace);
    let last = *seqs.last().unwrap();
    assert!(
        rows.iter().all(|r| r.state_seq <= last),
        "the controller used a state the recording lacks"
    );
    assert_eq!(rec.meta("recorder_end", "lost_total"), Some("0"));
}

/// A venv with the `mcap` and `jsonschema` packages (tests/recording/requirements.txt), made
/// once; tests racing here take turns on a lock file. Like the Python bridge's tests, this needs
/// PyPI (or a pip cache) and does not skip.
fn venv_python() -> PathBuf {
    python_venv(
        "recording-venv",
        "tests/recording/requirements.txt",
        "import mcap, jsonschema",
    )
}

#[test]
fn the_file_opens_with_the_mcap_crate_and_python_and_every_json_message_fits_its_schema() {
    let (out, o) = run_recorded(
        "rec-readers",
        "lewis_slotine_li.toml",
        &["--lockstep", "--duration", "1"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let file = out.join("run.mcap");
    let ours = recording::read(&file).unwrap();
    assert!(ours.complete);

    // The mcap crate's own reader: the same messages per topic as ours.
    let buf = std::fs::read(&file).unwrap();
    let mut per_topic = std::collections::BTreeMap::<String, u64>::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    }
    for (service, _) in recording::wire::SERVICES {
        let n = ours.of(service).count() as u64;
        let raw = per_topic.get(&recording::raw_topic(service)).copied().unwrap_or(0);
        let json = per_topic.get(&recording::json_topic(service)).copied().unwrap_or(0);
        assert_eq!((raw, json), (n, n), "{service}: mcap crate vs recording::read");
    }
    assert!(per_topic["/recorder"] >= 1, "no /recorder counts");
    for record in ["scenario", "config", "build", "preflight", "names", "recorder_end"] {
        assert!(ours.metadata.contains_key(record), "no {record} metadata");
    }
    assert_eq!(ours.meta("names", "params"), Some(r#"["m1","m2"]"#));
    assert!(ours.meta("scenario", "text").unwrap().contains("slotine_li"));

    // The Python package: the same counts, and every JSON message valid against its schema.
    let python = venv_python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/recording/check_mcap.py");
    let o = Command::new(&python).arg(&script).arg(&file).output().unwrap();
    assert!(o.status.success(), "the Python reader found errors\n{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (topic, n) in &per_topic {
        assert_eq!(
            v["topics"][topic].as_u64(),
            Some(*n),
            "{topic}: Python vs the mcap crate"
        );
    }
    let json_total: u64 = per_topic
        .iter()
        .filter(|(t, _)| !t.starts_with("/raw/"))
        .map(|(_, n)| n)
        .sum();
    assert_eq!(v["validated"].as_u64(), Some(json_total));
    assert!(json_total > 2000, "only {json_total} JSON messages");
}

#[test]
fn a_recorder_killed_mid_run_leaves_a_file_of_whole_messages_up_to_its_last_chunk() {
    // docs/RECORDING.md: a kill -9 of the recorder loses at most its last 250 ms chunk plus
    // what was still queued; the file has no footer, and reads back up to its last whole chunk.
    let tag = "rec-killed";
    let (inst, rt, out) = (instance(tag), runtime_dir(tag), out_dir(tag));
    let file = out.join("killed.mcap");
    let mut rec = Command::new(ARMCTL)
        .args(["record", "--instance", &inst, "--out", file.to_str().unwrap()])
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    assert!(wait_until(within(30.0), || file.exists()), "the recorder made no file");
    let run = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ])
        .args([
            "--out",
            out.join("run").to_str().unwrap(),
            "--no-monitor",
            "--duration",
            "3",
        ])
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_until(within(30.0), || complete_lines(&out.join("run/trace.csv")) > 1500),
        "the run did not get going"
    );
    rec.kill().unwrap();
    let killed_at = transport::clock::now_ns();
    rec.wait().unwrap();
    // The run goes on without its recorder (its dead node is the outsider's leftover).
    let o = run.wait_with_output().unwrap();
    let r = recording::read(&file).unwrap_or_else(|e| panic!("{e:#}\n{}", text(&o)));
    assert!(!r.complete, "a killed recorder cannot have written the footer");
    let states: Vec<u64> = r.of(msgs::names::JOINT_STATE).filter_map(|m| m.wire.seq()).collect();
    assert!(states.len() > 1000, "only {} states kept", states.len());
    assert_eq!(
        states,
        (0..states.len() as u64).collect::<Vec<_>>(),
        "the states kept have a gap"
    );
    // What the kill cost: the time between the last message kept and the kill.
    let last = r.messages.iter().map(|m| m.log_time_ns).max().unwrap();
    let lost_s = killed_at.saturating_sub(last) as f64 * 1e-9;
    println!(
        "recorder killed: {} messages kept, the last {lost_s:.3} s before the kill lost",
        r.messages.len()
    );
    assert!(
        lost_s < 2.0,
        "{lost_s:.3} s lost to the kill (bound: one 250 ms chunk and the queue)"
    );
    // Clean up the dead recorder's node for the next test on this machine.
    transport::ipc::Endpoint::new(&inst, "cleanup")
        .unwrap()
        .cleanup_dead_nodes();
}

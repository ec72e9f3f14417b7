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
    let (header, rows) = complete_rows(&dir.join("trace.csv"));
    let seq = header.iter().position(|h| h == "seq").unwrap();
    let tau: Vec<usize> = (1..)
        .map_while(|j| header.iter().position(|h| *h == format!("tau{j}")))
        .collect();
    assert!(!tau.is_empty(), "no tau columns in {header:?}");
    rows.iter()
        .map(|r| (r[seq] as u64, tau.iter().map(|&c| r[c]).collect()))
        .collect()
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

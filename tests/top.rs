//! `armctl top` across processes: headless frames of a real run it attached to before the run
//! started, of an instance that never runs, and of a recording; no terminal and no headless flag
//! is bad input.

mod common;
use common::*;
use msgs::{status_flags, ControllerStatus, LoopTiming};
use recording::{Msg, Wire};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};

/// Every test of this binary uses the same private registry directory.
/// The frames of a headless run's stdout.
fn frames(stdout: &str) -> Vec<&str> {
    stdout.split("--- frame ").skip(1).collect()
}

/// `ticks N` in a frame's header.
fn ticks(frame: &str) -> Option<u64> {
    let rest = &frame[frame.find("| ticks ")? + 8..];
    rest.split_whitespace().next()?.parse().ok()
}

#[test]
fn headless_top_attached_before_a_realtime_run_shows_the_law_and_ticks_then_the_end() {
    private_runtime_dir();
    let tag = "top-live";
    let inst = instance(tag);
    // 60 frames at 10 Hz: it waits for the run, sees it and outlives it. Its frames go to a
    // file: a pipe nobody reads before the end would block it.
    let dir = out_dir(tag);
    let frames_file = dir.join("top.txt");
    let top = Command::new(ARMCTL)
        .args([
            "top",
            "--instance",
            &inst,
            "--headless-frames",
            "60",
            "--size",
            "120x40",
        ])
        .stdout(std::fs::File::create(&frames_file).unwrap())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The run starts once top has drawn its first frame (waiting for a controller), so that
    // frame is before the run whatever the machine's load.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !std::fs::read_to_string(&frames_file).is_ok_and(|t| t.contains("--- frame 2")) {
        assert!(std::time::Instant::now() < deadline, "top drew no frame in 30 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // The run must succeed with nothing of the instance left in shared memory: top detached
    // when the run finished.
    let run = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ])
        .args(["--out", dir.to_str().unwrap(), "--duration", "2", "--no-monitor"])
        .output()
        .unwrap();
    let o = top.wait_with_output().unwrap();
    let out = std::fs::read_to_string(&frames_file).unwrap();
    assert!(run.status.success(), "{}\ntop:\n{out}", text(&run));
    assert!(o.status.success(), "{}", text(&o));
    let summary = read_summary(&dir);
    let fr = frames(&out);
    assert_eq!(fr.len(), 60, "{out}");
    assert!(fr[0].contains("not running (no controller yet); waiting"), "{}", fr[0]);
    let live: Vec<&&str> = fr.iter().filter(|f| f.contains(": attached")).collect();
    let seen = live
        .iter()
        .find(|f| f.contains("law slotine_li") && ticks(f).is_some_and(|t| t > 0))
        .unwrap_or_else(|| panic!("no attached frame with the law and ticks > 0:\n{out}"));
    assert!(ticks(seen).unwrap() <= summary.ticks, "{seen}");
    assert!(
        seen.contains("lateness") && seen.contains("plant: lewis 2 DOF"),
        "{seen}"
    );
    let last = fr.last().unwrap();
    assert!(
        last.contains("run finished at t=") && last.contains("(finished)"),
        "{last}"
    );
}

#[test]
fn headless_top_on_an_instance_that_never_runs_says_so_and_exits_cleanly() {
    private_runtime_dir();
    let inst = instance("top-none");
    let o = Command::new(ARMCTL)
        .args(["top", "--instance", &inst, "--headless-frames", "3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(frames(&out).len(), 3, "{out}");
    assert!(
        out.contains(&format!(
            "local instance {inst}: not running (no controller yet); waiting"
        )),
        "{out}"
    );
    assert_no_leftovers(&inst);
}

#[test]
fn without_a_terminal_or_the_headless_flag_top_is_bad_input() {
    private_runtime_dir();
    let o = Command::new(ARMCTL)
        .args(["top", "--instance", &instance("top-tty")])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("stdout is not a terminal"),
        "{}",
        text(&o)
    );
}

#[test]
fn top_plays_a_recording_with_its_names_and_rejects_a_file_that_is_not_one() {
    private_runtime_dir();
    let dir = out_dir("top-file");
    let path = dir.join("run.mcap");
    let mut w = recording::Writer::create(&path).unwrap();
    let names: BTreeMap<String, String> = [
        ("joints", r#"["hip", "knee"]"#),
        ("params", r#"["m1", "m2"]"#),
        ("truth", "[0.8, 2.3]"),
        ("task", "[]"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    w.metadata("names", names).unwrap();
    for k in 0..=50u64 {
        let t = k as f64 * 0.02;
        let mut s = ControllerStatus {
            seq: k,
            stamp_ns: (t * 1e9) as u64 + 1,
            t,
            law_id: arm_core::law::LawId::SlotineLi as u32,
            dof: 2,
            n_estimates: 2,
            flags: status_flags::LOCKSTEP,
            ..Default::default()
        };
        s.theta_hat[..2].copy_from_slice(&[0.75, 2.25]);
        s.q_err[..2].copy_from_slice(&[1e-3, -2e-3]);
        let lt = LoopTiming {
            seq: k,
            stamp_ns: s.stamp_ns,
            period_ns: 1_000_000,
            ticks: 20 * k + 1,
            lockstep: 1,
            ..Default::default()
        };
        for wire in [Wire::ControllerStatus(s), Wire::LoopTiming(lt)] {
            w.write_raw(&Msg { log_time_ns: k, wire }).unwrap();
        }
    }
    w.finish().unwrap();
    // At x1000 the first frame (100 ms of wall time) has played the whole second.
    let o = Command::new(ARMCTL)
        .args([
            "top",
            path.to_str().unwrap(),
            "--headless-frames",
            "2",
            "--speed",
            "1000",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let last = frames(&out).pop().unwrap_or_default();
    for want in [
        "hip",
        "knee",
        "(lockstep)",
        "ticks 1001",
        "end of recording",
        "t = 1.000 s",
    ] {
        assert!(last.contains(want), "{want:?} not in\n{last}");
    }
    let m1 = last
        .lines()
        .find(|l| l.contains("│m1 "))
        .unwrap_or_else(|| panic!("{last}"));
    assert!(
        m1.contains("0.7500") && m1.contains("0.8000") && m1.contains("-0.0500"),
        "{m1}"
    );
    // Not a recording: bad input, with the file named.
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, b"not an mcap file").unwrap();
    let o = Command::new(ARMCTL)
        .args(["top", bad.to_str().unwrap(), "--headless-frames", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.mcap"), "{}", text(&o));
}

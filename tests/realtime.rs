//! Real-time smoke test: a few seconds at 1 kHz with separate processes. It checks that the
//! processes run, exchange data, report timing and exit cleanly; it asserts no timing figure
//! (this machine is shared and stalls).

mod common;
use common::*;
use records::TraceRow;

#[test]
fn realtime_run_exchanges_data_reports_timing_and_exits_cleanly() {
    let (out, s, o) = armctl_run("rt", "lewis_slotine_li.toml", &["--duration", "3"]);
    assert_eq!(s.mode, "realtime");
    assert_eq!(s.ended_by, "duration");
    let ticks = s.ticks;
    assert!(ticks > 0, "no tick ran");
    let tm = &s.timing;
    for (k, t) in [
        ("lateness_us", &tm.lateness_us),
        ("compute_us", &tm.compute_us),
        ("state_age_us", &tm.state_age_us),
    ] {
        assert_eq!(t.count, ticks, "{k}: {t:?}");
        for (p, x) in [("p50", t.p50), ("p99", t.p99), ("p999", t.p999), ("max", t.max)] {
            assert!(x.is_finite() && x >= 0.0, "{k}.{p} = {x}");
        }
        assert!(t.p50 <= t.max, "{k}: {t:?}");
    }
    // Torques answered states: the arm moved and the estimates changed.
    assert!(estimates_moved(&out.join("trace.csv")), "estimates never moved");
    assert!(s.preflight.policy.starts_with("SCHED_"), "{:?}", s.preflight);
    let lines = std::fs::read_to_string(out.join("trace.csv")).unwrap().lines().count() as u64;
    assert_eq!(lines, ticks + 1 - s.trace_records_dropped);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("wake-up lateness us"), "{stdout}");
    // The plant's own view arrived, and missed periods are classified.
    assert_plant_timing_reached(&s);
    let st = s
        .stalls
        .as_ref()
        .expect("a real-time run classifies its missed periods");
    assert_eq!(
        st.missed_in_machine_stalls + st.missed_overruns,
        s.missed_ticks,
        "{st:?}"
    );
}

/// The loop clocked by the plant's samples, with the hybrid wait on both nodes: each tick is
/// woken by a new state, so no tick reuses one (outside the safe state), and the loop ticks on
/// (nearly) every state the plant published while it ran.
#[test]
fn plant_clocked_loop_ticks_once_per_state_published() {
    let (out, s, _) = armctl_run(
        "rt-plant",
        "lewis_slotine_li.toml",
        &["--duration", "2", "--clock", "plant", "--wait", "hybrid"],
    );
    assert_eq!(s.clock, "plant");
    assert_eq!(s.wait, "hybrid");
    let ticks = s.ticks;
    let safe_ticks = s.safety.safe_ticks;
    assert_eq!(s.stale_ticks, 0, "a plant-clocked tick found no new state");
    let (_, rows) = complete_rows::<TraceRow>(&out.join("trace.csv"));
    assert_eq!(rows.len() as u64, ticks - s.trace_records_dropped);
    let repeats = rows.windows(2).filter(|w| w[1].state_seq == w[0].state_seq).count() as u64;
    assert!(
        repeats <= safe_ticks,
        "{repeats} ticks reused a state ({safe_ticks} safe ticks)"
    );
    // The states the plant published while the controller ran, from the first to the last it
    // used: the loop ticked on each, except those it counted as missed (late samples).
    let published = rows.last().unwrap().state_seq - rows[0].state_seq + 1;
    let missed = s.missed_ticks;
    eprintln!("plant clock: {ticks} ticks on {published} states published, {missed} missed, {repeats} repeats");
    assert!(ticks <= published + safe_ticks, "{ticks} ticks on {published} states");
    assert!(
        ticks as f64 >= 0.8 * published as f64,
        "{ticks} ticks on {published} states: the plant did not pace the loop"
    );
    assert!(estimates_moved(&out.join("trace.csv")), "estimates never moved");
}

/// Ctrl-C (SIGINT) to armctl stops every process cleanly: the controller still writes its
/// summary and trace, nothing is left in shared memory.
#[test]
fn sigint_stops_the_run_cleanly_and_keeps_the_recording() {
    use std::process::{Command, Stdio};
    let out = out_dir("sigint");
    let inst = instance("sigint");
    let child = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ])
        .args(["--out", out.to_str().unwrap(), "--duration", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the controller is demonstrably running (its status service exists).
    let t0 = std::time::Instant::now();
    // The controller's iceoryx2 node is alive (a service alone could have been made by the monitor).
    let controller_up = || {
        transport::ipc::leftovers(&inst)
            .unwrap()
            .nodes
            .iter()
            .any(|n| n.starts_with(&format!("{inst}/controller ")) && n.ends_with("(alive)"))
    };
    while !controller_up() {
        assert!(t0.elapsed().as_secs() < 30, "run did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    assert_eq!(s.ended_by, "signal");
    let ticks = s.ticks;
    assert!(ticks > 0 && s.duration_s < 60.0, "{s:?}");
    let rows = std::fs::read_to_string(out.join("trace.csv")).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, ticks - s.trace_records_dropped, "trace lost records");
    assert_no_leftovers(&inst);
}

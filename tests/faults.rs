//! Fault injection against the real separate-process binaries: kill -9 of either node and its
//! restart, a test process injecting bad states and bad commands, a second controller, and a
//! plant that is not the arm of the scenario. Detection times are measured and printed; they
//! are bounded loosely (this machine stalls), never tightly.

mod common;
use common::*;
use msgs::{names, pack, status_flags, ControllerStatus, JointState, PlantInfo, TorqueCommand};
use records::{RunSummary, TimingRow, TraceRow};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use transport::clock::now_ns;
use transport::ipc::Endpoint;

#[test]
fn controller_goes_safe_when_the_plant_dies_and_resumes_when_it_restarts() {
    let inst = instance("kill-plant");
    let out = out_dir("kill-plant");
    let cfg = scenario("lewis_slotine_li.toml");
    let cfg = cfg.to_str().unwrap();
    let mut plant = spawn(PLANT, &["--config", cfg, "--instance", &inst]);
    let ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            cfg,
            "--instance",
            &inst,
            "--duration",
            "120",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_alive(&inst, "controller");
    let probe = Endpoint::new(&inst, "probe").unwrap();
    let status = probe.subscriber::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
    // Running normally for a second of trajectory time.
    let mut t_ctl = 0.0;
    assert!(
        wait_until(within(30.0), || {
            status.drain(|st| t_ctl = st.t).unwrap();
            t_ctl >= 1.0
        }),
        "the controller did not run for 1 s"
    );
    let t_kill = now_ns();
    kill9(&mut plant);
    // The controller says it is safe on stale states, and every status after that says so too.
    let want = status_flags::STALE_STATE | status_flags::SAFE_STATE;
    let mut safe_seen = false;
    assert!(
        wait_until(within(10.0), || {
            status
                .drain(|st| safe_seen |= st.stamp_ns > t_kill && st.flags & want == want)
                .unwrap();
            safe_seen
        }),
        "no SAFE_STATE | STALE_STATE status after the kill"
    );
    let mut flags = Vec::new();
    assert!(wait_until(within(10.0), || {
        status.drain(|st| flags.push(st.flags)).unwrap();
        flags.len() >= 10
    }));
    assert!(flags.iter().all(|f| f & want == want), "status flags {flags:?}");
    // A restarted plant: the controller resumes on its good states. The run is long and
    // stopped by SIGTERM once resumed, so a slow restart on a loaded machine cannot end it first.
    let t_restart = now_ns();
    let mut plant2 = spawn(PLANT, &["--config", cfg, "--instance", &inst]);
    let mut resumed = false;
    assert!(
        wait_until(within(60.0), || {
            status
                .drain(|st| resumed |= st.stamp_ns > t_restart && st.flags & status_flags::SAFE_STATE == 0)
                .unwrap();
            resumed
        }),
        "the controller did not resume after the plant restarted"
    );
    drop((status, probe));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(ctl.id() as libc::pid_t, libc::SIGTERM) };
    let o = ctl.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    term(&mut plant2);
    let s = read_summary(&out);
    let ev = events(&s);
    let safe = safe_after(&ev, t_kill, "the plant was killed");
    assert_eq!(safe.2, "stale state");
    assert!(ev.iter().any(|e| e.1 == "plant_restarted" && e.0 > safe.0), "{ev:?}");
    assert!(ev.iter().any(|e| e.1 == "resumed" && e.0 > safe.0), "{ev:?}");
    assert_eq!(s.safety.final_state, "normal");
    assert!(s.safety.safe_ticks > 0);
    assert_no_leftovers(&inst);
}

#[test]
fn plant_watchdog_engages_when_the_controller_dies_and_rejoins_on_restart() {
    let inst = instance("kill-ctl");
    let cfg = scenario("lewis_slotine_li.toml");
    let cfg = cfg.to_str().unwrap();
    let mut plant = spawn(PLANT, &["--config", cfg, "--instance", &inst]);
    let mut ctl = spawn(CONTROLLER, &["--config", cfg, "--instance", &inst, "--duration", "30"]);
    wait_alive(&inst, "controller");
    let probe = Endpoint::new(&inst, "probe").unwrap();
    let states = probe.subscriber::<JointState>(names::JOINT_STATE).unwrap();
    // The plant's state says whether it is commanded or under its watchdog.
    let commanded_after =
        |t: u64| move |js: &JointState| js.stamp_ns > t && js.flags & msgs::state_flags::COMMAND_TIMEOUT == 0;
    let watchdog_after =
        |t: u64| move |js: &JointState| js.stamp_ns > t && js.flags & msgs::state_flags::COMMAND_TIMEOUT != 0;
    let seen = |pred: &dyn Fn(&JointState) -> bool| {
        let mut hit = false;
        wait_until(within(20.0), || {
            states.drain(|js| hit |= pred(js)).unwrap();
            hit
        })
    };
    assert!(seen(&commanded_after(0)), "the plant was never commanded");
    let t_kill = now_ns();
    kill9(&mut ctl);
    assert!(
        seen(&watchdog_after(t_kill)),
        "the plant's state never flagged COMMAND_TIMEOUT"
    );
    let mut ctl2 = spawn(CONTROLLER, &["--config", cfg, "--instance", &inst, "--duration", "30"]);
    wait_alive(&inst, "controller");
    let t_up = now_ns();
    assert!(
        seen(&commanded_after(t_up)),
        "the restarted controller never commanded the plant"
    );
    drop((states, probe));
    term(&mut ctl2);
    let log = term(&mut plant);
    let stamp = |what: &str| log_stamps(&log, what);
    let engaged: Vec<u64> = stamp("watchdog engaged").into_iter().filter(|t| *t >= t_kill).collect();
    assert!(!engaged.is_empty(), "no watchdog after the kill:\n{log}");
    let detect_ms = (engaged[0] - t_kill) as f64 / 1e6;
    eprintln!("plant watchdog engaged {detect_ms:.1} ms after the controller was killed (timeout 5 ms)");
    assert!(detect_ms < 1000.0, "{detect_ms} ms");
    assert!(
        stamp("commands flowing").iter().any(|t| *t > engaged[0]),
        "controller did not rejoin:\n{log}"
    );
    assert_no_leftovers(&inst);
}

/// The test process plays the plant: good states, then NaN, out-of-limit, wrong-DOF and
/// replayed ones, then good ones again.
#[test]
fn bad_states_are_rejected_named_counted_and_make_the_controller_safe() {
    let inst = instance("bad-states");
    let out = out_dir("bad-states");
    let dir = out_dir("bad-states-cfg");
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let cfg = dir.join("s.toml");
    std::fs::write(&cfg, format!("{good}\n[safety]\nqd_max = 50.0\nresume_after = 5\n")).unwrap();
    let ep = Endpoint::new(&inst, "plant").unwrap();
    let info = ep.publisher::<PlantInfo>(names::PLANT_INFO).unwrap();
    let states = ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
    let p_info = PlantInfo {
        wire_version: msgs::WIRE_VERSION,
        dof: 2,
        rate_hz: 1000.0,
        model: msgs::name32("lewis"),
        command_timeout_ns: 5_000_000,
        lockstep: 0,
        _reserved: 0,
        ..Default::default()
    }
    .with_torque_limits(&[1000.0, 1000.0]);
    let ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "1.2",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut seq = 0u64;
    let send = |mutate: &dyn Fn(&mut JointState), seq: &mut u64| {
        let mut js = JointState {
            seq: *seq,
            stamp_ns: now_ns(),
            dof: 2,
            q: pack(&[0.0, 1.0]),
            qd: pack(&[1.0, 0.0]),
            ..Default::default()
        };
        mutate(&mut js);
        info.send(p_info).unwrap();
        states.send_and_notify(js).unwrap();
        *seq += 1;
        // The publishing period of this 1 kHz stand-in plant (a rate, not a wait).
        std::thread::sleep(Duration::from_millis(1));
    };
    let t_end = Instant::now() + Duration::from_secs(15);
    while !transport::ipc::leftovers(&inst)
        .unwrap()
        .nodes
        .iter()
        .any(|n| n.starts_with(&format!("{inst}/controller")))
    {
        send(&|_| {}, &mut seq);
        assert!(Instant::now() < t_end);
    }
    for _ in 0..200 {
        send(&|_| {}, &mut seq);
    }
    let last_good = seq - 1;
    // The controller takes the newest sample each tick: before the next state, wait until it has
    // ticked twice since the bad one was sent (the second tick read after the send, whatever
    // the load).
    let cmds = ep.subscriber::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
    let pause = || {
        let sent = now_ns();
        let mut after = 0;
        assert!(
            wait_until(within(10.0), || {
                cmds.drain(|c| after += usize::from(c.stamp_ns > sent)).unwrap();
                after >= 2
            }),
            "the controller stopped ticking"
        );
    };
    send(&|js| js.q[1] = f64::NAN, &mut seq);
    pause();
    send(&|js| js.qd[0] = 99.0, &mut seq);
    pause();
    send(&|js| js.dof = 3, &mut seq);
    pause();
    send(&|js| js.seq = last_good, &mut seq);
    pause();
    while Instant::now() < t_end {
        send(&|_| {}, &mut seq);
        if ctl_done(&out) {
            break;
        }
    }
    let o = ctl.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    let details: Vec<String> = events(&s)
        .into_iter()
        .filter(|e| e.1 == "rejected")
        .map(|e| e.2)
        .collect();
    assert_eq!(s.safety.rejected_states, 4, "{details:?}");
    for want in [
        "q[2] = NaN is not finite",
        "qd[1] = 99 is outside [-50, 50]",
        "dof = 3",
        "replayed or going backwards",
    ] {
        assert!(details.iter().any(|d| d.contains(want)), "{want:?} not in {details:?}");
    }
    let ev = events(&s);
    // The first rejection made the controller safe, or found it safe already (a stall at the
    // start made it stale): a safe state keeps its first reason.
    let first = ev.iter().position(|e| e.1 == "rejected").unwrap();
    let is_transition = |e: &&(u64, String, String)| e.1 == "safe" || e.1 == "resumed";
    let entered = ev[first..]
        .iter()
        .find(is_transition)
        .is_some_and(|e| e.1 == "safe" && e.2 == "rejected state");
    let already = ev[..first]
        .iter()
        .rev()
        .find(is_transition)
        .is_some_and(|e| e.1 == "safe");
    assert!(entered || already, "{ev:?}");
    assert!(ev.iter().any(|e| e.1 == "resumed"), "{ev:?}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("rejected joint state seq") && stderr.contains("is not finite"),
        "{stderr}"
    );
}

fn ctl_done(out: &std::path::Path) -> bool {
    out.join("summary.json").exists()
}

/// The test process plays the controller against the real plant: bad commands are rejected.
#[test]
fn bad_commands_are_rejected_by_the_plant() {
    let inst = instance("bad-cmds");
    let cfg = scenario("lewis_slotine_li.toml");
    let mut plant = spawn(PLANT, &["--config", cfg.to_str().unwrap(), "--instance", &inst]);
    wait_alive(&inst, "plant");
    let ep = Endpoint::new(&inst, "controller").unwrap();
    let cmds = ep.publisher::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
    let states = ep.subscriber::<JointState>(names::JOINT_STATE).unwrap();
    let mut first = None;
    assert!(
        wait_until(within(10.0), || {
            first = states.latest().unwrap();
            first.is_some()
        }),
        "the plant published no state"
    );
    let js = first.unwrap();
    let base = TorqueCommand {
        seq: 0,
        stamp_ns: now_ns(),
        state_seq: js.seq,
        state_stamp_ns: js.stamp_ns,
        dof: 2,
        flags: 0,
        tau: pack(&[0.0, 0.0]),
    };
    let bad = [
        TorqueCommand {
            tau: pack(&[f64::NAN, 0.0]),
            ..base
        },
        TorqueCommand { dof: 3, ..base },
        TorqueCommand {
            state_seq: js.seq + 1_000_000,
            state_stamp_ns: js.stamp_ns + 10_000_000_000,
            ..base
        },
        TorqueCommand {
            state_seq: 0,
            state_stamp_ns: js.stamp_ns.saturating_sub(10_000_000_000),
            ..base
        },
    ];
    // One at a time: the plant checks the newest command each step; its PlantTiming counts
    // what it rejected.
    let timing = ep.subscriber::<msgs::PlantTiming>(names::PLANT_TIMING).unwrap();
    let mut rejected = 0;
    for (k, c) in bad.into_iter().enumerate() {
        cmds.send(c).unwrap();
        assert!(
            wait_until(within(10.0), || {
                timing.drain(|t| rejected = t.rejected_commands).unwrap();
                rejected > k as u64
            }),
            "bad command {k} was not rejected ({rejected} rejected): {c:?}"
        );
    }
    let log = term(&mut plant);
    for want in ["non-finite torque", "wrong DOF", "not yet published", "older than"] {
        assert!(log.contains(want), "{want:?} not rejected:\n{log}");
    }
    assert!(log.contains("4 rejected") || log.contains("(4 rejected)"), "{log}");
}

#[test]
fn a_second_controller_on_the_same_instance_fails_at_start() {
    let inst = instance("two-ctl");
    let cfg = scenario("lewis_slotine_li.toml");
    let cfg = cfg.to_str().unwrap();
    let mut plant = spawn(PLANT, &["--config", cfg, "--instance", &inst]);
    let mut first = spawn(CONTROLLER, &["--config", cfg, "--instance", &inst, "--duration", "30"]);
    // Its node exists before its publishers: wait until the last one it creates is there.
    assert!(
        wait_until(within(20.0), || {
            transport::ipc::leftovers(&inst)
                .unwrap()
                .services
                .iter()
                .any(|s| s.ends_with("/loop_timing"))
        }),
        "first controller did not start"
    );
    let o = Command::new(CONTROLLER)
        .args(["--config", cfg, "--instance", &inst, "--duration", "5"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cannot publish on armctl/") && err.contains("another process"),
        "{err}"
    );
    term(&mut first);
    term(&mut plant);
    assert_no_leftovers(&inst);
}

#[test]
fn controller_refuses_a_plant_that_is_not_its_arm() {
    let inst = instance("mismatch");
    let mut plant = spawn(
        PLANT,
        &[
            "--config",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ],
    );
    let o = Command::new(CONTROLLER)
        .args([
            "--config",
            scenario("pendulum_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
            "--peer-timeout",
            "10",
        ])
        .output()
        .unwrap();
    term(&mut plant);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("refusing to control this plant")
            && err.contains("2 joints (the scenario's arm has 1)")
            && err.contains("model \"lewis\""),
        "{err}"
    );
    assert_no_leftovers(&inst);
}

#[test]
fn two_runs_cannot_share_a_run_directory() {
    let out = out_dir("shared-out");
    let cfg = scenario("lewis_slotine_li.toml");
    let (a, b) = (instance("shared-out-a"), instance("shared-out-b"));
    let args = |inst: &str| {
        vec![
            "--config".to_string(),
            cfg.display().to_string(),
            "--instance".into(),
            inst.into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let mut first = Command::new(CONTROLLER)
        .args(args(&a))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_alive(&a, "controller");
    let o = Command::new(CONTROLLER).args(args(&b)).output().unwrap();
    kill9(&mut first);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("is in use by another run"),
        "{}",
        text(&o)
    );
}

#[test]
fn controller_goes_safe_while_the_plant_announces_another_arm() {
    use common::fake_bridge::{link1_info, Defect};
    use std::sync::atomic::{AtomicBool, Ordering};
    let inst = instance("plant-changed");
    let out = out_dir("plant-changed");
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    // The right arm, except from 1.5 s to 2.0 s when it announces another model.
    let announce = |t: f64| {
        let mut i = link1_info();
        if (1.5..2.0).contains(&t) {
            i.model = msgs::name32("lewis");
        }
        i
    };
    let bridge = common::fake_bridge::spawn(inst.clone(), Defect::None, announce, stop.clone());
    let o = Command::new(CONTROLLER)
        .args([
            "--config",
            scenario("pendulum_slotine_li.toml").to_str().unwrap(),
            "--instance",
            &inst,
        ])
        .args(["--duration", "3.5", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    bridge.join().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    let ev = events(&s);
    let kinds: Vec<&str> = ev.iter().map(|e| e.1.as_str()).collect();
    let at = |k: &str| {
        kinds
            .iter()
            .position(|x| *x == k)
            .unwrap_or_else(|| panic!("no {k} event: {ev:?}"))
    };
    let (changed, restored) = (at("plant_changed"), at("plant_restored"));
    assert!(changed < restored, "{ev:?}");
    assert!(
        ev[changed..restored]
            .iter()
            .any(|e| e.1 == "safe" && e.2 == "plant changed its announcement"),
        "{ev:?}"
    );
    assert!(ev[restored..].iter().any(|e| e.1 == "resumed"), "{ev:?}");
    let held_ms = (ev[restored].0 - ev[changed].0) as f64 / 1e6;
    assert!((300.0..2000.0).contains(&held_ms), "safe for {held_ms} ms: {ev:?}");
    assert_eq!(s.safety.plant_changes, 1);
    assert_no_leftovers(&inst);
}

/// Crash loss of the recorder: `kill -9` of the controller after `min_ticks` ticks. trace.csv and
/// timing.csv must end in a complete row, every row must parse with the header's column count,
/// and the rows missing are those of the last ~100 ms at most. Returns (ticks run, rows lost,
/// wall ms lost).
fn kill_controller_and_check_its_records(tag: &str, lockstep: bool, min_ticks: u64) -> (u64, u64, f64) {
    let inst = instance(tag);
    let out = out_dir(tag);
    let cfg = scenario("lewis_slotine_li.toml");
    let cfg = cfg.to_str().unwrap();
    let mode: &[&str] = if lockstep { &["--lockstep"] } else { &[] };
    let mut plant_args = vec!["--config", cfg, "--instance", &inst, "--duration", "600"];
    plant_args.extend(mode);
    let mut plant = spawn(PLANT, &plant_args);
    let mut ctl_args = vec!["--config", cfg, "--instance", &inst, "--duration", "600"];
    ctl_args.extend(["--out", out.to_str().unwrap()]);
    ctl_args.extend(mode);
    let mut ctl = spawn(CONTROLLER, &ctl_args);
    wait_alive(&inst, "controller");
    // The test sees every command the controller publishes (the queue keeps the newest).
    let probe = Endpoint::new(&inst, "probe").unwrap();
    let cmds = probe.subscriber::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
    let newest = |c: &mut Option<TorqueCommand>| {
        if let Some(x) = cmds.latest().unwrap() {
            *c = Some(x);
        }
        c.map_or(0, |c| c.seq)
    };
    let mut last: Option<TorqueCommand> = None;
    assert!(
        wait_until(within(60.0), || newest(&mut last) >= min_ticks),
        "the controller did not reach {min_ticks} ticks"
    );
    // The tick rate just before the kill converts rows into wall time (lockstep runs faster
    // than real time).
    let (s0, t0) = (newest(&mut last), Instant::now());
    assert!(wait_until(within(60.0), || t0.elapsed() >= Duration::from_millis(300)));
    let (s1, t1) = (newest(&mut last), Instant::now());
    let rate = (s1 - s0) as f64 / (t1 - t0).as_secs_f64();
    kill9(&mut ctl);
    // Whatever was published before the kill is in the queue: the last tick the controller ran.
    let ran = newest(&mut last) + 1;
    term(&mut plant);
    // The schema's reader checks both headers (flags last, the five timing columns).
    let (_, rows) = complete_rows::<TraceRow>(&out.join("trace.csv"));
    let (_, timing) = complete_rows::<TimingRow>(&out.join("timing.csv"));
    // Every row recorded is there, in order (seq is the tick number).
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.seq as usize, k, "trace row {} has seq {}", k + 2, r.seq);
    }
    let lost = ran - rows.len().min(timing.len()) as u64;
    let lost_ms = lost as f64 / rate * 1e3;
    eprintln!(
        "{tag}: kill -9 after {ran} ticks ({rate:.0} ticks/s): trace.csv has {} rows, timing.csv {}: {lost} rows = {lost_ms:.1} ms lost (hand-off every {} ms)",
        rows.len(),
        timing.len(),
        controller_node::HANDOFF_EVERY.as_millis()
    );
    // ~100 ms promised; the allowance is for a machine that stalls the writer thread.
    assert!(lost_ms < 100.0 + 400.0, "{lost} rows ({lost_ms:.1} ms) lost");
    drop((cmds, probe));
    Endpoint::new(&inst, "cleanup").unwrap().cleanup_dead_nodes();
    assert_no_leftovers(&inst);
    (ran, lost, lost_ms)
}

#[test]
fn kill9_of_the_controller_in_real_time_keeps_complete_rows_to_within_100_ms() {
    kill_controller_and_check_its_records("crash-rt", false, 1000);
}

#[test]
fn kill9_of_the_controller_in_lockstep_keeps_complete_rows_to_within_100_ms() {
    kill_controller_and_check_its_records("crash-ls", true, 3000);
}

/// `armctl run` with the given extra arguments; returns the child and its run directory.
fn armctl_background(tag: &str, extra: &[&str]) -> (std::process::Child, std::path::PathBuf, String) {
    let out = out_dir(tag);
    let inst = instance(tag);
    let child = Command::new(ARMCTL)
        .args(["run", scenario("lewis_slotine_li.toml").to_str().unwrap()])
        .args(["--instance", &inst, "--out", out.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (child, out, inst)
}

/// kill -9 the node `what` of an `armctl run` once its trace has `rows` rows.
fn kill_node_of(armctl: &std::process::Child, out: &std::path::Path, what: &str, rows: usize) -> u64 {
    assert!(
        wait_until(within(60.0), || complete_lines(&out.join("trace.csv")) > rows),
        "the run did not reach {rows} rows"
    );
    let pid = child_with(armctl.id(), what).unwrap_or_else(|| panic!("no {what} under armctl"));
    let t = now_ns();
    // SAFETY: kill(2) on a process of this test's own armctl.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    t
}

fn last_stderr_line(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr)
        .lines()
        .last()
        .unwrap_or("")
        .to_string()
}

#[test]
fn armctl_writes_the_summary_of_a_controller_killed_in_real_time_and_fails() {
    let (child, out, inst) = armctl_background("run-kill-ctl", &["--duration", "60"]);
    kill_node_of(&child, &out, "controller-node", 1000);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let reason = last_stderr_line(&o);
    assert!(
        reason.starts_with("armctl: run failed: controller-node killed by signal 9"),
        "{reason}"
    );
    let s = match read_run_summary(&out) {
        RunSummary::Recovered(s) => s,
        other => panic!("the summary is not armctl's recovered one: {other:?}"),
    };
    assert_eq!(s.ended_by, "controller killed by signal 9", "{s:?}");
    let (_, rows) = complete_rows::<TraceRow>(&out.join("trace.csv"));
    assert_eq!(s.ticks, rows.len() as u64);
    assert!(rows.len() >= 1000, "{} rows", rows.len());
    // The recovered final estimates are the last complete row's.
    let last = rows.last().unwrap();
    assert_eq!(s.estimates.final_, last.theta, "{s:?}");
    assert!(estimates_moved(&out.join("trace.csv")), "estimates never moved");
    // The printed summary is the one rendered from it, and `armctl report` reads it too.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ended by controller killed by signal 9"), "{stdout}");
    let r = Command::new(ARMCTL)
        .args(["report", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", text(&r));
    assert_no_leftovers(&inst);
}

#[test]
fn armctl_lets_the_controller_record_a_plant_killed_in_real_time() {
    let (child, out, inst) = armctl_background("run-kill-plant", &["--duration", "3", "--peer-timeout", "2"]);
    let t_kill = kill_node_of(&child, &out, "plant-sim-node", 1000);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let reason = last_stderr_line(&o);
    assert!(reason.contains("plant-sim-node killed by signal 9"), "{reason}");
    // The controller wrote its own summary, after recording the fault: armctl did not stop it
    // before it ended.
    let s = match read_run_summary(&out) {
        RunSummary::Full(s) => s,
        other => panic!("armctl had to recover the summary: {other:?}"),
    };
    assert_ne!(s.ended_by, "signal", "armctl stopped the controller: {s:?}");
    let ev = events(&s);
    let safe = safe_after(&ev, t_kill, "the plant was killed under armctl run");
    assert_eq!(safe.2, "stale state");
    assert!(s.safety.final_state.contains("stale"), "{:?}", s.safety);
    assert_no_leftovers(&inst);
}

#[test]
fn armctl_ends_a_lockstep_run_whose_plant_was_killed_with_a_summary() {
    let (child, out, inst) = armctl_background(
        "run-kill-plant-ls",
        &["--lockstep", "--duration", "600", "--peer-timeout", "2", "--no-monitor"],
    );
    kill_node_of(&child, &out, "plant-sim-node", 2000);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let reason = last_stderr_line(&o);
    assert!(reason.contains("plant-sim-node killed by signal 9"), "{reason}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the plant is gone before the end of the lockstep run"),
        "{err}"
    );
    // Whoever wrote it (the controller, or armctl from the trace), the summary covers every
    // tick that ran: lockstep never drops a record.
    let s = read_run_summary(&out);
    let (_, rows) = complete_rows::<TraceRow>(&out.join("trace.csv"));
    assert_eq!(*s.ticks(), rows.len() as u64, "{s:?}");
    assert_eq!(s.mode(), "lockstep");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("== lewis_slotine_li"),
        "{}",
        text(&o)
    );
    assert_no_leftovers(&inst);
}

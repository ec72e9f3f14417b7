//! Fault injection against the real separate-process binaries: kill -9 of either node and its
//! restart, a test process injecting bad states and bad commands, a second controller, and a
//! plant that is not the arm of the scenario. Detection times are measured and printed; they
//! are bounded loosely (this machine stalls), never tightly.

mod common;
use common::*;
use msgs::{names, pack, status_flags, ControllerStatus, JointState, PlantInfo, TorqueCommand};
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
            "6",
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
    std::thread::sleep(Duration::from_millis(1500));
    let t_kill = now_ns();
    kill9(&mut plant);
    std::thread::sleep(Duration::from_millis(800));
    // The newest statuses (the queue keeps the last few) are from ticks without a plant.
    let mut flags = Vec::new();
    status.drain(|st| flags.push(st.flags)).unwrap();
    let want = status_flags::STALE_STATE | status_flags::SAFE_STATE;
    assert!(
        !flags.is_empty() && flags.iter().all(|f| f & want == want),
        "status flags {flags:?}"
    );
    drop((status, probe));
    let mut plant2 = spawn(PLANT, &["--config", cfg, "--instance", &inst]);
    let o = ctl.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    term(&mut plant2);
    let s = read_summary(&out);
    let ev = events(&s);
    let safe = safe_after(&ev, t_kill, "the plant was killed");
    assert_eq!(safe.2, "stale state");
    assert!(ev.iter().any(|e| e.1 == "plant_restarted" && e.0 > safe.0), "{ev:?}");
    assert!(ev.iter().any(|e| e.1 == "resumed" && e.0 > safe.0), "{ev:?}");
    assert_eq!(s["safety"]["final_state"], "normal");
    assert!(s["safety"]["safe_ticks"].as_u64().unwrap() > 0);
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
    std::thread::sleep(Duration::from_millis(1000));
    let t_kill = now_ns();
    kill9(&mut ctl);
    std::thread::sleep(Duration::from_millis(500));
    let mut ctl2 = spawn(CONTROLLER, &["--config", cfg, "--instance", &inst, "--duration", "30"]);
    wait_alive(&inst, "controller");
    std::thread::sleep(Duration::from_millis(800));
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
    // The controller takes the newest sample each tick: give each bad one the time to be seen
    // before the next arrives (a loaded machine can delay a tick by several periods).
    let pause = || std::thread::sleep(Duration::from_millis(40));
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
    assert_eq!(s["safety"]["rejected_states"].as_u64(), Some(4), "{details:?}");
    for want in [
        "q[2] = NaN is not finite",
        "qd[1] = 99 is outside [-50, 50]",
        "dof = 3",
        "replayed or going backwards",
    ] {
        assert!(details.iter().any(|d| d.contains(want)), "{want:?} not in {details:?}");
    }
    let ev = events(&s);
    assert!(ev.iter().any(|e| e.1 == "safe" && e.2 == "rejected state"), "{ev:?}");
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
    let t0 = Instant::now();
    let js = loop {
        if let Some(js) = states.latest().unwrap() {
            break js;
        }
        assert!(t0.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(2));
    };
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
    for c in bad {
        cmds.send(c).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(50));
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
    let t0 = Instant::now();
    while !transport::ipc::leftovers(&inst)
        .unwrap()
        .services
        .iter()
        .any(|s| s.ends_with("/loop_timing"))
    {
        assert!(t0.elapsed() < Duration::from_secs(20), "first controller did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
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
    assert_eq!(s["safety"]["plant_changes"], 1);
    assert_no_leftovers(&inst);
}

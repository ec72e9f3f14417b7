//! The UDP chain against the real binaries: udp-sim-device <-UDP-> udp-bridge <-iceoryx2->
//! the unchanged controller-node, in real time over loopback. Tracking is bounded loosely (a few
//! seconds on a shared machine); detection times are printed and bounded loosely, never tightly.

mod common;
use common::*;
use msgs::{names, state_flags, JointState};
use std::io::Read;
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use transport::clock::now_ns;
use transport::ipc::Endpoint;

const BRIDGE: &str = env!("CARGO_BIN_EXE_udp-bridge");
const DEVICE: &str = env!("CARGO_BIN_EXE_udp-sim-device");

/// Two loopback ports the OS just handed out (then released for the child processes).
fn free_ports() -> (u16, u16) {
    let a = UdpSocket::bind("127.0.0.1:0").unwrap();
    let b = UdpSocket::bind("127.0.0.1:0").unwrap();
    (a.local_addr().unwrap().port(), b.local_addr().unwrap().port())
}

fn device(cfg: &str, dev: u16, br: u16, report: &Path) -> Child {
    spawn(
        DEVICE,
        &[
            "--config",
            cfg,
            "--listen",
            &format!("127.0.0.1:{dev}"),
            "--bridge",
            &format!("127.0.0.1:{br}"),
            "--report",
            report.to_str().unwrap(),
        ],
    )
}

fn bridge(cfg: &str, inst: &str, dev: u16, br: u16) -> Child {
    spawn(
        BRIDGE,
        &[
            "--config",
            cfg,
            "--instance",
            inst,
            "--device",
            &format!("127.0.0.1:{dev}"),
            "--listen",
            &format!("127.0.0.1:{br}"),
        ],
    )
}

/// SIGTERM, wait, and its stderr; it must have exited successfully.
fn term_ok(c: &mut Child, what: &str) -> String {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
    let st = c.wait().unwrap();
    let mut s = String::new();
    c.stderr.take().unwrap().read_to_string(&mut s).unwrap();
    assert!(st.success(), "{what} exited with {st:?}:\n{s:?}");
    s
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// The UDP chain (device and bridge over loopback) on a fresh instance, up; the device reports
/// to `out/device1.json`.
struct Chain {
    inst: String,
    out: std::path::PathBuf,
    cfg: String,
    dev: Child,
    br: Child,
    ports: (u16, u16),
}

fn start_chain(tag: &str) -> Chain {
    let inst = instance(tag);
    let out = out_dir(tag);
    let cfg = scenario("lewis_slotine_li.toml").to_str().unwrap().to_string();
    let (dp, bp) = free_ports();
    let dev = device(&cfg, dp, bp, &out.join("device1.json"));
    let br = bridge(&cfg, &inst, dp, bp);
    wait_alive(&inst, "plant");
    Chain {
        inst,
        out,
        cfg,
        dev,
        br,
        ports: (dp, bp),
    }
}

/// The unchanged controller on the chain for `secs`, writing to the chain's run directory.
fn controller(c: &Chain, secs: &str) -> Command {
    let mut cmd = Command::new(CONTROLLER);
    cmd.args(["--config", &c.cfg, "--instance", &c.inst, "--duration", secs])
        .args(["--out", c.out.to_str().unwrap()]);
    cmd
}

/// The controller started in the background; returns once its node is up.
fn spawn_controller(c: &Chain, secs: &str) -> Child {
    let ctl = controller(c, secs)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_alive(&c.inst, "controller");
    ctl
}

#[test]
fn udp_chain_tracks_and_the_bridge_watchdog_engages_when_the_controller_dies() {
    let chain = start_chain("udp-chain");
    let o = controller(&chain, "4").output().unwrap();
    let Chain {
        inst,
        out,
        cfg,
        mut dev,
        mut br,
        ..
    } = chain;
    let cfg = cfg.as_str();
    let report = out.join("device1.json");
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    assert_eq!(s.mode, "realtime");
    assert_eq!(s.ended_by, "duration");
    assert!(s.ticks > 0);
    assert_eq!(s.rejected_states, 0, "{:?}", s.safety);
    // Loose: plant-sim-node gets a few mrad in the last 0.8 s of a 4 s run; lockstep over 10 s
    // gets below 1e-3.
    let tail = s.tracking.tail_max_abs_rad.clone();
    eprintln!(
        "udp chain: tail max |q~| = {tail:?} rad, stale ticks {}, bridge sensor-to-actuation {:?}",
        s.stale_ticks, s.timing.plant_sensor_to_actuation_us
    );
    assert!(tail.iter().all(|e| *e < 0.05), "tail max |q~| = {tail:?} rad");
    assert!(estimates_moved(&out.join("trace.csv")), "estimates never moved");
    // The bridge's PlantTiming reached the controller: its handshake and report work.
    assert_plant_timing_reached(&s);

    // A second controller, killed: the bridge's watchdog must take over.
    let observer = Endpoint::new(&inst, "observer").unwrap();
    let states = observer.subscriber::<JointState>(names::JOINT_STATE).unwrap();
    let mut ctl = spawn(CONTROLLER, &["--config", cfg, "--instance", &inst, "--duration", "30"]);
    wait_alive(&inst, "controller");
    let t_up = now_ns();
    // The bridge's state says whether it is commanded or under its watchdog.
    let seen = |pred: &dyn Fn(&JointState) -> bool| {
        let mut hit = false;
        wait_until(within(20.0), || {
            states.drain(|js| hit |= pred(js)).unwrap();
            hit
        })
    };
    assert!(
        seen(&|js| js.stamp_ns > t_up && js.flags & state_flags::COMMAND_TIMEOUT == 0),
        "the second controller never commanded the bridge"
    );
    let t_kill = now_ns();
    kill9(&mut ctl);
    assert!(
        seen(&|js| js.stamp_ns > t_kill && js.flags & state_flags::COMMAND_TIMEOUT != 0),
        "no COMMAND_TIMEOUT state from the bridge after the kill"
    );
    let blog = term_ok(&mut br, "udp-bridge");
    let dlog = term_ok(&mut dev, "udp-sim-device");
    let engaged: Vec<u64> = log_stamps(&blog, "watchdog engaged")
        .into_iter()
        .filter(|t| *t >= t_kill)
        .collect();
    assert!(
        !engaged.is_empty(),
        "bridge watchdog did not engage after the kill:\n{blog}"
    );
    let detect_ms = (engaged[0] - t_kill) as f64 / 1e6;
    eprintln!("bridge watchdog engaged {detect_ms:.1} ms after the controller was killed (timeout 5 ms)");
    assert!(detect_ms < 1000.0, "{detect_ms} ms");
    // The device saw it: safe-flagged zero torque (the scenario's watchdog is "zero").
    let safe_at: Vec<u64> = log_stamps(&dlog, "safe commands from the bridge")
        .into_iter()
        .filter(|t| *t >= t_kill)
        .collect();
    assert!(
        !safe_at.is_empty(),
        "device saw no safe command after the kill:\n{dlog}"
    );
    let r = read_json(&report);
    assert!(r["safe_commands"].as_u64().unwrap() > 0, "{r}");
    assert_eq!(r["safe_max_abs_tau"].as_f64(), Some(0.0), "{r}");
    assert_eq!(r["malformed_total"], 0, "{r}");
    let rt = &r["round_trip_us"];
    eprintln!(
        "device round trip (state sent -> answering command received): p50 {} us, p99 {} us, max {} us",
        rt["p50"], rt["p99"], rt["max"]
    );
    assert!(rt["count"].as_u64().unwrap() > 0, "{r}");
    // The killed controller's node is dead, not gone: clean it up as a restarted node would.
    observer.cleanup_dead_nodes();
    drop(states);
    drop(observer);
    assert_no_leftovers(&inst);
}

#[test]
fn killing_the_device_stops_the_bridge_publishing_and_the_controller_goes_safe() {
    let chain = start_chain("udp-kill-dev");
    let ctl = spawn_controller(&chain, "5");
    let Chain {
        inst,
        out,
        cfg,
        mut dev,
        mut br,
        ports: (dp, bp),
    } = chain;
    let cfg = cfg.as_str();
    let observer = Endpoint::new(&inst, "observer").unwrap();
    let info = observer.subscriber::<msgs::PlantInfo>(names::PLANT_INFO).unwrap();
    let states = observer.subscriber::<JointState>(names::JOINT_STATE).unwrap();
    // The controller has been tracking for a second.
    assert!(
        wait_until(within(30.0), || complete_lines(&out.join("trace.csv")) > 1000),
        "the controller did not run for 1000 ticks"
    );
    let t_kill = now_ns();
    kill9(&mut dev);
    // With the device silent the bridge stops publishing states (none for 100 ms, 100 periods)...
    let mut last_state = std::time::Instant::now();
    assert!(
        wait_until(within(10.0), || {
            if states.drain(|_| {}).unwrap() > 0 {
                last_state = std::time::Instant::now();
            }
            last_state.elapsed() > Duration::from_millis(100)
        }),
        "the bridge kept publishing states with the device dead"
    );
    // ... but still announces itself.
    info.drain(|_| {}).unwrap();
    let mut announced = 0;
    assert!(
        wait_until(within(10.0), || {
            info.drain(|_| announced += 1).unwrap();
            announced > 0
        }),
        "no PlantInfo while the device was silent"
    );
    assert_eq!(states.drain(|_| {}).unwrap(), 0, "a state while the device was silent");
    drop((info, states, observer));
    let mut dev2 = device(cfg, dp, bp, &out.join("device2.json"));
    let o = ctl.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let blog = term_ok(&mut br, "udp-bridge");
    term_ok(&mut dev2, "udp-sim-device");
    let s = read_summary(&out);
    let ev = events(&s);
    let safe = safe_after(&ev, t_kill, "the device was killed");
    assert_eq!(safe.2, "stale state");
    let silent: Vec<u64> = log_stamps(&blog, "device silent")
        .into_iter()
        .filter(|t| *t >= t_kill)
        .collect();
    assert!(!silent.is_empty(), "bridge did not notice the silent device:\n{blog}");
    assert!(
        log_stamps(&blog, "device back").iter().any(|t| *t > silent[0]) && blog.contains("restarted"),
        "bridge did not resume with the restarted device:\n{blog}"
    );
    assert!(ev.iter().any(|e| e.1 == "resumed" && e.0 > safe.0), "{ev:?}");
    assert_no_leftovers(&inst);
}

/// The UDP chain, seen from the shared-memory side, passes `armctl conformance`: the bridge's
/// checks and watchdog are the contract's (bridge-kit), and it holds to the declared rate.
#[test]
fn udp_chain_conforms() {
    let Chain {
        inst, mut dev, mut br, ..
    } = start_chain("udp-conf");
    let (pass, report, _) = conformance(&inst, "udp-conf");
    let blog = term_ok(&mut br, "udp-bridge");
    let dlog = term_ok(&mut dev, "udp-sim-device");
    assert!(
        pass,
        "the UDP chain fails the conformance check:\n{report}\nbridge:\n{blog}\ndevice:\n{dlog}"
    );
    assert_no_leftovers(&inst);
}

/// A bridge that stalls (SIGSTOP for 150 ms) finds ~150 states queued on its socket: it
/// publishes only the newest, stamped at receipt, instead of a burst of stale states all
/// stamped "now".
#[test]
fn a_stalled_bridge_publishes_the_newest_state_not_the_backlog() {
    let chain = start_chain("udp-stall");
    let ctl = spawn_controller(&chain, "2.5");
    let Chain {
        inst,
        out,
        mut dev,
        mut br,
        ..
    } = chain;
    assert!(
        wait_until(within(30.0), || complete_lines(&out.join("trace.csv")) > 1000),
        "the controller did not run for 1000 ticks"
    );
    let pid = br.id() as libc::pid_t;
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    // The fault itself: the bridge is stopped for 150 ms.
    std::thread::sleep(Duration::from_millis(150));
    // SAFETY: as above.
    unsafe { libc::kill(pid, libc::SIGCONT) };
    let o = ctl.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let blog = term_ok(&mut br, "udp-bridge");
    term_ok(&mut dev, "udp-sim-device");
    let superseded: u64 = blog
        .split(" superseded")
        .next()
        .and_then(|h| h.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no superseded count in the bridge log:\n{blog}"));
    // ~150 queued at 1 kHz; loose, as a stall of the whole machine also stops the device.
    eprintln!("bridge stalled 150 ms: {superseded} queued states superseded");
    assert!(superseded >= 20, "{superseded} superseded\n{blog}");
    assert_eq!(read_summary(&out).rejected_states, 0);
    assert_no_leftovers(&inst);
}

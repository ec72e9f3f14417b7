//! The safety stop end to end, against the real binaries: a tripped run answers every state with
//! the safe action (lockstep and real time), ends on its own clock with a summary and a non-zero
//! exit, the torque limit is always known and never exceeded, and the plant's stamps, seq and
//! announcement are validated by one rule each.

mod common;
use common::*;
use msgs::{command_flags, names, pack, JointState, PlantInfo, TorqueCommand};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use transport::clock::now_ns;
use transport::ipc::{Endpoint, Pub, Sub};

/// The Lewis Slotine-Li scenario with `extra` appended (a `[safety]` section).
fn lewis_with(tag: &str, extra: &str) -> PathBuf {
    let dir = out_dir(&format!("{tag}-cfg"));
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let cfg = dir.join("s.toml");
    std::fs::write(&cfg, format!("{good}\n{extra}\n")).unwrap();
    cfg
}

/// q_d1 = sin t leaves q_max1 = 0.5 at t = 0.52 s: the run trips whatever the law does, and
/// `resume = "never"` keeps it safe to the end. (Stale detection is slowed to 0.5 s so that a
/// machine stall cannot make the run safe before the trip.)
const TRIP: &str =
    "[safety]\ntau_max = [100, 100]\nq_min = [-3, -3]\nq_max = [0.5, 3]\nresume = \"never\"\nstale_periods = 500\n";

fn armctl(cfg: &std::path::Path, inst: &str, out: &std::path::Path, extra: &[&str]) -> Output {
    Command::new(ARMCTL)
        .args([
            "run",
            cfg.to_str().unwrap(),
            "--instance",
            inst,
            "--out",
            out.to_str().unwrap(),
            "--no-monitor",
        ])
        .args(extra)
        .output()
        .unwrap()
}

/// What a tripped run must show: exit 1, the safety block and the fault line, a summary.json
/// with the fault, every state the plant published answered and applied.
fn assert_tripped(o: &Output, s: &records::Summary) {
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{}", text(o));
    assert!(
        stdout.contains("safety: final state safe (rejected state)"),
        "{}",
        text(o)
    );
    assert!(stdout.contains("FAULT: the run ended in the safe state"), "{}", text(o));
    assert!(s.fault.as_deref().unwrap_or("").contains("q[1] = "), "{:?}", s.fault);
    let safety = &s.safety;
    assert!(safety.rejected_states > 0);
    assert_eq!(safety.tau_max_nm, [100.0, 100.0]);
    // Every command answered a state the plant still accepted (before the fix it rejected all
    // of them; a machine stall may make a few too old).
    let ticks = s.ticks;
    let rejected = safety.rejected_commands;
    assert!(
        rejected * 10 <= ticks,
        "the plant rejected {rejected} of {ticks} commands"
    );
}

#[test]
fn a_tripped_lockstep_run_answers_every_state_and_ends_at_its_duration_with_a_summary() {
    let cfg = lewis_with("trip-ls", TRIP);
    let (inst, out) = (instance("trip-ls"), out_dir("trip-ls"));
    let t0 = Instant::now();
    let o = armctl(&cfg, &inst, &out, &["--lockstep", "--duration", "3"]);
    let wall = t0.elapsed().as_secs_f64();
    let s = read_summary(&out);
    assert_tripped(&o, &s);
    // No dead-lock: the plant moved on through every state (3 s at 1 kHz, and its last).
    assert_eq!(s.ticks, 3001, "{}", text(&o));
    assert!(wall < 20.0, "took {wall:.1} s");
    assert!(s.duration_s > 2.9, "trajectory time {}", s.duration_s);
    assert_no_leftovers(&inst);
}

#[test]
fn a_tripped_realtime_run_lasts_its_wall_duration_and_the_plant_applies_the_safe_action() {
    let cfg = lewis_with("trip-rt", TRIP);
    let (inst, out) = (instance("trip-rt"), out_dir("trip-rt"));
    let t0 = Instant::now();
    let o = armctl(&cfg, &inst, &out, &["--duration", "2"]);
    let wall = t0.elapsed().as_secs_f64();
    let s = read_summary(&out);
    assert_tripped(&o, &s);
    let run_wall = s.wall_time_s;
    eprintln!("tripped real-time run: {run_wall:.3} s of loop, {wall:.1} s for armctl");
    assert!((1.9..3.0).contains(&run_wall), "the 2 s run took {run_wall} s");
    assert_no_leftovers(&inst);
}

/// The test process as a plant: it announces `info` and publishes the states it is given,
/// and reads every command the controller sends.
struct Rogue {
    _ep: Endpoint,
    info: Pub<PlantInfo>,
    states: Pub<JointState>,
    commands: Sub<TorqueCommand>,
    announce: PlantInfo,
    seen: Vec<TorqueCommand>,
}

impl Rogue {
    fn new(inst: &str, announce: PlantInfo) -> Self {
        let ep = Endpoint::new(inst, "plant").unwrap();
        Self {
            info: ep.publisher(names::PLANT_INFO).unwrap(),
            states: ep.publisher(names::JOINT_STATE).unwrap(),
            commands: ep.subscriber(names::TORQUE_COMMAND).unwrap(),
            _ep: ep,
            announce,
            seen: Vec::new(),
        }
    }

    fn send(&mut self, js: JointState) {
        self.info.send(self.announce).unwrap();
        self.states.send_and_notify(js).unwrap();
        std::thread::sleep(Duration::from_millis(1));
        let seen = &mut self.seen;
        self.commands.drain(|c| seen.push(*c)).unwrap();
    }

    /// Publish good states (q = 0.1, 1.0) until the controller exits; `inject(k)` may replace
    /// the k-th state.
    /// A state after which `inject` returns true is left alone for 40 ms, so the controller
    /// (which takes the newest state each tick) sees it even on a loaded machine.
    fn serve(&mut self, ctl: &mut Child, mut inject: impl FnMut(u64, &mut JointState) -> bool) -> u64 {
        let t_end = Instant::now() + Duration::from_secs(30);
        let mut k = 0;
        while ctl.try_wait().unwrap().is_none() {
            assert!(Instant::now() < t_end, "the controller did not end");
            let mut js = JointState {
                seq: k,
                stamp_ns: now_ns(),
                dof: 2,
                q: pack(&[0.1, 1.0]),
                ..Default::default()
            };
            let pause = inject(k, &mut js);
            self.send(js);
            if pause {
                std::thread::sleep(Duration::from_millis(40));
            }
            k += 1;
        }
        k
    }
}

fn lewis_info(tau_max: [f64; 2]) -> PlantInfo {
    PlantInfo {
        wire_version: msgs::WIRE_VERSION,
        dof: 2,
        rate_hz: 1000.0,
        model: msgs::name32("lewis"),
        command_timeout_ns: 5_000_000,
        ..Default::default()
    }
    .with_torque_limits(&tau_max)
}

fn controller(cfg: &std::path::Path, inst: &str, out: &std::path::Path, duration: &str) -> Child {
    Command::new(CONTROLLER)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            inst,
            "--duration",
            duration,
            "--out",
            out.to_str().unwrap(),
            "--peer-timeout",
            "10",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(ctl: Child) -> Output {
    ctl.wait_with_output().unwrap()
}

#[test]
fn a_state_stamped_an_hour_ahead_is_rejected_and_the_run_keeps_its_own_time() {
    let cfg = lewis_with("future", "[safety]\ntau_max = 200.0\nresume_after = 5\n");
    let (inst, out) = (instance("future"), out_dir("future"));
    let mut rogue = Rogue::new(&inst, lewis_info([f64::INFINITY; 2]));
    let mut ctl = controller(&cfg, &inst, &out, "1.5");
    let mut future_seq = None;
    let (mut back_seq, mut restart_at) = (None, None);
    rogue.serve(&mut ctl, |k, js| match k {
        300 => {
            js.stamp_ns += 3_600_000_000_000;
            future_seq = Some(k);
            true
        }
        // seq back by 100 with a newer stamp: not a restart, rejected.
        400 => {
            js.seq -= 100;
            back_seq = Some(js.seq);
            true
        }
        // seq from 0 again, stamped later: the plant restarted.
        500.. => {
            let r = *restart_at.get_or_insert(k);
            js.seq = k - r;
            js.seq == 0
        }
        _ => false,
    });
    let o = finish(ctl);
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    let details: Vec<String> = events(&s).into_iter().map(|e| format!("{} {}", e.1, e.2)).collect();
    let future = future_seq.unwrap();
    assert!(
        details
            .iter()
            .any(|d| d.starts_with(&format!("rejected seq {future}: stamped 3599"))
                && d.contains("ahead of the controller's clock")),
        "{details:?}"
    );
    assert!(
        details
            .iter()
            .any(|d| d.starts_with(&format!("rejected seq {}:", back_seq.unwrap()))
                && d.contains("replayed or going backwards")),
        "{details:?}"
    );
    assert_eq!(s.safety.plant_restarts, 1, "{details:?}");
    assert_eq!(s.ended_by, "duration");
    // The run kept its own time: it neither ended early nor reached an hour.
    let (d, wall) = (s.duration_s, s.wall_time_s);
    assert!(d < 1.6 && wall > 1.4, "duration_s {d}, wall {wall}");
    // The state from the future was answered, with the safe action, within the limit.
    let answer = rogue
        .seen
        .iter()
        .find(|c| c.state_seq == future)
        .expect("the future state was answered");
    assert!(answer.flags & command_flags::SAFE != 0, "{answer:?}");
    let peak = rogue
        .seen
        .iter()
        .flat_map(|c| c.tau)
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(peak <= 200.0, "published {peak} N m");
}

#[test]
fn huge_finite_states_never_make_a_command_beyond_the_plants_announced_limit() {
    // The scenario sets no safety.tau_max: the plant's announcement (50 N m) is the limit.
    let cfg = scenario("lewis_slotine_li.toml");
    let (inst, out) = (instance("huge-q"), out_dir("huge-q"));
    let mut rogue = Rogue::new(&inst, lewis_info([50.0, 50.0]));
    let mut ctl = controller(&cfg, &inst, &out, "0.6");
    rogue.serve(&mut ctl, |k, js| {
        if k >= 100 {
            js.q = pack(&[1e200, -1e200]);
            js.qd = pack(&[1e150, 1e150]);
        }
        false
    });
    let o = finish(ctl);
    let s = read_summary(&out);
    assert_eq!(s.safety.tau_max_nm, [50.0, 50.0], "{}", text(&o));
    assert!(rogue.seen.len() > 300, "{} commands", rogue.seen.len());
    let peak = rogue
        .seen
        .iter()
        .flat_map(|c| c.tau)
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(peak <= 50.0, "published {peak} N m");
    assert!(
        peak > 49.0,
        "the limit was never reached ({peak} N m): the test lost its teeth"
    );
}

/// The controller against a plant announcing `info`: it refuses to start, exit 1, saying `why`.
fn assert_refused(tag: &str, info: PlantInfo, why: &str) {
    let cfg = scenario("lewis_slotine_li.toml");
    let (inst, out) = (instance(tag), out_dir(tag));
    let mut rogue = Rogue::new(&inst, info);
    let mut ctl = controller(&cfg, &inst, &out, "0.5");
    rogue.serve(&mut ctl, |_, _| false);
    let o = finish(ctl);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(why), "{why:?} not in\n{err}");
}

#[test]
fn a_plant_announcing_an_invalid_rate_is_refused_at_start() {
    let mut info = lewis_info([50.0, 50.0]);
    info.rate_hz = f64::NAN;
    assert_refused(
        "nan-rate",
        info,
        "its announcement (PlantInfo) is invalid: rate_hz = NaN",
    );
}

#[test]
fn no_torque_limit_anywhere_is_a_start_up_error() {
    assert_refused(
        "no-limit",
        lewis_info([50.0, f64::INFINITY]),
        "no torque limit for joint 2: neither the scenario (safety.tau_max) nor the plant",
    );
}

#[test]
fn kill_9_of_the_plant_in_lockstep_ends_the_run_with_a_fault_and_a_summary() {
    let cfg = scenario("lewis_slotine_li.toml");
    let c = cfg.to_str().unwrap();
    let (inst, out) = (instance("ls-kill-plant"), out_dir("ls-kill-plant"));
    // A long run, slowed by blocking waits, so the kill lands in the middle of it.
    let mut plant = spawn(
        PLANT,
        &["--config", c, "--instance", &inst, "--lockstep", "--duration", "600"],
    );
    let ctl = Command::new(CONTROLLER)
        .args(["--config", c, "--instance", &inst, "--lockstep", "--duration", "600"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_alive(&inst, "controller");
    std::thread::sleep(Duration::from_millis(500));
    let t_kill = Instant::now();
    kill9(&mut plant);
    let o = finish(ctl);
    let detected = t_kill.elapsed().as_secs_f64();
    eprintln!("lockstep controller ended {detected:.2} s after kill -9 of the plant");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s = read_summary(&out);
    assert_eq!(s.ended_by, "fault");
    let fault = s.fault.as_deref().expect("the fault that ended the run");
    assert!(fault.contains("the plant is gone"), "{fault}");
    assert!(String::from_utf8_lossy(&o.stderr).contains(fault), "{}", text(&o));
    assert!(detected < 5.0, "took {detected:.1} s (peer timeout 30 s)");
}

#[test]
fn a_plant_on_another_clock_is_rejected_and_cannot_end_the_run_early() {
    // Stamps up to 2000 s in the past (increasing, never ahead of our clock) for the first 300
    // states, then correct ones: the first are rejected as too old, the run keeps its own time.
    let cfg = lewis_with("old-clock", "[safety]\ntau_max = 200.0\nresume_after = 5\n");
    let (inst, out) = (instance("old-clock"), out_dir("old-clock"));
    let mut rogue = Rogue::new(&inst, lewis_info([f64::INFINITY; 2]));
    let mut ctl = controller(&cfg, &inst, &out, "1.5");
    // 2000 s back, or as far back as the machine's uptime allows (a fresh CI machine's
    // CLOCK_MONOTONIC may be younger than that); at least 1 s, twice the limit checked.
    let back = now_ns()
        .saturating_sub(1_000_000_000)
        .clamp(1_000_000_000, 2_000_000_000_000);
    rogue.serve(&mut ctl, |k, js| {
        if k < 300 {
            js.stamp_ns -= back;
        }
        false
    });
    let o = finish(ctl);
    let s = read_summary(&out);
    let details: Vec<String> = events(&s).into_iter().map(|e| e.2).collect();
    assert!(
        details
            .iter()
            .any(|d| d.contains("before it was received (at most 0.500 s)")),
        "{}\n{details:?}",
        text(&o)
    );
    let (d, wall) = (s.duration_s, s.wall_time_s);
    assert!((1.45..1.7).contains(&d) && wall > 1.45, "duration_s {d}, wall {wall}");
    assert_eq!(s.ended_by, "duration");
}

#[test]
fn a_lockstep_plant_whose_stamp_or_seq_jumps_is_rejected_and_the_run_keeps_its_steps() {
    let cfg = lewis_with("ls-jump", "[safety]\ntau_max = 200.0\nresume_after = 5\n");
    let (inst, out) = (instance("ls-jump"), out_dir("ls-jump"));
    let mut info = lewis_info([f64::INFINITY; 2]);
    info.lockstep = 1;
    let mut rogue = Rogue::new(&inst, info);
    let mut ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--lockstep",
            "--duration",
            "1",
        ])
        .args(["--out", out.to_str().unwrap(), "--peer-timeout", "10"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A lockstep plant: state k, then wait for the command answering it.
    let t_end = Instant::now() + Duration::from_secs(60);
    let mut k = 0u64;
    while ctl.try_wait().unwrap().is_none() {
        assert!(Instant::now() < t_end, "the controller did not end");
        let mut js = JointState {
            seq: k,
            stamp_ns: k * 1_000_000,
            dof: 2,
            flags: msgs::state_flags::LOCKSTEP,
            q: pack(&[0.1, 1.0]),
            ..Default::default()
        };
        match k {
            300 => js.stamp_ns += 3_600_000_000_000,
            400 => js.seq += 1_000_000,
            _ => {}
        }
        // Re-sent every 20 ms until answered, as a lockstep plant does.
        let answered = |r: &Rogue| r.seen.iter().any(|c| c.state_seq == js.seq);
        while !answered(&rogue) && ctl.try_wait().unwrap().is_none() {
            assert!(Instant::now() < t_end, "state {k} never answered");
            rogue.send(js);
            let resend = Instant::now() + Duration::from_millis(20);
            while !answered(&rogue) && Instant::now() < resend {
                std::thread::sleep(Duration::from_micros(100));
                let seen = &mut rogue.seen;
                rogue.commands.drain(|c| seen.push(*c)).unwrap();
            }
        }
        k += 1;
    }
    let o = finish(ctl);
    let s = read_summary(&out);
    let details: Vec<String> = events(&s).into_iter().map(|e| e.2).collect();
    for want in [
        "is not the step's time seq x period",
        "seq 1000400 where lockstep step 400 comes next",
    ] {
        assert!(
            details.iter().any(|d| d.contains(want)),
            "{want:?}: {}\n{details:?}",
            text(&o)
        );
    }
    // Every state was answered, the jumps with the safe action; the run lasted its 1001 steps.
    assert_eq!(s.ticks, 1001, "{}", text(&o));
    assert_eq!(s.ended_by, "duration");
    let d = s.duration_s;
    assert!(d <= 1.0 + 1e-9, "trajectory time {d}");
    let jumped = rogue.seen.iter().find(|c| c.state_seq == 300).unwrap();
    assert!(jumped.flags & command_flags::SAFE != 0, "{jumped:?}");
}

#[test]
fn ctrl_c_of_a_lockstep_run_stops_every_process_cleanly_with_exit_0() {
    use std::os::unix::process::CommandExt;
    let cfg = scenario("lewis_slotine_li.toml");
    let (inst, out) = (instance("ls-ctrl-c"), out_dir("ls-ctrl-c"));
    // A process group of its own, as a shell gives a foreground job: Ctrl-C signals all of it.
    let child = Command::new(ARMCTL)
        .args([
            "run",
            cfg.to_str().unwrap(),
            "--lockstep",
            "--duration",
            "600",
            "--instance",
            &inst,
        ])
        .args(["--out", out.to_str().unwrap()])
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_alive(&inst, "controller");
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: kill(2) on the process group of our own child.
    unsafe { libc::kill(-(child.id() as libc::pid_t), libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = read_summary(&out);
    assert_eq!(s.ended_by, "signal");
    assert!(s.fault.is_none(), "{:?}", s.fault);
    assert_no_leftovers(&inst);
}

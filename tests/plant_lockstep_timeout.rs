//! A lockstep plant-sim-node with no controller, against the real binary: `--peer-timeout` is
//! time on the monotonic clock (not a count of waits, which a SIGSTOP or an interrupted wait
//! shortens or stretches), and a stop request while it waits is a clean stop.

mod common;
use common::*;
use msgs::{names, JointState};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use transport::ipc::Endpoint;

fn lockstep_plant(inst: &str, peer_timeout: &str) -> Child {
    Command::new(PLANT)
        .args([
            "--config",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--instance",
            inst,
            "--lockstep",
            "--peer-timeout",
            peer_timeout,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn signal(c: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(c.id() as libc::pid_t, sig) }, 0);
}

/// Wait for the child to exit within `limit`; kill it and fail otherwise.
fn exit_within(mut c: Child, limit: Duration) -> Output {
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            let _ = c.kill();
            let o = c.wait_with_output().unwrap();
            panic!("still running after {limit:?}\n{}", text(&o));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    c.wait_with_output().unwrap()
}

/// Wait until the plant has published state 0 (re-sent every 100 ms until answered): it is
/// in its wait for the answer.
fn wait_for_state_0(inst: &str) {
    wait_alive(inst, "plant");
    let probe = Endpoint::new(inst, "probe").unwrap();
    let states = probe.subscriber::<JointState>(names::JOINT_STATE).unwrap();
    let mut seen = false;
    assert!(
        wait_until(within(20.0), || {
            states.drain(|_| seen = true).unwrap();
            seen
        }),
        "the plant published no state"
    );
}

#[test]
fn a_lockstep_plant_without_a_controller_gives_up_after_its_peer_timeout_in_wall_time() {
    let inst = instance("ls-timeout");
    let t0 = Instant::now();
    let plant = lockstep_plant(&inst, "1");
    let o = exit_within(plant, Duration::from_secs(20));
    let took = t0.elapsed().as_secs_f64();
    eprintln!("lockstep plant with --peer-timeout 1 and no controller exited after {took:.2} s");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no controller answered state 0 within 1.0 s"),
        "{}",
        text(&o)
    );
    // The timeout itself, plus start-up (loading, iceoryx2 ports) of a debug build.
    assert!((1.0..4.0).contains(&took), "exited after {took:.2} s");
    assert_no_leftovers(&inst);
}

#[test]
fn a_sigstop_does_not_shorten_or_stretch_the_peer_timeout() {
    // Stopped for 2 s of a 3 s timeout, then continued: it still gives up 3 s after it sent
    // state 0. Counting waits, the 2 s stopped were one wait and it ran to about 5 s.
    let inst = instance("ls-timeout-stop");
    let plant = lockstep_plant(&inst, "3");
    // Its timeout started at most about 100 ms before `t0`.
    wait_for_state_0(&inst);
    let t0 = Instant::now();
    signal(&plant, libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(2));
    signal(&plant, libc::SIGCONT);
    let o = exit_within(plant, Duration::from_secs(20));
    let took = t0.elapsed().as_secs_f64();
    eprintln!("lockstep plant with --peer-timeout 3, stopped for 2 s, exited after {took:.2} s");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no controller answered state 0 within 3.0 s"),
        "{}",
        text(&o)
    );
    assert!((2.5..4.5).contains(&took), "exited after {took:.2} s");
    assert_no_leftovers(&inst);
}

#[test]
fn sigterm_or_sigint_while_waiting_for_a_controller_is_a_clean_stop() {
    for (name, sig) in [("term", libc::SIGTERM), ("int", libc::SIGINT)] {
        let inst = instance(&format!("ls-stop-{name}"));
        let plant = lockstep_plant(&inst, "30");
        wait_alive(&inst, "plant");
        // Past a few retransmits, well inside the timeout.
        std::thread::sleep(Duration::from_millis(500));
        let t_sig = Instant::now();
        signal(&plant, sig);
        let o = exit_within(plant, Duration::from_secs(10));
        eprintln!(
            "lockstep plant stopped by signal {sig} while waiting: exited {:.3} s later",
            t_sig.elapsed().as_secs_f64()
        );
        assert_eq!(o.status.code(), Some(0), "signal {sig}\n{}", text(&o));
        assert!(
            !String::from_utf8_lossy(&o.stderr).contains("no controller answered"),
            "{}",
            text(&o)
        );
        assert_no_leftovers(&inst);
    }
}

#[test]
fn a_sigint_pending_through_a_sigstop_past_the_timeout_is_still_a_clean_stop() {
    // SIGINT arrives while the plant is stopped, past its timeout; both take effect at SIGCONT.
    // The stop request must win: it was made, and the timeout message would blame the
    // controller. Without a grace for the flag (ctrlc sets it from its own thread) about one
    // run in five reported the timeout; a few runs make that visible.
    for round in 0..4 {
        let inst = instance(&format!("ls-stop-pending-{round}"));
        let plant = lockstep_plant(&inst, "1");
        wait_for_state_0(&inst);
        signal(&plant, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(1500));
        signal(&plant, libc::SIGINT);
        signal(&plant, libc::SIGCONT);
        let o = exit_within(plant, Duration::from_secs(10));
        assert_eq!(o.status.code(), Some(0), "round {round}\n{}", text(&o));
        assert_no_leftovers(&inst);
    }
}

//! The operator stop end to end, against the real binaries: `armctl stop` puts a running
//! controller (real time and lockstep) into its safe state through the local control service,
//! the commands become the safe law tau = -K q' on the plant's measured velocity, it stays
//! there until `armctl resume`, and summary.json lists both transitions with their origin and
//! reason. A stop of an instance without a controller fails with exit 1 and says so.

mod common;
use common::*;
use msgs::{names, status_flags, ControllerStatus};
use records::{trace_flags, TraceRow};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use transport::ipc::{Endpoint, Sub};

/// The safe action's damping, N m s/rad; stale detection slowed so that a machine stall
/// does not make the run safe on its own.
const K: f64 = 15.0;

fn lewis_damped(tag: &str) -> PathBuf {
    let dir = out_dir(&format!("{tag}-cfg"));
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    let cfg = dir.join("s.toml");
    let extra = format!("[safety]\nsafe_action = \"damping\"\ndamping = [{K}, {K}]\nstale_periods = 500\n");
    std::fs::write(&cfg, format!("{good}\n{extra}")).unwrap();
    cfg
}

/// `armctl run` in a process group of its own, killed (group) if the test fails.
struct Run(Option<Child>);

impl Run {
    fn start(cfg: &Path, inst: &str, out: &Path, extra: &[&str]) -> Self {
        let child = Command::new(ARMCTL)
            .args(["run", cfg.to_str().unwrap(), "--instance", inst, "--no-monitor"])
            .args(["--out", out.to_str().unwrap()])
            .args(extra)
            .process_group(0)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self(Some(child))
    }
    fn signal(&self, sig: libc::c_int) {
        if let Some(c) = &self.0 {
            // SAFETY: kill(2) on the process group of our own child.
            unsafe { libc::kill(-(c.id() as libc::pid_t), sig) };
        }
    }
    fn finish(mut self) -> Output {
        self.0.take().unwrap().wait_with_output().unwrap()
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            // SAFETY: as above.
            unsafe { libc::kill(-(c.id() as libc::pid_t), libc::SIGKILL) };
            let _ = c.wait();
        }
    }
}

fn armctl(args: &[&str]) -> Output {
    Command::new(ARMCTL).args(args).output().unwrap()
}

/// The newest status within `secs` that satisfies `cond`, and when it was seen.
fn status_until(
    sub: &Sub<ControllerStatus>,
    secs: f64,
    cond: impl Fn(&ControllerStatus) -> bool,
) -> Option<ControllerStatus> {
    let mut hit = None;
    wait_until(within(secs), || {
        if let Ok(Some(s)) = sub.latest() {
            if cond(&s) {
                hit = Some(s);
            }
        }
        hit.is_some()
    });
    hit
}

fn operator_stopped(s: &ControllerStatus) -> bool {
    s.flags & status_flags::SAFE_STATE != 0 && s.safe_reason == arm_core::safety::SafeReason::OperatorStop as u32
}

#[test]
fn a_realtime_run_stopped_by_armctl_stop_commands_the_safe_law_until_resumed() {
    let cfg = lewis_damped("ctl-rt");
    let (inst, out) = (instance("ctl-rt"), out_dir("ctl-rt"));
    let run = Run::start(&cfg, &inst, &out, &["--duration", "8"]);
    wait_alive(&inst, "controller");
    let ep = Endpoint::new(&inst, "observer").unwrap();
    let status: Sub<ControllerStatus> = ep.subscriber(names::CONTROLLER_STATUS).unwrap();
    // Running: a status with the law in charge.
    assert!(
        status_until(&status, 20.0, |s| s.t > 1.0 && s.flags & status_flags::SAFE_STATE == 0).is_some(),
        "the run never reached t = 1 s in its normal state"
    );
    let t0 = Instant::now();
    let o = armctl(&["stop", "--instance", &inst, "--reason", "test stop"]);
    let answered = t0.elapsed();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.starts_with(&format!("stop: instance {inst}: safe (operator stop) at t=")),
        "{line}"
    );
    let seen = status_until(&status, 2.0, operator_stopped);
    let to_status = t0.elapsed();
    eprintln!(
        "armctl stop answered in {:.1} ms; a status said operator stop {:.1} ms after the request",
        answered.as_secs_f64() * 1e3,
        to_status.as_secs_f64() * 1e3
    );
    let stopped_at = seen.expect("no status with the operator stop within 2 s").t;
    // It stays stopped: every status for a second says so.
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_secs(1) {
        if let Some(s) = status.latest().unwrap() {
            assert!(operator_stopped(&s), "left the operator stop by itself: {s:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // A query changes nothing; a second stop is accepted as such.
    let q = armctl(&["stop", "--instance", &inst, "--json"]);
    assert_eq!(q.status.code(), Some(0), "{}", text(&q));
    let v: serde_json::Value = serde_json::from_slice(&q.stdout).unwrap();
    assert_eq!(
        (&v["accepted"], &v["safe"], &v["safe_reason"], &v["message"]),
        (
            &serde_json::json!(true),
            &serde_json::json!(true),
            &serde_json::json!("operator stop"),
            &serde_json::json!("already stopped")
        )
    );
    let r = armctl(&["resume", "--instance", &inst]);
    assert_eq!(r.status.code(), Some(0), "{}", text(&r));
    assert!(
        String::from_utf8_lossy(&r.stdout).starts_with(&format!("resume: instance {inst}: normal at t=")),
        "{}",
        text(&r)
    );
    let resumed = status_until(&status, 2.0, |s| s.flags & status_flags::SAFE_STATE == 0)
        .expect("no normal status within 2 s of the resume");
    drop(status);
    drop(ep);
    let o = run.finish();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = read_summary(&out);
    assert!(s.fault.is_none(), "{:?}", s.fault);
    let ev = events(&s);
    let stop_ev = ev
        .iter()
        .find(|e| e.1 == "safe" && e.2 == "operator stop (local: test stop)")
        .unwrap_or_else(|| panic!("no operator stop event: {ev:?}"));
    let resume_ev = ev
        .iter()
        .find(|e| e.1 == "resumed" && e.2 == "operator resume (local)")
        .unwrap_or_else(|| panic!("no operator resume event: {ev:?}"));
    assert!(resume_ev.0 > stop_ev.0);
    assert_eq!(
        s.safety.reasons.get("operator stop"),
        Some(&1),
        "{:?}",
        s.safety.reasons
    );
    // The trace: from the stop to the resume every tick is safe and its torque is the safe law
    // on the measured velocity, tau = -K q' (each joint only removes energy: tau_i q'_i <= 0).
    let (_, rows) = complete_rows::<TraceRow>(&out.join("trace.csv"));
    let window: Vec<&TraceRow> = rows
        .iter()
        .filter(|r| r.t > stopped_at + 0.05 && r.t < resumed.t - 0.05)
        .collect();
    assert!(window.len() > 500, "{} ticks between stop and resume", window.len());
    let mut worst: f64 = 0.0;
    for r in &window {
        assert!(
            r.flags & trace_flags::SAFE != 0,
            "a tick in the stop was not safe: t = {}",
            r.t
        );
        if r.flags & trace_flags::CLIPPED != 0 {
            continue;
        }
        for j in 0..2 {
            worst = worst.max((r.tau[j] + K * r.qd[j]).abs());
            assert!(r.tau[j] * r.qd[j] <= 0.0, "joint {j} gains energy at t = {}", r.t);
        }
    }
    let moving = window
        .iter()
        .map(|r| r.qd[0].abs().max(r.qd[1].abs()))
        .fold(0.0, f64::max);
    eprintln!(
        "{} safe ticks between stop and resume: max |tau + K q'| = {worst:.2e} N m, max |q'| = {moving:.3} rad/s",
        window.len()
    );
    assert!(worst < 1e-9, "the safe command is not -K q': off by {worst}");
    assert!(
        moving > 1e-3,
        "the arm never moved in the stop: the check saw no velocity"
    );
    // After the resume the law runs again.
    assert!(rows
        .iter()
        .any(|r| r.t > resumed.t + 0.1 && r.flags & trace_flags::SAFE == 0));
    assert_no_leftovers(&inst);
}

#[test]
fn a_lockstep_run_can_be_stopped_and_ends_cleanly() {
    let cfg = lewis_damped("ctl-ls");
    let (inst, out) = (instance("ctl-ls"), out_dir("ctl-ls"));
    let run = Run::start(&cfg, &inst, &out, &["--lockstep", "--duration", "600"]);
    wait_alive(&inst, "controller");
    let ep = Endpoint::new(&inst, "observer").unwrap();
    let status: Sub<ControllerStatus> = ep.subscriber(names::CONTROLLER_STATUS).unwrap();
    assert!(
        status_until(&status, 20.0, |s| s.t > 0.5).is_some(),
        "no status past t = 0.5 s"
    );
    let o = armctl(&["stop", "--instance", &inst, "--reason", "lockstep"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let seen = status_until(&status, 2.0, operator_stopped).expect("no operator stop status in lockstep");
    // Simulated time goes on (every state is answered, with the safe action) and it stays stopped.
    let later = status_until(&status, 5.0, |s| s.t > seen.t + 1.0).expect("lockstep stopped stepping");
    assert!(operator_stopped(&later), "{later:?}");
    drop(status);
    drop(ep);
    run.signal(libc::SIGINT);
    let o = run.finish();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = read_summary(&out);
    assert_eq!(s.safety.final_state, "safe (operator stop)");
    assert!(s.fault.is_none(), "{:?}", s.fault);
    assert!(events(&s)
        .iter()
        .any(|e| e.1 == "safe" && e.2 == "operator stop (local: lockstep)"));
    assert_no_leftovers(&inst);
}

#[test]
fn stopping_an_instance_without_a_controller_fails_with_exit_1_and_says_so() {
    let inst = instance("ctl-none");
    let o = armctl(&["stop", "--instance", &inst]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr).trim(),
        format!("stop: no controller on instance {inst}")
    );
    let o = armctl(&["resume", "--instance", &inst, "--zenoh", "tcp/127.0.0.1:9"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("resume is local only"));
    let long = "x".repeat(65);
    let o = armctl(&["stop", "--instance", &inst, "--reason", &long]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

//! The Python bridge (bridges/python/link1_bridge.py) in place of plant-sim-node: the unchanged
//! controller-node binary controls it over iceoryx2, in lockstep (deterministic, compared with
//! plant-sim-node) and in real time (loose bounds, no timing assertions).
//!
//! The bridge needs the iceoryx2 Python wheel: a venv is created once under the target directory
//! (`python3 -m venv`, `pip install -r bridges/python/requirements.txt`). Without network the
//! tests fail with that message; they do not skip.

mod common;
use common::*;
use serde_json::Value;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const SCENARIO: &str = "pendulum_slotine_li.toml";

/// The two runs of this file take turns: a lockstep run keeps both cores busy, which would
/// starve a real-time run beside it on a 2-core machine.
static ONE_RUN_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_run_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_RUN_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// The venv's python, with iceoryx2 from the bridge's requirements.txt.
fn venv_python() -> PathBuf {
    python_venv(
        "python-bridge-venv",
        "bridges/python/requirements.txt",
        "import iceoryx2",
    )
}

/// A child process killed (and reaped) if the test panics before waiting for it.
struct Proc {
    child: Option<Child>,
    log: PathBuf,
}

impl Proc {
    fn wait(mut self, within: Duration) -> (std::process::ExitStatus, String) {
        let mut child = self.child.take().unwrap();
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > within {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "{} did not exit within {within:?}\n{}",
                    self.log.display(),
                    std::fs::read_to_string(&self.log).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        (status, std::fs::read_to_string(&self.log).unwrap_or_default())
    }

    fn signal(&self, sig: i32) {
        let pid = self.child.as_ref().unwrap().id() as i32;
        // SAFETY: kill(2) on our own, not yet reaped, child.
        assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Start a plant (the Python bridge or plant-sim-node) with its output in `out/<name>.log`.
fn spawn_plant(program: &Path, pre: &[&str], args: &[&str], out: &Path, name: &str) -> Proc {
    let log = out.join(format!("{name}.log"));
    let f = File::create(&log).unwrap();
    let child = Command::new(program)
        .args(pre)
        .args(args)
        .stdout(f.try_clone().unwrap())
        .stderr(f)
        .stdin(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
    Proc {
        child: Some(child),
        log,
    }
}

fn bridge_script() -> String {
    repo()
        .join("bridges/python/link1_bridge.py")
        .to_str()
        .unwrap()
        .to_string()
}

fn controller(inst: &str, out: &Path, extra: &[&str]) -> records::Summary {
    let cfg = scenario(SCENARIO);
    let o = run(Command::new(CONTROLLER)
        .args(["--config", cfg.to_str().unwrap(), "--instance", inst, "--out"])
        .arg(out)
        .args(["--peer-timeout", "20"])
        .args(extra));
    assert!(o.status.success(), "controller-node failed\n{}", text(&o));
    read_summary(out)
}

fn read_json(p: &Path) -> Value {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap()
}

fn tail(s: &records::Summary) -> f64 {
    s.tracking.tail_max_abs_rad[0]
}

/// The trace's rows as numbers (t, seq, state_seq, q1, qd1, q_des1, qd_des1, tau1, theta^...).
fn trace(dir: &Path) -> Vec<Vec<f64>> {
    let (_, rows) = records::csv::Reader::<records::TraceRow>::read_all(&dir.join("trace.csv")).unwrap();
    rows.into_iter()
        .map(|r| {
            let mut v = vec![r.t, r.seq as f64, r.state_seq as f64];
            for x in [&r.q, &r.qd, &r.q_des, &r.qd_des, &r.tau, &r.theta] {
                v.extend_from_slice(x);
            }
            v.push(f64::from(r.flags));
            v
        })
        .collect()
}

/// Lockstep: the Python bridge and plant-sim-node, each controlled by controller-node, give the
/// same run (the bridge integrates with the same RK4 in the same operation order).
#[test]
fn lockstep_python_bridge_tracks_like_plant_sim_node() {
    let python = venv_python();
    let _turn = one_run_at_a_time();
    let secs = "10";
    let cfg = scenario(SCENARIO);
    let common = ["--config", cfg.to_str().unwrap(), "--lockstep", "--duration", secs];

    // Python bridge.
    let out_py = out_dir("pyb-ls");
    let inst_py = instance("pyb-ls");
    let bridge_json = out_py.join("bridge.json");
    let bridge = spawn_plant(
        &python,
        &[&bridge_script()],
        &[
            &common[..],
            &["--instance", &inst_py, "--json-summary", bridge_json.to_str().unwrap()],
        ]
        .concat(),
        &out_py,
        "bridge",
    );
    let py = controller(&inst_py, &out_py.join("ctl"), &["--lockstep", "--duration", secs]);
    let (st, log) = bridge.wait(Duration::from_secs(30));
    assert!(st.success(), "bridge failed: {st:?}\n{log}");
    assert_no_leftovers(&inst_py);

    // plant-sim-node, same scenario.
    let out_sim = out_dir("pyb-ls-sim");
    let inst_sim = instance("pyb-ls-sim");
    let plant = spawn_plant(
        Path::new(PLANT),
        &[],
        &[&common[..], &["--instance", &inst_sim]].concat(),
        &out_sim,
        "plant",
    );
    let sim = controller(&inst_sim, &out_sim.join("ctl"), &["--lockstep", "--duration", secs]);
    let (st, log) = plant.wait(Duration::from_secs(30));
    assert!(st.success(), "plant-sim-node failed: {st:?}\n{log}");
    assert_no_leftovers(&inst_sim);

    // The controller ran the whole run against the bridge, without rejecting or missing states.
    for s in [&py, &sim] {
        assert_eq!(s.mode, "lockstep");
        assert_eq!(s.ticks, 10001);
        assert_eq!(s.ended_by, "end_of_run");
        assert_eq!(s.rejected_states, 0);
        assert_eq!(s.stale_ticks, 0);
    }
    let b = read_json(&bridge_json);
    assert_eq!(b["states"], 10001, "{b}");
    assert_eq!(b["commands"], 10001, "{b}");
    assert_eq!(b["rejected_commands"], 0, "{b}");
    assert_eq!(b["timeout_periods"], 0, "{b}");

    // Convergence: the tracking error of the last 20 % is a small fraction of the transient's
    // (Slotine-Li from theta^ = 0: the error decays), and it is the simulator's.
    let (tp, ts) = (tail(&py), tail(&sim));
    let max_err = py.tracking.max_abs_rad[0];
    assert!(tp < 0.1 * max_err, "no convergence: tail {tp} rad vs max {max_err} rad");
    assert!(tp < 2e-3, "tail max |q~| = {tp} rad");
    assert!(
        (tp - ts).abs() <= 1e-9,
        "bridge tail {tp} rad vs plant-sim-node {ts} rad"
    );

    // Row by row, the two runs agree (in practice bit for bit: same libm sin, same operations).
    let (rp, rs) = (trace(&out_py.join("ctl")), trace(&out_sim.join("ctl")));
    assert_eq!(rp.len(), rs.len());
    let mut worst = 0.0f64;
    for (a, b) in rp.iter().zip(&rs) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-9, "bridge and plant-sim-node traces differ by up to {worst}");
    // And the estimates moved from zero the same way.
    let (fp, fs) = (py.estimates.final_.clone(), sim.estimates.final_.clone());
    assert!(fp.iter().any(|x| *x != 0.0), "{fp:?}");
    for (x, y) in fp.iter().zip(&fs) {
        assert!((x - y).abs() < 1e-9, "estimates {fp:?} vs {fs:?}");
    }
}

/// Real time: a few seconds at 1 kHz with the bridge on the wall clock. Loose bounds only; the
/// bridge is stopped with SIGTERM and must release its shared memory.
#[test]
fn realtime_python_bridge_is_controlled_and_stops_cleanly_on_sigterm() {
    let python = venv_python();
    let _turn = one_run_at_a_time();
    let cfg = scenario(SCENARIO);
    let out = out_dir("pyb-rt");
    let inst = instance("pyb-rt");
    let bridge_json = out.join("bridge.json");
    // No --duration: it runs until SIGTERM.
    let bridge = spawn_plant(
        &python,
        &[&bridge_script()],
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--json-summary",
            bridge_json.to_str().unwrap(),
        ],
        &out,
        "bridge",
    );
    let s = controller(&inst, &out.join("ctl"), &["--duration", "4"]);
    bridge.signal(libc::SIGTERM);
    let (st, log) = bridge.wait(Duration::from_secs(10));
    assert!(st.success(), "bridge did not stop cleanly on SIGTERM: {st:?}\n{log}");
    assert_no_leftovers(&inst);

    assert_eq!(s.mode, "realtime");
    assert_eq!(s.ended_by, "duration");
    let ticks = s.ticks;
    assert!(ticks > 1000, "{ticks} ticks in 4 s");
    // No storms: the controller took the bridge's states (never rejected one), mostly fresh.
    assert_eq!(s.rejected_states, 0, "{s:?}");
    let stale = s.stale_ticks;
    assert!(stale < ticks / 3, "{stale} of {ticks} ticks found no fresh state");
    // The bridge's PlantTiming reached the controller.
    assert_plant_timing_reached(&s);
    let b = read_json(&bridge_json);
    assert_eq!(b["rejected_commands"], 0, "{b}");
    assert!(b["commands"].as_u64().unwrap() > ticks / 2, "{b}");
    assert!(b["sensor_to_actuation"]["count"].as_u64().unwrap() > 0, "{b}");
    // Tracking converges (loosely: real time on a shared machine): the error of the last 20 %
    // is well below the transient's, and the estimates moved.
    let (tp, max_err) = (tail(&s), s.tracking.max_abs_rad[0]);
    assert!(
        tp < 0.5 * max_err && tp < 0.05,
        "tail max |q~| {tp} rad, max {max_err} rad; stale {stale}/{ticks}, stalls {:?}, bridge {b}",
        s.stalls
    );
    assert!(
        estimates_moved(&out.join("ctl").join("trace.csv")),
        "estimates never moved"
    );
    eprintln!(
        "python bridge, real time: tail max |q~| {tp:.2e} rad, stale {stale}/{ticks}, controller state_age p50 {} us p99 {} us, bridge sensor-to-actuation p50 {} ns p99 {} ns",
        s.timing.state_age_us.p50,
        s.timing.state_age_us.p99,
        b["sensor_to_actuation"]["p50_ns"],
        b["sensor_to_actuation"]["p99_ns"]
    );
}

/// The Python bridge passes `armctl conformance` (rejections, watchdog, rate, handshake).
#[test]
fn python_bridge_conforms() {
    let python = venv_python();
    let _turn = one_run_at_a_time();
    let cfg = scenario(SCENARIO);
    let out = out_dir("pyb-conf");
    let inst = instance("pyb-conf");
    let bridge = spawn_plant(
        &python,
        &[&bridge_script()],
        &["--config", cfg.to_str().unwrap(), "--instance", &inst],
        &out,
        "bridge",
    );
    let (pass, report, _) = conformance(&inst, "pyb-conf");
    bridge.signal(libc::SIGTERM);
    let (st, log) = bridge.wait(Duration::from_secs(10));
    assert!(
        pass,
        "the Python bridge fails the conformance check:\n{report}\nbridge log:\n{log}"
    );
    assert!(st.success(), "{st:?}\n{log}");
    assert_no_leftovers(&inst);
}

/// The bridge refuses a scenario whose arm it does not simulate, before touching iceoryx2.
#[test]
fn bridge_refuses_other_arms() {
    let python = venv_python();
    let o = run(Command::new(&python).arg(bridge_script()).args([
        "--config",
        scenario("lewis_slotine_li.toml").to_str().unwrap(),
        "--instance",
        &instance("pyb-refuse"),
    ]));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("only 'link1'"),
        "{}",
        text(&o)
    );
    assert_no_leftovers(&instance("pyb-refuse"));
}

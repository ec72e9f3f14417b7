//! An outside client: Python with the eclipse-zenoh package and bindings/python/armctl_wire.py
//! only (tests/zenoh/client.py) reads a real instance's JointStates through `armctl gateway`
//! over loopback TCP, and sees the gateway's liveliness token come and go.

mod common;

use common::{instance, out_dir, python_venv, scenario, wait_alive, within, ARMCTL};
use msgs::JointState;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// The children of this test, killed on every way out (also a failed assertion).
struct Kill(Vec<Child>);

impl Drop for Kill {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn sigterm(c: &Child) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
}

/// Wait for a child's exit with a deadline; its status.
fn wait_exit(c: &mut Child, secs: f64) -> std::process::ExitStatus {
    let deadline = within(secs);
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            return st;
        }
        assert!(Instant::now() < deadline, "pid {} did not exit within {secs} s", c.id());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Every JointState of the instance as its own shared memory carries it (a deep subscriber,
/// like a recorder's): seq -> (dof, q), until `stop`.
fn shared_memory_states(inst: &str, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<HashMap<u64, (u32, Vec<f64>)>> {
    let inst = inst.to_string();
    let (ready, started) = mpsc::channel();
    let h = std::thread::spawn(move || {
        let ep = transport::ipc::Endpoint::new(&inst, "test-probe").unwrap();
        let sub = ep.deep_subscriber::<JointState>(msgs::names::JOINT_STATE).unwrap();
        ready.send(()).unwrap();
        let mut seen = HashMap::new();
        while !stop.load(Ordering::Relaxed) {
            sub.drain(usize::MAX, |js| {
                seen.insert(js.seq, (js.dof, js.q[..js.dof as usize].to_vec()));
            })
            .unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
        seen
    });
    started.recv().unwrap();
    h
}

#[test]
fn a_python_client_decodes_joint_states_from_the_gateway_and_sees_its_token() {
    let python = python_venv("zenoh-venv", "tests/zenoh/requirements.txt", "import zenoh");
    let inst = instance("zpy");
    let out = out_dir("zpy");
    let host = "pyhost";
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let stop = Arc::new(AtomicBool::new(false));
    let states = shared_memory_states(&inst, stop.clone());
    let mut kids = Kill(Vec::new());

    // A real-time run long enough for Python to start; stopped with SIGTERM at the end.
    kids.0.push(
        Command::new(ARMCTL)
            .args(["run", scenario("lewis_slotine_li.toml").to_str().unwrap()])
            .args(["--instance", &inst, "--no-monitor", "--duration", "60", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_alive(&inst, "controller");
    kids.0.push(
        Command::new(ARMCTL)
            .args([
                "gateway",
                "--instance",
                &inst,
                "--host",
                host,
                "--zenoh-listen",
                &endpoint,
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let client = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/zenoh/client.py");
    let count = 200;
    let py_log = out.join("client.stderr");
    let mut py = Command::new(&python)
        .arg(&client)
        .args([&endpoint, host, &inst, &count.to_string()])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&py_log).unwrap())
        .spawn()
        .unwrap();
    let (tx, lines) = mpsc::channel::<serde_json::Value>();
    let stdout = py.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines() {
            let l = l.unwrap();
            let v = serde_json::from_str(&l).unwrap_or_else(|e| panic!("client.py printed {l:?}: {e}"));
            if tx.send(v).is_err() {
                return;
            }
        }
    });
    kids.0.push(py);
    let next = |what: &str| {
        lines.recv_timeout(Duration::from_secs(60)).unwrap_or_else(|_| {
            let err = std::fs::read_to_string(&py_log).unwrap_or_default();
            panic!("client.py printed no {what} within 60 s; its stderr:\n{err}")
        })
    };

    let token = next("token");
    assert_eq!(token["token"], format!("armctl/{host}/{inst}"), "{token}");
    let key = format!("armctl/{host}/{inst}/{}", msgs::names::JOINT_STATE);
    let mut samples = Vec::new();
    for _ in 0..count {
        samples.push(next("sample"));
    }

    // Stopping the gateway takes its token away, and the client sees that.
    let mut gw = kids.0.remove(1);
    sigterm(&gw);
    let st = wait_exit(&mut gw, 10.0);
    let mut gw_log = String::new();
    let _ = std::io::Read::read_to_string(gw.stderr.as_mut().unwrap(), &mut gw_log);
    assert_eq!(st.code(), Some(0), "the gateway's exit on SIGTERM; its log:\n{gw_log}");
    assert_eq!(next("token gone")["token"], "gone");
    let py = kids.0.last_mut().unwrap();
    assert_eq!(wait_exit(py, 10.0).code(), Some(0), "client.py's exit");
    sigterm(&kids.0[0]);
    wait_exit(&mut kids.0[0], 20.0);
    stop.store(true, Ordering::Relaxed);
    let states = states.join().unwrap();
    assert!(!states.is_empty(), "the shared-memory probe saw no JointState");

    // Every sample Python decoded is the instance's own JointState of that seq, q bit for bit
    // up to the JSON text's rounding; seq and the gateway's count increase.
    let (mut prev_seq, mut prev_gw) = (None::<u64>, 0u64);
    let mut moved = false;
    for s in &samples {
        assert_eq!(s["key"], key.as_str());
        assert_eq!(s["wire_version"], msgs::WIRE_VERSION);
        let seq = s["seq"].as_u64().unwrap();
        let gw_seq = s["gateway_seq"].as_u64().unwrap();
        assert!(prev_seq.is_none_or(|p| seq > p), "seq {seq} after {prev_seq:?}");
        assert!(gw_seq > prev_gw, "gateway seq {gw_seq} after {prev_gw}");
        (prev_seq, prev_gw) = (Some(seq), gw_seq);
        let (dof, q) = states
            .get(&seq)
            .unwrap_or_else(|| panic!("seq {seq} is not a JointState of the instance"));
        assert_eq!(s["dof"].as_u64(), Some(*dof as u64), "{s}");
        let pq: Vec<f64> = s["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(pq.len(), q.len(), "{s}");
        for (a, b) in pq.iter().zip(q) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "seq {seq}: q {pq:?} vs {q:?}"
            );
        }
        moved |= pq
            != samples[0]["q"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect::<Vec<_>>();
    }
    assert!(moved, "every decoded q is the same: {}", samples[0]);
}

//! The nodes as systemd services, with the real binaries: the sd_notify messages on a socket
//! the test owns (NOTIFY_SOCKET), a clean stop on SIGTERM, `armctl doctor`'s verdict lines,
//! and the shipped unit files under `systemd-analyze verify`.

mod common;

use common::{instance, out_dir, scenario, text, ARMCTL, CONTROLLER, PLANT};
use std::io::Read;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Every datagram received, with when.
type Log = Arc<Mutex<Vec<(Instant, String)>>>;

/// A notify socket of the test's own, read by a thread into the log.
fn notify_socket(dir: &Path) -> (PathBuf, Log) {
    let path = dir.join("notify.sock");
    let _ = std::fs::remove_file(&path);
    let sock = UnixDatagram::bind(&path).unwrap();
    let log: Log = Arc::default();
    let l = log.clone();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 4096];
        while let Ok(n) = sock.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            l.lock().unwrap().push((Instant::now(), text));
        }
    });
    (path, log)
}

/// A node with a clean environment: no service manager of the test runner's leaks in.
fn node(bin: &str, args: &[&str], notify: Option<&Path>) -> Child {
    let mut c = Command::new(bin);
    c.args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID")
        .env_remove("JOURNAL_STREAM")
        .env("ARMCTL_LOG", "text")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(p) = notify {
        // 1 s: pings every 250 ms while the loop woke within the last 500 ms.
        c.env("NOTIFY_SOCKET", p).env("WATCHDOG_USEC", "1000000");
    }
    c.spawn().unwrap()
}

/// The lines (one per state) of every datagram received within [from, to).
fn lines(log: &Log, from: Instant, to: Instant) -> Vec<String> {
    log.lock()
        .unwrap()
        .iter()
        .filter(|(t, _)| *t >= from && *t < to)
        .flat_map(|(_, m)| m.lines().map(str::to_string).collect::<Vec<_>>())
        .collect()
}

fn first(log: &Log, what: &str) -> Option<Instant> {
    log.lock()
        .unwrap()
        .iter()
        .find(|(_, m)| m.lines().any(|l| l == what))
        .map(|(t, _)| *t)
}

fn signal(c: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, sig) };
}

fn stderr_of(c: &mut Child) -> String {
    let mut s = String::new();
    c.stderr.take().unwrap().read_to_string(&mut s).unwrap();
    s
}

/// The STATUS= text the controller sends: "<state>; law <law>; <rate> Hz; <n> ticks", the state
/// "normal" or "safe (<reason>)".
fn controller_status(line: &str) -> Option<(String, u64)> {
    let text = line.strip_prefix("STATUS=")?;
    let parts: Vec<&str> = text.split("; ").collect();
    let [state, law, rate, ticks] = parts[..] else {
        return None;
    };
    let ok_state = state == "normal" || (state.starts_with("safe (") && state.ends_with(')'));
    if !ok_state || law != "law pd_gravity" || rate != "1000 Hz" {
        return None;
    }
    Some((state.to_string(), ticks.strip_suffix(" ticks")?.parse().ok()?))
}

#[test]
fn controller_notifies_ready_after_the_handshake_pings_while_alive_and_stops_cleanly() {
    let inst = instance("daemon-notify");
    let dir = out_dir("daemon-notify");
    let (sock, log) = notify_socket(&dir);
    let summary = dir.join("summary.json");
    let cfg = scenario("lewis_pd.toml");
    let mut ctl = node(
        CONTROLLER,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--forever",
            "--summary",
            summary.to_str().unwrap(),
        ],
        Some(&sock),
    );
    // The controller is up, its ports open, no plant yet: it must not be ready.
    common::wait_alive(&inst, "controller");
    std::thread::sleep(Duration::from_millis(1500));
    let plant_started = Instant::now();
    assert_eq!(
        first(&log, "READY=1"),
        None,
        "READY=1 before the plant ran: {:?}",
        lines(&log, plant_started - Duration::from_secs(60), plant_started)
    );
    let mut plant = node(PLANT, &["--config", cfg.to_str().unwrap(), "--instance", &inst], None);
    let ready = common::poll(30.0, || first(&log, "READY=1")).expect("READY=1 after the plant started");
    assert!(ready > plant_started);

    // Running: STATUS with the safe state, watchdog pings.
    std::thread::sleep(Duration::from_millis(2500));
    let now = Instant::now();
    let running = lines(&log, ready, now);
    let statuses: Vec<(String, u64)> = running.iter().filter_map(|l| controller_status(l)).collect();
    assert!(statuses.len() >= 2, "STATUS lines: {running:?}");
    assert!(statuses.iter().any(|(s, _)| s == "normal"), "{statuses:?}");
    assert!(
        statuses.last().unwrap().1 > statuses[0].1,
        "ticks advance: {statuses:?}"
    );
    let pings = |from, to| lines(&log, from, to).iter().filter(|l| *l == "WATCHDOG=1").count();
    let alive = pings(ready, now);
    assert!(alive >= 4, "{alive} WATCHDOG=1 in 2.5 s: {running:?}");

    // Stalled: no ping while stopped (after the one in flight).
    signal(&ctl, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(200));
    let stopped = Instant::now();
    std::thread::sleep(Duration::from_millis(1500));
    let during = pings(stopped, Instant::now());
    signal(&ctl, libc::SIGCONT);
    assert_eq!(during, 0, "WATCHDOG=1 while the controller was stopped");
    let resumed = Instant::now();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(pings(resumed, Instant::now()) >= 2, "pings resume after SIGCONT");

    // SIGTERM: STOPPING=1, exit 0, summary written, the last command the safe action.
    let term = Instant::now();
    signal(&ctl, libc::SIGTERM);
    let status = ctl.wait().unwrap();
    let took = term.elapsed();
    let ctl_log = stderr_of(&mut ctl);
    std::thread::sleep(Duration::from_millis(300));
    signal(&plant, libc::SIGTERM);
    plant.wait().unwrap();
    let plant_log = stderr_of(&mut plant);
    assert_eq!(status.code(), Some(0), "controller:\n{ctl_log}\nplant:\n{plant_log}");
    assert!(
        took < Duration::from_secs(10),
        "stop took {took:?} (TimeoutStopSec=10s)"
    );
    assert!(
        lines(&log, term, Instant::now()).iter().any(|l| l == "STOPPING=1"),
        "{:?}",
        lines(&log, term, Instant::now())
    );
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["ended_by"], "signal", "{s}");
    assert_eq!(s["mode"], "realtime");
    assert!(s["duration_s"].as_f64().unwrap() > 4.0, "{}", s["duration_s"]);
    // The plant saw the controller's FINAL command (sent with the SAFE flag, the safe action).
    assert!(
        plant_log.contains("controller ended its run: brakes on"),
        "plant:\n{plant_log}"
    );
    assert!(ctl_log.contains(" controller-node: "), "{ctl_log}");
    common::assert_no_leftovers(&inst);
}

#[test]
fn plant_notifies_ready_once_announced_and_nothing_happens_without_a_socket() {
    let inst = instance("daemon-plant");
    let dir = out_dir("daemon-plant");
    let (sock, log) = notify_socket(&dir);
    let cfg = scenario("lewis_pd.toml");
    let mut plant = node(
        PLANT,
        &["--config", cfg.to_str().unwrap(), "--instance", &inst],
        Some(&sock),
    );
    common::poll(30.0, || first(&log, "READY=1")).expect("plant READY=1");
    std::thread::sleep(Duration::from_millis(1200));
    let all = lines(&log, Instant::now() - Duration::from_secs(120), Instant::now());
    assert!(all.iter().any(|l| l.starts_with("STATUS=lewis")), "{all:?}");
    assert!(all.iter().filter(|l| *l == "WATCHDOG=1").count() >= 2, "{all:?}");
    signal(&plant, libc::SIGTERM);
    assert_eq!(plant.wait().unwrap().code(), Some(0));
    // Without NOTIFY_SOCKET: the same run, no message anywhere, the same clean exit.
    let mut quiet = node(
        PLANT,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "0.5",
        ],
        None,
    );
    assert_eq!(quiet.wait().unwrap().code(), Some(0), "{}", stderr_of(&mut quiet));
    common::assert_no_leftovers(&inst);
}

#[test]
fn forever_conflicts_with_a_duration_or_lockstep() {
    let cfg = scenario("lewis_pd.toml");
    for extra in [&["--duration", "1"][..], &["--lockstep"][..]] {
        let o = Command::new(CONTROLLER)
            .args(["--config", cfg.to_str().unwrap(), "--forever"])
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    }
}

/// `OK   name: seen` / `WARN name: seen; fix: what` / `FAIL ...`: (level, name, fix).
fn verdict(line: &str) -> Option<(&str, &str, &str)> {
    let (word, rest) = line.split_at_checked(5)?;
    let level = word.trim_end();
    if !["OK", "WARN", "FAIL"].contains(&level) || word.len() - level.len() < 1 {
        return None;
    }
    let (name, rest) = rest.split_once(": ")?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
        return None;
    }
    let fix = rest.split_once("; fix: ").map_or("", |(_, f)| f);
    if level != "OK" && fix.is_empty() {
        return None;
    }
    Some((level, name, fix))
}

const CHECKS: [&str; 9] = [
    "preempt_rt",
    "rlimit_rtprio",
    "rlimit_memlock",
    "cpu_isolation",
    "cpu_governor",
    "timer_slack",
    "shared_memory",
    "clock_source",
    "loop",
];

#[test]
fn doctor_prints_one_parsable_verdict_per_check_and_fails_on_an_impossible_request() {
    let cfg = scenario("lewis_pd.toml");
    let o = Command::new(ARMCTL)
        .args(["doctor", "--seconds", "1", "--config", cfg.to_str().unwrap()])
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let parsed: Vec<_> = out
        .lines()
        .map(|l| verdict(l).unwrap_or_else(|| panic!("unparsable: {l:?}\n{}", text(&o))))
        .collect();
    let names: Vec<&str> = parsed.iter().map(|v| v.1).collect();
    assert_eq!(names, CHECKS, "{}", text(&o));
    let failed = parsed.iter().any(|v| v.0 == "FAIL");
    assert_eq!(o.status.code(), Some(if failed { 1 } else { 0 }), "{}", text(&o));
    println!("{out}");

    // A CPU that does not exist: FAIL on cpu_isolation, exit 1; the same in JSON.
    let dir = out_dir("daemon-doctor");
    let bad = dir.join("far_cpu.toml");
    let mut t = std::fs::read_to_string(&cfg).unwrap();
    t += "\n[realtime]\ncpu_affinity = [1000]\n";
    std::fs::write(&bad, t).unwrap();
    let o = Command::new(ARMCTL)
        .args([
            "doctor",
            "--seconds",
            "0.2",
            "--json",
            "--config",
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)));
    let iso = v
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "cpu_isolation")
        .unwrap();
    assert_eq!(iso["level"], "FAIL", "{iso}");
    assert!(iso["seen"].as_str().unwrap().contains("[1000]"), "{iso}");

    // Bad input: exit 2 with the file named.
    let missing = dir.join("missing.toml");
    let o = Command::new(ARMCTL)
        .args(["doctor", "--config", missing.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("missing.toml"),
        "{}",
        text(&o)
    );
}

#[test]
fn the_unit_files_pass_systemd_analyze_verify() {
    let tool = Path::new("/usr/bin/systemd-analyze");
    if !tool.exists() {
        println!("skipped: /usr/bin/systemd-analyze is not installed (apt-get install systemd)");
        return;
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/systemd");
    let dir = out_dir("daemon-units");
    // The units name /usr/bin/<node>, where the package installs them: point them at this
    // build so `verify` finds the executables.
    let bin = Path::new(CONTROLLER).parent().unwrap().to_str().unwrap().to_string() + "/";
    let mut names = Vec::new();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        let t = std::fs::read_to_string(&p).unwrap().replace("/usr/bin/", &bin);
        std::fs::write(dir.join(&name), t).unwrap();
        names.push(name);
    }
    names.sort();
    assert_eq!(
        names,
        [
            "armctl-controller@.service",
            "armctl-monitor@.service",
            "armctl-plant@.service",
            "armctl@.target"
        ]
    );
    let o = Command::new(tool)
        .arg("verify")
        .args(&names)
        .current_dir(&dir)
        .output()
        .unwrap();
    // verify exits 0 on mere warnings (an unknown key, a bad value): any output is a failure.
    assert!(
        o.status.success() && o.stderr.is_empty() && o.stdout.is_empty(),
        "{}",
        text(&o)
    );
    for (unit, want) in [
        ("armctl-controller@.service", "Type=notify"),
        ("armctl-controller@.service", "WatchdogSec="),
        ("armctl-controller@.service", "After=armctl-plant@%i.service"),
        ("armctl-controller@.service", "--forever"),
        ("armctl-plant@.service", "Type=notify"),
        ("armctl-plant@.service", "LimitMEMLOCK=infinity"),
    ] {
        let t = std::fs::read_to_string(src.join(unit)).unwrap();
        assert!(
            t.lines().any(|l| !l.starts_with('#') && l.contains(want)),
            "{unit} has no {want}"
        );
    }
}

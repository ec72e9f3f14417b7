//! Helpers for the cross-process tests: the real binaries, one fresh instance per test.

#![allow(dead_code)]

pub mod fake_bridge;

use records::csv::Reader;
use records::{Layout, RunSummary, Summary, TraceRow};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub const ARMCTL: &str = env!("CARGO_BIN_EXE_armctl");
pub const CONTROLLER: &str = env!("CARGO_BIN_EXE_controller-node");
pub const PLANT: &str = env!("CARGO_BIN_EXE_plant-sim-node");
pub const MONITOR: &str = env!("CARGO_BIN_EXE_monitor");
pub const SKELETON: &str = env!("CARGO_BIN_EXE_bridge-skeleton");

/// A unique instance name per test and process, so parallel tests never see each other. The
/// first call also gives this test process (and every process it starts) a registry directory of
/// its own: controllers the tests kill leave their instance descriptions there, not in the
/// developer's runtime directory (`transport::registry`).
pub fn instance(tag: &str) -> String {
    private_runtime_dir();
    format!("test-{tag}-{}", std::process::id())
}

/// `ARMCTL_RUNTIME_DIR` = `<target tmp>/runtime-<pid>`, once per test process, unless the
/// environment sets one already.
pub fn private_runtime_dir() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("ARMCTL_RUNTIME_DIR").is_none() {
            let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("runtime-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            // Before any of this process's children read it; std serialises its own
            // environment access, and a test process reads no registry through libc.
            std::env::set_var("ARMCTL_RUNTIME_DIR", &d);
        }
    });
}

pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config").join(name)
}

/// A fresh, empty directory under the target directory.
pub fn out_dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn text(o: &Output) -> String {
    format!(
        "status: {}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `armctl run <scenario> --instance <unique> --out <dir> <extra...>`; panics with the full output
/// if it does not succeed.
pub fn armctl_run(tag: &str, scenario_file: &str, extra: &[&str]) -> (PathBuf, Summary, Output) {
    let out = out_dir(tag);
    let inst = instance(tag);
    let o = Command::new(ARMCTL)
        .args([
            "run",
            scenario(scenario_file).to_str().unwrap(),
            "--instance",
            &inst,
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .expect("armctl runs");
    assert!(o.status.success(), "armctl run failed\n{}", text(&o));
    let summary = read_summary(&out);
    assert_no_leftovers(&inst);
    (out, summary, o)
}

/// The controller's own summary.json of a run, through the schema.
pub fn read_summary(dir: &Path) -> Summary {
    records::read_json(&dir.join("summary.json")).unwrap_or_else(|e| panic!("{e:#}"))
}

/// A run's summary.json, the controller's own or one armctl recovered.
pub fn read_run_summary(dir: &Path) -> RunSummary {
    RunSummary::read(&dir.join("summary.json")).unwrap_or_else(|e| panic!("{e:#}"))
}

pub fn assert_no_leftovers(instance: &str) {
    let l = transport::ipc::leftovers(instance).expect("list iceoryx2 services");
    assert!(l.is_clean(), "instance {instance} left shared memory behind: {l:?}");
}

pub fn spawn(bin: &str, args: &[&str]) -> Child {
    Command::new(bin)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

pub fn kill9(c: &mut Child) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGKILL) };
    let _ = c.wait();
}

pub fn term(c: &mut Child) -> String {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
    let _ = c.wait();
    let mut s = String::new();
    c.stderr.take().unwrap().read_to_string(&mut s).unwrap();
    s
}

/// Wait until a node `<inst>/<role>` is alive.
pub fn wait_alive(inst: &str, role: &str) {
    let t0 = Instant::now();
    while !transport::ipc::leftovers(inst)
        .unwrap()
        .nodes
        .iter()
        .any(|n| n == &format!("{inst}/{role} (alive)"))
    {
        assert!(t0.elapsed() < Duration::from_secs(20), "{role} did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `armctl conformance` on `inst`; returns (passed, stdout, the JSON report).
pub fn conformance(inst: &str, tag: &str) -> (bool, String, serde_json::Value) {
    let json = out_dir(tag).join("conformance.json");
    let o = Command::new(ARMCTL)
        .args([
            "conformance",
            "--instance",
            inst,
            "--idle",
            "0.5",
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let report = std::fs::read_to_string(&json).unwrap_or_else(|e| panic!("no report ({e})\n{}", text(&o)));
    // The measured lines, for the test log (`--nocapture`).
    for l in String::from_utf8_lossy(&o.stdout).lines() {
        if l.contains("watchdog engages") || l.contains("declared rate") || l.starts_with("conformance:") {
            eprintln!("[{tag}] {l}");
        }
    }
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(
        v["pass"].as_bool(),
        Some(o.status.success()),
        "exit code and report disagree\n{}",
        text(&o)
    );
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned(), v)
}

pub fn failed_checks(v: &serde_json::Value) -> Vec<String> {
    v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["name"].as_str().unwrap().to_string())
        .collect()
}

/// The safety events of a summary.json: (at_ns, kind, detail).
pub fn events(s: &Summary) -> Vec<(u64, String, String)> {
    s.safety
        .events
        .iter()
        .map(|e| (e.at_ns, e.kind.clone(), e.detail.clone()))
        .collect()
}

/// The `monotonic_ns=` stamps of the log lines containing `what`.
pub fn log_stamps(log: &str, what: &str) -> Vec<u64> {
    log.lines()
        .filter(|l| l.contains(what))
        .filter_map(|l| {
            l.split("monotonic_ns=")
                .nth(1)?
                .split(|c: char| !c.is_ascii_digit())
                .next()?
                .parse()
                .ok()
        })
        .collect()
}

/// The plant's PlantTiming reached the controller (its summary.json has the plant's view).
pub fn assert_plant_timing_reached(s: &Summary) {
    assert!(
        s.timing.plant_sensor_to_actuation_us.is_some_and(|p| p.count > 0),
        "no PlantTiming reached the controller: {:?}",
        s.timing
    );
}

/// The controller is safe after `t_ns`, when `what` was done to its peer: its first `safe` event
/// at or after `t_ns`, within 1 s (the delay is printed), or, if a machine stall had already made
/// it safe (no new transition), that earlier event. Panics if neither.
pub fn safe_after<'a>(ev: &'a [(u64, String, String)], t_ns: u64, what: &str) -> &'a (u64, String, String) {
    if let Some(e) = ev.iter().find(|e| e.1 == "safe" && e.0 >= t_ns) {
        let ms = (e.0 - t_ns) as f64 / 1e6;
        eprintln!("controller went safe {ms:.1} ms after {what} (stale_periods = 5 at 1 kHz)");
        assert!(ms < 1000.0, "detection took {ms} ms");
        return e;
    }
    match ev
        .iter()
        .rev()
        .find(|e| e.0 < t_ns && (e.1 == "safe" || e.1 == "resumed"))
    {
        Some(e) if e.1 == "safe" => {
            eprintln!("a machine stall had made the controller safe already when {what}");
            e
        }
        _ => panic!("the controller was not safe after {t_ns}: {ev:?}"),
    }
}

/// Poll `cond` every 5 ms until it holds (true) or `deadline` passes (false). Tests wait on a
/// condition with a deadline, never for a fixed time.
pub fn wait_until(deadline: Instant, mut cond: impl FnMut() -> bool) -> bool {
    loop {
        if cond() {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A deadline `secs` from now.
pub fn within(secs: f64) -> Instant {
    Instant::now() + Duration::from_secs_f64(secs)
}

/// The pid of a child of `parent` whose command line contains `what` (armctl starts each node as
/// `armctl <node> ...`).
pub fn child_with(parent: u32, what: &str) -> Option<u32> {
    let tasks = std::fs::read_dir(format!("/proc/{parent}/task")).ok()?;
    for t in tasks.flatten() {
        let kids = std::fs::read_to_string(t.path().join("children")).unwrap_or_default();
        for pid in kids.split_whitespace().filter_map(|p| p.parse::<u32>().ok()) {
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if String::from_utf8_lossy(&cmd).replace('\0', " ").contains(what) {
                return Some(pid);
            }
        }
    }
    None
}

/// Complete lines (ending in '\n') of a file, not counting a partial last one.
pub fn complete_lines(path: &Path) -> usize {
    std::fs::read(path)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

/// The rows of a CSV file left by a killed process, through the schema. Panics unless the file ends in
/// a complete row and every row has the header's column count and parses.
pub fn complete_rows<R: records::Row>(path: &Path) -> (Layout, Vec<R>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.ends_with('\n'),
        "{} ends in a partial row: {:?}",
        path.display(),
        &text[text.len().saturating_sub(200)..]
    );
    // The schema's reader checks the header and every row's columns, naming file:line: column.
    Reader::<R>::read_all(path).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Whether the adaptive estimates changed during the run: some `theta_*` column of the trace
/// leaves its first row's value. (The final estimate alone can sit back on its start, e.g. a
/// mass projected onto its lower bound 0 after an overshoot on a loaded machine.)
pub fn estimates_moved(trace: &Path) -> bool {
    let (layout, rows) = complete_rows::<TraceRow>(trace);
    assert!(
        !layout.theta.is_empty(),
        "{}: no theta_ column in {layout:?}",
        trace.display()
    );
    rows.iter().any(|r| r.theta != rows[0].theta)
}

/// A Python venv under the test tmp dir named `name`, with the packages of `requirements`
/// (relative to the repository) installed, and `check` (Python code) run once to prove they
/// import. Made once; tests racing here serialise on a lock file, and a half-made venv (no
/// `.ready` marker holding the requirements' text) is made again. Needs PyPI or a pip cache;
/// it does not skip.
pub fn python_venv(name: &str, requirements: &str, check: &str) -> PathBuf {
    use std::os::fd::AsRawFd;
    let run = |cmd: &mut Command| cmd.output().unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let reqs_path = Path::new(env!("CARGO_MANIFEST_DIR")).join(requirements);
    let reqs = std::fs::read_to_string(&reqs_path).unwrap_or_else(|e| panic!("{}: {e}", reqs_path.display()));
    let (python, marker) = (dir.join("bin/python"), dir.join(".ready"));
    std::fs::create_dir_all(dir.parent().unwrap()).unwrap();
    let lock = std::fs::File::create(dir.with_extension("lock")).expect("venv lock file");
    // SAFETY: flock on a descriptor we own; released when `lock` is dropped.
    assert_eq!(
        unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) },
        0,
        "flock venv lock"
    );
    if std::fs::read_to_string(&marker).is_ok_and(|m| m == reqs) && python.exists() {
        return python;
    }
    let _ = std::fs::remove_dir_all(&dir);
    let o = run(Command::new("python3").args(["-m", "venv"]).arg(&dir));
    assert!(
        o.status.success(),
        "cannot create a Python venv with `python3 -m venv {}` (is python3-venv installed?)\n{}",
        dir.display(),
        text(&o)
    );
    let o = run(Command::new(&python)
        .args(["-m", "pip", "install", "--disable-pip-version-check", "--no-input"])
        .args(["--timeout", "60", "-r"])
        .arg(&reqs_path));
    assert!(
        o.status.success(),
        "cannot install {} into {}: `pip install -r` failed. The test needs PyPI (network) or a pip \
         index/cache with these packages for this Python; it does not skip.\n{}",
        reqs_path.display(),
        dir.display(),
        text(&o)
    );
    let o = run(Command::new(&python).args(["-c", check]));
    assert!(o.status.success(), "installed, but `{check}` fails\n{}", text(&o));
    std::fs::write(&marker, &reqs).unwrap();
    python
}

/// Poll `f` every 100 ms until it gives something, at most `secs`.
#[allow(dead_code)]
pub fn poll<T>(secs: f64, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if t0.elapsed().as_secs_f64() > secs {
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

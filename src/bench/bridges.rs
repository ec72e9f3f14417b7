//! `armctl bench bridges`: the same controller against each plant chain, alternated in one run,
//! so what a bridge adds is read against plant-sim-node measured minutes apart on the same
//! machine. Chains: plant-sim-node, bridge-skeleton, the Python bridge (needs a python with
//! iceoryx2), and udp-sim-device + udp-bridge over loopback.

use super::us;
use records::{MicrosSummary, Summary};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// One plant chain: the processes that stand in for the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chain {
    Sim,
    Skeleton,
    Python,
    Udp,
}

impl Chain {
    pub fn name(self) -> &'static str {
        match self {
            Chain::Sim => "plant-sim-node",
            Chain::Skeleton => "bridge-skeleton",
            Chain::Python => "python bridge",
            Chain::Udp => "udp-bridge + udp-sim-device",
        }
    }
}

struct Running {
    children: Vec<Child>,
    udp_report: Option<PathBuf>,
}

impl Drop for Running {
    fn drop(&mut self) {
        for c in &mut self.children {
            // SAFETY: kill(2) on our own child; SIGTERM lets it release its shared memory.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
        }
        // A child that ignores SIGTERM for 5 s is killed: the bench never hangs on one.
        let t0 = std::time::Instant::now();
        for c in &mut self.children {
            while matches!(c.try_wait(), Ok(None)) {
                if t0.elapsed() > Duration::from_secs(5) {
                    eprintln!("armctl bench bridges: a chain process ignored SIGTERM; killing it");
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
}

fn start(chain: Chain, scenario: &Path, inst: &str, python: Option<&Path>, dir: &Path) -> Result<Running, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl: {e}"))?;
    let cfg = scenario.to_str().ok_or("scenario path is not UTF-8")?;
    let spawn = |program: &Path, args: &[&str], log: &str| -> Result<Child, String> {
        use std::os::unix::process::CommandExt;
        let f = std::fs::File::create(dir.join(log)).map_err(|e| e.to_string())?;
        let mut cmd = Command::new(program);
        cmd.args(args).stdout(Stdio::null()).stderr(f);
        // Like `armctl run`: if the bench dies, its chain gets SIGTERM, never orphaned.
        // SAFETY: prctl is async-signal-safe; the closure touches no memory of the parent.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        cmd.spawn()
            .map_err(|e| format!("cannot start {}: {e}", program.display()))
    };
    // Built up one child at a time: if a later spawn fails, the ones started are stopped.
    let mut running = Running {
        children: Vec::new(),
        udp_report: None,
    };
    match chain {
        Chain::Sim => running.children.push(spawn(
            &exe,
            &["plant-sim-node", "--config", cfg, "--instance", inst],
            "plant.log",
        )?),
        Chain::Skeleton => running
            .children
            .push(spawn(&exe, &["bridge-skeleton", "--instance", inst], "plant.log")?),
        Chain::Python => {
            let py = python.ok_or("no --python given")?;
            let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bridges/python/link1_bridge.py");
            let script = script.to_str().ok_or("path is not UTF-8")?;
            running
                .children
                .push(spawn(py, &[script, "--config", cfg, "--instance", inst], "plant.log")?)
        }
        Chain::Udp => {
            let (dev, br) = crate::launch::free_udp_ports()?;
            let (dev, br) = (format!("127.0.0.1:{dev}"), format!("127.0.0.1:{br}"));
            let report = dir.join("device.json");
            let rep = report.to_str().ok_or("path is not UTF-8")?.to_string();
            running.udp_report = Some(report.clone());
            let device = spawn(
                &exe,
                &[
                    "udp-sim-device",
                    "--config",
                    cfg,
                    "--listen",
                    &dev,
                    "--bridge",
                    &br,
                    "--report",
                    &rep,
                ],
                "device.log",
            )?;
            running.children.push(device);
            let bridge = spawn(
                &exe,
                &[
                    "udp-bridge",
                    "--config",
                    cfg,
                    "--instance",
                    inst,
                    "--device",
                    &dev,
                    "--listen",
                    &br,
                ],
                "bridge.log",
            )?;
            running.children.push(bridge);
        }
    }
    Ok(running)
}

fn read_json(p: &Path) -> Result<Value, String> {
    let t = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&t).map_err(|e| format!("{}: {e}", p.display()))
}

/// The controller for `seconds` against `chain`: its summary and the UDP device's report.
fn measure(
    chain: Chain,
    scenario: &Path,
    seconds: f64,
    python: Option<&Path>,
    round: u32,
) -> Result<(Summary, Option<Value>), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate armctl: {e}"))?;
    let tag = format!(
        "{}-{}-{round}",
        std::process::id(),
        chain.name().split(' ').next().unwrap_or("x")
    );
    let inst = format!("bench-bridges-{tag}");
    let dir = std::env::temp_dir().join(format!("armctl-bench-bridges-{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let running = start(chain, scenario, &inst, python, &dir)?;
    let out = dir.join("ctl");
    let o = Command::new(&exe)
        .arg("controller-node")
        .args(["--config", scenario.to_str().unwrap_or_default(), "--instance", &inst])
        .args(["--duration", &seconds.to_string(), "--peer-timeout", "20", "--out"])
        .arg(&out)
        .output()
        .map_err(|e| format!("cannot start controller-node: {e}"))?;
    let udp_report = running.udp_report.clone();
    drop(running); // SIGTERM the chain: the device writes its report on the way out
    if !o.status.success() {
        let logs: String = ["plant.log", "bridge.log", "device.log"]
            .iter()
            .filter_map(|l| std::fs::read_to_string(dir.join(l)).ok())
            .collect();
        return Err(format!(
            "controller against {} failed: {}\n{logs}",
            chain.name(),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    let s: Summary = records::read_json(&out.join("summary.json")).map_err(|e| e.to_string())?;
    std::thread::sleep(Duration::from_millis(100));
    let device = udp_report.and_then(|p| read_json(&p).ok());
    let _ = std::fs::remove_dir_all(&dir);
    Ok((s, device))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// (p50, p99) of an entry the run may lack.
fn p50_p99(m: Option<&MicrosSummary>) -> (f64, f64) {
    m.map_or((f64::NAN, f64::NAN), |m| (m.p50, m.p99))
}

/// Every chain of `chains`, `rounds` times, alternated.
pub fn run(
    scenario: &Path,
    chains: &[Chain],
    seconds: f64,
    rounds: u32,
    python: Option<&Path>,
) -> Result<(String, Value), String> {
    let mut rows = Vec::new();
    let mut t = String::from(
        "round | chain                        | state -> command sent p50 / p99 [us] | state -> plant has it p50 / p99 [us] | state age p50 / p99 [us] | stale | missed | tail max |q~| [rad]\n",
    );
    for round in 0..rounds {
        for &c in chains {
            let (s, device) = measure(c, scenario, seconds, python, round)?;
            let tm = &s.timing;
            let (sc, sa, age) = (
                tm.plant_sensor_to_command_us.as_ref(),
                tm.plant_sensor_to_actuation_us.as_ref(),
                Some(&tm.state_age_us),
            );
            let tail = s
                .tracking
                .tail_max_abs_rad
                .iter()
                .map(|x| format!("{x:.1e}"))
                .collect::<Vec<_>>()
                .join(", ");
            let ((sc50, sc99), (sa50, sa99), (age50, age99)) = (p50_p99(sc), p50_p99(sa), p50_p99(age));
            let _ = writeln!(
                t,
                "{round:5} | {:<28} | {:14.0} / {:<16.0} | {:14.0} / {:<16.0} | {:9.0} / {:<11.0} | {:5} | {:6} | {tail}",
                c.name(),
                sc50,
                sc99,
                sa50,
                sa99,
                age50,
                age99,
                s.stale_ticks,
                s.missed_ticks,
            );
            if let Some(d) = device.as_ref().and_then(Value::as_object) {
                if let Some(rt) = d.get("round_trip_us") {
                    let _ = writeln!(
                        t,
                        "      |   device round trip, state datagram out -> its command in: p50 {:.0} / p99 {:.0} us",
                        f(&rt["p50"]),
                        f(&rt["p99"])
                    );
                }
            }
            rows.push(json!({
                "chain": c.name(),
                "round": round,
                "ticks": s.ticks,
                "missed_ticks": s.missed_ticks,
                "stale_ticks": s.stale_ticks,
                "tail_max_abs_rad": s.tracking.tail_max_abs_rad,
                "sensor_to_command_us": us(sc),
                "sensor_to_actuation_us": us(sa),
                "state_age_us": us(age),
                "device": device,
            }));
        }
    }
    Ok((
        t,
        json!({
            "bench": "bridges",
            "scenario": scenario.display().to_string(),
            "seconds": seconds,
            "rows": rows,
        }),
    ))
}

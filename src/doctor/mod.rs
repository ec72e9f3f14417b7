//! `armctl doctor`: is this machine fit for the config's loop, and what to change. One verdict
//! line per check (format in [`verdict`]), or `--json`; exit 0 without a FAIL, 1 with one, 2
//! for bad input. `--clean` first removes what dead iceoryx2 nodes left in shared memory.

mod checks;
mod measure;
pub mod verdict;

use checks::Request;
use std::path::PathBuf;
use std::process::ExitCode;
use transport::process::{EXIT_OK, EXIT_RUNTIME};
use verdict::{Level, Verdict};

#[derive(Debug, clap::Args)]
pub struct DoctorArgs {
    /// Scenario / instance config (e.g. /etc/armctl/arm1.toml): its rate and `[realtime]`
    /// requests are what the machine is checked against [default: 1000 Hz, no requests].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// How long the measured loop runs, s.
    #[arg(long, default_value_t = 5.0, value_parser = transport::process::positive_seconds)]
    pub seconds: f64,
    /// Print one JSON array of {level, name, seen, fix} instead of lines.
    #[arg(long)]
    pub json: bool,
    /// First remove the shared-memory resources of dead iceoryx2 nodes and half-created
    /// segments (what killed processes left), then check.
    #[arg(long)]
    pub clean: bool,
}

pub fn run(args: DoctorArgs) -> ExitCode {
    let req = match &args.config {
        Some(path) => match scenario::load(path) {
            Ok(s) => Request {
                rate_hz: s.rate_hz,
                fifo_priority: s.realtime.fifo_priority,
                cpus: s.realtime.cpu_affinity.clone(),
                lock_memory: s.realtime.lock_memory,
            },
            Err(e) => return transport::process::bad_input("armctl doctor", e),
        },
        None => Request {
            rate_hz: 1000.0,
            ..Default::default()
        },
    };
    if args.clean {
        let (nodes, segments) = clean();
        eprintln!("armctl doctor: cleaned {nodes} dead node(s) and {segments} half-created segment(s)");
    }
    let verdicts = checks(&req, args.seconds);
    if args.json {
        match serde_json::to_string_pretty(&verdicts) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("armctl doctor: {e}");
                return ExitCode::from(EXIT_RUNTIME);
            }
        }
    } else {
        for v in &verdicts {
            println!("{}", v.line());
        }
    }
    if verdicts.iter().any(|v| v.level == Level::Fail) {
        ExitCode::from(EXIT_RUNTIME)
    } else {
        ExitCode::from(EXIT_OK)
    }
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// Every check, in a fixed order; the loop last (it takes `seconds`).
fn checks(req: &Request, seconds: f64) -> Vec<Verdict> {
    let uname_v = uname_version();
    let root = unsafe { libc::geteuid() } == 0;
    let online = read("/sys/devices/system/cpu/online")
        .and_then(|s| checks::cpu_list(&s))
        .unwrap_or_else(|| (0..std::thread::available_parallelism().map_or(1, |n| n.get())).collect());
    let isolated = read("/sys/devices/system/cpu/isolated")
        .and_then(|s| checks::cpu_list(&s))
        .unwrap_or_default();
    let cpus = if req.cpus.is_empty() {
        online.clone()
    } else {
        req.cpus.clone()
    };
    let governors: Vec<(usize, Option<String>)> = cpus
        .iter()
        .map(|c| {
            let g = read(&format!("/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"));
            (*c, g.map(|s| s.trim().to_string()))
        })
        .collect();
    // SAFETY: PR_GET_TIMERSLACK takes no pointer.
    let slack = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) } as i64;
    let mut out = vec![
        checks::preempt_rt(read("/sys/kernel/realtime").as_deref(), &uname_v),
        checks::rtprio(rlimit(libc::RLIMIT_RTPRIO), root, req),
        checks::memlock(rlimit(libc::RLIMIT_MEMLOCK), root, req),
        checks::isolation(&online, &isolated, &read("/proc/cmdline").unwrap_or_default(), req),
        checks::governor(&governors),
        checks::timer_slack(slack),
        checks::shm(&shm()),
        checks::clock_source(
            read("/sys/devices/system/clocksource/clocksource0/current_clocksource").as_deref(),
            read("/sys/devices/system/clocksource/clocksource0/available_clocksource").as_deref(),
        ),
    ];
    out.push(match measure::run(req, seconds) {
        Ok(r) => checks::measured_loop(&r),
        Err(e) => Verdict::fail(
            "loop",
            format!("could not run the measured loop: {e:#}"),
            "see the error",
        ),
    });
    out
}

fn uname_version() -> String {
    // SAFETY: uname fills a zeroed struct we own; its fields are NUL-terminated.
    unsafe {
        let mut u: libc::utsname = std::mem::zeroed();
        if libc::uname(&mut u) != 0 {
            return "unknown".into();
        }
        std::ffi::CStr::from_ptr(u.version.as_ptr())
            .to_string_lossy()
            .into_owned()
    }
}

/// The soft limit; `None` = unlimited.
fn rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit into a struct we own.
    if unsafe { libc::getrlimit(resource, &mut r) } != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    Some(r.rlim_cur)
}

fn shm() -> checks::Shm {
    use std::os::unix::fs::PermissionsExt;
    let path = c"/dev/shm";
    // SAFETY: access/statvfs on a NUL-terminated path into a struct we own.
    let writable = unsafe { libc::access(path.as_ptr(), libc::W_OK) } == 0;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    let (size, free) = if unsafe { libc::statvfs(path.as_ptr(), &mut st) } == 0 {
        let f = st.f_frsize;
        (st.f_blocks * f, st.f_bavail * f)
    } else {
        (0, 0)
    };
    let dead = transport::listing::nodes()
        .map(|n| {
            n.into_iter()
                .filter(|n| !n.alive)
                .map(|n| format!("{}/{}", n.instance, n.role))
                .collect()
        })
        .unwrap_or_default();
    checks::Shm {
        writable,
        mode: std::fs::metadata("/dev/shm").ok().map(|m| m.permissions().mode()),
        size_bytes: size,
        free_bytes: free,
        dead_nodes: dead,
        abandoned_segments: abandoned(),
    }
}

/// Zero-size iceoryx2 dynamic segments older than transport's threshold (what
/// `transport::unstick` removes).
fn abandoned() -> usize {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return 0;
    };
    dir.flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with("iox2_")
                && n.ends_with(".dynamic")
                && e.metadata().is_ok_and(|m| {
                    m.len() == 0
                        && m.modified()
                            .ok()
                            .and_then(|t| t.elapsed().ok())
                            .is_some_and(|a| a >= transport::unstick::STUCK_AFTER)
                })
        })
        .count()
}

/// Remove dead nodes' resources (iceoryx2's own clean-up, from a node of our own) and
/// half-created segments: (nodes, segments).
fn clean() -> (u64, usize) {
    let segments = transport::unstick::remove_abandoned();
    let role = format!("doctor-{}", std::process::id());
    let nodes = transport::ipc::Endpoint::new("armctl-doctor", &role)
        .map(|ep| ep.cleanup_dead_nodes())
        .unwrap_or(0);
    (nodes, segments)
}

//! The machine checks of `armctl doctor`, each a pure function of what was read (so every
//! verdict is tested on made-up machines) plus the reading itself.

use super::verdict::Verdict;

/// What the config asks of the machine (`[realtime]` and `[run] rate_hz`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Request {
    pub rate_hz: f64,
    pub fifo_priority: Option<u8>,
    pub cpus: Vec<usize>,
    pub lock_memory: bool,
}

/// PREEMPT_RT from /sys/kernel/realtime ("1") or `uname -v` ("PREEMPT_RT").
pub fn preempt_rt(sys_realtime: Option<&str>, uname_v: &str) -> Verdict {
    let name = "preempt_rt";
    if sys_realtime.map(str::trim) == Some("1") || uname_v.contains("PREEMPT_RT") {
        return Verdict::ok(name, format!("PREEMPT_RT kernel ({})", uname_v.trim()));
    }
    let kind = if uname_v.contains("PREEMPT") {
        "preemptible, not PREEMPT_RT"
    } else {
        "not preemptible"
    };
    Verdict::warn(
        name,
        format!("{kind} ({})", uname_v.trim()),
        "boot a PREEMPT_RT kernel (Debian: apt-get install linux-image-rt-amd64) for worst-case latencies in the tens of us",
    )
}

/// A resource limit as (soft) value; `None` = unlimited.
pub fn limit_text(v: Option<u64>) -> String {
    v.map_or("unlimited".into(), |v| v.to_string())
}

/// RLIMIT_RTPRIO against the priority the config asks for. Root (CAP_SYS_NICE) is not bound by
/// the limit.
pub fn rtprio(limit: Option<u64>, root: bool, req: &Request) -> Verdict {
    let name = "rlimit_rtprio";
    let seen = format!(
        "{}{}",
        limit_text(limit),
        if root { " (root: not bound by it)" } else { "" }
    );
    let fix = "LimitRTPRIO=95 in the unit (shipped), or `@armctl - rtprio 95` in /etc/security/limits.d/armctl.conf";
    let enough = |p: u64| root || limit.is_none_or(|l| l >= p);
    match req.fifo_priority {
        Some(p) if !enough(u64::from(p)) => {
            Verdict::fail(name, format!("{seen}, realtime.fifo_priority = {p} requested"), fix)
        }
        Some(p) => Verdict::ok(name, format!("{seen}, realtime.fifo_priority = {p} requested")),
        None if !enough(1) => Verdict::warn(name, format!("{seen}: SCHED_FIFO is not allowed"), fix),
        None => Verdict::ok(name, format!("{seen} (no SCHED_FIFO requested)")),
    }
}

/// RLIMIT_MEMLOCK against realtime.lock_memory (mlockall of a whole node needs far more than
/// the usual 8 MiB).
pub fn memlock(limit: Option<u64>, root: bool, req: &Request) -> Verdict {
    let name = "rlimit_memlock";
    let seen = format!(
        "{}{}",
        limit.map_or("unlimited".into(), |v| format!("{} KiB", v / 1024)),
        if root { " (root: not bound by it)" } else { "" }
    );
    let fix = "LimitMEMLOCK=infinity in the unit (shipped), or `@armctl - memlock unlimited` in /etc/security/limits.d/armctl.conf";
    let unlimited = root || limit.is_none();
    match (req.lock_memory, unlimited) {
        (true, false) => Verdict::fail(name, format!("{seen}, realtime.lock_memory requested"), fix),
        (true, true) => Verdict::ok(name, format!("{seen}, realtime.lock_memory requested")),
        (false, false) => Verdict::warn(name, format!("{seen}: mlockall would fail"), fix),
        (false, true) => Verdict::ok(name, format!("{seen} (lock_memory not requested)")),
    }
}

/// A kernel CPU list ("1-3,5") as CPUs; `None` if it does not parse.
pub fn cpu_list(s: &str) -> Option<Vec<usize>> {
    let s = s.trim();
    let mut out = Vec::new();
    if s.is_empty() {
        return Some(out);
    }
    for part in s.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (a.trim().parse::<usize>().ok()?, b.trim().parse::<usize>().ok()?);
                if b < a {
                    return None;
                }
                out.extend(a..=b);
            }
            None => out.push(part.trim().parse().ok()?),
        }
    }
    Some(out)
}

/// The requested CPUs against those online and those isolated (isolated file, or
/// isolcpus=/nohz_full= on the command line).
pub fn isolation(online: &[usize], isolated: &[usize], cmdline: &str, req: &Request) -> Verdict {
    let name = "cpu_isolation";
    let boot: Vec<&str> = cmdline
        .split_whitespace()
        .filter(|w| w.starts_with("isolcpus=") || w.starts_with("nohz_full=") || w.starts_with("rcu_nocbs="))
        .collect();
    let iso = if isolated.is_empty() {
        "none isolated".to_string()
    } else {
        format!("isolated {isolated:?}")
    };
    let boot = if boot.is_empty() {
        String::new()
    } else {
        format!(" ({})", boot.join(" "))
    };
    let missing: Vec<usize> = req.cpus.iter().copied().filter(|c| !online.contains(c)).collect();
    if !missing.is_empty() {
        return Verdict::fail(
            name,
            format!(
                "realtime.cpu_affinity {:?} names CPUs {missing:?} that are not online (online {online:?})",
                req.cpus
            ),
            "choose realtime.cpu_affinity among the online CPUs",
        );
    }
    let example = req.cpus.first().copied().unwrap_or(online.len().saturating_sub(1));
    let kernel = format!("boot with isolcpus={example} nohz_full={example} rcu_nocbs={example} and pin the loop there (realtime.cpu_affinity = [{example}])");
    if req.cpus.is_empty() {
        return Verdict::warn(name, format!("no realtime.cpu_affinity requested; {iso}{boot}"), kernel);
    }
    let shared: Vec<usize> = req.cpus.iter().copied().filter(|c| !isolated.contains(c)).collect();
    if shared.is_empty() {
        Verdict::ok(name, format!("realtime.cpu_affinity {:?}, {iso}{boot}", req.cpus))
    } else {
        Verdict::warn(
            name,
            format!(
                "realtime.cpu_affinity {:?} but CPUs {shared:?} are not isolated; {iso}{boot}",
                req.cpus
            ),
            kernel,
        )
    }
}

/// The frequency governors of the CPUs the loop runs on (`None`: no cpufreq, e.g. in a VM).
pub fn governor(per_cpu: &[(usize, Option<String>)]) -> Verdict {
    let name = "cpu_governor";
    if per_cpu.iter().all(|(_, g)| g.is_none()) {
        return Verdict::warn(
            name,
            "no cpufreq interface (a virtual machine, or the driver is missing): the frequency is not under this OS's control",
            "on bare metal, load the cpufreq driver and set the performance governor",
        );
    }
    let seen: Vec<String> = per_cpu
        .iter()
        .map(|(c, g)| format!("cpu{c} {}", g.as_deref().unwrap_or("none")))
        .collect();
    if per_cpu.iter().all(|(_, g)| g.as_deref() == Some("performance")) {
        Verdict::ok(name, seen.join(", "))
    } else {
        Verdict::warn(
            name,
            seen.join(", "),
            "cpupower frequency-set -g performance (or echo performance > /sys/devices/system/cpu/cpuN/cpufreq/scaling_governor)",
        )
    }
}

/// The timer slack a thread of this user starts with. The nodes set 1 ns on their loop thread;
/// a large inherited slack (systemd TimerSlackNSec=) still delays every other thread.
pub fn timer_slack(ns: i64) -> Verdict {
    let name = "timer_slack";
    let seen = format!("{ns} ns inherited (the loop threads set 1 ns themselves)");
    if (0..=50_000).contains(&ns) {
        Verdict::ok(name, seen)
    } else {
        Verdict::warn(name, seen, "remove TimerSlackNSec= from the unit (default 50 us)")
    }
}

/// The clock source: tsc is the cheap and stable one.
pub fn clock_source(current: Option<&str>, available: Option<&str>) -> Verdict {
    let name = "clock_source";
    match current.map(str::trim) {
        Some("tsc") => Verdict::ok(name, "tsc"),
        Some(c) => Verdict::warn(
            name,
            format!("{c} (available: {})", available.map_or("unknown", str::trim)),
            "on bare metal boot with clocksource=tsc tsc=reliable (kvm-clock in a VM is expected)",
        ),
        None => Verdict::warn(
            name,
            "unknown (/sys/devices/system/clocksource/clocksource0/current_clocksource unreadable)",
            "check the kernel's clocksource",
        ),
    }
}

/// iceoryx2's shared memory: /dev/shm must be a writable tmpfs with room; dead nodes and
/// half-made segments are what killed processes left.
pub struct Shm {
    pub writable: bool,
    pub mode: Option<u32>,
    pub size_bytes: u64,
    pub free_bytes: u64,
    pub dead_nodes: Vec<String>,
    pub abandoned_segments: usize,
}

/// Free space below this is a warning: one instance's services take a few MiB.
pub const SHM_FREE_MIN: u64 = 64 << 20;

pub fn shm(s: &Shm) -> Verdict {
    let name = "shared_memory";
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    let mode = s.mode.map_or("?".into(), |m| format!("{:o}", m & 0o7777));
    let mut seen = format!(
        "/dev/shm mode {mode}, {:.0} MiB, {:.0} MiB free",
        mib(s.size_bytes),
        mib(s.free_bytes)
    );
    if !s.writable {
        return Verdict::fail(
            name,
            format!("{seen}: not writable by this user"),
            "mount /dev/shm as tmpfs with mode 1777 (fstab: tmpfs /dev/shm tmpfs defaults,mode=1777 0 0)",
        );
    }
    if s.free_bytes < SHM_FREE_MIN {
        return Verdict::fail(
            name,
            format!("{seen}: less than {} MiB free", SHM_FREE_MIN >> 20),
            "free /dev/shm (armctl doctor --clean removes what dead nodes left) or enlarge it (mount -o remount,size=512M /dev/shm)",
        );
    }
    if s.dead_nodes.is_empty() && s.abandoned_segments == 0 {
        seen += ", no stale iceoryx2 node";
        return Verdict::ok(name, seen);
    }
    if !s.dead_nodes.is_empty() {
        seen += &format!(", {} dead node(s): {}", s.dead_nodes.len(), s.dead_nodes.join(" "));
    }
    if s.abandoned_segments > 0 {
        seen += &format!(", {} half-created segment(s)", s.abandoned_segments);
    }
    Verdict::warn(
        name,
        seen,
        "armctl doctor --clean (removes the resources of dead nodes; a node's own start does it for its instance too)",
    )
}

/// The measured loop: lateness percentiles at the requested rate, and missed periods told
/// apart into machine stalls and the loop's own overruns.
pub struct LoopResult {
    pub rate_hz: f64,
    pub seconds: f64,
    pub ticks: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
    pub missed: u64,
    pub stalls: records::StallReport,
    pub policy: String,
}

pub fn measured_loop(r: &LoopResult) -> Verdict {
    let name = "loop";
    let period = 1e9 / r.rate_hz;
    let us = |ns: u64| ns as f64 / 1e3;
    let seen = format!(
        "{} Hz for {:.1} s ({}): {} ticks, lateness p99 {:.1} us, max {:.1} us (period {:.0} us), {} missed ({} in {} machine stalls, max {:.1} ms)",
        r.rate_hz,
        r.seconds,
        r.policy,
        r.ticks,
        us(r.p99_ns),
        us(r.max_ns),
        period / 1e3,
        r.missed,
        r.stalls.missed_in_machine_stalls,
        r.stalls.machine_stalls,
        r.stalls.machine_stall_max_ms
    );
    let fix = "isolate a CPU for the loop, use SCHED_FIFO (realtime.fifo_priority) and a PREEMPT_RT kernel; see the other lines";
    if r.p99_ns as f64 >= period {
        Verdict::fail(name, format!("{seen}: p99 lateness exceeds the period"), fix)
    } else if r.missed > 0 || r.max_ns as f64 >= 0.5 * period {
        Verdict::warn(name, seen, fix)
    } else {
        Verdict::ok(name, seen)
    }
}

#[cfg(test)]
mod tests {
    use super::super::verdict::Level;
    use super::*;

    fn req() -> Request {
        Request {
            rate_hz: 1000.0,
            fifo_priority: Some(80),
            cpus: vec![1],
            lock_memory: true,
        }
    }

    #[test]
    fn rt_kernel_from_sysfs_or_uname() {
        assert_eq!(preempt_rt(Some("1\n"), "#1 SMP").level, Level::Ok);
        assert_eq!(preempt_rt(None, "#1 SMP PREEMPT_RT Debian").level, Level::Ok);
        let v = preempt_rt(None, "#1 SMP PREEMPT_DYNAMIC Debian");
        assert_eq!(v.level, Level::Warn);
        assert!(v.seen.starts_with("preemptible, not PREEMPT_RT"), "{}", v.seen);
    }

    #[test]
    fn limits_fail_only_what_the_config_requests() {
        let none = Request::default();
        assert_eq!(rtprio(Some(0), false, &req()).level, Level::Fail);
        assert_eq!(rtprio(Some(79), false, &req()).level, Level::Fail);
        assert_eq!(rtprio(Some(95), false, &req()).level, Level::Ok);
        assert_eq!(rtprio(Some(0), true, &req()).level, Level::Ok);
        assert_eq!(rtprio(Some(0), false, &none).level, Level::Warn);
        assert_eq!(memlock(Some(8 << 20), false, &req()).level, Level::Fail);
        assert_eq!(memlock(None, false, &req()).level, Level::Ok);
        assert_eq!(memlock(Some(8 << 20), false, &none).level, Level::Warn);
        assert!(memlock(Some(8 << 20), false, &req()).seen.starts_with("8192 KiB"));
    }

    #[test]
    fn cpu_lists_parse_like_the_kernel_writes_them() {
        assert_eq!(cpu_list(""), Some(vec![]));
        assert_eq!(cpu_list("1-3,5\n"), Some(vec![1, 2, 3, 5]));
        assert_eq!(cpu_list("3-1"), None);
        assert_eq!(cpu_list("x"), None);
    }

    #[test]
    fn isolation_against_the_requested_affinity() {
        let online = [0, 1];
        assert_eq!(isolation(&online, &[1], "isolcpus=1", &req()).level, Level::Ok);
        let v = isolation(&online, &[], "", &req());
        assert_eq!(v.level, Level::Warn);
        assert!(v.fix.contains("isolcpus=1"), "{}", v.fix);
        let far = Request { cpus: vec![7], ..req() };
        assert_eq!(isolation(&online, &[], "", &far).level, Level::Fail);
        assert_eq!(isolation(&online, &[], "", &Request::default()).level, Level::Warn);
    }

    #[test]
    fn governor_clock_and_slack() {
        assert_eq!(governor(&[(1, Some("performance".into()))]).level, Level::Ok);
        assert_eq!(governor(&[(1, Some("powersave".into()))]).level, Level::Warn);
        let vm = governor(&[(0, None), (1, None)]);
        assert_eq!(vm.level, Level::Warn);
        assert!(vm.seen.contains("virtual machine"));
        assert_eq!(clock_source(Some("tsc\n"), None).level, Level::Ok);
        assert_eq!(
            clock_source(Some("kvm-clock"), Some("kvm-clock tsc")).level,
            Level::Warn
        );
        assert_eq!(timer_slack(50_000).level, Level::Ok);
        assert_eq!(timer_slack(1_000_000).level, Level::Warn);
    }

    #[test]
    fn shared_memory_verdicts() {
        let mut s = Shm {
            writable: true,
            mode: Some(0o41777),
            size_bytes: 1 << 30,
            free_bytes: 900 << 20,
            dead_nodes: vec![],
            abandoned_segments: 0,
        };
        let v = shm(&s);
        assert_eq!(v.level, Level::Ok);
        assert!(
            v.seen.starts_with("/dev/shm mode 1777, 1024 MiB, 900 MiB free"),
            "{}",
            v.seen
        );
        s.dead_nodes = vec!["lab/plant".into()];
        let v = shm(&s);
        assert_eq!(v.level, Level::Warn);
        assert!(v.seen.contains("1 dead node(s): lab/plant") && v.fix.contains("--clean"));
        s.free_bytes = 1 << 20;
        assert_eq!(shm(&s).level, Level::Fail);
        s.writable = false;
        assert_eq!(shm(&s).level, Level::Fail);
    }

    #[test]
    fn the_loop_fails_when_p99_lateness_reaches_the_period() {
        let mut r = LoopResult {
            rate_hz: 1000.0,
            seconds: 5.0,
            ticks: 5000,
            p99_ns: 80_000,
            max_ns: 200_000,
            missed: 0,
            stalls: Default::default(),
            policy: "SCHED_OTHER".into(),
        };
        assert_eq!(measured_loop(&r).level, Level::Ok);
        r.missed = 2;
        assert_eq!(measured_loop(&r).level, Level::Warn);
        r.p99_ns = 1_000_000;
        assert_eq!(measured_loop(&r).level, Level::Fail);
    }
}

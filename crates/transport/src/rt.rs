//! Real-time requests for the calling thread (SCHED_FIFO priority, CPU affinity, locked memory)
//! and a preflight report of what was requested and what the kernel actually granted.

use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadSchedulePolicy,
};

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RtRequest {
    pub fifo_priority: Option<u8>,
    pub cpus: Vec<usize>,
    pub lock_memory: bool,
}

/// The preflight report (in the record schema: summary.json holds it).
pub use records::RtReport;

fn read_back(report: &mut RtReport) {
    // SAFETY: plain syscalls on the calling thread (pid 0) with valid out-pointers.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        report.policy = match policy {
            libc::SCHED_OTHER => "SCHED_OTHER",
            libc::SCHED_FIFO => "SCHED_FIFO",
            libc::SCHED_RR => "SCHED_RR",
            libc::SCHED_BATCH => "SCHED_BATCH",
            libc::SCHED_IDLE => "SCHED_IDLE",
            _ => "unknown",
        }
        .to_string();
        let mut param = libc::sched_param { sched_priority: 0 };
        libc::sched_getparam(0, &mut param);
        report.priority = param.sched_priority;
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 {
            report.cpus = (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect();
        }
    }
    // SAFETY: PR_GET_TIMERSLACK takes no pointer arguments.
    report.timer_slack_ns = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) } as i64;
    let read = |p: &str| std::fs::read_to_string(p).map(|s| s.trim().to_string());
    report.cpu_governors = report
        .cpus
        .iter()
        .map(|c| {
            read(&format!("/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"))
                .unwrap_or_else(|_| "unavailable".into())
        })
        .collect();
    report.isolated_cpus = read("/sys/devices/system/cpu/isolated")
        .map(|s| if s.is_empty() { "none".into() } else { s })
        .unwrap_or_else(|_| "unknown".into());
    report.preempt_rt = std::fs::read_to_string("/sys/kernel/realtime").is_ok_and(|s| s.trim() == "1");
}

/// Apply the requests to the calling thread; never fails, reports instead. The timer slack is
/// always set to 1 ns: the default 50 us would be added to every SCHED_OTHER wake-up.
pub fn apply_to_current_thread(req: &RtRequest) -> RtReport {
    // SAFETY: PR_SET_TIMERSLACK takes a value, no pointers; it affects the calling thread only.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    let mut report = RtReport {
        requested_fifo_priority: req.fifo_priority,
        requested_cpus: req.cpus.clone(),
        requested_lock_memory: req.lock_memory,
        ..Default::default()
    };
    if !req.cpus.is_empty() {
        // SAFETY: cpu_set_t is plain data; indices are bounded by CPU_SETSIZE below.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in req.cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
                libc::CPU_SET(c, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            report.errors.push(format!(
                "sched_setaffinity({:?}) failed: {}",
                req.cpus,
                std::io::Error::last_os_error()
            ));
        }
    }
    if req.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            report.memory_locked = true;
        } else {
            report
                .errors
                .push(format!("mlockall failed: {}", std::io::Error::last_os_error()));
        }
    }
    if let Some(p) = req.fifo_priority {
        let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        let res = p.try_into().map_err(|e| format!("{e:?}")).and_then(|v| {
            set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Crossplatform(v), fifo)
                .map_err(|e| format!("{e:?}"))
        });
        if let Err(e) = res {
            report.errors.push(format!("SCHED_FIFO {p} refused: {e}"));
        }
    }
    read_back(&mut report);
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_request_reports_normal_scheduling() {
        let r = apply_to_current_thread(&RtRequest::default());
        assert_eq!(r.policy, "SCHED_OTHER");
        assert!(!r.cpus.is_empty());
        assert!(r.errors.is_empty(), "{:?}", r.errors);
        assert!(r.line().starts_with("preflight: scheduling SCHED_OTHER"));
    }

    #[test]
    fn affinity_request_is_read_back() {
        // In a thread of its own so the test harness's threads keep their affinity.
        let r = std::thread::spawn(|| {
            apply_to_current_thread(&RtRequest {
                cpus: vec![0],
                ..Default::default()
            })
        })
        .join()
        .unwrap();
        assert_eq!(r.cpus, vec![0], "{}", r.line());
    }
}

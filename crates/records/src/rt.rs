//! The real-time preflight report and the stall classification, as summary.json holds them
//! (transport produces them; the types live here so readers need no IPC).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct RtReport {
    pub requested_fifo_priority: Option<u8>,
    /// Policy read back from the kernel: "SCHED_OTHER", "SCHED_FIFO", ...
    pub policy: String,
    pub priority: i32,
    pub requested_cpus: Vec<usize>,
    /// CPUs the thread may run on, read back.
    pub cpus: Vec<usize>,
    pub requested_lock_memory: bool,
    pub memory_locked: bool,
    pub preempt_rt: bool,
    /// cpufreq governor of each CPU the thread may run on ("unavailable" in most VMs).
    pub cpu_governors: Vec<String>,
    /// CPUs isolated from the scheduler (isolcpus=), as the kernel lists them.
    pub isolated_cpus: String,
    /// Timer slack of the thread, ns (the kernel may delay a SCHED_OTHER wake-up by this much).
    pub timer_slack_ns: i64,
    /// Why a request did not take effect.
    pub errors: Vec<String>,
}

impl RtReport {
    /// One preflight line: `requested -> obtained` for each item.
    pub fn line(&self) -> String {
        let sched = match self.requested_fifo_priority {
            Some(p) => format!("SCHED_FIFO {p} requested -> {} {}", self.policy, self.priority),
            None => format!("{} (no real-time priority requested)", self.policy),
        };
        let cpus = if self.requested_cpus.is_empty() {
            format!("any ({:?})", self.cpus)
        } else {
            format!("{:?} requested -> {:?}", self.requested_cpus, self.cpus)
        };
        let mem = match (self.requested_lock_memory, self.memory_locked) {
            (false, _) => "not requested".to_string(),
            (true, true) => "requested -> locked".to_string(),
            (true, false) => "requested -> NOT locked".to_string(),
        };
        let mut s = format!(
            "preflight: scheduling {sched}; cpu affinity {cpus}; mlockall {mem}; timer slack {} ns; governor {}; isolated CPUs {}; PREEMPT_RT {}",
            self.timer_slack_ns,
            { let mut g = self.cpu_governors.clone(); g.dedup(); g.join("/") },
            self.isolated_cpus,
            if self.preempt_rt { "yes" } else { "no" }
        );
        for e in &self.errors {
            s.push_str("; ");
            s.push_str(e);
        }
        s
    }
}

/// Missed periods of the loop, split by cause.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StallReport {
    /// Gaps the reference thread saw (the machine was not running us).
    pub machine_stalls: u64,
    pub machine_stall_total_ms: f64,
    pub machine_stall_max_ms: f64,
    /// Missed periods during which the reference thread was stalled too.
    pub missed_in_machine_stalls: u64,
    /// Missed periods with no machine stall: the loop's own overruns.
    pub missed_overruns: u64,
    /// Miss events beyond the fixed log capacity (classified as overruns).
    pub unclassified: u64,
}

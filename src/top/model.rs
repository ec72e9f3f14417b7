//! What `armctl top` shows, fed by wire messages only: no IPC, no terminal. The live source and
//! the file player both hand it `recording::Wire` messages, so a test drives it with recorded or
//! synthetic ones and checks the screen.

use msgs::{event_kind, status_flags, ControllerEvent, ControllerStatus, LoopTiming, PlantInfo, PlantTiming, MAX_DOF};
use recording::{Recording, Wire};
use std::collections::VecDeque;
use transport::registry::InstanceInfo;

/// Seconds of trajectory time the charts show.
pub const WINDOW_S: f64 = 10.0;
/// Points kept per joint and chart (the status rate is 50 Hz by default: 10 s is 500).
const MAX_POINTS: usize = 2048;
/// Events kept for the screen.
pub const EVENTS_KEPT: usize = 32;

/// Names of what the numbers are: from the registry (live) or the recording's `names` metadata,
/// else generic (`q1`, `theta1`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Names {
    pub scenario: Option<String>,
    pub law: Option<String>,
    pub arm: Option<String>,
    pub mode: Option<String>,
    pub joints: Vec<String>,
    pub params: Vec<String>,
    pub truth: Vec<f64>,
    /// Task coordinates (a task-space law's q_err is x~).
    pub task: Vec<String>,
}

impl Names {
    pub fn from_registry(i: &InstanceInfo) -> Self {
        Names {
            scenario: Some(i.scenario_name.clone()),
            law: Some(i.law.clone()),
            arm: Some(i.arm.clone()),
            mode: Some(i.mode.clone()),
            joints: i.joint_names.clone(),
            params: i.param_names.clone(),
            truth: i.param_truth.clone(),
            task: i.task_names.clone(),
        }
    }

    /// The `names` record (JSON arrays `joints`, `params`, `truth`, `task`) and the scenario's
    /// name; a missing or malformed entry leaves the generic names.
    pub fn from_recording(r: &Recording) -> Self {
        fn list<T: serde::de::DeserializeOwned>(r: &Recording, key: &str) -> Vec<T> {
            r.meta("names", key)
                .and_then(|t| serde_json::from_str(t).ok())
                .unwrap_or_default()
        }
        Names {
            scenario: r.meta("scenario", "name").map(str::to_owned),
            joints: list(r, "joints"),
            params: list(r, "params"),
            truth: list(r, "truth"),
            task: list(r, "task"),
            ..Default::default()
        }
    }

    /// Name of error coordinate `i`: a task coordinate for a task-space law, else a joint.
    pub fn coord(&self, i: usize, task_space: bool) -> String {
        let (names, generic) = if task_space {
            (&self.task, "x")
        } else {
            (&self.joints, "q")
        };
        names.get(i).cloned().unwrap_or_else(|| format!("{generic}{}", i + 1))
    }
    pub fn joint(&self, i: usize) -> String {
        self.joints.get(i).cloned().unwrap_or_else(|| format!("q{}", i + 1))
    }
    pub fn param(&self, i: usize) -> String {
        self.params.get(i).cloned().unwrap_or_else(|| format!("theta{}", i + 1))
    }
    pub fn truth(&self, i: usize) -> Option<f64> {
        self.truth.get(i).copied()
    }
}

/// A time series per joint over the last [`WINDOW_S`] seconds.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub joints: Vec<VecDeque<(f64, f64)>>,
}

impl Series {
    fn push(&mut self, t: f64, v: &[f64]) {
        self.joints.resize_with(v.len().max(self.joints.len()), VecDeque::new);
        for (s, &x) in self.joints.iter_mut().zip(v) {
            s.push_back((t, x));
            while s.len() > MAX_POINTS || s.front().is_some_and(|p| p.0 < t - WINDOW_S) {
                s.pop_front();
            }
        }
    }
    fn clear(&mut self) {
        self.joints.clear();
    }
    /// Smallest and largest value shown (for the y axis); None when empty.
    pub fn range(&self) -> Option<(f64, f64)> {
        let mut it = self.joints.iter().flatten().map(|p| p.1).filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}

/// Safety as the statuses say (transitions) and the events tell (reasons).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Safety {
    /// Entries into the safe state seen in the statuses.
    pub entries: u64,
    /// Trajectory time and reason code of the last entry seen.
    pub last_entry: Option<(f64, u32)>,
}

/// Everything on the screen.
#[derive(Debug, Clone, Default)]
pub struct Model {
    pub names: Names,
    pub status: Option<ControllerStatus>,
    pub timing: Option<LoopTiming>,
    pub plant_timing: Option<PlantTiming>,
    pub plant_info: Option<PlantInfo>,
    /// Tracking error per coordinate (q~, or x~ for a task-space law) and torque per joint.
    pub err: Series,
    pub tau: Series,
    pub events: VecDeque<ControllerEvent>,
    /// Events received, and those the event seq says were lost on the way (or dropped by the
    /// controller's queue: `dropped` of the newest).
    pub events_seen: u64,
    pub events_lost: u64,
    pub safety: Safety,
    /// Messages received per service (`recording::wire::SERVICES` order).
    pub received: [u64; recording::wire::SERVICES.len()],
}

impl Model {
    pub fn new(names: Names) -> Self {
        Model {
            names,
            ..Default::default()
        }
    }

    /// Forget the run (a new run on the instance, or a seek backwards); names stay.
    pub fn reset(&mut self) {
        *self = Model::new(std::mem::take(&mut self.names));
    }

    pub fn feed(&mut self, w: &Wire) {
        self.received[w.service_index()] += 1;
        match w {
            Wire::ControllerStatus(s) => self.on_status(s),
            Wire::LoopTiming(t) => self.timing = Some(*t),
            Wire::PlantTiming(p) => self.plant_timing = Some(*p),
            Wire::PlantInfo(p) => self.plant_info = Some(*p),
            Wire::Event(e) => self.on_event(e),
            // The charts come from the status (q~ and tau at the status rate); the 1 kHz
            // streams are counted only.
            Wire::JointState(_) | Wire::TorqueCommand(_) => {}
        }
    }

    fn on_status(&mut self, s: &ControllerStatus) {
        let dof = (s.dof as usize).min(MAX_DOF);
        // Time going back: a new run on this instance.
        if self.status.is_some_and(|p| s.t < p.t) {
            self.err.clear();
            self.tau.clear();
        }
        let was_safe = self.status.is_some_and(|p| p.flags & status_flags::SAFE_STATE != 0);
        if s.flags & status_flags::SAFE_STATE != 0 && !was_safe {
            self.safety.entries += 1;
            self.safety.last_entry = Some((s.t, s.safe_reason));
        }
        self.err.push(s.t, &s.q_err[..dof]);
        self.tau.push(s.t, &s.tau[..dof]);
        self.status = Some(*s);
    }

    fn on_event(&mut self, e: &ControllerEvent) {
        if let Some(last) = self.events.back() {
            self.events_lost += e.seq.saturating_sub(last.seq + 1);
        } else {
            self.events_lost += e.seq;
        }
        self.events_seen += 1;
        self.events.push_back(*e);
        while self.events.len() > EVENTS_KEPT {
            self.events.pop_front();
        }
    }

    pub fn law_id(&self) -> Option<arm_core::law::LawId> {
        self.status.and_then(|s| arm_core::law::LawId::from_u32(s.law_id))
    }

    pub fn task_space(&self) -> bool {
        self.law_id().is_some_and(|l| l.is_task_space())
    }

    /// The law's name: from the status, else from the names.
    pub fn law_name(&self) -> String {
        match (self.law_id(), &self.names.law) {
            (Some(l), _) => l.name().to_string(),
            (None, Some(n)) => n.clone(),
            (None, None) => "-".into(),
        }
    }

    /// The safety state in words: `normal`, `SAFE: <reason>`, plus `finished`.
    pub fn safe_text(&self) -> String {
        let Some(s) = self.status else {
            return "unknown (no status yet)".into();
        };
        let mut t = if s.flags & status_flags::SAFE_STATE != 0 {
            format!("SAFE: {}", reason(s.safe_reason))
        } else {
            "normal".into()
        };
        if s.flags & status_flags::FINISHED != 0 {
            t.push_str(" (finished)");
        }
        t
    }

    pub fn finished(&self) -> bool {
        self.status.is_some_and(|s| s.flags & status_flags::FINISHED != 0)
    }
}

/// A safe reason code in words.
pub fn reason(code: u32) -> String {
    arm_core::safety::SafeReason::from_wire(code).map_or_else(|| format!("reason {code}"), |r| r.name().to_string())
}

/// One event in words.
pub fn describe(e: &ControllerEvent) -> String {
    match e.kind {
        event_kind::SAFE => format!("safe: {}", reason(e.code)),
        event_kind::RESUMED => "resumed (law runs again)".into(),
        event_kind::REJECTED => format!("state {} rejected (kind {})", e.state_seq, e.code),
        event_kind::PLANT_RESTARTED => format!("plant restarted (seq {})", e.state_seq),
        event_kind::PLANT_CHANGED => "plant changed its announcement".into(),
        event_kind::PLANT_INVALID => format!("plant announcement invalid (defect {})", e.code),
        event_kind::PLANT_RESTORED => "plant announcement restored".into(),
        event_kind::LAW_FAULT => format!("law fault: {:.3e} crossed {:.3e}", e.value, e.threshold),
        k => format!("event kind {k} (code {})", e.code),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(t: f64, safe: Option<u32>) -> ControllerStatus {
        let mut s = ControllerStatus {
            t,
            dof: 2,
            law_id: arm_core::law::LawId::SlotineLi as u32,
            ..Default::default()
        };
        s.q_err[..2].copy_from_slice(&[t, -t]);
        if let Some(r) = safe {
            s.flags |= status_flags::SAFE_STATE;
            s.safe_reason = r;
        }
        s
    }

    #[test]
    fn charts_keep_the_window_and_a_new_run_clears_them() {
        let mut m = Model::default();
        for k in 0..=1500 {
            m.feed(&Wire::ControllerStatus(status(k as f64 * 0.02, None)));
        }
        let e = &m.err.joints[0];
        // 30 s fed; the last 10 s at 50 Hz are kept (both ends within the window).
        assert!((e.back().unwrap().0 - 30.0).abs() < 1e-9);
        assert!(e.front().unwrap().0 >= 30.0 - WINDOW_S - 1e-9, "{:?}", e.front());
        assert!(e.len() >= 500 && e.len() <= 501, "{}", e.len());
        assert_eq!(m.err.range().map(|r| r.1), Some(30.0));
        m.feed(&Wire::ControllerStatus(status(0.5, None)));
        assert_eq!(m.err.joints[1].len(), 1);
    }

    #[test]
    fn safe_entries_are_counted_on_transitions_and_events_gaps_are_losses() {
        let mut m = Model::default();
        let stale = arm_core::safety::SafeReason::Stale as u32;
        for (t, safe) in [
            (0.0, None),
            (0.1, Some(stale)),
            (0.2, Some(stale)),
            (0.3, None),
            (0.4, Some(stale)),
        ] {
            m.feed(&Wire::ControllerStatus(status(t, safe)));
        }
        assert_eq!(m.safety.entries, 2);
        assert_eq!(m.safety.last_entry, Some((0.4, stale)));
        assert_eq!(m.safe_text(), "SAFE: stale state");
        for seq in [0, 1, 4] {
            m.feed(&Wire::Event(ControllerEvent {
                seq,
                kind: event_kind::SAFE,
                code: stale,
                ..Default::default()
            }));
        }
        assert_eq!((m.events_seen, m.events_lost), (3, 2));
        assert_eq!(describe(m.events.back().unwrap()), "safe: stale state");
    }
}

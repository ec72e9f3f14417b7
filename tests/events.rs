//! The controller's guard events on the `events` service, against the real controller binary:
//! the test process is the plant (it publishes the states, injects bad ones) and a reader of
//! `events`. The safe entry arrives with its reason and the trajectory time of its tick, the
//! resume where the run resumes, and a flood of rejected states as a bounded number of events
//! whose `dropped` accounts for the rest.

mod common;
use arm_core::safety::SafeReason;
use common::*;
use controller_node::trace_flags;
use msgs::{event_kind, names, pack, ControllerEvent, JointState, PlantInfo, TorqueCommand};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use transport::clock::now_ns;
use transport::ipc::{Endpoint, Pub, Sub};

/// Lewis Slotine-Li with q_max1 = 3 rad, resume after 5 good states, stale detection slowed to
/// 0.5 s (a loaded machine's late states must not add stale-state events to the count).
const SAFETY: &str =
    "[safety]\ntau_max = 200.0\nq_min = [-3, -3]\nq_max = [3, 3]\nresume_after = 5\nstale_periods = 500\n";

/// The states from the test process: q = (0.1, 1.0) except where the test puts q1 out of limits.
struct Plant {
    _ep: Endpoint,
    info: Pub<PlantInfo>,
    states: Pub<JointState>,
    commands: Sub<TorqueCommand>,
}

impl Plant {
    fn new(inst: &str) -> Self {
        let ep = Endpoint::new(inst, "plant").unwrap();
        Self {
            info: ep.publisher(names::PLANT_INFO).unwrap(),
            states: ep.publisher(names::JOINT_STATE).unwrap(),
            commands: ep.subscriber(names::TORQUE_COMMAND).unwrap(),
            _ep: ep,
        }
    }

    fn send(&self, js: JointState) {
        let info = PlantInfo {
            wire_version: msgs::WIRE_VERSION,
            dof: 2,
            rate_hz: 1000.0,
            model: msgs::name32("lewis"),
            command_timeout_ns: 5_000_000,
            ..Default::default()
        }
        .with_torque_limits(&[f64::INFINITY; 2]);
        self.info.send(info).unwrap();
        self.states.send_and_notify(js).unwrap();
        std::thread::sleep(Duration::from_millis(1));
        self.commands.drain(|_| {}).unwrap();
    }
}

#[test]
fn safe_entry_resume_and_a_flood_of_rejections_arrive_on_the_events_service() {
    let dir = out_dir("events-cfg");
    let cfg = dir.join("s.toml");
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    std::fs::write(&cfg, format!("{good}\n{SAFETY}")).unwrap();
    let (inst, out) = (instance("events"), out_dir("events"));
    let plant = Plant::new(&inst);
    let reader = Endpoint::new(&inst, "test-reader").unwrap();
    let wire: Sub<ControllerEvent> = reader.subscriber(names::EVENTS).unwrap();
    let mut ctl = Command::new(CONTROLLER)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "3",
        ])
        .args(["--out", out.to_str().unwrap(), "--peer-timeout", "10"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // One bad state at k = 300 (left alone 40 ms so the controller's tick sees it), then states
    // 600..900 all bad: a rejection on (nearly) every tick for about a third of a second.
    const SINGLE: u64 = 300;
    const FLOOD: std::ops::Range<u64> = 600..900;
    let mut got: Vec<ControllerEvent> = Vec::new();
    let t_end = Instant::now() + Duration::from_secs(30);
    let mut k = 0;
    while ctl.try_wait().unwrap().is_none() {
        assert!(Instant::now() < t_end, "the controller did not end");
        let bad = k == SINGLE || FLOOD.contains(&k);
        let js = JointState {
            seq: k,
            stamp_ns: now_ns(),
            dof: 2,
            q: pack(&[if bad { 5.0 } else { 0.1 }, 1.0]),
            ..Default::default()
        };
        plant.send(js);
        if k == SINGLE {
            std::thread::sleep(Duration::from_millis(40));
        }
        wire.drain(|e| got.push(*e)).unwrap();
        k += 1;
    }
    wire.drain(|e| got.push(*e)).unwrap();
    let o = ctl.wait_with_output().unwrap();
    assert!(k > FLOOD.end + 100, "the plant loop reached only state {k}");
    assert!(o.status.success(), "{}", text(&o));
    let s = read_summary(&out);
    let logged = events(&s);
    eprintln!("{} events on the wire, {} in summary.json", got.len(), logged.len());
    for e in &got {
        eprintln!(
            "  seq {} t {:.3} {} code {} state {} value {} threshold {} dropped {}",
            e.seq,
            e.t,
            event_kind::name(e.kind),
            e.code,
            e.state_seq,
            e.value,
            e.threshold,
            e.dropped
        );
    }

    // Nothing lost on the way: seq counts from 0 without a gap.
    assert!(
        got.iter().enumerate().all(|(i, e)| e.seq == i as u64),
        "seq gaps: {:?}",
        got.iter().map(|e| e.seq).collect::<Vec<_>>()
    );
    // Every event of the guard is on the wire or counted: published + dropped = all of them
    // (summary.json keeps the first 1000; this run has far fewer).
    let last = got.last().expect("events on the wire");
    assert_eq!(got.len() as u64 + last.dropped, logged.len() as u64, "{logged:?}");

    // The single rejection: REJECTED with the state's seq, code 3 (out of limits), the value
    // and the limit it crossed; then SAFE with reason "rejected state"; then RESUMED.
    let single = got
        .iter()
        .position(|e| e.kind == event_kind::REJECTED && e.state_seq == SINGLE)
        .unwrap_or_else(|| panic!("no REJECTED event for state {SINGLE}"));
    let r = &got[single];
    assert_eq!((r.code, r.value, r.threshold), (3, 5.0, 3.0), "{r:?}");
    let safe = &got[single + 1];
    assert_eq!(
        (safe.kind, safe.code),
        (event_kind::SAFE, SafeReason::BadState as u32),
        "{safe:?}"
    );
    let resumed = &got[single + 2];
    assert_eq!(resumed.kind, event_kind::RESUMED, "{resumed:?}");

    // t and stamp are those of the ticks: the safe stretch of trace.csv begins on the tick with
    // the event's t, and the last safe tick before the law runs again has the resume's t.
    let (_, rows) = complete_rows::<records::TraceRow>(&out.join("trace.csv"));
    let is_safe = |r: &records::TraceRow| r.flags & trace_flags::SAFE != 0;
    let first_safe = rows.iter().position(is_safe).expect("a safe tick in trace.csv");
    let back = first_safe + rows[first_safe..].iter().position(|r| !is_safe(r)).unwrap();
    assert!(
        (rows[first_safe].t - safe.t).abs() < 1e-6,
        "safe event t {} vs first safe tick t {}",
        safe.t,
        rows[first_safe].t
    );
    assert!(
        (rows[back - 1].t - resumed.t).abs() < 1e-6,
        "resumed event t {} vs last safe tick t {}",
        resumed.t,
        rows[back - 1].t
    );
    assert!(safe.stamp_ns <= resumed.stamp_ns && resumed.stamp_ns <= now_ns());
    assert_eq!(
        safe.stamp_ns,
        logged[single + 1].0,
        "the wire stamp is the event's CLOCK_MONOTONIC time"
    );

    // The flood: the controller rejected about 300 states, the wire carried about one REJECTED
    // per 20 ms status period, and `dropped` grew by the ones in between.
    let flood: Vec<&ControllerEvent> = got[single + 3..]
        .iter()
        .filter(|e| e.kind == event_kind::REJECTED)
        .collect();
    let rejected = s.safety.rejected_states - 1;
    assert!(rejected >= 150, "only {rejected} states of the flood were rejected");
    assert!(
        (3..=rejected as usize / 5).contains(&flood.len()),
        "{} REJECTED events for {rejected} rejected states",
        flood.len()
    );
    // `dropped` never goes back and grows over the flood; two REJECTED may both carry the same
    // count where the queue was drained between them (the flood began on a status tick).
    assert!(flood
        .windows(2)
        .all(|w| w[1].dropped >= w[0].dropped && w[1].state_seq > w[0].state_seq));
    assert!(flood.last().unwrap().dropped > flood[0].dropped, "{flood:?}");
    assert!(flood.iter().all(|e| FLOOD.contains(&e.state_seq) && e.code == 3));
    // Its first rejection puts the controller in the safe state, the last event is its resume.
    let flood_safe = &got[single + 4];
    assert_eq!(
        (got[single + 3].kind, flood_safe.kind, flood_safe.code),
        (event_kind::REJECTED, event_kind::SAFE, SafeReason::BadState as u32),
        "{flood_safe:?}"
    );
    assert_eq!(last.kind, event_kind::RESUMED, "{last:?}");
    drop((wire, reader, plant));
    assert_no_leftovers(&inst);
}

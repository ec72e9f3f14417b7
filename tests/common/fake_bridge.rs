//! A 1-DOF bridge written in the test process: the link1 pendulum of
//! config/pendulum_slotine_li.toml (I q'' + F q' + mgd sin q = u) behind the wire contract, with
//! deliberate defects for the conformance tests and a hook that changes its announcement.

use msgs::{name32, names, pack, state_flags, JointState, PlantInfo, PlantTiming, TorqueCommand};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use transport::clock::{now_ns, sleep_until};
use transport::ipc::Endpoint;

/// What the bridge gets wrong.
#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Defect {
    None,
    /// Never engages a watchdog: keeps applying the last command and never flags it.
    NoWatchdog,
    /// Applies whatever arrives: NaN, wrong DOF, future and stale states.
    AcceptsEverything,
    /// Publishes every second period while declaring the full rate.
    HalfRate,
    /// Re-sends every 10th sequence number.
    RepeatsSeq,
}

/// The announcement of a conforming 1 kHz link1 bridge with a 5 ms watchdog.
pub fn link1_info() -> PlantInfo {
    PlantInfo {
        wire_version: msgs::WIRE_VERSION,
        dof: 1,
        rate_hz: 1000.0,
        model: name32("link1"),
        command_timeout_ns: 5_000_000,
        lockstep: 0,
        _reserved: 0,
        ..Default::default()
    }
    .with_torque_limits(&[10.0])
}

/// Run the bridge on `inst` until `stop`; `announce(t_s)` is the PlantInfo it sends at `t_s`
/// seconds after its start.
pub fn spawn(
    inst: String,
    defect: Defect,
    announce: fn(f64) -> PlantInfo,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let ep = Endpoint::new(&inst, "plant").unwrap();
        let state = ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
        let info_pub = ep.publisher::<PlantInfo>(names::PLANT_INFO).unwrap();
        let timing = ep.publisher::<PlantTiming>(names::PLANT_TIMING).unwrap();
        let commands = ep.subscriber::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
        let (inertia, friction, mgd) = (0.3, 0.1, 2.943);
        let period = 1_000_000u64;
        let dt = 1e-3;
        let timeout = link1_info().command_timeout_ns;
        let (mut q, mut qd, mut tau) = (0.0f64, 0.0f64, 0.0f64);
        let (mut seq, mut n, mut applied, mut rejected, mut timeouts) = (0u64, 0u64, 0u64, 0u64, 0u64);
        let mut last_valid: Option<u64> = None;
        let mut last = (0u64, 0u64);
        let start = now_ns();
        let mut t = start + period;
        info_pub.send_and_notify(announce(0.0)).unwrap();
        while !stop.load(Ordering::Relaxed) {
            sleep_until(t);
            let now = now_ns();
            commands
                .drain(|c| {
                    let ok = c.dof == 1
                        && c.tau[1..].iter().all(|x| *x == 0.0)
                        && c.tau[0].is_finite()
                        && c.state_seq <= last.0
                        && c.state_stamp_ns <= last.1
                        && last.1 - c.state_stamp_ns <= 100_000_000;
                    if ok || defect == Defect::AcceptsEverything {
                        tau = c.tau[0];
                        last_valid = Some(now);
                        applied += 1;
                    } else {
                        rejected += 1;
                    }
                })
                .unwrap();
            let timed_out = defect != Defect::NoWatchdog && last_valid.is_none_or(|l| now - l > timeout);
            // Brakes until the first command; the watchdog's zero torque after the last.
            let u = if timed_out { 0.0 } else { tau };
            timeouts += u64::from(timed_out && last_valid.is_some());
            if last_valid.is_some() {
                // Semi-implicit Euler is enough for a test plant at 1 kHz.
                qd += (u - friction * qd - mgd * q.sin()) / inertia * dt;
                q += qd * dt;
            }
            n += 1;
            if defect != Defect::HalfRate || n % 2 == 0 {
                let flags = state_flags::HAS_MEASURED_TORQUE | if timed_out { state_flags::COMMAND_TIMEOUT } else { 0 };
                let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
                let s = JointState {
                    seq,
                    stamp_ns: t,
                    dof: 1,
                    flags,
                    q: pack(&[finite(q)]),
                    qd: pack(&[finite(qd)]),
                    tau_measured: pack(&[u]),
                };
                last = (seq, t);
                state.send_and_notify(s).unwrap();
                if !(defect == Defect::RepeatsSeq && n % 10 == 0) {
                    seq += 1;
                }
            }
            if n % 20 == 0 {
                info_pub.send(announce((now - start) as f64 * 1e-9)).unwrap();
                timing
                    .send(PlantTiming {
                        seq: n / 20,
                        stamp_ns: now_ns(),
                        states: seq,
                        commands: applied,
                        rejected_commands: rejected,
                        timeout_periods: timeouts,
                        ..Default::default()
                    })
                    .unwrap();
            }
            t += period;
        }
    })
}

//! armctl as the plant of a replay: it announces the recorded PlantInfo and publishes the
//! recorded joint states in order, in lockstep, each after the controller answered the one
//! before (docs/WIRE.md, lockstep and END_OF_RUN), and keeps every answer.

use msgs::{state_flags, JointState, PlantInfo, TorqueCommand, ANNOUNCE_EVERY_STATES};
use recording::{Recording, Wire};
use std::process::Child;
use std::time::{Duration, Instant};
use transport::ipc::WaitStrategy;
use transport::process::StopFlag;

/// One state of the replay: what is sent, and what it was in the recording.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    pub state: JointState,
    pub recorded_seq: u64,
    pub recorded_stamp_ns: u64,
}

/// The recorded states as a lockstep run: state k gets seq k and stamp k periods (simulated
/// time from the first state, as a lockstep controller requires); the flags stay, with
/// LOCKSTEP set and END_OF_RUN on the last only. For a complete lockstep recording this changes
/// nothing. A lockstep retransmit (the same seq and stamp again) is one state.
pub fn steps(rec: &Recording, period_ns: u64) -> Vec<Step> {
    let mut out: Vec<Step> = Vec::new();
    for m in rec.of(msgs::names::JOINT_STATE) {
        let Wire::JointState(js) = m.wire else { continue };
        if out
            .last()
            .is_some_and(|p| p.recorded_seq == js.seq && p.recorded_stamp_ns == js.stamp_ns)
        {
            continue;
        }
        let k = out.len() as u64;
        let mut state = js;
        state.seq = k;
        state.stamp_ns = k * period_ns;
        state.flags = (js.flags & !state_flags::END_OF_RUN) | state_flags::LOCKSTEP;
        out.push(Step {
            state,
            recorded_seq: js.seq,
            recorded_stamp_ns: js.stamp_ns,
        });
    }
    if let Some(last) = out.last_mut() {
        last.state.flags |= state_flags::END_OF_RUN;
    }
    out
}

/// The first PlantInfo of the recording, as a lockstep plant announces it.
pub fn announcement(rec: &Recording) -> Option<PlantInfo> {
    rec.of(msgs::names::PLANT_INFO).find_map(|m| match m.wire {
        Wire::PlantInfo(p) => Some(PlantInfo { lockstep: 1, ..p }),
        _ => None,
    })
}

/// An unanswered state is sent again this often (a controller that subscribed late missed it).
const RESEND_EVERY: Duration = Duration::from_millis(100);

/// Publish every step on `instance` and return the answer to each, in order. Fails when the
/// controller process ends, or does not answer a state within `timeout`, or on a stop request.
pub fn drive(
    instance: &str,
    info: PlantInfo,
    steps: &[Step],
    controller: &mut Child,
    stop: &StopFlag,
    timeout: Duration,
) -> Result<Vec<TorqueCommand>, String> {
    let ports = bridge_kit::PlantPorts::open(instance, "plant").map_err(|e| format!("{e:#}"))?;
    let ipc = |e: anyhow::Error| format!("{e:#}");
    let mut answers = Vec::with_capacity(steps.len());
    ports.info.send_and_notify(info).map_err(ipc)?;
    for (k, step) in steps.iter().enumerate() {
        let seq = k as u64;
        if seq > 0 && seq.is_multiple_of(ANNOUNCE_EVERY_STATES) {
            ports.info.send(info).map_err(ipc)?;
        }
        ports.state.send_and_notify(step.state).map_err(ipc)?;
        let give_up = Instant::now() + timeout;
        let mut resend = Instant::now() + RESEND_EVERY;
        let answer = loop {
            let mut got = None;
            ports
                .command
                .drain(|c| {
                    if c.state_seq == seq && got.is_none() {
                        got = Some(*c);
                    }
                })
                .map_err(ipc)?;
            if let Some(c) = got {
                break c;
            }
            if stop.is_set() {
                return Err(format!("stopped at state {k} of {}", steps.len()));
            }
            if let Ok(Some(st)) = controller.try_wait() {
                return Err(format!(
                    "the controller ended ({st}) before answering state {k} of {}",
                    steps.len()
                ));
            }
            let now = Instant::now();
            if now >= give_up {
                return Err(format!(
                    "the controller did not answer state {k} within {:.1} s",
                    timeout.as_secs_f64()
                ));
            }
            if now >= resend {
                ports.info.send_and_notify(info).map_err(ipc)?;
                ports.state.send_and_notify(step.state).map_err(ipc)?;
                resend = now + RESEND_EVERY;
            }
            ports
                .command
                .wait_with(WaitStrategy::Block, Duration::from_millis(20))
                .map_err(ipc)?;
        };
        answers.push(answer);
    }
    Ok(answers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use recording::Msg;

    fn state(seq: u64, stamp_ns: u64, flags: u32) -> Msg {
        Msg {
            log_time_ns: stamp_ns,
            wire: Wire::JointState(JointState {
                seq,
                stamp_ns,
                dof: 1,
                flags,
                ..Default::default()
            }),
        }
    }

    #[test]
    fn recorded_states_become_consecutive_lockstep_steps() {
        let p = 1_000_000;
        let t0 = 5_000_000_000_000;
        // Real time: seq 7 then 8, a retransmit-like repeat of 8, a lost 9, then 10 stamped late.
        let rec = Recording {
            messages: vec![
                state(7, t0, state_flags::COMMAND_TIMEOUT),
                state(8, t0 + p, 0),
                state(8, t0 + p, 0),
                state(10, t0 + 3 * p + 40_000, state_flags::END_OF_RUN),
                state(11, t0 + 4 * p, 0),
            ],
            ..Default::default()
        };
        let s = steps(&rec, p);
        let got: Vec<(u64, u64, u64, u32)> = s
            .iter()
            .map(|x| (x.state.seq, x.state.stamp_ns, x.recorded_seq, x.state.flags))
            .collect();
        let ls = state_flags::LOCKSTEP;
        assert_eq!(
            got,
            vec![
                (0, 0, 7, state_flags::COMMAND_TIMEOUT | ls),
                (1, p, 8, ls),
                (2, 2 * p, 10, ls),
                (3, 3 * p, 11, ls | state_flags::END_OF_RUN),
            ]
        );
    }
}

//! The probe: takes the controller's place on an instance, follows a script of phases (no
//! commands, valid commands, each kind of malformed command) and records what the plant does.

use crate::record::{Malformed, Phase, Record, Send, StateObs};
use anyhow::{anyhow, bail, Result};
use msgs::{names, JointState, PlantInfo, PlantTiming, TorqueCommand, MAX_DOF};
use transport::clock::now_ns;
use transport::ipc::{Endpoint, Pub, Sub, WaitStrategy};
use transport::process::StopFlag;

pub struct Probe {
    _ep: Endpoint,
    command: Pub<TorqueCommand>,
    state: Sub<JointState>,
    info: Sub<PlantInfo>,
    timing: Sub<PlantTiming>,
    pub record: Record,
    seq: u64,
    damping: f64,
    stop: StopFlag,
}

impl Probe {
    pub fn open(instance: &str, damping: f64, stop: StopFlag) -> Result<Self> {
        let ep = Endpoint::new(instance, "conformance")?;
        let command = ep.publisher::<TorqueCommand>(names::TORQUE_COMMAND).map_err(|e| {
            anyhow!(
                "{e:#}\n(conformance takes the controller's place: stop any controller on instance {instance:?} first)"
            )
        })?;
        Ok(Self {
            state: ep.subscriber(names::JOINT_STATE)?,
            info: ep.subscriber(names::PLANT_INFO)?,
            timing: ep.subscriber(names::PLANT_TIMING)?,
            command,
            _ep: ep,
            record: Record::default(),
            seq: 0,
            damping,
            stop,
        })
    }

    /// Wait for the plant's announcement (the handshake).
    pub fn handshake(&mut self, timeout_ns: u64) -> Result<PlantInfo> {
        let end = now_ns() + timeout_ns;
        while now_ns() < end {
            if self.stop.is_set() {
                bail!("stopped");
            }
            self.poll_side_channels()?;
            if let Some((_, p)) = self.record.info.first() {
                return Ok(*p);
            }
            self.info.wait(std::time::Duration::from_millis(10))?;
        }
        bail!(
            "no PlantInfo on {} within {:.1} s: is a plant or bridge running on this instance?",
            names::service(self.state_instance(), names::PLANT_INFO),
            timeout_ns as f64 / 1e9
        )
    }

    fn state_instance(&self) -> &str {
        self._ep.instance()
    }

    fn poll_side_channels(&mut self) -> Result<()> {
        let now = now_ns();
        let rec = &mut self.record;
        self.info.drain(|p| rec.info.push((now, *p)))?;
        self.timing.drain(|t| rec.timing.push((now, *t)))?;
        Ok(())
    }

    /// One phase: for `dur_ns`, answer each newest state with `send`. `until_flagged` ends a
    /// no-command phase 30 ms after the first COMMAND_TIMEOUT state (the watchdog trials).
    pub fn phase(&mut self, send: Send, dur_ns: u64, info: &PlantInfo, until_flagged: bool) -> Result<()> {
        let start = now_ns();
        let mut end = start + dur_ns;
        let mut p = Phase {
            send,
            start_ns: start,
            end_ns: end,
            sent: 0,
            last_sent_ns: None,
        };
        let mut flagged_seen = false;
        loop {
            let now = now_ns();
            if now >= end || self.stop.is_set() {
                break;
            }
            self.state
                .wait_until(WaitStrategy::Block, end, end.min(now + 5_000_000))?;
            self.poll_side_channels()?;
            // Received means: in the probe's hands, so the time is taken after the drain (taken
            // before it, a probe descheduled in between would see states "from the future").
            let first = self.record.states.len();
            let mut newest = None;
            let rec = &mut self.record;
            self.state.drain(|s| {
                rec.states.push(observe(0, s));
                newest = Some(*s);
            })?;
            let recv = now_ns();
            self.record.states[first..].iter_mut().for_each(|o| o.recv_ns = recv);
            let Some(s) = newest else { continue };
            if until_flagged && !flagged_seen && s.flags & msgs::state_flags::COMMAND_TIMEOUT != 0 {
                flagged_seen = true;
                end = end.min(recv + 30_000_000);
            }
            if let Some(c) = self.command_for(send, &s, info) {
                // Notified, as the controller does: a bridge may block on the command event.
                self.command.send_and_notify(c)?;
                p.sent += 1;
                p.last_sent_ns = Some(c.stamp_ns);
            }
        }
        p.end_ns = now_ns();
        self.record.phases.push(p);
        Ok(())
    }

    /// The command the script sends in answer to `s`: damping tau = -D q' (harmless on any
    /// arm; every other one flagged SAFE, never FINAL), or one malformed variant of it.
    fn command_for(&mut self, send: Send, s: &JointState, info: &PlantInfo) -> Option<TorqueCommand> {
        let dof = info.dof as usize;
        let mut c = TorqueCommand {
            seq: self.seq,
            stamp_ns: 0,
            state_seq: s.seq,
            state_stamp_ns: s.stamp_ns,
            dof: info.dof,
            flags: 0,
            tau: [0.0; MAX_DOF],
        };
        for j in 0..dof.min(MAX_DOF) {
            c.tau[j] = -self.damping * s.qd[j];
        }
        match send {
            Send::Nothing => return None,
            // Every other valid command carries the SAFE flag, as a controller's safe action
            // does: flags must not make a plant reject a command.
            Send::Valid if self.seq % 2 == 1 => c.flags = msgs::command_flags::SAFE,
            Send::Valid => {}
            Send::Bad(m) => match m {
                Malformed::NanTorque => c.tau[0] = f64::NAN,
                Malformed::InfTorque => c.tau[dof.clamp(1, MAX_DOF) - 1] = f64::INFINITY,
                Malformed::WrongDof => c.dof = if dof < MAX_DOF { info.dof + 1 } else { info.dof - 1 },
                Malformed::ZeroDof => c.dof = 0,
                Malformed::NonzeroPadding if dof < MAX_DOF => c.tau[dof] = 1.0,
                Malformed::NonzeroPadding => return None,
                Malformed::FutureSeq => c.state_seq = s.seq + 1000,
                Malformed::FutureStamp => c.state_stamp_ns = s.stamp_ns + 1_000_000_000,
                Malformed::StaleState => {
                    c.state_stamp_ns = s.stamp_ns.saturating_sub(2 * crate::MAX_COMMAND_AGE_NS);
                    c.state_seq = s.seq.saturating_sub((2.0 * info.rate_hz) as u64);
                }
            },
        }
        self.seq += 1;
        c.stamp_ns = now_ns();
        Some(c)
    }
}

fn observe(recv_ns: u64, s: &JointState) -> StateObs {
    let n = (s.dof as usize).min(MAX_DOF);
    let pad = |v: &[f64; MAX_DOF]| v[n..].iter().all(|x| *x == 0.0);
    StateObs {
        recv_ns,
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        dof: s.dof,
        flags: s.flags,
        finite: s.q[..n].iter().chain(&s.qd[..n]).all(|x| x.is_finite()),
        padding_zero: pad(&s.q) && pad(&s.qd) && pad(&s.tau_measured),
        tau_finite: s.tau_measured[..n].iter().all(|x| x.is_finite()),
        tau_measured: s.tau_measured,
    }
}

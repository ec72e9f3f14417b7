//! The local message source: iceoryx2 subscribers on one instance of this host, for the tools
//! written over [`recording::Source`] (`armctl record`, `top`, `monitor`, the gateway).
//!
//! Why it cannot disturb the loop: publishers never wait for a subscriber (safe overflow), and
//! a viewer's [`Interest::LOW_RATE`] opens no port on the 1 kHz joint state and torque command,
//! so neither node's hot path gains a receiver. A deep interest (a recorder, the gateway) takes
//! the deepest queue each service allows and no listener (its wake-ups would cost every
//! publisher a syscall per sample); it polls instead.

use crate::ipc::{peer_state, DeepSub, Endpoint, PeerState, Sub};
use crate::registry;
use core::fmt::Debug;
use iceoryx2::prelude::ZeroCopySend;
use msgs::{ControllerEvent, ControllerStatus, JointState, LoopTiming, PlantInfo, PlantTiming, TorqueCommand};
use recording::source::N;
use recording::wire::SERVICES;
use recording::{Interest, Msg, Presence, Source, Wire};
use records::InstanceInfo;

/// One service's subscriber, deep or shallow.
enum Port<T: ZeroCopySend + Debug + Copy + 'static> {
    Deep(DeepSub<T>),
    // Boxed: a listener is large, and opened once per attach.
    Shallow(Box<Sub<T>>),
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Port<T> {
    fn open(ep: &Endpoint, service: &str, deep: bool) -> anyhow::Result<Self> {
        Ok(if deep {
            Port::Deep(ep.deep_subscriber(service)?)
        } else {
            Port::Shallow(Box::new(ep.subscriber(service)?))
        })
    }

    fn buffer(&self) -> usize {
        match self {
            Port::Deep(d) => d.buffer_size(),
            Port::Shallow(_) => crate::ipc::SUBSCRIBER_BUFFER,
        }
    }

    /// At most one queue's worth (a bound on the time spent here while the publisher keeps
    /// sending). A receive error (a publisher that died mid-write) only means nothing this
    /// round: the seq gap shows what it cost.
    fn drain(&self, max: usize, f: impl FnMut(&T)) -> usize {
        match self {
            Port::Deep(d) => d.drain(max, f),
            Port::Shallow(s) => s.drain(f),
        }
        .unwrap_or(0)
    }
}

/// The open ports, one per service of the interest, in [`SERVICES`] order.
struct Ports {
    js: Option<Port<JointState>>,
    tc: Option<Port<TorqueCommand>>,
    cs: Option<Port<ControllerStatus>>,
    lt: Option<Port<LoopTiming>>,
    pt: Option<Port<PlantTiming>>,
    pi: Option<Port<PlantInfo>>,
    ev: Option<Port<ControllerEvent>>,
    buffers: [usize; N],
    // Last: the ports go before their node.
    _ep: Endpoint,
}

impl Ports {
    fn open(instance: &str, role: &str, interest: Interest) -> anyhow::Result<Self> {
        let ep = Endpoint::new(instance, role)?;
        fn port<T: ZeroCopySend + Debug + Copy + 'static>(
            ep: &Endpoint,
            interest: Interest,
            k: usize,
        ) -> anyhow::Result<Option<Port<T>>> {
            interest
                .has(k)
                .then(|| Port::open(ep, SERVICES[k].0, interest.deep))
                .transpose()
        }
        let mut p = Ports {
            js: port(&ep, interest, 0)?,
            tc: port(&ep, interest, 1)?,
            cs: port(&ep, interest, 2)?,
            lt: port(&ep, interest, 3)?,
            pt: port(&ep, interest, 4)?,
            pi: port(&ep, interest, 5)?,
            ev: port(&ep, interest, 6)?,
            buffers: [0; N],
            _ep: ep,
        };
        fn depth<T: ZeroCopySend + Debug + Copy + 'static>(p: &Option<Port<T>>) -> usize {
            p.as_ref().map_or(0, Port::buffer)
        }
        p.buffers = [
            depth(&p.js),
            depth(&p.tc),
            depth(&p.cs),
            depth(&p.lt),
            depth(&p.pt),
            depth(&p.pi),
            depth(&p.ev),
        ];
        Ok(p)
    }

    fn drain(&self, each: &mut dyn FnMut(Msg)) -> usize {
        // One receipt time per round: the round takes microseconds, the services' periods are
        // a millisecond and more.
        let now = crate::clock::now_ns();
        let max = |k: usize| self.buffers[k].max(1);
        let mut n = 0;
        macro_rules! take {
            ($port:expr, $k:expr, $variant:ident) => {
                if let Some(p) = &$port {
                    n += p.drain(max($k), |m| {
                        each(Msg {
                            log_time_ns: now,
                            wire: Wire::$variant(*m),
                        })
                    });
                }
            };
        }
        take!(self.js, 0, JointState);
        take!(self.tc, 1, TorqueCommand);
        take!(self.cs, 2, ControllerStatus);
        take!(self.lt, 3, LoopTiming);
        take!(self.pt, 4, PlantTiming);
        take!(self.pi, 5, PlantInfo);
        take!(self.ev, 6, Event);
        n
    }
}

/// An instance's messages through this host's shared memory.
pub struct Local {
    instance: String,
    role: String,
    interest: Interest,
    ports: Option<Ports>,
}

impl Local {
    /// Nothing opens until [`Source::attach`]. The source's own node is `<instance>/<role>`,
    /// `source-<pid>` unless [`Local::with_role`] names it.
    pub fn new(instance: &str, interest: Interest) -> Self {
        Local {
            instance: instance.to_string(),
            role: format!("source-{}", std::process::id()),
            interest,
            ports: None,
        }
    }

    /// Name this source's node `<instance>/<role>` (e.g. `recorder`, `top-<pid>`), as the
    /// instance's listing shows it.
    pub fn with_role(mut self, role: &str) -> Self {
        self.role = role.to_string();
        self
    }

    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Queue depth per service in [`SERVICES`] order while attached (0: not subscribed, or
    /// detached); less than [`crate::ipc::max_buffer`] when the service was created with less.
    pub fn buffers(&self) -> [usize; N] {
        self.ports.as_ref().map_or([0; N], |p| p.buffers)
    }
}

// SAFETY: iceoryx2's `ipc::Service` objects are `!Send` only because a node and its ports share
// non-atomic `Rc`s (its `SingleThreaded` policy) around `Send` data. Every one of those objects
// lives in `Ports` (the node included), which `Local` owns privately and never lends out beyond
// a call: all clones of each `Rc` move between threads together, never concurrently used.
unsafe impl Send for Local {}

impl Source for Local {
    fn attach(&mut self) -> anyhow::Result<()> {
        if self.ports.is_none() {
            self.ports = Some(Ports::open(&self.instance, &self.role, self.interest)?);
        }
        Ok(())
    }

    fn detach(&mut self) {
        self.ports = None;
    }

    fn attached(&self) -> bool {
        self.ports.is_some()
    }

    fn drain(&mut self, each: &mut dyn FnMut(Msg)) -> anyhow::Result<usize> {
        Ok(self.ports.as_ref().map_or(0, |p| p.drain(each)))
    }

    fn presence(&mut self, role: &str) -> Presence {
        match peer_state(&self.instance, role) {
            Ok(PeerState::Alive) => Presence::Alive,
            Ok(PeerState::Dead) => Presence::Dead,
            // A node listing that fails says nothing is known to be there.
            Ok(PeerState::Absent) | Err(_) => Presence::Absent,
        }
    }

    fn info(&mut self) -> Option<InstanceInfo> {
        registry::lookup(&self.instance).filter(registry::alive)
    }

    fn describe(&self) -> String {
        format!("local instance {}", self.instance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipc::max_buffer;
    use msgs::names;

    fn instance(tag: &str) -> String {
        format!("src-{tag}-{}", std::process::id())
    }

    fn drain_all(s: &mut Local) -> Vec<Msg> {
        let mut got = Vec::new();
        while s.drain(&mut |m| got.push(m)).unwrap() > 0 {}
        got
    }

    #[test]
    fn a_deep_source_hands_every_message_in_order_and_detaching_closes_its_ports() {
        let inst = instance("deep");
        let fake = Endpoint::new(&inst, "controller").unwrap();
        let js = fake.publisher::<JointState>(names::JOINT_STATE).unwrap();
        let cs = fake.publisher::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
        let mut s = Local::new(&inst, Interest::ALL).with_role("recorder");
        assert!(!s.attached());
        assert_eq!(s.drain(&mut |_| panic!("nothing while detached")).unwrap(), 0);
        s.attach().unwrap();
        s.attach().unwrap(); // a no-op
        assert!(s.attached());
        assert_eq!(s.buffers()[0], max_buffer(names::JOINT_STATE));
        assert_eq!(s.buffers()[2], max_buffer(names::CONTROLLER_STATUS));
        // More than one round's worth of the status queue: the source hands them over in
        // several drains, none lost, oldest first.
        let n = 3000u64;
        for seq in 0..n {
            js.send(JointState {
                seq,
                ..Default::default()
            })
            .unwrap();
            if seq % 3 == 0 {
                cs.send(ControllerStatus {
                    seq: seq / 3,
                    ..Default::default()
                })
                .unwrap();
            }
        }
        let before = crate::clock::now_ns();
        let got = drain_all(&mut s);
        let of = |k: usize| -> Vec<u64> {
            got.iter()
                .filter(|m| m.wire.service_index() == k)
                .map(|m| m.wire.seq().unwrap())
                .collect()
        };
        assert_eq!(of(0), (0..n).collect::<Vec<_>>());
        assert_eq!(of(2), (0..n.div_ceil(3)).collect::<Vec<_>>());
        assert!(got.iter().all(|m| m.log_time_ns >= before));
        s.detach();
        assert!(!s.attached());
        assert_eq!(s.buffers(), [0; N]);
        js.send(JointState::default()).unwrap();
        assert_eq!(s.drain(&mut |_| panic!("nothing while detached")).unwrap(), 0);
        // Re-attaching opens fresh ports: what was sent while detached is not there.
        s.attach().unwrap();
        assert!(drain_all(&mut s).is_empty());
        js.send(JointState {
            seq: 7,
            ..Default::default()
        })
        .unwrap();
        let again = drain_all(&mut s);
        assert_eq!(again.len(), 1);
        assert_eq!(again[0].wire.seq(), Some(7));
    }

    #[test]
    fn a_low_rate_source_never_subscribes_to_the_1khz_streams() {
        let inst = instance("low");
        let fake = Endpoint::new(&inst, "controller").unwrap();
        let js = fake.publisher::<JointState>(names::JOINT_STATE).unwrap();
        let tc = fake.publisher::<TorqueCommand>(names::TORQUE_COMMAND).unwrap();
        let cs = fake.publisher::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
        let mut s = Local::new(&inst, Interest::LOW_RATE);
        s.attach().unwrap();
        assert_eq!(s.buffers()[..2], [0, 0]);
        assert_eq!(s.buffers()[2], crate::ipc::SUBSCRIBER_BUFFER);
        // Publishers report how many subscribers they reached: none on the 1 kHz streams.
        assert_eq!(js.send(JointState::default()).unwrap(), 0);
        assert_eq!(tc.send(TorqueCommand::default()).unwrap(), 0);
        assert_eq!(cs.send(ControllerStatus::default()).unwrap(), 1);
        // A viewer's shallow queue keeps the newest few.
        for seq in 1..=10 {
            cs.send(ControllerStatus {
                seq,
                ..Default::default()
            })
            .unwrap();
        }
        let seqs: Vec<u64> = drain_all(&mut s).iter().map(|m| m.wire.seq().unwrap()).collect();
        let keep = crate::ipc::SUBSCRIBER_BUFFER as u64;
        assert_eq!(seqs, (11 - keep..=10).collect::<Vec<_>>());
    }

    #[test]
    fn an_attached_source_moves_to_another_thread_with_its_ports() {
        let inst = instance("send");
        let fake = Endpoint::new(&inst, "controller").unwrap();
        let ev = fake.publisher::<ControllerEvent>(names::EVENTS).unwrap();
        let mut s: Box<dyn Source> = Box::new(Local::new(&inst, Interest::ALL));
        s.attach().unwrap();
        ev.send(ControllerEvent {
            seq: 3,
            ..Default::default()
        })
        .unwrap();
        let seqs = std::thread::spawn(move || {
            let mut seqs = Vec::new();
            s.drain(&mut |m| seqs.push(m.wire.seq().unwrap())).unwrap();
            seqs
        })
        .join()
        .unwrap();
        assert_eq!(seqs, [3]);
    }

    #[test]
    fn presence_follows_the_nodes_of_the_instance() {
        let inst = instance("presence");
        let mut s = Local::new(&inst, Interest::LOW_RATE);
        assert_eq!(s.presence("controller"), Presence::Absent);
        let fake = Endpoint::new(&inst, "controller").unwrap();
        assert_eq!(s.presence("controller"), Presence::Alive);
        assert_eq!(s.presence("plant"), Presence::Absent);
        drop(fake);
        assert_eq!(s.presence("controller"), Presence::Absent);
        assert_eq!(s.describe(), format!("local instance {inst}"));
    }
}

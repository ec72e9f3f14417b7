//! iceoryx2 services of one run. Every process opens them through here so that the QoS is the
//! same whoever creates a service first, and every name lives under `armctl/<instance>/`.

use anyhow::{anyhow, Context, Result};
use core::fmt::Debug;
use core::time::Duration;
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use msgs::names;

pub type Svc = ipc::Service;

/// Queue depth of every node's subscriber. Readers take the newest sample; with safe overflow a
/// slow reader loses the oldest samples and never blocks a publisher.
pub const SUBSCRIBER_BUFFER: usize = 4;
/// The services' `subscriber_max_buffer_size` (see [`max_buffer`]): room for a recorder's deep
/// queue. Every other subscriber still asks for [`SUBSCRIBER_BUFFER`].
pub const SERVICE_MAX_BUFFER: usize = 256;

/// A service's `subscriber_max_buffer_size`: what a recorder may queue before it loses samples.
/// The per-tick streams get the most: in lockstep they run 15-50x faster than 1 kHz, and a
/// recorder on a loaded 2-core machine can wait tens of ms for a CPU (4096 = 4 s at 1 kHz, about
/// 100 ms of lockstep). The status-rate streams get 1024, the rare ones 256. The cost is shared
/// memory: 8 subscribers x 4096 x 192 bytes (JointState) = 6 MB.
pub fn max_buffer(service: &str) -> usize {
    match service {
        names::JOINT_STATE | names::TORQUE_COMMAND => 16 * SERVICE_MAX_BUFFER,
        names::CONTROLLER_STATUS | names::LOOP_TIMING => 4 * SERVICE_MAX_BUFFER,
        _ => SERVICE_MAX_BUFFER,
    }
}
const MAX_SUBSCRIBERS: usize = 8;

pub use crate::clock::WaitStrategy;

/// One process's membership in a run: an iceoryx2 node named `<instance>/<role>`.
pub struct Endpoint {
    node: Node<Svc>,
    instance: String,
}

impl Endpoint {
    pub fn new(instance: &str, role: &str) -> Result<Self> {
        names::validate_instance(instance).map_err(|e| anyhow!(e))?;
        // iceoryx2 logs to stderr; keep it to warnings and errors.
        set_log_level(LogLevel::Warn);
        // A service a killed process left half-created would make opening it wait forever
        // (crate::unstick); a restart after a crash finds it older than a second.
        crate::unstick::remove_abandoned();
        // The built-in defaults, explicitly: no config-file lookup, identical in every process.
        let config = Config::default();
        let node = NodeBuilder::new()
            .name(
                &format!("{instance}/{role}")
                    .as_str()
                    .try_into()
                    .map_err(|e| anyhow!("node name: {e:?}"))?,
            )
            .config(&config)
            // Signals are ours (ctrlc): iceoryx2 must not install its own handlers.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| anyhow!("cannot create iceoryx2 node {instance}/{role}: {e:?}"))?;
        Ok(Self {
            node,
            instance: instance.to_string(),
        })
    }

    pub fn instance(&self) -> &str {
        &self.instance
    }
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    fn service_name(&self, service: &str) -> Result<ServiceName> {
        let full = names::service(&self.instance, service);
        full.as_str()
            .try_into()
            .map_err(|e| anyhow!("service name {full}: {e:?}"))
    }

    fn pubsub<T: ZeroCopySend + Debug + Copy + 'static>(
        &self,
        service: &str,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>> {
        let name = self.service_name(service)?;
        let open = |max_buffer: usize| {
            self.node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .max_publishers(1)
                .max_subscribers(MAX_SUBSCRIBERS)
                .subscriber_max_buffer_size(max_buffer)
                .history_size(0)
                .enable_safe_overflow(true)
                .open_or_create()
        };
        // A bridge that follows the older contract (max buffer 4) may have created the service:
        // asking for more then fails, and its smaller limit is taken as it is.
        match open(max_buffer(service)) {
            Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::DoesNotSupportRequestedMinBufferSize,
            )) => open(SUBSCRIBER_BUFFER),
            r => r,
        }
        .map_err(|e| anyhow!("cannot open service {}: {e:?}", names::service(&self.instance, service)))
    }

    fn event(&self, service: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
        let name = self.service_name(&format!("{service}{}", names::EVENT_SUFFIX))?;
        self.node
            .service_builder(&name)
            .event()
            .open_or_create()
            .map_err(|e| anyhow!("cannot open event service for {service}: {e:?}"))
    }

    /// The only publisher of `service` (a second one fails: one writer per stream).
    pub fn publisher<T: ZeroCopySend + Debug + Copy + 'static>(&self, service: &str) -> Result<Pub<T>> {
        let publisher = self.pubsub::<T>(service)?.publisher_builder().create().map_err(|e| {
            anyhow!(
                "cannot publish on {}: {e:?} (is another process already publishing on this instance?)",
                names::service(&self.instance, service)
            )
        })?;
        let notifier = self
            .event(service)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("notifier for {service}: {e:?}"))?;
        Ok(Pub { publisher, notifier })
    }

    pub fn subscriber<T: ZeroCopySend + Debug + Copy + 'static>(&self, service: &str) -> Result<Sub<T>> {
        let subscriber = self
            .pubsub::<T>(service)?
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| anyhow!("subscriber for {service}: {e:?}"))?;
        let listener = self
            .event(service)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("listener for {service}: {e:?}"))?;
        Ok(Sub { subscriber, listener })
    }

    /// A recorder's subscriber: the deepest queue the service allows (up to [`max_buffer`])
    /// and no listener (its wake-ups would cost every publisher a
    /// syscall per sample: a recorder polls instead).
    pub fn deep_subscriber<T: ZeroCopySend + Debug + Copy + 'static>(&self, service: &str) -> Result<DeepSub<T>> {
        let factory = self.pubsub::<T>(service)?;
        let buffer = factory
            .static_config()
            .subscriber_max_buffer_size()
            .min(max_buffer(service));
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| anyhow!("subscriber for {service}: {e:?}"))?;
        Ok(DeepSub { subscriber, buffer })
    }

    /// Remove what crashed processes left behind (their publisher slots, shared memory).
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// Publisher of one service, with the event used to wake a blocked reader.
pub struct Pub<T: ZeroCopySend + Debug + Copy + 'static> {
    publisher: Publisher<Svc, T, ()>,
    notifier: Notifier<Svc>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Pub<T> {
    /// Zero-copy publish: loan a chunk, write, send. Returns the number of subscribers reached.
    #[inline]
    pub fn send(&self, value: T) -> Result<usize> {
        let sample = self.publisher.loan_uninit().map_err(|e| anyhow!("loan: {e:?}"))?;
        sample.write_payload(value).send().map_err(|e| anyhow!("send: {e:?}"))
    }

    /// Wake any reader blocked on this stream's event (after [`Self::send`]).
    #[inline]
    pub fn notify(&self) -> Result<()> {
        self.notifier.notify().map(|_| ()).map_err(|e| anyhow!("notify: {e:?}"))
    }

    /// Publish and wake any reader blocked in [`Sub::wait`] (lockstep). Always notifies: the
    /// sender cannot know how its peer waits, and a peer that blocks must never miss a wake-up.
    #[inline]
    pub fn send_and_notify(&self, value: T) -> Result<usize> {
        let n = self.send(value)?;
        self.notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        Ok(n)
    }
}

/// Subscriber of one service.
pub struct Sub<T: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<Svc, T, ()>,
    listener: Listener<Svc>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Sub<T> {
    /// Drain the queue and return the newest sample, if any arrived.
    #[inline]
    pub fn latest(&self) -> Result<Option<T>> {
        let mut newest = None;
        while let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("receive: {e:?}"))? {
            newest = Some(*sample);
        }
        Ok(newest)
    }

    /// Call `f` on every queued sample, oldest first.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize> {
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("receive: {e:?}"))? {
            f(&sample);
            n += 1;
        }
        Ok(n)
    }

    /// The file descriptor that becomes readable when the publisher notifies: for a loop that
    /// waits on it together with other descriptors (ppoll/epoll), e.g. a bridge's socket. It
    /// never changes; fetch it once, outside the loop (iceoryx2 locks to hand it out).
    pub fn notification_fd(&self) -> std::os::fd::RawFd {
        // SAFETY: the descriptor lives as long as the listener; it is only read here.
        unsafe { self.listener.file_descriptor().native_handle() }
    }

    /// Consume pending notifications without blocking (after a wake-up on [`Self::notification_fd`]).
    #[inline]
    pub fn clear_notifications(&self) -> Result<()> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| anyhow!("reading notifications: {e:?}"))
    }

    /// Block until the publisher notifies or `timeout` passes. Wake-ups can be spurious or
    /// coalesced: always check [`Sub::latest`] afterwards.
    pub fn wait(&self, timeout: Duration) -> Result<()> {
        interrupted_is_a_wake_up(self.listener.timed_wait(|_| {}, timeout)).context("waiting for a notification")
    }

    /// Wait until a sample is queued or the absolute time `deadline_ns` passes; returns whether
    /// one is queued. `expected_ns` is when the next sample should arrive: `Hybrid` blocks until
    /// `spin` before it, then spins. Every strategy returns as soon as a sample is there.
    #[inline]
    pub fn wait_until(&self, strategy: WaitStrategy, expected_ns: u64, deadline_ns: u64) -> Result<bool> {
        let ready = || self.subscriber.has_samples().map_err(|e| anyhow!("has_samples: {e:?}"));
        let block_until = |until: u64| -> Result<bool> {
            loop {
                if ready()? {
                    return Ok(true);
                }
                let now = crate::clock::now_ns();
                if now >= until {
                    return Ok(false);
                }
                interrupted_is_a_wake_up(self.listener.timed_wait(|_| {}, Duration::from_nanos(until - now)))
                    .map_err(|e| anyhow!("waiting for a notification: {e:?}"))?;
            }
        };
        let spin_until = |until: u64| -> Result<bool> {
            loop {
                if ready()? {
                    // Leave the notification pending: see `wait_with`.
                    return Ok(true);
                }
                if crate::clock::now_ns() >= until {
                    return Ok(false);
                }
                std::hint::spin_loop();
            }
        };
        match strategy {
            WaitStrategy::Block => block_until(deadline_ns),
            WaitStrategy::Spin => spin_until(deadline_ns),
            WaitStrategy::Hybrid { spin } => {
                let switch = expected_ns.saturating_sub(spin.as_nanos() as u64).min(deadline_ns);
                if block_until(switch)? {
                    return Ok(true);
                }
                spin_until(deadline_ns)
            }
        }
    }

    /// Wait for samples with `strategy`; returns after at most about `timeout` either way.
    /// Wake-ups can be spurious: check [`Sub::latest`] / [`Sub::drain`] afterwards.
    pub fn wait_with(&self, strategy: WaitStrategy, timeout: Duration) -> Result<()> {
        let spin_for = match strategy {
            WaitStrategy::Block => Duration::ZERO,
            WaitStrategy::Spin => timeout,
            WaitStrategy::Hybrid { spin } => spin.min(timeout),
        };
        if !spin_for.is_zero() {
            let t0 = std::time::Instant::now();
            while t0.elapsed() < spin_for {
                if self
                    .subscriber
                    .has_samples()
                    .map_err(|e| anyhow!("has_samples: {e:?}"))?
                {
                    // The pending notification is left in place: while it is pending, further
                    // notifies are a plain atomic (no syscall); a later blocking wait may wake
                    // once spuriously, which every caller tolerates.
                    return Ok(());
                }
                std::hint::spin_loop();
            }
            if strategy == WaitStrategy::Spin {
                return Ok(());
            }
        }
        self.wait(timeout.saturating_sub(spin_for))
    }
}

/// A recorder's subscriber (see [`Endpoint::deep_subscriber`]).
pub struct DeepSub<T: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<Svc, T, ()>,
    buffer: usize,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> DeepSub<T> {
    /// Its queue depth: [`max_buffer`], or less when the service was created with less.
    pub fn buffer_size(&self) -> usize {
        self.buffer
    }
    /// Call `f` on every queued sample, oldest first; at most `max` of them (a bound on the time
    /// spent here while a publisher keeps sending).
    #[inline]
    pub fn drain(&self, max: usize, mut f: impl FnMut(&T)) -> Result<usize> {
        let mut n = 0;
        while n < max {
            match self.subscriber.receive().map_err(|e| anyhow!("receive: {e:?}"))? {
                Some(sample) => f(&sample),
                None => break,
            }
            n += 1;
        }
        Ok(n)
    }
}

/// A wait that a signal interrupted (EINTR: SIGINT, SIGTERM, SIGCONT after a SIGSTOP, ...) is
/// a spurious wake-up, not an error: every caller checks its stop flag and its condition again.
fn interrupted_is_a_wake_up(
    r: core::result::Result<u64, ListenerWaitError>,
) -> core::result::Result<(), ListenerWaitError> {
    match r {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(e),
    }
}

/// What a run left in shared memory: services and nodes (alive or dead) of one instance.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Leftovers {
    pub services: Vec<String>,
    pub nodes: Vec<String>,
}

impl Leftovers {
    pub fn is_clean(&self) -> bool {
        self.services.is_empty() && self.nodes.is_empty()
    }
}

/// List the iceoryx2 services and nodes that still exist under `armctl/<instance>/`.
pub fn leftovers(instance: &str) -> Result<Leftovers> {
    let config = Config::default();
    let prefix = format!("armctl/{instance}/");
    let node_prefix = format!("{instance}/");
    let mut out = Leftovers::default();
    crate::unstick::listing(|| {
        Svc::list(&config, |details| {
            let name = details.static_details.name().to_string();
            if name.starts_with(&prefix) {
                out.services.push(name);
            }
            CallbackProgression::Continue
        })
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 services: {e:?}"))?;
    crate::unstick::listing(|| {
        Node::<Svc>::list(&config, |state| {
            let (kind, name) = match &state {
                NodeState::Alive(v) => ("alive", v.details().as_ref().map(|d| d.name().to_string())),
                NodeState::Dead(v) => ("dead", v.details().as_ref().map(|d| d.name().to_string())),
                _ => ("unknown", None),
            };
            if let Some(n) = name.filter(|n| n.starts_with(&node_prefix)) {
                out.nodes.push(format!("{n} ({kind})"));
            }
            CallbackProgression::Continue
        })
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    out.services.sort();
    out.nodes.sort();
    Ok(out)
}

/// What became of a peer's iceoryx2 node `<instance>/<role>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    Alive,
    /// Its process died without removing it (killed, crashed).
    Dead,
    /// No such node: never started, or ended cleanly.
    Absent,
}

/// The state of the node `<instance>/<role>` (a directory listing: not for the hot path).
pub fn peer_state(instance: &str, role: &str) -> Result<PeerState> {
    let config = Config::default();
    let want = format!("{instance}/{role}");
    let mut found = PeerState::Absent;
    crate::unstick::listing(|| {
        Node::<Svc>::list(&config, |state| {
            let (s, name) = match &state {
                NodeState::Alive(v) => (PeerState::Alive, v.details().as_ref().map(|d| d.name().to_string())),
                NodeState::Dead(v) => (PeerState::Dead, v.details().as_ref().map(|d| d.name().to_string())),
                _ => return CallbackProgression::Continue,
            };
            if name.as_deref() == Some(want.as_str()) {
                // One alive node of that name wins over dead ones a crash left behind.
                if found != PeerState::Alive {
                    found = s;
                }
            }
            CallbackProgression::Continue
        })
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::JointState;

    fn instance(tag: &str) -> String {
        format!("ipc-{tag}-{}", std::process::id())
    }

    #[test]
    fn a_recorder_gets_the_deep_queue_and_every_other_subscriber_keeps_four() {
        let ep = Endpoint::new(&instance("deep"), "t").unwrap();
        let publisher = ep.publisher::<JointState>(names::JOINT_STATE).unwrap();
        let shallow = ep.subscriber::<JointState>(names::JOINT_STATE).unwrap();
        let deep = ep.deep_subscriber::<JointState>(names::JOINT_STATE).unwrap();
        assert_eq!(deep.buffer_size(), max_buffer(names::JOINT_STATE));
        let n = 1000u64;
        for seq in 0..n {
            publisher
                .send(JointState {
                    seq,
                    ..Default::default()
                })
                .unwrap();
        }
        // Safe overflow: the node's subscriber kept its newest 4, the recorder's all of them.
        let mut got = Vec::new();
        shallow.drain(|s| got.push(s.seq)).unwrap();
        assert_eq!(got, (n - SUBSCRIBER_BUFFER as u64..n).collect::<Vec<_>>());
        let mut all = Vec::new();
        deep.drain(usize::MAX, |s| all.push(s.seq)).unwrap();
        assert_eq!(all, (0..n).collect::<Vec<_>>());
    }

    #[test]
    fn a_service_an_older_bridge_created_with_four_still_opens_with_its_limit() {
        let inst = instance("old");
        let ep = Endpoint::new(&inst, "bridge").unwrap();
        // The older contract: subscriber_max_buffer_size 4, created first.
        let name: ServiceName = names::service(&inst, names::JOINT_STATE).as_str().try_into().unwrap();
        let _old = ep
            .node()
            .service_builder(&name)
            .publish_subscribe::<JointState>()
            .max_publishers(1)
            .max_subscribers(MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(4)
            .history_size(0)
            .enable_safe_overflow(true)
            .create()
            .unwrap();
        let ours = Endpoint::new(&inst, "controller").unwrap();
        let _sub = ours.subscriber::<JointState>(names::JOINT_STATE).unwrap();
        let deep = ours.deep_subscriber::<JointState>(names::JOINT_STATE).unwrap();
        assert_eq!(deep.buffer_size(), 4);
    }
}

//! The live source: iceoryx2 subscribers on an instance's low-rate services, attached only while
//! its controller runs.
//!
//! Why it cannot disturb the loop: it subscribes to the controller's status, timing and events
//! and the plant's timing and announcement (all at the status rate or lower), never to the
//! 1 kHz joint state or torque command, so neither node's hot path gains a receiver; publishers
//! never wait for a subscriber (safe overflow). It attaches when the controller's node is alive
//! and detaches as soon as the controller reports its run finished (or its node goes), so a
//! finished run's shared memory is not kept alive by a viewer.

use super::model::{Model, Names};
use anyhow::Result;
use msgs::{names, ControllerEvent, ControllerStatus, LoopTiming, PlantInfo, PlantTiming};
use recording::Wire;
use std::time::{Duration, Instant};
use transport::ipc::{peer_state, Endpoint, PeerState, Sub};
use transport::registry;

/// How often the controller's node and the registry are looked up (a directory listing each).
const CHECK_EVERY: Duration = Duration::from_millis(250);
/// No status for this long while attached: the instance is said to be silent.
const SILENT_AFTER: Duration = Duration::from_secs(1);

struct Ports {
    status: Sub<ControllerStatus>,
    timing: Sub<LoopTiming>,
    plant_timing: Sub<PlantTiming>,
    plant_info: Sub<PlantInfo>,
    events: Sub<ControllerEvent>,
    // Last: the ports go before their node.
    _ep: Endpoint,
}

impl Ports {
    fn open(instance: &str) -> Result<Self> {
        let ep = Endpoint::new(instance, &format!("top-{}", std::process::id()))?;
        Ok(Ports {
            status: ep.subscriber(names::CONTROLLER_STATUS)?,
            timing: ep.subscriber(names::LOOP_TIMING)?,
            plant_timing: ep.subscriber(names::PLANT_TIMING)?,
            plant_info: ep.subscriber(names::PLANT_INFO)?,
            events: ep.subscriber(names::EVENTS)?,
            _ep: ep,
        })
    }

    /// Everything queued, in service order; the number of statuses.
    fn drain(&self, m: &mut Model) -> Result<usize> {
        self.plant_info.drain(|p| m.feed(&Wire::PlantInfo(*p)))?;
        self.plant_timing.drain(|p| m.feed(&Wire::PlantTiming(*p)))?;
        self.events.drain(|e| m.feed(&Wire::Event(*e)))?;
        self.timing.drain(|t| m.feed(&Wire::LoopTiming(*t)))?;
        self.status.drain(|s| m.feed(&Wire::ControllerStatus(*s)))
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Link {
    /// No controller node on the instance (never started, or gone).
    Waiting(PeerState),
    Attached,
    /// The run finished; waiting for its controller to go before attaching to a next run.
    Finished,
    /// Attaching failed (e.g. the services exist with another layout); retried.
    Failed(String),
}

pub struct Live {
    instance: String,
    ports: Option<Ports>,
    link: Link,
    last_check: Option<Instant>,
    last_status: Option<Instant>,
    /// The registry entry the names come from (its pid), so a new run's names replace them.
    names_pid: Option<u32>,
    runs_seen: u64,
}

impl Live {
    pub fn new(instance: &str) -> Self {
        Live {
            instance: instance.to_string(),
            ports: None,
            link: Link::Waiting(PeerState::Absent),
            last_check: None,
            last_status: None,
            names_pid: None,
            runs_seen: 0,
        }
    }

    /// Read what arrived and follow the instance's life. Never fails: a problem is shown.
    pub fn poll(&mut self, m: &mut Model) {
        if let Some(p) = &self.ports {
            match p.drain(m) {
                Ok(n) if n > 0 => self.last_status = Some(Instant::now()),
                Ok(_) => {}
                Err(e) => self.detach(Link::Failed(format!("{e:#}"))),
            }
            if m.finished() && self.ports.is_some() {
                self.detach(Link::Finished);
            }
        }
        if self.last_check.is_some_and(|t| t.elapsed() < CHECK_EVERY) {
            return;
        }
        self.last_check = Some(Instant::now());
        self.refresh_names(m);
        let peer = peer_state(&self.instance, "controller").unwrap_or(PeerState::Absent);
        match (&self.link, peer) {
            (Link::Attached, PeerState::Alive) => {}
            (Link::Attached, p) => self.detach(Link::Waiting(p)),
            // The finished run's controller is still ending: do not re-attach to it.
            (Link::Finished, PeerState::Alive) => {}
            (_, PeerState::Alive) => self.attach(m),
            (Link::Finished, _) => {}
            (_, p) => self.link = Link::Waiting(p),
        }
    }

    fn attach(&mut self, m: &mut Model) {
        match Ports::open(&self.instance) {
            Ok(p) => {
                if self.runs_seen > 0 {
                    m.reset();
                }
                self.runs_seen += 1;
                self.ports = Some(p);
                self.link = Link::Attached;
                self.last_status = None;
            }
            Err(e) => self.link = Link::Failed(format!("{e:#}")),
        }
    }

    fn detach(&mut self, link: Link) {
        self.ports = None;
        self.link = link;
    }

    fn refresh_names(&mut self, m: &mut Model) {
        match registry::lookup(&self.instance) {
            Some(info) if registry::alive(&info) && self.names_pid != Some(info.pid) => {
                self.names_pid = Some(info.pid);
                m.names = Names::from_registry(&info);
            }
            _ => {}
        }
    }

    /// The source and its state, for the header.
    pub fn describe(&self, m: &Model) -> String {
        let i = &self.instance;
        match &self.link {
            Link::Attached => match self.last_status {
                None => format!("live instance {i}: attached, waiting for the controller's first status"),
                Some(t) if t.elapsed() > SILENT_AFTER => {
                    format!(
                        "live instance {i}: attached, no status for {:.1} s",
                        t.elapsed().as_secs_f64()
                    )
                }
                Some(_) => format!("live instance {i}: attached"),
            },
            Link::Finished => format!(
                "live instance {i}: run finished at t={:.3} s; detached, waiting for a next run",
                m.status.map_or(0.0, |s| s.t)
            ),
            Link::Waiting(PeerState::Dead) => {
                format!("live instance {i}: its controller died; waiting for a next run")
            }
            Link::Waiting(_) if self.runs_seen > 0 => {
                format!("live instance {i}: the controller has gone; waiting for a next run")
            }
            Link::Waiting(_) => format!("live instance {i}: not running (no controller yet); waiting"),
            Link::Failed(e) => format!("live instance {i}: cannot attach ({e}); retrying"),
        }
    }
}

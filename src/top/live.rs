//! The live view of an instance over a [`Source`] (this host's shared memory, or a zenoh
//! gateway with `--zenoh`), attached only while its controller runs.
//!
//! Why it cannot disturb the loop: its interest is [`recording::Interest::LOW_RATE`], the
//! controller's status, timing and events and the plant's timing and announcement (all at the
//! status rate or lower), never the 1 kHz joint state or torque command, so neither node's hot
//! path gains a receiver; publishers never wait for a subscriber (safe overflow). It attaches when the controller's node is alive
//! and detaches as soon as the controller reports its run finished (or its node goes), so a
//! finished run's shared memory is not kept alive by a viewer.

use super::model::{Model, Names};
use recording::{Presence, Source};
use std::time::{Duration, Instant};

/// How often the controller's presence and the instance's entry are looked up (locally a
/// directory listing each).
const CHECK_EVERY: Duration = Duration::from_millis(250);
/// No status for this long while attached: the instance is said to be silent.
const SILENT_AFTER: Duration = Duration::from_secs(1);

#[derive(Debug, Clone, PartialEq)]
enum Link {
    /// No controller node on the instance (never started, or gone).
    Waiting(Presence),
    Attached,
    /// The run finished; waiting for its controller to go before attaching to a next run.
    Finished,
    /// Attaching failed (e.g. the services exist with another layout); retried.
    Failed(String),
}

pub struct Live {
    src: Box<dyn Source>,
    link: Link,
    last_check: Option<Instant>,
    last_status: Option<Instant>,
    /// The registry entry the names come from (its pid), so a new run's names replace them.
    names_pid: Option<u32>,
    runs_seen: u64,
}

impl Live {
    /// Over a source made with [`recording::Interest::LOW_RATE`], detached.
    pub fn new(src: Box<dyn Source>) -> Self {
        Live {
            src,
            link: Link::Waiting(Presence::Absent),
            last_check: None,
            last_status: None,
            names_pid: None,
            runs_seen: 0,
        }
    }

    /// Read what arrived and follow the instance's life. Never fails: a problem is shown.
    pub fn poll(&mut self, m: &mut Model) {
        if self.src.attached() {
            let mut statuses = 0;
            let r = self.src.drain(&mut |msg| {
                statuses += usize::from(matches!(msg.wire, recording::Wire::ControllerStatus(_)));
                m.feed(&msg.wire);
            });
            match r {
                Ok(_) if statuses > 0 => self.last_status = Some(Instant::now()),
                Ok(_) => {}
                Err(e) => self.detach(Link::Failed(format!("{e:#}"))),
            }
            if m.finished() && self.src.attached() {
                self.detach(Link::Finished);
            }
        }
        if self.last_check.is_some_and(|t| t.elapsed() < CHECK_EVERY) {
            return;
        }
        self.last_check = Some(Instant::now());
        self.refresh_names(m);
        let peer = self.src.presence("controller");
        match (&self.link, peer) {
            (Link::Attached, Presence::Alive) => {}
            (Link::Attached, p) => self.detach(Link::Waiting(p)),
            // The finished run's controller is still ending: do not re-attach to it.
            (Link::Finished, Presence::Alive) => {}
            (_, Presence::Alive) => self.attach(m),
            (Link::Finished, _) => {}
            (_, p) => self.link = Link::Waiting(p),
        }
    }

    fn attach(&mut self, m: &mut Model) {
        match self.src.attach() {
            Ok(()) => {
                if self.runs_seen > 0 {
                    m.reset();
                }
                self.runs_seen += 1;
                self.link = Link::Attached;
                self.last_status = None;
            }
            Err(e) => self.link = Link::Failed(format!("{e:#}")),
        }
    }

    fn detach(&mut self, link: Link) {
        self.src.detach();
        self.link = link;
    }

    fn refresh_names(&mut self, m: &mut Model) {
        match self.src.info() {
            Some(info) if self.names_pid != Some(info.pid) => {
                self.names_pid = Some(info.pid);
                m.names = Names::from_registry(&info);
            }
            _ => {}
        }
    }

    /// The source and its state, for the header.
    pub fn describe(&self, m: &Model) -> String {
        let i = self.src.describe();
        match &self.link {
            Link::Attached => match self.last_status {
                None => format!("{i}: attached, waiting for the controller's first status"),
                Some(t) if t.elapsed() > SILENT_AFTER => {
                    format!("{i}: attached, no status for {:.1} s", t.elapsed().as_secs_f64())
                }
                Some(_) => format!("{i}: attached"),
            },
            Link::Finished => format!(
                "{i}: run finished at t={:.3} s; detached, waiting for a next run",
                m.status.map_or(0.0, |s| s.t)
            ),
            Link::Waiting(Presence::Dead) => {
                format!("{i}: its controller died; waiting for a next run")
            }
            Link::Waiting(_) if self.runs_seen > 0 => {
                format!("{i}: the controller has gone; waiting for a next run")
            }
            Link::Waiting(_) => format!("{i}: not running (no controller yet); waiting"),
            Link::Failed(e) => format!("{i}: cannot attach ({e}); retrying"),
        }
    }
}

//! Where an instance's messages come from, for the tools that watch it (`armctl record`, `top`,
//! `monitor`, `list`/`status`, the gateway): the local shared memory (`transport::source::Local`)
//! or a zenoh gateway on another host (`remote::RemoteSource`). Each tool is written once over
//! [`Source`]; a second source of messages is a second implementation, not a copy of the tool.
//!
//! A source follows the instance's life: the tool asks [`Source::presence`] at a few hertz,
//! [`Source::attach`]es when the controller is there and [`Source::detach`]es when its run has
//! finished, so a finished run's resources are not kept alive by a viewer.

use crate::wire::{Msg, SERVICES};
use records::InstanceInfo;

/// Number of services a source can carry (indices into [`SERVICES`]).
pub const N: usize = SERVICES.len();

/// Which services a tool reads, and how much it must not miss.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interest {
    /// Bit `k` set: the service `SERVICES[k]`.
    pub services: u8,
    /// Deep queues (every message, e.g. a recorder) rather than the newest few (a viewer).
    pub deep: bool,
}

impl Interest {
    /// Every service, every message: a recorder, a gateway.
    pub const ALL: Interest = Interest {
        services: (1 << N) - 1,
        deep: true,
    };
    /// The services at the status rate or lower (status, loop timing, plant timing, plant
    /// info, events): a viewer that never adds a receiver to the 1 kHz streams.
    pub const LOW_RATE: Interest = Interest {
        services: (1 << N) - 1 - 0b11,
        deep: false,
    };

    pub fn has(&self, service_index: usize) -> bool {
        self.services & (1 << service_index) != 0
    }
}

/// Whether one of the instance's nodes (`controller`, `plant`) is there, as the source sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presence {
    Alive,
    /// Its process died without ending cleanly (killed, crashed; remotely: its gateway says so).
    Dead,
    /// Not there: never started, ended cleanly, or (remotely) no gateway for the instance.
    Absent,
}

/// What a source knows it lost before a message reached the tool (beyond `seq` gaps the tool
/// counts itself), per service in [`SERVICES`] order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Upstream {
    /// Dropped on the way (a gateway's full queue, a congested link).
    pub dropped: [u64; N],
    /// Left out on purpose (a gateway's `--state-rate` decimation): gaps that are not losses.
    pub decimated: [u64; N],
}

/// A source of one instance's messages.
pub trait Source: Send {
    /// Open the ports for this source's [`Interest`]. Attaching twice is a no-op.
    fn attach(&mut self) -> anyhow::Result<()>;
    /// Close the ports (dropping what is queued).
    fn detach(&mut self);
    fn attached(&self) -> bool;
    /// Hand every message that has arrived since the last call to `each`, in arrival order
    /// within a service; the number handed. `log_time_ns` is when this source received it
    /// (CLOCK_MONOTONIC of this host). Nothing while detached. Errors mean the source broke (the
    /// tool shows the reason and may re-attach), not that one message was bad: those are
    /// skipped and counted by the source.
    fn drain(&mut self, each: &mut dyn FnMut(Msg)) -> anyhow::Result<usize>;
    /// The presence of the node `<instance>/<role>`; cheap enough to ask at 4 Hz.
    fn presence(&mut self, role: &str) -> Presence;
    /// The instance's registry entry (names, scenario, law) when its controller published one.
    fn info(&mut self) -> Option<InstanceInfo>;
    /// The text of the instance's scenario file (for a recording's metadata): locally the file
    /// the registry entry names; remotely what the gateway read on its host.
    fn scenario_text(&mut self) -> Option<String> {
        let f = self.info()?.scenario_file;
        std::fs::read_to_string(f).ok()
    }
    /// Losses and decimation upstream of this source, counted since it was made.
    fn upstream(&self) -> Upstream {
        Upstream::default()
    }
    /// One line for a header or a log: the source and where it is, e.g. `local instance arm1`
    /// or `zenoh host robot-pc instance arm1 via tcp/10.0.0.2:7447`.
    fn describe(&self) -> String;
}

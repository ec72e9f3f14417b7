//! iceoryx2 plumbing and OS set-up shared by the nodes: per-instance services with one QoS,
//! the monotonic clock and absolute-deadline sleep, and real-time requests with a report of
//! what actually took effect. The pure control core never sees any of this.

pub mod clock;
pub mod control;
pub mod ipc;
pub mod listing;
pub mod logging;
pub mod process;
pub mod registry;
pub mod rt;
pub mod rt_alloc;
pub mod service;
pub mod source;
pub mod stall;
pub mod unstick;
pub mod wire;

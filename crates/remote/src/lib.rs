//! The zenoh side of `armctl gateway` and of the remote tools (docs/ZENOH.md).
//!
//! - [`keys`]: the key expressions, `armctl/<host>/<instance>/...`.
//! - [`codec`]: the two payload encodings (the wire bytes; JSON for dashboards) and the
//!   attachment that carries the wire version and the gateway's counters.
//! - [`session`]: opening a zenoh session from the command line's `--zenoh` options.
//! - [`source`]: [`RemoteSource`], an instance's messages from its gateway (`recording::Source`).
//! - [`list`]: every instance on the network; [`control`]: remote supervision.
//!
//! No iceoryx2 here: a remote host links this crate, `msgs` (without its `ipc` feature) and
//! `recording`, never the shared-memory transport.

pub mod codec;
pub mod control;
pub mod keys;
pub mod list;
pub mod session;
pub mod source;

pub use list::RemoteInstance;
pub use session::ZenohArgs;
pub use source::RemoteSource;

//! MCAP recordings of one instance: which channels a file has, how each message is encoded, and
//! a writer and reader for them. No IPC here: `armctl record` subscribes and hands messages to
//! [`Writer`]; replay, export, `armctl top` and the tests read files with [`read`].
//!
//! Every wire message is kept twice (docs/RECORDING.md):
//! - raw, on `/raw/<service>`: the message's own bytes (`#[repr(C)]`, docs/WIRE.md), schema
//!   encoding [`RAW_SCHEMA_ENCODING`] (the schema data is the type's layout as JSON), message
//!   encoding [`RAW_MESSAGE_ENCODING`]. Decoding gives back the exact struct: replay is exact.
//! - as JSON with a JSON Schema, on `/<service>`, for Foxglove and PlotJuggler.
//!
//! Times: `log_time` is when the recorder received the message (CLOCK_MONOTONIC, ns);
//! `publish_time` is the message's own `stamp_ns`.

pub mod json;
pub mod reader;
pub mod source;
pub mod wire;
pub mod writer;

pub use reader::{read, Recording};
pub use source::{Interest, Presence, Source, Upstream};
pub use wire::{Msg, Wire};
pub use writer::Writer;

/// MCAP profile of our files.
pub const PROFILE: &str = "armctl";
/// Schema encoding of the raw channels: the schema data is a JSON [`msgs::layout::TypeLayout`]
/// description plus the wire version.
pub const RAW_SCHEMA_ENCODING: &str = "armctl-wire";
/// Message encoding of the raw channels: the `#[repr(C)]` bytes of this wire version.
pub const RAW_MESSAGE_ENCODING: &str = "armctl-wire-v3";
const _: () = assert!(msgs::WIRE_VERSION == 3, "RAW_MESSAGE_ENCODING names the wire version");

/// Topic of a service's raw channel.
pub fn raw_topic(service: &str) -> String {
    format!("/raw/{service}")
}
/// Topic of a service's JSON channel.
pub fn json_topic(service: &str) -> String {
    format!("/{service}")
}

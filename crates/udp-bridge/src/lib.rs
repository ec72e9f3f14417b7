//! An arm speaking UDP behind the armctl contract.
//!
//! - [`proto`]: the datagram protocol of docs/UDP.md (encode/decode, malformed-datagram counts).
//! - [`bridge`]: `udp-bridge`, the plant side of the shared-memory contract (via bridge-kit) on
//!   one end and the device's UDP on the other; it replaces plant-sim-node unchanged for the
//!   controller.
//! - [`device`]: `udp-sim-device`, the simulated arm behind the protocol, for tests and for
//!   measuring what the bridge adds.

pub mod bridge;
pub mod device;
pub mod proto;

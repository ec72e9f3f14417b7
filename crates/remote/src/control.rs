//! Remote supervision through a gateway (interface 5 of issue 13). Placeholder signature only:
//! the GATEWAY branch has the implementation.

use crate::ZenohArgs;
use anyhow::{anyhow, Result};
use records::{ControlCommand, ControlOutcome};
use std::time::Duration;

/// A zenoh `get` on `armctl/<host>/<instance>/control`, answered by the gateway.
pub fn request(
    _args: &ZenohArgs,
    _instance: &str,
    _cmd: ControlCommand,
    _reason: &str,
    _timeout: Duration,
) -> Result<ControlOutcome> {
    Err(anyhow!("remote control is not built yet"))
}

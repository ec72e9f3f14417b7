//! The plant side of the armctl wire contract, as a library: what plant-sim-node and every
//! hardware bridge must do identically, implemented once.
//!
//! - [`check`]: which torque commands may be applied ([`Reject`] reasons, counted; the first of
//!   each kind logged off the hot path).
//! - [`watchdog`]: the command watchdog (brakes until the first command, then the scenario's
//!   action after `command_timeout` without a valid command).
//! - [`limits`]: the announced torque limits, enforced (clip and flag `TORQUE_SATURATED`).
//! - [`ports`]: the plant's iceoryx2 ports (JointState, PlantTiming, PlantInfo out; TorqueCommand in).
//! - [`report`]: the PlantInfo handshake (with the plant's limits) and the PlantTiming counters
//!   and histograms, sent on the one cadence of docs/WIRE.md ("Handshake").
//! - [`PlantSide`]: all of the above wired together for a real-time loop.
//! - [`hardware`]: the one trait a hardware bridge implements ([`Hardware`]: read, write,
//!   brakes, limits), the bridge's [`ArmSpec`], and its checked [`announcement`]
//!   ([`PlantSide::for_hardware`]).
//!
//! Nothing here allocates, locks or logs per tick; logging happens on state transitions and at
//! the low reporting rate.

pub mod check;
pub mod hardware;
pub mod limits;
pub mod ports;
pub mod report;
pub mod side;
pub mod watchdog;

pub use check::{CommandCheck, Reject};
pub use hardware::{announcement, ArmSpec, Hardware, Sample};
pub use limits::saturate;
pub use ports::PlantPorts;
pub use report::{plant_info, PlantStats, REPORT_EVERY};
pub use side::{Commands, PlantSide, MAX_COMMANDS_PER_POLL};
pub use watchdog::{Transition, Watchdog};

//! Service names. Every service of a run lives under `armctl/<instance>/`, so two runs (or two
//! tests) on one machine never see each other.

/// Plant -> controller: `JointState`.
pub const JOINT_STATE: &str = "joint_state";
/// Controller -> plant: `TorqueCommand`.
pub const TORQUE_COMMAND: &str = "torque_command";
/// Controller -> monitors: `ControllerStatus`.
pub const CONTROLLER_STATUS: &str = "controller_status";
/// Controller -> monitors: `LoopTiming`.
pub const LOOP_TIMING: &str = "loop_timing";
/// Plant -> controller: `PlantInfo`, the handshake: at start, after every 20 states, at least
/// every 500 ms, and with every lockstep retransmit (docs/WIRE.md, "Handshake").
pub const PLANT_INFO: &str = "plant_info";
/// Plant -> controller, monitors: `PlantTiming`.
pub const PLANT_TIMING: &str = "plant_timing";
/// Controller -> monitors, recorders: `ControllerEvent`, the guard's events.
pub const EVENTS: &str = "events";
/// Supervisor -> controller, request-response: `ControlRequest`, answered by one
/// `ControlResponse` (`armctl stop`, `armctl resume`, a gateway forwarding a remote stop).
pub const CONTROL: &str = "control";
/// Suffix of the event service that signals new samples on a pub/sub service (lockstep wake-up).
pub const EVENT_SUFFIX: &str = "/event";

/// Longest accepted instance name.
pub const MAX_INSTANCE_LEN: usize = 64;

/// Full service name `armctl/<instance>/<service>`.
pub fn service(instance: &str, service: &str) -> String {
    format!("armctl/{instance}/{service}")
}

/// Instance names are path segments: ASCII letters, digits, `-`, `_`, `.`, 1..=64 characters.
pub fn validate_instance(instance: &str) -> Result<(), String> {
    let ok_chars = instance
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"-_.".contains(&b));
    if instance.is_empty() || instance.len() > MAX_INSTANCE_LEN || !ok_chars || instance.starts_with('.') {
        return Err(format!(
            "invalid instance name {instance:?}: use 1 to {MAX_INSTANCE_LEN} ASCII letters, digits, '-', '_' or '.', not starting with '.'"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_scoped_by_instance() {
        assert_eq!(service("run1", JOINT_STATE), "armctl/run1/joint_state");
        assert_ne!(service("a", JOINT_STATE), service("b", JOINT_STATE));
    }

    #[test]
    fn instance_validation() {
        assert!(validate_instance("test-42_x.y").is_ok());
        for bad in ["", "a/b", "a b", ".hidden", &"x".repeat(65)] {
            assert!(validate_instance(bad).is_err(), "{bad:?} accepted");
        }
    }
}

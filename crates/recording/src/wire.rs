//! The wire messages a recording holds, as one enum, and their raw encoding.

use msgs::{ControllerEvent, ControllerStatus, JointState, LoopTiming, PlantInfo, PlantTiming, TorqueCommand};

/// One wire message of any service. Kept by value (no box): a recording is read into one
/// `Vec` of these, and replay hands them on as they are.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wire {
    JointState(JointState),
    TorqueCommand(TorqueCommand),
    ControllerStatus(ControllerStatus),
    LoopTiming(LoopTiming),
    PlantTiming(PlantTiming),
    PlantInfo(PlantInfo),
    Event(ControllerEvent),
}

/// One recorded message: when the recorder got it, and the message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Msg {
    /// Receipt time at the recorder, CLOCK_MONOTONIC ns (the MCAP log time).
    pub log_time_ns: u64,
    pub wire: Wire,
}

/// Every service a recording holds: (service name, wire type name), in a fixed order (the
/// order of the channels in a file).
pub const SERVICES: [(&str, &str); 7] = [
    (msgs::names::JOINT_STATE, "armctl::JointState"),
    (msgs::names::TORQUE_COMMAND, "armctl::TorqueCommand"),
    (msgs::names::CONTROLLER_STATUS, "armctl::ControllerStatus"),
    (msgs::names::LOOP_TIMING, "armctl::LoopTiming"),
    (msgs::names::PLANT_TIMING, "armctl::PlantTiming"),
    (msgs::names::PLANT_INFO, "armctl::PlantInfo"),
    (msgs::names::EVENTS, "armctl::ControllerEvent"),
];

fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: every wire type is `#[repr(C)]` plain data (integers, floats, byte arrays) whose
    // padding the layout tests rule out (msgs::layout): every byte is initialised.
    unsafe { core::slice::from_raw_parts((v as *const T).cast::<u8>(), core::mem::size_of::<T>()) }
}

fn from_bytes<T: Copy>(b: &[u8]) -> Option<T> {
    (b.len() == core::mem::size_of::<T>()).then(|| {
        // SAFETY: the length matches, and every bit pattern is a valid value of a wire type
        // (integers, floats, byte arrays only).
        unsafe { core::ptr::read_unaligned(b.as_ptr().cast::<T>()) }
    })
}

impl Wire {
    /// Index into [`SERVICES`].
    pub fn service_index(&self) -> usize {
        match self {
            Wire::JointState(_) => 0,
            Wire::TorqueCommand(_) => 1,
            Wire::ControllerStatus(_) => 2,
            Wire::LoopTiming(_) => 3,
            Wire::PlantTiming(_) => 4,
            Wire::PlantInfo(_) => 5,
            Wire::Event(_) => 6,
        }
    }
    /// The service it travels on.
    pub fn service(&self) -> &'static str {
        SERVICES[self.service_index()].0
    }
    /// The message's own stamp, ns (PlantInfo has none: 0).
    pub fn stamp_ns(&self) -> u64 {
        match self {
            Wire::JointState(m) => m.stamp_ns,
            Wire::TorqueCommand(m) => m.stamp_ns,
            Wire::ControllerStatus(m) => m.stamp_ns,
            Wire::LoopTiming(m) => m.stamp_ns,
            Wire::PlantTiming(m) => m.stamp_ns,
            Wire::PlantInfo(_) => 0,
            Wire::Event(m) => m.stamp_ns,
        }
    }
    /// The message's `seq` (PlantInfo has none: None).
    pub fn seq(&self) -> Option<u64> {
        match self {
            Wire::JointState(m) => Some(m.seq),
            Wire::TorqueCommand(m) => Some(m.seq),
            Wire::ControllerStatus(m) => Some(m.seq),
            Wire::LoopTiming(m) => Some(m.seq),
            Wire::PlantTiming(m) => Some(m.seq),
            Wire::PlantInfo(_) => None,
            Wire::Event(m) => Some(m.seq),
        }
    }
    /// The wire bytes (the raw channel's message data).
    pub fn bytes(&self) -> &[u8] {
        match self {
            Wire::JointState(m) => bytes_of(m),
            Wire::TorqueCommand(m) => bytes_of(m),
            Wire::ControllerStatus(m) => bytes_of(m),
            Wire::LoopTiming(m) => bytes_of(m),
            Wire::PlantTiming(m) => bytes_of(m),
            Wire::PlantInfo(m) => bytes_of(m),
            Wire::Event(m) => bytes_of(m),
        }
    }
    /// Decode the wire bytes of the message type named `type_name`; None for an unknown type
    /// or a wrong length.
    pub fn decode(type_name: &str, b: &[u8]) -> Option<Wire> {
        Some(match type_name {
            "armctl::JointState" => Wire::JointState(from_bytes(b)?),
            "armctl::TorqueCommand" => Wire::TorqueCommand(from_bytes(b)?),
            "armctl::ControllerStatus" => Wire::ControllerStatus(from_bytes(b)?),
            "armctl::LoopTiming" => Wire::LoopTiming(from_bytes(b)?),
            "armctl::PlantTiming" => Wire::PlantTiming(from_bytes(b)?),
            "armctl::PlantInfo" => Wire::PlantInfo(from_bytes(b)?),
            "armctl::ControllerEvent" => Wire::Event(from_bytes(b)?),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_bytes_round_trip_every_type() {
        let mut q = [0.0; msgs::MAX_DOF];
        q[2] = -1.25;
        let js = JointState {
            seq: 7,
            q,
            ..Default::default()
        };
        let ev = ControllerEvent {
            kind: msgs::event_kind::LAW_FAULT,
            value: 0.01,
            ..Default::default()
        };
        let all = [
            Wire::JointState(js),
            Wire::TorqueCommand(TorqueCommand::default()),
            Wire::ControllerStatus(ControllerStatus::default()),
            Wire::LoopTiming(LoopTiming::default()),
            Wire::PlantTiming(PlantTiming::default()),
            Wire::PlantInfo(PlantInfo::unlimited("lewis", 2, 1000.0, 50_000_000, true)),
            Wire::Event(ev),
        ];
        for w in all {
            let (_, ty) = SERVICES[w.service_index()];
            assert_eq!(Wire::decode(ty, w.bytes()), Some(w), "{ty}");
            assert_eq!(Wire::decode(ty, &w.bytes()[1..]), None, "{ty}: a short message decodes");
        }
    }
}

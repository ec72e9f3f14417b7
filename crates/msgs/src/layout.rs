//! The byte layout of every wire type, as the compiler laid it out (`offset_of!`, `size_of`).
//! Bindings in other languages (include/armctl/wire.h, bindings/python/armctl_wire.py) and the
//! tables of docs/WIRE.md are tested against this table, so none of them can drift from Rust.

use crate::*;
use core::mem::{align_of, offset_of, size_of};

/// One field: its name (as in Rust, C and Python), byte offset, size and element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    /// Element type: `u8`, `u32`, `u64`, `f64`, or the name of a nested wire type.
    pub elem: &'static str,
    /// Array length (1 for a scalar).
    pub len: usize,
}

/// One wire type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeLayout {
    /// Rust (and C, Python) struct name.
    pub name: &'static str,
    /// The iceoryx2 type name every language must announce.
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<Field>,
}

fn size_of_field<T, F>(_: impl FnOnce(&T) -> &F) -> usize {
    size_of::<F>()
}

macro_rules! layout {
    (@len) => { 1 };
    (@len $len:expr) => { $len };
    ($t:ident { $($f:ident : $elem:literal $(* $len:expr)?),* $(,)? }) => {
        TypeLayout {
            name: stringify!($t),
            // The name `#[type_name(...)]` gives iceoryx2 (checked against it in the tests).
            type_name: concat!("armctl::", stringify!($t)),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(Field {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                size: size_of_field(|x: &$t| &x.$f),
                elem: $elem,
                len: layout!(@len $($len)?),
            }),*],
        }
    };
}

/// Every wire type, in the order of docs/WIRE.md.
pub fn all() -> Vec<TypeLayout> {
    vec![
        layout!(JointState {
            seq: "u64",
            stamp_ns: "u64",
            dof: "u32",
            flags: "u32",
            q: "f64" * MAX_DOF,
            qd: "f64" * MAX_DOF,
            tau_measured: "f64" * MAX_DOF,
        }),
        layout!(TorqueCommand {
            seq: "u64",
            stamp_ns: "u64",
            state_seq: "u64",
            state_stamp_ns: "u64",
            dof: "u32",
            flags: "u32",
            tau: "f64" * MAX_DOF,
        }),
        layout!(PlantInfo {
            wire_version: "u32",
            dof: "u32",
            rate_hz: "f64",
            model: "u8" * 32,
            command_timeout_ns: "u64",
            lockstep: "u32",
            _reserved: "u32",
            tau_max: "f64" * MAX_DOF,
            qd_max: "f64" * MAX_DOF,
            q_min: "f64" * MAX_DOF,
            q_max: "f64" * MAX_DOF,
        }),
        layout!(LatencySummary {
            count: "u64",
            p50_ns: "u64",
            p90_ns: "u64",
            p99_ns: "u64",
            p999_ns: "u64",
            p9999_ns: "u64",
            max_ns: "u64",
            mean_ns: "f64",
        }),
        layout!(PlantTiming {
            seq: "u64",
            stamp_ns: "u64",
            states: "u64",
            commands: "u64",
            rejected_commands: "u64",
            timeout_periods: "u64",
            sensor_to_command: "LatencySummary",
            sensor_to_actuation: "LatencySummary",
            lateness: "LatencySummary",
        }),
        layout!(ControllerStatus {
            seq: "u64",
            stamp_ns: "u64",
            t: "f64",
            law_id: "u32",
            dof: "u32",
            n_estimates: "u32",
            flags: "u32",
            safe_reason: "u32",
            _reserved: "u32",
            theta_hat: "f64" * MAX_PARAMS,
            q_err: "f64" * MAX_DOF,
            s: "f64" * MAX_DOF,
            tau: "f64" * MAX_DOF,
        }),
        layout!(LoopTiming {
            seq: "u64",
            stamp_ns: "u64",
            period_ns: "u64",
            ticks: "u64",
            missed_ticks: "u64",
            stale_ticks: "u64",
            lateness: "LatencySummary",
            compute: "LatencySummary",
            state_age: "LatencySummary",
            period: "LatencySummary",
            lockstep: "u32",
            _reserved: "u32",
        }),
        layout!(ControllerEvent {
            seq: "u64",
            stamp_ns: "u64",
            t: "f64",
            kind: "u32",
            code: "u32",
            state_seq: "u64",
            value: "f64",
            threshold: "f64",
            dropped: "u64",
        }),
        layout!(ControlRequest {
            stamp_ns: "u64",
            command: "u32",
            origin: "u32",
            reason: "u8" * CONTROL_TEXT_LEN,
        }),
        layout!(ControlResponse {
            stamp_ns: "u64",
            t: "f64",
            command: "u32",
            accepted: "u32",
            safe: "u32",
            safe_reason: "u32",
            message: "u8" * (2 * CONTROL_TEXT_LEN),
        }),
    ]
}

/// The wire types plants and bridges speak (the handshake's version covers them); the rest of
/// [`all`] is controller -> monitors and recorders only, added without a version bump
/// (docs/WIRE.md, Versioning).
pub const ADDITIVE: [&str; 3] = ["ControllerEvent", "ControlRequest", "ControlResponse"];

/// Size in bytes of an element type of the table.
pub fn elem_size(elem: &str) -> Option<usize> {
    Some(match elem {
        "u8" => 1,
        "u32" => 4,
        "u64" | "f64" => 8,
        "LatencySummary" => size_of::<LatencySummary>(),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table is complete and consistent: fields tile the struct in order with no gaps
    /// (explicit `_reserved` padding), each field's size is its element size times its length.
    #[test]
    fn fields_tile_each_type_without_gaps() {
        for t in all() {
            let mut at = 0;
            for f in &t.fields {
                assert_eq!(f.offset, at, "{}.{} starts at {} after a gap", t.name, f.name, f.offset);
                let es = elem_size(f.elem).unwrap_or_else(|| panic!("{}.{}: unknown type {}", t.name, f.name, f.elem));
                assert_eq!(
                    f.size,
                    es * f.len,
                    "{}.{}: size {} != {} x {}",
                    t.name,
                    f.name,
                    f.size,
                    f.len,
                    es
                );
                at += f.size;
            }
            assert_eq!(at, t.size, "{}: fields end at {at}, struct is {} bytes", t.name, t.size);
            assert_eq!(t.align, 8, "{}", t.name);
            assert_eq!(t.type_name, format!("armctl::{}", t.name));
        }
    }

    /// The names in the table are the ones iceoryx2 announces for the types.
    #[cfg(feature = "ipc")]
    #[test]
    fn type_names_are_the_ones_iceoryx2_announces() {
        use iceoryx2::prelude::ZeroCopySend;
        macro_rules! check {
            ($($t:ident),*) => {$(
                let t = all().into_iter().find(|t| t.name == stringify!($t)).unwrap();
                // SAFETY: `type_name` only returns the string given in `#[type_name(...)]`.
                assert_eq!(t.type_name, unsafe { <$t as ZeroCopySend>::type_name() });
            )*};
        }
        check!(
            JointState,
            TorqueCommand,
            ControllerStatus,
            LatencySummary,
            LoopTiming,
            PlantInfo,
            PlantTiming,
            ControllerEvent,
            ControlRequest,
            ControlResponse
        );
    }

    /// FNV-1a over every type's name, size and alignment and every field's name, offset, size
    /// and type: a hash that stays the same across Rust releases (std's hashers do not).
    fn fingerprint(types: &[TypeLayout]) -> u64 {
        let mut text = String::new();
        for t in types {
            text += &format!("{} {} {} {};", t.type_name, t.name, t.size, t.align);
            for f in &t.fields {
                text += &format!("{} {} {} {} {};", f.name, f.offset, f.size, f.elem, f.len);
            }
        }
        text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }

    /// A layout change without a version bump fails here: the pair moves together, so whoever
    /// updates the fingerprint sees the version beside it (docs/WIRE.md, Versioning). The types
    /// a plant speaks are fingerprinted apart from the additive ones (`ControllerEvent` and the
    /// control service's `ControlRequest`/`ControlResponse`, which no plant uses): adding one of those leaves the plants' contract, and so
    /// the version, as it was; changing one afterwards fails the second fingerprint.
    #[test]
    fn the_layout_is_the_one_of_this_wire_version() {
        let all_types = all();
        let (additive, types): (Vec<TypeLayout>, Vec<TypeLayout>) =
            all_types.iter().cloned().partition(|t| ADDITIVE.contains(&t.name));
        assert_eq!(additive.len(), ADDITIVE.len());
        assert_eq!(
            (WIRE_VERSION, format!("{:#018x}", fingerprint(&types))),
            (3, "0x94895bf42a40829f".to_string()),
            "the wire layout changed: bump WIRE_VERSION and update this fingerprint with it"
        );
        assert_eq!(
            (WIRE_VERSION, format!("{:#018x}", fingerprint(&additive))),
            (3, "0x55a2bbe62a501fae".to_string()),
            "the layout of an additive type changed: bump WIRE_VERSION and update this fingerprint with it"
        );
        let status = types.iter().find(|t| t.name == "ControllerStatus").unwrap();
        assert_eq!((status.size, MAX_PARAMS), (888, 84));
        // The fingerprint sees a one-byte move.
        let mut moved = all();
        moved[0].fields[4].offset += 1;
        assert_ne!(fingerprint(&moved), fingerprint(&all_types));
    }
}

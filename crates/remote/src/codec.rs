//! Payloads on zenoh (docs/ZENOH.md).
//!
//! **Raw** (`armctl/<host>/<instance>/<service>`): the payload is the message's own bytes, the
//! `#[repr(C)]` layout of docs/WIRE.md (little-endian, 8-byte aligned), exactly what the
//! instance's shared memory held. The zenoh encoding is `application/octet-stream` with the wire
//! type name as its schema (`application/octet-stream;armctl::JointState`); the attachment is
//! [`Attachment`]: the wire version and the gateway's per-service counters. A client decodes
//! the payload with `msgs` (Rust) or `bindings/python/armctl_wire.py` after checking both.
//!
//! **JSON** (`armctl/<host>/<instance>/json/<service>`): `application/json`, the same document
//! the MCAP JSON channels hold (`recording::json`), with names.

use crate::keys;
use recording::wire::SERVICES;
use recording::Wire;

/// The zenoh encoding's type of a raw payload.
pub const RAW_ENCODING: &str = "application/octet-stream";
/// The zenoh encoding of a JSON payload.
pub const JSON_ENCODING: &str = "application/json";
/// First bytes of an [`Attachment`].
pub const MAGIC: [u8; 4] = *b"ARMW";

/// The attachment of every raw payload: 32 bytes, little-endian.
///
/// | offset | size | field |
/// |---|---|---|
/// | 0 | 4 | `ARMW` |
/// | 4 | 4 | wire version (u32, `msgs::WIRE_VERSION`) |
/// | 8 | 8 | gateway sequence: messages the gateway has published on this key, this one included |
/// | 16 | 8 | dropped: messages of this service the gateway could not forward (full queue), in all |
/// | 24 | 8 | decimated: messages of this service left out on purpose (`--state-rate`), in all |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Attachment {
    pub wire_version: u32,
    pub gateway_seq: u64,
    pub dropped: u64,
    pub decimated: u64,
}

impl Attachment {
    pub const SIZE: usize = 32;

    pub fn to_bytes(&self) -> [u8; Self::SIZE] {
        let mut b = [0u8; Self::SIZE];
        b[..4].copy_from_slice(&MAGIC);
        b[4..8].copy_from_slice(&self.wire_version.to_le_bytes());
        b[8..16].copy_from_slice(&self.gateway_seq.to_le_bytes());
        b[16..24].copy_from_slice(&self.dropped.to_le_bytes());
        b[24..32].copy_from_slice(&self.decimated.to_le_bytes());
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, String> {
        if b.len() != Self::SIZE || b[..4] != MAGIC {
            return Err(format!("not an armctl attachment ({} bytes)", b.len()));
        }
        let u64_at = |k: usize| u64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"));
        Ok(Self {
            wire_version: u32::from_le_bytes(b[4..8].try_into().expect("4 bytes")),
            gateway_seq: u64_at(8),
            dropped: u64_at(16),
            decimated: u64_at(24),
        })
    }
}

/// The raw encoding's schema for a service: its wire type name.
pub fn raw_schema(service_index: usize) -> &'static str {
    SERVICES[service_index].1
}

/// Decode a raw payload received on `key`, checking the encoding's schema against the key's
/// service and the attachment's wire version against ours.
pub fn decode_raw(
    key: &str,
    schema: Option<&str>,
    attachment: &[u8],
    payload: &[u8],
) -> Result<(Wire, Attachment), String> {
    let service = key.rsplit('/').next().unwrap_or("");
    let k = SERVICES
        .iter()
        .position(|(s, _)| *s == service)
        .ok_or_else(|| format!("{key}: not a service of the wire contract"))?;
    if keys::parse(key).is_none() {
        return Err(format!("{key}: not an armctl key"));
    }
    let type_name = SERVICES[k].1;
    if schema.is_some_and(|s| s != type_name) {
        return Err(format!(
            "{key}: schema {:?}, expected {type_name}",
            schema.unwrap_or("")
        ));
    }
    let a = Attachment::from_bytes(attachment).map_err(|e| format!("{key}: {e}"))?;
    if a.wire_version != msgs::WIRE_VERSION {
        return Err(format!(
            "{key}: wire version {} (this build speaks {})",
            a.wire_version,
            msgs::WIRE_VERSION
        ));
    }
    let w = Wire::decode(type_name, payload)
        .ok_or_else(|| format!("{key}: {} bytes are not a {type_name}", payload.len()))?;
    Ok((w, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_attachment_reads_back_and_refuses_foreign_bytes() {
        let a = Attachment {
            wire_version: msgs::WIRE_VERSION,
            gateway_seq: 7,
            dropped: 2,
            decimated: 1_000_000,
        };
        assert_eq!(Attachment::from_bytes(&a.to_bytes()), Ok(a));
        assert!(Attachment::from_bytes(&a.to_bytes()[..31]).is_err());
        let mut b = a.to_bytes();
        b[0] = b'X';
        assert!(Attachment::from_bytes(&b).is_err());
    }

    #[test]
    fn a_raw_payload_decodes_only_on_its_own_key_and_version() {
        let js = msgs::JointState {
            seq: 42,
            stamp_ns: 1,
            dof: 2,
            flags: 0,
            q: msgs::pack(&[0.5, -1.0]),
            qd: [0.0; msgs::MAX_DOF],
            tau_measured: [0.0; msgs::MAX_DOF],
        };
        let w = Wire::JointState(js);
        let k = keys::raw("h", "i", msgs::names::JOINT_STATE);
        let a = Attachment {
            wire_version: msgs::WIRE_VERSION,
            ..Default::default()
        };
        let (back, _) = decode_raw(&k, Some(raw_schema(0)), &a.to_bytes(), w.bytes()).unwrap();
        assert_eq!(back, w);
        let other = keys::raw("h", "i", msgs::names::TORQUE_COMMAND);
        assert!(decode_raw(&other, None, &a.to_bytes(), w.bytes()).is_err());
        let old = Attachment { wire_version: 2, ..a };
        assert!(decode_raw(&k, None, &old.to_bytes(), w.bytes()).is_err());
        assert!(decode_raw(&k, Some("armctl::TorqueCommand"), &a.to_bytes(), w.bytes()).is_err());
    }
}

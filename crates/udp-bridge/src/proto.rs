//! The armctl UDP datagram protocol (see docs/UDP.md): a device (arm) sends one state datagram
//! per period, the bridge answers with command datagrams. Fixed little-endian layout, encoded and
//! decoded field by field at explicit offsets: no transmute, no dependence on the host's layout.
//!
//! Every datagram starts with the same 16-byte header:
//!
//! | offset | size | field                                   |
//! |-------:|-----:|-----------------------------------------|
//! | 0      | 4    | magic `"ARMU"` (0x41 0x52 0x4D 0x55)     |
//! | 4      | 2    | protocol version, u16 (= [`VERSION`])    |
//! | 6      | 2    | kind, u16: 1 = state, 2 = command        |
//! | 8      | 8    | seq, u64: +1 per datagram of this kind   |
//!
//! Joint vectors always have [`MAX_DOF`] slots; entries past `dof` must be zero.

use msgs::MAX_DOF;

pub const MAGIC: [u8; 4] = *b"ARMU";
pub const VERSION: u16 = 1;
pub const KIND_STATE: u16 = 1;
pub const KIND_COMMAND: u16 = 2;

const VEC: usize = 8 * MAX_DOF;
/// State datagram: header, stamp_ns u64 @16, dof u32 @24, flags u32 @28, q @32, qd @88, tau @144.
pub const STATE_LEN: usize = 32 + 3 * VEC;
/// Command datagram: header, state_seq u64 @16, dof u32 @24, flags u32 @28, tau @32.
pub const COMMAND_LEN: usize = 32 + VEC;
/// Largest datagram of the protocol (a receive buffer of this size + 1 detects long ones).
pub const MAX_LEN: usize = STATE_LEN;

const OFF_SEQ: usize = 8;
const OFF_STAMP: usize = 16;
const OFF_STATE_SEQ: usize = 16;
const OFF_DOF: usize = 24;
const OFF_FLAGS: usize = 28;
const OFF_Q: usize = 32;
const OFF_QD: usize = OFF_Q + VEC;
const OFF_TAU_MEASURED: usize = OFF_QD + VEC;
const OFF_TAU: usize = 32;

/// State datagram flags.
pub mod state_flags {
    /// `tau` holds measured joint torques (otherwise zero).
    pub const HAS_MEASURED_TORQUE: u32 = 1 << 0;
    /// The device's own command timeout fired: it applies zero torque.
    pub const DEVICE_TIMEOUT: u32 = 1 << 1;
    /// The device clipped the applied torque at its limits during the last period.
    pub const TORQUE_SATURATED: u32 = 1 << 2;
    /// The device holds its brakes (no command accepted yet).
    pub const BRAKED: u32 = 1 << 3;
    pub const ALL: u32 = HAS_MEASURED_TORQUE | DEVICE_TIMEOUT | TORQUE_SATURATED | BRAKED;
}

/// Command datagram flags.
pub mod command_flags {
    /// Not the controller's torque: the bridge's watchdog torque (no valid command for the
    /// timeout). A device holding its brakes keeps holding them.
    pub const SAFE: u32 = 1 << 0;
    pub const ALL: u32 = SAFE;
}

/// Device -> bridge, once per device period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceState {
    pub seq: u64,
    /// The device's own clock, ns (not comparable with the host's; see docs/UDP.md).
    pub stamp_ns: u64,
    pub dof: u32,
    pub flags: u32,
    pub q: [f64; MAX_DOF],
    pub qd: [f64; MAX_DOF],
    pub tau: [f64; MAX_DOF],
}

/// Bridge -> device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceCommand {
    pub seq: u64,
    /// `seq` of the device state this command answers.
    pub state_seq: u64,
    pub dof: u32,
    pub flags: u32,
    pub tau: [f64; MAX_DOF],
}

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// Not exactly the length of its kind (truncated or trailing bytes).
    Length {
        got: usize,
        want: usize,
    },
    Magic,
    Version(u16),
    /// Not the kind this end receives.
    Kind(u16),
    Dof {
        got: u32,
        want: u32,
    },
    /// Flag bits this version does not define.
    Flags(u32),
    /// A joint entry past `dof` is not zero.
    Padding,
    /// NaN or infinity in a joint entry (field, joint index from 0).
    NonFinite {
        field: &'static str,
        joint: usize,
    },
}

impl Malformed {
    /// Number of kinds, for per-kind counters.
    pub const KINDS: usize = 8;

    pub fn index(&self) -> usize {
        match self {
            Malformed::Length { .. } => 0,
            Malformed::Magic => 1,
            Malformed::Version(_) => 2,
            Malformed::Kind(_) => 3,
            Malformed::Dof { .. } => 4,
            Malformed::Flags(_) => 5,
            Malformed::Padding => 6,
            Malformed::NonFinite { .. } => 7,
        }
    }

    pub fn name(index: usize) -> &'static str {
        [
            "length",
            "magic",
            "version",
            "kind",
            "dof",
            "flags",
            "padding",
            "non_finite",
        ][index]
    }
}

impl std::fmt::Display for Malformed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Malformed::Length { got, want } => write!(f, "{got} bytes (expected {want})"),
            Malformed::Magic => write!(f, "wrong magic (not an armctl UDP datagram)"),
            Malformed::Version(v) => write!(f, "protocol version {v} (this end speaks {VERSION})"),
            Malformed::Kind(k) => write!(f, "datagram kind {k} (not the kind this end receives)"),
            Malformed::Dof { got, want } => write!(f, "dof = {got} (the scenario's arm has {want})"),
            Malformed::Flags(b) => write!(f, "undefined flag bits {b:#x}"),
            Malformed::Padding => write!(f, "non-zero joint entry past dof"),
            Malformed::NonFinite { field, joint } => write!(f, "{field}[{}] is not finite", joint + 1),
        }
    }
}

/// Counts of dropped datagrams per kind, with the first of each kind kept for a log line that
/// is written off the hot path ([`MalformedCounts::take_unlogged`]).
#[derive(Debug, Clone, Default)]
pub struct MalformedCounts {
    counts: [u64; Malformed::KINDS],
    first: [Option<Malformed>; Malformed::KINDS],
    logged: u32,
}

impl MalformedCounts {
    #[inline]
    pub fn count(&mut self, m: Malformed) {
        let i = m.index();
        self.counts[i] += 1;
        if self.logged & (1 << i) == 0 && self.first[i].is_none() {
            self.first[i] = Some(m);
        }
    }
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }
    pub fn by_kind(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        self.counts.iter().enumerate().map(|(i, c)| (Malformed::name(i), *c))
    }
    /// Whether a first-of-its-kind is waiting to be logged (cheap: for the hot path).
    #[inline]
    pub fn has_unlogged(&self) -> bool {
        self.first.iter().any(Option::is_some)
    }
    /// The first datagram of each kind not reported yet; later ones of that kind are only counted.
    pub fn take_unlogged(&mut self) -> impl Iterator<Item = Malformed> + '_ {
        let logged = &mut self.logged;
        self.first.iter_mut().enumerate().filter_map(move |(i, f)| {
            let m = f.take()?;
            *logged |= 1 << i;
            Some(m)
        })
    }
}

#[inline]
fn put_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
#[inline]
fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
#[inline]
fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
#[inline]
fn put_vec(b: &mut [u8], at: usize, v: &[f64; MAX_DOF]) {
    for (i, x) in v.iter().enumerate() {
        put_u64(b, at + 8 * i, x.to_bits());
    }
}
#[inline]
fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
#[inline]
fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
#[inline]
fn get_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}
#[inline]
fn get_vec(b: &[u8], at: usize) -> [f64; MAX_DOF] {
    let mut v = [0.0; MAX_DOF];
    for (i, x) in v.iter_mut().enumerate() {
        *x = f64::from_bits(get_u64(b, at + 8 * i));
    }
    v
}

fn header(b: &mut [u8], kind: u16, seq: u64) {
    b[0..4].copy_from_slice(&MAGIC);
    put_u16(b, 4, VERSION);
    put_u16(b, 6, kind);
    put_u64(b, OFF_SEQ, seq);
}

/// Length, magic, version and kind; then dof and flags.
fn check_header(b: &[u8], kind: u16, len: usize, dof: u32, defined_flags: u32) -> Result<(), Malformed> {
    if b.len() != len {
        return Err(Malformed::Length {
            got: b.len(),
            want: len,
        });
    }
    if b[0..4] != MAGIC {
        return Err(Malformed::Magic);
    }
    let v = get_u16(b, 4);
    if v != VERSION {
        return Err(Malformed::Version(v));
    }
    let k = get_u16(b, 6);
    if k != kind {
        return Err(Malformed::Kind(k));
    }
    let d = get_u32(b, OFF_DOF);
    if d != dof {
        return Err(Malformed::Dof { got: d, want: dof });
    }
    let f = get_u32(b, OFF_FLAGS);
    if f & !defined_flags != 0 {
        return Err(Malformed::Flags(f & !defined_flags));
    }
    Ok(())
}

fn check_vec(v: &[f64; MAX_DOF], dof: usize, field: &'static str) -> Result<(), Malformed> {
    if v[dof..].iter().any(|x| x.to_bits() != 0) {
        return Err(Malformed::Padding);
    }
    match v[..dof].iter().position(|x| !x.is_finite()) {
        Some(joint) => Err(Malformed::NonFinite { field, joint }),
        None => Ok(()),
    }
}

pub fn encode_state(s: &DeviceState, out: &mut [u8; STATE_LEN]) {
    header(out, KIND_STATE, s.seq);
    put_u64(out, OFF_STAMP, s.stamp_ns);
    put_u32(out, OFF_DOF, s.dof);
    put_u32(out, OFF_FLAGS, s.flags);
    put_vec(out, OFF_Q, &s.q);
    put_vec(out, OFF_QD, &s.qd);
    put_vec(out, OFF_TAU_MEASURED, &s.tau);
}

/// A state datagram for an arm with `dof` joints, or why it is dropped.
pub fn decode_state(b: &[u8], dof: usize) -> Result<DeviceState, Malformed> {
    let dof = dof.min(MAX_DOF);
    check_header(b, KIND_STATE, STATE_LEN, dof as u32, state_flags::ALL)?;
    let s = DeviceState {
        seq: get_u64(b, OFF_SEQ),
        stamp_ns: get_u64(b, OFF_STAMP),
        dof: dof as u32,
        flags: get_u32(b, OFF_FLAGS),
        q: get_vec(b, OFF_Q),
        qd: get_vec(b, OFF_QD),
        tau: get_vec(b, OFF_TAU_MEASURED),
    };
    check_vec(&s.q, dof, "q")?;
    check_vec(&s.qd, dof, "qd")?;
    check_vec(&s.tau, dof, "tau")?;
    Ok(s)
}

pub fn encode_command(c: &DeviceCommand, out: &mut [u8; COMMAND_LEN]) {
    header(out, KIND_COMMAND, c.seq);
    put_u64(out, OFF_STATE_SEQ, c.state_seq);
    put_u32(out, OFF_DOF, c.dof);
    put_u32(out, OFF_FLAGS, c.flags);
    put_vec(out, OFF_TAU, &c.tau);
}

/// A command datagram for an arm with `dof` joints, or why it is dropped.
pub fn decode_command(b: &[u8], dof: usize) -> Result<DeviceCommand, Malformed> {
    let dof = dof.min(MAX_DOF);
    check_header(b, KIND_COMMAND, COMMAND_LEN, dof as u32, command_flags::ALL)?;
    let c = DeviceCommand {
        seq: get_u64(b, OFF_SEQ),
        state_seq: get_u64(b, OFF_STATE_SEQ),
        dof: dof as u32,
        flags: get_u32(b, OFF_FLAGS),
        tau: get_vec(b, OFF_TAU),
    };
    check_vec(&c.tau, dof, "tau")?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_core::rng::SplitMix64;

    fn vec(rng: &mut SplitMix64, dof: usize) -> [f64; MAX_DOF] {
        let mut v = [0.0; MAX_DOF];
        for x in v.iter_mut().take(dof) {
            *x = rng.uniform(-1e3, 1e3);
        }
        v
    }

    fn state(rng: &mut SplitMix64, dof: usize) -> DeviceState {
        DeviceState {
            seq: rng.next_u64(),
            stamp_ns: rng.next_u64(),
            dof: dof as u32,
            flags: (rng.next_u64() as u32) & state_flags::ALL,
            q: vec(rng, dof),
            qd: vec(rng, dof),
            tau: vec(rng, dof),
        }
    }

    fn command(rng: &mut SplitMix64, dof: usize) -> DeviceCommand {
        DeviceCommand {
            seq: rng.next_u64(),
            state_seq: rng.next_u64(),
            dof: dof as u32,
            flags: (rng.next_u64() as u32) & command_flags::ALL,
            tau: vec(rng, dof),
        }
    }

    #[test]
    fn layout_is_the_documented_one() {
        assert_eq!((STATE_LEN, COMMAND_LEN), (200, 88));
        let s = DeviceState {
            seq: 0x0102030405060708,
            stamp_ns: 9,
            dof: 2,
            flags: state_flags::BRAKED,
            q: msgs::pack(&[1.0, -2.0]),
            ..Default::default()
        };
        let mut b = [0u8; STATE_LEN];
        encode_state(&s, &mut b);
        assert_eq!(&b[0..8], b"ARMU\x01\x00\x01\x00");
        assert_eq!(b[8..16], [8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(b[16], 9);
        assert_eq!(b[24..32], [2, 0, 0, 0, 8, 0, 0, 0]);
        assert_eq!(b[32..40], 1.0f64.to_le_bytes());
        assert_eq!(b[40..48], (-2.0f64).to_le_bytes());
        let c = DeviceCommand {
            seq: 1,
            state_seq: 2,
            dof: 2,
            flags: command_flags::SAFE,
            tau: msgs::pack(&[0.5, 0.0]),
        };
        let mut b = [0u8; COMMAND_LEN];
        encode_command(&c, &mut b);
        assert_eq!(&b[0..8], b"ARMU\x01\x00\x02\x00");
        assert_eq!(b[16], 2);
        assert_eq!(b[24..32], [2, 0, 0, 0, 1, 0, 0, 0]);
        assert_eq!(b[32..40], 0.5f64.to_le_bytes());
    }

    #[test]
    fn round_trip() {
        let mut rng = SplitMix64::new(1);
        for k in 0..5000 {
            let dof = 1 + k % MAX_DOF;
            let s = state(&mut rng, dof);
            let mut b = [0u8; STATE_LEN];
            encode_state(&s, &mut b);
            assert_eq!(decode_state(&b, dof), Ok(s));
            let c = command(&mut rng, dof);
            let mut b = [0u8; COMMAND_LEN];
            encode_command(&c, &mut b);
            assert_eq!(decode_command(&b, dof), Ok(c));
        }
    }

    #[test]
    fn every_truncation_and_extension_is_rejected() {
        let mut rng = SplitMix64::new(2);
        let mut sb = [0u8; STATE_LEN + 1];
        encode_state(&state(&mut rng, 2), (&mut sb[..STATE_LEN]).try_into().unwrap());
        for n in (0..STATE_LEN).chain([STATE_LEN + 1]) {
            assert_eq!(
                decode_state(&sb[..n], 2),
                Err(Malformed::Length {
                    got: n,
                    want: STATE_LEN
                })
            );
        }
        let mut cb = [0u8; COMMAND_LEN + 1];
        encode_command(&command(&mut rng, 2), (&mut cb[..COMMAND_LEN]).try_into().unwrap());
        for n in (0..COMMAND_LEN).chain([COMMAND_LEN + 1]) {
            assert_eq!(
                decode_command(&cb[..n], 2),
                Err(Malformed::Length {
                    got: n,
                    want: COMMAND_LEN
                })
            );
        }
    }

    #[test]
    fn each_malformation_is_named() {
        let mut rng = SplitMix64::new(3);
        let good = state(&mut rng, 2);
        let mut b = [0u8; STATE_LEN];
        let bad = |edit: &dyn Fn(&mut [u8; STATE_LEN]), b: &mut [u8; STATE_LEN]| {
            encode_state(&good, b);
            edit(b);
            decode_state(b, 2)
        };
        assert_eq!(bad(&|b| b[0] = b'X', &mut b), Err(Malformed::Magic));
        assert_eq!(bad(&|b| b[4] = 2, &mut b), Err(Malformed::Version(2)));
        assert_eq!(bad(&|b| b[6] = KIND_COMMAND as u8, &mut b), Err(Malformed::Kind(2)));
        assert_eq!(bad(&|b| b[24] = 3, &mut b), Err(Malformed::Dof { got: 3, want: 2 }));
        assert_eq!(bad(&|b| b[28] |= 0x40, &mut b), Err(Malformed::Flags(0x40)));
        assert_eq!(bad(&|b| b[OFF_Q + 16] = 1, &mut b), Err(Malformed::Padding));
        let nan = f64::NAN.to_le_bytes();
        assert_eq!(
            bad(&|b| b[OFF_QD + 8..OFF_QD + 16].copy_from_slice(&nan), &mut b),
            Err(Malformed::NonFinite { field: "qd", joint: 1 })
        );
        let inf = f64::INFINITY.to_le_bytes();
        assert_eq!(
            bad(
                &|b| b[OFF_TAU_MEASURED..OFF_TAU_MEASURED + 8].copy_from_slice(&inf),
                &mut b
            ),
            Err(Malformed::NonFinite { field: "tau", joint: 0 })
        );
        // A command is not a state and vice versa, even at the other's length.
        let mut cb = [0u8; COMMAND_LEN];
        encode_command(&command(&mut rng, 2), &mut cb);
        assert_eq!(decode_command(&cb, 3), Err(Malformed::Dof { got: 2, want: 3 }));
        cb[OFF_TAU..OFF_TAU + 8].copy_from_slice(&nan);
        assert_eq!(
            decode_command(&cb, 2),
            Err(Malformed::NonFinite { field: "tau", joint: 0 })
        );
        let mut sb = [0u8; STATE_LEN];
        encode_state(&good, &mut sb);
        assert_eq!(
            decode_command(&sb, 2),
            Err(Malformed::Length {
                got: STATE_LEN,
                want: COMMAND_LEN
            })
        );
        assert!(Malformed::NonFinite { field: "q", joint: 0 }
            .to_string()
            .contains("q[1]"));
    }

    #[test]
    fn random_bytes_never_panic_and_are_rejected() {
        let mut rng = SplitMix64::new(4);
        let mut b = [0u8; MAX_LEN + 8];
        let mut counts = MalformedCounts::default();
        for k in 0..200_000u64 {
            let n = (rng.next_u64() % b.len() as u64) as usize;
            for x in b.iter_mut().take(n) {
                *x = rng.next_u64() as u8;
            }
            // Half the cases get a valid header so the checks behind it are exercised too.
            if k % 2 == 0 && n >= 8 {
                b[0..4].copy_from_slice(&MAGIC);
                put_u16(&mut b, 4, VERSION);
                put_u16(&mut b, 6, if k % 4 == 0 { KIND_STATE } else { KIND_COMMAND });
            }
            for m in [decode_state(&b[..n], 2).err(), decode_command(&b[..n], 2).err()]
                .into_iter()
                .flatten()
            {
                counts.count(m);
            }
        }
        assert!(counts.total() > 0);
        // Random bytes at the right length with a valid header get past the length check and
        // are rejected later, for a named reason.
        let mut b = [0u8; COMMAND_LEN];
        let mut seen = [false; Malformed::KINDS];
        for _ in 0..100_000 {
            for x in b.iter_mut() {
                *x = rng.next_u64() as u8;
            }
            b[0..4].copy_from_slice(&MAGIC);
            put_u16(&mut b, 4, VERSION);
            put_u16(&mut b, 6, KIND_COMMAND);
            put_u32(&mut b, OFF_DOF, 2);
            b[OFF_FLAGS] &= 1;
            b[OFF_FLAGS + 1..OFF_FLAGS + 4].fill(0);
            if let Err(m) = decode_command(&b, 2) {
                seen[m.index()] = true;
            }
        }
        assert!(seen[Malformed::Padding.index()]);
        let logged: Vec<Malformed> = counts.take_unlogged().collect();
        assert!(!logged.is_empty());
        assert!(!counts.has_unlogged());
    }
}

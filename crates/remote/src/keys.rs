//! Key expressions. One instance of one host is `armctl/<host>/<instance>`; everything about it
//! lives under that prefix:
//!
//! | key | what | how |
//! |---|---|---|
//! | `armctl/<host>/<instance>` | liveliness token of its gateway | liveliness |
//! | `armctl/<host>/<instance>/<service>` | the wire bytes of a service's messages | put |
//! | `armctl/<host>/<instance>/json/<service>` | the same messages as JSON | put |
//! | `armctl/<host>/<instance>/gateway` | the gateway's counters (JSON, 1 Hz) | put |
//! | `armctl/<host>/<instance>/snapshot` | the instance now (JSON): registry entry, nodes, newest messages | queryable |
//! | `armctl/<host>/<instance>/control` | a supervision request (stop), answered with the state | queryable |
//!
//! `<service>` is one of `msgs::names` (`joint_state`, `torque_command`, `controller_status`,
//! `loop_timing`, `plant_timing`, `plant_info`, `events`).

pub const ROOT: &str = "armctl";
/// The services' JSON variants are one level down, so `armctl/<host>/<instance>/*` is the raw
/// services and the gateway's own keys, and `.../json/*` only JSON.
pub const JSON: &str = "json";
pub const GATEWAY: &str = "gateway";
pub const SNAPSHOT: &str = "snapshot";
pub const CONTROL: &str = "control";

/// Every instance of every host (a liveliness query or subscriber).
pub const EVERY_INSTANCE: &str = "armctl/*/*";

/// `armctl/<host>/<instance>`.
pub fn instance(host: &str, instance: &str) -> String {
    format!("{ROOT}/{host}/{instance}")
}
/// `armctl/<host>/<instance>/<service>`.
pub fn raw(host: &str, instance: &str, service: &str) -> String {
    format!("{ROOT}/{host}/{instance}/{service}")
}
/// `armctl/<host>/<instance>/json/<service>`.
pub fn json(host: &str, instance: &str, service: &str) -> String {
    format!("{ROOT}/{host}/{instance}/{JSON}/{service}")
}
/// `armctl/<host>/<instance>/<leaf>` for the gateway's own keys ([`GATEWAY`], [`SNAPSHOT`],
/// [`CONTROL`]).
pub fn leaf(host: &str, instance: &str, leaf: &str) -> String {
    format!("{ROOT}/{host}/{instance}/{leaf}")
}
/// An instance's key as `(host, instance)`, from a liveliness token or any key below it.
pub fn parse(key: &str) -> Option<(&str, &str)> {
    let mut it = key.split('/');
    (it.next()? == ROOT).then_some(())?;
    let host = it.next()?;
    let inst = it.next()?;
    (!host.is_empty() && !inst.is_empty()).then_some((host, inst))
}

/// A host name as a key chunk: zenoh reserves `*`, `$`, `?`, `#` and `/`; anything outside
/// `[A-Za-z0-9._-]` becomes `_` so every hostname gives a valid, wildcard-free chunk.
pub fn host_chunk(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "localhost".into()
    } else {
        s
    }
}

/// This machine's host name (gethostname(2)) as a key chunk.
pub fn this_host() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it or
    // truncates (we cut at the first NUL either way).
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len() - 1) } == 0;
    let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    host_chunk(if ok {
        std::str::from_utf8(&buf[..end]).unwrap_or("")
    } else {
        ""
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_back_to_their_host_and_instance() {
        for k in [
            instance("robot-pc", "arm1"),
            raw("robot-pc", "arm1", msgs::names::JOINT_STATE),
            json("robot-pc", "arm1", msgs::names::EVENTS),
            leaf("robot-pc", "arm1", CONTROL),
        ] {
            assert_eq!(parse(&k), Some(("robot-pc", "arm1")), "{k}");
        }
        assert_eq!(parse("other/robot-pc/arm1"), None);
        assert_eq!(parse("armctl/robot-pc"), None);
    }

    #[test]
    fn host_names_become_plain_chunks() {
        assert_eq!(host_chunk("cell-3.lab"), "cell-3.lab");
        assert_eq!(host_chunk("a*b/c$d"), "a_b_c_d");
        assert_eq!(host_chunk(""), "localhost");
        assert!(!this_host().is_empty());
    }
}

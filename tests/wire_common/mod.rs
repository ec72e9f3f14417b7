//! What the wire tests compare other languages and the docs against, all taken from the Rust
//! crate `msgs`. Hand-written lists (flags, service names) are checked for completeness against
//! the source of `msgs`, so a constant added there without a binding fails the tests.

#![allow(dead_code)]

use msgs::{command_flags, event_kind, names, state_flags, status_flags};
use std::path::{Path, PathBuf};

pub fn repo_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

pub fn read(rel: &str) -> String {
    std::fs::read_to_string(repo_file(rel)).unwrap_or_else(|e| panic!("cannot read {rel}: {e}"))
}

/// `JointState` -> `JOINT_STATE` (the C macro spelling of a type name).
pub fn screaming_snake(camel: &str) -> String {
    let mut out = String::new();
    for (i, c) in camel.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// A flag bit: its Rust module, Rust name and value.
pub struct Flag {
    pub module: &'static str,
    pub name: &'static str,
    pub value: u32,
}

impl Flag {
    /// The C macro: `ARMCTL_STATE_<NAME>`, `ARMCTL_STATUS_<NAME>` or `ARMCTL_COMMAND_<NAME>`.
    pub fn c_macro(&self) -> String {
        let prefix = match self.module {
            "state_flags" => "STATE",
            "status_flags" => "STATUS",
            "command_flags" => "COMMAND",
            m => panic!("unknown flag module {m}"),
        };
        format!("ARMCTL_{prefix}_{}", self.name)
    }
}

/// The flag modules of `msgs`.
pub const FLAG_MODULES: [&str; 3] = ["state_flags", "status_flags", "command_flags"];

pub fn flags() -> Vec<Flag> {
    macro_rules! f {
        ($m:ident :: $n:ident) => {
            Flag {
                module: stringify!($m),
                name: stringify!($n),
                value: $m::$n,
            }
        };
    }
    let list = vec![
        f!(state_flags::HAS_MEASURED_TORQUE),
        f!(state_flags::COMMAND_TIMEOUT),
        f!(state_flags::TORQUE_SATURATED),
        f!(state_flags::LOCKSTEP),
        f!(state_flags::END_OF_RUN),
        f!(status_flags::STALE_STATE),
        f!(status_flags::LOCKSTEP),
        f!(status_flags::FINISHED),
        f!(status_flags::SAFE_STATE),
        f!(status_flags::TORQUE_CLIPPED),
        f!(command_flags::SAFE),
        f!(command_flags::FINAL),
    ];
    // The list above must name every constant the modules define.
    let src = read("crates/msgs/src/lib.rs");
    for module in FLAG_MODULES {
        let mut in_src = consts_in_block(&src, &format!("pub mod {module} {{"), "u32");
        let mut listed: Vec<String> = list
            .iter()
            .filter(|f| f.module == module)
            .map(|f| f.name.to_string())
            .collect();
        in_src.sort();
        listed.sort();
        assert_eq!(
            listed, in_src,
            "tests/wire_common: the flag list of {module} is out of date with crates/msgs/src/lib.rs"
        );
    }
    list
}

/// `msgs::event_kind` values: (Rust name, value), checked complete against the source.
pub fn event_kinds() -> Vec<(&'static str, u32)> {
    use event_kind::*;
    let list = vec![
        ("SAFE", SAFE),
        ("RESUMED", RESUMED),
        ("REJECTED", REJECTED),
        ("PLANT_RESTARTED", PLANT_RESTARTED),
        ("PLANT_CHANGED", PLANT_CHANGED),
        ("PLANT_INVALID", PLANT_INVALID),
        ("PLANT_RESTORED", PLANT_RESTORED),
        ("LAW_FAULT", LAW_FAULT),
    ];
    let mut in_src = consts_in_block(&read("crates/msgs/src/lib.rs"), "pub mod event_kind {", "u32");
    let mut listed: Vec<String> = list.iter().map(|(n, _)| n.to_string()).collect();
    in_src.sort();
    listed.sort();
    assert_eq!(
        listed, in_src,
        "tests/wire_common: the event kinds are out of date with crates/msgs/src/lib.rs"
    );
    list
}

/// Service-name constants of `msgs::names`: (Rust name, value).
pub fn services() -> Vec<(&'static str, &'static str)> {
    let list = vec![
        ("JOINT_STATE", names::JOINT_STATE),
        ("TORQUE_COMMAND", names::TORQUE_COMMAND),
        ("CONTROLLER_STATUS", names::CONTROLLER_STATUS),
        ("LOOP_TIMING", names::LOOP_TIMING),
        ("PLANT_INFO", names::PLANT_INFO),
        ("PLANT_TIMING", names::PLANT_TIMING),
        ("EVENTS", names::EVENTS),
        ("CONTROL", names::CONTROL),
    ];
    let mut in_src = consts_in_block(&read("crates/msgs/src/names.rs"), "", "&str");
    in_src.retain(|n| n != "EVENT_SUFFIX");
    let mut listed: Vec<String> = list.iter().map(|(n, _)| n.to_string()).collect();
    in_src.sort();
    listed.sort();
    assert_eq!(
        listed, in_src,
        "tests/wire_common: the service list is out of date with crates/msgs/src/names.rs"
    );
    list
}

/// The fixed prefix of every service name, from `names::service` itself.
pub fn service_prefix() -> String {
    let full = names::service("I", "S");
    full.strip_suffix("I/S")
        .expect("names::service ends with <instance>/<service>")
        .to_string()
}

/// Names of `pub const NAME: <ty>` at the top level of the `{ ... }` block opened by `opener`
/// (or of the whole file when `opener` is empty). Test modules are not scanned.
fn consts_in_block(src: &str, opener: &str, ty: &str) -> Vec<String> {
    let body = if opener.is_empty() {
        src.split("#[cfg(test)]").next().unwrap()
    } else {
        let start = src.find(opener).unwrap_or_else(|| panic!("{opener} not found")) + opener.len();
        let end = src[start..].find("\n}").expect("end of block") + start;
        &src[start..end]
    };
    body.lines()
        .filter_map(|l| l.trim().strip_prefix("pub const "))
        .filter_map(|l| l.split_once(':'))
        .filter(|(_, rest)| rest.trim_start().starts_with(&format!("{ty} ")))
        .map(|(n, _)| n.trim().to_string())
        .collect()
}

//! The Python binding (bindings/python/armctl_wire.py) against the compiler's layout of every
//! wire type (`msgs::layout::all()`) and the Rust constants. iceoryx2 checks only a payload's
//! type name, size and alignment across languages, so a field at the wrong offset would pass
//! silently at run time; this test is what catches it.

mod wire_common;

use msgs::layout::{all, TypeLayout};
use msgs::{command_flags, names, state_flags, status_flags};
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

fn module() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bindings/python/armctl_wire.py")
}

/// Run the system python3 on the module (no venv, no iceoryx2: the module must be ctypes-only).
fn python(args: &[&str]) -> Value {
    let o = Command::new("python3")
        .arg(module())
        .args(args)
        .env_remove("PYTHONPATH")
        .env("PYTHONNOUSERSITE", "1")
        .output()
        .expect("python3 is needed for this test (it runs the Python binding)");
    assert!(
        o.status.success(),
        "python3 armctl_wire.py {args:?} failed: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("the module prints JSON")
}

fn rust_constants() -> Value {
    json!({
        "WIRE_VERSION": msgs::WIRE_VERSION,
        "MAX_DOF": msgs::MAX_DOF,
        "MAX_PARAMS": msgs::MAX_PARAMS,
        "MAX_INSTANCE_LEN": names::MAX_INSTANCE_LEN,
        "ANNOUNCE_EVERY_STATES": msgs::ANNOUNCE_EVERY_STATES,
        "ANNOUNCE_MAX_INTERVAL_NS": msgs::ANNOUNCE_MAX_INTERVAL_NS,
        "MAX_STAMP_AHEAD_NS": msgs::MAX_STAMP_AHEAD_NS,
        "DEFAULT_PHASE_AFTER_STATE_NS": msgs::DEFAULT_PHASE_AFTER_STATE_NS,
    })
}

fn rust_command_flags() -> Value {
    use command_flags::*;
    json!({ "SAFE": SAFE, "FINAL": FINAL })
}

fn rust_state_flags() -> Value {
    use state_flags::*;
    json!({
        "HAS_MEASURED_TORQUE": HAS_MEASURED_TORQUE,
        "COMMAND_TIMEOUT": COMMAND_TIMEOUT,
        "TORQUE_SATURATED": TORQUE_SATURATED,
        "LOCKSTEP": LOCKSTEP,
        "END_OF_RUN": END_OF_RUN,
    })
}

fn rust_status_flags() -> Value {
    use status_flags::*;
    json!({
        "STALE_STATE": STALE_STATE,
        "LOCKSTEP": LOCKSTEP,
        "FINISHED": FINISHED,
        "SAFE_STATE": SAFE_STATE,
        "TORQUE_CLIPPED": TORQUE_CLIPPED,
    })
}

fn rust_names() -> Value {
    json!({
        "JOINT_STATE": names::JOINT_STATE,
        "TORQUE_COMMAND": names::TORQUE_COMMAND,
        "CONTROLLER_STATUS": names::CONTROLLER_STATUS,
        "LOOP_TIMING": names::LOOP_TIMING,
        "PLANT_INFO": names::PLANT_INFO,
        "PLANT_TIMING": names::PLANT_TIMING,
        "EVENTS": names::EVENTS,
        "CONTROL": names::CONTROL,
        "EVENT_SUFFIX": names::EVENT_SUFFIX,
    })
}

fn rust_event_kinds() -> Value {
    Value::Object(
        wire_common::event_kinds()
            .into_iter()
            .map(|(n, k)| (n.to_string(), json!(k)))
            .collect(),
    )
}

/// Every difference between the Rust table and the Python layout JSON (empty = identical).
fn type_differences(rust: &[TypeLayout], py: &Value) -> Vec<String> {
    let mut diffs = Vec::new();
    let py_types = py["types"].as_array().cloned().unwrap_or_default();
    if py_types.len() != rust.len() {
        diffs.push(format!("{} types in Python, {} in Rust", py_types.len(), rust.len()));
    }
    for (i, t) in rust.iter().enumerate() {
        let Some(p) = py_types.iter().find(|p| p["name"] == t.name) else {
            diffs.push(format!("{} is missing in Python", t.name));
            continue;
        };
        if py_types.iter().position(|p| p["name"] == t.name) != Some(i) {
            diffs.push(format!("{} is not at position {i}", t.name));
        }
        for (what, r, pv) in [
            ("size", json!(t.size), &p["size"]),
            ("align", json!(t.align), &p["align"]),
            ("type_name", json!(t.type_name), &p["type_name"]),
        ] {
            if &r != pv {
                diffs.push(format!("{}.{what}: Rust {r}, Python {pv}", t.name));
            }
        }
        let pf = p["fields"].as_array().cloned().unwrap_or_default();
        if pf.len() != t.fields.len() {
            diffs.push(format!(
                "{}: {} fields in Rust, {} in Python",
                t.name,
                t.fields.len(),
                pf.len()
            ));
        }
        for (k, f) in t.fields.iter().enumerate() {
            let Some(q) = pf.get(k) else {
                diffs.push(format!("{}.{} is missing in Python", t.name, f.name));
                continue;
            };
            for (what, r, pv) in [
                ("name", json!(f.name), &q["name"]),
                ("offset", json!(f.offset), &q["offset"]),
                ("size", json!(f.size), &q["size"]),
                ("elem", json!(f.elem), &q["elem"]),
                ("len", json!(f.len), &q["len"]),
            ] {
                if &r != pv {
                    diffs.push(format!(
                        "{}.{} (field {k}) {what}: Rust {r}, Python {pv}",
                        t.name, f.name
                    ));
                }
            }
        }
    }
    diffs
}

fn constant_differences(py: &Value) -> Vec<String> {
    let mut diffs = Vec::new();
    for (key, rust) in [
        ("constants", rust_constants()),
        ("state_flags", rust_state_flags()),
        ("status_flags", rust_status_flags()),
        ("command_flags", rust_command_flags()),
        ("names", rust_names()),
        ("event_kind", rust_event_kinds()),
    ] {
        if py[key] != rust {
            diffs.push(format!("{key}: Rust {rust}, Python {}", py[key]));
        }
    }
    let svc = names::service("x-1", names::JOINT_STATE);
    if py["example_service"] != json!(svc) {
        diffs.push(format!("service(): Rust {svc}, Python {}", py["example_service"]));
    }
    let ev = format!("{svc}{}", names::EVENT_SUFFIX);
    if py["example_event"] != json!(ev) {
        diffs.push(format!("event name: Rust {ev}, Python {}", py["example_event"]));
    }
    diffs
}

#[test]
fn python_layout_matches_the_compiler_layout() {
    let py = python(&["--layout-json"]);
    let rust = all();
    let diffs = type_differences(&rust, &py);
    assert!(
        diffs.is_empty(),
        "Python binding differs from msgs::layout::all():\n{}",
        diffs.join("\n")
    );
    // Not vacuous: every type and every field was compared.
    let n_fields: usize = rust.iter().map(|t| t.fields.len()).sum();
    assert_eq!(rust.len(), 10);
    assert!(n_fields > 50, "{n_fields}");
}

#[test]
fn python_constants_and_names_match_rust() {
    let py = python(&["--layout-json"]);
    let diffs = constant_differences(&py);
    assert!(diffs.is_empty(), "{}", diffs.join("\n"));
}

#[test]
fn python_instance_validation_matches_rust() {
    let long = "x".repeat(names::MAX_INSTANCE_LEN);
    let too_long = "x".repeat(names::MAX_INSTANCE_LEN + 1);
    let cases = [
        "test-42_x.y",
        "a",
        "",
        "a/b",
        "a b",
        ".hidden",
        "h.idden",
        "é",
        "a\n",
        "-dash",
        long.as_str(),
        too_long.as_str(),
    ];
    let py = python(&[&["--validate-instances"][..], &cases[..]].concat());
    for c in cases {
        let rust = names::validate_instance(c).is_ok();
        assert_eq!(
            py[c],
            json!(rust),
            "instance {c:?}: Rust accepts = {rust}, Python says {}",
            py[c]
        );
    }
}

/// The comparison can fail: each kind of mutation of either side is reported.
#[test]
fn comparison_detects_mutated_tables() {
    let py = python(&["--layout-json"]);
    let rust = all();
    assert!(type_differences(&rust, &py).is_empty());

    type Mutation = (&'static str, fn(&mut Vec<TypeLayout>));
    let rust_mutations: [Mutation; 7] = [
        ("offset", |t| t[0].fields[4].offset += 8),
        ("field size", |t| t[1].fields[6].size -= 8),
        ("struct size", |t| t[2].size += 8),
        ("align", |t| t[3].align = 4),
        ("type name", |t| t[4].type_name = "PlantTiming"),
        ("field name", |t| t[5].fields[0].name = "sequence"),
        ("dropped field", |t| {
            t[6].fields.pop();
        }),
    ];
    for (what, m) in rust_mutations {
        let mut r = rust.clone();
        m(&mut r);
        assert!(!type_differences(&r, &py).is_empty(), "mutated {what} went unnoticed");
    }
    // Mutations of the Python side.
    let py_mutations: [(&str, &str); 5] = [
        ("/types/0/fields/5/offset", "offset"),
        ("/types/2/fields/3/len", "array length"),
        ("/types/6/size", "size"),
        ("/types/3/fields/7/elem", "element type"),
        ("/types/1/type_name", "type name"),
    ];
    for (ptr, what) in py_mutations {
        let mut p = py.clone();
        let v = p.pointer_mut(ptr).unwrap();
        *v = match v {
            Value::Number(n) => json!(n.as_u64().unwrap() + 1),
            _ => json!("mutated"),
        };
        assert!(
            !type_differences(&rust, &p).is_empty(),
            "mutated {what} ({ptr}) went unnoticed"
        );
    }
    let mut p = py.clone();
    p["types"].as_array_mut().unwrap().swap(0, 1);
    assert!(
        !type_differences(&rust, &p).is_empty(),
        "reordered types went unnoticed"
    );

    // Constants.
    assert!(constant_differences(&py).is_empty());
    for ptr in [
        "/constants/WIRE_VERSION",
        "/state_flags/END_OF_RUN",
        "/status_flags/SAFE_STATE",
        "/command_flags/FINAL",
        "/constants/DEFAULT_PHASE_AFTER_STATE_NS",
    ] {
        let mut p = py.clone();
        *p.pointer_mut(ptr).unwrap() = json!(999);
        assert!(!constant_differences(&p).is_empty(), "mutated {ptr} went unnoticed");
    }
    let mut p = py.clone();
    p["names"]["EVENT_SUFFIX"] = json!("/ev");
    assert!(!constant_differences(&p).is_empty());
    let mut p = py;
    p["state_flags"]["EXTRA"] = json!(1 << 9);
    assert!(
        !constant_differences(&p).is_empty(),
        "an extra Python flag went unnoticed"
    );
}

//! docs/WIRE.md against the Rust wire contract: the type tables (offset, size, type of every field),
//! the flag tables, the service names and the stated WIRE_VERSION.

mod wire_common;

use msgs::layout::{all, TypeLayout};
use msgs::{names, WIRE_VERSION};
use std::collections::BTreeMap;
use wire_common::*;

const DOC: &str = "docs/WIRE.md";
const FIELD_TABLE: &str = "| offset | size | type | field | units | meaning |";

/// `### Heading` -> the lines up to the next heading.
fn sections(doc: &str) -> Vec<(String, Vec<&str>)> {
    let mut out: Vec<(String, Vec<&str>)> = Vec::new();
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("### ") {
            out.push((h.trim().to_string(), Vec::new()));
        } else if line.starts_with("## ") || line.starts_with("# ") {
            out.push((String::new(), Vec::new()));
        } else if let Some((_, body)) = out.last_mut() {
            body.push(line);
        }
    }
    out
}

fn cells(row: &str) -> Vec<String> {
    let t = row.trim();
    t.strip_prefix('|')
        .and_then(|r| r.strip_suffix('|'))
        .unwrap_or(t)
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// The body rows of the first table after `header` in `lines`.
fn table_rows(lines: &[&str], header: &str) -> Option<Vec<Vec<String>>> {
    let start = lines.iter().position(|l| l.trim() == header)?;
    Some(
        lines[start + 2..]
            .iter()
            .take_while(|l| l.trim_start().starts_with('|'))
            .map(|l| cells(l))
            .collect(),
    )
}

/// `f64[7]` -> ("f64", 7); `u64` -> ("u64", 1).
fn parse_type(t: &str) -> (String, usize) {
    match t.split_once('[') {
        Some((e, n)) => (e.to_string(), n.trim_end_matches(']').parse().unwrap_or(0)),
        None => (t.to_string(), 1),
    }
}

/// Every difference between the type sections of `doc` and the Rust layout `types`.
fn doc_mismatches(types: &[TypeLayout], doc: &str) -> Vec<String> {
    let mut bad = Vec::new();
    let secs = sections(doc);
    let documented: BTreeMap<&str, &Vec<&str>> = secs
        .iter()
        .filter(|(_, body)| body.iter().any(|l| l.trim() == FIELD_TABLE))
        .map(|(h, body)| (h.as_str(), body))
        .collect();
    for name in documented.keys() {
        if !types.iter().any(|t| t.name == *name) {
            bad.push(format!("{name}: documented but not a wire type"));
        }
    }
    for t in types {
        let Some(body) = documented.get(t.name) else {
            bad.push(format!("{}: no `### {}` section with a field table", t.name, t.name));
            continue;
        };
        let intro = body.iter().find(|l| !l.trim().is_empty()).copied().unwrap_or("");
        for want in [
            format!("`{}`", t.type_name),
            format!("{} bytes", t.size),
            format!("alignment {}", t.align),
        ] {
            if !intro.contains(&want) {
                bad.push(format!("{}: the line under the heading does not say {want}", t.name));
            }
        }
        let rows = table_rows(body, FIELD_TABLE).unwrap_or_default();
        let doc_fields: Vec<&str> = rows.iter().map(|r| r.get(3).map_or("", |s| s.as_str())).collect();
        let rust_fields: Vec<&str> = t.fields.iter().map(|f| f.name).collect();
        for f in &t.fields {
            let Some(row) = rows.iter().find(|r| r.get(3).map(String::as_str) == Some(f.name)) else {
                bad.push(format!("{}.{}: missing from the table", t.name, f.name));
                continue;
            };
            let (elem, len) = parse_type(row.get(2).map_or("", |s| s.as_str()));
            let got = (row[0].parse::<usize>().ok(), row[1].parse::<usize>().ok(), elem, len);
            let want = (Some(f.offset), Some(f.size), f.elem.to_string(), f.len);
            if got != want {
                bad.push(format!(
                    "{}.{}: doc says offset {} size {} type {}, Rust has offset {} size {} type {}",
                    t.name,
                    f.name,
                    row[0],
                    row[1],
                    row[2],
                    f.offset,
                    f.size,
                    if f.len > 1 {
                        format!("{}[{}]", f.elem, f.len)
                    } else {
                        f.elem.to_string()
                    }
                ));
            }
        }
        for f in &doc_fields {
            if !rust_fields.contains(f) {
                bad.push(format!("{}.{f}: in the table but not in Rust", t.name));
            }
        }
        if bad.is_empty() && doc_fields != rust_fields {
            bad.push(format!(
                "{}: fields in the order {doc_fields:?}, Rust has {rust_fields:?}",
                t.name
            ));
        }
    }
    bad
}

#[test]
fn type_tables_match_the_rust_layout() {
    let types = all();
    let bad = doc_mismatches(&types, &read(DOC));
    assert!(
        bad.is_empty(),
        "{DOC} differs from msgs::layout::all():\n{}",
        bad.join("\n")
    );
}

#[test]
fn flag_tables_match_the_rust_flags() {
    let doc = read(DOC);
    let secs = sections(&doc);
    let all_flags = flags();
    for module in FLAG_MODULES {
        let heading = format!("Flags: {module}");
        let body = &secs
            .iter()
            .find(|(h, _)| *h == heading)
            .unwrap_or_else(|| panic!("{DOC}: no `### {heading}` section"))
            .1;
        let mut got: Vec<(String, String, String)> = table_rows(body, "| bit | value | name | meaning |")
            .unwrap_or_else(|| panic!("{DOC}: no flag table under {heading}"))
            .into_iter()
            .map(|r| (r[0].clone(), r[1].clone(), r[2].trim_matches('`').to_string()))
            .collect();
        let mut want: Vec<(String, String, String)> = all_flags
            .iter()
            .filter(|f| f.module == module)
            .map(|f| {
                (
                    f.value.trailing_zeros().to_string(),
                    format!("0x{:02x}", f.value),
                    f.name.to_string(),
                )
            })
            .collect();
        got.sort();
        want.sort();
        assert_eq!(got, want, "{DOC}: {heading} table (bit, value, name) vs msgs::{module}");
    }
}

#[test]
fn every_service_is_documented() {
    let doc = read(DOC);
    let rows: Vec<String> = doc
        .lines()
        .filter(|l| l.starts_with("| `armctl/<instance>/"))
        .map(|l| cells(l)[0].trim_matches('`').to_string())
        .collect();
    let mut want: Vec<String> = services()
        .iter()
        .map(|(_, s)| names::service("<instance>", s))
        .collect();
    let mut got = rows.clone();
    want.sort();
    got.sort();
    assert_eq!(got, want, "{DOC}: rows of the services table vs msgs::names");
    for (n, _) in services() {
        assert!(doc.contains(n), "{DOC} does not mention msgs::names::{n}");
    }
    let event = format!("`{}`", names::EVENT_SUFFIX);
    assert!(doc.contains(&event), "{DOC} does not give the event suffix {event}");
    assert!(
        doc.contains(&format!("armctl/<instance>/<service>{}", names::EVENT_SUFFIX)),
        "{DOC} does not spell out the event service name"
    );
}

#[test]
fn stated_wire_version_is_the_rust_one() {
    let doc = read(DOC);
    let mut stated = Vec::new();
    for pat in ["WIRE_VERSION = ", "`WIRE_VERSION` (now "] {
        for (i, _) in doc.match_indices(pat) {
            let n: String = doc[i + pat.len()..]
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            if !n.is_empty() {
                stated.push(n.parse::<u32>().unwrap());
            }
        }
    }
    assert!(!stated.is_empty(), "{DOC} does not state `WIRE_VERSION = N`");
    for v in stated {
        assert_eq!(
            v, WIRE_VERSION,
            "{DOC} states WIRE_VERSION {v}, msgs::WIRE_VERSION is {WIRE_VERSION}"
        );
    }
}

/// The comparison can fail: a Rust table with a moved offset, a renamed field and one type gone,
/// and a doc with a wrong size, are all reported.
#[test]
fn a_wrong_table_or_doc_is_reported() {
    let doc = read(DOC);
    let mut types = all();
    let tc = types.iter_mut().find(|t| t.name == "TorqueCommand").unwrap();
    tc.fields[6].offset = 48; // tau
    tc.fields[0].name = "sequence";
    types.retain(|t| t.name != "LoopTiming");
    let bad = doc_mismatches(&types, &doc);
    let has = |s: &str| bad.iter().any(|m| m.starts_with(s));
    assert!(has("TorqueCommand.tau: doc says offset 40"), "{bad:?}");
    assert!(has("TorqueCommand.sequence: missing"), "{bad:?}");
    assert!(has("TorqueCommand.seq: in the table but not in Rust"), "{bad:?}");
    assert!(has("LoopTiming: documented but not a wire type"), "{bad:?}");
    assert_eq!(bad.len(), 4, "{bad:?}");

    let row = "| 40 | 56 | f64[7] | tau | N m |";
    assert!(doc.contains(row), "TorqueCommand.tau row not found");
    let wrong = doc.replacen(row, "| 40 | 48 | f64[6] | tau | N m |", 1);
    let bad = doc_mismatches(&all(), &wrong);
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(
        bad[0].starts_with("TorqueCommand.tau: doc says offset 40 size 48"),
        "{bad:?}"
    );
}

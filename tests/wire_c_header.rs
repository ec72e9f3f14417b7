//! include/armctl/wire.h against the Rust compiler's layout (`msgs::layout::all()`): a C program
//! generated from the Rust table prints what the C compiler made of the header, and every number
//! is compared; a C++ translation unit checks the same facts and the constants with
//! `static_assert`. A missing C or C++ compiler is a failure, not a skip: CI has gcc and g++.

mod wire_common;

use msgs::layout::{all, TypeLayout};
use msgs::{names, MAX_DOF, MAX_PARAMS, WIRE_VERSION};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use wire_common::*;

const HEADER: &str = "include/armctl/wire.h";

fn c_type(t: &str) -> String {
    format!("armctl_{t}")
}

/// The element type of a field as C spells it.
fn c_elem(elem: &str) -> String {
    match elem {
        "u8" => "uint8_t".into(),
        "u32" => "uint32_t".into(),
        "u64" => "uint64_t".into(),
        "f64" => "double".into(),
        nested => c_type(nested),
    }
}

/// What a field's type is called in the comparison: arrays decay to a pointer in `_Generic`, so
/// the C side reports `f64*` for `double[N]`; the length then follows from the size.
fn elem_code(elem: &str, len: usize) -> String {
    if len > 1 {
        format!("{elem}*")
    } else {
        elem.to_string()
    }
}

/// Numeric constants: C macro -> Rust value.
fn numeric_constants(types: &[TypeLayout]) -> Vec<(String, u64)> {
    let model_len = types
        .iter()
        .find(|t| t.name == "PlantInfo")
        .and_then(|t| t.fields.iter().find(|f| f.name == "model"))
        .expect("PlantInfo.model in the layout table")
        .len;
    let mut v = vec![
        ("ARMCTL_WIRE_VERSION".to_string(), u64::from(WIRE_VERSION)),
        ("ARMCTL_MAX_DOF".to_string(), MAX_DOF as u64),
        ("ARMCTL_MAX_PARAMS".to_string(), MAX_PARAMS as u64),
        ("ARMCTL_MAX_INSTANCE_LEN".to_string(), names::MAX_INSTANCE_LEN as u64),
        ("ARMCTL_MODEL_NAME_LEN".to_string(), model_len as u64),
        ("ARMCTL_ANNOUNCE_EVERY_STATES".to_string(), msgs::ANNOUNCE_EVERY_STATES),
        (
            "ARMCTL_ANNOUNCE_MAX_INTERVAL_NS".to_string(),
            msgs::ANNOUNCE_MAX_INTERVAL_NS,
        ),
        ("ARMCTL_MAX_STAMP_AHEAD_NS".to_string(), msgs::MAX_STAMP_AHEAD_NS),
        (
            "ARMCTL_DEFAULT_PHASE_AFTER_STATE_NS".to_string(),
            msgs::DEFAULT_PHASE_AFTER_STATE_NS,
        ),
    ];
    v.extend(flags().iter().map(|f| (f.c_macro(), u64::from(f.value))));
    v.extend(
        event_kinds()
            .into_iter()
            .map(|(n, k)| (format!("ARMCTL_EVENT_KIND_{n}"), u64::from(k))),
    );
    v
}

/// String constants: C macro -> Rust value.
fn string_constants(types: &[TypeLayout]) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = types
        .iter()
        .map(|t| {
            (
                format!("ARMCTL_{}_TYPE_NAME", screaming_snake(t.name)),
                t.type_name.to_string(),
            )
        })
        .collect();
    v.extend(
        services()
            .into_iter()
            .map(|(n, s)| (format!("ARMCTL_SERVICE_{n}"), s.to_string())),
    );
    v.push(("ARMCTL_SERVICE_PREFIX".into(), service_prefix()));
    v.push(("ARMCTL_EVENT_SUFFIX".into(), names::EVENT_SUFFIX.into()));
    v
}

/// Every fact to compare, keyed: `JointState` -> "size 192 align 8", `JointState.q` ->
/// "offset 24 size 56 type f64*", `ARMCTL_MAX_DOF` -> "7".
fn rust_facts(types: &[TypeLayout]) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for t in types {
        m.insert(t.name.to_string(), format!("size {} align {}", t.size, t.align));
        for f in &t.fields {
            m.insert(
                format!("{}.{}", t.name, f.name),
                format!("offset {} size {} type {}", f.offset, f.size, elem_code(f.elem, f.len)),
            );
        }
    }
    for (k, v) in numeric_constants(types) {
        m.insert(k, v.to_string());
    }
    for (k, v) in string_constants(types) {
        m.insert(k, v);
    }
    m
}

/// A C11 program that prints the same facts as the C compiler sees them, one `key<TAB>value`
/// per line.
fn c_program(types: &[TypeLayout]) -> String {
    let mut generic = String::from("#define ELEM(x) _Generic((x)");
    for e in ["u8", "u32", "u64", "f64", "LatencySummary"] {
        generic += &format!(", {0}: \"{1}\", {0} *: \"{1}*\"", c_elem(e), e);
    }
    generic += ", default: \"unknown\")\n";
    let mut p = format!("#include \"armctl/wire.h\"\n#include <stdio.h>\n\n{generic}\nint main(void) {{\n");
    for t in types {
        let ct = c_type(t.name);
        p += &format!(
            "    printf(\"{}\\tsize %zu align %zu\\n\", sizeof({ct}), (size_t)_Alignof({ct}));\n",
            t.name
        );
        for f in &t.fields {
            let member = format!("((({ct} *)0)->{})", f.name);
            p += &format!(
                "    printf(\"{}.{}\\toffset %zu size %zu type %s\\n\", offsetof({ct}, {}), sizeof {member}, ELEM({member}));\n",
                t.name, f.name, f.name
            );
        }
    }
    for (k, _) in numeric_constants(types) {
        p += &format!("    printf(\"{k}\\t%llu\\n\", (unsigned long long)({k}));\n");
    }
    for (k, _) in string_constants(types) {
        p += &format!("    printf(\"{k}\\t%s\\n\", {k});\n");
    }
    p += "    return 0;\n}\n";
    p
}

/// A C++17 translation unit asserting the Rust facts at compile time (`-fsyntax-only`).
fn cpp_unit(types: &[TypeLayout], numeric: &[(String, u64)], strings: &[(String, String)]) -> String {
    let mut u = String::from(
        "#include \"armctl/wire.h\"\n#include <cstdint>\n#include <type_traits>\n\n\
         constexpr bool streq(const char *a, const char *b) {\n\
         \x20   return *a == *b && (*a == '\\0' || streq(a + 1, b + 1));\n}\n\n",
    );
    for t in types {
        let ct = c_type(t.name);
        u += &format!("static_assert(sizeof({ct}) == {}, \"{} size\");\n", t.size, t.name);
        u += &format!("static_assert(alignof({ct}) == {}, \"{} align\");\n", t.align, t.name);
        for f in &t.fields {
            let ty = if f.len > 1 {
                format!("{}[{}]", c_elem(f.elem), f.len)
            } else {
                c_elem(f.elem)
            };
            u += &format!(
                "static_assert(offsetof({ct}, {0}) == {1}, \"{2}.{0} offset\");\n\
                 static_assert(std::is_same<decltype({ct}::{0}), {ty}>::value, \"{2}.{0} type\");\n",
                f.name, f.offset, t.name
            );
        }
    }
    for (k, v) in numeric {
        u += &format!("static_assert({k} == {v}ull, \"{k} == {v}\");\n");
    }
    for (k, v) in strings {
        u += &format!("static_assert(streq({k}, \"{v}\"), \"{k} == {v}\");\n");
    }
    u
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("wire_c_header-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// `$var` or `default`, split into program and leading arguments (CC="ccache gcc" works).
fn compiler(var: &str, default: &str) -> Vec<String> {
    let s = std::env::var(var).ok().filter(|s| !s.trim().is_empty());
    s.as_deref()
        .unwrap_or(default)
        .split_whitespace()
        .map(String::from)
        .collect()
}

/// Run a compiler; Ok(()) or Err(its diagnostics). A compiler that cannot be started panics.
fn compile(var: &str, default: &str, args: &[&str]) -> Result<(), String> {
    let cc = compiler(var, default);
    let out = Command::new(&cc[0])
        .args(&cc[1..])
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run the {} compiler {:?} ({e}): install gcc/g++ (CI has them) or set ${var}",
                if var == "CC" { "C" } else { "C++" },
                cc.join(" ")
            )
        });
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

fn include_flag() -> String {
    format!("-I{}", repo_file("include").display())
}

/// Compile and run the generated C program once per test binary; its output.
fn c_output() -> &'static str {
    static OUT: OnceLock<String> = OnceLock::new();
    OUT.get_or_init(|| {
        let src = scratch("layout.c");
        let exe = scratch("layout");
        std::fs::write(&src, c_program(&all())).unwrap();
        let inc = include_flag();
        let args = [
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            inc.as_str(),
            src.to_str().unwrap(),
            "-o",
            exe.to_str().unwrap(),
        ];
        if let Err(e) = compile("CC", "cc", &args) {
            panic!("{HEADER} does not compile as C11 with the generated layout program:\n{e}");
        }
        let out = Command::new(&exe).output().expect("run the layout program");
        assert!(out.status.success(), "layout program failed: {:?}", out.status);
        String::from_utf8(out.stdout).unwrap()
    })
}

fn parse_facts(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.split_once('\t'))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// Every difference between what Rust says and what the C compiler printed.
fn mismatches(rust: &BTreeMap<String, String>, c: &BTreeMap<String, String>) -> Vec<String> {
    let mut out = Vec::new();
    for (k, want) in rust {
        match c.get(k) {
            None => out.push(format!("{k}: missing on the C side (Rust: {want})")),
            Some(got) if got != want => out.push(format!("{k}: C has `{got}`, Rust has `{want}`")),
            Some(_) => {}
        }
    }
    for (k, got) in c {
        if !rust.contains_key(k) {
            out.push(format!("{k}: only on the C side (`{got}`)"));
        }
    }
    out
}

/// Member names of each `typedef struct armctl_X { ... } armctl_X;` of the header, in order.
fn header_members(header: &str) -> BTreeMap<String, Vec<String>> {
    let mut out = BTreeMap::new();
    let mut rest = header;
    // At the start of a line: the header's prose mentions the pattern too.
    const OPEN: &str = "\ntypedef struct armctl_";
    while let Some(i) = rest.find(OPEN) {
        let after = &rest[i + OPEN.len()..];
        let name: String = after.chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
        let body = &after[after.find('{').unwrap() + 1..after.find('}').unwrap()];
        let members = body
            .lines()
            .map(|l| l.split("/*").next().unwrap().trim())
            .filter(|l| l.ends_with(';'))
            .map(|l| {
                let decl = l.trim_end_matches(';');
                let decl = decl.split('[').next().unwrap();
                decl.split_whitespace().last().unwrap().to_string()
            })
            .collect();
        out.insert(name, members);
        rest = &after[after.find('}').unwrap()..];
    }
    out
}

/// Names of the `#define`s of the header that start with `prefix`.
fn header_macros(header: &str, prefix: &str) -> Vec<String> {
    header
        .lines()
        .filter_map(|l| l.trim().strip_prefix("#define "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|n| n.starts_with(prefix))
        .map(String::from)
        .collect()
}

#[test]
fn c_layout_matches_rust() {
    let rust = rust_facts(&all());
    let c = parse_facts(c_output());
    let bad = mismatches(&rust, &c);
    assert!(
        bad.is_empty(),
        "{HEADER} differs from msgs::layout::all():\n{}",
        bad.join("\n")
    );
    // Sanity: every type and field was compared, not an empty table against an empty output.
    let fields: usize = all().iter().map(|t| t.fields.len() + 1).sum();
    assert!(
        c.len() >= fields,
        "C program printed {} facts, expected at least {fields}",
        c.len()
    );
}

#[test]
fn header_declares_exactly_the_rust_fields_in_order() {
    let header = read(HEADER);
    let members = header_members(&header);
    let rust: BTreeMap<String, Vec<String>> = all()
        .iter()
        .map(|t| {
            (
                t.name.to_string(),
                t.fields.iter().map(|f| f.name.to_string()).collect(),
            )
        })
        .collect();
    assert_eq!(members, rust, "struct members of {HEADER} vs msgs::layout::all()");
}

#[test]
fn header_defines_exactly_the_rust_flags_and_services() {
    let header = read(HEADER);
    let types = all();
    for prefix in ["ARMCTL_STATE_", "ARMCTL_STATUS_", "ARMCTL_COMMAND_"] {
        let mut want: Vec<String> = flags()
            .iter()
            .map(|f| f.c_macro())
            .filter(|m| m.starts_with(prefix))
            .collect();
        let mut got = header_macros(&header, prefix);
        want.sort();
        got.sort();
        assert_eq!(got, want, "{prefix}* macros of {HEADER} vs msgs flag modules");
    }
    let mut want: Vec<String> = string_constants(&types)
        .into_iter()
        .map(|(k, _)| k)
        .filter(|k| k.starts_with("ARMCTL_SERVICE_"))
        .collect();
    let mut got = header_macros(&header, "ARMCTL_SERVICE_");
    want.sort();
    got.sort();
    assert_eq!(got, want, "ARMCTL_SERVICE_* macros of {HEADER} vs msgs::names");
}

#[test]
fn header_compiles_as_cpp17_with_rust_layout_and_constants() {
    let types = all();
    let src = scratch("layout.cpp");
    std::fs::write(
        &src,
        cpp_unit(&types, &numeric_constants(&types), &string_constants(&types)),
    )
    .unwrap();
    let inc = include_flag();
    let args = [
        "-std=c++17",
        "-Wall",
        "-Wextra",
        "-Wpedantic",
        "-Werror",
        "-fsyntax-only",
        inc.as_str(),
        src.to_str().unwrap(),
    ];
    if let Err(e) = compile("CXX", "c++", &args) {
        panic!("{HEADER} as C++17 disagrees with Rust (or does not compile):\n{e}");
    }
}

/// The comparison catches a layout that differs: the real C output against a Rust table with
/// one offset moved, one element type changed and one field dropped.
#[test]
fn a_wrong_layout_is_reported() {
    let c = parse_facts(c_output());
    let mut types = all();
    let js = types.iter_mut().find(|t| t.name == "JointState").unwrap();
    js.fields[4].offset += 8; // q
    js.fields[1].elem = "f64"; // stamp_ns
    let pi = types.iter_mut().find(|t| t.name == "PlantInfo").unwrap();
    pi.fields.retain(|f| f.name != "_reserved");
    let bad = mismatches(&rust_facts(&types), &c);
    let has = |s: &str| bad.iter().any(|m| m.starts_with(s));
    assert!(has("JointState.q: C has `offset 24"), "{bad:?}");
    assert!(has("JointState.stamp_ns: C has `offset 8 size 8 type u64`"), "{bad:?}");
    assert!(has("PlantInfo._reserved: only on the C side"), "{bad:?}");
    assert_eq!(bad.len(), 3, "{bad:?}");
}

/// The C++ check fails when Rust and the header disagree on a constant.
#[test]
fn a_wrong_constant_fails_the_cpp_check() {
    let types = all();
    let mut numeric = numeric_constants(&types);
    numeric[0].1 += 1; // WIRE_VERSION
    let mut strings = string_constants(&types);
    strings[0].1.push('X'); // JointState type name
    let src = scratch("wrong_constants.cpp");
    std::fs::write(&src, cpp_unit(&types, &numeric, &strings)).unwrap();
    let inc = include_flag();
    let err = compile(
        "CXX",
        "c++",
        &["-std=c++17", "-fsyntax-only", inc.as_str(), src.to_str().unwrap()],
    )
    .expect_err("a wrong WIRE_VERSION and type name passed the C++ static_asserts");
    assert!(err.contains("ARMCTL_WIRE_VERSION"), "{err}");
    assert!(err.contains("ARMCTL_JOINT_STATE_TYPE_NAME"), "{err}");
}

/// The header's own static asserts catch drift without any test: a copy with one field's type
/// changed does not compile.
#[test]
fn a_drifted_header_does_not_compile() {
    let header = read(HEADER);
    let drifted = header.replacen("double rate_hz;", "float rate_hz;", 1);
    assert_ne!(drifted, header, "PlantInfo.rate_hz not found in {HEADER}");
    let dir = scratch("drifted");
    std::fs::create_dir_all(dir.join("armctl")).unwrap();
    std::fs::write(dir.join("armctl/wire.h"), drifted).unwrap();
    let src = scratch("drifted.c");
    std::fs::write(&src, "#include \"armctl/wire.h\"\nint main(void) { return 0; }\n").unwrap();
    let inc = format!("-I{}", dir.display());
    let exe = scratch("drifted.out");
    let err = compile(
        "CC",
        "cc",
        &[
            "-std=c11",
            inc.as_str(),
            src.to_str().unwrap(),
            "-o",
            exe.to_str().unwrap(),
        ],
    )
    .expect_err("a header with PlantInfo.rate_hz as float compiled");
    assert!(err.contains("armctl_PlantInfo.model offset"), "{err}");
}

//! A URDF checked in its text before urdf-rs parses it: urdf-rs's messages name neither the
//! element nor the line ("invalid float literal", "missing field `velocity`"), and it reads
//! NaN coordinates.

use crate::error::{line_col, Source, UrdfError};

/// How many numbers each numeric attribute holds, and whether it may be infinite ("no limit").
fn numeric(tag: &str, attr: &str) -> Option<(usize, bool)> {
    Some(match (tag, attr) {
        ("origin", "xyz" | "rpy") | ("axis", "xyz") | ("box", "size") | ("mesh", "scale") => (3, false),
        ("color", "rgba") => (4, false),
        ("mass", "value")
        | ("inertia", "ixx" | "ixy" | "ixz" | "iyy" | "iyz" | "izz")
        | ("dynamics", "damping" | "friction")
        | ("mimic", "multiplier" | "offset")
        | ("sphere" | "cylinder" | "capsule", "radius" | "length") => (1, false),
        ("limit", "lower" | "upper" | "effort" | "velocity") => (1, true),
        _ => return None,
    })
}

/// One start tag: its name, attributes, byte offset, and whether it closes itself.
struct Tag<'t> {
    name: &'t str,
    attrs: Vec<(&'t str, &'t str)>,
    at: usize,
    empty: bool,
}

/// The start and end tags of `t` in order (comments must already be blanked): end tags as
/// names starting with '/'.
fn tags(t: &str) -> impl Iterator<Item = Tag<'_>> {
    let mut pos = 0;
    std::iter::from_fn(move || loop {
        let at = pos + t[pos..].find('<')?;
        let body_start = at + 1;
        // The tag ends at the first '>' outside quotes.
        let mut quote = None;
        let mut end = t.len();
        for (i, c) in t[body_start..].char_indices() {
            match (quote, c) {
                (None, '"' | '\'') => quote = Some(c),
                (Some(q), c) if c == q => quote = None,
                (None, '>') => {
                    end = body_start + i;
                    break;
                }
                _ => {}
            }
        }
        pos = (end + 1).min(t.len());
        let body = &t[body_start..end];
        if body.starts_with(['?', '!']) {
            continue;
        }
        let empty = body.ends_with('/');
        let body = body.trim_end_matches('/');
        let name_end = body.find(char::is_whitespace).unwrap_or(body.len());
        let (name, mut rest) = body.split_at(name_end);
        let mut attrs = Vec::new();
        while let Some(eq) = rest.find('=') {
            let key = rest[..eq].trim();
            let after = rest[eq + 1..].trim_start();
            let Some(q) = after.chars().next().filter(|c| *c == '"' || *c == '\'') else {
                break; // malformed: urdf-rs reports it
            };
            let Some(close) = after[1..].find(q) else {
                break;
            };
            attrs.push((key, &after[1..1 + close]));
            rest = &after[close + 2..];
        }
        return Some(Tag { name, attrs, at, empty });
    })
}

/// Attributes an element must have (urdf-rs: "missing field `velocity`", no element named).
/// `<limit velocity>` is optional from URDF 1.2 on.
fn required_attrs(path: &[&str], v1_2: bool) -> &'static [&'static str] {
    match path {
        ["robot", "link"] => &["name"],
        ["robot", "joint"] => &["name", "type"],
        ["robot", "joint", "parent" | "child"] => &["link"],
        ["robot", "joint", "axis"] => &["xyz"],
        ["robot", "joint", "mimic"] => &["joint"],
        ["robot", "joint", "limit"] if !v1_2 => &["velocity"],
        ["robot", "link", "inertial", "mass"] => &["value"],
        ["robot", "link", "inertial", "inertia"] => &["ixx", "ixy", "ixz", "iyy", "iyz", "izz"],
        _ => &[],
    }
}

/// Elements an element must contain.
fn required_children(path: &[&str]) -> &'static [&'static str] {
    match path {
        ["robot", "joint"] => &["parent", "child"],
        ["robot", "link", "inertial"] => &["mass", "inertia"],
        _ => &[],
    }
}

const JOINT_TYPES: [&str; 7] = [
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
    "spherical",
];

/// An open element that still misses required children.
struct Needs<'t> {
    depth: usize,
    at: usize,
    context: String,
    missing: Vec<&'t str>,
}

/// What urdf-rs would refuse without naming the element, found in the text with its line: a
/// number that does not parse or is not finite, a missing required attribute or child, an
/// unknown joint type.
pub(crate) fn check_text(src: &Source<'_>) -> Result<(), UrdfError> {
    let t = src.text();
    let err = |at: usize, context: String, reason: String| UrdfError {
        file: src.file.to_path_buf(),
        line_col: Some(line_col(t, at)),
        context,
        reason,
    };
    // Open elements, the enclosing top-level link or joint ("owner") and its depth.
    let mut stack: Vec<&str> = Vec::new();
    let mut owner = String::new();
    let mut owner_depth = 0;
    let mut needs: Vec<Needs<'_>> = Vec::new();
    let mut v1_2 = false;
    // Checks the innermost pending element when it closes at `depth`.
    let close = |needs: &mut Vec<Needs<'_>>, depth: usize| -> Result<(), UrdfError> {
        if let Some(n) = needs.last().filter(|n| n.depth == depth) {
            if let Some(m) = n.missing.first() {
                return Err(err(n.at, n.context.clone(), format!("missing <{m}>")));
            }
            needs.pop();
        }
        Ok(())
    };
    for tag in tags(t) {
        if let Some(closed) = tag.name.strip_prefix('/') {
            if let Some(i) = stack.iter().rposition(|n| *n == closed) {
                close(&mut needs, i + 1)?;
                stack.truncate(i);
            }
            if stack.len() < owner_depth {
                owner.clear();
            }
            continue;
        }
        let attr = |k: &str| tag.attrs.iter().find(|(a, _)| *a == k).map(|(_, v)| *v);
        let mut path = stack.clone();
        path.push(tag.name);
        if path == ["robot"] {
            let version = attr("version").unwrap_or("1.0");
            let mut parts = version.trim().split('.').map(|p| p.parse::<u32>().unwrap_or(0));
            v1_2 = (parts.next().unwrap_or(1), parts.next().unwrap_or(0)) >= (1, 2);
        }
        let top_level = matches!(path.as_slice(), ["robot", "link" | "joint"]);
        if top_level {
            owner = format!("{} \"{}\"", tag.name, attr("name").unwrap_or(""));
            owner_depth = path.len();
        }
        let inner: String = path
            .iter()
            .take(path.len() - 1)
            .skip(owner_depth)
            .map(|n| format!("<{n}>"))
            .collect();
        let prefix = if owner.is_empty() || top_level {
            String::new()
        } else {
            format!("{owner}: ")
        };
        let here = |attrs: &str| format!("{prefix}{inner}<{}{attrs}>", tag.name);
        for &req in required_attrs(&path, v1_2) {
            if attr(req).is_none() {
                let ctx = if top_level { owner.clone() } else { here("") };
                return Err(err(tag.at, ctx, format!("missing attribute {req}")));
            }
        }
        if path == ["robot", "joint"] {
            let ty = attr("type").unwrap_or("");
            if !JOINT_TYPES.contains(&ty) {
                return Err(err(
                    tag.at,
                    format!("{owner}: type=\"{ty}\""),
                    format!("unknown joint type; expected one of {}", JOINT_TYPES.join(", ")),
                ));
            }
        }
        for &(a, value) in &tag.attrs {
            let Some((count, inf_ok)) = numeric(tag.name, a) else {
                continue;
            };
            let words: Vec<&str> = value.split_whitespace().collect();
            let parsed: Vec<Option<f64>> = words.iter().map(|w| w.parse::<f64>().ok()).collect();
            let reason = if parsed.iter().any(Option::is_none) || words.is_empty() {
                Some(if count == 1 {
                    "not a number".to_string()
                } else {
                    format!("expected {count} numbers")
                })
            } else if words.len() != count {
                Some(format!("expected {count} numbers, found {}", words.len()))
            } else if parsed
                .iter()
                .flatten()
                .any(|x| x.is_nan() || (x.is_infinite() && !inf_ok))
            {
                Some("must be finite".to_string())
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(err(tag.at, here(&format!(" {a}=\"{value}\"")), reason));
            }
        }
        // A child satisfies its parent's needs.
        if let Some(n) = needs.last_mut().filter(|n| n.depth + 1 == path.len()) {
            n.missing.retain(|m| *m != tag.name);
        }
        let children = required_children(&path);
        if !children.is_empty() {
            let context = if top_level { owner.clone() } else { here("") };
            needs.push(Needs {
                depth: path.len(),
                at: tag.at,
                context,
                missing: children.to_vec(),
            });
        }
        if tag.empty {
            close(&mut needs, path.len())?;
        } else {
            stack.push(tag.name);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn check(text: &str) -> Result<(), String> {
        check_text(&Source::new(Path::new("f.urdf"), text)).map_err(|e| e.to_string())
    }

    #[test]
    fn names_the_element_and_attribute_of_a_bad_number() {
        let t = "<robot>\n  <link name=\"a\">\n    <inertial>\n      <mass value=\"heavy\"/>\n";
        assert_eq!(
            check(t).unwrap_err(),
            r#"f.urdf:4:7: link "a": <inertial><mass value="heavy">: not a number"#
        );
        let t = "<robot>\n<joint name=\"j\" type=\"fixed\"><origin xyz=\"0 1\"/></joint></robot>";
        assert_eq!(
            check(t).unwrap_err(),
            r#"f.urdf:2:30: joint "j": <origin xyz="0 1">: expected 3 numbers, found 2"#
        );
        let t = "<robot><joint name=\"j\" type=\"fixed\"><origin rpy=\"0 nan 0\"/></joint></robot>";
        assert!(check(t)
            .unwrap_err()
            .ends_with(r#"<origin rpy="0 nan 0">: must be finite"#));
        // Infinite limits mean "none"; comments and other attributes are not looked at.
        let t = "<robot><!-- <mass value=\"x\"/> --><joint name=\"j\" type=\"revolute\"><limit \
                 lower=\"-inf\" upper=\"inf\" velocity=\"1\"/><parent link=\"3\"/><child link=\"4\"/>\
                 </joint></robot>";
        assert_eq!(check(t), Ok(()));
    }

    #[test]
    fn structure_is_checked_only_where_urdf_reads_it() {
        // A transmission's <joint> names a joint; it has no type, parent or child.
        let t = "<robot><transmission name=\"t\"><joint name=\"j\"><hardwareInterface/></joint>\
                 </transmission></robot>";
        assert_eq!(check(t), Ok(()));
        let t = "<robot>\n<link name=\"a\"><inertial><mass value=\"1\"/></inertial></link></robot>";
        assert_eq!(
            check(t).unwrap_err(),
            r#"f.urdf:2:16: link "a": <inertial>: missing <inertia>"#
        );
        // URDF 1.2 limits may leave velocity out; 1.0 ones may not.
        let j = |v: &str| {
            format!(
                "<robot{v}><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/>\
                 <child link=\"b\"/><limit lower=\"0\" upper=\"1\"/></joint></robot>"
            )
        };
        assert_eq!(check(&j(" version=\"1.2\"")), Ok(()));
        assert!(check(&j(""))
            .unwrap_err()
            .ends_with(r#"joint "j": <limit>: missing attribute velocity"#));
    }
}

//! The numbers of a URDF, checked in its text before urdf-rs parses it: urdf-rs's messages name
//! neither the element nor the line ("invalid float literal"), and it reads NaN coordinates.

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

/// The first number that urdf-rs would refuse or that is not finite, as an error naming its
/// element and attribute.
pub(crate) fn check_numbers(src: &Source<'_>) -> Result<(), UrdfError> {
    let t = src.text();
    // Open elements below the enclosing link or joint, and that owner.
    let mut stack: Vec<&str> = Vec::new();
    let mut owner = String::new();
    let mut owner_depth = 0;
    for tag in tags(t) {
        if let Some(closed) = tag.name.strip_prefix('/') {
            if let Some(i) = stack.iter().rposition(|n| *n == closed) {
                stack.truncate(i);
            }
            if stack.len() < owner_depth {
                owner.clear();
            }
            continue;
        }
        if matches!(tag.name, "link" | "joint") && !tag.empty {
            let name = tag.attrs.iter().find(|(k, _)| *k == "name").map(|(_, v)| *v);
            owner = format!("{} \"{}\"", tag.name, name.unwrap_or(""));
            owner_depth = stack.len() + 1;
        }
        for &(attr, value) in &tag.attrs {
            let Some((count, inf_ok)) = numeric(tag.name, attr) else {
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
                let inner: String = stack.iter().skip(owner_depth).map(|n| format!("<{n}>")).collect();
                let prefix = if owner.is_empty() {
                    String::new()
                } else {
                    format!("{owner}: ")
                };
                return Err(UrdfError {
                    file: src.file.to_path_buf(),
                    line_col: Some(line_col(t, tag.at)),
                    context: format!("{prefix}{inner}<{} {attr}=\"{value}\">", tag.name),
                    reason,
                });
            }
        }
        if !tag.empty {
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
        check_numbers(&Source::new(Path::new("f.urdf"), text)).map_err(|e| e.to_string())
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
        let t = "<robot><joint name=\"j\"><origin rpy=\"0 nan 0\"/></joint></robot>";
        assert!(check(t)
            .unwrap_err()
            .ends_with(r#"<origin rpy="0 nan 0">: must be finite"#));
        // Infinite limits mean "none"; comments and other attributes are not looked at.
        let t = "<robot><!-- <mass value=\"x\"/> --><joint name=\"j\"><limit lower=\"-inf\" \
                 upper=\"inf\" velocity=\"1\"/><parent link=\"3\"/></joint></robot>";
        assert_eq!(check(t), Ok(()));
    }
}

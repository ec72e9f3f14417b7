//! Errors that name the file, the element and the attribute, with the element's line and column
//! when it can be found in the text (`path:line:col: joint "elbow": <axis xyz="0 0 0">: reason`),
//! the project's bad-input format.

use std::fmt;
use std::path::{Path, PathBuf};

/// Why a URDF file cannot be loaded as a serial arm.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfError {
    /// The file as it was named to the loader.
    pub file: PathBuf,
    /// Line and column (1-based) of the offending element, when it was found in the text.
    pub line_col: Option<(usize, usize)>,
    /// The element and attribute, e.g. `joint "elbow": <axis xyz="0 0 0">`; empty for errors of
    /// the whole file; `joints` or `locked` for errors in the load options.
    pub context: String,
    pub reason: String,
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, col)) = self.line_col {
            write!(f, ":{line}:{col}")?;
        }
        if !self.context.is_empty() {
            write!(f, ": {}", self.context)?;
        }
        write!(f, ": {}", self.reason)
    }
}

impl std::error::Error for UrdfError {}

/// The raw text of one URDF file, kept to find elements' positions for the messages (urdf-rs
/// keeps none).
pub(crate) struct Source<'a> {
    pub file: &'a Path,
    /// The text with comments blanked out (newlines kept), so that a commented-out element is
    /// never found.
    text: String,
}

/// One step of a path to an element: a tag, and the value of its `name` attribute if it must
/// have one.
pub(crate) type Step<'a> = (&'a str, Option<&'a str>);

impl<'a> Source<'a> {
    pub fn new(file: &'a Path, raw: &str) -> Self {
        Self {
            file,
            text: blank_comments(raw),
        }
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    /// An error at the element reached by `path` (outermost first), or at the deepest step of it
    /// that was found.
    pub fn error(&self, path: &[Step<'_>], context: String, reason: String) -> UrdfError {
        UrdfError {
            file: self.file.to_path_buf(),
            line_col: self.locate(path),
            context,
            reason,
        }
    }

    /// An error of the whole file or of the options (no position).
    pub fn plain(&self, context: &str, reason: String) -> UrdfError {
        UrdfError {
            file: self.file.to_path_buf(),
            line_col: None,
            context: context.to_string(),
            reason,
        }
    }

    /// Line and column of the element reached by `path`: each step is searched for inside the
    /// previous one. Stops at the deepest step found.
    fn locate(&self, path: &[Step<'_>]) -> Option<(usize, usize)> {
        let t = self.text.as_str();
        let (mut lo, mut hi) = (0, t.len());
        let mut found = None;
        for &(tag, name) in path {
            let Some(start) = find_element(&t[lo..hi], tag, name).map(|s| s + lo) else {
                break;
            };
            found = Some(start);
            hi = element_end(t, start, tag).min(hi);
            lo = start + 1;
        }
        found.map(|pos| line_col(t, pos))
    }
}

/// Replaces every `<!-- ... -->` by spaces, keeping newlines (and so positions).
fn blank_comments(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(open) = rest.find("<!--") {
        out.push_str(&rest[..open]);
        let after = &rest[open..];
        let close = after.find("-->").map(|c| c + 3).unwrap_or(after.len());
        for c in after[..close].chars() {
            if c == '\n' {
                out.push('\n');
            } else {
                // As many spaces as the character has bytes, so byte offsets stay.
                out.extend(std::iter::repeat_n(' ', c.len_utf8()));
            }
        }
        rest = &after[close..];
    }
    out.push_str(rest);
    out
}

/// Byte offset of the first `<tag ...>` in `t` whose `name` attribute is `name` (any, if None).
fn find_element(t: &str, tag: &str, name: Option<&str>) -> Option<usize> {
    let open = format!("<{tag}");
    let mut from = 0;
    while let Some(i) = t[from..].find(&open).map(|i| i + from) {
        from = i + open.len();
        let next = t[from..].chars().next();
        if !matches!(next, Some(c) if c.is_whitespace() || c == '/' || c == '>') {
            continue; // `<linkage` is not `<link`
        }
        let head_end = t[from..].find('>').map(|e| e + from).unwrap_or(t.len());
        match name {
            None => return Some(i),
            Some(n) if has_name(&t[from..head_end], n) => return Some(i),
            Some(_) => {}
        }
    }
    None
}

/// Whether an element's attribute text holds `name="n"` (or single quotes).
fn has_name(attrs: &str, n: &str) -> bool {
    [format!("name=\"{n}\""), format!("name='{n}'")].iter().any(|pat| {
        attrs.match_indices(pat.as_str()).any(|(i, _)| {
            // Not `xname="..."` or `link_name="..."`.
            i == 0 || attrs[..i].ends_with(|c: char| c.is_whitespace())
        })
    })
}

/// Byte offset just past the element starting at `start`: its `</tag>`, or its own `/>`.
fn element_end(t: &str, start: usize, tag: &str) -> usize {
    let head_end = t[start..].find('>').map(|e| e + start).unwrap_or(t.len());
    if t[..head_end].ends_with('/') {
        return head_end + 1;
    }
    let close = format!("</{tag}");
    t[head_end..]
        .find(&close)
        .map(|c| c + head_end + close.len())
        .unwrap_or(t.len())
}

pub(crate) fn line_col(t: &str, pos: usize) -> (usize, usize) {
    let before = &t[..pos];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map(|n| pos - n).unwrap_or(pos + 1);
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "<robot name=\"r\">\n  <!-- <joint name=\"a\"> -->\n  <link name=\"la\"/>\n  \
                        <joint name=\"a\" type=\"revolute\">\n    <parent link=\"la\"/>\n    \
                        <axis xyz=\"0 0 0\"/>\n  </joint>\n</robot>\n";

    #[test]
    fn finds_elements_by_name_and_skips_comments() {
        let src = Source::new(Path::new("x.urdf"), TEXT);
        assert_eq!(src.locate(&[("joint", Some("a"))]), Some((4, 3)));
        assert_eq!(src.locate(&[("joint", Some("a")), ("axis", None)]), Some((6, 5)));
        assert_eq!(src.locate(&[("link", Some("la"))]), Some((3, 3)));
        // A missing sub-element points at its parent; a missing element at nothing.
        assert_eq!(src.locate(&[("joint", Some("a")), ("limit", None)]), Some((4, 3)));
        assert_eq!(src.locate(&[("joint", Some("b"))]), None);
    }

    #[test]
    fn blanking_keeps_byte_offsets() {
        let raw = "<a><!-- é\n --><b/>";
        let blanked = blank_comments(raw);
        assert_eq!(blanked.len(), raw.len());
        assert_eq!(blanked.find("<b"), raw.find("<b"));
    }
}

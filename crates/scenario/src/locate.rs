//! Key paths and byte spans of a scenario document, both ways: which key an error's span lies in
//! (serde and syntax errors of the TOML parser carry a span but no key), and where a key, or
//! the nearest table that would hold it, is written (missing keys and cross-key rules have a key
//! but no span). Every error is then `file:line:col: key.path: reason`.

use std::ops::Range;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// The parsed document with the span of every key and value.
pub type Doc<'i> = Spanned<DeTable<'i>>;

/// Longest key or value echoed back in an error, in characters.
pub const ECHO_MAX: usize = 64;

/// `s` cut to `ECHO_MAX` characters, marked with "…" when cut.
pub fn cap(s: &str) -> String {
    match s.char_indices().nth(ECHO_MAX) {
        None => s.to_string(),
        Some((i, _)) => format!("{}…", &s[..i]),
    }
}

/// A reason with every backtick- or double-quote-delimited part (an echoed key or value) capped,
/// and the whole capped at a few lines' worth.
pub fn cap_reason(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len().min(1024));
    let mut rest = reason;
    while let Some(open) = rest.find(['`', '"']) {
        let q = rest[open..].chars().next().unwrap_or('"');
        out.push_str(&rest[..=open]);
        let after = &rest[open + 1..];
        let close = after.find(q).unwrap_or(after.len());
        out.push_str(&cap(&after[..close]));
        rest = &after[close..];
        if let Some(stripped) = rest.strip_prefix(q) {
            out.push(q);
            rest = stripped;
        }
    }
    out.push_str(rest);
    match out.char_indices().nth(16 * ECHO_MAX) {
        None => out,
        Some((i, _)) => format!("{}…", &out[..i]),
    }
}

/// One key of a path as written in a message: bare when TOML allows it bare, else quoted; capped.
fn segment(k: &str) -> String {
    let bare = !k.is_empty() && k.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if bare {
        cap(k)
    } else {
        format!("\"{}\"", cap(&k.escape_debug().to_string()))
    }
}

fn join(path: &[&str]) -> String {
    path.iter().map(|k| segment(k)).collect::<Vec<_>>().join(".")
}

fn contains(span: &Range<usize>, offset: usize) -> bool {
    span.contains(&offset) || (span.is_empty() && span.start == offset)
}

/// The key path of the innermost key or value whose span is `span` exactly or, failing that,
/// contains `span.start` (the smallest such span; the deeper key on a tie). Empty for the root.
pub fn key_at(doc: &Doc<'_>, span: &Range<usize>) -> String {
    let mut best: Option<(bool, usize, usize, Vec<&str>)> = None;
    let mut path = Vec::new();
    visit(doc.get_ref(), &mut path, &mut |p, s| {
        if !contains(s, span.start) && s != span {
            return;
        }
        // Rank: an exact match first, then the smallest span, then the deepest path.
        let rank = (s == span, usize::MAX - s.len(), p.len());
        if best.as_ref().is_none_or(|b| (b.0, b.1, b.2) < rank) {
            best = Some((rank.0, rank.1, rank.2, p.to_vec()));
        }
    });
    best.map_or(String::new(), |b| join(&b.3))
}

/// Calls `f(path, span)` for the key span and the value span of every entry of every table
/// (inline ones included).
fn visit<'a>(t: &'a DeTable<'_>, path: &mut Vec<&'a str>, f: &mut dyn FnMut(&[&'a str], &Range<usize>)) {
    for (k, v) in t.iter() {
        path.push(k.get_ref().as_ref());
        f(path, &k.span());
        f(path, &v.span());
        match v.get_ref() {
            DeValue::Table(inner) => visit(inner, path, f),
            DeValue::Array(items) => {
                for item in items.iter() {
                    if let DeValue::Table(inner) = item.get_ref() {
                        visit(inner, path, f);
                    }
                }
            }
            _ => {}
        }
        path.pop();
    }
}

/// Where a dotted key path is written: the value of the key if present, else the nearest table
/// on the path that is (its header or inline table), else the start of the document.
pub fn span_of(doc: &Doc<'_>, key: &str) -> Range<usize> {
    let mut table = doc.get_ref();
    let mut span = 0..0;
    for k in key.split('.') {
        let Some(v) = table.get(k) else { break };
        span = v.span();
        match v.get_ref() {
            DeValue::Table(inner) => table = inner,
            _ => break,
        }
    }
    span
}

/// For an error the parser reports before a document exists (syntax, duplicate keys, invalid
/// UTF-8): the key path at `offset` read from the text itself, as the last table header above
/// the offending line and the key that line assigns.
pub fn key_at_line(text: &str, offset: usize) -> String {
    let offset = floor_boundary(text, offset);
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].split('\n').next().unwrap_or("");
    let mut table: Vec<String> = Vec::new();
    for l in text[..line_start].lines() {
        if let Some(h) = header(l) {
            table = h;
        }
    }
    let t = line.trim_start();
    if t.starts_with('[') {
        return header(t)
            .or_else(|| header(&format!("{}]", strip_comment(t).trim_end())))
            .map_or(join_owned(&table), |h| join_owned(&h));
    }
    if let Some(eq) = t.find('=') {
        if let Some(k) = dotted(&t[..eq]) {
            table.extend(k);
        }
    }
    join_owned(&table)
}

fn join_owned(path: &[String]) -> String {
    join(&path.iter().map(String::as_str).collect::<Vec<_>>())
}

fn strip_comment(l: &str) -> &str {
    // A '#' inside a quoted key is rare enough in a header to be ignored here.
    l.split('#').next().unwrap_or("")
}

/// The key path of a `[table]` or `[[array]]` header line, if `l` is one.
fn header(l: &str) -> Option<Vec<String>> {
    let t = strip_comment(l).trim();
    let inner = t.strip_prefix("[[").and_then(|s| s.strip_suffix("]]"));
    let inner = inner.or_else(|| t.strip_prefix('[').and_then(|s| s.strip_suffix(']')))?;
    dotted(inner)
}

/// A dotted key (`a.b`, `"a b".c`), or `None` if `s` is not one (e.g. an array's row).
fn dotted(s: &str) -> Option<Vec<String>> {
    let mut keys = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        let (key, after) = if let Some(q) = rest.strip_prefix('"').or_else(|| rest.strip_prefix('\'')) {
            let quote = rest.as_bytes()[0] as char;
            let end = q.find(quote)?;
            (q[..end].to_string(), &q[end + 1..])
        } else {
            let end = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
                .unwrap_or(rest.len());
            if end == 0 {
                return None;
            }
            (rest[..end].to_string(), &rest[end..])
        };
        keys.push(key);
        let after = after.trim_start();
        rest = match after.strip_prefix('.') {
            Some(r) => r.trim_start(),
            None if after.is_empty() => after,
            None => return None,
        };
    }
    (!keys.is_empty()).then_some(keys)
}

/// The largest char boundary of `text` at or below `offset`.
pub fn floor_boundary(text: &str, offset: usize) -> usize {
    let mut o = offset.min(text.len());
    while !text.is_char_boundary(o) {
        o -= 1;
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n[run]\nrate_hz = 1000\n[controller]\nkd = { a = 1 }\n\
                        theta = { m1 = 0.0, m2 = [1, 2] }\n[x.\"y z\"]\nw = 1\n";

    fn doc() -> Doc<'static> {
        DeTable::parse(TEXT).unwrap()
    }

    fn at(needle: &str) -> Range<usize> {
        let i = TEXT.find(needle).unwrap();
        i..i + needle.len()
    }

    #[test]
    fn a_span_maps_to_the_innermost_key() {
        let d = doc();
        assert_eq!(key_at(&d, &at("1000")), "run.rate_hz");
        assert_eq!(key_at(&d, &at("rate_hz")), "run.rate_hz");
        assert_eq!(key_at(&d, &at("{ a = 1 }")), "controller.kd");
        let a = at("a = 1").start;
        assert_eq!(key_at(&d, &(a..a + 1)), "controller.kd.a");
        assert_eq!(key_at(&d, &at("[1, 2]")), "controller.theta.m2");
        assert_eq!(key_at(&d, &at("[controller]")), "controller");
        assert_eq!(key_at(&d, &at("w = 1")), "x.\"y z\".w");
    }

    #[test]
    fn a_key_maps_to_its_value_or_the_nearest_table() {
        let d = doc();
        assert_eq!(span_of(&d, "run.rate_hz"), at("1000"));
        assert_eq!(span_of(&d, "controller.gamma"), at("[controller]"));
        assert_eq!(span_of(&d, "controller.theta.m3"), at("{ m1 = 0.0, m2 = [1, 2] }"));
        assert_eq!(span_of(&d, "trajectory.kind"), 0..0);
    }

    #[test]
    fn a_line_maps_to_its_header_and_key() {
        let t = "a = 1\n[run]\nrate_hz = 1\nrate_hz = 2\n[plant\n[ \"q r\" . s ]  # c\n\"k.1\" . v = 3\n  [1, 2],\n";
        let off = |n: &str| t.find(n).unwrap();
        assert_eq!(key_at_line(t, off("a = 1")), "a");
        assert_eq!(key_at_line(t, off("rate_hz = 2") + 3), "run.rate_hz");
        assert_eq!(key_at_line(t, off("[plant") + 6), "plant");
        assert_eq!(key_at_line(t, off("\"k.1\"")), "\"q r\".s.\"k.1\".v");
        // A row of a multi-line array is no header: the table above it is kept.
        assert_eq!(key_at_line(t, off("[1, 2]")), "\"q r\".s");
    }

    #[test]
    fn echoes_are_capped() {
        let long = "k".repeat(1 << 20);
        let c = cap(&long);
        assert_eq!(c.chars().count(), ECHO_MAX + 1);
        assert!(c.ends_with('…'));
        let r = cap_reason(&format!("unknown field `{long}`, expected `name`; got \"{long}\""));
        assert!(r.len() < 400, "{}", r.len());
        assert!(r.contains("expected `name`; got \"kkk"), "{r}");
        assert!(r.ends_with("…\""), "{r}");
        assert_eq!(cap_reason("plain `a` \"b\" `unclosed"), "plain `a` \"b\" `unclosed");
        assert_eq!(segment(&long).chars().count(), ECHO_MAX + 1);
    }
}

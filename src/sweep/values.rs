//! The VALUES of one `--vary KEY=VALUES`: a list `a,b,c` (TOML values: numbers, arrays such as
//! `[10,10]`, strings; a bare word is a string), a linear range `start:stop:count` (both ends
//! included) or a geometric one `start:stop:count:log`.

use toml::Value;

/// How the values of one key were given (a geometric range is plotted on a log axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spacing {
    List,
    Linear,
    Geometric,
}

/// One `--vary` argument, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// The argument as written (error messages name it).
    pub arg: String,
    /// The key as written (`controller.kd`).
    pub key: String,
    /// The key's path of table names (quoted segments keep their dots).
    pub path: Vec<String>,
    pub values: Vec<Value>,
    pub spacing: Spacing,
}

/// Most values one range may produce (a typo such as `1:10:1000000` is refused, not run).
pub const MAX_COUNT: usize = 10_000;

/// Parse `KEY=VALUES`.
pub fn parse_vary(arg: &str) -> Result<Vary, String> {
    let at = arg
        .find('=')
        .ok_or_else(|| format!("--vary {arg:?}: expected KEY=VALUES"))?;
    let (key, spec) = (arg[..at].trim(), arg[at + 1..].trim());
    let path = key_path(key).map_err(|e| format!("--vary {arg:?}: key {key:?}: {e}"))?;
    let (values, spacing) = parse_values(spec).map_err(|e| format!("--vary {arg:?}: values {spec:?}: {e}"))?;
    Ok(Vary {
        arg: arg.to_string(),
        key: key.to_string(),
        path,
        values,
        spacing,
    })
}

/// The table path of a dotted TOML key, read by the TOML parser itself (so `a."b.c"` is two
/// segments).
pub fn key_path(key: &str) -> Result<Vec<String>, String> {
    if key.is_empty() {
        return Err("empty key".into());
    }
    let doc: toml::Table = format!("{key} = 0")
        .parse()
        .map_err(|_| "not a TOML key (dotted names; quote a segment that has a dot)".to_string())?;
    let mut path = Vec::new();
    let mut t = &doc;
    loop {
        let (k, v) = t.iter().next().expect("one key per level");
        path.push(k.clone());
        match v {
            Value::Table(inner) => t = inner,
            _ => return Ok(path),
        }
    }
}

/// Parse VALUES: a range if it has the range form, else a list.
pub fn parse_values(spec: &str) -> Result<(Vec<Value>, Spacing), String> {
    if spec.is_empty() {
        return Err("no values".into());
    }
    let parts: Vec<&str> = spec.split(':').collect();
    if (3..=4).contains(&parts.len()) && !spec.contains(['[', ',', '"', '\'']) {
        return range(&parts).map(|(v, log)| (v, if log { Spacing::Geometric } else { Spacing::Linear }));
    }
    let values = split_top(spec)?
        .into_iter()
        .map(|item| item_value(item.trim()))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((values, Spacing::List))
}

/// `start:stop:count[:log]`; true when geometric.
fn range(parts: &[&str]) -> Result<(Vec<Value>, bool), String> {
    let log = match parts.get(3) {
        None => false,
        Some(&"log") => true,
        Some(other) => return Err(format!("the 4th field of a range is `log`, got {other:?}")),
    };
    let num = |s: &str, what: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("range {what} {s:?} is not a finite number"))
    };
    let (a, b) = (num(parts[0], "start")?, num(parts[1], "stop")?);
    let count: usize = parts[2]
        .trim()
        .parse()
        .map_err(|_| format!("range count {:?} is not a whole number", parts[2]))?;
    if !(2..=MAX_COUNT).contains(&count) {
        return Err(format!(
            "range count must be 2..={MAX_COUNT}, got {count} (one value: write it alone)"
        ));
    }
    if log && !(a > 0.0 && b > 0.0) {
        return Err(format!("a geometric range needs start and stop > 0, got {a} and {b}"));
    }
    let at = |k: usize| {
        let f = k as f64 / (count - 1) as f64;
        match (k, log) {
            // The ends exactly as written.
            (0, _) => a,
            (k, _) if k == count - 1 => b,
            (_, true) => a * (b / a).powf(f),
            (_, false) => a + (b - a) * f,
        }
    };
    // To 15 significant digits: 2.3 + 2.3 * 0.5 is 3.45, not 3.4499999999999997 (the values
    // are written into scenarios and tables as text).
    let round = |x: f64| format!("{x:.14e}").parse::<f64>().unwrap_or(x);
    let xs: Vec<f64> = (0..count).map(|k| round(at(k))).collect();
    // Integers written as integers stay integers when every value is one (a seed, substeps).
    let integral = parts[..2].iter().all(|p| p.trim().parse::<i64>().is_ok())
        && xs.iter().all(|x| x.fract() == 0.0 && x.abs() < 9e15);
    let values = xs
        .into_iter()
        .map(|x| {
            if integral {
                Value::Integer(x as i64)
            } else {
                Value::Float(x)
            }
        })
        .collect();
    Ok((values, log))
}

/// Split at the commas outside brackets and quotes.
fn split_top(spec: &str) -> Result<Vec<&str>, String> {
    let (mut depth, mut quote, mut start, mut out) = (0i32, None::<char>, 0, Vec::new());
    for (i, c) in spec.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(&spec[start..i]);
                start = i + 1;
            }
            _ => {}
        }
        if depth < 0 {
            return Err("unbalanced brackets".into());
        }
    }
    if depth != 0 || quote.is_some() {
        return Err("unbalanced brackets or quotes".into());
    }
    out.push(&spec[start..]);
    if out.iter().any(|s| s.trim().is_empty()) {
        return Err("an empty item in the list".into());
    }
    Ok(out)
}

/// One list item: a TOML value, or a bare word as a string (`law=pd_gravity,slotine_li`).
fn item_value(item: &str) -> Result<Value, String> {
    if let Ok(mut t) = format!("v = {item}").parse::<toml::Table>() {
        if t.len() == 1 {
            if let Some(v) = t.remove("v") {
                return Ok(v);
            }
        }
    }
    if item
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
    {
        return Ok(Value::String(item.to_string()));
    }
    Err(format!("{item:?} is not a TOML value"))
}

/// A value as the tables and file names show it: TOML's own inline form, strings unquoted.
pub fn show(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(f) => short_float(*f),
        Value::Array(a) => format!("[{}]", a.iter().map(show).collect::<Vec<_>>().join(",")),
        other => other.to_string(),
    }
}

/// The shortest text that reads back as `f` (Rust's `{}` of f64 is that).
fn short_float(f: f64) -> String {
    format!("{f}")
}

/// The number a figure plots a value at: the value, an array's first element, else none.
pub fn abscissa(v: &Value) -> Option<f64> {
    match v {
        Value::Integer(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        Value::Array(a) => a.first().and_then(abscissa),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floats(v: &[Value]) -> Vec<f64> {
        v.iter().map(|v| abscissa(v).unwrap()).collect()
    }

    #[test]
    fn a_list_keeps_the_toml_types_and_splits_outside_brackets_only() {
        let (v, s) = parse_values("10,20.5,[1,2],\"a,b\",slotine_li").unwrap();
        assert_eq!(s, Spacing::List);
        assert_eq!(v[0], Value::Integer(10));
        assert_eq!(v[1], Value::Float(20.5));
        assert_eq!(v[2], Value::Array(vec![Value::Integer(1), Value::Integer(2)]));
        assert_eq!(v[3], Value::String("a,b".into()));
        assert_eq!(v[4], Value::String("slotine_li".into()));
        let (v, _) = parse_values("[10,10],[20,20]").unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(show(&v[1]), "[20,20]");
    }

    #[test]
    fn a_linear_range_includes_both_ends() {
        let (v, s) = parse_values("0.5:2.5:5").unwrap();
        assert_eq!(s, Spacing::Linear);
        assert_eq!(floats(&v), vec![0.5, 1.0, 1.5, 2.0, 2.5]);
        // Whole numbers written as integers stay integers (seed, substeps).
        let (v, _) = parse_values("1:5:5").unwrap();
        assert_eq!(v, (1..=5).map(Value::Integer).collect::<Vec<_>>());
        let (v, _) = parse_values("1:2:3").unwrap();
        assert_eq!(v[1], Value::Float(1.5));
        // No binary rounding residue in the values written out.
        let (v, _) = parse_values("2.3:4.6:5").unwrap();
        assert_eq!(show(&v[2]), "3.45");
    }

    #[test]
    fn a_geometric_range_has_a_constant_ratio_and_exact_ends() {
        let (v, s) = parse_values("1:1000:4:log").unwrap();
        assert_eq!(s, Spacing::Geometric);
        let x = floats(&v);
        assert_eq!((x[0], x[3]), (1.0, 1000.0));
        for (got, want) in x.iter().zip([1.0, 10.0, 100.0, 1000.0]) {
            assert!((got - want).abs() < 1e-9 * want, "{x:?}");
        }
    }

    #[test]
    fn bad_values_are_refused_with_the_reason() {
        for (spec, why) in [
            ("1:10:1", "count must be"),
            ("0:10:3:log", "> 0"),
            ("1:10:3:lin", "4th field"),
            ("a:10:3", "not a finite number"),
            ("1:10:x", "whole number"),
            ("[1,2", "unbalanced"),
            ("1,,2", "empty item"),
            ("", "no values"),
            ("1:10:100000", "count must be"),
        ] {
            let e = parse_values(spec).unwrap_err();
            assert!(e.contains(why), "{spec}: {e}");
        }
    }

    #[test]
    fn keys_split_at_dots_outside_quotes() {
        assert_eq!(key_path("controller.kd").unwrap(), vec!["controller", "kd"]);
        assert_eq!(
            key_path("plant.theta.\"panda_link7.m\"").unwrap(),
            vec!["plant", "theta", "panda_link7.m"]
        );
        assert!(key_path("a..b").is_err());
        assert!(key_path("").is_err());
        let v = parse_vary("controller.kd=10,20").unwrap();
        assert_eq!((v.key.as_str(), v.values.len()), ("controller.kd", 2));
        assert!(parse_vary("controller.kd").unwrap_err().contains("KEY=VALUES"));
        let e = parse_vary("controller.kd=1:2:0").unwrap_err();
        assert!(e.contains("controller.kd=1:2:0") && e.contains("count"), "{e}");
    }
}

//! CSV trajectory tables: rows of t, q_d (N), q'_d (N), q''_d (N); an optional header line;
//! strictly increasing t.

use std::path::Path;

/// (t, q_d, q'_d, q''_d)
pub type Row = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

/// Read a table for `n` joints; the error names the file, line and what is wrong.
pub fn read(path: &Path, n: usize) -> Result<Vec<Row>, String> {
    let bytes = crate::read::read_capped(path).map_err(|e| match e {
        crate::read::ReadError::Io(e) => format!("cannot read {}: {e}", path.display()),
        too_large => format!("{}: {too_large}", path.display()),
    })?;
    let text = String::from_utf8(bytes).map_err(|e| format!("{}: not UTF-8 text: {e}", path.display()))?;
    let mut rows: Vec<Row> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
        let Ok(v) = parsed else {
            if rows.is_empty() && i == 0 {
                continue; // header
            }
            return Err(format!("{}:{}: not a row of numbers: {line:?}", path.display(), i + 1));
        };
        if v.len() != 1 + 3 * n {
            return Err(format!(
                "{}:{}: expected {} columns (t, {n} x q_d, {n} x q'_d, {n} x q''_d), got {}",
                path.display(),
                i + 1,
                1 + 3 * n,
                v.len()
            ));
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(format!("{}:{}: non-finite value {bad}", path.display(), i + 1));
        }
        if rows.last().is_some_and(|r| r.0 >= v[0]) {
            return Err(format!("{}:{}: t = {} does not increase", path.display(), i + 1, v[0]));
        }
        rows.push((
            v[0],
            v[1..1 + n].to_vec(),
            v[1 + n..1 + 2 * n].to_vec(),
            v[1 + 2 * n..].to_vec(),
        ));
    }
    if rows.len() < 2 {
        return Err(format!("{}: needs at least two rows", path.display()));
    }
    Ok(rows)
}

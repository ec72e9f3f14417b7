//! The grid of a sweep: every combination of the `--vary` values (the cartesian product, the
//! last key varying fastest), each run with every seed, each as the effective scenario text and
//! the scenario the loader made of it. Built and validated in full before anything runs.

use super::keys;
use super::values::{show, Vary};
use scenario::{ConfigError, Scenario};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// One grid point: a value per varied key.
#[derive(Debug, Clone)]
pub struct Point {
    /// `p000`, `p001`, ...: the run directories' names.
    pub id: String,
    pub values: Vec<Value>,
}

/// One run: a point with one seed.
pub struct Job {
    pub point: usize,
    /// The seed this run used (the seed key's value, or the scenario's own seed).
    pub seed: i64,
    /// `runs/<point>/seed-<seed>` under the output directory.
    pub dir: PathBuf,
    /// The effective scenario text (kept as scenario.toml beside the summary).
    pub text: String,
    pub scenario: Scenario,
}

/// The seeds of a Monte Carlo sweep.
pub struct Seeds {
    pub key: Vec<String>,
    pub key_text: String,
    pub values: Vec<i64>,
}

pub struct Grid {
    pub points: Vec<Point>,
    pub jobs: Vec<Job>,
    /// Whether the plant description had to be written into the scenario to reach its keys.
    pub inlined: Option<PathBuf>,
}

/// What a scenario file's loader said, without the line and column (of the generated text, not
/// the file): the key and reason, and the file when it is another (a description, a URDF).
fn reason(e: &ConfigError, file: &Path) -> String {
    let at = if e.file != file && !e.file.as_os_str().is_empty() {
        format!("{}: ", e.file.display())
    } else {
        String::new()
    };
    if e.key.is_empty() {
        format!("{at}{}", e.reason)
    } else {
        format!("{at}{}: {}", e.key, e.reason)
    }
}

/// The `k`-th combination of `sizes` (row-major: the last index fastest).
fn combination(mut k: usize, sizes: &[usize]) -> Vec<usize> {
    let mut idx = vec![0; sizes.len()];
    for (i, n) in sizes.iter().enumerate().rev() {
        idx[i] = k % n;
        k /= n;
    }
    idx
}

/// Build and validate every run of the sweep of `file` (its TOML `text`). An error is bad
/// input: it names the `--vary` argument, key and value, and the loader's reason.
pub fn build(
    file: &Path,
    text: &str,
    varies: &[Vary],
    seeds: Option<&Seeds>,
    duration: Option<f64>,
    out: &Path,
) -> Result<Grid, String> {
    let mut base: Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("{}: {}", file.display(), e.message().trim()))?;
    // The file itself must load (its errors are located in it, line and column).
    scenario::parse(file, text).map_err(|e| e.to_string())?;
    for (i, v) in varies.iter().enumerate() {
        if let Some(w) = varies[..i].iter().find(|w| w.path == v.path) {
            return Err(format!(
                "--vary {:?} and --vary {:?} set the same key {}",
                w.arg, v.arg, v.key
            ));
        }
        if let Some(s) = seeds.filter(|s| s.key == v.path) {
            return Err(format!(
                "--vary {:?} sets the seed key {}, which --seeds sets too (use one or the other)",
                v.arg, s.key_text
            ));
        }
    }
    if let Some(d) = duration {
        keys::set(&mut base, &["run".into(), "duration_s".into()], Value::Float(d))?;
    }
    let plant_keys = varies
        .iter()
        .map(|v| v.path.as_slice())
        .chain(seeds.map(|s| s.key.as_slice()));
    let mut inlined = None;
    if plant_keys.into_iter().any(keys::is_plant_key) {
        if let Some(desc) = keys::description(&base) {
            let p = keys::inline_description(&mut base, file, &desc).map_err(|e| {
                format!(
                    "{}: cannot write plant.description {desc:?} into the sweep's scenario: {e}",
                    file.display()
                )
            })?;
            inlined = Some(p);
        }
    }
    let load = |doc: &Table| -> Result<(String, Scenario), String> {
        let text = toml::to_string(doc).map_err(|e| format!("cannot write the scenario as TOML: {e}"))?;
        let s = scenario::parse(file, &text).map_err(|e| reason(&e, file))?;
        Ok((text, s))
    };
    // Each value alone first: an error then names exactly one argument.
    for v in varies {
        for value in &v.values {
            let mut doc = base.clone();
            let at = |e: String| format!("--vary {:?}: {} = {}: {e}", v.arg, v.key, show(value));
            keys::set(&mut doc, &v.path, value.clone()).map_err(at)?;
            load(&doc).map_err(at)?;
        }
    }
    let sizes: Vec<usize> = varies.iter().map(|v| v.values.len()).collect();
    let count: usize = sizes.iter().product();
    let width = (count.max(1) - 1).to_string().len().max(3);
    let seed_values: Vec<Option<i64>> = match seeds {
        Some(s) => s.values.iter().copied().map(Some).collect(),
        None => vec![None],
    };
    let (mut points, mut jobs) = (Vec::with_capacity(count), Vec::new());
    for k in 0..count {
        let idx = combination(k, &sizes);
        let values: Vec<Value> = idx.iter().zip(varies).map(|(i, v)| v.values[*i].clone()).collect();
        let id = format!("p{k:0width$}");
        let assignment = || {
            varies
                .iter()
                .zip(&values)
                .map(|(v, x)| format!("{} = {}", v.key, show(x)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut doc = base.clone();
        for (v, x) in varies.iter().zip(&values) {
            keys::set(&mut doc, &v.path, x.clone())?;
        }
        for seed in &seed_values {
            let mut doc = doc.clone();
            if let (Some(s), Some(seed)) = (seeds, seed) {
                keys::set(&mut doc, &s.key, Value::Integer(*seed))
                    .map_err(|e| format!("--seed-key {}: {e}", s.key_text))?;
            }
            let (text, scenario) = load(&doc).map_err(|e| match (seeds, seed) {
                (Some(s), Some(seed)) => format!("grid point {id} ({}), {} = {seed}: {e}", assignment(), s.key_text),
                _ => format!("grid point {id} ({}): {e}", assignment()),
            })?;
            let seed = seed.unwrap_or(scenario.conditions.seed as i64);
            jobs.push(Job {
                point: k,
                seed,
                dir: out.join("runs").join(&id).join(format!("seed-{seed}")),
                text,
                scenario,
            });
        }
        points.push(Point { id, values });
    }
    Ok(Grid { points, jobs, inlined })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combinations_run_the_last_key_fastest() {
        let all: Vec<Vec<usize>> = (0..6).map(|k| combination(k, &[2, 3])).collect();
        assert_eq!(
            all,
            vec![vec![0, 0], vec![0, 1], vec![0, 2], vec![1, 0], vec![1, 1], vec![1, 2]]
        );
        assert_eq!(combination(0, &[]), Vec::<usize>::new());
    }
}

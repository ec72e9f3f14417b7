//! A sweep's report in its output directory: sweep.csv (one row per run), sweep.json (the
//! same, with the grid and the spread per point), sweep.md (the table per grid point with the
//! spread over seeds, the best point per metric, the figures) and one figure per varied key.
//! Runs that faulted or could not run count as failed: they are listed, and left out of the
//! spread, the best points and the figures.

use super::exec::Outcome;
use super::grid::{Grid, Job, Seeds};
use super::metrics::{Metric, Metrics, Spread};
use super::plot;
use super::values::{abscissa, show, Spacing, Vary};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Everything the report is made of.
pub struct Input<'a> {
    pub file: &'a Path,
    pub name: &'a str,
    pub command: String,
    pub varies: &'a [Vary],
    pub seeds: Option<&'a Seeds>,
    pub grid: &'a Grid,
    pub outcomes: &'a [Outcome],
    pub wall_s: f64,
    pub jobs: usize,
}

/// A run's metrics (against the truth at its end).
fn metrics(job: &Job, s: &records::Summary) -> Metrics {
    Metrics::of(s, super::metrics::final_truth(&job.scenario).as_deref())
}

/// A run's metrics, when it ran to its end without a fault.
fn ok(job: &Job, o: &Outcome) -> Option<Metrics> {
    match o {
        Outcome::Ran(s) if s.fault.is_none() => Some(metrics(job, s)),
        _ => None,
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it must be (an array value has commas).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn file_key(key: &str) -> String {
    key.chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' })
        .collect()
}

/// The spread of `metric` over the runs of each point, in point order.
fn spreads(inp: &Input, metric: Metric) -> Vec<Option<Spread>> {
    let mut per: Vec<Vec<f64>> = vec![Vec::new(); inp.grid.points.len()];
    for (job, o) in inp.grid.jobs.iter().zip(inp.outcomes) {
        if let Some(m) = ok(job, o) {
            per[job.point].push(metric.of(&m));
        }
    }
    per.into_iter().map(Spread::of).collect()
}

/// Failed (faulted or not run) runs per point.
fn failures(inp: &Input) -> Vec<usize> {
    let mut f = vec![0; inp.grid.points.len()];
    for (job, o) in inp.grid.jobs.iter().zip(inp.outcomes) {
        if o.faulted() {
            f[job.point] += 1;
        }
    }
    f
}

/// The point with the lowest mean of `metric` among those with no failed run.
fn best(inp: &Input, metric: Metric) -> Option<(usize, Spread)> {
    let failed = failures(inp);
    spreads(inp, metric)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| failed[*k] == 0)
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .min_by(|a, b| a.1.mean.total_cmp(&b.1.mean))
}

pub fn csv(inp: &Input) -> String {
    let n = inp
        .outcomes
        .iter()
        .filter_map(|o| match o {
            Outcome::Ran(s) => Some(s.tracking.tail_max_abs_rad.len()),
            Outcome::Failed(_) => None,
        })
        .max()
        .unwrap_or(0);
    let mut head: Vec<String> = vec!["point".into(), "seed".into()];
    head.extend(inp.varies.iter().map(|v| v.key.clone()));
    for m in ["tail_max", "rms", "tau_peak"] {
        head.extend((1..=n).map(|j| format!("{m}_{j}")));
        head.push(m.into());
    }
    head.extend(["estimate_error", "ticks", "ended_by", "fault", "error"].map(String::from));
    let mut out = head.iter().map(|h| field(h)).collect::<Vec<_>>().join(",") + "\n";
    for (job, o) in inp.grid.jobs.iter().zip(inp.outcomes) {
        let point = &inp.grid.points[job.point];
        let mut row: Vec<String> = vec![point.id.clone(), job.seed.to_string()];
        row.extend(point.values.iter().map(show));
        match o {
            Outcome::Ran(s) => {
                let m = metrics(job, s);
                for (per, all) in [
                    (&m.tail_max, m.tail_max_all),
                    (&m.rms, m.rms_all),
                    (&m.tau_peak, m.tau_peak_all),
                ] {
                    row.extend((0..n).map(|j| per.get(j).map_or(String::new(), |x| num(*x))));
                    row.push(num(all));
                }
                row.extend([
                    num(m.estimate_error),
                    m.ticks.to_string(),
                    m.ended_by.clone(),
                    m.fault.clone().unwrap_or_default(),
                    String::new(),
                ]);
            }
            Outcome::Failed(e) => {
                row.extend((0..3 * (n + 1) + 4).map(|_| String::new()));
                row.push(e.clone());
            }
        }
        out += &(row.iter().map(|f| field(f)).collect::<Vec<_>>().join(",") + "\n");
    }
    out
}

pub fn json(inp: &Input) -> serde_json::Value {
    use serde_json::json;
    let values = |vals: &[toml::Value]| -> serde_json::Map<String, serde_json::Value> {
        inp.varies
            .iter()
            .zip(vals)
            .map(|(v, x)| {
                (
                    v.key.clone(),
                    serde_json::to_value(x).unwrap_or(serde_json::Value::Null),
                )
            })
            .collect()
    };
    let runs: Vec<serde_json::Value> = inp
        .grid
        .jobs
        .iter()
        .zip(inp.outcomes)
        .map(|(job, o)| {
            let point = &inp.grid.points[job.point];
            let (metrics, error) = match o {
                Outcome::Ran(s) => (serde_json::to_value(metrics(job, s)).ok(), None),
                Outcome::Failed(e) => (None, Some(e.clone())),
            };
            json!({
                "point": point.id, "seed": job.seed, "values": values(&point.values),
                "dir": job.dir.display().to_string(), "metrics": metrics, "error": error,
            })
        })
        .collect();
    let failed = failures(inp);
    let per_metric: Vec<(Metric, Vec<Option<Spread>>)> = Metric::ALL.iter().map(|m| (*m, spreads(inp, *m))).collect();
    let points: Vec<serde_json::Value> = inp
        .grid
        .points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let spread: serde_json::Map<String, serde_json::Value> = per_metric
                .iter()
                .map(|(m, s)| (m.column().to_string(), serde_json::to_value(s[k]).unwrap_or_default()))
                .collect();
            json!({ "id": p.id, "values": values(&p.values), "failed": failed[k], "spread": spread })
        })
        .collect();
    let best: serde_json::Map<String, serde_json::Value> = Metric::ALL
        .iter()
        .filter_map(|m| best(inp, *m).map(|(k, _)| (m.column().to_string(), json!(inp.grid.points[k].id))))
        .collect();
    json!({
        "scenario": inp.name,
        "file": inp.file.display().to_string(),
        "command": inp.command,
        "varied": inp.varies.iter().map(|v| json!({
            "key": v.key, "values": v.values, "spacing": format!("{:?}", v.spacing).to_lowercase(),
        })).collect::<Vec<_>>(),
        "seeds": inp.seeds.map(|s| json!({ "key": s.key_text, "values": s.values })),
        "wall_time_s": inp.wall_s,
        "points": points,
        "best": best,
        "runs": runs,
    })
}

/// A metric's value in a table.
fn cell(metric: Metric, x: f64) -> String {
    match metric {
        Metric::TauPeak => format!("{x:.1}"),
        _ => format!("{x:.3e}"),
    }
}

fn spread_cell(metric: Metric, s: Option<Spread>) -> String {
    match s {
        None => "—".into(),
        Some(s) if s.n == 1 || s.min == s.max => cell(metric, s.mean),
        Some(s) => format!(
            "{} [{}, {}]",
            cell(metric, s.mean),
            cell(metric, s.min),
            cell(metric, s.max)
        ),
    }
}

/// The metrics any run has a value of (the estimate error only where the truth is known).
fn shown_metrics(inp: &Input) -> Vec<Metric> {
    Metric::ALL
        .into_iter()
        .filter(|m| spreads(inp, *m).iter().any(Option::is_some))
        .collect()
}

pub fn markdown(inp: &Input, figures: &[PathBuf]) -> String {
    let mut s = String::new();
    let total = inp.outcomes.len();
    let failed: usize = failures(inp).iter().sum();
    let _ = writeln!(s, "# Sweep of {}\n", inp.name);
    let _ = writeln!(s, "`{}`\n", inp.command);
    let _ = writeln!(
        s,
        "Scenario `{}`; {} grid points x {} seeds = {total} runs on {} threads in {:.1} s wall; {} ok, {failed} failed.\n",
        inp.file.display(),
        inp.grid.points.len(),
        inp.seeds.map_or(1, |s| s.values.len()),
        inp.jobs,
        inp.wall_s,
        total - failed,
    );
    for v in inp.varies {
        let how = match v.spacing {
            Spacing::List => "list",
            Spacing::Linear => "linear range",
            Spacing::Geometric => "geometric range",
        };
        let vals: Vec<String> = v.values.iter().map(show).collect();
        let _ = writeln!(s, "- `{}`: {} ({how})", v.key, vals.join(", "));
    }
    if let Some(seeds) = inp.seeds {
        let _ = writeln!(
            s,
            "- seeds: `{}` = {}..={} (measurement noise and noise disturbances are drawn from it)",
            seeds.key_text,
            seeds.values.first().unwrap_or(&0),
            seeds.values.last().unwrap_or(&0)
        );
    }
    if let Some(p) = &inp.grid.inlined {
        let _ = writeln!(
            s,
            "- the plant description {} is written into each run's scenario.toml (its keys are varied)",
            p.display()
        );
    }
    let metrics = shown_metrics(inp);
    let _ = writeln!(
        s,
        "\nPer grid point, over its runs that ended without a fault: the mean, and [min, max] over the seeds. Tail = the last 20 % of the run; every error is the largest over the joints (RMS: over the joints' RMS).\n"
    );
    let mut head: Vec<String> = vec!["point".into()];
    head.extend(inp.varies.iter().map(|v| format!("`{}`", v.key)));
    head.push("runs".into());
    head.push("failed".into());
    // A bar in a heading would end its cell.
    head.extend(metrics.iter().map(|m| m.label().replace('|', "\\|")));
    let _ = writeln!(s, "| {} |", head.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
    let all: Vec<Vec<Option<Spread>>> = metrics.iter().map(|m| spreads(inp, *m)).collect();
    let fails = failures(inp);
    let runs_per = inp.seeds.map_or(1, |s| s.values.len());
    for (k, p) in inp.grid.points.iter().enumerate() {
        let mut row: Vec<String> = vec![p.id.clone()];
        row.extend(p.values.iter().map(show));
        row.push(runs_per.to_string());
        row.push(fails[k].to_string());
        row.extend(metrics.iter().zip(&all).map(|(m, sp)| spread_cell(*m, sp[k])));
        let _ = writeln!(s, "| {} |", row.join(" | "));
    }
    let _ = writeln!(
        s,
        "\n## Best point per metric (lowest mean, among points with no failed run)\n"
    );
    for m in &metrics {
        match best(inp, *m) {
            Some((k, sp)) => {
                let p = &inp.grid.points[k];
                let vals: Vec<String> = inp
                    .varies
                    .iter()
                    .zip(&p.values)
                    .map(|(v, x)| format!("{} = {}", v.key, show(x)))
                    .collect();
                let _ = writeln!(
                    s,
                    "- {}: {} ({}): {}",
                    m.label().replace('|', "\\|"),
                    p.id,
                    vals.join(", "),
                    spread_cell(*m, Some(sp))
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "- {}: none (every point has a failed run)",
                    m.label().replace('|', "\\|")
                );
            }
        }
    }
    if failed > 0 {
        let _ = writeln!(s, "\n## Failed runs\n");
        for (job, o) in inp.grid.jobs.iter().zip(inp.outcomes) {
            let why = match o {
                Outcome::Ran(r) => r.fault.as_ref().map(|f| format!("fault: {f}")),
                Outcome::Failed(e) => Some(format!("could not run: {e}")),
            };
            if let Some(why) = why {
                let _ = writeln!(s, "- {} seed {}: {why}", inp.grid.points[job.point].id, job.seed);
            }
        }
    }
    if !figures.is_empty() {
        let _ = writeln!(
            s,
            "\n## Figures\n\nEach metric against each varied key: one line per combination of the other keys' values (when there are at most {MAX_SERIES}; beyond, one line over all of them), through the mean; the error bars span min to max over the seeds (and the other keys, when they are pooled). An array value is plotted at its first element; a geometric range on a log axis.\n"
        );
        for f in figures {
            let name = f
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned());
            let _ = writeln!(s, "![{name}]({name})\n");
        }
    }
    s
}

/// Most lines in a figure; more combinations of the other keys are pooled into one.
pub const MAX_SERIES: usize = 8;

/// The figure of every metric against varied key `i`.
pub fn figure(inp: &Input, i: usize) -> String {
    let key = &inp.varies[i];
    let numeric = key.values.iter().all(|v| abscissa(v).is_some());
    let x_of = |k: usize| {
        if numeric {
            abscissa(&key.values[k]).unwrap_or(f64::NAN)
        } else {
            k as f64
        }
    };
    let value_index = |job: &Job| {
        let v = &inp.grid.points[job.point].values[i];
        key.values.iter().position(|w| w == v).unwrap_or(0)
    };
    let others: Vec<usize> = (0..inp.varies.len()).filter(|j| *j != i).collect();
    let combos: usize = others.iter().map(|j| inp.varies[*j].values.len()).product();
    let pooled = combos > MAX_SERIES;
    // Series key: the other keys' values (empty when pooled or none).
    let series_of = |job: &Job| -> String {
        if pooled {
            return String::new();
        }
        let p = &inp.grid.points[job.point];
        others
            .iter()
            .map(|j| format!("{}={}", inp.varies[*j].key, show(&p.values[*j])))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut panels = Vec::new();
    for metric in shown_metrics(inp) {
        // series label -> value index -> values
        let mut groups: BTreeMap<String, BTreeMap<usize, Vec<f64>>> = BTreeMap::new();
        for (job, o) in inp.grid.jobs.iter().zip(inp.outcomes) {
            if let Some(m) = ok(job, o) {
                groups
                    .entry(series_of(job))
                    .or_default()
                    .entry(value_index(job))
                    .or_default()
                    .push(metric.of(&m));
            }
        }
        let series = groups
            .into_iter()
            .map(|(label, by_value)| plot::Series {
                label: match (label.is_empty(), pooled) {
                    (false, _) => label,
                    (true, true) => "all other keys pooled".into(),
                    (true, false) => key.key.clone(),
                },
                dots: by_value
                    .into_iter()
                    .filter_map(|(k, ys)| {
                        Spread::of(ys).map(|s| plot::Dot {
                            x: x_of(k),
                            mean: s.mean,
                            min: s.min,
                            max: s.max,
                        })
                    })
                    .collect(),
            })
            .collect();
        panels.push(plot::Panel {
            title: metric.label().to_string(),
            y_label: metric.label().to_string(),
            series,
        });
    }
    let x_label = if numeric {
        if key.values.iter().any(|v| matches!(v, toml::Value::Array(_))) {
            format!("{} (first element)", key.key)
        } else {
            key.key.clone()
        }
    } else {
        let vals: Vec<String> = key.values.iter().map(show).collect();
        format!("{} (index: {})", key.key, vals.join(", "))
    };
    plot::figure(
        &format!("{}: metrics vs {}", inp.name, key.key),
        &x_label,
        key.spacing == Spacing::Geometric && numeric,
        &panels,
    )
}

/// Write sweep.csv, sweep.json, the figures (and PNGs) and sweep.md into `out`; returns the
/// path of sweep.md.
pub fn write(inp: &Input, out: &Path, png: bool) -> Result<PathBuf, String> {
    let put = |name: &str, text: &str| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    put("sweep.csv", &csv(inp))?;
    let j = serde_json::to_string_pretty(&json(inp)).map_err(|e| format!("sweep.json: {e}"))?;
    put("sweep.json", &(j + "\n"))?;
    let raster = png.then(|| crate::compare::png::Rasterizer::new(2.0));
    let mut figures = Vec::new();
    let any_ok = inp.grid.jobs.iter().zip(inp.outcomes).any(|(j, o)| ok(j, o).is_some());
    for i in 0..inp.varies.len() {
        if !any_ok {
            break;
        }
        let name = format!("vs-{}.svg", file_key(&inp.varies[i].key));
        let svg = figure(inp, i);
        put(&name, &svg)?;
        if let Some(r) = &raster {
            r.write(&svg, &out.join(name.replace(".svg", ".png")))?;
        }
        figures.push(out.join(name));
    }
    put("sweep.md", &markdown(inp, &figures))?;
    Ok(out.join("sweep.md"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_with_commas_are_quoted() {
        assert_eq!(field("[10,10]"), "\"[10,10]\"");
        assert_eq!(field("a\"b"), "\"a\"\"b\"");
        assert_eq!(field("x"), "x");
        assert_eq!(file_key("plant.theta.\"a.b\""), "plant-theta--a-b-");
    }
}

//! The comparison report: every number comes from a run's own summary.json and trace.csv.

use super::marks::{changes, run_marks, step_points, truth_steps};
use super::svg::{figure, figure_marked, Mark, Panel, Series};
use super::Run;
use records::csv::Reader;
use records::{RunSummary, TraceRow};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// The columns of one run's trace.csv. For a task-space run `q_err` is x~ = x - x_d per task
/// coordinate (what its summary's tracking is over) and `x`, `x_des` hold the task path.
pub struct Trace {
    pub t: Vec<f64>,
    pub q_err: Vec<Vec<f64>>,
    pub x: Vec<Vec<f64>>,
    pub x_des: Vec<Vec<f64>>,
    pub tau: Vec<Vec<f64>>,
    pub theta_names: Vec<String>,
    pub theta: Vec<Vec<f64>>,
    /// `controller_node::trace_flags` per row (0 where the trace has no flags column).
    pub flags: Vec<u32>,
}

pub fn read_trace(path: &Path) -> Result<Trace, String> {
    let rows = Reader::<TraceRow>::open(path).map_err(|e| e.to_string())?;
    let l = rows.layout().clone();
    // The error columns: x~ for a task-space run, q~ otherwise.
    let errors = if l.task > 0 { l.task } else { l.dof };
    let mut tr = Trace {
        t: vec![],
        q_err: vec![vec![]; errors],
        x: vec![vec![]; l.task],
        x_des: vec![vec![]; l.task],
        tau: vec![vec![]; l.dof],
        theta_names: l.theta.clone(),
        theta: vec![vec![]; l.theta.len()],
        flags: vec![],
    };
    let push = |cols: &mut [Vec<f64>], v: &[f64]| cols.iter_mut().zip(v).for_each(|(c, x)| c.push(*x));
    for r in rows {
        let r = r.map_err(|e| e.to_string())?;
        tr.t.push(r.t);
        tr.flags.push(r.flags);
        for (c, e) in tr.q_err.iter_mut().zip(r.error()) {
            c.push(e);
        }
        push(&mut tr.tau, &r.tau);
        push(&mut tr.x, &r.x);
        push(&mut tr.x_des, &r.x_des);
        push(&mut tr.theta, &r.theta);
    }
    Ok(tr)
}

/// Torque total variation per second over t >= from: sum |tau_k - tau_(k-1)| / duration, per
/// joint — the chattering measure.
pub fn tv_rate(t: &[f64], tau: &[f64], from: f64) -> f64 {
    let mut tv = 0.0;
    let mut first = None;
    let mut last = from;
    for k in 1..t.len() {
        if t[k - 1] >= from {
            tv += (tau[k] - tau[k - 1]).abs();
            first.get_or_insert(t[k - 1]);
            last = t[k];
        }
    }
    match first {
        Some(f) if last > f => tv / (last - f),
        _ => 0.0,
    }
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

fn sci(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.2e}")).collect::<Vec<_>>().join(", ")
}

fn fixed(v: &[f64], p: usize) -> String {
    v.iter().map(|x| format!("{x:.p$}")).collect::<Vec<_>>().join(", ")
}

/// Write report.json, report.md and the figures; returns the markdown table for the console.
pub fn write(title: &str, out: &Path, runs: &[Run], png: bool) -> Result<String, String> {
    let mut rows = Vec::new();
    let mut traces = Vec::new();
    // Per trace: the true parameters over time, and the events to mark.
    let mut truths = Vec::new();
    let mut marks = Vec::new();
    for r in runs {
        let s = r.scenario.as_ref();
        let summary_path = r.dir.join("summary.json");
        if !summary_path.exists() {
            rows.push(json!({ "scenario": r.name, "file": r.file.display().to_string(), "failed": true }));
            continue;
        }
        let sm = RunSummary::read(&summary_path).map_err(|e| e.to_string())?;
        let tr = read_trace(&r.dir.join("trace.csv"))?;
        let (track, est) = (sm.tracking(), sm.estimates());
        let tail_from = track.tail_start_s;
        let tv: Vec<f64> = tr.tau.iter().map(|tau| tv_rate(&tr.t, tau, tail_from)).collect();
        rows.push(json!({
            "scenario": r.name,
            "description": r.description,
            "file": r.file.display().to_string(),
            "law": sm.controller(),
            "arm": sm.plant(),
            "duration_s": sm.duration_s(),
            "ticks": sm.ticks(),
            "tracking": {
                "rms_rad": track.rms_rad,
                "tail_max_abs_rad": track.tail_max_abs_rad,
                "tail_start_s": track.tail_start_s,
            },
            "torque": {
                "peak_nm": track.tau_peak_nm,
                "rms_nm": track.tau_rms_nm,
                "tail_total_variation_nm_per_s": tv,
            },
            "estimates": est,
            "compute_us": { "p50": sm.compute_us().p50, "p99": sm.compute_us().p99, "max": sm.compute_us().max },
            "run_dir": r.dir.strip_prefix(out).unwrap_or(&r.dir).display().to_string(),
        }));
        marks.extend(run_marks(&r.name, &sm, s, &tr.t, &tr.flags));
        truths.push(truth_steps(s));
        traces.push((r.name.clone(), sm, tr));
    }
    let report = json!({ "title": title, "runs": rows });
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())? + "\n",
    )
    .map_err(|e| format!("report.json: {e}"))?;

    // Markdown tables.
    let mut md = String::new();
    let _ = writeln!(md, "# {title}\n");
    let _ = writeln!(
        md,
        "Lockstep runs at the scenario rate; tail = last 20 % of each run. Torque variation is the total variation of the commanded torque over the tail per second (a chattering measure). Compute is the controller's time per tick (law and publish).\n"
    );
    // Task-space runs track x~ (m and rad per task coordinate), the others q~.
    let task_runs = traces.iter().filter(|t| !t.2.x.is_empty()).count();
    let err = match task_runs {
        0 => "q~ [rad]",
        n if n == traces.len() => "x~ [m, rad]",
        _ => "q~ [rad] or x~ [m, rad]",
    };
    let _ = writeln!(md, "| scenario | law | tail max abs {err} | RMS {err} | peak tau [N m] | RMS tau [N m] | tau variation [N m/s] | compute p50 / p99 [us] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for r in &rows {
        if r["failed"].as_bool() == Some(true) {
            let _ = writeln!(md, "| {} | FAILED | | | | | | |", r["scenario"].as_str().unwrap_or("?"));
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} / {:.2} |",
            r["scenario"].as_str().unwrap_or("?"),
            r["law"].as_str().unwrap_or("?"),
            sci(&nums(&r["tracking"]["tail_max_abs_rad"])),
            sci(&nums(&r["tracking"]["rms_rad"])),
            fixed(&nums(&r["torque"]["peak_nm"]), 1),
            fixed(&nums(&r["torque"]["rms_nm"]), 1),
            sci(&nums(&r["torque"]["tail_total_variation_nm_per_s"])),
            r["compute_us"]["p50"].as_f64().unwrap_or(f64::NAN),
            r["compute_us"]["p99"].as_f64().unwrap_or(f64::NAN),
        );
    }
    let table = md.clone();
    let adaptive: Vec<&Value> = rows
        .iter()
        .filter(|r| r["estimates"]["adaptive"].as_bool() == Some(true))
        .collect();
    if !adaptive.is_empty() {
        let _ = writeln!(md, "\n## Parameter estimates (adaptive laws)\n");
        let _ = writeln!(md, "| scenario | law | parameter | initial | final | true |");
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for r in adaptive {
            let e = &r["estimates"];
            let (ini, fin, tru) = (nums(&e["initial"]), nums(&e["final"]), nums(&e["true"]));
            let names = e["names"].as_array().cloned().unwrap_or_default();
            let model_based = tru.len() == fin.len();
            for (k, n) in names.iter().enumerate() {
                let g = |v: &[f64]| v.get(k).map_or("-".to_string(), |x| format!("{x:.4}"));
                let truth = if model_based { g(&tru) } else { "-".into() };
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} |",
                    r["scenario"].as_str().unwrap_or("?"),
                    r["law"].as_str().unwrap_or("?"),
                    n.as_str().unwrap_or("?"),
                    g(&ini),
                    g(&fin),
                    truth
                );
            }
        }
    }
    let _ = writeln!(md, "\n## Figures\n");
    for (f, what) in [
        ("tracking_error.svg", "tracking error |q~| per joint, or |x~| per task coordinate (log scale)"),
        ("path.svg", "task-space path of the task-space runs: x_2 against x_1, desired dashed"),
        ("torque.svg", "commanded torque per joint"),
        (
            "estimates.svg",
            "parameter estimates of the adaptive laws, normalised by the initial true values, and the true values over time dashed (for arms with more than 12 parameters, the link masses)",
        ),
    ] {
        let _ = writeln!(md, "![{what}]({f})\n");
    }
    let _ = writeln!(
        md,
        "Marks on every time axis: safe state entered (red) and left (green), the plant's true parameters changing (purple), torque saturated by the plant (orange spans).{}\n",
        if png { " Each figure is also written as PNG." } else { "" }
    );
    std::fs::write(out.join("report.md"), &md).map_err(|e| format!("report.md: {e}"))?;
    figures(title, out, &traces, &truths, &marks, png)?;
    Ok(table)
}

/// Length of the common prefix of the names, cut back to an underscore; 0 for a single name.
fn common_prefix<'a>(mut names: impl Iterator<Item = &'a str>) -> usize {
    let Some(first) = names.next() else { return 0 };
    let mut n = first.len();
    let mut many = false;
    for s in names {
        many = true;
        n = first.bytes().zip(s.bytes()).take(n).take_while(|(a, b)| a == b).count();
    }
    if !many {
        return 0;
    }
    first[..n].rfind('_').map_or(0, |i| i + 1)
}

/// Most estimates one panel shows legibly.
const MAX_ESTIMATE_SERIES: usize = 12;

/// Indices of the estimates a panel plots: all of them, or for an arm with more than
/// `MAX_ESTIMATE_SERIES` (a URDF arm adapts 10 per link plus friction) the link masses
/// (`<link>.m`), whose ratio to the truth stays readable where 77 lines would not.
fn shown_estimates(names: &[String]) -> Vec<usize> {
    if names.len() <= MAX_ESTIMATE_SERIES {
        return (0..names.len()).collect();
    }
    let masses: Vec<usize> = (0..names.len()).filter(|k| names[*k].ends_with(".m")).collect();
    if masses.is_empty() {
        (0..MAX_ESTIMATE_SERIES).collect()
    } else {
        masses
    }
}

/// Extracts one joint's (t, value) series from a trace.
type SeriesOf = dyn Fn(&Trace, usize) -> Vec<(f64, f64)>;

fn figures(
    title: &str,
    out: &Path,
    traces: &[(String, RunSummary, Trace)],
    truths: &[Vec<(f64, Vec<f64>)>],
    marks: &[Mark],
    png: bool,
) -> Result<(), String> {
    let dof = traces.iter().map(|t| t.2.q_err.len()).max().unwrap_or(0);
    let dof_tau = traces.iter().map(|t| t.2.tau.len()).max().unwrap_or(0);
    // Legends name the scenario without the prefix all of them share.
    let prefix_len = common_prefix(traces.iter().map(|t| t.0.as_str()));
    let label = |name: &str, _sm: &RunSummary| name[prefix_len.min(name.len())..].to_string();
    let task = traces.iter().any(|t| !t.2.x.is_empty());
    let per_joint = |f: &SeriesOf, y: &str, log: bool, task: bool| -> Vec<Panel> {
        let dof = if task { dof } else { dof_tau };
        (0..dof)
            .map(|j| Panel {
                title: format!("{} {}", if task { "task coordinate" } else { "joint" }, j + 1),
                y_label: y.into(),
                log_y: log,
                series: traces
                    .iter()
                    .enumerate()
                    .filter(|(_, t)| if task { t.2.q_err.len() > j } else { t.2.tau.len() > j })
                    .map(|(i, (n, sm, tr))| Series {
                        label: label(n, sm),
                        points: f(tr, j),
                        dashed: false,
                        color: i,
                    })
                    .collect(),
            })
            .collect()
    };
    let err = per_joint(
        &|tr, j| tr.t.iter().zip(&tr.q_err[j]).map(|(t, e)| (*t, e.abs())).collect(),
        if task { "|x~| [m or rad]" } else { "|q~| [rad]" },
        true,
        task,
    );
    let tau = per_joint(
        &|tr, j| tr.t.iter().zip(&tr.tau[j]).map(|(t, x)| (*t, *x)).collect(),
        "tau [N m]",
        false,
        false,
    );
    let mut est = Vec::new();
    for (i, (n, sm, tr)) in traces.iter().enumerate() {
        if !sm.estimates().adaptive || tr.theta.is_empty() {
            continue;
        }
        let truth = &sm.estimates().truth;
        let steps = &truths[i];
        // The scenario's truth over time, where it is the summary's (the same parameters).
        let steps_known = !steps.is_empty() && steps.iter().all(|st| st.1.len() == truth.len());
        let shown = shown_estimates(&tr.theta_names);
        let normalised = truth.len() == tr.theta.len() && shown.iter().all(|k| truth[*k].abs() > 1e-12);
        let mut series: Vec<Series> = shown
            .iter()
            .enumerate()
            .map(|(c, &k)| Series {
                label: tr.theta_names[k].clone(),
                points: tr
                    .t
                    .iter()
                    .zip(&tr.theta[k])
                    .map(|(t, x)| (*t, if normalised { x / truth[k] } else { *x }))
                    .collect(),
                dashed: false,
                color: i + c,
            })
            .collect();
        let (t0, t1) = (
            tr.t.first().copied().unwrap_or(0.0),
            tr.t.last().copied().unwrap_or(1.0),
        );
        // The true values: each parameter that changes as its own dashed step in its colour;
        // the others (normalised: all at 1) as one grey line.
        let moving: Vec<usize> = if truth.len() == tr.theta.len() && steps_known {
            shown.iter().copied().filter(|k| changes(steps, *k)).collect()
        } else {
            Vec::new()
        };
        for (c, &k) in shown.iter().enumerate() {
            if moving.contains(&k) || (!normalised && truth.len() == tr.theta.len() && steps_known) {
                series.push(Series {
                    label: format!("{} true", tr.theta_names[k]),
                    points: step_points(steps, k, t0, t1, if normalised { truth[k] } else { 1.0 }),
                    dashed: true,
                    color: i + c,
                });
            }
        }
        if normalised && moving.len() < shown.len() {
            series.push(Series {
                label: if moving.is_empty() { "true" } else { "others true" }.into(),
                points: vec![(t0, 1.0), (t1, 1.0)],
                dashed: true,
                color: 8,
            });
        }
        est.push(Panel {
            title: if shown.len() < tr.theta.len() {
                format!("{}: {} of {} estimates", label(n, sm), shown.len(), tr.theta.len())
            } else {
                label(n, sm)
            },
            y_label: if normalised {
                "theta^ / theta [-]".into()
            } else {
                "estimate [-]".into()
            },
            log_y: false,
            series,
        });
    }
    let raster = png.then(|| super::png::Rasterizer::new(2.0));
    let write = |f: &str, svg: String| -> Result<(), String> {
        if let Some(r) = &raster {
            r.write(&svg, &out.join(f).with_extension("png"))?;
        }
        std::fs::write(out.join(f), svg).map_err(|e| format!("{f}: {e}"))
    };
    write(
        "tracking_error.svg",
        figure_marked(&format!("{title}: tracking error"), "time [s]", &err, marks),
    )?;
    write(
        "torque.svg",
        figure_marked(&format!("{title}: torque"), "time [s]", &tau, marks),
    )?;
    if task {
        write(
            "path.svg",
            figure(
                &format!("{title}: task-space path"),
                "x_1 [m]",
                &[path_panel(traces, &label)],
            ),
        )?;
    }
    write(
        "estimates.svg",
        figure_marked(&format!("{title}: parameter estimates"), "time [s]", &est, marks),
    )?;
    Ok(())
}

/// x_2 against x_1 of every task-space run (solid) and its desired path (dashed, same colour).
fn path_panel(traces: &[(String, RunSummary, Trace)], label: &dyn Fn(&str, &RunSummary) -> String) -> Panel {
    let mut series = Vec::new();
    for (i, (n, sm, tr)) in traces.iter().enumerate() {
        if tr.x.len() < 2 {
            continue;
        }
        let xy = |x: &[Vec<f64>]| x[0].iter().zip(&x[1]).map(|(a, b)| (*a, *b)).collect::<Vec<_>>();
        series.push(Series {
            label: format!("{} desired", label(n, sm)),
            points: xy(&tr.x_des),
            dashed: true,
            color: i,
        });
        series.push(Series {
            label: label(n, sm),
            points: xy(&tr.x),
            dashed: false,
            color: i,
        });
    }
    Panel {
        title: "path".into(),
        y_label: "x_2 [m]".into(),
        log_y: false,
        series,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn total_variation_rate_over_the_tail() {
        let t: Vec<f64> = (0..=10).map(|k| k as f64 * 0.1).collect();
        // Alternating +-1 from t = 0.5: each step varies by 2.
        let tau: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, x)| {
                if *x < 0.45 {
                    0.0
                } else if k % 2 == 0 {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect();
        let r = tv_rate(&t, &tau, 0.5);
        assert!((r - 2.0 * 5.0 / 0.5).abs() < 1e-9, "{r}");
        assert_eq!(tv_rate(&t, &[3.0; 11], 0.0), 0.0);
    }

    #[test]
    fn many_estimates_are_shown_as_the_link_masses() {
        let few: Vec<String> = ["m1", "m2"].iter().map(|s| s.to_string()).collect();
        assert_eq!(shown_estimates(&few), vec![0, 1]);
        let mut many = Vec::new();
        for link in ["a", "b", "c"] {
            for p in ["m", "mc_x", "mc_y", "mc_z", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"] {
                many.push(format!("{link}.{p}"));
            }
        }
        many.push("j1.fv".into());
        assert_eq!(shown_estimates(&many), vec![0, 10, 20]);
        let unnamed: Vec<String> = (0..20).map(|k| format!("W_{k}")).collect();
        assert_eq!(shown_estimates(&unnamed).len(), MAX_ESTIMATE_SERIES);
    }
}

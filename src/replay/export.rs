//! `armctl export FILE.mcap --csv DIR`: one CSV per service with named columns, and trace.csv
//! and summary.json in the run-directory schema at the status rate (one row per
//! ControllerStatus), which `armctl compare` and `armctl report` read like a run's own.

use super::source::Names;
use msgs::{status_flags, ControllerStatus, JointState, LatencySummary, MAX_DOF};
use recording::{Recording, Wire};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// What an export wrote.
pub struct Exported {
    /// (file name, data rows) per CSV.
    pub files: Vec<(String, usize)>,
}

fn cols(out: &mut String, prefix: &str, names: &[String]) {
    for n in names {
        let _ = write!(out, ",{prefix}{n}");
    }
}
fn vals(out: &mut String, v: &[f64]) {
    for x in v {
        let _ = write!(out, ",{x}");
    }
}
fn latency_cols(out: &mut String, prefix: &str) {
    for f in [
        "count", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "p9999_ns", "max_ns", "mean_ns",
    ] {
        let _ = write!(out, ",{prefix}_{f}");
    }
}
fn latency_vals(out: &mut String, l: &LatencySummary) {
    let _ = write!(
        out,
        ",{},{},{},{},{},{},{},{}",
        l.count, l.p50_ns, l.p90_ns, l.p99_ns, l.p999_ns, l.p9999_ns, l.max_ns, l.mean_ns
    );
}

/// Column names: `<prefix><name>` for a named joint (`q_panda_joint1`), `<prefix><j>` for a
/// generic one (`q1`, as in trace.csv).
fn joint_cols(names: &Names, prefix: &str) -> Vec<String> {
    names
        .joints
        .iter()
        .enumerate()
        .map(|(j, n)| {
            if *n == format!("q{}", j + 1) {
                format!("{prefix}{}", j + 1)
            } else {
                format!("{prefix}_{n}")
            }
        })
        .collect()
}

/// The recording's DOF and estimate count (from its messages).
pub fn shape(rec: &Recording) -> (usize, usize) {
    let mut dof = 0;
    let mut n_params = 0;
    for m in &rec.messages {
        match m.wire {
            Wire::JointState(js) => dof = dof.max(js.dof as usize),
            Wire::ControllerStatus(s) => n_params = n_params.max(s.n_estimates as usize),
            _ => {}
        }
    }
    (dof.min(MAX_DOF), n_params.min(msgs::MAX_PARAMS))
}

/// Write every CSV and the run-directory files into `dir`.
pub fn export(rec: &Recording, source: &Path, dir: &Path) -> Result<Exported, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let (dof, n_params) = shape(rec);
    let names = Names::of(rec, dof, n_params);
    let n = dof;
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), String> {
        let rows = text.lines().count().saturating_sub(1);
        std::fs::write(dir.join(name), text).map_err(|e| format!("cannot write {}: {e}", dir.join(name).display()))?;
        files.push((name.to_string(), rows));
        Ok(())
    };
    let [q, qd, tau_m, tau] = ["q", "qd", "tau_measured", "tau"].map(|p| joint_cols(&names, p));
    let theta: Vec<String> = names.params.iter().map(|p| format!("theta_{p}")).collect();
    let err_names: Vec<String> = if names.task.is_empty() {
        joint_cols(&names, "q_err")
    } else {
        names.task.iter().map(|t| format!("x_err_{t}")).collect()
    };
    let s_names = joint_cols(&names, "s");

    let mut js = String::from("log_time_ns,seq,stamp_ns,dof,flags");
    [&q, &qd, &tau_m].iter().for_each(|c| cols(&mut js, "", c));
    let mut tc = String::from("log_time_ns,seq,stamp_ns,state_seq,state_stamp_ns,dof,flags");
    cols(&mut tc, "", &tau);
    let mut cs = String::from("log_time_ns,seq,stamp_ns,t,law_id,dof,n_estimates,flags,safe_reason");
    cols(&mut cs, "", &theta);
    cols(&mut cs, "", &err_names);
    cols(&mut cs, "", &s_names);
    cols(&mut cs, "", &tau);
    let mut lt = String::from("log_time_ns,seq,stamp_ns,period_ns,ticks,missed_ticks,stale_ticks");
    ["lateness", "compute", "state_age", "period"]
        .iter()
        .for_each(|p| latency_cols(&mut lt, p));
    lt.push_str(",lockstep");
    let mut pt = String::from("log_time_ns,seq,stamp_ns,states,commands,rejected_commands,timeout_periods");
    ["sensor_to_command", "sensor_to_actuation", "lateness"]
        .iter()
        .for_each(|p| latency_cols(&mut pt, p));
    let mut pi = String::from("log_time_ns,wire_version,dof,rate_hz,model,command_timeout_ns,lockstep");
    for p in ["tau_max", "qd_max", "q_min", "q_max"] {
        cols(&mut pi, "", &joint_cols(&names, p));
    }
    let mut ev = String::from("log_time_ns,seq,stamp_ns,t,kind,code,state_seq,value,threshold,dropped");
    for s in [&mut js, &mut tc, &mut cs, &mut lt, &mut pt, &mut pi, &mut ev] {
        s.push('\n');
    }
    for m in &rec.messages {
        let l = m.log_time_ns;
        match &m.wire {
            Wire::JointState(x) => {
                let _ = write!(js, "{l},{},{},{},{}", x.seq, x.stamp_ns, x.dof, x.flags);
                [&x.q, &x.qd, &x.tau_measured]
                    .iter()
                    .for_each(|v| vals(&mut js, &v[..n]));
                js.push('\n');
            }
            Wire::TorqueCommand(x) => {
                let _ = write!(
                    tc,
                    "{l},{},{},{},{},{},{}",
                    x.seq, x.stamp_ns, x.state_seq, x.state_stamp_ns, x.dof, x.flags
                );
                vals(&mut tc, &x.tau[..n]);
                tc.push('\n');
            }
            Wire::ControllerStatus(x) => {
                let _ = write!(
                    cs,
                    "{l},{},{},{},{},{},{},{},{}",
                    x.seq, x.stamp_ns, x.t, x.law_id, x.dof, x.n_estimates, x.flags, x.safe_reason
                );
                vals(&mut cs, &x.theta_hat[..n_params]);
                vals(&mut cs, &x.q_err[..err_names.len().min(MAX_DOF)]);
                vals(&mut cs, &x.s[..n]);
                vals(&mut cs, &x.tau[..n]);
                cs.push('\n');
            }
            Wire::LoopTiming(x) => {
                let _ = write!(
                    lt,
                    "{l},{},{},{},{},{},{}",
                    x.seq, x.stamp_ns, x.period_ns, x.ticks, x.missed_ticks, x.stale_ticks
                );
                [&x.lateness, &x.compute, &x.state_age, &x.period]
                    .iter()
                    .for_each(|s| latency_vals(&mut lt, s));
                let _ = writeln!(lt, ",{}", x.lockstep);
            }
            Wire::PlantTiming(x) => {
                let _ = write!(
                    pt,
                    "{l},{},{},{},{},{},{}",
                    x.seq, x.stamp_ns, x.states, x.commands, x.rejected_commands, x.timeout_periods
                );
                [&x.sensor_to_command, &x.sensor_to_actuation, &x.lateness]
                    .iter()
                    .for_each(|s| latency_vals(&mut pt, s));
                pt.push('\n');
            }
            Wire::PlantInfo(x) => {
                let _ = write!(
                    pi,
                    "{l},{},{},{},{},{},{}",
                    x.wire_version,
                    x.dof,
                    x.rate_hz,
                    x.model_name(),
                    x.command_timeout_ns,
                    x.lockstep
                );
                [&x.tau_max, &x.qd_max, &x.q_min, &x.q_max]
                    .iter()
                    .for_each(|v| vals(&mut pi, &v[..n]));
                pi.push('\n');
            }
            Wire::Event(x) => {
                let _ = writeln!(
                    ev,
                    "{l},{},{},{},{},{},{},{},{},{}",
                    x.seq, x.stamp_ns, x.t, x.kind, x.code, x.state_seq, x.value, x.threshold, x.dropped
                );
            }
        }
    }
    put("joint_state.csv", js)?;
    put("torque_command.csv", tc)?;
    put("controller_status.csv", cs)?;
    put("loop_timing.csv", lt)?;
    put("plant_timing.csv", pt)?;
    put("plant_info.csv", pi)?;
    put("events.csv", ev)?;
    let (trace, rows) = trace_rows(rec, &names, dof, n_params);
    put("trace.csv", trace)?;
    let summary = summarize(rec, source, &names, &rows, dof);
    let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    put("summary.json", text)?;
    Ok(Exported { files })
}

/// One trace.csv row at the status rate.
struct Row {
    t: f64,
    q_err: Vec<f64>,
    tau: Vec<f64>,
    theta: Vec<f64>,
    flags: u32,
}

/// trace.csv at the status rate: per ControllerStatus, q and q' of the state it answered (the
/// newest state stamped at or before the status: lockstep statuses carry that state's stamp),
/// q_des = q - q~ and tau, theta^ from the status. q_d' is not on the wire: no qd_des columns.
/// A task-space law's q_err is x~: its rows have x~ columns (`x_err<j>`) instead of q_des.
fn trace_rows(rec: &Recording, names: &Names, dof: usize, n_params: usize) -> (String, Vec<Row>) {
    let task = names.task.len();
    let mut out = String::from("t,seq,state_seq");
    for (p, k) in [("q", dof), ("qd", dof)] {
        (1..=k).for_each(|j| {
            let _ = write!(out, ",{p}{j}");
        });
    }
    let (err_prefix, n_err) = if task > 0 { ("x_err", task) } else { ("q_des", dof) };
    (1..=n_err).for_each(|j| {
        let _ = write!(out, ",{err_prefix}{j}");
    });
    (1..=dof).for_each(|j| {
        let _ = write!(out, ",tau{j}");
    });
    cols(&mut out, "theta_", &names.params);
    out.push_str(",flags\n");
    let mut states: Vec<JointState> = rec
        .of(msgs::names::JOINT_STATE)
        .filter_map(|m| match m.wire {
            Wire::JointState(j) => Some(j),
            _ => None,
        })
        .collect();
    states.sort_by_key(|s| s.stamp_ns);
    let statuses: Vec<ControllerStatus> = rec
        .of(msgs::names::CONTROLLER_STATUS)
        .filter_map(|m| match m.wire {
            Wire::ControllerStatus(s) => Some(s),
            _ => None,
        })
        .collect();
    let mut rows = Vec::new();
    for st in &statuses {
        let i = states.partition_point(|s| s.stamp_ns <= st.stamp_ns);
        let Some(js) = i.checked_sub(1).map(|i| states[i]) else {
            continue;
        };
        let _ = write!(out, "{},{},{}", st.t, st.seq, js.seq);
        vals(&mut out, &js.q[..dof]);
        vals(&mut out, &js.qd[..dof]);
        if task > 0 {
            vals(&mut out, &st.q_err[..task]);
        } else {
            let q_des: Vec<f64> = (0..dof).map(|j| js.q[j] - st.q_err[j]).collect();
            vals(&mut out, &q_des);
        }
        vals(&mut out, &st.tau[..dof]);
        vals(&mut out, &st.theta_hat[..n_params]);
        let mut flags = 0;
        if st.flags & status_flags::SAFE_STATE != 0 {
            flags |= controller_node::trace_flags::SAFE;
        }
        if st.flags & status_flags::STALE_STATE != 0 {
            flags |= controller_node::trace_flags::STALE;
        }
        if st.flags & status_flags::TORQUE_CLIPPED != 0 {
            flags |= controller_node::trace_flags::CLIPPED;
        }
        if js.flags & msgs::state_flags::TORQUE_SATURATED != 0 {
            flags |= controller_node::trace_flags::SATURATED;
        }
        let _ = writeln!(out, ",{flags}");
        rows.push(Row {
            t: st.t,
            q_err: st.q_err[..n_err].to_vec(),
            tau: st.tau[..dof].to_vec(),
            theta: st.theta_hat[..n_params].to_vec(),
            flags,
        });
    }
    (out, rows)
}

/// summary.json of an export: the fields of a run's summary that the recording holds.
#[derive(Debug, Serialize)]
pub struct ExportSummary {
    pub scenario: String,
    pub scenario_file: String,
    pub controller: String,
    pub plant: String,
    pub mode: String,
    pub duration_s: f64,
    /// From the first to the last message received by the recorder.
    pub wall_time_s: f64,
    pub speed_vs_realtime: f64,
    pub rate_hz: f64,
    pub ticks: u64,
    pub missed_ticks: u64,
    pub stale_ticks: u64,
    pub tracking: Tracking,
    pub estimates: Estimates,
    pub timing: Timing,
    pub ended_by: String,
    pub fault: Option<String>,
    /// Where this came from and at what rate (trace.csv is at the status rate).
    pub exported: String,
}

#[derive(Debug, Serialize)]
pub struct Tracking {
    pub samples: u64,
    pub space: &'static str,
    pub rms_rad: Vec<f64>,
    pub tail_max_abs_rad: Vec<f64>,
    pub max_abs_rad: Vec<f64>,
    pub tail_start_s: f64,
    pub tail_exact: bool,
    pub tau_peak_nm: Vec<f64>,
    pub tau_rms_nm: Vec<f64>,
}

#[derive(Debug, Serialize)]
pub struct Estimates {
    pub adaptive: bool,
    pub names: Vec<String>,
    pub initial: Vec<f64>,
    #[serde(rename = "final")]
    pub final_: Vec<f64>,
    #[serde(rename = "true")]
    pub truth: Vec<f64>,
}

#[derive(Debug, Serialize)]
pub struct Micros {
    pub count: u64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
}

impl From<&LatencySummary> for Micros {
    fn from(l: &LatencySummary) -> Self {
        let us = |ns: u64| ns as f64 / 1e3;
        Micros {
            count: l.count,
            p50: us(l.p50_ns),
            p90: us(l.p90_ns),
            p99: us(l.p99_ns),
            p999: us(l.p999_ns),
            p9999: us(l.p9999_ns),
            max: us(l.max_ns),
        }
    }
}

/// From the controller's last LoopTiming.
#[derive(Debug, Serialize)]
pub struct Timing {
    pub lateness_us: Micros,
    pub compute_us: Micros,
    pub state_age_us: Micros,
    pub period_us: Micros,
}

fn summarize(rec: &Recording, source: &Path, names: &Names, rows: &[Row], dof: usize) -> ExportSummary {
    let last_timing = rec.of(msgs::names::LOOP_TIMING).filter_map(|m| match m.wire {
        Wire::LoopTiming(t) => Some(t),
        _ => None,
    });
    let lt = last_timing.last().unwrap_or_default();
    let info = rec.of(msgs::names::PLANT_INFO).find_map(|m| match m.wire {
        Wire::PlantInfo(p) => Some(p),
        _ => None,
    });
    let last_status = rec.of(msgs::names::CONTROLLER_STATUS).filter_map(|m| match m.wire {
        Wire::ControllerStatus(s) => Some(s),
        _ => None,
    });
    let last_status = last_status.last();
    let law = last_status
        .and_then(|s| arm_core::law::LawId::from_u32(s.law_id))
        .map_or("unknown".to_string(), |l| l.name().to_string());
    let n_err = rows.first().map_or(0, |r| r.q_err.len());
    let (t0, t1) = (rows.first().map_or(0.0, |r| r.t), rows.last().map_or(0.0, |r| r.t));
    let tail_start = t1 - 0.2 * (t1 - t0);
    let per = |n: usize, f: &dyn Fn(&Row, usize) -> f64, tail: bool, rms: bool| -> Vec<f64> {
        (0..n)
            .map(|j| {
                let it = rows.iter().filter(|r| !tail || r.t >= tail_start).map(|r| f(r, j));
                if rms {
                    let (s, k) = it.fold((0.0, 0usize), |(s, k), x| (s + x * x, k + 1));
                    if k > 0 {
                        (s / k as f64).sqrt()
                    } else {
                        0.0
                    }
                } else {
                    it.map(f64::abs).fold(0.0, f64::max)
                }
            })
            .collect()
    };
    let err = |r: &Row, j: usize| r.q_err[j];
    let tau = |r: &Row, j: usize| r.tau[j];
    let meta = |k: &str| rec.meta("scenario", k).unwrap_or("").to_string();
    let adaptive = rows.first().zip(rows.last()).is_some_and(|(a, b)| a.theta != b.theta);
    let ended = if last_status.is_some_and(|s| s.flags & status_flags::FINISHED != 0) {
        "finished"
    } else if rec.complete {
        "recording ended before the controller finished"
    } else {
        "recording cut short (no footer)"
    };
    let logs = rec.messages.iter().map(|m| m.log_time_ns);
    let wall = (logs.clone().max().unwrap_or(0) - logs.min().unwrap_or(0)) as f64 * 1e-9;
    let safe = rows
        .last()
        .is_some_and(|r| r.flags & controller_node::trace_flags::SAFE != 0);
    ExportSummary {
        scenario: meta("name"),
        scenario_file: meta("path"),
        controller: law,
        plant: info.map_or("unknown".into(), |p| p.model_name().to_string()),
        mode: if info.is_some_and(|p| p.lockstep != 0) || lt.lockstep != 0 {
            "lockstep"
        } else {
            "realtime"
        }
        .into(),
        duration_s: t1 - t0,
        wall_time_s: wall,
        speed_vs_realtime: if wall > 0.0 { (t1 - t0) / wall } else { 0.0 },
        rate_hz: info.map_or(0.0, |p| p.rate_hz),
        ticks: lt.ticks,
        missed_ticks: lt.missed_ticks,
        stale_ticks: lt.stale_ticks,
        tracking: Tracking {
            samples: rows.len() as u64,
            space: if names.task.is_empty() { "joint" } else { "task" },
            rms_rad: per(n_err, &err, false, true),
            tail_max_abs_rad: per(n_err, &err, true, false),
            max_abs_rad: per(n_err, &err, false, false),
            tail_start_s: tail_start,
            tail_exact: false,
            tau_peak_nm: per(dof, &tau, false, false),
            tau_rms_nm: per(dof, &tau, false, true),
        },
        estimates: Estimates {
            adaptive,
            names: names.params.clone(),
            initial: rows.first().map_or(vec![], |r| r.theta.clone()),
            final_: rows.last().map_or(vec![], |r| r.theta.clone()),
            truth: names.truth.clone(),
        },
        timing: Timing {
            lateness_us: (&lt.lateness).into(),
            compute_us: (&lt.compute).into(),
            state_age_us: (&lt.state_age).into(),
            period_us: (&lt.period).into(),
        },
        ended_by: ended.into(),
        fault: safe.then(|| "the last status is in the safe state".to_string()),
        exported: format!(
            "armctl export of {}: trace.csv has one row per ControllerStatus (the status rate, not every tick); tracking is over those rows",
            source.display()
        ),
    }
}

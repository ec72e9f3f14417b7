//! `armctl export FILE.mcap --csv DIR`: one CSV per service with named columns, and trace.csv
//! and summary.json in the run-directory schema at the status rate (one row per
//! ControllerStatus), which `armctl compare` and `armctl report` read like a run's own.

use super::source::Names;
use msgs::{status_flags, JointState, LatencySummary, MAX_DOF};
use recording::{Recording, Wire};
use records::{Estimates, MicrosSummary, Recovered, RecoveredTiming, SafetyReport, Space, TraceRow, Tracking};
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
    // trace.csv through the run-directory schema's own writer (none for a task-space law).
    let rows = match trace_rows(rec, &names, dof, n_params) {
        Some((layout, rows)) => {
            let mut text = layout.header::<TraceRow>() + "\n";
            let mut buf = Vec::new();
            for r in &rows {
                layout.write_row(&mut buf, r).map_err(|e| e.to_string())?;
            }
            text.push_str(&String::from_utf8_lossy(&buf));
            put("trace.csv", text)?;
            rows
        }
        None => Vec::new(),
    };
    let summary = summarize(rec, source, &names, &rows, dof);
    let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    put("summary.json", text)?;
    Ok(Exported { files })
}

/// trace.csv at the status rate, in the run-directory schema (`records::TraceRow`): per
/// ControllerStatus, q and q' of the state it answered (the newest state stamped at or before
/// the status: lockstep statuses carry that state's stamp), q_d = q - q~, tau and theta^ from the
/// status. q_d' is not on the wire: its columns are NaN. A task-space law's status carries x~
/// but neither x nor x_d: such a recording gets no trace.csv (None).
fn trace_rows(rec: &Recording, names: &Names, dof: usize, n_params: usize) -> Option<(records::Layout, Vec<TraceRow>)> {
    if !names.task.is_empty() {
        return None;
    }
    let mut states: Vec<JointState> = rec
        .of(msgs::names::JOINT_STATE)
        .filter_map(|m| match m.wire {
            Wire::JointState(j) => Some(j),
            _ => None,
        })
        .collect();
    states.sort_by_key(|s| s.stamp_ns);
    let mut rows = Vec::new();
    for m in rec.of(msgs::names::CONTROLLER_STATUS) {
        let Wire::ControllerStatus(st) = m.wire else { continue };
        let i = states.partition_point(|s| s.stamp_ns <= st.stamp_ns);
        let Some(js) = i.checked_sub(1).map(|i| states[i]) else {
            continue;
        };
        use records::trace_flags as f;
        let bits = [
            (st.flags & status_flags::SAFE_STATE != 0, f::SAFE),
            (st.flags & status_flags::STALE_STATE != 0, f::STALE),
            (st.flags & status_flags::TORQUE_CLIPPED != 0, f::CLIPPED),
            (js.flags & msgs::state_flags::TORQUE_SATURATED != 0, f::SATURATED),
        ];
        rows.push(TraceRow {
            t: st.t,
            seq: st.seq,
            state_seq: js.seq,
            q: js.q[..dof].to_vec(),
            qd: js.qd[..dof].to_vec(),
            q_des: (0..dof).map(|j| js.q[j] - st.q_err[j]).collect(),
            qd_des: vec![f64::NAN; dof],
            tau: st.tau[..dof].to_vec(),
            theta: st.theta_hat[..n_params].to_vec(),
            flags: bits.iter().fold(0, |a, (on, b)| if *on { a | b } else { a }),
            ..Default::default()
        });
    }
    let layout = records::Layout {
        dof,
        task: 0,
        theta: names.params.clone(),
    };
    Some((layout, rows))
}

fn micros(l: &LatencySummary) -> MicrosSummary {
    MicrosSummary::from_ns(
        l.count,
        l.mean_ns,
        [l.p50_ns, l.p90_ns, l.p99_ns, l.p999_ns, l.p9999_ns, l.max_ns],
    )
}

fn summarize(rec: &Recording, source: &Path, names: &Names, rows: &[TraceRow], dof: usize) -> Recovered {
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
    let n_err = dof;
    let (t0, t1) = (rows.first().map_or(0.0, |r| r.t), rows.last().map_or(0.0, |r| r.t));
    let tail_start = t1 - 0.2 * (t1 - t0);
    let per = |n: usize, f: &dyn Fn(&TraceRow, usize) -> f64, tail: bool, rms: bool| -> Vec<f64> {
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
    let err = |r: &TraceRow, j: usize| r.q[j] - r.q_des[j];
    let tau = |r: &TraceRow, j: usize| r.tau[j];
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
    let safe = rows.last().is_some_and(|r| r.flags & records::trace_flags::SAFE != 0);
    let count = |b: u32| rows.iter().filter(|r| r.flags & b != 0).count() as u64;
    Recovered {
        scenario: meta("name"),
        scenario_file: meta("path"),
        controller: law,
        plant: info.map_or("unknown".into(), |p| p.model_name().to_string()),
        instance: rec.meta("config", "instance").unwrap_or("").to_string(),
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
        rejected_states: 0,
        trace_records_dropped: 0,
        tracking: Tracking {
            samples: rows.len() as u64,
            space: Space::Joint,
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
        timing: RecoveredTiming {
            lateness_us: micros(&lt.lateness),
            compute_us: micros(&lt.compute),
            state_age_us: micros(&lt.state_age),
        },
        clock: String::new(),
        wait: String::new(),
        safety: SafetyReport {
            safe_ticks: count(records::trace_flags::SAFE),
            torque_clipped_ticks: count(records::trace_flags::CLIPPED),
            final_state: if safe { "safe (from the last status)" } else { "normal (from the last status)" }.into(),
            ..Default::default()
        },
        ended_by: ended.into(),
        fault: safe.then(|| "the last status is in the safe state".to_string()),
        partial_row_bytes_removed: 0,
        recovered: format!(
            "armctl export of {}: trace.csv has one row per ControllerStatus (the status rate, not every tick); tracking is over those rows",
            source.display()
        ),
    }
}

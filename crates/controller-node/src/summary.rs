//! summary.json: what a run did, in numbers.

// The types of summary.json are the record schema's.
pub use records::{Estimates, Recovered, RecoveredTiming, SafetyReport, Summary, Timing};

/// Write `text` to `path` atomically: a temporary file in the same directory, fsync, rename,
/// fsync of the directory. A reader (or a crash at any point) sees the old file or the whole
/// new one, never a part.
pub fn write_atomic(path: &std::path::Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // The rename itself is durable once the directory is synced (best effort: not every
        // file system lets a directory be opened for that).
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// What the launcher knows about a run whose controller died before writing summary.json.
#[derive(Debug, Clone)]
pub struct RunFacts {
    pub instance: String,
    pub lockstep: bool,
    /// e.g. "controller killed by signal 9", "controller exited with code 1".
    pub ended_by: String,
    pub wall_time_s: f64,
    pub clock: String,
    pub wait: String,
    /// The run length asked for, s.
    pub planned_s: f64,
}

/// Build the summary of a run whose controller died, from `dir`'s trace.csv and timing.csv (a
/// missing trace gives a run of zero ticks). A partial last row is cut off first.
use crate::timing::micros;

pub fn recover(dir: &std::path::Path, s: &scenario::Scenario, facts: &RunFacts) -> anyhow::Result<Recovered> {
    let mut trimmed = 0;
    for name in ["trace.csv", "timing.csv"] {
        let p = dir.join(name);
        if p.exists() {
            trimmed += crate::recorder::trim_partial_row(&p)?;
        }
    }
    let tf = if dir.join("trace.csv").exists() {
        Some(crate::recorder::read_back(dir, facts.planned_s, s.period_s())?)
    } else {
        None
    };
    // The model's parameter names and the controller's fixed values, without running anything.
    let (model_names, fixed): (Vec<String>, Vec<f64>) = (
        s.arm
            .controller_arm()
            .param_names()
            .iter()
            .map(|n| n.to_string())
            .collect(),
        s.controller.theta.clone(),
    );
    let empty = || crate::recorder::TraceFile::empty(Vec::new());
    let tf = tf.unwrap_or_else(empty);
    let adaptive = !tf.theta_names.is_empty();
    let (names, initial, final_) = if adaptive {
        (tf.theta_names.clone(), tf.first_theta.clone(), tf.last_theta.clone())
    } else {
        (model_names.clone(), fixed.clone(), fixed)
    };
    let truth = if names == model_names {
        s.controller_truth()
    } else {
        Vec::new()
    };
    let duration_s = if tf.rows > 0 { tf.last_t - tf.first_t } else { 0.0 };
    let safe = tf.last_flags & crate::recorder::trace_flags::SAFE != 0;
    let safety = SafetyReport {
        entered_safe: tf.safe_entries,
        safe_ticks: tf.safe_rows,
        rejected_states: tf.rejected_rows,
        torque_clipped_ticks: tf.clipped_rows,
        final_state: if safe {
            "safe (from the last trace row)".into()
        } else {
            "unknown (the controller died)".into()
        },
        ..Default::default()
    };
    Ok(Recovered {
        scenario: s.name.clone(),
        scenario_file: s.file.display().to_string(),
        controller: s.controller.law.name().to_string(),
        plant: s.arm.name().to_string(),
        mode: if facts.lockstep { "lockstep" } else { "realtime" }.to_string(),
        instance: facts.instance.clone(),
        duration_s,
        wall_time_s: facts.wall_time_s,
        speed_vs_realtime: if facts.wall_time_s > 0.0 {
            duration_s / facts.wall_time_s
        } else {
            0.0
        },
        rate_hz: s.rate_hz,
        ticks: tf.rows,
        missed_ticks: tf.missed,
        stale_ticks: tf.stale_rows,
        rejected_states: tf.rejected_rows,
        trace_records_dropped: tf.seq_gaps,
        tracking: tf.tracking,
        estimates: Estimates {
            adaptive,
            names,
            initial,
            final_,
            truth,
        },
        timing: RecoveredTiming {
            lateness_us: micros(tf.lateness.percentiles()),
            compute_us: micros(tf.compute.percentiles()),
            state_age_us: micros(tf.state_age.percentiles()),
        },
        clock: facts.clock.clone(),
        wait: facts.wait.clone(),
        safety,
        ended_by: facts.ended_by.clone(),
        fault: Some(facts.ended_by.clone()),
        recovered:
            "written by armctl run from trace.csv and timing.csv: the controller ended without writing summary.json"
                .into(),
        partial_row_bytes_removed: trimmed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::{trace_flags, Recorder, TraceRecord};

    fn dir(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("armctl-sum-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn write_atomic_replaces_the_whole_file_and_leaves_no_temporary() {
        let d = dir("atomic");
        let p = d.join("summary.json");
        std::fs::write(&p, "old, longer than the new text\n").unwrap();
        write_atomic(&p, "{\"new\": 1}\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "{\"new\": 1}\n");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, vec!["summary.json".to_string()]);
        // A directory that does not exist is an error, not a panic or a stray file.
        assert!(write_atomic(&d.join("no/such/dir/summary.json"), "x").is_err());
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_dead_controllers_trace_gives_a_summary_of_what_it_did() {
        let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_slotine_li.toml");
        let s = scenario::load(&cfg).unwrap();
        let d = dir("recover");
        let mut r = Recorder::start(Some(&d), 2, 0, &["m1".into(), "m2".into()], true, 10.0).unwrap();
        for k in 0..2000u64 {
            let mut x = TraceRecord::BLANK;
            x.t = k as f64 * 1e-3;
            x.seq = k;
            x.state_seq = k;
            x.q[0] = 0.01;
            x.theta[..2].copy_from_slice(&[0.8 * x.t / 2.0, 2.3 * x.t / 2.0]);
            x.flags = if k >= 1990 { trace_flags::SAFE } else { 0 };
            r.push(x);
        }
        drop(r.finish().unwrap());
        let facts = RunFacts {
            instance: "i".into(),
            lockstep: false,
            ended_by: "controller killed by signal 9".into(),
            wall_time_s: 2.5,
            clock: "timer".into(),
            wait: "block".into(),
            planned_s: 10.0,
        };
        let r = recover(&d, &s, &facts).unwrap();
        assert_eq!(r.ticks, 2000);
        assert_eq!(r.ended_by, "controller killed by signal 9");
        assert_eq!(r.estimates.names, ["m1", "m2"]);
        assert_eq!(r.estimates.initial, [0.0, 0.0]);
        assert_eq!(r.estimates.truth, [0.8, 2.3]);
        let fin = &r.estimates.final_;
        assert!((fin[0] - 0.8 * 1.999 / 2.0).abs() < 1e-12, "{fin:?}");
        let rms = &r.tracking.rms_rad;
        assert!((rms[0] - 0.01).abs() < 1e-12 && rms[1] == 0.0, "{rms:?}");
        assert!(!r.tracking.tail_exact);
        assert_eq!(r.safety.safe_ticks, 10);
        assert_eq!(r.safety.entered_safe, 1);
        assert_eq!(r.timing.compute_us.count, 2000);
        assert!((r.duration_s - 1.999).abs() < 1e-9);
        // What armctl run writes reads back as the same value through the schema.
        let text = serde_json::to_string_pretty(&r).unwrap();
        assert!(text.contains("\"recovered\""), "{text}");
        let p = d.join("summary.json");
        std::fs::write(&p, &text).unwrap();
        match records::RunSummary::read(&p).unwrap() {
            records::RunSummary::Recovered(back) => assert_eq!(*back, r),
            other => panic!("read as {other:?}"),
        }
        std::fs::remove_file(&p).unwrap();
        // No trace at all (the controller died before its first tick): a run of zero ticks.
        std::fs::remove_file(d.join("trace.csv")).unwrap();
        let r = recover(&d, &s, &facts).unwrap();
        assert_eq!(r.ticks, 0);
        assert!(!r.estimates.adaptive);
        std::fs::remove_dir_all(&d).ok();
    }
}

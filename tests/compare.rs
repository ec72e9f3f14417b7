//! `armctl compare` runs the scenarios for real and its report's numbers are the runs' own.

mod common;
use common::*;
use std::process::Command;

#[test]
fn comparison_report_is_built_from_the_runs() {
    let out = out_dir("compare");
    let files = [scenario("lewis_slotine_li.toml"), scenario("lewis_pd.toml")];
    let o = Command::new(ARMCTL)
        .arg("compare")
        .args(&files)
        .args(["--duration", "2", "--out", out.to_str().unwrap(), "--title", "test set"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for r in runs {
        let dir = out.join(r["run_dir"].as_str().unwrap());
        let s = read_summary(&dir);
        assert_eq!(r["law"], s.controller);
        // report.json (compare's own output) against the run's summary, through the schema.
        let json = |v: &[f64]| serde_json::json!(v);
        assert_eq!(r["tracking"]["tail_max_abs_rad"], json(&s.tracking.tail_max_abs_rad));
        assert_eq!(r["tracking"]["rms_rad"], json(&s.tracking.rms_rad));
        assert_eq!(r["torque"]["peak_nm"], json(&s.tracking.tau_peak_nm));
        assert_eq!(r["estimates"]["final"], json(&s.estimates.final_));
        assert_eq!(s.duration_s, 2.0);
        // Recompute the tail torque variation from the trace independently.
        let (_, rows) = records::csv::Reader::<records::TraceRow>::read_all(&dir.join("trace.csv")).unwrap();
        let from = s.tracking.tail_start_s;
        let tail: Vec<&records::TraceRow> = rows.iter().filter(|r| r.t >= from).collect();
        let tv: f64 = tail.windows(2).map(|w| (w[1].tau[0] - w[0].tau[0]).abs()).sum();
        let span = tail.last().unwrap().t - tail[0].t;
        let reported = r["torque"]["tail_total_variation_nm_per_s"][0].as_f64().unwrap();
        assert!(
            (reported - tv / span).abs() <= 1e-9 * (1.0 + reported.abs()),
            "TV {reported} vs {}",
            tv / span
        );
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.starts_with("# test set") && md.contains("| lewis_pd | pd_gravity |") && md.contains("m2"),
        "{md}"
    );
    for f in ["tracking_error.svg", "torque.svg", "estimates.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("time [s]") && svg.contains("<polyline"),
            "{f}"
        );
    }
}

#[test]
fn compare_rejects_a_bad_scenario_before_running_anything() {
    let out = out_dir("compare-bad");
    let bad = out.join("bad.toml");
    std::fs::write(&bad, "[run]\nrate_hz = -1\n").unwrap();
    let o = Command::new(ARMCTL)
        .args([
            "compare",
            scenario("lewis_pd.toml").to_str().unwrap(),
            bad.to_str().unwrap(),
            "--out",
        ])
        .arg(out.join("report"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        !out.join("report").join("runs").exists(),
        "ran something before validating all"
    );
}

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
        assert_eq!(r["law"], s["controller"]);
        assert_eq!(r["tracking"]["tail_max_abs_rad"], s["tracking"]["tail_max_abs_rad"]);
        assert_eq!(r["tracking"]["rms_rad"], s["tracking"]["rms_rad"]);
        assert_eq!(r["torque"]["peak_nm"], s["tracking"]["tau_peak_nm"]);
        assert_eq!(r["estimates"]["final"], s["estimates"]["final"]);
        assert_eq!(s["duration_s"].as_f64(), Some(2.0));
        // Recompute the tail torque variation from the trace independently.
        let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
        let mut lines = trace.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let (ti, tau1) = (0, header.iter().position(|h| *h == "tau1").unwrap());
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        let from = s["tracking"]["tail_start_s"].as_f64().unwrap();
        let tail: Vec<&Vec<f64>> = rows.iter().filter(|r| r[ti] >= from).collect();
        let tv: f64 = tail.windows(2).map(|w| (w[1][tau1] - w[0][tau1]).abs()).sum();
        let span = tail.last().unwrap()[ti] - tail[0][ti];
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

//! Real-time smoke test: a few seconds at 1 kHz with separate processes. It checks that the
//! processes run, exchange data, report timing and exit cleanly; it asserts no timing figure
//! (this machine is shared and stalls).

mod common;
use common::*;

#[test]
fn realtime_run_exchanges_data_reports_timing_and_exits_cleanly() {
    let (out, s, o) = armctl_run("rt", "lewis_slotine_li.toml", &["--duration", "3"]);
    assert_eq!(s["mode"], "realtime");
    assert_eq!(s["ended_by"], "duration");
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(ticks > 0, "no tick ran");
    for k in ["lateness_us", "compute_us", "state_age_us"] {
        let t = &s["timing"][k];
        assert_eq!(t["count"].as_u64(), Some(ticks), "{k}: {t}");
        for p in ["p50", "p99", "p999", "max"] {
            assert!(
                t[p].as_f64().is_some_and(|x| x.is_finite() && x >= 0.0),
                "{k}.{p} = {}",
                t[p]
            );
        }
        assert!(t["p50"].as_f64() <= t["max"].as_f64(), "{k}: {t}");
    }
    assert!(s["missed_ticks"].as_u64().is_some());
    // Torques answered states: the arm moved and the estimates changed.
    let fin = nums(&s["estimates"]["final"]);
    assert!(fin.iter().any(|x| *x != 0.0), "estimates never moved: {fin:?}");
    assert!(s["preflight"]["policy"].as_str().is_some());
    let lines = std::fs::read_to_string(out.join("trace.csv")).unwrap().lines().count() as u64;
    assert_eq!(lines, ticks + 1 - s["trace_records_dropped"].as_u64().unwrap());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("wake-up lateness us"), "{stdout}");
}

//! The engine from many threads at once, with and without a run directory: the same numbers.

use std::path::Path;

fn scenario(name: &str) -> scenario::Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config").join(name);
    scenario::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn opts(out: Option<std::path::PathBuf>) -> engine::Options {
    engine::Options {
        out,
        duration: Some(0.5),
    }
}

#[test]
fn parallel_runs_and_a_run_directory_give_the_same_summary() {
    let s = scenario("lewis_slotine_li.toml");
    let alone = engine::run(&s, &opts(None)).unwrap();
    assert_eq!(alone.ticks, 501);
    assert_eq!(alone.duration_s, 0.5);
    assert_eq!(alone.ended_by, "end_of_run");
    assert!(alone.fault.is_none());
    assert!(alone.estimates.adaptive && alone.estimates.final_ != alone.estimates.initial);
    let dir = std::env::temp_dir().join(format!("engine-runs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let together: Vec<records::Summary> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..4)
            .map(|k| {
                let (s, out) = (&s, (k == 0).then(|| dir.clone()));
                sc.spawn(move || engine::run(s, &opts(out)).unwrap())
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for t in &together {
        assert_eq!(t.tracking, alone.tracking);
        assert_eq!(t.estimates, alone.estimates);
        assert_eq!(t.ticks, alone.ticks);
    }
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1 + 501);
    let written: records::Summary = records::read_json(&dir.join("summary.json")).unwrap();
    assert_eq!(written.tracking, alone.tracking);
    assert_eq!(written.mode, "lockstep");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_left_in_the_safe_state_is_a_summary_with_its_fault() {
    // Slotine-Li without saturation awareness: its estimates run away under a saturated plant
    // and the guard latches the safe state (0.155 s in).
    let s = scenario("experiments/saturation/sl_off.toml");
    let sm = engine::run(
        &s,
        &engine::Options {
            out: None,
            duration: Some(1.0),
        },
    )
    .unwrap();
    assert_eq!(sm.safety.final_state, "safe (estimates out of bounds)");
    assert!(sm.safety.final_safe_latched);
    let fault = sm.fault.expect("a fault");
    assert!(fault.contains("safe state (estimates out of bounds)"), "{fault}");
}

//! One short Lewis Slotine-Li run through the engine: it runs to its end, every lockstep state is
//! answered once, and the adaptive estimates move off their zero start.

use std::path::Path;

#[test]
fn a_short_lewis_run_runs_every_tick_and_adapts() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lewis_slotine_li.toml");
    let s = scenario::load(&file).unwrap();
    let summary = engine::run(
        &s,
        &engine::Options {
            duration: Some(0.5),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(summary.fault, None, "{summary:?}");
    // t = 0 to 0.5 s at 1 kHz: 501 states answered.
    assert_eq!(summary.ticks, 501);
    assert_eq!(summary.mode, "lockstep");
    assert!(
        summary.estimates.final_.iter().any(|v| v.abs() > 1e-6),
        "{:?}",
        summary.estimates
    );
}

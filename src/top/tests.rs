//! The screen, headless (ratatui's TestBackend), driven by a recording written and read back
//! with the recording crate: what a viewer of that run would see.

use super::model::{Model, Names};
use super::player::Player;
use super::view::{self, Pane, View};
use msgs::{event_kind, status_flags, ControllerEvent, ControllerStatus, LatencySummary, LoopTiming, PlantInfo};
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use recording::{Msg, Wire};
use std::collections::BTreeMap;

const STALE: u32 = arm_core::safety::SafeReason::Stale as u32;

/// A 2-joint Slotine-Li run: 2 s of statuses at 50 Hz whose estimates converge to the truth,
/// the safe state (stale state) from t = 1.5 s with its event, and the loop's timing.
fn run_messages() -> Vec<Msg> {
    let mut out = Vec::new();
    let stamp = |t: f64| 5_000_000_000 + (t * 1e9) as u64;
    let mut info = PlantInfo::unlimited("lewis", 2, 1000.0, 50_000_000, false);
    info.tau_max[..2].copy_from_slice(&[1000.0, 500.0]);
    out.push(Wire::PlantInfo(info));
    for k in 0..=100u64 {
        let t = k as f64 * 0.02;
        let mut s = ControllerStatus {
            seq: k,
            stamp_ns: stamp(t),
            t,
            law_id: arm_core::law::LawId::SlotineLi as u32,
            dof: 2,
            n_estimates: 2,
            ..Default::default()
        };
        // theta^(t) = theta (1 - e^{-2t}): at t = 2 s, 0.8 -> 0.78535, 2.3 -> 2.25787.
        let c = 1.0 - (-2.0 * t).exp();
        s.theta_hat[..2].copy_from_slice(&[0.8 * c, 2.3 * c]);
        s.q_err[..2].copy_from_slice(&[0.1 * (-t).exp(), -0.05 * (-t).exp()]);
        s.tau[..2].copy_from_slice(&[20.0 * (3.0 * t).sin(), 5.0]);
        if t >= 1.5 {
            s.flags |= status_flags::SAFE_STATE;
            s.safe_reason = STALE;
        }
        if k == 75 {
            out.push(Wire::Event(ControllerEvent {
                seq: 0,
                stamp_ns: stamp(t),
                t,
                kind: event_kind::SAFE,
                code: STALE,
                ..Default::default()
            }));
        }
        let mut lt = LoopTiming {
            seq: k,
            stamp_ns: stamp(t),
            period_ns: 1_000_000,
            ticks: 20 * k,
            missed_ticks: 3,
            stale_ticks: 9,
            ..Default::default()
        };
        lt.lateness = LatencySummary {
            p50_ns: 12_300,
            p99_ns: 48_700,
            max_ns: 310_000,
            ..Default::default()
        };
        out.push(Wire::ControllerStatus(s));
        out.push(Wire::LoopTiming(lt));
    }
    out.into_iter()
        .enumerate()
        .map(|(i, wire)| Msg {
            log_time_ns: 1_000 + i as u64,
            wire,
        })
        .collect()
}

fn screen(m: &Model, pane: Pane) -> String {
    let mut term = Terminal::new(TestBackend::new(140, 44)).unwrap();
    let v = View {
        pane,
        paused: false,
        source: "test".into(),
        keys: "",
        stalls: None,
    };
    term.draw(|f| view::draw(f, m, &v)).unwrap();
    view::to_text(term.backend().buffer())
}

fn recorded(names: Option<(&str, &str)>) -> recording::Recording {
    let dir = std::env::temp_dir().join(format!("armctl-top-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("run-{}.mcap", names.is_some()));
    let mut w = recording::Writer::create(&path).unwrap();
    if let Some((joints, params)) = names {
        let mut meta = BTreeMap::new();
        meta.insert("joints".to_string(), joints.to_string());
        meta.insert("params".to_string(), params.to_string());
        meta.insert("truth".to_string(), "[0.8, 2.3]".to_string());
        meta.insert("task".to_string(), "[]".to_string());
        w.metadata("names", meta).unwrap();
    }
    for m in run_messages() {
        w.write_raw(&m).unwrap();
    }
    w.finish().unwrap();
    let r = recording::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    r
}

#[test]
fn a_recorded_run_shows_named_joints_estimates_against_truth_the_safe_state_and_lateness() {
    let r = recorded(Some((r#"["shoulder", "elbow"]"#, r#"["m1", "m2"]"#)));
    let mut m = Model::new(Names::from_recording(&r));
    let mut p = Player::new(r.messages, 1.0);
    // Up to t = 1.0 s: before the safe state.
    p.go_to(1.0, &mut m);
    let before = screen(&m, Pane::Overview);
    assert!(before.contains("safety: normal"), "{before}");
    assert!(!before.contains("SAFE"), "{before}");
    p.go_to(10.0, &mut m);
    let s = screen(&m, Pane::Overview);
    for want in [
        "shoulder",
        "elbow",
        "law slotine_li on lewis (realtime)",
        "t = 2.000 s",
        "ticks 2000",
        "safety: SAFE: stale state",
        "lateness   12.3 / 48.7 / 310.0",
        "missed 3  stale 9",
        "safe: stale state",
    ] {
        assert!(s.contains(want), "{want:?} not on the screen:\n{s}");
    }
    let timing = screen(&m, Pane::Timing);
    assert!(
        timing.contains("plant: lewis 2 DOF at 1000 Hz, wire v3, tau_max [1000, 500] N m"),
        "{timing}"
    );
    // Each estimate with its value, its truth and the difference, on one row.
    let row = |name: &str| s.lines().find(|l| l.contains(&format!("│{name} "))).map(str::to_owned);
    let m1 = row("m1").unwrap_or_else(|| panic!("no m1 row:\n{s}"));
    let c = 1.0 - (-4.0f64).exp();
    for want in [
        format!("{:.4}", 0.8 * c),
        "0.8000".into(),
        format!("{:+.4}", 0.8 * c - 0.8),
    ] {
        assert!(m1.contains(&want), "{want} not in {m1:?}");
    }
    assert!(row("m2").is_some_and(|l| l.contains("2.3000")), "{s}");
    // Seeking back to before the event rebuilds the screen without it.
    p.go_to(0.5, &mut m);
    let back = screen(&m, Pane::Events);
    assert!(
        back.contains("no events received") && back.contains("safety: normal"),
        "{back}"
    );
}

#[test]
fn without_names_the_screen_uses_generic_ones_and_no_truth() {
    let r = recorded(None);
    let mut m = Model::new(Names::from_recording(&r));
    Player::new(r.messages, 1.0).go_to(10.0, &mut m);
    let s = screen(&m, Pane::Estimates);
    let row = s
        .lines()
        .find(|l| l.contains("│theta1 "))
        .unwrap_or_else(|| panic!("{s}"));
    assert!(row.contains(" - "), "a truth shown without one: {row}");
    let o = screen(&m, Pane::Overview);
    assert!(o.contains("q1") && o.contains("q2") && !o.contains("shoulder"), "{o}");
}

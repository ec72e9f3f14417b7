//! Every control law on the Franka Panda (7 DOF from robots/panda.urdf), from a controller model
//! 40 % low, in lockstep through the real binaries (plant-sim-node, controller-node over
//! iceoryx2, one instance prefix per run): config/experiments/panda/panda_<law>.toml.
//!
//! Each run must end by end_of_run with no fault and no safe state, with every commanded torque
//! inside the URDF's effort limits without being clipped, and converge: its tail (last 20 %)
//! max |q~| per joint below the bound of its class. The adaptive laws' torque prediction error
//! |Y_d (theta^ - theta)| must fall. PD + gravity on the same wrong model is the same-run
//! baseline.

mod common;
use arm_core::model::{pad_params, ArmModel, MAX_DOF, MAX_PARAMS};
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// Simulated seconds per run. The scenarios run 10 s; a debug build of the 7-DOF plant costs
/// milliseconds of CPU per tick, so the test runs the first 4 s (tail: 3.2-4 s). Lockstep is
/// deterministic: these are the numbers a release run of the same length gives.
const RUN_S: f64 = 4.0;

/// Effort limits of robots/panda.urdf (`<limit effort>`): joints 1-4 87 N m, 5-7 12 N m.
const EFFORT_NM: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

#[derive(Clone, Copy)]
enum Class {
    /// PD + gravity: the baseline. Stable, bounded, and clearly not converging on the wrong
    /// gravity model (else the comparison below would prove nothing).
    Baseline,
    /// Theta^ adapts: the worst joint's tail error at least `BEAT_PD_WORST` x below PD + gravity's
    /// worst joint and every joint at least `BEAT_PD_EACH` x below the same joint under PD +
    /// gravity, and the prediction error falls.
    Adaptive,
    /// A fixed or nominal model, a robust term or a network: bounded by the stated number (rad)
    /// for every joint.
    Bounded(f64),
}

/// Why 20 and 5: with theta^ = theta the Slotine-Li family's error is the discrete-time floor
/// (~1e-4 rad at 1 kHz); PD + gravity keeps its lag and the offset K_p^-1 dg of a gravity 40 %
/// low, 1e-2 to 7e-2 rad here. After 4 s of adaptation the adaptive laws are at 5e-4 to 2e-3 rad
/// on their worst joint (30-130x below PD's worst); joint by joint the smallest ratio is ~7
/// (joint 4 under the adaptive computed-torque pair, whose M^-1 Y update adapts the shoulder's
/// gravity last).
const BEAT_PD_WORST: f64 = 20.0;
const BEAT_PD_EACH: f64 = 5.0;

/// The mean |Y_d (theta^ - theta)| over the tail must be at most this fraction of its mean over
/// the first 0.2 s (where theta^ ~ theta^(0) = 0.6 theta: ~6 N m, mostly 0.4 of the gravity
/// torque). After 4 s the Slotine-Li family is at 0.02-0.04 of it; the adaptive computed-torque
/// pair, whose update is weighted by M^-1 (large on the wrist), at ~0.3.
const PREDICTION_DROP: f64 = 0.4;

/// Bounds of the non-adaptive classes (rad, every joint), from the model error each leaves:
/// - computed torque: with M^ = 0.6 M the error obeys q~'' + 0.6 (K_d q~' + K_p q~) =
///   -0.4 (q''_d + M^-1 (C q'_d + g)) to first order, a disturbance of a few rad/s^2 on
///   0.6 omega_n^2 = 960 1/s^2: ~1e-2 to 2.5e-2 rad on the joints that carry gravity (2, 4, 6),
///   with or without the fixed inertia. Bound 5e-2: that floor with margin; it fails if a law is
///   unstable, chatters or loses the model.
/// - PD+: the same 40 % of the inverse dynamics on K_p = 500-600 N m/rad at the shoulder: 5e-2.
/// - the integral (computed_torque_pid) removes the slowly varying part (mostly 0.4 g): 5e-3.
/// - robust inverse dynamics: the CT floor, shrunk by the saturation term (~2x here): 2e-2.
/// - robust passivity and robust saturation: uniformly ultimately bounded, the ball set by the
///   layer eps that keeps the wrist inside 12 N m: 5e-2.
/// - sliding mode: |q~_i| <= phi / lambda = 0.01 inside the boundary layer.
/// - the network has no model at all: learning f = M q''_r + C q'_r + g on line at F = 1000 it
///   ends near 1.5e-3 rad; bound 5e-3, and at least 10x below PD + gravity's worst joint
///   (checked below): a network that learns nothing is a PD on s without gravity.
fn cases() -> Vec<(&'static str, Class)> {
    vec![
        ("pd_gravity", Class::Baseline),
        ("slotine_li", Class::Adaptive),
        ("desired_compensation", Class::Adaptive),
        ("adaptive_computed_torque", Class::Adaptive),
        ("adaptive_inverse_dynamics", Class::Adaptive),
        ("pd_plus", Class::Bounded(5e-2)),
        ("computed_torque", Class::Bounded(5e-2)),
        ("computed_torque_fixed_inertia", Class::Bounded(5e-2)),
        ("computed_torque_pid", Class::Bounded(5e-3)),
        ("sliding_mode", Class::Bounded(1e-2)),
        ("robust_passivity", Class::Bounded(5e-2)),
        ("robust_inverse_dynamics", Class::Bounded(2e-2)),
        ("robust_saturation", Class::Bounded(5e-2)),
        ("neural_network", Class::Bounded(5e-3)),
    ]
}

struct Run {
    law: &'static str,
    file: PathBuf,
    dir: PathBuf,
    ok: bool,
    output: String,
    summary: Option<records::Summary>,
}

fn scenario_file(law: &str) -> PathBuf {
    scenario(&format!("experiments/panda/panda_{law}.toml"))
}

/// `armctl run` in lockstep, its own instance and run directory; the summary even if it failed.
fn run(law: &'static str) -> Run {
    let tag = format!("panda-{law}");
    let (dir, inst, file) = (out_dir(&tag), instance(&tag), scenario_file(law));
    let o = Command::new(ARMCTL)
        .args(["run", file.to_str().unwrap(), "--lockstep", "--no-monitor"])
        .args(["--duration", &RUN_S.to_string(), "--instance", &inst])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .expect("armctl runs");
    assert_no_leftovers(&inst);
    // A run that wrote none fails below; one that does not fit the schema fails here.
    let path = dir.join("summary.json");
    let summary = path
        .exists()
        .then(|| records::read_json(&path).unwrap_or_else(|e| panic!("{e:#}")));
    Run {
        law,
        file,
        dir,
        ok: o.status.success(),
        output: text(&o),
        summary,
    }
}

/// Every run, two at a time (the machine has two cores; each run is two busy processes that
/// hand over in lockstep).
fn run_all(laws: &[&'static str]) -> Vec<Run> {
    let queue = Mutex::new(laws.to_vec());
    let done = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let Some(law) = queue.lock().unwrap().pop() else { break };
                let r = run(law);
                done.lock().unwrap().push(r);
            });
        }
    });
    done.into_inner().unwrap()
}

fn sci(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.2e}")).collect();
    format!("[{}]", s.join(", "))
}

fn worst(v: &[f64]) -> f64 {
    v.iter().cloned().fold(0.0, f64::max)
}

/// |Y(q_d, q'_d, q'_d, q''_d) (theta^(t) - theta)| every 20 ms from the trace's estimates: the
/// error of the estimated inverse dynamics along the desired motion (N m). Returns (t, e).
fn prediction_error(file: &Path, dir: &Path, truth: &[f64]) -> Vec<(f64, f64)> {
    let s = scenario::load(file).unwrap();
    let (arm, traj) = (s.plant_model(), s.build_trajectory::<MAX_DOF>());
    let theta = pad_params::<MAX_PARAMS>(truth);
    let rows = records::csv::Reader::<records::TraceRow>::open(&dir.join("trace.csv")).unwrap();
    assert_eq!(
        rows.layout().theta.len(),
        truth.len(),
        "one estimate column per parameter"
    );
    let mut out = Vec::new();
    for row in rows.step_by(20) {
        let row = row.unwrap();
        let t = row.t;
        let d = traj.eval(t);
        let y = arm.regressor(&d.q, &d.qd, &d.qd, &d.qdd);
        let est = pad_params::<MAX_PARAMS>(&row.theta);
        out.push((t, (y * (est - theta)).norm()));
    }
    out
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    assert!(n > 0, "no samples");
    s / n as f64
}

#[test]
fn every_law_converges_on_the_panda_from_a_wrong_model_across_processes() {
    let cases = cases();
    let laws: Vec<&'static str> = cases.iter().map(|c| c.0).collect();
    // The table covers every joint-space law, once (the task-space ones: tests/task_space.rs).
    let mut all: Vec<&str> = arm_core::law::LawId::ALL
        .iter()
        .filter(|l| !l.is_task_space())
        .map(|l| l.name())
        .collect();
    let mut ours = laws.clone();
    all.sort();
    ours.sort();
    assert_eq!(ours, all, "one Panda scenario per law");

    let runs = run_all(&laws);
    let mut failures = Vec::new();
    let mut tails = std::collections::BTreeMap::new();
    for r in &runs {
        let Some(s) = &r.summary else {
            failures.push(format!(
                "{}: no summary.json in {}\n{}",
                r.law,
                r.dir.display(),
                r.output
            ));
            continue;
        };
        let mut fail = |m: String| failures.push(format!("{}: {m}", r.law));
        if !r.ok {
            fail(format!("armctl run failed\n{}", r.output));
        }
        if s.ended_by != "end_of_run" || s.fault.is_some() {
            fail(format!("ended by {} with fault {:?}", s.ended_by, s.fault));
        }
        let sf = &s.safety;
        if sf.entered_safe != 0 || sf.final_state != "normal" || s.rejected_states != 0 {
            fail(format!(
                "safe state {} times (final {}), {} states rejected",
                sf.entered_safe, sf.final_state, s.rejected_states
            ));
        }
        if s.ticks != (RUN_S * 1000.0) as u64 + 1 {
            fail(format!("{} ticks", s.ticks));
        }
        // The enforced limit is the URDF's effort, and the law's own command stayed inside it:
        // nothing was clipped by the controller or saturated by the plant.
        let (limit, peak) = (sf.tau_max_nm.clone(), s.tracking.tau_peak_nm.clone());
        if limit != EFFORT_NM {
            fail(format!("torque limit {limit:?}, URDF effort {EFFORT_NM:?}"));
        }
        if peak.iter().zip(EFFORT_NM).any(|(p, l)| *p > l) || peak.iter().all(|p| *p == 0.0) {
            fail(format!("peak torque {peak:?} N m vs effort {EFFORT_NM:?}"));
        }
        for (k, n) in [
            ("torque_clipped_ticks", sf.torque_clipped_ticks),
            ("torque_rate_clipped_ticks", sf.torque_rate_clipped_ticks),
            ("saturated_plant_steps", sf.saturated_plant_steps),
        ] {
            if n != 0 {
                fail(format!("{k} = {n}"));
            }
        }
        // The controller's model (or theta^(0)) is the wrong one: every parameter 0.6 x the
        // plant's. The network has no model (its estimates are weights).
        if r.law != "neural_network" {
            let (model, truth) = (s.estimates.initial.clone(), s.estimates.truth.clone());
            let off = model
                .iter()
                .zip(&truth)
                .any(|(m, t)| (m - 0.6 * t).abs() > 1e-9 * t.abs().max(1.0));
            if model.len() != 77 || truth.len() != 77 || off {
                fail(format!(
                    "controller model is not 0.6 x the plant's 77 parameters: {model:?}"
                ));
            }
        }
        let tail = s.tracking.tail_max_abs_rad.clone();
        if tail.len() != 7 || tail.iter().any(|e| !e.is_finite()) {
            fail(format!("tail {tail:?}"));
            continue;
        }
        tails.insert(r.law, tail);
    }

    let pd = tails.get("pd_gravity").cloned();
    for ((law, class), r) in cases.iter().map(|c| (c, runs.iter().find(|r| r.law == c.0).unwrap())) {
        let (Some(tail), Some(pd)) = (tails.get(law), pd.as_ref()) else {
            continue;
        };
        let mut fail = |m: String| failures.push(format!("{law}: {m}"));
        match class {
            Class::Baseline => {
                if worst(tail) > 0.1 || worst(tail) < 1e-2 {
                    fail(format!("PD + gravity tail {tail:?}: expected bounded, 1e-2..0.1 rad"));
                }
            }
            Class::Adaptive => {
                if worst(tail) * BEAT_PD_WORST > worst(pd) {
                    fail(format!("tail {tail:?} not {BEAT_PD_WORST}x below PD + gravity {pd:?}"));
                }
                for j in 0..7 {
                    if tail[j] * BEAT_PD_EACH > pd[j] {
                        fail(format!(
                            "joint {}: tail {:.2e} not {BEAT_PD_EACH}x below PD + gravity {:.2e}",
                            j + 1,
                            tail[j],
                            pd[j]
                        ));
                    }
                }
                let s = r.summary.as_ref().unwrap();
                assert!(s.estimates.adaptive, "{law}");
                let e = prediction_error(&r.file, &r.dir, &s.estimates.truth.clone());
                let early = mean(e.iter().filter(|x| x.0 <= 0.2).map(|x| x.1));
                let late = mean(e.iter().filter(|x| x.0 >= 0.8 * RUN_S).map(|x| x.1));
                eprintln!("{law}: |Y_d theta~| mean {early:.3} N m over 0-0.2 s, {late:.3} N m over the tail");
                if late > PREDICTION_DROP * early {
                    fail(format!(
                        "prediction error {early:.3} -> {late:.3} N m: not below {PREDICTION_DROP} x"
                    ));
                }
            }
            Class::Bounded(b) => {
                if tail.iter().any(|e| e > b) {
                    fail(format!("tail {tail:?} above {b:e} rad"));
                }
            }
        }
        eprintln!("{law:30} tail max |q~| {} rad (worst {:.2e})", sci(tail), worst(tail));
    }
    // The network learns without any model: it must beat PD + gravity on the wrong gravity by 10x.
    if let (Some(nn), Some(pd)) = (tails.get("neural_network"), pd.as_ref()) {
        if worst(nn) * 10.0 > worst(pd) {
            failures.push(format!("neural_network: tail {nn:?} not 10x below PD + gravity {pd:?}"));
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

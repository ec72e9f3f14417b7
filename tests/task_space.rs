//! Task-space control across processes: every shipped task-space scenario (config/experiments/
//! task, the 3-RRR circle) runs under armctl in lockstep (plant-sim-node, controller-node and
//! monitor as separate processes) and tracks in task coordinates; a trajectory through a
//! singularity is refused at load; a state pushed to a singularity at run time sends the
//! controller to its safe state; a bad [task] is refused with file:line:col and the key.

mod common;
use common::*;
use records::csv::Reader;
use records::{Layout, TraceRow};
use std::path::Path;
use std::process::Command;

/// The trace's layout and rows, through the schema.
fn trace(dir: &Path) -> (Layout, Vec<TraceRow>) {
    Reader::<TraceRow>::read_all(&dir.join("trace.csv")).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Runs `file` in lockstep and checks it tracks: tail max |x~_i| < `bound` for the first
/// `checked` coordinates (a pose task: its position), task-space tracking, x and x_des
/// columns, no torque clipped, the safety state normal at the end. Returns the run directory.
fn tracks(file: &str, law: &str, m: usize, checked: usize, bound: f64) -> std::path::PathBuf {
    let tag = Path::new(file).file_stem().unwrap().to_str().unwrap().to_string();
    let (dir, s, o) = armctl_run(&tag, file, &["--lockstep"]);
    assert_eq!(s.controller, law, "{}", text(&o));
    assert_eq!(s.ended_by, "end_of_run");
    assert_eq!(s.tracking.space, records::Space::Task);
    assert_eq!(s.safety.final_state, "normal", "{file}: {:?}", s.safety);
    assert_eq!(s.safety.torque_clipped_ticks, 0, "{file}");
    let tail = s.tracking.tail_max_abs_rad.clone();
    assert_eq!(tail.len(), m, "{file}");
    for (i, e) in tail.iter().take(checked).enumerate() {
        eprintln!("[{tag}] tail max |x~{}| = {e:.3e}", i + 1);
        assert!(*e < bound, "{file}: tail max |x~{}| = {e:.3e} >= {bound:.1e}", i + 1);
    }
    // The x1..xm and x_des1..x_desm columns (the reader checked the header against them).
    let (layout, rows) = trace(&dir);
    assert_eq!(layout.task, m, "{file}");
    assert!(rows.iter().all(|r| r.x.len() == m && r.x_des.len() == m));
    dir
}

/// The adaptive laws: every estimate starts at `scale` x the truth (theta_scale); at the end
/// the estimates as a whole sit closer to the truth than at the start.
fn estimates_moved(dir: &Path, scale: f64) {
    let (layout, rows) = trace(dir);
    assert!(!layout.theta.is_empty(), "no estimate columns in {layout:?}");
    let (first, last) = (&rows[0], rows.last().unwrap());
    // theta^(0) = scale theta: the truth is theta^(0) / scale (zero parameters stay zero).
    let dist = |r: &TraceRow| -> f64 {
        r.theta
            .iter()
            .zip(&first.theta)
            .map(|(x, x0)| (x - x0 / scale).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (d0, d1) = (dist(first), dist(last));
    eprintln!("[{}] ||theta^ - theta||: {d0:.4} -> {d1:.4}", dir.display());
    assert!(
        d1 < d0,
        "{}: estimates moved away from the truth: {d0} -> {d1}",
        dir.display()
    );
}

// The bounds, from the physics of each run (gains as in the files):
// - exact-model laws (PD + gravity, IDC + PID, passivity) and PD on the horizontal table: the
//   1 kHz zero-order hold leaves ~1e-6 m; 1e-4 is two orders above that floor.
// - task_pd on the vertical five-bar: no gravity model, so the end point sags by
//   K_p^-1 g_x = 5.4 N / 2000 N/m = 2.7 mm (measured 2.67e-3): bound 4 mm.
// - the robust laws on a wrong nominal model: the error is ultimately bounded by the boundary
//   layer (V' <= -e^T Q e + rho eps / 2), not zero: 1e-3 (measured <= 3.2e-4).
// - H-infinity: the nominal model's acceleration error eta (~4 m/s^2 of gravity on the five-bar)
//   attenuated by the outer loop (gains ~sqrt(q_pos / r_u) = 100): 4e-4 m; bound 1e-3.
// - the adaptive laws from half the truth over 4 s: still converging; adaptive IDC adapts through
//   a filtered acceleration and is the slowest (measured 1.3e-3): bound 5e-3; the passivity
//   ones 1e-3 on the parallel arms, 5e-3 on the Panda (77 estimates, a 1 kg payload).
// - Cartesian impedance: no tracking feedforward, damping on x' (not x~'): after the line it
//   still settles with the time constant D/K of the spring (measured 1.6 mm): bound 5 mm.
const EXACT: f64 = 1e-4;

#[test]
fn every_task_space_law_tracks_on_the_parallel_arms() {
    for (arm, m) in [("rrr3", 3), ("five_bar", 2)] {
        let f = |law: &str| format!("experiments/task/{arm}_{law}.toml");
        let pd_bound = if arm == "five_bar" { 4e-3 } else { EXACT };
        tracks(&f("task_pd"), "task_pd", m, m, pd_bound);
        tracks(&f("task_pd_gravity"), "task_pd_gravity", m, m, EXACT);
        tracks(&f("task_idc_pid"), "task_idc_pid", m, m, EXACT);
        tracks(&f("task_approx_idc_robust"), "task_approx_idc_robust", m, m, 1e-3);
        tracks(&f("task_approx_idc_hinf"), "task_approx_idc_hinf", m, m, 1e-3);
        tracks(&f("task_robust_passivity"), "task_robust_passivity", m, m, 1e-3);
        let d = tracks(&f("task_adaptive_idc"), "task_adaptive_idc", m, m, 5e-3);
        estimates_moved(&d, 0.5);
        let d = tracks(&f("task_adaptive_passivity"), "task_adaptive_passivity", m, m, 1e-3);
        estimates_moved(&d, 0.5);
    }
    tracks(
        "experiments/task/five_bar_task_passivity.toml",
        "task_passivity",
        2,
        2,
        EXACT,
    );
    tracks(
        "experiments/rrr3/rrr3_task_passivity.toml",
        "task_passivity",
        3,
        3,
        EXACT,
    );
}

#[test]
fn the_panda_tracks_in_task_space_with_a_null_space_posture() {
    let p = "experiments/task/panda_";
    tracks(&format!("{p}task_passivity.toml"), "task_passivity", 3, 3, EXACT);
    let d = tracks(
        &format!("{p}task_adaptive_passivity.toml"),
        "task_adaptive_passivity",
        3,
        3,
        5e-3,
    );
    // 77 estimates and a payload on one circle: not persistently exciting, so theta^ need not
    // approach the truth (measured: ||theta^ - theta|| 3.00 -> 3.51); the estimates adapt.
    let (layout, rows) = trace(&d);
    assert_eq!(layout.theta.len(), 77);
    let moved: f64 = rows
        .last()
        .unwrap()
        .theta
        .iter()
        .zip(&rows[0].theta)
        .map(|(a, b)| (a - b).abs())
        .sum();
    assert!(moved > 1e-3, "the estimates did not adapt: sum |dtheta^| = {moved}");
    // A 6-D pose task, position and orientation: the orientation error is the rotation vector of
    // R R_d^T, so it is small although the hand points down (a rotation of pi, where rotation
    // vectors wrap); still settling with the spring's time constant D/K (measured 4.6e-3 rad).
    tracks(
        &format!("{p}cartesian_impedance.toml"),
        "cartesian_impedance",
        6,
        6,
        1e-2,
    );
}

/// A generic task-space law on a 6-D pose task (m = n = 6, no null space): the UR5's tool moves
/// 5 cm with its orientation held (a rotation of pi from the base), position and orientation
/// tracked to the 1 kHz hold's floor (measured 1.5e-7 m, 6.7e-7 rad).
#[test]
fn a_pose_task_tracks_position_and_orientation_on_the_ur5() {
    tracks(
        "experiments/task/ur5_task_passivity_pose.toml",
        "task_passivity",
        6,
        6,
        1e-5,
    );
}

/// A copy of a shipped scenario with `from` replaced by `to`, in the test's own directory.
fn variant(tag: &str, file: &str, from: &str, to: &str) -> std::path::PathBuf {
    let s = std::fs::read_to_string(scenario(file)).unwrap();
    assert!(s.contains(from), "{file} has no {from:?}");
    // The Panda's URDF path is relative to the file: point it at the shipped robots/.
    let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
    let s = s.replace(from, to).replace("../../../robots", robots.to_str().unwrap());
    let p = out_dir(tag).join(Path::new(file).file_name().unwrap());
    std::fs::write(&p, s).unwrap();
    p
}

fn check(p: &Path) -> (i32, String) {
    let o = Command::new(ARMCTL)
        .args(["check", p.to_str().unwrap()])
        .output()
        .unwrap();
    (
        o.status.code().unwrap(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_trajectory_near_a_singularity_is_refused_at_load() {
    // Five-bar: the end point lifted to y = 0.489 m stretches both legs (reach 0.49 m).
    let p = variant(
        "sing-fb",
        "experiments/task/five_bar_task_pd.toml",
        "x_to = [0.04, 0.33]",
        "x_to = [0.0, 0.489]",
    );
    let (code, err) = check(&p);
    assert_eq!(code, 2, "{err}");
    for w in ["trajectory", "at t = ", "type-1", "measure"] {
        assert!(err.contains(w), "{w:?} not in {err}");
    }
    // 3-RRR: turning the platform to phi = 1.2 rad drives its distal links towards concurrency.
    let p = variant(
        "sing-rrr3",
        "experiments/task/rrr3_task_pd.toml",
        "x_to = [0.03, 0.02, 0.1]",
        "x_to = [0.0, 0.0, 1.2]",
    );
    let (code, err) = check(&p);
    assert_eq!(code, 2, "{err}");
    for w in ["trajectory", "at t = ", "type-2", "measure"] {
        assert!(err.contains(w), "{w:?} not in {err}");
    }
    assert!(err.starts_with(&format!("{}:", p.display())), "{err}");
}

#[test]
fn a_leg_pushed_straight_at_run_time_sends_the_controller_safe() {
    // Five-bar holding (0, 0.3) under weak task-space PD (K_p = 20 N/m) against a constant
    // disturbance of +-1 N m on the actuated joints: it drifts until a leg stretches, the
    // task model reports the type-1 singularity, and the controller latches its safe state.
    let p = variant(
        "sing-run",
        "experiments/task/five_bar_task_pd.toml",
        "kp = [2000.0, 2000.0]      # N/m\nkd = [80.0, 80.0]          # N s/m",
        "kp = [20.0, 20.0]\nkd = [5.0, 5.0]",
    );
    let mut s = std::fs::read_to_string(&p).unwrap();
    let i = s.find("[trajectory]").unwrap();
    s.truncate(i);
    s.push_str(
        "[trajectory]\nkind = \"hold\"\nx = [0.0, 0.3]\n\n[conditions]\ndisturbance = { kind = \"constant\", torque = [1.0, -1.0] }\n",
    );
    s = s.replace("duration_s = 4", "duration_s = 3");
    std::fs::write(&p, s).unwrap();
    let out = out_dir("sing-run-out");
    let inst = instance("sing-run");
    let o = Command::new(ARMCTL)
        .args(["run", p.to_str().unwrap(), "--lockstep", "--instance", &inst, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // A run that ends in a latched safe state is a runtime fault: exit 1.
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_no_leftovers(&inst);
    let s = read_summary(&out);
    let sf = &s.safety;
    assert_eq!(sf.final_state, "safe (near a singularity)", "{:?}", sf.reasons);
    assert!(sf.final_safe_latched);
    assert_eq!(sf.reasons.get("near a singularity"), Some(&1), "{:?}", sf.reasons);
    let ev = events(&s);
    let fault = ev
        .iter()
        .find(|(_, k, _)| k == "law_fault")
        .unwrap_or_else(|| panic!("no law fault in {ev:?}"));
    assert!(fault.2.contains("near a type-1"), "{fault:?}");
    assert!(fault.2.contains("measure"), "{fault:?}");
    // Not at once: the disturbance had to push the end point there first.
    let t = s.safety.events[0].t;
    assert!(t > 0.5, "safe at t = {t}");
}

#[test]
fn a_bad_task_is_refused_with_its_location_and_key() {
    let p = variant(
        "badtask-frame",
        "experiments/task/panda_task_passivity.toml",
        "frame = \"panda_hand_tcp\"",
        "frame = \"panda_gripper\"",
    );
    let (code, err) = check(&p);
    assert_eq!(code, 2, "{err}");
    let want = format!("{}:20:9: task.frame: \"panda_gripper\" is not a link", p.display());
    assert!(err.contains(&want), "{err}");
    assert!(err.contains("panda_hand_tcp"), "the error lists the links: {err}");

    let p = variant(
        "badtask-posture",
        "experiments/task/five_bar_task_pd.toml",
        "[controller]",
        "[task]\nposture = [2.4, 0.7]\n\n[controller]",
    );
    let (code, err) = check(&p);
    assert_eq!(code, 2, "{err}");
    let loc = format!("{}:", p.display());
    assert!(err.starts_with(&loc), "{err}");
    let rest = &err[loc.len()..];
    let mut parts = rest.splitn(3, ':');
    let (line, col) = (parts.next().unwrap(), parts.next().unwrap());
    assert!(line.parse::<u32>().is_ok() && col.parse::<u32>().is_ok(), "{err}");
    assert!(
        rest.contains("task.posture: the task has 2 coordinates for 2 joints"),
        "{err}"
    );
}

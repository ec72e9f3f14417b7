//! First motion of a real arm (`[trajectory] kind = "move_to"`): the controller holds the pose of
//! the first state it receives, then moves to a named pose along a minimum-jerk path. Load-time
//! errors of the shipped Panda scenario, and a lockstep run of the real binaries: no torque jump at
//! the start (the first command is the gravity torque at the measured pose), the pose reached, no
//! safety event.

mod common;
use arm_core::model::{pad, ArmModel};
use common::*;
use scenario::{ConfigError, TrajectorySpec};
use std::path::{Path, PathBuf};
use std::process::Command;

const SHIPPED: &str = "first_motion_panda.toml";
const READY: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn shipped_text() -> String {
    std::fs::read_to_string(scenario(SHIPPED)).unwrap()
}

/// The shipped text with `from` replaced by `to` (which must occur), parsed as if it were the
/// shipped file (so the URDF path resolves).
fn parse_variant(from: &str, to: &str) -> Result<scenario::Scenario, ConfigError> {
    let text = shipped_text();
    assert!(text.contains(from), "{from:?} not in {SHIPPED}");
    scenario::parse(&scenario(SHIPPED), &text.replacen(from, to, 1))
}

fn error_of(from: &str, to: &str) -> (ConfigError, String) {
    let e = parse_variant(from, to).expect_err("must be rejected");
    (e, shipped_text().replacen(from, to, 1))
}

/// 1-based line and column of the character right after the first occurrence of `before` in
/// `text` (`"move_s = "`: where its value starts).
fn after(text: &str, before: &str) -> (usize, usize) {
    let i = text
        .find(before)
        .unwrap_or_else(|| panic!("{before:?} not in the text"))
        + before.len();
    let line = text[..i].matches('\n').count() + 1;
    let col = i - text[..i].rfind('\n').map_or(0, |nl| nl + 1) + 1;
    (line, col)
}

/// `e` is `file:line:col: key: reason`, located at the value after `located_after`.
fn assert_error(e: &ConfigError, text: &str, key: &str, located_after: &str, says: &[&str]) {
    let shown = e.to_string();
    assert_eq!(e.key, key, "{shown}");
    assert_eq!((e.line, e.column), after(text, located_after), "{shown}");
    assert!(shown.starts_with(&format!("{}:{}:{}: {key}: ", e.file.display(), e.line, e.column)));
    for s in says {
        assert!(e.reason.contains(s), "{s:?} not in: {shown}");
    }
}

#[test]
fn the_shipped_first_motion_moves_to_ready_under_conservative_limits() {
    let s = scenario::load(&scenario(SHIPPED)).unwrap_or_else(|e| panic!("{e}"));
    let TrajectorySpec::MoveTo {
        pose,
        to,
        hold,
        duration,
    } = &s.trajectory
    else {
        panic!("not a move_to: {:?}", s.trajectory);
    };
    assert_eq!(
        (pose.as_str(), to.as_slice(), *hold, *duration),
        ("ready", &READY[..], 2.0, 15.0)
    );
    assert_eq!(s.poses["ready"], READY);
    // Torques at most half the actuators' effort limits, speeds under a quarter of the URDF's.
    for (j, l) in s.arm.limits().iter().enumerate() {
        assert!(
            s.safety.tau_max[j] <= 0.5 * l.tau_max,
            "joint {}: {:?}",
            j + 1,
            s.safety.tau_max
        );
        assert!(
            s.safety.qd_max[j] <= 0.25 * l.qd_max,
            "joint {}: {:?}",
            j + 1,
            s.safety.qd_max
        );
        assert!(s.safety.tau_rate_max[j].is_finite());
    }
    assert_eq!(s.safety.resume_after, None, "a first motion does not resume by itself");
    // The simulated arm starts off the trajectory's target.
    assert!(s.plant.q0.iter().zip(READY).any(|(a, b)| (a - b).abs() > 0.1));
}

#[test]
fn a_move_faster_than_qd_max_from_some_accepted_start_is_rejected_naming_the_joint() {
    // Joint 7: from q_min = -2.8473 to 0.785 is 3.6323 rad, 15/8 x 3.6323 / 13 s = 0.524 > 0.5.
    let (e, text) = error_of("move_s = 15.0", "move_s = 13.0");
    assert_error(
        &e,
        &text,
        "trajectory.move_s",
        "move_s = ",
        &[
            "joint 7 (panda_joint7)",
            "0.5239 rad/s exceeds safety.qd_max = 0.5",
            "move_s >= 13.62 s",
        ],
    );
    // At 13.7 s every joint is within it.
    parse_variant("move_s = 15.0", "move_s = 13.7").unwrap_or_else(|e| panic!("{e}"));
    // Narrower position limits bound the move closer: 2 s is then slow enough.
    let narrow = shipped_text()
        .lines()
        .map(|l| {
            let bound = |sign: f64| {
                let v: Vec<String> = READY.iter().map(|r| format!("{}", r + sign * 0.45)).collect();
                v.join(", ")
            };
            if l.starts_with("q_min") {
                format!("q_min = [{}]", bound(-1.0))
            } else if l.starts_with("q_max") {
                format!("q_max = [{}]", bound(1.0))
            } else if l.starts_with("move_s") {
                "move_s = 2.0".into()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    scenario::parse(&scenario(SHIPPED), &narrow).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn an_unknown_pose_is_rejected_with_the_poses_there_are() {
    let (e, text) = error_of("pose = \"ready\"", "pose = \"home\"");
    assert_error(
        &e,
        &text,
        "trajectory.pose",
        "pose = ",
        &["unknown pose \"home\"", "[poses] has ready"],
    );
    let (e, text) = error_of("[poses]\nready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", "");
    assert_error(
        &e,
        &text,
        "trajectory.pose",
        "pose = ",
        &["no pose is defined in [poses]"],
    );
}

#[test]
fn a_pose_of_the_wrong_length_or_outside_the_limits_is_rejected() {
    let ready = "ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]";
    let (e, text) = error_of(ready, "ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571]");
    assert_error(
        &e,
        &text,
        "poses.ready",
        "ready = ",
        &["needs 7 entries (one per joint), got 6"],
    );
    // Joint 4 of the Panda's URDF stops at -0.0698 rad.
    let (e, text) = error_of(ready, "ready = [0.0, -0.785, 0.0, -0.05, 0.0, 1.571, 0.785]");
    assert_error(
        &e,
        &text,
        "poses.ready",
        "ready = ",
        &["joint 4 (panda_joint4): -0.05 is outside the arm's joint limits [-3.0718, -0.0698]"],
    );
    // Inside the URDF's limits but not the controller's (0.05 rad inside them): the state at the
    // target would be rejected.
    let (e, text) = error_of(ready, "ready = [0.0, -0.785, 0.0, -0.1, 0.0, 1.571, 0.785]");
    assert_error(
        &e,
        &text,
        "trajectory.pose",
        "pose = ",
        &["joint 4 (panda_joint4): -0.1 is outside safety.q_min..q_max [-3.0218, -0.1198]"],
    );
    // A pose that is not a number array.
    let e = parse_variant(ready, "ready = \"up\"").expect_err("a string is not a pose");
    assert!(e.key.starts_with("poses"), "{e}");
}

#[test]
fn move_to_keys_are_checked() {
    let (e, text) = error_of("hold_s = 2.0", "hold_s = -1.0");
    assert_error(
        &e,
        &text,
        "trajectory.hold_s",
        "hold_s = ",
        &["must be finite and >= 0, got -1"],
    );
    let (e, text) = error_of("move_s = 15.0", "move_s = 0.0");
    assert_error(
        &e,
        &text,
        "trajectory.move_s",
        "move_s = ",
        &["must be a finite number > 0"],
    );
    let (e, _) = error_of("pose = \"ready\"\n", "");
    assert_eq!(e.key, "trajectory.pose", "{e}");
    assert!(e.reason.starts_with("missing"), "{e}");
    // `pose` belongs to move_to only.
    let (e, text) = error_of("kind = \"move_to\"", "kind = \"minimum_jerk\"");
    assert_error(
        &e,
        &text,
        "trajectory.pose",
        "pose = ",
        &["is not used by trajectory kind minimum_jerk"],
    );
}

#[test]
fn a_speed_limit_without_position_limits_cannot_bound_the_move() {
    // The Lewis arm declares no limits: with qd_max alone the distance from the unknown start,
    // and so the peak speed, has no bound.
    let lewis = std::fs::read_to_string(scenario("lewis_pd.toml")).unwrap();
    let i = lewis.find("[trajectory]").unwrap();
    let base = format!(
        "{}[poses]\nup = [1.0, 0.5]\n\n[trajectory]\nkind = \"move_to\"\npose = \"up\"\nmove_s = 4.0\n",
        &lewis[..i]
    );
    let file = scenario("lewis_pd.toml");
    let s = scenario::parse(&file, &base).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(s.trajectory, TrajectorySpec::MoveTo { hold, .. } if hold == 2.0));
    let text = format!("{base}\n[safety]\nqd_max = 1.0\n");
    let e = scenario::parse(&file, &text).expect_err("unbounded");
    assert_error(
        &e,
        &text,
        "trajectory.move_s",
        "move_s = ",
        &["joint 1 (q1)", "no finite safety.q_min/q_max"],
    );
    let text = format!("{base}\n[safety]\nqd_max = 1.0\nq_min = [-1.0, -1.0]\nq_max = [2.0, 2.0]\n");
    // 15/8 x max(1 - -1, 2 - 1) / 4 s = 0.9375 rad/s <= 1.
    scenario::parse(&file, &text).unwrap_or_else(|e| panic!("{e}"));
}

/// The shipped scenario shortened for a debug build (7-DOF dynamics are slow unoptimised): a
/// 0.3 s hold and a 2 s move within 0.45 rad of ready (the position limits narrowed so that the
/// load check allows it), 3 s in all, one RK4 step per period.
fn short_panda(dir: &Path) -> PathBuf {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda.urdf");
    let bound = |sign: f64| {
        let v: Vec<String> = READY.iter().map(|r| format!("{}", r + sign * 0.45)).collect();
        v.join(", ")
    };
    let text: Vec<String> = shipped_text()
        .lines()
        .map(|l| match l.split(" = ").next().unwrap_or("") {
            "name" => "name = \"first_motion_panda_short\"".into(),
            "urdf" => format!("urdf = {:?}", urdf.display().to_string()),
            "duration_s" => "duration_s = 3.0".into(),
            "substeps" => "substeps = 1".into(),
            "hold_s" => "hold_s = 0.3".into(),
            "move_s" => "move_s = 2.0".into(),
            "q_min" => format!("q_min = [{}]", bound(-1.0)),
            "q_max" => format!("q_max = [{}]", bound(1.0)),
            _ => l.to_string(),
        })
        .collect();
    let file = dir.join("first_motion_panda_short.toml");
    std::fs::write(&file, text.join("\n") + "\n").unwrap();
    file
}

#[test]
fn the_first_command_is_the_gravity_torque_at_the_measured_pose_and_the_arm_reaches_ready() {
    let out = out_dir("first-motion");
    let file = short_panda(&out);
    let s = scenario::load(&file).unwrap_or_else(|e| panic!("{e}"));
    let inst = instance("first-motion");
    let o = Command::new(ARMCTL)
        .args([
            "run",
            file.to_str().unwrap(),
            "--lockstep",
            "--instance",
            &inst,
            "--out",
        ])
        .arg(out.join("run"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_no_leftovers(&inst);
    let summary = read_summary(&out.join("run"));
    let safety = &summary.safety;
    assert_eq!(safety.final_state, "normal", "{safety:?}");
    for (counter, n) in [
        ("entered_safe", safety.entered_safe),
        ("rejected_states", safety.rejected_states),
        ("torque_clipped_ticks", safety.torque_clipped_ticks),
        ("torque_rate_clipped_ticks", safety.torque_rate_clipped_ticks),
    ] {
        assert_eq!(n, 0, "{counter}: {safety:?}");
    }

    let (layout, rows) = records::csv::Reader::<records::TraceRow>::read_all(&out.join("run/trace.csv")).unwrap();
    assert_eq!(layout.dof, 7);
    assert_eq!(rows.len() as u64, s.ticks() + 1);
    let max_diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);

    // The start: the arm where the plant put it, the trajectory starting there at rest.
    let first = &rows[0];
    let q0 = first.q.clone();
    assert_eq!(q0, s.plant.q0, "the plant starts at its q0");
    assert_eq!(first.q_des, q0, "q_d(0) is the measured pose");
    assert_eq!(first.qd_des, vec![0.0; 7]);
    // PD + gravity with q~ = 0 and q' = 0 commands g(q0): the arm is held, not pulled.
    let g0 = s.plant_model().gravity(&pad(&q0));
    let tau0 = first.tau.clone();
    assert!(
        max_diff(&tau0, &g0.as_slice()[..7]) < 1e-9,
        "tau(0) = {tau0:?}, g(q0) = {g0:?}"
    );
    // What a trajectory that assumed the arm at ready would have commanded instead:
    // g(q0) - K_p (q0 - ready), beyond the torque limit on a joint (a jerk, clipped).
    let kp = s.controller.get(scenario::laws::KP);
    let assumed: Vec<f64> = (0..7).map(|j| g0[j] - kp[j] * (q0[j] - READY[j])).collect();
    assert!(
        (0..7).any(|j| assumed[j].abs() > s.safety.tau_max[j]),
        "{assumed:?} within {:?}: the test would show nothing",
        s.safety.tau_max
    );
    // No jump anywhere after: the command changes smoothly (well under the rate limit).
    let steps = rows.windows(2).map(|w| max_diff(&w[0].tau, &w[1].tau));
    let max_step = steps.fold(0.0, f64::max);
    assert!(max_step < 0.1, "torque changed by {max_step} N m in one tick");

    // Held through the hold, then at ready at the end, at rest.
    let hold_end = rows.iter().find(|r| r.t >= 0.29).unwrap();
    assert_eq!(hold_end.q_des, q0);
    let last = rows.last().unwrap();
    let err = max_diff(&last.q, &READY);
    let speed = last.qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        err < 1e-3 && speed < 1e-2,
        "at the end: |q - ready| = {err}, |q'| = {speed}"
    );
    let peak = rows
        .iter()
        .map(|r| r.qd.iter().fold(0.0f64, |m, v| m.max(v.abs())))
        .fold(0.0, f64::max);
    eprintln!(
        "first motion: tau(0) = g(q0) to {:.1e}, largest torque step {max_step:.4} N m, peak |q'| {peak:.3} rad/s, final |q - ready| {err:.2e} rad",
        max_diff(&tau0, &g0.as_slice()[..7])
    );
    assert!(peak < s.safety.qd_max[0]);
}

//! `armctl bench compute`, task models: the per-tick parts a task-space law calls on a serial
//! arm, ns per call (fastest batch): the Panda's position task (7 joints, redundant) evaluated
//! (FK + J + J'q' + M_x + C_x + g_x, and the regressor laws' kinematic path), its reference lift with the joint regressor
//! Y(q, q', q'_r, q''_r), and J^T u + N^T tau_0; the UR5's pose task evaluated and its task
//! regressor; the Lewis arm's evaluation. States move along a small pattern so that no call
//! sees the same input twice in a row.

use arm_core::model::{pad, Arm, ArmModel, Joints, RigidBodyArm};
use arm_core::task::{TaskModel, TaskState, TaskVec};
use scenario::{serial_task_model, ArmSpec, ParameterSet, TaskKind, UrdfSpec};
use serde_json::{json, Value};
use std::hint::black_box;
use std::path::Path;
use transport::clock::now_ns;

const CALLS: u64 = if cfg!(test) { 200 } else { 20_000 };
const BATCHES: u32 = if cfg!(test) { 2 } else { 5 };
const PATTERN: usize = 64;

#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    pub what: &'static str,
    pub arm: &'static str,
    pub dof: usize,
    pub task_dim: usize,
    pub ns: f64,
}

fn urdf(robots: &Path, file: &str, joints: Option<Vec<String>>) -> Result<(ArmSpec, Arm), String> {
    let path = robots.join(file);
    let opts = urdf_model::LoadOptions {
        joints,
        ..Default::default()
    };
    let arm = urdf_model::load_arm(&path, &opts).map_err(|e| format!("{}: {e}", path.display()))?;
    let model = Arm::new(RigidBodyArm::new(arm.model.clone(), rbd::FrictionColumns::None));
    let spec = ArmSpec::Urdf(Box::new(UrdfSpec {
        file: path,
        arm,
        friction: rbd::FrictionColumns::None,
        allow_triangle_violation: false,
        parameters: ParameterSet::Full,
        theta_is_base: false,
    }));
    Ok((spec, model))
}

/// Fastest batch of `CALLS`, ns per call.
fn best_ns(mut f: impl FnMut(usize)) -> f64 {
    for k in 0..1000 {
        f(k % PATTERN);
    }
    let mut best = u64::MAX;
    for _ in 0..BATCHES {
        let t0 = now_ns();
        for k in 0..CALLS as usize {
            f(k % PATTERN);
        }
        best = best.min(now_ns().saturating_sub(t0));
    }
    best as f64 / CALLS as f64
}

fn pattern(q0: &[f64]) -> Vec<(Joints, Joints)> {
    (0..PATTERN)
        .map(|k| {
            let t = k as f64 / PATTERN as f64 * std::f64::consts::TAU;
            let q: Vec<f64> = q0
                .iter()
                .enumerate()
                .map(|(j, q)| q + 0.05 * (t + j as f64).sin())
                .collect();
            let qd: Vec<f64> = (0..q0.len()).map(|j| 0.3 * (t + 0.7 * j as f64).cos()).collect();
            (pad(&q), pad(&qd))
        })
        .collect()
}

fn row(what: &'static str, t: &dyn TaskModel, ns: f64) -> TaskRow {
    TaskRow {
        what,
        arm: t.kind(),
        dof: t.dof(),
        task_dim: t.task_dim(),
        ns,
    }
}

/// `robots`: the directory of the shipped URDFs.
pub fn run(robots: &Path) -> Result<Vec<TaskRow>, String> {
    let mut rows = Vec::new();
    let v = TaskVec::from_fn(|i, _| 0.1 * (i as f64 + 1.0));
    let mut st = TaskState::default();

    let (panda, model) = urdf(
        robots,
        "panda.urdf",
        Some((1..=7).map(|i| format!("panda_joint{i}")).collect()),
    )?;
    let mut t = serial_task_model(&panda, model, Some("panda_hand_tcp"), [0.0; 3], TaskKind::Position)?;
    let states = pattern(&[0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8]);
    let ns = best_ns(|k| {
        black_box(t.evaluate(&states[k].0, &states[k].1, &mut st)).ok();
    });
    rows.push(row("evaluate (FK, J, J'q', M_x, C_x, g_x)", t.as_ref(), ns));
    let ns = best_ns(|k| {
        black_box(t.evaluate_kinematics(&states[k].0, &states[k].1, &mut st)).ok();
    });
    rows.push(row("evaluate_kinematics (FK, J, J'q', M, M_x, J#)", t.as_ref(), ns));
    // What of it is the joint-space model (CRBA, the Coriolis matrix, gravity), for scale.
    let joint = urdf(
        robots,
        "panda.urdf",
        Some((1..=7).map(|i| format!("panda_joint{i}")).collect()),
    )?
    .1;
    let ns = best_ns(|k| {
        let (q, qd) = &states[k];
        black_box((joint.mass_matrix(q), joint.coriolis(q, qd), joint.gravity(q)));
    });
    rows.push(row("  of which M(q), C(q, q'), g(q)", t.as_ref(), ns));
    let ns = best_ns(|k| {
        let (q, qd) = &states[k];
        black_box(t.reference_regressor(&st, q, qd, &v, &v, qd));
    });
    rows.push(row(
        "reference lift + joint regressor Y(q, q', q'_r, q''_r)",
        t.as_ref(),
        ns,
    ));
    let ns = best_ns(|k| {
        black_box(t.joint_torque(&st, &v, &states[k].1));
    });
    rows.push(row("J^T u + N^T tau_0", t.as_ref(), ns));
    let ns = best_ns(|k| {
        let (q, qd) = &states[k];
        t.evaluate_kinematics(q, qd, &mut st).ok();
        let (y, qd_r) = t.reference_regressor(&st, q, qd, &v, &v, qd);
        black_box(y * t.theta());
        black_box(t.joint_torque(&st, &v, &qd_r));
    });
    rows.push(row(
        "evaluate_kinematics + lift + Y theta + J^T u + N^T tau_0 (a regressor law's model part)",
        t.as_ref(),
        ns,
    ));

    let (ur5, model) = urdf(robots, "ur5.urdf", None)?;
    let mut t = serial_task_model(&ur5, model, Some("tool0"), [0.0; 3], TaskKind::Pose)?;
    let states = pattern(&[0.3, -1.0, 1.5, -0.5, 1.2, 0.4]);
    let ns = best_ns(|k| {
        black_box(t.evaluate(&states[k].0, &states[k].1, &mut st)).ok();
    });
    rows.push(row("evaluate (pose task)", t.as_ref(), ns));
    let ns = best_ns(|k| {
        let (q, qd) = &states[k];
        black_box(t.task_regressor(&st, q, qd, &v, &v));
    });
    rows.push(row("task regressor Y_x", t.as_ref(), ns));

    let lewis = ArmSpec::Lewis {
        a1: 1.0,
        a2: 1.0,
        gravity: 9.8,
    };
    let mut t = serial_task_model(
        &lewis,
        lewis.model(&lewis.reference_theta()),
        None,
        [0.0; 3],
        TaskKind::Position,
    )?;
    let states = pattern(&[0.3, 1.0]);
    let ns = best_ns(|k| {
        black_box(t.evaluate(&states[k].0, &states[k].1, &mut st)).ok();
    });
    rows.push(row("evaluate", t.as_ref(), ns));
    Ok(rows)
}

pub fn to_json(rows: &[TaskRow]) -> Value {
    json!(rows
        .iter()
        .map(|r| json!({"what": r.what, "arm": r.arm, "dof": r.dof, "task_dim": r.task_dim, "ns_per_call": r.ns}))
        .collect::<Vec<_>>())
}

pub fn table(rows: &[TaskRow]) -> String {
    let mut out = format!("task models, ns per call (fastest of {BATCHES} x {CALLS} calls)\n");
    let w = rows.iter().map(|r| r.what.len()).max().unwrap_or(0);
    for r in rows {
        out.push_str(&format!(
            "{:<8} n={} m={}  {:<w$}  {:>8.1}\n",
            r.arm, r.dof, r.task_dim, r.what, r.ns
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn task_rows_run_on_the_shipped_robots() {
        // Timing is never asserted; every row is measured (a positive, finite number).
        let robots = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
        let rows = super::run(&robots).unwrap();
        assert_eq!(rows.len(), 9);
        assert!(rows.iter().all(|r| r.ns.is_finite() && r.ns > 0.0), "{rows:?}");
        assert!(super::table(&rows).contains("panda"));
    }
}

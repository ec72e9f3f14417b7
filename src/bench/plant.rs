//! `armctl bench plant`: per arm, in one run, the simulator's plant step (one period of RK4
//! substeps on the forward dynamics, [`Plant::step`] as plant-sim-node calls it), the arm's own
//! rigid-body algorithms and the scenario's control tick, so that every figure has its same-run
//! baselines beside it: the arm's own RNEA and the 2-DOF arm.
//!
//! Rows per scenario:
//! - `rbd`: the `rbd` algorithms on the arm's own n joints (URDF arms; for a hand-written arm,
//!   its twin `robots/<arm>.urdf` if there is one): RNEA, CRBA, ABA, the regressor.
//! - `Arm`: the padded model the nodes run ([`Arm`], 7 joints x 84 parameters): inverse
//!   dynamics M zeta + C xi + F xi + g, M(q), forward dynamics, Y, the tick of the scenario's
//!   law (as `bench compute` times it) and the plant step.
//! - hand-written arms also run `unpadded` (the model at its own static sizes, as every arm ran
//!   before the padding) and `Arm, URDF twin` (the same arm from `robots/<arm>.urdf` through
//!   `RigidBodyArm`, no friction columns): what the padding and the general model cost.
//!
//! Every figure is the fastest of [`BATCHES`] batches divided by the batch length (a shared VM
//! steals whole milliseconds at times; the minimum is the cost without interference). The state
//! moves along the scenario's desired trajectory from call to call, so nothing is hoisted, and
//! the plant steps from states on it under the torque that keeps it there. Nothing is asserted
//! about time (shared machines); the unit test only checks that every row runs and is finite.

use super::compute;
use arm_core::law::ControlLaw;
use arm_core::model::{pad_params, Arm, ArmModel, Experimental2Dof, LewisArm, Link1, SlotineLiArm, VecN, MAX_DOF};
use arm_core::sim::Plant;
use rbd::{FrictionColumns, JointMatrix, SerialModel, Workspace};
use scenario::laws::{keys, Dim};
use scenario::Scenario;
use scenario::{ArmSpec, UrdfSpec};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use transport::clock::now_ns;

/// Batches per figure; the fastest is reported.
pub const BATCHES: u32 = if cfg!(test) { 2 } else { 7 };
/// Calls per batch of the algorithms (the plant step: a tenth of it, each is ~20 of them).
pub const CALLS: u64 = if cfg!(test) { 20 } else { 10_000 };
/// States on the desired trajectory the calls cycle through.
const STATES: usize = 64;

/// ns per call of the four rigid-body algorithms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Algorithms {
    /// rbd: RNEA; a model: inverse dynamics M zeta + C xi + F xi + g (xi = q').
    pub rnea: f64,
    /// rbd: CRBA; a model: M(q).
    pub crba: f64,
    /// rbd: ABA; a model: forward dynamics.
    pub aba: f64,
    /// Y(q, q', xi, zeta).
    pub regressor: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlantRow {
    pub scenario: String,
    pub arm: String,
    /// `rbd`, `Arm`, `unpadded` or `Arm, URDF twin`.
    pub model: String,
    pub dof: usize,
    pub params: usize,
    pub algorithms: Algorithms,
    /// The scenario's law, one tick (`bench compute`'s batch figure); not for `rbd` rows.
    pub tick_ns: Option<f64>,
    /// One plant period (`substeps` RK4 steps); not for `rbd` rows.
    pub step_ns: Option<f64>,
    pub substeps: u32,
    /// Every torque, state and output was finite.
    pub finite: bool,
}

impl PlantRow {
    fn to_json(&self) -> Value {
        let a = &self.algorithms;
        json!({
            "scenario": self.scenario, "arm": self.arm, "model": self.model,
            "dof": self.dof, "params": self.params, "substeps": self.substeps,
            "rnea_ns": a.rnea, "crba_ns": a.crba, "aba_ns": a.aba, "regressor_ns": a.regressor,
            "tick_ns": self.tick_ns, "plant_step_ns": self.step_ns,
            "finite": self.finite,
        })
    }
}

/// Fastest batch, ns per call; `f(k)` is call k.
fn best_ns(calls: u64, mut f: impl FnMut(u64)) -> f64 {
    let mut k = 0u64;
    for _ in 0..calls.min(1000) {
        f(k);
        k += 1;
    }
    let mut best = u64::MAX;
    for _ in 0..BATCHES {
        let t0 = now_ns();
        for _ in 0..calls {
            f(k);
            k += 1;
        }
        best = best.min(now_ns().saturating_sub(t0));
    }
    best as f64 / calls as f64
}

/// (q, q', q'') on the scenario's desired trajectory, STATES samples one period apart.
fn states<const N: usize>(s: &Scenario) -> Vec<[VecN<N>; 3]> {
    let traj = s.build_trajectory::<N>();
    (0..STATES)
        .map(|k| {
            let d = traj.eval(k as f64 * s.period_s());
            [d.q, d.qd, d.qdd]
        })
        .collect()
}

/// (q, q', q'') at one call.
type State = [VecN<MAX_DOF>; 3];
/// One rbd call: workspace, state, an output that is checked for finiteness.
type RbdCall<'a> = dyn FnMut(&mut Workspace, &State, &mut [f64]) + 'a;

/// The rbd algorithms on `model`'s own joints.
fn rbd_algorithms(model: &SerialModel, friction: FrictionColumns, x: &[[VecN<MAX_DOF>; 3]]) -> (Algorithms, bool) {
    let n = model.dof();
    let mut ws = Workspace::new(model);
    let mut reg = rbd::Regressor::new(model, friction);
    let mut out = [0.0; MAX_DOF];
    let mut m = JointMatrix::zeros();
    let mut finite = true;
    let at = |k: u64| &x[k as usize % x.len()];
    let mut time = |f: &mut RbdCall| {
        let t = best_ns(CALLS, |k| {
            f(&mut ws, at(k), &mut out[..n]);
            black_box(&out);
        });
        finite &= out.iter().all(|v| v.is_finite());
        t
    };
    fn head(v: &VecN<MAX_DOF>, n: usize) -> &[f64] {
        &v.as_slice()[..n]
    }
    let a = Algorithms {
        rnea: time(&mut |ws, s, o| rbd::rnea(model, ws, head(&s[0], n), head(&s[1], n), head(&s[2], n), o)),
        crba: time(&mut |ws, s, o| {
            rbd::crba(model, ws, head(&s[0], n), &mut m);
            o[0] = m[(0, 0)];
        }),
        aba: time(&mut |ws, s, o| rbd::aba(model, ws, head(&s[0], n), head(&s[1], n), head(&s[2], n), o)),
        regressor: time(&mut |ws, s, o| {
            rbd::regressor(
                model,
                ws,
                head(&s[0], n),
                head(&s[1], n),
                head(&s[1], n),
                head(&s[2], n),
                &mut reg,
            );
            o[0] = reg.y[(0, 0)];
        }),
    };
    (a, finite)
}

/// The same four through a model (`Arm` or a hand-written one at its own sizes).
fn model_algorithms<const N: usize, const P: usize, M: ArmModel<N, P>>(
    model: &M,
    x: &[[VecN<N>; 3]],
) -> (Algorithms, bool) {
    let at = |k: u64| &x[k as usize % x.len()];
    let mut finite = true;
    let mut sink = |v: f64| {
        finite &= v.is_finite();
        black_box(v);
    };
    let a = Algorithms {
        rnea: best_ns(CALLS, |k| {
            let s = at(k);
            sink(model.inverse_dynamics(&s[0], &s[1], &s[1], &s[2])[0])
        }),
        crba: best_ns(CALLS, |k| sink(model.mass_matrix(&at(k)[0])[(0, 0)])),
        aba: best_ns(CALLS, |k| {
            let s = at(k);
            sink(model.forward_dynamics(&s[0], &s[1], &s[2]).map_or(f64::NAN, |a| a[0]))
        }),
        regressor: best_ns(CALLS, |k| {
            let s = at(k);
            sink(model.regressor(&s[0], &s[1], &s[1], &s[2])[(0, 0)])
        }),
    };
    (a, finite)
}

/// One plant period from states on the trajectory, under the torque that keeps the arm on it
/// (the truth's inverse dynamics there), as plant-sim-node steps.
fn plant_step<const N: usize, const P: usize, M: ArmModel<N, P>>(
    plant: &mut Plant<N, P, M>,
    x: &[[VecN<N>; 3]],
    period: f64,
) -> (f64, bool) {
    let tau: Vec<VecN<N>> = x
        .iter()
        .map(|s| plant.model.inverse_dynamics(&s[0], &s[1], &s[1], &s[2]))
        .collect();
    let mut ok = true;
    let t = best_ns((CALLS / 10).max(1), |k| {
        let i = k as usize % x.len();
        (plant.q, plant.qd) = (x[i][0], x[i][1]);
        ok &= plant.step(&tau[i], period).is_ok();
        black_box(&plant.q);
    });
    ok &= plant.q.iter().chain(plant.qd.iter()).all(|v| v.is_finite());
    (t, ok)
}

/// The scenario's law on `model`: ns per tick (`bench compute`'s batch figure).
fn tick<const N: usize, const P: usize, M: ArmModel<N, P>>(s: &Scenario, model: M, dof: usize) -> (f64, bool) {
    if s.controller.law.is_task_space() {
        // A task-space law runs on its task model, not on this one: `bench compute` times it.
        return (f64::NAN, true);
    }
    let mut law: Box<dyn ControlLaw<N>> = s.build_law(model);
    let traj = s.build_trajectory::<N>();
    let mut hist = arm_core::stats::Histogram::new();
    compute::measure::<N>(law.as_mut(), &traj, s.period_s(), 1, dof, &mut hist).0
}

/// The Arm row and the plant of a scenario (any arm), and its unpadded sibling.
fn model_row<const N: usize, const P: usize, M: ArmModel<N, P>>(
    s: &Scenario,
    label: &str,
    truth: M,
    controller: M,
) -> PlantRow {
    let x = states::<N>(s);
    let (algorithms, fa) = model_algorithms(&truth, &x);
    let (dof, params) = (truth.dof(), truth.n_params());
    let (tick_ns, ft) = tick(s, controller, dof);
    let mut plant = s.build_plant(truth);
    let (step_ns, fs) = plant_step(&mut plant, &x, s.period_s());
    PlantRow {
        scenario: s.name.clone(),
        arm: s.arm.name().to_string(),
        model: label.to_string(),
        dof,
        params,
        algorithms,
        tick_ns: Some(tick_ns),
        step_ns: Some(step_ns),
        substeps: s.plant.substeps,
        finite: fa && ft && fs,
    }
}

fn rbd_row(s: &Scenario, label: &str, model: &SerialModel, friction: FrictionColumns) -> PlantRow {
    let (algorithms, finite) = rbd_algorithms(model, friction, &states::<MAX_DOF>(s));
    PlantRow {
        scenario: s.name.clone(),
        arm: s.arm.name().to_string(),
        model: label.to_string(),
        dof: model.dof(),
        params: friction.columns(model.dof()),
        algorithms,
        tick_ns: None,
        step_ns: None,
        substeps: s.plant.substeps,
        finite,
    }
}

/// A hand-written arm at its own static sizes, at parameters `theta`.
fn own<const P: usize, M: ArmModel<2, P>>(mut m: M, theta: &[f64]) -> M {
    m.set_theta(&pad_params::<P>(theta));
    m
}

fn unpadded_row(s: &Scenario) -> Option<PlantRow> {
    let (pt, ct) = (&s.plant.theta, &s.controller.theta);
    const L: &str = "unpadded";
    Some(match &s.arm {
        ArmSpec::Link1 => {
            let m = |t: &[f64]| {
                let mut m = Link1::course();
                m.set_theta(&pad_params::<3>(t));
                m
            };
            model_row::<1, 3, _>(s, L, m(pt), m(ct))
        }
        ArmSpec::Lewis { a1, a2, gravity } => {
            let m = LewisArm {
                a1: *a1,
                a2: *a2,
                gravity: *gravity,
                ..LewisArm::lecture()
            };
            model_row::<2, 2, _>(s, L, own(m.clone(), pt), own(m, ct))
        }
        ArmSpec::SlotineLi => model_row::<2, 4, _>(
            s,
            L,
            own(SlotineLiArm::textbook(), pt),
            own(SlotineLiArm::textbook(), ct),
        ),
        ArmSpec::Experimental2Dof => model_row::<2, 4, _>(
            s,
            L,
            own(Experimental2Dof::illustrative(), pt),
            own(Experimental2Dof::illustrative(), ct),
        ),
        ArmSpec::Urdf(_) | ArmSpec::Parallel(_) => return None,
    })
}

/// The scenario with its hand-written arm replaced by `urdf` (no friction columns): the truth
/// at the URDF's values, the controller at 0.6 x them, every per-parameter gain its first value.
fn urdf_twin(s: &Scenario, urdf: &Path) -> Result<Scenario, String> {
    let opts = urdf_model::LoadOptions::default();
    let arm = urdf_model::load_arm(urdf, &opts).map_err(|e| e.to_string())?;
    if arm.model.dof() != s.dof() {
        return Err(format!(
            "{}: {} joints, the scenario's arm has {}",
            urdf.display(),
            arm.model.dof(),
            s.dof()
        ));
    }
    let friction = FrictionColumns::None;
    let mut t = s.clone();
    t.arm = ArmSpec::Urdf(Box::new(UrdfSpec {
        file: urdf.to_path_buf(),
        arm,
        friction,
        allow_triangle_violation: false,
        parameters: scenario::ParameterSet::Full,
        theta_is_base: false,
    }));
    let truth = t.arm.reference_theta();
    let p = truth.len();
    t.controller.theta = truth.iter().map(|v| 0.6 * v).collect();
    t.plant.theta = truth;
    let (ks, _) = keys(t.controller.law);
    for k in ks.iter().filter(|k| k.dim == Dim::Param) {
        if let Some(v) = t.controller.values.get_mut(k.name) {
            let first = v.first().copied().unwrap_or(0.0);
            *v = vec![first; p];
        }
    }
    t.controller.bounds = None;
    t.conditions.parameter_change = None;
    Ok(t)
}

/// `robots/<arm>.urdf` in the scenario's directory or the nearest one above it.
fn twin_file(s: &Scenario) -> Option<PathBuf> {
    let name = format!("{}.urdf", s.arm.name());
    s.file
        .parent()?
        .ancestors()
        .map(|d| d.join("robots").join(&name))
        .find(|f| f.is_file())
}

/// Every row of one scenario.
fn rows_of(s: &Scenario) -> Result<Vec<PlantRow>, String> {
    let mut rows = Vec::new();
    if let ArmSpec::Urdf(u) = &s.arm {
        let mut m = u.arm.model.clone();
        m.set_theta(&s.plant.theta, u.friction);
        rows.push(rbd_row(s, "rbd", &m, u.friction));
    }
    rows.push(model_row::<MAX_DOF, { arm_core::model::MAX_PARAMS }, Arm>(
        s,
        "Arm",
        s.plant_model(),
        s.controller_model(),
    ));
    if let Some(r) = unpadded_row(s) {
        rows.push(r);
        if let Some(urdf) = twin_file(s) {
            let t = urdf_twin(s, &urdf)?;
            if let ArmSpec::Urdf(u) = &t.arm {
                rows.push(rbd_row(&t, "rbd, URDF twin", &u.arm.model, u.friction));
            }
            rows.push(model_row::<MAX_DOF, { arm_core::model::MAX_PARAMS }, Arm>(
                &t,
                "Arm, URDF twin",
                t.plant_model(),
                t.controller_model(),
            ));
        }
    }
    Ok(rows)
}

pub fn run(files: &[PathBuf]) -> Result<Vec<PlantRow>, String> {
    let mut rows = Vec::new();
    for f in files {
        let s = scenario::load(f).map_err(|e| e.to_string())?;
        rows.extend(rows_of(&s)?);
    }
    Ok(rows)
}

/// The arm's own RNEA in this run: its `rbd` row (the twin's for a hand-written arm).
fn own_rnea(rows: &[PlantRow], r: &PlantRow) -> Option<f64> {
    rows.iter()
        .find(|o| o.scenario == r.scenario && o.model.starts_with("rbd"))
        .map(|o| o.algorithms.rnea)
}

pub fn table(rows: &[PlantRow]) -> String {
    let mut t = String::from(
        "ns per call (fastest batch); rbd rows: RNEA, CRBA, ABA, Y on the arm's own joints; model rows: \
         inverse dynamics, M(q), forward dynamics, Y through the model, the scenario's law tick and one \
         plant period (RK4 substeps)\n",
    );
    let _ = writeln!(
        t,
        "{:<26} {:<16} {:>2} {:>3} {:>8} {:>8} {:>8} {:>9} {:>8} {:>9} {:>5} {:>10} {:>10}",
        "scenario",
        "model",
        "n",
        "p",
        "rnea/ID",
        "crba/M",
        "aba/FD",
        "regressor",
        "tick",
        "step",
        "subst",
        "tick/rnea",
        "step/rnea"
    );
    let o = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0}"));
    for r in rows {
        let a = &r.algorithms;
        let base = own_rnea(rows, r);
        let ratio = |v: Option<f64>| match (v, base) {
            (Some(v), Some(b)) => format!("{:.1}", v / b),
            _ => "-".into(),
        };
        let _ = writeln!(
            t,
            "{:<26} {:<16} {:>2} {:>3} {:>8.0} {:>8.0} {:>8.0} {:>9.0} {:>8} {:>9} {:>5} {:>10} {:>10}{}",
            r.scenario,
            r.model,
            r.dof,
            r.params,
            a.rnea,
            a.crba,
            a.aba,
            a.regressor,
            o(r.tick_ns),
            o(r.step_ns),
            r.substeps,
            ratio(r.tick_ns),
            ratio(r.step_ns),
            if r.finite { "" } else { "  NON-FINITE" }
        );
    }
    t.push_str(&format!(
        "batches: fastest of {BATCHES} x {CALLS} calls ({} plant steps); ratios against the arm's own rbd RNEA of this run\n",
        (CALLS / 10).max(1)
    ));
    t
}

pub fn to_json(rows: &[PlantRow]) -> Value {
    json!({
        "benchmark": "plant",
        "what": "ns per call: rbd algorithms, the model's, the law tick, one plant period",
        "batches": BATCHES, "calls": CALLS,
        "rows": rows.iter().map(PlantRow::to_json).collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_runs_and_stays_finite() {
        // Timing is never asserted; only that each figure exists, is finite and the rows are
        // the ones the module doc promises: the Lewis arm has its unpadded and URDF-twin rows.
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let rows = run(&[root.join("config/lewis_slotine_li.toml")]).unwrap();
        let models: Vec<&str> = rows.iter().map(|r| r.model.as_str()).collect();
        assert_eq!(models, ["Arm", "unpadded", "rbd, URDF twin", "Arm, URDF twin"]);
        for r in &rows {
            assert!(r.finite, "{r:?}");
            let a = &r.algorithms;
            for v in [a.rnea, a.crba, a.aba, a.regressor] {
                assert!(v.is_finite() && v > 0.0, "{r:?}");
            }
            assert_eq!(r.tick_ns.is_some(), !r.model.starts_with("rbd"), "{r:?}");
        }
        assert_eq!((rows[0].params, rows[1].params, rows[3].params), (2, 2, 20));
        let text = table(&rows);
        assert_eq!(text.lines().count(), rows.len() + 3);
        assert_eq!(to_json(&rows)["rows"].as_array().unwrap().len(), rows.len());
    }
}

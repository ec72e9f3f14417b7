//! `armctl bench compute`: the cost of one control tick, law by law and arm by arm.
//!
//! For each scenario file the law and the trajectory are built exactly as the controller builds
//! them (`Scenario::controller_model` + `build_law` + `build_trajectory`), then every tick
//! `traj.eval(t)` + `law.compute(&input, dt)` is timed with [`now_ns`] around it. The measured
//! state is the desired trajectory plus a small deterministic, self-consistent error
//! (q~ = eps sin(w t + phi_j), q~' = eps w cos(w t + phi_j)), so the error is never zero and the
//! adaptive laws keep adapting. Nothing inside the timed loops allocates: the histogram is a
//! fixed array and the error pattern is a table on the stack, filled before timing starts.
//!
//! Besides the per-tick distribution (which includes one timer read), a batch of
//! [`BATCH_TICKS`] ticks is timed as a whole and divided by its length: the mean cost without
//! the timer overhead. The batch is repeated [`BATCH_REPEATS`] times and the fastest kept (a
//! shared VM steals whole milliseconds at times; the minimum is the cost without interference).
//! The overhead of the timer itself (two consecutive `now_ns` calls) is measured once per row.

use arm_core::law::{ControlLaw, LawInput};
use arm_core::model::{ArmModel, VecN, MAX_DOF};
use arm_core::stats::{Histogram, Percentiles};
use arm_core::trajectory::Trajectory;
use scenario::Scenario;
use serde_json::{json, Value};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use transport::clock::now_ns;

/// Ticks in one batch timed as a whole (fewer in the unit tests, which run unoptimised and
/// only check that every law runs).
pub const BATCH_TICKS: u64 = if cfg!(test) { 200 } else { 10_000 };
/// Batches timed; the fastest is reported.
pub const BATCH_REPEATS: u32 = if cfg!(test) { 2 } else { 5 };
/// Untimed ticks before measuring (caches, branch predictors, lazily sized state).
pub const WARMUP_TICKS: u64 = if cfg!(test) { 50 } else { 1_000 };
/// Pairs of timer reads measured for the timer overhead.
pub const TIMER_SAMPLES: u64 = 100_000;

/// Amplitude of the synthetic tracking error, rad.
const ERR_AMPLITUDE: f64 = 1e-2;
/// Length of the error pattern table (one period of the error signal, in ticks).
const PATTERN: usize = 256;

/// One scenario's compute cost, in nanoseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct ComputeRow {
    pub scenario: String,
    pub file: PathBuf,
    pub law: &'static str,
    pub arm: &'static str,
    pub dof: usize,
    /// Timed ticks in the histogram.
    pub ticks: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    /// Mean of the per-tick samples (includes one timer overhead each).
    pub mean_ns: f64,
    /// Fastest of [`BATCH_REPEATS`] batches of [`BATCH_TICKS`] ticks, divided by [`BATCH_TICKS`]:
    /// the mean cost without timer overhead.
    pub batch_mean_ns: f64,
    /// Timer overhead measured just before this row: two consecutive `now_ns` calls.
    pub timer: TimerOverhead,
    /// Every torque computed was finite (a law that diverged would time NaN arithmetic).
    pub finite: bool,
}

/// Cost of reading the clock: the difference of two consecutive `now_ns()` calls, ns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimerOverhead {
    pub samples: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

impl TimerOverhead {
    fn from(p: &Percentiles) -> Self {
        Self {
            samples: p.count,
            p50_ns: p.p50,
            p99_ns: p.p99,
            max_ns: p.max,
            mean_ns: p.mean,
        }
    }

    pub fn to_json(self) -> Value {
        json!({
            "samples": self.samples,
            "p50_ns": self.p50_ns,
            "p99_ns": self.p99_ns,
            "max_ns": self.max_ns,
            "mean_ns": self.mean_ns,
        })
    }
}

impl ComputeRow {
    pub fn to_json(&self) -> Value {
        json!({
            "scenario": self.scenario,
            "file": self.file.display().to_string(),
            "law": self.law,
            "arm": self.arm,
            "dof": self.dof,
            "ticks": self.ticks,
            "p50_ns": self.p50_ns,
            "p99_ns": self.p99_ns,
            "p999_ns": self.p999_ns,
            "max_ns": self.max_ns,
            "mean_ns": self.mean_ns,
            "batch_ticks": BATCH_TICKS,
            "batch_repeats": BATCH_REPEATS,
            "batch_mean_ns": self.batch_mean_ns,
            "timer_overhead": self.timer.to_json(),
            "finite": self.finite,
        })
    }
}

/// All rows as one JSON document.
pub fn to_json(rows: &[ComputeRow]) -> Value {
    json!({
        "benchmark": "compute",
        "what": "traj.eval(t) + law.compute(&input, dt) per tick, ns",
        "rows": rows.iter().map(ComputeRow::to_json).collect::<Vec<_>>(),
    })
}

/// Measure the timer overhead: `samples` pairs of consecutive `now_ns()` calls.
pub fn timer_overhead(samples: u64) -> TimerOverhead {
    let mut h = Histogram::new();
    for _ in 0..samples {
        let a = now_ns();
        let b = now_ns();
        h.record(b.saturating_sub(a));
    }
    TimerOverhead::from(&h.percentiles())
}

/// Time every scenario of `files` over `ticks` ticks (plus warm-up and the batches).
pub fn run(files: &[PathBuf], ticks: u64) -> Result<Vec<ComputeRow>, String> {
    if ticks == 0 {
        return Err("ticks must be > 0".into());
    }
    let mut rows = Vec::with_capacity(files.len());
    for f in files {
        let s = scenario::load(f).map_err(|e| e.to_string())?;
        rows.push(bench_scenario(&s, f, ticks));
    }
    Ok(rows)
}

fn bench_scenario(s: &Scenario, file: &Path, ticks: u64) -> ComputeRow {
    let timer = timer_overhead(TIMER_SAMPLES);
    let m = bench(s, ticks);
    let p = m.hist.percentiles();
    ComputeRow {
        scenario: s.name.clone(),
        file: file.to_path_buf(),
        law: s.controller.law.name(),
        arm: s.arm.name(),
        dof: s.dof(),
        ticks: p.count,
        p50_ns: p.p50,
        p99_ns: p.p99,
        p999_ns: p.p999,
        max_ns: p.max,
        mean_ns: p.mean,
        batch_mean_ns: m.batch_mean_ns,
        timer,
        finite: m.finite,
    }
}

struct Measured {
    hist: Box<Histogram>,
    batch_mean_ns: f64,
    finite: bool,
}

/// Every arm runs as one model type, padded to MAX_DOF joints, exactly as in the controller.
fn bench(s: &Scenario, ticks: u64) -> Measured {
    let dof = s.controller_model().dof();
    let mut law = s.controller_law().expect("checked at load");
    let traj = s.build_trajectory::<MAX_DOF>();
    let mut hist = Box::new(Histogram::new());
    let (batch_mean_ns, finite) = measure::<MAX_DOF>(law.as_mut(), &traj, s.period_s(), ticks, dof, &mut hist);
    Measured {
        hist,
        batch_mean_ns,
        finite,
    }
}

/// The synthetic tracking error: one period of (q~, q~') per joint, in ticks.
struct ErrorPattern<const N: usize> {
    q: [VecN<N>; PATTERN],
    qd: [VecN<N>; PATTERN],
}

impl<const N: usize> ErrorPattern<N> {
    /// The error on the first `dof` joints (padded ones stay at zero error, as in a run).
    fn new(dt: f64, dof: usize) -> Self {
        let w = std::f64::consts::TAU / (PATTERN as f64 * dt);
        let mut p = Self {
            q: [VecN::<N>::zeros(); PATTERN],
            qd: [VecN::<N>::zeros(); PATTERN],
        };
        for k in 0..PATTERN {
            let t = k as f64 * dt;
            for j in 0..dof.min(N) {
                let phase = 0.7 * j as f64;
                p.q[k][j] = ERR_AMPLITUDE * (w * t + phase).sin();
                p.qd[k][j] = ERR_AMPLITUDE * w * (w * t + phase).cos();
            }
        }
        p
    }
}

/// One tick: desired state, measured state = desired + error, law. Allocation-free.
#[inline(always)]
fn tick<const N: usize>(
    law: &mut dyn ControlLaw<N>,
    traj: &Trajectory<N>,
    err: &ErrorPattern<N>,
    k: u64,
    dt: f64,
) -> VecN<N> {
    let t = k as f64 * dt;
    let i = (k % PATTERN as u64) as usize;
    let desired = traj.eval(t);
    let input = LawInput {
        t,
        q: desired.q + err.q[i],
        qd: desired.qd + err.qd[i],
        desired,
    };
    law.compute(&input, dt).tau
}

/// Warm up, record `ticks` timed ticks into `hist`, then time the batches. Returns the batch
/// mean in ns and whether every torque was finite. Nothing after the pattern table allocates.
pub(super) fn measure<const N: usize>(
    law: &mut dyn ControlLaw<N>,
    traj: &Trajectory<N>,
    dt: f64,
    ticks: u64,
    dof: usize,
    hist: &mut Histogram,
) -> (f64, bool) {
    let err = Box::new(ErrorPattern::<N>::new(dt, dof));
    let mut finite = true;
    let mut k = 0u64;
    // The first tick sees dt = 0 (as in the controller); afterwards the nominal period.
    let first = tick(law, traj, &err, k, 0.0);
    finite &= first.iter().all(|x| x.is_finite());
    k += 1;
    while k < WARMUP_TICKS {
        let tau = tick(law, traj, &err, k, dt);
        finite &= tau.iter().all(|x| x.is_finite());
        k += 1;
    }
    for _ in 0..ticks {
        let t0 = now_ns();
        let tau = tick(law, traj, &err, k, dt);
        let t1 = now_ns();
        black_box(&tau);
        hist.record(t1.saturating_sub(t0));
        finite &= tau.iter().all(|x| x.is_finite());
        k += 1;
    }
    let mut best = u64::MAX;
    for _ in 0..BATCH_REPEATS {
        let t0 = now_ns();
        let mut acc = VecN::<N>::zeros();
        for _ in 0..BATCH_TICKS {
            acc += tick(law, traj, &err, k, dt);
            k += 1;
        }
        let t1 = now_ns();
        black_box(&acc);
        finite &= acc.iter().all(|x| x.is_finite());
        best = best.min(t1.saturating_sub(t0));
    }
    (best as f64 / BATCH_TICKS as f64, finite)
}

/// The rows as an aligned text table, with the timer overhead underneath.
pub fn table(rows: &[ComputeRow]) -> String {
    let headers = [
        "scenario", "law", "arm", "dof", "ticks", "p50", "p99", "p99.9", "max", "mean", "batch", "timer",
    ];
    let mut cells: Vec<[String; 12]> = Vec::with_capacity(rows.len());
    for r in rows {
        cells.push([
            if r.finite {
                r.scenario.clone()
            } else {
                format!("{} (NON-FINITE tau)", r.scenario)
            },
            r.law.to_string(),
            r.arm.to_string(),
            r.dof.to_string(),
            r.ticks.to_string(),
            r.p50_ns.to_string(),
            r.p99_ns.to_string(),
            r.p999_ns.to_string(),
            r.max_ns.to_string(),
            format!("{:.1}", r.mean_ns),
            format!("{:.1}", r.batch_mean_ns),
            r.timer.p50_ns.to_string(),
        ]);
    }
    let mut width = headers.map(str::len);
    for row in &cells {
        for (w, c) in width.iter_mut().zip(row.iter()) {
            *w = (*w).max(c.len());
        }
    }
    // Text columns left-aligned, numbers right-aligned.
    let text_cols = 3;
    let line = |cols: &[&str]| -> String {
        let mut s = String::new();
        for (i, c) in cols.iter().enumerate() {
            if i > 0 {
                s.push_str("  ");
            }
            if i < text_cols {
                s.push_str(&format!("{c:<w$}", w = width[i]));
            } else {
                s.push_str(&format!("{c:>w$}", w = width[i]));
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = String::from("compute per tick (traj.eval + law.compute), ns\n");
    out.push_str(&line(&headers));
    for row in &cells {
        out.push_str(&line(&row.iter().map(String::as_str).collect::<Vec<_>>()));
    }
    out.push_str(&format!(
        "p50..mean: one tick timed with now_ns() around it (includes one timer overhead); batch: fastest of \
         {BATCH_REPEATS} x {BATCH_TICKS} ticks / {BATCH_TICKS} (no timer overhead); timer: p50 of now_ns(); now_ns()\n"
    ));
    if let Some(t) = rows.iter().map(|r| r.timer).min_by_key(|t| t.p50_ns) {
        out.push_str(&format!(
            "timer overhead (two consecutive now_ns calls, {} samples): p50 {} p99 {} max {} mean {:.1} ns\n",
            t.samples, t.p50_ns, t.p99_ns, t.max_ns, t.mean_ns
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Vec<PathBuf> {
        scenario::files::shipped(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config")).unwrap()
    }

    #[test]
    fn every_shipped_scenario_runs_and_stays_finite() {
        // Timing is never asserted (shared VMs); only that every law runs and the report renders.
        let files = shipped();
        let rows = run(&files, 200).unwrap();
        assert_eq!(rows.len(), files.len());
        for r in &rows {
            assert_eq!(r.ticks, 200, "{}", r.scenario);
            assert!(r.finite, "{}: non-finite torque", r.scenario);
            assert_eq!(r.timer.samples, TIMER_SAMPLES, "{}", r.scenario);
            // The figures against their same-run baseline (the timer) are numbers, not 0 or NaN.
            let ratio = r.batch_mean_ns / r.timer.mean_ns;
            assert!(
                ratio.is_finite() && ratio > 0.0,
                "{}: batch / timer = {ratio}",
                r.scenario
            );
            assert!(r.mean_ns.is_finite() && r.mean_ns > 0.0, "{}", r.scenario);
        }
        let text = table(&rows);
        assert!(text.contains("timer overhead"));
        let json = to_json(&rows);
        assert_eq!(json["rows"].as_array().unwrap().len(), rows.len());
        assert!(json["rows"][0]["timer_overhead"]["p50_ns"].is_u64());
    }

    /// A law that does nothing but count what the bench hands it.
    struct Counting {
        calls: u64,
        zero_dt: u64,
        nominal_dt: u64,
        max_err: f64,
        min_err: f64,
    }

    impl ControlLaw<2> for Counting {
        fn id(&self) -> arm_core::law::LawId {
            arm_core::law::LawId::ALL[0]
        }
        fn compute(&mut self, input: &LawInput<2>, dt: f64) -> arm_core::law::LawOutput<2> {
            self.calls += 1;
            if dt == 0.0 {
                self.zero_dt += 1;
            } else if (dt - 1e-3).abs() < 1e-15 {
                self.nominal_dt += 1;
            }
            let e = (input.q - input.desired.q).amax();
            self.max_err = self.max_err.max(e);
            self.min_err = self.min_err.min(e);
            arm_core::law::LawOutput {
                tau: input.q - input.desired.q,
                s: input.qd - input.desired.qd,
            }
        }
    }

    #[test]
    fn the_bench_times_every_tick_it_says_on_a_state_with_an_error() {
        // What is measured: warm-up, then `ticks` timed ticks into the histogram, then the
        // batches; the law always sees the synthetic error (never zero, never above its
        // amplitude) and dt = 0 only on its first call.
        let s = scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/lewis_slotine_li.toml")).unwrap();
        let traj = s.build_trajectory::<2>();
        let mut law = Counting {
            calls: 0,
            zero_dt: 0,
            nominal_dt: 0,
            max_err: 0.0,
            min_err: f64::INFINITY,
        };
        let mut hist = Histogram::new();
        let ticks = 321;
        let (batch_mean, finite) = measure::<2>(&mut law, &traj, 1e-3, ticks, 2, &mut hist);
        assert_eq!(hist.count(), ticks);
        let total = WARMUP_TICKS + ticks + u64::from(BATCH_REPEATS) * BATCH_TICKS;
        assert_eq!(law.calls, total);
        assert_eq!((law.zero_dt, law.nominal_dt), (1, total - 1));
        assert!(law.max_err <= ERR_AMPLITUDE * (1.0 + 1e-12) && law.max_err > 0.5 * ERR_AMPLITUDE);
        // Two joints out of phase: the larger |q~| is never zero.
        assert!(law.min_err > 0.1 * ERR_AMPLITUDE, "{}", law.min_err);
        assert!(finite && batch_mean.is_finite() && batch_mean > 0.0);
    }
}

//! What the figures draw besides the traces: the plant's true parameters over time (a step at
//! a payload or parameter change) and the events of a run (safe state entered and left, the
//! change, torque saturation) as marks on every time axis.

use super::svg::{Mark, MarkKind};
use records::RunSummary;
use scenario::Scenario;

/// The true parameters in the controller's parameters as a step function: (from t, theta),
/// the first from t = 0 (`[plant] theta`), then the scenario's change if it has one.
pub fn truth_steps(s: Option<&Scenario>) -> Vec<(f64, Vec<f64>)> {
    let Some(s) = s else {
        return Vec::new();
    };
    let mut steps = vec![(0.0, s.controller_truth())];
    if let Some((at, theta)) = &s.conditions.parameter_change {
        steps.push((*at, s.arm.controller_theta(theta)));
    }
    steps
}

/// Parameter `k` of `steps` over [t0, t1] as the corners of its step function, divided by `by`.
pub fn step_points(steps: &[(f64, Vec<f64>)], k: usize, t0: f64, t1: f64, by: f64) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for (i, (from, theta)) in steps.iter().enumerate() {
        let v = theta[k] / by;
        let start = from.max(t0);
        let end = steps.get(i + 1).map_or(t1, |n| n.0.min(t1));
        if start > t1 || end < start {
            continue;
        }
        pts.extend([(start, v), (end, v)]);
    }
    pts
}

/// Whether parameter `k` changes over the run.
pub fn changes(steps: &[(f64, Vec<f64>)], k: usize) -> bool {
    steps.windows(2).any(|w| w[0].1[k] != w[1].1[k])
}

/// Ticks apart (in trajectory time) that still count as one saturation span.
const SPAN_GAP_S: f64 = 0.02;

/// The marks of one run: its safety events (summary.json), the scenario's change and the
/// spans of ticks whose trace flags say the plant saturated the torque.
pub fn run_marks(run: &str, sm: &RunSummary, s: Option<&Scenario>, t: &[f64], flags: &[u32]) -> Vec<Mark> {
    let mut out = Vec::new();
    for e in &sm.safety().events {
        let kind = match e.kind.as_str() {
            "safe" => MarkKind::SafeEntry,
            "resumed" => MarkKind::SafeExit,
            _ => continue,
        };
        let (at, detail) = (e.t, &e.detail);
        out.push(Mark {
            t0: at,
            t1: at,
            kind,
            label: format!("{run}: {} at t={at:.3} s {detail}", kind.class()),
        });
    }
    if let Some((at, _)) = s.and_then(|s| s.conditions.parameter_change.as_ref()) {
        out.push(Mark {
            t0: *at,
            t1: *at,
            kind: MarkKind::ParameterChange,
            label: format!("{run}: true parameters change at t={at:.3} s"),
        });
    }
    let saturated = controller_node::trace_flags::SATURATED;
    let mut span: Option<(f64, f64)> = None;
    for (tk, f) in t.iter().zip(flags) {
        if f & saturated == 0 {
            continue;
        }
        span = match span {
            Some((a, b)) if tk - b <= SPAN_GAP_S => Some((a, *tk)),
            Some((a, b)) => {
                out.push(saturation(run, a, b));
                Some((*tk, *tk))
            }
            None => Some((*tk, *tk)),
        };
    }
    if let Some((a, b)) = span {
        out.push(saturation(run, a, b));
    }
    out
}

fn saturation(run: &str, a: f64, b: f64) -> Mark {
    Mark {
        t0: a,
        t1: b,
        kind: MarkKind::Saturation,
        label: format!("{run}: torque saturated from t={a:.3} to {b:.3} s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_function_has_the_value_of_each_step_over_its_interval() {
        // m2 from 2 to 3 kg at 5 s, normalised by the first: 1 then 1.5.
        let steps = vec![(0.0, vec![0.8, 2.0]), (5.0, vec![0.8, 3.0])];
        assert_eq!(
            step_points(&steps, 1, 0.0, 10.0, 2.0),
            vec![(0.0, 1.0), (5.0, 1.0), (5.0, 1.5), (10.0, 1.5)]
        );
        // A run that ended before the change never sees it.
        assert_eq!(step_points(&steps, 1, 0.0, 4.0, 1.0), vec![(0.0, 2.0), (4.0, 2.0)]);
        assert!(changes(&steps, 1) && !changes(&steps, 0));
    }
}

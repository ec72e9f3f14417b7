//! The numbers a sweep compares, from one run's summary: the tail error (max |q~| over the last
//! 20 % of the run, per joint and over the joints), the RMS error, the peak |tau| and the final
//! estimate error |theta^ - theta| (Euclidean norm over the parameters, where the summary
//! knows the truth; against the truth at the end of the run, so after a parameter change or a
//! payload the scenario makes during the run: the summary's `true` is the plant's initial one).

use records::Summary;

/// One run's outcome.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    pub tail_max: Vec<f64>,
    /// max over joints of `tail_max`.
    pub tail_max_all: f64,
    pub rms: Vec<f64>,
    /// sqrt of the mean over joints of rms^2 (the RMS of the whole error vector per joint).
    pub rms_all: f64,
    pub tau_peak: Vec<f64>,
    pub tau_peak_all: f64,
    /// |theta^(T) - theta| (NaN where the truth is not known).
    pub estimate_error: f64,
    pub ticks: u64,
    pub ended_by: String,
    pub fault: Option<String>,
}

fn max(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    // NaN (a blown-up run) wins: it must not hide behind a finite joint.
    v.iter().copied().fold(f64::NEG_INFINITY, |a, b| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            a.max(b)
        }
    })
}

/// The controller's parameters of the plant at the end of the run, when a parameter change (a
/// payload) happens during it; `None`: the summary's truth holds to the end.
pub fn final_truth(s: &scenario::Scenario) -> Option<Vec<f64>> {
    match &s.conditions.parameter_change {
        Some((at, theta)) if *at <= s.duration_s => Some(s.arm.controller_theta(theta)),
        _ => None,
    }
}

impl Metrics {
    /// From the summary; `truth`, when given, replaces the summary's (see [`final_truth`]).
    pub fn of(s: &Summary, truth: Option<&[f64]>) -> Self {
        let t = &s.tracking;
        let rms_all = if t.rms_rad.is_empty() {
            f64::NAN
        } else {
            (t.rms_rad.iter().map(|r| r * r).sum::<f64>() / t.rms_rad.len() as f64).sqrt()
        };
        let e = &s.estimates;
        // An empty summary truth: the estimates are not model parameters (nothing to compare).
        let truth = truth.filter(|_| !e.truth.is_empty()).unwrap_or(&e.truth);
        let estimate_error = if !truth.is_empty() && truth.len() == e.final_.len() {
            e.final_
                .iter()
                .zip(truth)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        } else {
            f64::NAN
        };
        Self {
            tail_max: t.tail_max_abs_rad.clone(),
            tail_max_all: max(&t.tail_max_abs_rad),
            rms: t.rms_rad.clone(),
            rms_all,
            tau_peak: t.tau_peak_nm.clone(),
            tau_peak_all: max(&t.tau_peak_nm),
            estimate_error,
            ticks: s.ticks,
            ended_by: s.ended_by.clone(),
            fault: s.fault.clone(),
        }
    }
}

/// What a sweep's table and figures show of each run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    TailMax,
    Rms,
    TauPeak,
    EstimateError,
}

impl Metric {
    pub const ALL: [Metric; 4] = [Metric::TailMax, Metric::Rms, Metric::TauPeak, Metric::EstimateError];

    pub fn of(self, m: &Metrics) -> f64 {
        match self {
            Metric::TailMax => m.tail_max_all,
            Metric::Rms => m.rms_all,
            Metric::TauPeak => m.tau_peak_all,
            Metric::EstimateError => m.estimate_error,
        }
    }
    /// Column name in sweep.csv / sweep.json.
    pub fn column(self) -> &'static str {
        match self {
            Metric::TailMax => "tail_max",
            Metric::Rms => "rms",
            Metric::TauPeak => "tau_peak",
            Metric::EstimateError => "estimate_error",
        }
    }
    /// Heading with its unit.
    pub fn label(self) -> &'static str {
        match self {
            Metric::TailMax => "tail max |q~| [rad]",
            Metric::Rms => "RMS |q~| [rad]",
            Metric::TauPeak => "peak |tau| [N m]",
            Metric::EstimateError => "|theta^ - theta|",
        }
    }
}

/// Mean, standard deviation (population), min and max of the finite values; `n` counts them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// `None` when no value is finite.
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Option<Self> {
        let v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(Self {
            n: v.len(),
            mean,
            std,
            min,
            max,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_come_from_the_summary_fields() {
        let mut s = Summary::default();
        s.tracking.tail_max_abs_rad = vec![1e-3, 4e-3];
        s.tracking.rms_rad = vec![3.0, 4.0];
        s.tracking.tau_peak_nm = vec![50.0, 20.0];
        s.estimates.final_ = vec![1.0, 2.0];
        s.estimates.truth = vec![4.0, 6.0];
        let m = Metrics::of(&s, None);
        assert_eq!(m.tail_max_all, 4e-3);
        assert_eq!(m.tau_peak_all, 50.0);
        assert!((m.rms_all - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(m.estimate_error, 5.0);
        // The truth after a change, when given.
        assert_eq!(Metrics::of(&s, Some(&[1.0, 2.0])).estimate_error, 0.0);
        // No truth: not known, not zero.
        s.estimates.truth.clear();
        assert!(Metrics::of(&s, None).estimate_error.is_nan());
        assert!(Metrics::of(&s, Some(&[1.0, 2.0])).estimate_error.is_nan());
        // A NaN joint is not hidden by the max.
        s.tracking.tail_max_abs_rad = vec![f64::NAN, 1.0];
        assert!(Metrics::of(&s, None).tail_max_all.is_nan());
    }

    #[test]
    fn the_truth_at_the_end_is_the_changed_one_when_the_change_happens_in_the_run() {
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/experiments/payload_change/payload_slotine_li.toml");
        let mut s = scenario::load(&file).unwrap();
        assert_eq!(final_truth(&s), Some(vec![0.8, 3.45]), "m2 +50 % at 5 s of 10");
        s.duration_s = 4.0;
        assert_eq!(final_truth(&s), None, "the run ends before the change");
    }

    #[test]
    fn spread_skips_non_finite_values() {
        let s = Spread::of([1.0, 3.0, f64::NAN]).unwrap();
        assert_eq!((s.n, s.mean, s.std, s.min, s.max), (2, 2.0, 1.0, 1.0, 3.0));
        assert!(Spread::of([f64::NAN]).is_none());
    }
}

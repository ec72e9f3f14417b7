//! Property-based fuzzing of the controller's safety logic: state validation, output limits and
//! the safe-state supervisor, with arbitrary f64 (NaN, inf, subnormal, huge) and counters.

use arm_core::model::VecN;
use arm_core::safety::{Field, OutputLimits, Rejection, Resume, SafeReason, StateLimits, Supervisor, Transition};
use proptest::prelude::*;

/// `n` cases from a fixed seed, so CI is reproducible; `PROPTEST_CASES` and `PROPTEST_RNG_SEED`
/// from the environment for a longer or a different hunt (a failure prints its minimal input, to
/// be kept as a regression in malformed.rs).
fn cases(n: u32) -> ProptestConfig {
    let n = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(n);
    let default = ProptestConfig::default();
    let rng_seed = match std::env::var_os("PROPTEST_RNG_SEED") {
        Some(_) => default.rng_seed,
        None => proptest::test_runner::RngSeed::Fixed(0x0a_c7_1c),
    };
    ProptestConfig {
        cases: n,
        failure_persistence: None,
        rng_seed,
        ..default
    }
}

/// Any f64, biased to the edge cases and to values that fall inside the limits.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -3.0f64..3.0,
        2 => any::<f64>(),
        2 => prop::sample::select(vec![
            f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN, f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE, 5e-324, -5e-324, 0.0, -0.0, 1e300, -1e300, 1.0, -1.0, 2.0, -2.0, 10.0, -10.0,
        ]),
    ]
}

/// A non-NaN limit (finite or infinite).
fn limit(lo: f64, hi: f64, inf: f64) -> impl Strategy<Value = f64> {
    prop_oneof![4 => lo..hi, 1 => Just(inf), 1 => Just(lo), 1 => Just(hi)]
}

/// A limit >= 0: in [0, hi), zero, infinite or the largest finite.
fn non_negative(hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![4 => 0.0..hi, 1 => Just(0.0), 1 => Just(f64::INFINITY), 1 => Just(f64::MAX)]
}

fn state_limits() -> impl Strategy<Value = StateLimits<2>> {
    (
        [limit(-4.0, 0.5, f64::NEG_INFINITY), limit(-4.0, 0.5, f64::NEG_INFINITY)],
        [limit(-0.5, 4.0, f64::INFINITY), limit(-0.5, 4.0, f64::INFINITY)],
        [limit(0.0, 20.0, f64::INFINITY), limit(0.0, 20.0, f64::INFINITY)],
    )
        .prop_map(|(lo, hi, qd)| StateLimits {
            dof: 2,
            q_min: VecN::<2>::from(lo),
            q_max: VecN::<2>::from(hi),
            qd_max: VecN::<2>::from(qd),
        })
}

/// The sequence number and the last accepted one: often adjacent, sometimes at the u64 edges.
fn seqs() -> impl Strategy<Value = (u64, Option<u64>)> {
    prop_oneof![
        (any::<u64>(), any::<Option<u64>>()),
        (any::<u64>(), -2i64..=2).prop_map(|(last, d)| (last.wrapping_add_signed(d), Some(last))),
        (
            prop::sample::select(vec![0u64, 1, u64::MAX - 1, u64::MAX]),
            prop::option::of(prop::sample::select(vec![0u64, 1, u64::MAX - 1, u64::MAX]))
        ),
    ]
}

/// The specification of `StateLimits::check`, written out: dof and lengths, then per joint
/// finiteness (q before qd), q within [q_min, q_max], |qd| <= qd_max, then the sequence.
fn expected(l: &StateLimits<2>, dof: u32, seq: u64, last: Option<u64>, q: &[f64], qd: &[f64]) -> Result<(), Rejection> {
    if dof != 2 || q.len() < 2 || qd.len() < 2 {
        return Err(Rejection::WrongDof { got: dof });
    }
    for j in 0..2 {
        if !q[j].is_finite() {
            return Err(Rejection::NonFinite {
                field: Field::Q,
                joint: j,
                value: q[j],
            });
        }
        if !qd[j].is_finite() {
            return Err(Rejection::NonFinite {
                field: Field::Qd,
                joint: j,
                value: qd[j],
            });
        }
        if !(l.q_min[j]..=l.q_max[j]).contains(&q[j]) {
            return Err(Rejection::OutOfLimits {
                field: Field::Q,
                joint: j,
                value: q[j],
                lo: l.q_min[j],
                hi: l.q_max[j],
            });
        }
        if qd[j].abs() > l.qd_max[j] {
            let m = l.qd_max[j];
            return Err(Rejection::OutOfLimits {
                field: Field::Qd,
                joint: j,
                value: qd[j],
                lo: -m,
                hi: m,
            });
        }
    }
    match last {
        Some(last) if seq <= last => Err(Rejection::Sequence { got: seq, last }),
        _ => Ok(()),
    }
}

/// `Rejection` compares NaN values as unequal: compare the Debug text instead.
fn same(a: &Result<(), Rejection>, b: &Result<(), Rejection>) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

proptest! {
    #![proptest_config(cases(2000))]

    #[test]
    fn state_check_accepts_exactly_the_valid_states(
        l in state_limits(),
        dof in prop_oneof![4 => Just(2u32), 1 => 0u32..8, 1 => any::<u32>()],
        (seq, last) in seqs(),
        q in prop::collection::vec(float(), 0..=7),
        qd in prop::collection::vec(float(), 0..=7),
    ) {
        let got = l.check(dof, seq, last, &q, &qd);
        let want = expected(&l, dof, seq, last, &q, &qd);
        prop_assert!(same(&got, &want), "got {got:?}, want {want:?}");
        // Accepted <=> dof 2, all finite, within limits, seq after the last one.
        let valid = dof == 2
            && q.len() >= 2
            && qd.len() >= 2
            && q[..2].iter().chain(&qd[..2]).all(|x| x.is_finite())
            && (0..2).all(|j| l.q_min[j] <= q[j] && q[j] <= l.q_max[j] && qd[j].abs() <= l.qd_max[j])
            && last.is_none_or(|last| seq > last);
        prop_assert_eq!(got.is_ok(), valid);
        if let Err(r) = got {
            prop_assert!(!r.to_string().is_empty());
        }
    }

    #[test]
    fn state_check_with_full_wire_arrays(
        l in state_limits(),
        (seq, last) in seqs(),
        q in prop::array::uniform7(float()),
        qd in prop::array::uniform7(float()),
    ) {
        // As on the wire: [f64; MAX_DOF] with dof = 2; entries past the dof are ignored.
        let got = l.check(2, seq, last, &q, &qd);
        let want = expected(&l, 2, seq, last, &q[..2], &qd[..2]);
        prop_assert!(same(&got, &want), "got {got:?}, want {want:?}");
    }

    #[test]
    fn output_limits_bound_every_non_nan_torque(
        tau_max in prop::array::uniform2(non_negative(500.0)),
        rate_max in prop::array::uniform2(non_negative(1e5)),
        ticks in prop::collection::vec(([float(), float()], prop_oneof![4 => Just(1e-3), 2 => float()]), 1..30),
    ) {
        let mut lim = OutputLimits::<2>::new(VecN::<2>::from(tau_max), VecN::<2>::from(rate_max));
        let mut last: Option<VecN<2>> = None;
        let mut clipped = 0u64;
        for (tau, dt) in ticks {
            let tau = VecN::<2>::from(tau);
            let (out, clip) = lim.apply(&tau, dt);
            clipped += u64::from(clip);
            for j in 0..2 {
                if tau[j].is_nan() {
                    // Passed through (the supervisor's non-finite-torque rule catches it).
                    prop_assert!(out[j].is_nan());
                    continue;
                }
                prop_assert!(out[j].abs() <= tau_max[j], "|{}| > {} (tau {}, dt {dt})", out[j], tau_max[j], tau[j]);
                if let Some(prev) = last {
                    let step = rate_max[j] * dt;
                    if dt > 0.0 && prev[j].is_finite() && step.is_finite() {
                        let tol = 4.0 * f64::EPSILON * out[j].abs().max(prev[j].abs());
                        prop_assert!((out[j] - prev[j]).abs() <= step + tol,
                            "rate: {} -> {} over dt {dt} with rate_max {}", prev[j], out[j], rate_max[j]);
                    }
                }
            }
            if !clip {
                prop_assert_eq!(format!("{out:?}"), format!("{tau:?}"), "unclipped output differs from the input");
            }
            last = Some(out);
        }
        prop_assert!(lim.clipped_ticks + lim.rate_clipped_ticks >= clipped);
        prop_assert!(lim.clipped_ticks.max(lim.rate_clipped_ticks) <= clipped);
    }

    #[test]
    fn supervisor_transitions_follow_the_resume_rule(
        resume in prop_oneof![(0u32..5).prop_map(Resume::AfterGood), Just(Resume::Never)],
        events in prop::collection::vec(prop::option::of(prop::sample::select(vec![
            SafeReason::Stale, SafeReason::BadState, SafeReason::Estimates, SafeReason::NonFiniteTorque,
        ])), 0..60),
    ) {
        let mut s = Supervisor::new(resume);
        let mut entered = 0u64;
        let mut good_run = 0u32;
        for ev in events {
            let before = s.safe();
            let latched = matches!(before, Some(SafeReason::Estimates | SafeReason::NonFiniteTorque));
            match ev {
                Some(r) => {
                    good_run = 0;
                    let t = s.fault(r);
                    prop_assert!(s.safe().is_some(), "a fault always leaves the supervisor safe");
                    if let Some(t) = t {
                        prop_assert_eq!(t, Transition::EnteredSafe(r));
                        prop_assert!(!latched && before != Some(r));
                        // From normal, or a stronger (latching) reason taking over.
                        let strong = matches!(r, SafeReason::Estimates | SafeReason::NonFiniteTorque);
                        prop_assert!(before.is_none() || strong, "{:?} replaced {:?}", r, before);
                        entered += u64::from(before.is_none());
                    } else {
                        prop_assert_eq!(s.safe(), before);
                    }
                }
                None => {
                    let t = s.good_sample();
                    if before.is_some() {
                        good_run += 1;
                    }
                    match t {
                        Some(t) => {
                            prop_assert_eq!(t, Transition::Resumed);
                            prop_assert!(!latched && before.is_some());
                            let Resume::AfterGood(n) = resume else {
                                return Err(TestCaseError::fail("resumed under Resume::Never"));
                            };
                            prop_assert!(good_run >= n.max(1), "resumed after {good_run} good samples, rule {n}");
                            prop_assert_eq!(s.safe(), None);
                            good_run = 0;
                        }
                        None => prop_assert_eq!(s.safe(), before),
                    }
                }
            }
            if latched {
                prop_assert_eq!(s.safe(), before, "estimate and torque faults latch with their reason");
            }
        }
        prop_assert_eq!(s.entered, entered);
    }
}

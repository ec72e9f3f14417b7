//! The inertia check's sweep covers every joint. The shipped hand-written arms cannot show it:
//! their M(q) depends on q2 alone (lewis, slotine_li) or on q2 - q1 (experimental_2dof), which
//! the old sweep of the last joint already covered. So these tests give the sweep synthetic
//! M(q) that are indefinite only where a non-last joint, or several joints together, moved.

use scenario::inertia::{
    configurations, first_indefinite, grid_steps, max_configurations, JointRange, MAX_CONFIGURATIONS, STEPS,
};
use std::f64::consts::{PI, TAU};

/// Positive definite by Cholesky (M = L L^T with L_ii > 0).
fn cholesky_ok(m: &[Vec<f64>]) -> bool {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s = m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    true
}

/// M = identity with h coupling joints `a` and `b`: eigenvalues 1 +- h (and 1), so M is
/// positive definite exactly when |h| < 1.
fn coupled(n: usize, a: usize, b: usize, h: f64) -> Vec<Vec<f64>> {
    let mut m: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    m[a][b] = h;
    m[b][a] = h;
    m
}

/// What the check did before: the last joint over a turn in 5 degree steps, the others at 0.
fn last_joint_only<const N: usize>(pd: impl Fn(&[f64; N]) -> bool) -> Option<[f64; N]> {
    (0..72).find_map(|k| {
        let mut q = [0.0; N];
        q[N - 1] = k as f64 * TAU / 72.0;
        (!pd(&q)).then_some(q)
    })
}

#[test]
fn an_inertia_indefinite_only_when_the_first_joint_moves_is_found() {
    // 2 joints; h = 1.3 cos(q1 - 2) > 1 only for |q1 - 2| < acos(1/1.3) = 0.69 rad.
    let pd = |q: &[f64; 2]| cholesky_ok(&coupled(2, 0, 1, 1.3 * (q[0] - 2.0).cos()));
    assert_eq!(last_joint_only(pd), None, "the old sweep is blind to it");
    let q = first_indefinite([JointRange::Turn; 2], pd).expect("found");
    assert!(!pd(&q));
    assert!((q[0] - 2.0).abs() < (1.0 / 1.3_f64).acos(), "{q:?}");
}

#[test]
fn an_inertia_indefinite_only_when_two_joints_move_together_is_found() {
    // 3 joints; h = 1.5 sin q2 sin q3: zero whenever either is at home, so no axis sweep finds
    // it; the grid (17 values per joint) does.
    let pd = |q: &[f64; 3]| cholesky_ok(&coupled(3, 0, 2, 1.5 * q[1].sin() * q[2].sin()));
    assert_eq!(last_joint_only(pd), None);
    let q = first_indefinite([JointRange::Turn; 3], pd).expect("found");
    assert!((1.5 * q[1].sin() * q[2].sin()).abs() > 1.0, "{q:?}");
}

#[test]
fn at_seven_joints_the_random_samples_reach_between_the_grid_lines() {
    // Indefinite only for q4 in (0.8, 1.5) and q6 in (2.3, 3.1) together: the 3-value grid
    // (0, 2.09, 4.19 rad) has no value of q4 there, and moving one joint alone never gets there.
    let inside = |q: &[f64; 7]| (0.8..1.5).contains(&q[3]) && (2.3..3.1).contains(&q[5]);
    let pd = |q: &[f64; 7]| cholesky_ok(&coupled(7, 3, 5, if inside(q) { 1.2 } else { 0.5 }));
    assert_eq!(grid_steps(7), 3);
    let on_grid_or_axis = configurations([JointRange::Turn; 7]).take(7 * STEPS + 3usize.pow(7));
    assert!(on_grid_or_axis.into_iter().all(|q| pd(&q)));
    let q = first_indefinite([JointRange::Turn; 7], pd).expect("found by a random sample");
    assert!(inside(&q), "{q:?}");
}

#[test]
fn a_positive_definite_inertia_passes_the_whole_sweep() {
    // A 7-joint M = I + 0.9 (sin q2 ... ) coupling: |h| <= 0.9 everywhere.
    let q = first_indefinite([JointRange::Turn; 7], |q| {
        cholesky_ok(&coupled(7, 1, 6, 0.9 * q[2].sin() * (q[4] - q[6]).cos()))
    });
    assert_eq!(q, None);
}

#[test]
fn limited_joints_are_swept_between_their_limits_both_included() {
    // Indefinite only at the upper limit of joint 1 (a prismatic joint at full extension).
    let ranges = [JointRange::Between(-0.2, 0.5), JointRange::Turn];
    let pd = |q: &[f64; 2]| cholesky_ok(&coupled(2, 0, 1, if q[0] >= 0.5 - 1e-12 { 1.1 } else { 0.0 }));
    let q = first_indefinite(ranges, pd).expect("found at the limit");
    assert!((q[0] - 0.5).abs() < 1e-12, "{q:?}");
    assert!(configurations(ranges).all(|q| (-0.2..=0.5).contains(&q[0])));
}

/// Distinct values of joint `j` over the sweep, at 1e-9 rad.
fn distinct<const N: usize>(j: usize) -> usize {
    let mut v: Vec<f64> = configurations([JointRange::Turn; N]).map(|q| q[j]).collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v.len()
}

#[test]
fn the_sweep_is_bounded_and_moves_every_joint_in_five_degree_steps() {
    fn check<const N: usize>() {
        let n = configurations([JointRange::Turn; N]).count();
        assert!(n <= max_configurations(N) && n <= MAX_CONFIGURATIONS, "{N} joints: {n}");
        for j in 0..N {
            // The random samples add values for N >= 3; the turn in 5 degree steps is always there.
            let d = distinct::<N>(j);
            assert!(d >= STEPS, "{N} joints, joint {j}: {d} values");
            let mut on_axis = configurations([JointRange::Turn; N])
                .filter(|q| (0..N).all(|i| i == j || q[i] == 0.0))
                .map(|q| (q[j] / (TAU / STEPS as f64)).round() as usize)
                .collect::<Vec<_>>();
            on_axis.sort();
            on_axis.dedup();
            assert_eq!(on_axis, (0..STEPS).collect::<Vec<_>>(), "{N} joints, joint {j}");
        }
    }
    check::<1>();
    check::<2>();
    check::<3>();
    check::<4>();
    check::<5>();
    check::<6>();
    check::<7>();
}

#[test]
fn two_joints_are_swept_on_the_full_five_degree_grid() {
    let cells: std::collections::BTreeSet<(i64, i64)> = configurations([JointRange::Turn; 2])
        .map(|q| {
            let k = |x: f64| (x / (TAU / STEPS as f64)).round() as i64;
            (k(q[0]), k(q[1]))
        })
        .collect();
    assert_eq!(cells.len(), STEPS * STEPS);
    assert!(configurations([JointRange::Turn; 2]).all(|q| q.iter().all(|x| (0.0..TAU).contains(x))));
    // pi itself is on the grid (72 is even): a singular pose at q = pi is not skipped.
    assert!(configurations([JointRange::Turn; 2]).any(|q| (q[0] - PI).abs() < 1e-12 && (q[1] - PI).abs() < 1e-12));
}

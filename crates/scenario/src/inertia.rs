//! The configurations at which a scenario's parameter sets must give a positive definite
//! inertia matrix M(q; theta). M of a serial arm depends on every joint but (usually) the
//! first, jointly, so the check sweeps all of them, bounded in cost since it runs at load:
//!
//! 1. each joint alone over [`STEPS`] values, the others at home (fine in one joint);
//! 2. a full grid over all joints with as many values per joint as [`GRID_BUDGET`] allows
//!    (for N <= 2 that is [`STEPS`] per joint, and 1. and 3. add nothing);
//! 3. [`RANDOM_SAMPLES`] seeded random configurations (off the grid's lines, where a coarse
//!    grid at 5 to 7 joints cannot look).
//!
//! At most N·STEPS + GRID_BUDGET + RANDOM_SAMPLES evaluations (see [`MAX_CONFIGURATIONS`]).

use arm_core::rng::SplitMix64;
use std::f64::consts::TAU;

/// Values of one joint alone: 5 degree steps over a turn.
pub const STEPS: usize = 72;
/// Configurations of the full grid at most: a 72 x 72 grid for 2 joints, 17 values per joint
/// for 3, ..., 3 for 7.
pub const GRID_BUDGET: usize = STEPS * STEPS;
/// Seeded random configurations (for N >= 3).
pub const RANDOM_SAMPLES: usize = 1024;
/// The bound on the sweep's length for `n` joints.
pub const fn max_configurations(n: usize) -> usize {
    n * STEPS + GRID_BUDGET + RANDOM_SAMPLES
}
/// The bound for any arm of the contract.
pub const MAX_CONFIGURATIONS: usize = max_configurations(msgs::MAX_DOF);

/// The values one joint takes in the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointRange {
    /// A revolute joint without limits: M is 2 pi-periodic in it, so one turn [0, 2 pi) covers it.
    Turn,
    /// From `lo` to `hi`, both included (a joint with limits, a prismatic joint).
    Between(f64, f64),
}

impl JointRange {
    /// The `i`-th of `k` evenly spaced values.
    fn step(self, i: usize, k: usize) -> f64 {
        match self {
            JointRange::Turn => i as f64 * TAU / k as f64,
            JointRange::Between(lo, hi) if k > 1 => lo + (hi - lo) * i as f64 / (k - 1) as f64,
            JointRange::Between(lo, hi) => 0.5 * (lo + hi),
        }
    }
    /// At `u` in [0, 1) of the range.
    fn at(self, u: f64) -> f64 {
        match self {
            JointRange::Turn => u * TAU,
            JointRange::Between(lo, hi) => lo + (hi - lo) * u,
        }
    }
    /// Where the joint stays while another one sweeps: zero, or the nearest limit.
    fn home(self) -> f64 {
        match self {
            JointRange::Turn => 0.0,
            JointRange::Between(lo, hi) => 0.0_f64.clamp(lo.min(hi), hi.max(lo)),
        }
    }
}

/// Values per joint of the full grid for `n` joints: the largest k <= STEPS with k^n <= GRID_BUDGET.
pub fn grid_steps(n: usize) -> usize {
    let fits = |k: usize| {
        (0..n)
            .try_fold(1usize, |acc, _| acc.checked_mul(k))
            .is_some_and(|c| c <= GRID_BUDGET)
    };
    (1..=STEPS).take_while(|&k| fits(k)).last().unwrap_or(1)
}

/// Every configuration of the sweep, in order (axis sweeps, grid, random samples).
pub fn configurations<const N: usize>(ranges: [JointRange; N]) -> impl Iterator<Item = [f64; N]> {
    let k = grid_steps(N);
    // With STEPS values per joint in the grid, it holds the axis sweeps and leaves no gaps.
    let coarse = k < STEPS;
    let home = ranges.map(JointRange::home);
    let axes = (0..if coarse { N } else { 0 }).flat_map(move |j| {
        (0..STEPS).map(move |i| {
            let mut q = home;
            q[j] = ranges[j].step(i, STEPS);
            q
        })
    });
    let cells = if N == 0 { 0 } else { k.pow(N as u32) };
    let grid = (0..cells).map(move |mut c| {
        std::array::from_fn(|j| {
            let i = c % k;
            c /= k;
            ranges[j].step(i, k)
        })
    });
    let mut rng = SplitMix64::new(0x1e_e71a);
    let random =
        (0..if coarse { RANDOM_SAMPLES } else { 0 }).map(move |_| std::array::from_fn(|j| ranges[j].at(rng.unit())));
    axes.chain(grid).chain(random)
}

/// The first configuration of the sweep at which `positive_definite(q)` is false, if any.
pub fn first_indefinite<const N: usize>(
    ranges: [JointRange; N],
    mut positive_definite: impl FnMut(&[f64; N]) -> bool,
) -> Option<[f64; N]> {
    configurations(ranges).find(|q| !positive_definite(q))
}

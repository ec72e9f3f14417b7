//! Base (identifiable) parameters: the smallest set of combinations of theta that the torques
//! depend on (Gautier & Khalil 1990, "Direct calculation of minimum set of inertial parameters
//! of serial robots"; numerically, Gautier 1991, "Numerical calculation of the base inertial
//! parameters of robots").
//!
//! Stack the regressor at N random states into W (N n x p). Its rank r is the number of base
//! parameters. QR with column pivoting, W P = Q [R_11 R_12; 0 ~0], picks r independent columns
//! W_1 = Q_1 R_11; the others are W_2 = Q_1 R_12 = W_1 beta with beta = R_11⁻¹ R_12, so
//! W theta = W_1 (theta_1 + beta theta_2): theta_b = K theta with K = [1 beta] Pᵀ, and
//! Y = Y_b K at every state, Y_b the independent columns of Y. Made once at start (this module
//! allocates); applying it ([`BaseParameters::base_theta`], [`BaseParameters::select`]) does not.

use nalgebra::DMatrix;

use crate::model::{JointKind, SerialModel};
use crate::regressor::{regressor, FrictionColumns, Regressor, RegressorMatrix};
use crate::sample::Rng;
use crate::workspace::Workspace;

/// How the regressor is sampled and the rank decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseOptions {
    /// Random states stacked; 0 picks enough for 4 times as many rows as columns.
    pub states: usize,
    pub seed: u64,
    /// |R_kk| <= tolerance |R_00| counts as zero (pivoting makes |R_kk| decrease).
    pub tolerance: f64,
}

impl Default for BaseOptions {
    fn default() -> Self {
        Self {
            states: 0,
            seed: 0x6a_5e,
            tolerance: 1e-9,
        }
    }
}

/// The base parameters of one column layout: theta_b = K theta, Y_b = Y's independent columns.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseParameters {
    /// p, the columns of the full regressor.
    pub columns: usize,
    /// r, the number of base parameters.
    pub rank: usize,
    /// The columns of Y that make Y_b, ascending (theta_b's order).
    pub independent: Vec<usize>,
    /// K, r x p: theta_b = K theta; row k is 1 at `independent[k]` plus what the dependent
    /// columns regroup onto it.
    pub combination: DMatrix<f64>,
    /// |R_kk| in pivoting order, through the first one below the tolerance if any (the gap
    /// between entries rank - 1 and rank shows how clear-cut the rank is).
    pub diagonal: Vec<f64>,
}

/// Samples the regressor of `model` (with `friction`'s columns) at random states and computes
/// its base parameters. Joint positions are drawn within the joint's limits where they are
/// finite, else in [-pi, pi] (revolute) or [-0.5, 0.5] m (prismatic); velocities and
/// accelerations in [-2, 2].
pub fn base_parameters(model: &SerialModel, friction: FrictionColumns, options: BaseOptions) -> BaseParameters {
    let n = model.dof();
    let p = friction.columns(n);
    let states = if options.states == 0 {
        (4 * p).div_ceil(n)
    } else {
        options.states
    };
    let mut ws = Workspace::new(model);
    let mut y = Regressor::new(model, friction);
    let mut rng = Rng::new(options.seed);
    let mut w = DMatrix::zeros(states * n, p);
    let (mut q, mut qd, mut xi, mut zeta) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..states {
        for (i, j) in model.joints.iter().enumerate() {
            let half = if j.kind == JointKind::Revolute {
                std::f64::consts::PI
            } else {
                0.5
            };
            let (lo, hi) = (j.limits.q_min.max(-half), j.limits.q_max.min(half));
            q[i] = if lo < hi {
                rng.range(lo, hi)
            } else {
                rng.range(-half, half)
            };
        }
        for v in [&mut qd, &mut xi, &mut zeta] {
            rng.fill(v, 2.0);
        }
        regressor(model, &mut ws, &q, &qd, &xi, &zeta, &mut y);
        w.view_mut((k * n, 0), (n, p)).copy_from(&y.y.view((0, 0), (n, p)));
    }
    from_stacked(w, options.tolerance)
}

/// Gautier's numerical step on a stacked regressor W (rows: samples, columns: parameters):
/// Householder QR with column pivoting (Businger & Golub 1965: at step k the remaining column
/// of largest norm), numerical rank, and K.
pub fn from_stacked(mut w: DMatrix<f64>, tolerance: f64) -> BaseParameters {
    let (rows, p) = w.shape();
    let mut perm: Vec<usize> = (0..p).collect();
    let mut diagonal = Vec::new();
    let mut rank = 0;
    for k in 0..rows.min(p) {
        // Norms of what is left of each column below row k, recomputed (no downdating error).
        let (best, norm) = (k..p)
            .map(|j| (j, w.view((k, j), (rows - k, 1)).norm()))
            .fold((k, -1.0), |a, b| if b.1 > a.1 { b } else { a });
        if k > 0 && norm <= tolerance * diagonal[0] || norm == 0.0 {
            diagonal.push(norm);
            break;
        }
        w.swap_columns(k, best);
        perm.swap(k, best);
        // Householder reflection H = 1 - 2 u uᵀ taking column k's tail to (alpha, 0, ...).
        let x0 = w[(k, k)];
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let mut u = w.view((k, k), (rows - k, 1)).clone_owned();
        u[0] -= alpha;
        let un = u.norm();
        if un > 0.0 {
            u /= un;
            let mut tail = w.view_mut((k, k), (rows - k, p - k));
            let ut = u.transpose() * &tail;
            tail -= 2.0 * &u * ut;
        }
        w[(k, k)] = alpha;
        diagonal.push(norm);
        rank = k + 1;
    }
    // beta = R_11⁻¹ R_12 by back substitution.
    let mut beta = w.view((0, rank), (rank, p - rank)).clone_owned();
    for c in 0..p - rank {
        for i in (0..rank).rev() {
            let mut s = beta[(i, c)];
            for l in i + 1..rank {
                s -= w[(i, l)] * beta[(l, c)];
            }
            beta[(i, c)] = s / w[(i, i)];
        }
    }
    // Rows of K in ascending order of their independent column.
    let mut order: Vec<usize> = (0..rank).collect();
    order.sort_by_key(|&i| perm[i]);
    let mut k = DMatrix::zeros(rank, p);
    for (row, &i) in order.iter().enumerate() {
        k[(row, perm[i])] = 1.0;
        for c in 0..p - rank {
            // Exact zeros come back as round-off; keep them zero so that K reads as a regrouping.
            let b = beta[(i, c)];
            if b.abs() > 1e-12 {
                k[(row, perm[rank + c])] = b;
            }
        }
    }
    let mut independent: Vec<usize> = perm[..rank].to_vec();
    independent.sort_unstable();
    BaseParameters {
        columns: p,
        rank,
        independent,
        combination: k,
        diagonal,
    }
}

impl BaseParameters {
    /// theta_b = K theta (`out` of length rank). Does not allocate.
    pub fn base_theta(&self, theta: &[f64], out: &mut [f64]) {
        assert_eq!(
            theta.len(),
            self.columns,
            "theta has {} entries for {}",
            theta.len(),
            self.columns
        );
        assert_eq!(
            out.len(),
            self.rank,
            "out has {} entries for rank {}",
            out.len(),
            self.rank
        );
        for (r, o) in out.iter_mut().enumerate() {
            *o = (0..self.columns).map(|c| self.combination[(r, c)] * theta[c]).sum();
        }
    }

    /// A full theta with K theta = theta_b, nearest `reference` in the sense that only the
    /// independent entries move: theta = reference + E (theta_b - K reference), E putting
    /// entry k at `independent[k]` (K E = 1). Lets a law that adapts theta_b run the
    /// algorithms on a model (M, C and g depend on theta only through theta_b). Does not
    /// allocate.
    pub fn lift(&self, theta_b: &[f64], reference: &[f64], theta: &mut [f64]) {
        assert_eq!(
            theta_b.len(),
            self.rank,
            "theta_b has {} entries for rank {}",
            theta_b.len(),
            self.rank
        );
        assert_eq!(
            reference.len(),
            self.columns,
            "reference has {} entries",
            reference.len()
        );
        assert_eq!(theta.len(), self.columns, "theta has {} entries", theta.len());
        theta.copy_from_slice(reference);
        for (r, &c) in self.independent.iter().enumerate() {
            let k_ref: f64 = (0..self.columns).map(|j| self.combination[(r, j)] * reference[j]).sum();
            theta[c] += theta_b[r] - k_ref;
        }
    }

    /// Y_b, the independent columns of `y`, in the top-left n x rank of `out`. Does not allocate.
    pub fn select(&self, y: &Regressor, out: &mut RegressorMatrix) {
        assert_eq!(y.columns(), self.columns, "a regressor of another column layout");
        for (b, &c) in self.independent.iter().enumerate() {
            for j in 0..y.dof() {
                out[(j, b)] = y.y[(j, c)];
            }
        }
    }

    /// Each base parameter as its combination of named parameters, e.g.
    /// `link2.Izz + 0.1764 link3.m + 0.42 link3.mc_x`.
    pub fn expressions(&self, names: &[String]) -> Vec<String> {
        assert_eq!(
            names.len(),
            self.columns,
            "{} names for {} columns",
            names.len(),
            self.columns
        );
        (0..self.rank)
            .map(|r| {
                let mut s = names[self.independent[r]].clone();
                for c in 0..self.columns {
                    let b = self.combination[(r, c)];
                    if c == self.independent[r] || b == 0.0 {
                        continue;
                    }
                    let sign = if b < 0.0 { '-' } else { '+' };
                    if (b.abs() - 1.0).abs() < 1e-12 {
                        s.push_str(&format!(" {sign} {}", names[c]));
                    } else {
                        s.push_str(&format!(" {sign} {} {}", short(b.abs()), names[c]));
                    }
                }
                s
            })
            .collect()
    }
}

/// Six significant digits without trailing zeros.
fn short(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x) {
        return format!("{x:.5e}");
    }
    let digits = (5 - x.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

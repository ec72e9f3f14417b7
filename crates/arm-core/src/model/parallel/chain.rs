//! Kinematics of a planar parallel manipulator whose legs are RR chains: the actuated base
//! joint at A_i turns the proximal link (length l1, absolute angle q_i) to the elbow
//! B_i = A_i + l1 u(q_i); the distal link (length l2, absolute angle psi_i) reaches the
//! end joint C_i(x). The five-bar has two legs meeting at C_i = P = x; the 3-RRR has three
//! legs and a platform, C_i = p + R(phi) c_i, x = (p, phi).
//!
//! Loop closure |C_i - B_i|^2 = l2^2 differentiated gives source 003's velocity relation
//!
//!   A x' = B q',   A_i = [d_i^T, d_i^T E R c_i],   B = diag(l1 d_i^T E u_i),   d_i = C_i - B_i,
//!
//! so J = A^-1 B (x' = J q') and J^-1 = B^-1 A. Differentiating once more, with x'' = 0, gives
//! the Hessian of q(x) along two task velocities v, w (symmetric, so C_x and J' follow):
//!
//!   B_ii q_i''(v, w) = d_i'(v) . d_i'(w) - phi'_v phi'_w d_i . R c_i + l1 q_i'(v) q_i'(w) d_i . u_i.
//!
//! Two dimensionless singularity measures (Hadamard ratios, 1 at best, 0 at the singularity):
//! type 1 (det B = 0, a leg stretched or folded) min_i |u_i x w_i| = |sin| of the elbow angle;
//! type 2 (det A = 0) |det A^| / prod_i |A^_i| with A^_i = [w_i, w_i^T E R c_i / r_p], w_i the
//! distal link's unit vector and r_p the platform radius (the angle column as a length).

use nalgebra::{Matrix3, Vector2, Vector3};

/// Rotation by +90 degrees: E (a, b) = (-b, a).
#[inline]
pub fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v[1], v[0])
}

#[inline]
pub fn unit(angle: f64) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(c, s)
}

#[inline]
fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// One RR leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Base joint A_i (world).
    pub a: Vector2<f64>,
    /// Platform joint in the platform frame (zero for the five-bar's common end point).
    pub c: Vector2<f64>,
    pub l1: f64,
    pub l2: f64,
    /// Working mode: +1 if the elbow turns counterclockwise from proximal to distal link
    /// (u_i x w_i > 0), -1 if clockwise.
    pub elbow: f64,
}

/// The fixed geometry of a planar parallel manipulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub legs: [Leg; 3],
    /// Legs = actuated joints (2 or 3); the task has as many coordinates.
    pub n: usize,
    /// Platform radius, the length that makes the angle column of A dimensionless (3-RRR).
    pub r_p: f64,
    /// Five-bar assembly mode: +1 if P lies left of B_1 -> B_2 ((B_2 - B_1) x (P - B_1) > 0).
    pub assembly: f64,
}

/// Singularity measures at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measures {
    pub type1: f64,
    pub type2: f64,
}

/// Why the closed chain cannot be evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChainError {
    /// Leg `leg` (0-based) cannot reach its end joint (distance outside [|l1 - l2|, l1 + l2]).
    Unreachable { leg: usize, distance: f64 },
    /// The loop-closure equations have no solution near the seed (no assembly).
    NoAssembly,
    /// A or B is not invertible.
    Singular,
}

impl std::fmt::Display for ChainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChainError::Unreachable { leg, distance } => {
                write!(f, "leg {} cannot reach its end joint ({distance:.4} m away)", leg + 1)
            }
            ChainError::NoAssembly => write!(f, "no assembly of the closed chain at these joints"),
            ChainError::Singular => write!(f, "the velocity relation A x' = B q' is singular"),
        }
    }
}

/// The configuration (x, q) and its first-order kinematics; padded entries (the five-bar's
/// third) are identity rows of A, B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kin {
    pub x: Vector3<f64>,
    pub q: Vector3<f64>,
    /// u(q_i), the proximal links' unit vectors.
    pub u: [Vector2<f64>; 3],
    /// w_i = d_i / l2, the distal links' unit vectors (psi_i = atan2 w_i).
    pub w: [Vector2<f64>; 3],
    pub psi: [f64; 3],
    /// R(phi) c_i.
    pub rc: [Vector2<f64>; 3],
    pub b: [Vector2<f64>; 3],
    /// q' = J^-1 x'.
    pub jinv: Matrix3<f64>,
    /// x' = J q'.
    pub j: Matrix3<f64>,
    pub measures: Measures,
}

impl Geometry {
    #[inline]
    fn has_platform(&self) -> bool {
        self.n == 3
    }

    /// C_i(x) and R(phi) c_i.
    #[inline]
    fn end_joint(&self, i: usize, x: &Vector3<f64>) -> (Vector2<f64>, Vector2<f64>) {
        let p = Vector2::new(x[0], x[1]);
        if self.has_platform() {
            let (s, c) = x[2].sin_cos();
            let ci = self.legs[i].c;
            let rc = Vector2::new(c * ci[0] - s * ci[1], s * ci[0] + c * ci[1]);
            (p + rc, rc)
        } else {
            (p, Vector2::zeros())
        }
    }

    /// Closed-form inverse kinematics in each leg's working mode: the elbow B_i on the circle
    /// intersection of (A_i, l1) and (C_i, l2), q_i = atan2(B_i - A_i), taken within pi of
    /// `seed` (joint angles are continuous, not wrapped).
    pub fn inverse(&self, x: &Vector3<f64>, seed: &Vector3<f64>) -> Result<Vector3<f64>, ChainError> {
        let mut q = Vector3::zeros();
        for i in 0..self.n {
            let leg = &self.legs[i];
            let (ci, _) = self.end_joint(i, x);
            let ac = ci - leg.a;
            let dist = ac.norm();
            if dist >= leg.l1 + leg.l2 || dist <= (leg.l1 - leg.l2).abs() {
                return Err(ChainError::Unreachable { leg: i, distance: dist });
            }
            let e = ac / dist;
            let along = (leg.l1 * leg.l1 - leg.l2 * leg.l2 + dist * dist) / (2.0 * dist);
            let h = (leg.l1 * leg.l1 - along * along).max(0.0).sqrt();
            // (B - A) x (C - B) = -s h |AC| for B = A + along e + s h E e: s = -elbow.
            let bi = leg.a + e * along - perp(&e) * (leg.elbow * h);
            let d = bi - leg.a;
            let raw = d[1].atan2(d[0]);
            let tau = std::f64::consts::TAU;
            q[i] = raw + ((seed[i] - raw) / tau).round() * tau;
        }
        Ok(q)
    }

    /// Forward kinematics from a seed x (the last pose: assembly mode kept by continuity).
    /// Five-bar: the circle intersection of (B_1, l2), (B_2, l2) on the configured side.
    /// 3-RRR: Newton on Phi_i(x) = |C_i(x) - B_i|^2 - l2^2 = 0, dPhi/dx = 2 A.
    pub fn forward(&self, q: &Vector3<f64>, seed: &Vector3<f64>) -> Result<Vector3<f64>, ChainError> {
        let b: [Vector2<f64>; 3] = core::array::from_fn(|i| self.legs[i].a + unit(q[i]) * self.legs[i].l1);
        if !self.has_platform() {
            let (l1, l2) = (self.legs[0].l2, self.legs[1].l2);
            let b12 = b[1] - b[0];
            let dist = b12.norm();
            if dist >= l1 + l2 || dist <= (l1 - l2).abs() {
                return Err(ChainError::NoAssembly);
            }
            let e = b12 / dist;
            let along = (l1 * l1 - l2 * l2 + dist * dist) / (2.0 * dist);
            let h = (l1 * l1 - along * along).max(0.0).sqrt();
            let p = b[0] + e * along + perp(&e) * (self.assembly * h);
            return Ok(Vector3::new(p[0], p[1], 0.0));
        }
        const MAX_ITER: usize = 30;
        let scale = self.legs[0].l2 * self.legs[0].l2;
        let mut x = *seed;
        for _ in 0..MAX_ITER {
            let mut phi = Vector3::zeros();
            let mut a = Matrix3::zeros();
            for i in 0..3 {
                let (ci, rc) = self.end_joint(i, &x);
                let d = ci - b[i];
                phi[i] = d.norm_squared() - self.legs[i].l2 * self.legs[i].l2;
                a[(i, 0)] = d[0];
                a[(i, 1)] = d[1];
                a[(i, 2)] = d.dot(&perp(&rc));
            }
            if phi.amax() < 1e-15 * scale {
                return Ok(x);
            }
            let Some(step) = a.lu().solve(&(phi * 0.5)) else {
                return Err(ChainError::Singular);
            };
            x -= step;
            if !x.iter().all(|v| v.is_finite()) {
                return Err(ChainError::NoAssembly);
            }
        }
        Err(ChainError::NoAssembly)
    }

    /// First-order kinematics at a consistent (x, q).
    pub fn kin(&self, x: &Vector3<f64>, q: &Vector3<f64>) -> Result<Kin, ChainError> {
        let mut k = Kin {
            x: *x,
            q: *q,
            u: [Vector2::zeros(); 3],
            w: [Vector2::zeros(); 3],
            psi: [0.0; 3],
            rc: [Vector2::zeros(); 3],
            b: [Vector2::zeros(); 3],
            jinv: Matrix3::identity(),
            j: Matrix3::identity(),
            measures: Measures { type1: 1.0, type2: 1.0 },
        };
        let mut a = Matrix3::identity();
        let mut bd = Vector3::new(1.0, 1.0, 1.0);
        let mut ahat = Matrix3::identity();
        let mut type1 = f64::INFINITY;
        for i in 0..self.n {
            let leg = &self.legs[i];
            let (ci, rc) = self.end_joint(i, x);
            k.u[i] = unit(q[i]);
            k.b[i] = leg.a + k.u[i] * leg.l1;
            let d = ci - k.b[i];
            k.w[i] = d / leg.l2;
            k.psi[i] = d[1].atan2(d[0]);
            k.rc[i] = rc;
            a[(i, 0)] = d[0];
            a[(i, 1)] = d[1];
            ahat[(i, 0)] = k.w[i][0];
            ahat[(i, 1)] = k.w[i][1];
            if self.has_platform() {
                a[(i, 2)] = d.dot(&perp(&rc));
                ahat[(i, 2)] = k.w[i].dot(&perp(&rc)) / self.r_p;
            }
            bd[i] = leg.l1 * d.dot(&perp(&k.u[i]));
            type1 = type1.min(cross(&k.u[i], &k.w[i]).abs());
        }
        let rows: f64 = (0..3).map(|i| ahat.row(i).norm()).product();
        k.measures = Measures {
            type1,
            type2: ahat.determinant().abs() / rows,
        };
        if bd.iter().any(|v| *v == 0.0) {
            return Err(ChainError::Singular);
        }
        let binv = Matrix3::from_diagonal(&bd.map(|v| 1.0 / v));
        k.jinv = binv * a;
        k.j = a.lu().solve(&Matrix3::from_diagonal(&bd)).ok_or(ChainError::Singular)?;
        Ok(k)
    }

    /// Task velocity part of the bilinear kinematics: d_i'(v), phi'_v, q'(v) = J^-1 v.
    #[inline]
    fn leg_velocity(&self, k: &Kin, i: usize, v: &Vector3<f64>, qv: &Vector3<f64>) -> Vector2<f64> {
        let phiv = if self.has_platform() { v[2] } else { 0.0 };
        Vector2::new(v[0], v[1]) + perp(&k.rc[i]) * phiv - perp(&k.u[i]) * (self.legs[i].l1 * qv[i])
    }

    /// The Hessian of q(x) along (v, w): q''(v, w) at x'' = 0 (module doc).
    pub fn q_hessian(&self, k: &Kin, v: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
        let (qv, qw) = (k.jinv * v, k.jinv * w);
        let phivw = if self.has_platform() { v[2] * w[2] } else { 0.0 };
        let mut out = Vector3::zeros();
        for i in 0..self.n {
            let leg = &self.legs[i];
            let d = k.w[i] * leg.l2;
            let (dv, dw) = (self.leg_velocity(k, i, v, &qv), self.leg_velocity(k, i, w, &qw));
            let bii = leg.l1 * d.dot(&perp(&k.u[i]));
            out[i] = (dv.dot(&dw) - phivw * d.dot(&k.rc[i]) + leg.l1 * qv[i] * qw[i] * d.dot(&k.u[i])) / bii;
        }
        out
    }

    /// The distal link's angular velocity psi_i'(v) and its Hessian psi_i''(v, w), given
    /// q''(v, w): from d_i = l2 w(psi_i), psi' = (E w)^T d'/l2, psi'' = (E w)^T d''(v, w)/l2.
    pub fn psi_rates(&self, k: &Kin, i: usize, v: &Vector3<f64>, w: &Vector3<f64>, hq: &Vector3<f64>) -> (f64, f64) {
        let leg = &self.legs[i];
        let (qv, qw) = (k.jinv * v, k.jinv * w);
        let ew = perp(&k.w[i]);
        let dv = self.leg_velocity(k, i, v, &qv);
        let psiv = ew.dot(&dv) / leg.l2;
        let phivw = if self.has_platform() { v[2] * w[2] } else { 0.0 };
        // d'' = C'' - B'' with C''(v, w) = -phi'_v phi'_w R c, B'' = l1 (E u q'' - u q'_v q'_w);
        // and d'' = l2 (E w psi'' - w psi'_v psi'_w), whose E w component is l2 psi''.
        let c2 = -k.rc[i] * phivw;
        let b2 = (perp(&k.u[i]) * hq[i] - k.u[i] * (qv[i] * qw[i])) * leg.l1;
        (psiv, ew.dot(&(c2 - b2)) / leg.l2)
    }
}

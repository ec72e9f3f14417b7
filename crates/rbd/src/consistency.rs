//! Physical consistency of inertial parameters: whether ten numbers pi can be a rigid body
//! (Traversaro, Brossette, Escande & Nori 2016, "Identification of fully physical consistent
//! inertial parameters using optimization on manifolds"; Wensing, Kim & Slotine 2017, "Linear
//! matrix inequalities for physically consistent inertial parameter identification"). A body
//! is consistent when its mass is positive, its rotational inertia about the centre of mass
//! I_c = I_O - m (cᵀc 1 - c cᵀ), c = h / m, is positive semi-definite, and I_c's principal
//! moments satisfy the triangle inequality I_1 <= I_2 + I_3 (the second moments of mass
//! ½ tr(I_c) - I_k are not negative).
//!
//! Semi-definite, not definite: the idealised bodies of the textbook arms are real limits of
//! rigid bodies and must pass, a point mass (I_c = 0, the Lewis arm's links) and a thin rod
//! (principal moments 0, I, I). The URDF loader applies the same conditions (urdf-model's
//! `inertia::check_inertia`), so an arm it loads is consistent here. Wensing et al.'s LMI,
//! the pseudo-inertia J ⪰ 0, is semi-definite for the same reason.
//!
//! Cheap enough for every tick (an LDLᵀ factorisation of a 3 x 3 matrix per condition, no
//! projection, no allocation), so that a drift protection can tell when an adaptive estimate
//! left the physical set.

use nalgebra::Matrix3;

use crate::model::SerialModel;
use crate::regressor::BODY_PARAMS;

/// Relative tolerance of the inertia conditions, scaled by tr(I_c) (by m |c|², the size of the
/// parallel-axis term, for a point mass whose I_c is round-off): above round-off, far below any
/// real body's proportions. Both boundaries are consistent: a zero principal moment (a rod, a
/// point mass) and a flat body, I_3 = I_1 + I_2.
pub const INERTIA_TOLERANCE: f64 = 1e-9;

/// Why ten parameters are not a rigid body, the first condition that fails in this order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inconsistency {
    NotFinite,
    /// m <= 0 (a body without any mass has all ten parameters zero and is consistent).
    MassNotPositive {
        mass: f64,
    },
    /// I_c is not positive semi-definite: its principal moments, ascending.
    InertiaNotPositiveSemiDefinite {
        principal: [f64; 3],
    },
    /// The largest principal moment of I_c exceeds the sum of the other two.
    TriangleInequality {
        principal: [f64; 3],
    },
}

/// An inconsistent body: its index in the chain and the condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInconsistency {
    pub body: usize,
    pub defect: Inconsistency,
}

impl std::fmt::Display for Inconsistency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotFinite => write!(f, "a parameter is not finite"),
            Self::MassNotPositive { mass } => write!(f, "mass {mass} is not positive"),
            Self::InertiaNotPositiveSemiDefinite { principal: p } => write!(
                f,
                "inertia about the centre of mass is not positive semi-definite (principal moments {}, {}, {})",
                p[0], p[1], p[2]
            ),
            Self::TriangleInequality { principal: p } => write!(
                f,
                "principal moments {}, {}, {} break the triangle inequality ({} > {} + {})",
                p[0], p[1], p[2], p[2], p[0], p[1]
            ),
        }
    }
}

impl std::fmt::Display for BodyInconsistency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "body {}: {}", self.body + 1, self.defect)
    }
}

impl std::error::Error for BodyInconsistency {}

/// The rotational inertia about the centre of mass, I_c = I_O - (hᵀh 1 - h hᵀ) / m (h = m c),
/// for m > 0.
pub fn inertia_about_com(pi: &[f64; BODY_PARAMS]) -> Matrix3<f64> {
    let m = pi[0];
    let h = nalgebra::Vector3::new(pi[1], pi[2], pi[3]);
    let i_o = Matrix3::new(pi[4], pi[5], pi[7], pi[5], pi[6], pi[8], pi[7], pi[8], pi[9]);
    i_o - (h.dot(&h) * Matrix3::identity() - h * h.transpose()) / m
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending, in closed form (the trigonometric solution
/// of the characteristic cubic, Smith 1961): no iteration, no allocation.
pub fn symmetric_eigenvalues3(a: &Matrix3<f64>) -> [f64; 3] {
    let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let mut e = if off == 0.0 {
        [a[(0, 0)], a[(1, 1)], a[(2, 2)]]
    } else {
        let q = a.trace() / 3.0;
        let d = [a[(0, 0)] - q, a[(1, 1)] - q, a[(2, 2)] - q];
        let p = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 2.0 * off) / 6.0).sqrt();
        // B = (A - q 1) / p has eigenvalues 2 cos(phi + 2 pi k / 3), det B = 2 cos(3 phi).
        let b = (a - Matrix3::from_diagonal_element(q)) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let hi = q + 2.0 * p * phi.cos();
        let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [lo, 3.0 * q - hi - lo, hi]
    };
    e.sort_by(f64::total_cmp);
    e
}

/// Whether `pi` ([`crate::Inertial::pi`]'s order) is a rigid body; see the module's conditions.
pub fn check_body(pi: &[f64; BODY_PARAMS]) -> Result<(), Inconsistency> {
    if !pi.iter().all(|x| x.is_finite()) {
        return Err(Inconsistency::NotFinite);
    }
    if pi.iter().all(|&x| x == 0.0) {
        return Ok(());
    }
    let mass = pi[0];
    if mass <= 0.0 {
        return Err(Inconsistency::MassNotPositive { mass });
    }
    let i_c = inertia_about_com(pi);
    // I_c = I_O - (hᵀh 1 - h hᵀ)/m cancels terms of size hᵀh/m: the round-off scales with them
    // (a point mass away from the origin has tr(I_c) ~ 1e-16, not 0).
    let h2 = (pi[1] * pi[1] + pi[2] * pi[2] + pi[3] * pi[3]) / mass;
    check_rotational_inertia(&i_c, h2)
}

/// The two inertia conditions on a rotational inertia about the centre of mass (the URDF's
/// `<inertia>`): positive semi-definite, and the triangle inequality, each to
/// [`INERTIA_TOLERANCE`] x max(|tr I_c|, `scale`) (`scale`: the size of terms that cancelled in
/// computing I_c, 0 if none). Both conditions are strict positive definiteness of a shifted
/// I_c, decided by the pivots of its LDLᵀ factorisation (backward stable, so round-off in
/// I_c cannot flip the decision the tolerance makes; the leading minors of Sylvester's
/// criterion can, on a rod, whose I_c is on both boundaries); the eigenvalues are computed only
/// to report a failure. With t = tr(I_c) and eps the tolerance:
/// - I_c positive semi-definite: I_c + eps 1 > 0 (I_min > -eps);
/// - triangle, I_max <= I_mid + I_min + eps = t - I_max + eps: (t + eps)/2 1 - I_c > 0.
pub fn check_rotational_inertia(i_c: &Matrix3<f64>, scale: f64) -> Result<(), Inconsistency> {
    if !i_c.iter().all(|x| x.is_finite()) {
        return Err(Inconsistency::NotFinite);
    }
    let t = i_c.trace();
    let eps = INERTIA_TOLERANCE * t.abs().max(scale);
    if eps == 0.0 {
        // A zero trace and nothing cancelled: semi-definite only if zero (a point mass at the
        // body's origin).
        return match *i_c == Matrix3::zeros() {
            true => Ok(()),
            false => Err(Inconsistency::InertiaNotPositiveSemiDefinite {
                principal: symmetric_eigenvalues3(i_c),
            }),
        };
    }
    if !positive_definite(&(i_c + Matrix3::from_diagonal_element(eps))) {
        let principal = symmetric_eigenvalues3(i_c);
        return Err(Inconsistency::InertiaNotPositiveSemiDefinite { principal });
    }
    if !positive_definite(&(Matrix3::from_diagonal_element((t + eps) / 2.0) - i_c)) {
        let principal = symmetric_eigenvalues3(i_c);
        return Err(Inconsistency::TriangleInequality { principal });
    }
    Ok(())
}

/// Whether a symmetric 3 x 3 matrix is positive definite: the pivots d_k of A = L D Lᵀ are all
/// positive (no square roots, no allocation).
#[inline]
fn positive_definite(a: &Matrix3<f64>) -> bool {
    let d0 = a[(0, 0)];
    if d0 <= 0.0 {
        return false;
    }
    let (l10, l20) = (a[(1, 0)] / d0, a[(2, 0)] / d0);
    let d1 = a[(1, 1)] - l10 * a[(1, 0)];
    if d1 <= 0.0 {
        return false;
    }
    let l21 = (a[(2, 1)] - l20 * a[(1, 0)]) / d1;
    a[(2, 2)] - l20 * a[(2, 0)] - l21 * l21 * d1 > 0.0
}

/// The first inconsistent body of theta (its first 10 n entries, [`SerialModel::theta`]'s
/// layout; friction entries after them are not looked at). Allocation-free.
pub fn check_bodies(theta: &[f64], n: usize) -> Result<(), BodyInconsistency> {
    assert!(
        theta.len() >= BODY_PARAMS * n,
        "theta has {} entries for {n} bodies",
        theta.len()
    );
    for (body, chunk) in theta[..BODY_PARAMS * n].chunks_exact(BODY_PARAMS).enumerate() {
        let pi: &[f64; BODY_PARAMS] = chunk.try_into().expect("chunks of ten");
        check_body(pi).map_err(|defect| BodyInconsistency { body, defect })?;
    }
    Ok(())
}

impl SerialModel {
    /// The first body whose parameters are not a rigid body ([`check_body`]).
    pub fn check_physical(&self) -> Result<(), BodyInconsistency> {
        for (body, j) in self.joints.iter().enumerate() {
            check_body(&j.inertial.pi).map_err(|defect| BodyInconsistency { body, defect })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigenvalues_match_nalgebra() {
        let mut rng = crate::sample::Rng::new(9);
        for _ in 0..200 {
            let v = rng.vector(1.0);
            let w = rng.vector(1.0);
            let a = Matrix3::new(v.x, w.x, w.y, w.x, v.y, w.z, w.y, w.z, v.z);
            let mut reference: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
            reference.sort_by(f64::total_cmp);
            let e = symmetric_eigenvalues3(&a);
            for (x, y) in e.iter().zip(&reference) {
                assert!((x - y).abs() < 1e-12, "{e:?} vs {reference:?}");
            }
        }
        // Repeated eigenvalues (the clamp of acos's argument) and a diagonal matrix.
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner();
        let e = symmetric_eigenvalues3(&(r * Matrix3::from_diagonal(&[2.0, 2.0, 5.0].into()) * r.transpose()));
        assert!((e[0] - 2.0).abs() < 1e-12 && (e[1] - 2.0).abs() < 1e-12 && (e[2] - 5.0).abs() < 1e-12);
        assert_eq!(
            symmetric_eigenvalues3(&Matrix3::from_diagonal(&[3.0, -1.0, 2.0].into())),
            [-1.0, 2.0, 3.0]
        );
    }

    /// The pivots decide as the definitions on the eigenvalues do, for bodies on both sides of
    /// both boundaries.
    #[test]
    fn pivot_decisions_agree_with_the_principal_moments() {
        let mut rng = crate::sample::Rng::new(4);
        let mut seen = [0usize; 3];
        for _ in 0..4000 {
            let l = [rng.range(-0.1, 1.0), rng.range(0.0, 1.0), rng.range(0.0, 2.0)];
            let r = rng.rotation().to_rotation_matrix().into_inner();
            let i_c = r * Matrix3::from_diagonal(&l.into()) * r.transpose();
            let body = crate::Inertial::from_com(rng.range(0.1, 3.0), rng.vector(0.3), i_c);
            let mut e = l;
            e.sort_by(f64::total_cmp);
            let eps = INERTIA_TOLERANCE * (e[0] + e[1] + e[2]).abs();
            let expected = if e[0] < -eps {
                0
            } else if e[2] > e[0] + e[1] + eps {
                1
            } else {
                2
            };
            let got = match check_body(&body.pi) {
                Err(Inconsistency::InertiaNotPositiveSemiDefinite { .. }) => 0,
                Err(Inconsistency::TriangleInequality { .. }) => 1,
                Ok(()) => 2,
                Err(other) => panic!("{other}"),
            };
            assert_eq!(got, expected, "principal moments {e:?}");
            seen[got] += 1;
        }
        assert!(seen.iter().all(|&k| k > 200), "each outcome sampled: {seen:?}");
    }

    /// The idealised bodies of the textbook arms are the semi-definite boundary, and pass: a
    /// point mass at the origin or away from it (the Lewis arm's, I_c zero up to round-off),
    /// a thin rod; just past the boundary fails.
    #[test]
    fn point_masses_and_rods_are_bodies() {
        let r = nalgebra::Rotation3::from_euler_angles(0.4, -0.9, 1.7).into_inner();
        let rotated = |d: [f64; 3]| r * Matrix3::from_diagonal(&d.into()) * r.transpose();
        for c in [
            nalgebra::Vector3::zeros(),
            nalgebra::Vector3::new(1.0, 0.0, 0.0),
            nalgebra::Vector3::new(0.3, -0.7, 0.2),
        ] {
            for i_c in [Matrix3::zeros(), rotated([0.0, 0.2, 0.2])] {
                let body = crate::Inertial::from_com(2.3, c, i_c);
                assert_eq!(check_body(&body.pi), Ok(()), "c = {c:?}, I_c = {i_c}");
            }
            let below = crate::Inertial::from_com(2.3, c, rotated([-1e-6, 0.2, 0.2]));
            assert!(
                matches!(check_body(&below.pi), Err(Inconsistency::InertiaNotPositiveSemiDefinite { principal }) if (principal[0] + 1e-6).abs() < 1e-9),
                "c = {c:?}"
            );
        }
        // A point mass at the origin with a stray product of inertia has trace zero but is no body.
        let mut pi = [0.0; BODY_PARAMS];
        pi[0] = 1.0;
        pi[5] = 0.1;
        assert!(matches!(
            check_body(&pi),
            Err(Inconsistency::InertiaNotPositiveSemiDefinite { .. })
        ));
    }
}

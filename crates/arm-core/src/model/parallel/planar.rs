//! One rigid body moving in a plane, in pose coordinates p = (o_x, o_y, phi): o a reference
//! point fixed in the body, phi its angle. Its inertial parameters about o, in the body frame,
//! pi = (m, m c_x, m c_y, I_o), enter its dynamics linearly (Tsai, "Robot Analysis", 1999,
//! ch. 9; the planar case of Khalil & Ibrahim 2007's per-body terms):
//!
//!   T = 1/2 m |o'|^2 + phi' o'^T E (m c_w) + 1/2 I_o phi'^2,   m c_w = R(phi) (m c),
//!   U = g (m o_y + (m c_w)_y)                                  (gravity (0, -g) in the plane),
//!
//! with E the rotation by +90 degrees. Lagrange's equations give D(phi) p'' + C(phi, phi') p' + G:
//!
//!   D = [[m, 0, -mc_wy], [0, m, mc_wx], [-mc_wy, mc_wx, I_o]],
//!   C = [[0, 0, -mc_wx phi'], [0, 0, -mc_wy phi'], [0, 0, 0]]   (Christoffel: D' - 2C skew),
//!   G = [0, g m, g mc_wx].

use nalgebra::{Matrix3, SMatrix, Vector3};

/// Parameters per body.
pub const BODY_PARAMS: usize = 4;

/// A body's parameters pi = (m, m c_x, m c_y, I_o).
pub type BodyParams = [f64; BODY_PARAMS];

/// m c_w = R(phi) (m c): the first moment in the world frame.
#[inline]
fn first_moment(pi: &BodyParams, phi: f64) -> (f64, f64) {
    let (s, c) = phi.sin_cos();
    (c * pi[1] - s * pi[2], s * pi[1] + c * pi[2])
}

/// D(phi).
#[inline]
pub fn inertia(pi: &BodyParams, phi: f64) -> Matrix3<f64> {
    let (mx, my) = first_moment(pi, phi);
    Matrix3::new(pi[0], 0.0, -my, 0.0, pi[0], mx, -my, mx, pi[3])
}

/// C(phi, phi') in Christoffel form.
#[inline]
pub fn coriolis(pi: &BodyParams, phi: f64, omega: f64) -> Matrix3<f64> {
    let (mx, my) = first_moment(pi, phi);
    Matrix3::new(0.0, 0.0, -mx * omega, 0.0, 0.0, -my * omega, 0.0, 0.0, 0.0)
}

/// G(phi) = dU/dp.
#[inline]
pub fn gravity(pi: &BodyParams, phi: f64, g: f64) -> Vector3<f64> {
    let (mx, _) = first_moment(pi, phi);
    Vector3::new(0.0, g * pi[0], g * mx)
}

/// U(o_y, phi).
#[inline]
pub fn potential(pi: &BodyParams, oy: f64, phi: f64, g: f64) -> f64 {
    let (_, my) = first_moment(pi, phi);
    g * (pi[0] * oy + my)
}

/// The body regressor: Y_b(phi, phi', xi, zeta) pi = D zeta + C xi + G, columns
/// (m, m c_x, m c_y, I_o).
#[inline]
pub fn regressor(phi: f64, omega: f64, xi: &Vector3<f64>, zeta: &Vector3<f64>, g: f64) -> SMatrix<f64, 3, 4> {
    let (s, c) = phi.sin_cos();
    let wx = omega * xi[2];
    SMatrix::<f64, 3, 4>::new(
        zeta[0],
        -s * zeta[2] - c * wx,
        -c * zeta[2] + s * wx,
        0.0,
        zeta[1] + g,
        c * zeta[2] - s * wx,
        -s * zeta[2] - c * wx,
        0.0,
        0.0,
        -s * zeta[0] + c * zeta[1] + g * c,
        -c * zeta[0] - s * zeta[1] - g * s,
        zeta[2],
    )
}

/// A uniform rod of mass m and length l along the body's x axis from o: (m, m l/2, 0, m l^2/3).
pub fn rod(m: f64, l: f64) -> BodyParams {
    [m, m * l / 2.0, 0.0, m * l * l / 3.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn random_pi(rng: &mut SplitMix64) -> BodyParams {
        [
            rng.uniform(0.1, 2.0),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.3, 0.3),
            rng.uniform(0.2, 1.0),
        ]
    }

    #[test]
    fn regressor_reproduces_the_body_equations() {
        let mut rng = SplitMix64::new(11);
        for _ in 0..100 {
            let pi = random_pi(&mut rng);
            let (phi, om) = (rng.uniform(-3.0, 3.0), rng.uniform(-2.0, 2.0));
            let xi = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let zeta = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let want = inertia(&pi, phi) * zeta + coriolis(&pi, phi, om) * xi + gravity(&pi, phi, 9.81);
            let got = regressor(phi, om, &xi, &zeta, 9.81) * nalgebra::Vector4::from(pi);
            assert!((got - want).norm() < 1e-12 * (1.0 + want.norm()), "{got} vs {want}");
        }
    }

    #[test]
    fn body_equations_are_lagrange_of_the_point_cloud() {
        // A body made of point masses: D p' is the momentum (d T / d p'), D' - 2 C is skew,
        // and G = dU/dp, each checked by central differences of the cloud's T and U.
        let pts = [(0.7, 0.2, 0.05), (0.4, -0.1, 0.12), (1.1, 0.3, -0.07)];
        let m: f64 = pts.iter().map(|p| p.0).sum();
        let pi = [
            m,
            pts.iter().map(|p| p.0 * p.1).sum(),
            pts.iter().map(|p| p.0 * p.2).sum(),
            pts.iter().map(|p| p.0 * (p.1 * p.1 + p.2 * p.2)).sum(),
        ];
        let kin = |p: &Vector3<f64>, v: &Vector3<f64>| -> f64 {
            let (s, c) = p[2].sin_cos();
            pts.iter()
                .map(|&(mi, x, y)| {
                    let (vx, vy) = (v[0] - v[2] * (s * x + c * y), v[1] + v[2] * (c * x - s * y));
                    0.5 * mi * (vx * vx + vy * vy)
                })
                .sum()
        };
        let pot = |p: &Vector3<f64>| -> f64 {
            let (s, c) = p[2].sin_cos();
            pts.iter().map(|&(mi, x, y)| 9.81 * mi * (p[1] + s * x + c * y)).sum()
        };
        let p = Vector3::new(0.3, -0.2, 0.9);
        let v = Vector3::new(0.5, -1.0, 2.0);
        let h = 1e-6;
        let e = |k: usize| Vector3::from_fn(|i, _| if i == k { h } else { 0.0 });
        let momentum = Vector3::from_fn(|k, _| (kin(&p, &(v + e(k))) - kin(&p, &(v - e(k)))) / (2.0 * h));
        assert!((momentum - inertia(&pi, p[2]) * v).norm() < 1e-7);
        let grad = Vector3::from_fn(|k, _| (pot(&(p + e(k))) - pot(&(p - e(k)))) / (2.0 * h));
        assert!((grad - gravity(&pi, p[2], 9.81)).norm() < 1e-6);
        let ddot = (inertia(&pi, p[2] + h * v[2]) - inertia(&pi, p[2] - h * v[2])) / (2.0 * h);
        let n = ddot - 2.0 * coriolis(&pi, p[2], v[2]);
        assert!((n + n.transpose()).norm() < 1e-7);
    }
}

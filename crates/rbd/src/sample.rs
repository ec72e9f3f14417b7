//! Random URDF-like serial chains and states from a seed, for property tests and benchmarks
//! (here and in the crates that build on rbd); the algorithms never use it.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::model::{Inertial, Joint, JointKind, Limits, SerialModel};

/// A small deterministic generator (SplitMix64), so that a failing seed reproduces anywhere.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn vector(&mut self, half_width: f64) -> Vector3<f64> {
        Vector3::new(
            self.range(-half_width, half_width),
            self.range(-half_width, half_width),
            self.range(-half_width, half_width),
        )
    }

    /// A uniformly distributed unit vector.
    pub fn direction(&mut self) -> Vector3<f64> {
        loop {
            let v = self.vector(1.0);
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }

    pub fn rotation(&mut self) -> UnitQuaternion<f64> {
        let axis = nalgebra::Unit::new_unchecked(self.direction());
        UnitQuaternion::from_axis_angle(&axis, self.range(-std::f64::consts::PI, std::f64::consts::PI))
    }

    /// n values uniform in [-half_width, half_width).
    pub fn fill(&mut self, out: &mut [f64], half_width: f64) {
        for x in out {
            *x = self.range(-half_width, half_width);
        }
    }
}

/// A physically consistent body: mass in [0.2, 5) kg, centre of mass within 0.3 m of the frame's
/// origin, and a rotational inertia about the centre of mass R diag(I_1, I_2, I_3) Rᵀ made from
/// positive second moments of mass (so the triangle inequality I_1 <= I_2 + I_3 holds), in a
/// random orientation.
pub fn random_inertial(rng: &mut Rng) -> Inertial {
    let m = rng.range(0.2, 5.0);
    let c = rng.vector(0.3);
    let s = [rng.range(0.001, 0.05), rng.range(0.001, 0.05), rng.range(0.001, 0.05)].map(|x| x * m);
    let principal = Matrix3::from_diagonal(&Vector3::new(s[1] + s[2], s[0] + s[2], s[0] + s[1]));
    let r = rng.rotation().to_rotation_matrix().into_inner();
    Inertial::from_com(m, c, r * principal * r.transpose())
}

/// A random n-joint chain: about a third prismatic, axes either a principal direction (as
/// most URDFs have) or any direction, placements with any orientation and offsets up to 0.4 m,
/// random viscous and Coulomb friction, gravity (0, 0, -9.81).
pub fn random_chain(seed: u64, n: usize) -> SerialModel {
    let mut rng = Rng::new(seed);
    let joints = (0..n)
        .map(|i| {
            let kind = if rng.unit() < 0.3 {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            };
            let axis = if rng.unit() < 0.5 {
                let mut a = Vector3::zeros();
                a[(rng.next_u64() % 3) as usize] = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
                a
            } else {
                rng.direction()
            };
            let t = rng.vector(0.4);
            Joint {
                name: format!("j{}", i + 1),
                kind,
                axis,
                placement: Isometry3::from_parts(Translation3::from(t), rng.rotation()),
                limits: Limits::default(),
                viscous: rng.range(0.0, 0.5),
                coulomb: rng.range(0.0, 0.3),
                body_name: format!("body{}", i + 1),
                inertial: random_inertial(&mut rng),
            }
        })
        .collect();
    SerialModel {
        name: format!("random-{seed}-{n}"),
        joints,
        gravity: Vector3::new(0.0, 0.0, -9.81),
    }
}

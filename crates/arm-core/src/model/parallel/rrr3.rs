//! The planar 3-RRR (source 003): three RRR legs from the base joints A_i (actuated) through the
//! elbows B_i to the platform joints C_i = p + R(phi) c_i; x = (p_x, p_y, phi).
//!
//! Lab-size numbers (ours, a symmetric table-top rig of the size common in the 3-RRR
//! literature): base triangle of circumradius 0.4 m, platform triangle of circumradius 0.1 m
//! (both equilateral, vertices at 90, 210, 330 degrees at phi = 0), links of 0.25 m. Links are
//! aluminium bars with bearings as uniform rods, 1.2 kg/m proximal and 0.8 kg/m distal; the
//! platform an aluminium triangle with its tool flange, 0.5 kg, centroidal inertia
//! m s^2 / 12 = 1.25e-3 kg m^2 (s = sqrt(3) r_p its side). Working modes "+++".

use super::chain::{Geometry, Leg};
use super::planar::rod;
use super::{PlanarParallel, Plane};
use nalgebra::{Vector2, Vector3};

pub const NAMES: [&str; 31] = [
    "leg1.proximal.m",
    "leg1.proximal.mc_x",
    "leg1.proximal.mc_y",
    "leg1.proximal.I",
    "leg1.distal.m",
    "leg1.distal.mc_x",
    "leg1.distal.mc_y",
    "leg1.distal.I",
    "leg2.proximal.m",
    "leg2.proximal.mc_x",
    "leg2.proximal.mc_y",
    "leg2.proximal.I",
    "leg2.distal.m",
    "leg2.distal.mc_x",
    "leg2.distal.mc_y",
    "leg2.distal.I",
    "leg3.proximal.m",
    "leg3.proximal.mc_x",
    "leg3.proximal.mc_y",
    "leg3.proximal.I",
    "leg3.distal.m",
    "leg3.distal.mc_x",
    "leg3.distal.mc_y",
    "leg3.distal.I",
    "platform.m",
    "platform.mc_x",
    "platform.mc_y",
    "platform.I",
    "joint1.fv",
    "joint2.fv",
    "joint3.fv",
];

/// The 3-RRR's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rrr3 {
    pub base_radius: f64,
    pub platform_radius: f64,
    pub l1: f64,
    pub l2: f64,
    /// Working mode per leg (+1: elbow counterclockwise from proximal to distal).
    pub elbows: [f64; 3],
}

impl Rrr3 {
    pub fn lab() -> Self {
        Self {
            base_radius: 0.4,
            platform_radius: 0.1,
            l1: 0.25,
            l2: 0.25,
            elbows: [1.0; 3],
        }
    }

    pub fn central_pose(&self) -> [f64; 3] {
        [0.0, 0.0, 0.0]
    }

    pub fn geometry(&self) -> Geometry {
        let leg = |i: usize| {
            let a = std::f64::consts::FRAC_PI_2 + std::f64::consts::TAU * i as f64 / 3.0;
            let dir = Vector2::new(a.cos(), a.sin());
            Leg {
                a: dir * self.base_radius,
                c: dir * self.platform_radius,
                l1: self.l1,
                l2: self.l2,
                elbow: self.elbows[i],
            }
        };
        Geometry {
            legs: [leg(0), leg(1), leg(2)],
            n: 3,
            r_p: self.platform_radius,
            assembly: 1.0,
        }
    }

    /// The reference parameters (module doc), friction 0.01 N m s/rad per joint if asked.
    pub fn reference_theta(&self, friction: bool) -> Vec<f64> {
        let prox = rod(1.2 * self.l1, self.l1);
        let dist = rod(0.8 * self.l2, self.l2);
        let m_p = 0.5;
        let side = 3f64.sqrt() * self.platform_radius;
        let platform = [m_p, 0.0, 0.0, m_p * side * side / 12.0];
        let mut t: Vec<f64> = [prox, dist, prox, dist, prox, dist, platform].concat();
        if friction {
            t.extend([0.01; 3]);
        }
        t
    }

    pub fn model(&self, plane: Plane, friction: bool, theta: &[f64]) -> PlanarParallel {
        let c = self.central_pose();
        PlanarParallel::from_parts(
            "rrr3",
            self.geometry(),
            plane,
            friction,
            theta,
            &NAMES,
            &["x", "y", "phi"],
            Vector3::from(c),
        )
    }
}

//! The planar five-bar (source 003): two actuated base joints A_1, A_2, two RR legs whose distal
//! links meet at the end point P = x.
//!
//! Lab-size numbers (ours, in the range of the five-bar test rigs in the literature): base
//! joints 0.2 m apart, proximal links 0.2 m, distal links 0.3 m. The links are aluminium bars
//! with their bearings, modelled as uniform rods: 1.2 kg/m proximal (bar, hub and elbow
//! bearing), 0.8 kg/m distal; a 0.1 kg end-effector bearing sits at P on leg 1's distal link.
//! Working modes "-+" (elbows out), assembly mode "up" (P above the line of the elbows).

use super::chain::{Geometry, Leg};
use super::planar::rod;
use super::{PlanarParallel, Plane};
use nalgebra::{Vector2, Vector3};

pub const NAMES: [&str; 18] = [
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
    "joint1.fv",
    "joint2.fv",
];

/// The five-bar's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiveBar {
    /// Distance between the base joints, m.
    pub base: f64,
    pub l1: f64,
    pub l2: f64,
    /// Working mode per leg (+1: elbow counterclockwise from proximal to distal).
    pub elbows: [f64; 2],
    /// +1: P left of B_1 -> B_2 ("up" with leg 1 on the left).
    pub assembly: f64,
}

impl FiveBar {
    pub fn lab() -> Self {
        Self {
            base: 0.2,
            l1: 0.2,
            l2: 0.3,
            elbows: [-1.0, 1.0],
            assembly: 1.0,
        }
    }

    /// A central pose of the workspace: above the base's midpoint, at the height where the
    /// elbows are well bent.
    pub fn central_pose(&self) -> [f64; 2] {
        [0.0, 0.75 * (self.l1 + self.l2) * 0.8]
    }

    pub fn geometry(&self) -> Geometry {
        let leg = |x: f64, elbow: f64| Leg {
            a: Vector2::new(x, 0.0),
            c: Vector2::zeros(),
            l1: self.l1,
            l2: self.l2,
            elbow,
        };
        Geometry {
            legs: [
                leg(-self.base / 2.0, self.elbows[0]),
                leg(self.base / 2.0, self.elbows[1]),
                leg(0.0, 1.0),
            ],
            n: 2,
            r_p: 1.0,
            assembly: self.assembly,
        }
    }

    /// The reference parameters (module doc), friction 0.01 N m s/rad per joint if asked.
    pub fn reference_theta(&self, friction: bool) -> Vec<f64> {
        let prox = rod(1.2 * self.l1, self.l1);
        let mut dist1 = rod(0.8 * self.l2, self.l2);
        let tool = 0.1;
        dist1[0] += tool;
        dist1[1] += tool * self.l2;
        dist1[3] += tool * self.l2 * self.l2;
        let dist2 = rod(0.8 * self.l2, self.l2);
        let mut t: Vec<f64> = [prox, dist1, prox, dist2].concat();
        if friction {
            t.extend([0.01, 0.01]);
        }
        t
    }

    pub fn model(&self, plane: Plane, friction: bool, theta: &[f64]) -> PlanarParallel {
        let c = self.central_pose();
        PlanarParallel::from_parts(
            "five_bar",
            self.geometry(),
            plane,
            friction,
            theta,
            &NAMES,
            &["x", "y"],
            Vector3::new(c[0], c[1], 0.0),
        )
    }
}

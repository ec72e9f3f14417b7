//! Rigid-body dynamics of serial arms, after Featherstone (*Rigid Body Dynamics Algorithms*,
//! 2008) and the layout of Pinocchio (Carpentier et al.): a constant [`SerialModel`] (what the arm
//! is), a [`Workspace`] of scratch space made once per model (nothing is allocated after it), and
//! free functions for the algorithms.
//!
//! Conventions: joint i moves body i; `Joint::placement` maps body i-1's frame (the base for
//! i = 0) to joint i's frame at q_i = 0; joint i's motion is a rotation about (revolute) or a
//! translation along (prismatic) its unit `axis`, expressed in its own frame, and body i's frame
//! is joint i's frame after that motion. Each body's inertia is given by its ten dynamic
//! parameters about its own frame's origin, in the order of [`Inertial::pi`]. Gravity is a
//! vector in the base frame. Sign convention of docs/EQUATIONS.md:
//! M(q) q'' + C(q,q') q' + F q' + g(q) = tau.

pub mod model;
pub mod spatial;

pub use model::{Inertial, Joint, JointKind, Limits, SerialModel, MAX_DOF};
pub use spatial::{ArticulatedInertia, Force, Inertia, Motion, Transform};

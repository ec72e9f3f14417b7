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
//!
//! Spatial vectors are Featherstone's, `[angular; linear]` ([`spatial`]); so are the rows of
//! the [`jacobian`]. Algorithms take `&SerialModel, &mut Workspace`, inputs as slices of
//! length n and write outputs into `&mut [f64]` of length n or the top-left n x n of a
//! [`JointMatrix`]:
//!
//! | function | computes | Featherstone (2008) |
//! |---|---|---|
//! | [`rnea`] | M q'' + C q' + g | RNEA, Table 5.1 |
//! | [`rnea_two_velocity`] | M zeta + C(q, q') xi + g, Christoffel C | RNEA on two velocities (Niemeyer & Slotine 1991) |
//! | [`gravity`] | g(q) | RNEA with q' = q'' = 0 |
//! | [`coriolis_matrix`] | C(q, q'), M' = C + Cᵀ | column j = the two-velocity RNEA on e_j |
//! | [`crba`] | M(q) | CRBA, Table 6.2 |
//! | [`aba`] | M⁻¹ (tau - C q' - g) | ABA, Table 7.1 |
//! | [`forward_dynamics_cholesky`] | the same | CRBA + Cholesky, §6.5 |
//! | [`forward_kinematics`], [`jacobian`] | ^0M_i, J of a point on a body | §2.8, §4.4 |
//! | [`jacobian_derivative`], [`point_bias_acceleration`] | J', and J' q' (the point's classical acceleration at q'' = 0) | §2.6 / §4.4, outward velocity pass |
//! | [`kinetic_energy`], [`potential_energy`] | T, U | |
//! | [`friction`] | F_v q' + F_c sign q' (not in the others) | |
//! | [`regressor`] | Y(q, q', xi, zeta), Y theta = M zeta + C xi + g (+ F_v xi + F_c sign xi) | recursive (Atkeson et al. 1986; Niemeyer & Slotine 1991) |
//! | [`base_parameters`] | the identifiable combinations theta_b = K theta, Y = Y_b K | QR with pivoting (Gautier 1991) |
//! | [`check_body`], [`check_bodies`] | m > 0, I_c positive semi-definite (point masses and rods pass), triangle inequality | |
//!
//! None allocates once the workspace exists (tests/alloc.rs counts),
//! except [`base_parameters`], made once at start.

// The algorithms index several per-body arrays in step, as Featherstone's tables do.
#![allow(clippy::needless_range_loop)]

mod aba;
pub mod base_params;
pub mod consistency;
mod crba;
mod dh;
mod energy;
mod kinematics;
pub mod model;
mod regressor;
mod rnea;
pub mod sample;
pub mod spatial;
mod workspace;

pub use model::{Inertial, Joint, JointKind, Limits, SerialModel, MAX_DOF};
pub use spatial::{ArticulatedInertia, Force, Inertia, Motion, Transform};

pub use aba::aba;
pub use base_params::{base_parameters, BaseOptions, BaseParameters};
pub use consistency::{check_bodies, check_body, check_rotational_inertia, BodyInconsistency, Inconsistency};
pub use crba::{cholesky_in_place, cholesky_solve, crba, forward_dynamics_cholesky, NotPositiveDefinite};
pub use dh::DhLink;
pub use energy::{kinetic_energy, potential_energy};
pub use kinematics::{forward_kinematics, jacobian, jacobian_derivative, point_bias_acceleration};
pub use regressor::{
    regressor, FrictionColumns, Regressor, RegressorMatrix, BODY_PARAMS, BODY_PARAM_NAMES, MAX_PARAMS,
};
pub use rnea::{coriolis_matrix, friction, gravity, rnea, rnea_two_velocity};
pub use workspace::{Jacobian, JointMatrix, Workspace};

//! The pure core of the arm-control stack: arm models and regressors, control laws,
//! trajectories, integrators and loop statistics. No IPC, no allocation on the per-tick paths,
//! so it runs the same in the real-time nodes and in an in-process simulation.

pub mod conditions;
pub mod integrator;
pub mod law;
pub mod model;
pub mod rng;
pub mod safety;
pub mod sim;
pub mod stats;
pub mod task;
pub mod trajectory;

pub use model::{MatN, VecN};

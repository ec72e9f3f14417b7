//! Any serial arm from its URDF: [`load`] parses the file with urdf-rs and builds the constant
//! [`rbd::SerialModel`] the dynamics algorithms read (docs/URDF.md).
//!
//! - The actuated chain is [`LoadOptions::joints`], or by default every movable joint, which must
//!   then form one chain from the root link.
//! - Every other movable joint is locked ([`LoadOptions::locked`], else the joint it mimics,
//!   else 0); links attached through fixed or locked joints merge into the body they hang from
//!   (their inertias summed about its frame), and into the fixed base before the first joint.
//! - Joint i's placement is the pose of its frame in body i-1's (the base link's for i = 1) at
//!   q = 0, composed through every fixed or locked joint between; body i's frame is the URDF
//!   frame of joint i's child link.
//! - `<limit>` gives the arm's limits, `<dynamics damping friction>` its viscous and Coulomb
//!   friction; gravity is (0, 0, -9.81) in the root link's frame (a caller may change
//!   `SerialModel::gravity`).
//!
//! Every error names the file, the element and its attribute, with the element's line and
//! column: `robots/bad.urdf:12:7: joint "elbow": <axis xyz="0 0 0">: axis must be non-zero ...`.

mod build;
mod error;
mod inertia;
mod pose;
mod scan;
mod tree;

use std::path::Path;

use nalgebra::Isometry3;
use rbd::SerialModel;

pub use error::UrdfError;
pub use inertia::{check_inertia, InertiaDefect};
pub use pose::rpy;

/// How to read a URDF as a serial arm.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// The actuated chain, from the base outwards; None: every movable joint, which must then
    /// form one chain.
    pub joints: Option<Vec<String>>,
    /// Positions of movable joints outside the chain (rad or m); others are locked at the
    /// position of the joint they mimic, or at 0.
    pub locked: Vec<(String, f64)>,
    /// Accept link inertias that violate the triangle inequality, as some published parameter
    /// sets do (the PUMA 560's of Armstrong, Khatib and Burdick, 1986); each becomes a warning
    /// of the loaded arm. A negative mass or an inertia that is not positive semi-definite is
    /// always an error.
    pub allow_triangle_violation: bool,
}

/// A named link frame, rigidly attached to a body (a flange, a tool centre point, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The URDF link's name.
    pub name: String,
    /// Index of the body it moves with (joint index, 0-based); None for the fixed base.
    pub body: Option<usize>,
    /// The link's frame in that body's frame (in the base frame for the base).
    pub placement: Isometry3<f64>,
}

/// A loaded arm: the model, every link's frame, and the joints that were locked.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfArm {
    pub model: SerialModel,
    pub frames: Vec<Frame>,
    /// Movable joints outside the chain and the positions they were locked at.
    pub locked: Vec<(String, f64)>,
    /// What was accepted under [`LoadOptions::allow_triangle_violation`], in the error format.
    pub warnings: Vec<String>,
}

impl UrdfArm {
    pub fn frame(&self, link: &str) -> Option<&Frame> {
        self.frames.iter().find(|f| f.name == link)
    }
}

/// The serial model of the URDF file at `path`.
pub fn load(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<SerialModel, UrdfError> {
    load_arm(path, opts).map(|a| a.model)
}

/// Largest URDF file read, bytes.
pub const MAX_URDF_BYTES: u64 = 64 << 20;

/// The serial model of the URDF file at `path`, with its link frames.
pub fn load_arm(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<UrdfArm, UrdfError> {
    let path = path.as_ref();
    let fail = |reason: String| UrdfError {
        file: path.to_path_buf(),
        line_col: None,
        context: String::new(),
        reason,
    };
    // A robot description is text of at most a few MB: read one byte past the cap to tell a
    // file at the cap from something endless (a symlink to /dev/zero).
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| std::io::Read::read_to_end(&mut std::io::Read::take(f, MAX_URDF_BYTES + 1), &mut bytes))
        .map_err(|e| fail(format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_URDF_BYTES {
        return Err(fail(format!("larger than {} MiB", MAX_URDF_BYTES >> 20)));
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8: {e}")))?;
    load_str(&text, path, opts)
}

/// The serial model of URDF `text`; `file` names it in the messages.
pub fn load_str(text: &str, file: &Path, opts: &LoadOptions) -> Result<UrdfArm, UrdfError> {
    let src = error::Source::new(file, text);
    scan::check_text(&src)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| src.plain("", format!("not a valid URDF: {e}")))?;
    build::build(&robot, &src, opts)
}

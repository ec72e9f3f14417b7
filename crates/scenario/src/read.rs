//! Reading the files a scenario names, with a cap: a scenario or a table is a small text file,
//! and a path to something endless (a symlink to /dev/zero, a huge file) must be an input error,
//! not a process that grows without bound.

use std::io::Read;
use std::path::Path;

/// Largest scenario or trajectory table read, bytes.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Why a file was not read.
#[derive(Debug)]
pub enum ReadError {
    Io(std::io::Error),
    /// More than [`MAX_FILE_BYTES`]; reading stopped there.
    TooLarge,
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io(e) => write!(f, "{e}"),
            Self::TooLarge => write!(f, "larger than {} MiB", MAX_FILE_BYTES >> 20),
        }
    }
}

/// The bytes of `path`, reading at most one byte past [`MAX_FILE_BYTES`] (to tell "exactly the
/// cap" from "more").
pub fn read_capped(path: &Path) -> Result<Vec<u8>, ReadError> {
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ReadError::TooLarge);
    }
    Ok(bytes)
}

//! Errors of the film stage. Every variant that concerns a file names its path.

use std::path::PathBuf;

use super::Tile;

/// Why a film could not be created, filled or written.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// The requested image size is zero or beyond the supported limits.
    #[error("invalid image size {width}x{height}: {reason}")]
    InvalidSize {
        width: u32,
        height: u32,
        reason: String,
    },
    /// The size passed the limits but the buffers could not be allocated.
    #[error("cannot allocate film buffers for {width}x{height} pixels")]
    OutOfMemory { width: u32, height: u32 },
    /// A tile buffer was merged into a film it does not fit (a renderer bug, e.g. a tile of a
    /// different film).
    #[error(
        "tile at ({}, {}) of size {}x{} does not fit the {width}x{height} film",
        tile.x0, tile.y0, tile.width, tile.height
    )]
    TileOutOfBounds { tile: Tile, width: u32, height: u32 },
    /// A crop or tile window that is empty or leaves the frame.
    #[error(transparent)]
    Window(#[from] super::WindowError),
    /// The output path cannot be used (missing parent directory, is a directory, ...).
    #[error("{path}: {problem}")]
    InvalidPath { path: PathBuf, problem: String },
    /// An I/O operation on (or next to) the output path failed.
    #[error("{path}: {action}: {source}")]
    Io {
        path: PathBuf,
        /// What was being done, e.g. "cannot create temporary file .x.exr.tmp-12-0".
        action: String,
        #[source]
        source: std::io::Error,
    },
    /// The `exr` crate rejected the image or failed while encoding it.
    #[error("{path}: cannot encode OpenEXR: {source}")]
    Exr {
        path: PathBuf,
        #[source]
        source: ::exr::error::Error,
    },
    /// The `image` crate failed while encoding the PNG preview.
    #[error("{path}: cannot encode PNG: {source}")]
    Png {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// An EXR header attribute cannot be written as given (reserved or malformed name).
    #[error("EXR metadata attribute {name:?}: {problem}")]
    InvalidMetadata { name: String, problem: String },
}

impl FilmError {
    /// Shorthand for [`FilmError::Io`].
    pub(crate) fn io(
        path: &std::path::Path,
        action: impl Into<String>,
        source: std::io::Error,
    ) -> FilmError {
        FilmError::Io {
            path: path.to_path_buf(),
            action: action.into(),
            source,
        }
    }

    /// Shorthand for [`FilmError::InvalidPath`].
    pub(crate) fn invalid_path(path: &std::path::Path, problem: impl Into<String>) -> FilmError {
        FilmError::InvalidPath {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

//! Errors of scene loading. Every variant names the file it concerns.

use std::path::PathBuf;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A directory (or other non-file) was given as the scene.
    #[error("{0}: is a directory, not a scene file")]
    NotAFile(PathBuf),
    /// The extension is not one of the supported formats.
    #[error("{0}: unknown scene format (expected .obj, .gltf, .glb, .ply or .stl)")]
    UnknownFormat(PathBuf),
    /// The OBJ/MTL parser rejected the file.
    #[error("{path}: malformed OBJ: {message}")]
    Obj { path: PathBuf, message: String },
    /// The PLY reader rejected the file.
    #[error("{path}: malformed PLY: {message}")]
    Ply { path: PathBuf, message: String },
    /// The STL reader rejected the file.
    #[error("{path}: malformed STL: {message}")]
    Stl { path: PathBuf, message: String },
    /// The glTF parser or importer rejected the file.
    #[error("{path}: malformed glTF: {message}")]
    Gltf { path: PathBuf, message: String },
    /// A referenced file (buffer, texture, material library) is missing or unreadable.
    #[error("{path}: referenced file {referenced}: {message}")]
    MissingReference {
        path: PathBuf,
        referenced: String,
        message: String,
    },
    /// A texture could not be decoded.
    #[error("{path}: texture {texture}: {message}")]
    Texture {
        path: PathBuf,
        texture: String,
        message: String,
    },
    /// Data that parses but is invalid: out-of-range index, NaN position, ...
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// After skipping what is unusable, nothing is left to render.
    #[error("{0}: the scene contains no triangles")]
    Empty(PathBuf),
}

impl LoadError {
    /// Shorthand for [`LoadError::Invalid`].
    pub fn invalid(path: &std::path::Path, message: impl Into<String>) -> LoadError {
        LoadError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

//! Errors of the commands, grouped by what the user has to fix; each group has an exit code.

use crate::accel::embree::EmbreeError;
use crate::film::FilmError;
use crate::render::{CameraError, RenderError};
use crate::scene::LoadError;

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The scene file is missing, malformed or unusable.
    #[error(transparent)]
    Scene(#[from] LoadError),
    /// The camera options or the scene's camera are unusable.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// An option's value is out of range or inconsistent.
    #[error("{0}")]
    Usage(String),
    /// The output could not be written.
    #[error(transparent)]
    Output(#[from] FilmError),
    /// Embree failed.
    #[error(transparent)]
    Embree(#[from] EmbreeError),
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The parts given to `merge` do not make one frame.
    #[error(transparent)]
    Merge(#[from] crate::film::merge::MergeError),
    /// Writing to stdout failed (e.g. `--json` to a closed pipe).
    #[error("cannot write to standard output: {0}")]
    Stdout(#[from] std::io::Error),
}

impl CliError {
    /// The process exit code: 2 bad usage (as clap's), 3 bad scene, camera or parts, 4 output
    /// failure, 5 Embree or render failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Scene(_) | CliError::Camera(_) => 3,
            CliError::Merge(crate::film::merge::MergeError::Write(_)) => 4,
            CliError::Merge(_) => 3,
            CliError::Output(_) | CliError::Stdout(_) => 4,
            CliError::Render(RenderError::Film(_)) => 2,
            CliError::Embree(_) | CliError::Render(_) => 5,
        }
    }
}

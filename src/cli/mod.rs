//! The command line: clap definitions and the commands, which run the pipeline
//! files → Scene → Embree → renderer → film → files. `main.rs` only parses, calls [`run`] and
//! maps [`CliError`] to an exit code.

mod args;
mod error;
mod explain;
mod frame;
mod info;
mod render;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

pub use args::{Cli, Command, ExplainArgs, FrameArgs, InfoArgs, RenderArgs, SceneArgs};
pub use error::CliError;

use crate::accel::embree::{Device, EmbreeScene};
use crate::accel::BuildOptions;
use crate::scene::{builtin, Scene};

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Render(a) => render::run(&a),
        Command::Info(a) => info::run(&a),
        Command::Explain(a) => explain::run(&a),
    }
}

/// A scene loaded and built into Embree, with the times each step took.
pub(crate) struct Loaded {
    pub scene: Scene,
    /// The scene file, or the built-in scene's name.
    pub name: String,
    pub accel: EmbreeScene,
    pub load_seconds: f64,
    pub build_seconds: f64,
}

/// Loads the scene file (or the built-in scene) and builds its BVH, printing the loader's
/// warnings to stderr.
pub(crate) fn load_and_build(
    path: Option<&Path>,
    options: BuildOptions,
    quiet: bool,
) -> Result<Loaded, CliError> {
    let start = Instant::now();
    let (scene, name) = match path {
        Some(p) => (Scene::load(p)?, p.display().to_string()),
        None => (builtin::default_scene()?, builtin::NAME.to_string()),
    };
    let load_seconds = start.elapsed().as_secs_f64();
    if !quiet {
        print_warnings(&scene, &name);
    }
    let start = Instant::now();
    let device = Arc::new(Device::new()?);
    let accel = EmbreeScene::build(device, &scene, options)?;
    let build_seconds = start.elapsed().as_secs_f64();
    Ok(Loaded {
        scene,
        name,
        accel,
        load_seconds,
        build_seconds,
    })
}

fn print_warnings(scene: &Scene, name: &str) {
    let w = &scene.warnings;
    for m in &w.messages {
        eprintln!("warning: {m}");
    }
    if w.skipped_non_triangle_primitives > 0 {
        eprintln!(
            "warning: {name}: skipped {} primitive(s) that are points or lines",
            w.skipped_non_triangle_primitives
        );
    }
    if w.degenerate_triangles > 0 {
        eprintln!(
            "warning: {name}: dropped {} zero-area triangle(s)",
            w.degenerate_triangles
        );
    }
    if w.repaired_normals > 0 {
        eprintln!(
            "warning: {name}: regenerated {} zero-length or non-finite normal(s)",
            w.repaired_normals
        );
    }
}

/// The default output file of `render`.
pub fn default_output() -> PathBuf {
    PathBuf::from("render.exr")
}

//! The command line: clap definitions and the commands, which run the pipeline
//! files → Scene → BVH (Embree or obvhs, `--backend`) → renderer → film → files. `main.rs`
//! only parses, calls [`run`] and maps [`CliError`] to an exit code.

/// Runs `$body` with `$a` bound to the concrete accelerator of a [`Built`]: one `match` per
/// command, so the renderer is instantiated for each backend and no query is dispatched
/// dynamically.
macro_rules! with_accel {
    ($built:expr, |$a:ident| $body:expr) => {
        match $built {
            $crate::cli::Built::Embree($a) => $body,
            $crate::cli::Built::Obvhs($a) => $body,
        }
    };
}

mod args;
mod bench;
mod error;
mod explain;
mod frame;
mod info;
mod job;
mod merge;
mod render;
pub mod session;
mod study;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

pub use args::{
    BenchArgs, BenchBackend, Cli, Command, EmbreeArgs, ExplainArgs, FrameArgs, InfoArgs,
    RenderArgs, SceneArgs,
};
pub use error::CliError;
pub use study::StudyArgs;

use crate::accel::embree::{Device, EmbreeScene};
use crate::accel::obvhs::{ObvhsScene, OBVHS_VERSION};
use crate::accel::{Backend, BuildOptions};
use crate::scene::{builtin, Scene};
use args::BvhLayout;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Render(a) => render::run(&a),
        Command::Info(a) => info::run(&a),
        Command::Explain(a) => explain::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Study(a) => study::run(&a),
        Command::Merge(a) => merge::run(&a),
    }
}

/// The BVH of the chosen backend. Commands reach the concrete type through `with_accel!`.
pub(crate) enum Built {
    Embree(EmbreeScene),
    Obvhs(ObvhsScene),
}

impl Built {
    /// The backend and its version, e.g. `embree 3.13.5` or `obvhs 0.4`: what the EXR header's
    /// `raytreeBackend` and `info` report.
    pub fn backend_text(&self) -> String {
        match self {
            Built::Embree(a) => format!("embree {}", a.device().version()),
            Built::Obvhs(_) => format!("obvhs {OBVHS_VERSION}"),
        }
    }

    /// Top-level geometries: Embree's baked primitives plus instances; for obvhs, every
    /// (instance, primitive) pair, all flattened into one BVH.
    pub fn top_level_geometries(&self) -> usize {
        match self {
            Built::Embree(a) => a.top_level_geometries(),
            Built::Obvhs(a) => a.top_level_geometries(),
        }
    }

    /// The Embree device, when Embree built the BVH.
    pub fn embree_device(&self) -> Option<&Device> {
        match self {
            Built::Embree(a) => Some(a.device()),
            Built::Obvhs(_) => None,
        }
    }
}

/// A scene loaded and built into the chosen backend, with the times each step took.
pub(crate) struct Loaded {
    pub scene: Scene,
    /// The scene file, or the built-in scene's name.
    pub name: String,
    pub accel: Built,
    pub load_seconds: f64,
    pub build_seconds: f64,
    /// The quality and flags the BVH was built with (`--quality auto` resolved).
    pub build_options: BuildOptions,
    /// What the default camera, light rig and attenuation are fitted to: the scene's bounds
    /// at rest, or, when an animation is posed, all that it sweeps through
    /// ([`Scene::swept_bounds`]), so that they hold still through the animation and keep its
    /// motion in the picture.
    pub framing_bounds: crate::scene::Bounds,
    /// The animations posed (`--time`, `--frame`, `--animation`; several for `all`), whose
    /// moving instances the BVH places as Embree instances; `None` at rest.
    pub animation: Option<Vec<usize>>,
    /// What its renders share (texture pyramids, the map's levels and light directions):
    /// built by the first render, reused by the frames and views after it.
    pub cache: crate::render::RenderCache,
}

/// The animations `--animation` names: one by name, else by index (default the first), or
/// `all` of them played together (unless a clip is named `all`).
pub(crate) fn pick_animation(
    scene: &crate::scene::Scene,
    name: &str,
    choice: Option<&str>,
) -> Result<Vec<usize>, CliError> {
    let list = &scene.animations;
    if choice == Some("all") && !list.iter().any(|a| a.name == "all") && !list.is_empty() {
        return Ok((0..list.len()).collect());
    }
    pick_one_animation(scene, name, choice).map(|i| vec![i])
}

fn pick_one_animation(
    scene: &crate::scene::Scene,
    name: &str,
    choice: Option<&str>,
) -> Result<usize, CliError> {
    let list = &scene.animations;
    if list.is_empty() {
        return Err(CliError::Usage(format!(
            "{name}: --time/--animation: the scene has no animations"
        )));
    }
    let Some(choice) = choice else {
        return Ok(0);
    };
    if let Some(i) = list.iter().position(|a| a.name == choice) {
        return Ok(i);
    }
    match choice.parse::<usize>() {
        Ok(i) if i < list.len() => Ok(i),
        _ => Err(CliError::Usage(format!(
            "{name}: --animation {choice}: no such animation (the scene has {}: {})",
            list.len(),
            list.iter()
                .take(10)
                .map(|a| a.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// Loads the scene file (or the built-in scene) and builds its BVH with the backend, quality
/// and Embree configuration `a` selects, printing the loader's warnings to stderr.
pub(crate) fn load_and_build(a: &SceneArgs, quiet: bool) -> Result<Loaded, CliError> {
    // raytree's check of the Embree configuration fails before any loading; Embree's own
    // after it (a device starts Embree's thread pool, which a file refused on loading does not
    // need).
    a.embree.config()?;
    let path = a.scene.as_deref();
    let start = Instant::now();
    let (scene, name) = match path {
        Some(p) => (Scene::load(p)?, p.display().to_string()),
        None => (builtin::default_scene()?, builtin::NAME.to_string()),
    };
    let mut scene = scene;
    if let Some(v) = &a.variant {
        scene
            .select_variant(v)
            .map_err(|e| CliError::Usage(format!("{name}: --variant {v}: {e}")))?;
    }
    if let Some(path) = &a.environment.environment {
        let mut env = crate::scene::environment::Environment::load(path)?;
        env.rotation = a.environment.environment_rotate.to_radians();
        env.intensity = a.environment.environment_intensity;
        scene.environment = Some(env);
    }
    let mut framing_bounds = None;
    let mut animation = None;
    if a.time.is_some() || a.animation.is_some() {
        let clips = pick_animation(&scene, &name, a.animation.as_deref())?;
        // Before posing: the sweep starts from the rest pose.
        framing_bounds = Some(scene.swept_bounds(&clips));
        let ignored = scene.pose_clips(&clips, a.time.unwrap_or(0.0));
        let label = match clips[..] {
            [one] => scene.animations[one].name.clone(),
            _ => "all".into(),
        };
        animation = Some(clips);
        if ignored > 0 && !quiet {
            eprintln!(
                "warning: {name}: {ignored} channel(s) of animation '{label}' drive nodes given as a matrix; left at rest"
            );
        }
    }
    let framing_bounds = framing_bounds.unwrap_or_else(|| scene.bounds());
    let load_seconds = start.elapsed().as_secs_f64();
    if !quiet {
        print_warnings(&scene, &name);
    }
    let build_options = a.build_options(scene.unique_triangle_count());
    let (accel, build_seconds) = build(a, build_options, &scene, &name, quiet, None)?;
    Ok(Loaded {
        build_options,
        scene,
        name,
        accel,
        load_seconds,
        build_seconds,
        framing_bounds,
        animation,
        cache: Default::default(),
    })
}

/// The BVH of `scene` with `options` on the backend and Embree configuration `a` asks for,
/// and its build seconds.
/// `device`: an Embree device to build on (else a new one from `a`'s configuration).
fn build(
    a: &SceneArgs,
    options: BuildOptions,
    scene: &Scene,
    name: &str,
    quiet: bool,
    device: Option<Arc<Device>>,
) -> Result<(Built, f64), CliError> {
    let start = Instant::now();
    let accel = match a.backend {
        Backend::Embree => {
            let device = match device {
                Some(d) => d,
                None => Arc::new(a.embree.device()?),
            };
            Built::Embree(EmbreeScene::build(device, scene, options)?)
        }
        Backend::Obvhs => {
            if options.robust && !quiet {
                eprintln!("warning: --robust has no effect with --backend obvhs");
            }
            if a.bvh == BvhLayout::Compact && !quiet {
                eprintln!("warning: --bvh compact has no effect with --backend obvhs");
            }
            // Only a scene past 2³² triangles fails, which is a usage limit of this backend.
            let built = ObvhsScene::build(scene, options)
                .map_err(|e| CliError::Usage(format!("{name}: {e}")))?;
            Built::Obvhs(built)
        }
    };
    Ok((accel, start.elapsed().as_secs_f64()))
}

/// Rebuilds `loaded`'s BVH for its scene as it is now (posed at another time), on the same
/// Embree device (one per process, as `accel::embree` intends).
pub(crate) fn rebuild(a: &SceneArgs, loaded: &mut Loaded) -> Result<(), CliError> {
    // Embree: the animation's moving instances re-placed, the rest of the BVH kept (a
    // deformed mesh's vertices move: its scene is built again).
    if let (Built::Embree(e), Some(_), true) = (
        &mut loaded.accel,
        &loaded.animation,
        loaded.scene.deformations.is_empty(),
    ) {
        let start = Instant::now();
        e.move_instances(&loaded.scene)?;
        loaded.build_seconds = start.elapsed().as_secs_f64();
        return Ok(());
    }
    let device = match &loaded.accel {
        Built::Embree(e) => Some(e.shared_device()),
        Built::Obvhs(_) => None,
    };
    let options = loaded.build_options;
    let (accel, seconds) = build(a, options, &loaded.scene, &loaded.name, true, device)?;
    loaded.accel = accel;
    loaded.build_seconds = seconds;
    Ok(())
}

/// A usage error when a `width × height` image has more pixels than the film supports (checked
/// before anything is loaded or allocated).
pub(crate) fn check_pixels(width: u32, height: u32) -> Result<(), CliError> {
    let pixels = u64::from(width) * u64::from(height);
    if pixels > crate::film::MAX_PIXELS {
        return Err(CliError::Usage(format!(
            "{width}×{height} is {pixels} pixels; at most {} are supported",
            crate::film::MAX_PIXELS
        )));
    }
    Ok(())
}

/// Prints a command's report on stdout: pretty JSON with `--json`, else its text form.
pub(crate) fn print_report<R: serde::Serialize>(
    json: bool,
    report: &R,
    text: impl FnOnce(&mut std::io::StdoutLock<'static>, &R) -> std::io::Result<()>,
) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if json {
        let json = serde_json::to_string_pretty(report).map_err(std::io::Error::other)?;
        writeln!(out, "{json}")?;
    } else {
        text(&mut out, report)?;
    }
    Ok(())
}

fn print_warnings(scene: &Scene, name: &str) {
    for m in warning_lines(scene, name) {
        eprintln!("warning: {m}");
    }
}

/// The loader's warnings about `scene` (file `name`), one message each.
fn warning_lines(scene: &Scene, name: &str) -> Vec<String> {
    let w = &scene.warnings;
    let mut out = w.messages.clone();
    if w.skipped_non_triangle_primitives > 0 {
        out.push(format!(
            "{name}: skipped {} primitive(s) that are points or lines",
            w.skipped_non_triangle_primitives
        ));
    }
    if w.degenerate_triangles > 0 {
        out.push(format!(
            "{name}: dropped {} zero-area triangle(s)",
            w.degenerate_triangles
        ));
    }
    if w.repaired_normals > 0 {
        out.push(format!(
            "{name}: regenerated {} zero-length or non-finite normal(s)",
            w.repaired_normals
        ));
    }
    out
}

/// The default output file of `render`.
pub fn default_output() -> PathBuf {
    PathBuf::from("render.exr")
}

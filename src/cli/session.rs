//! A scene loaded once and rendered many times: what the Python package (`python/`) holds
//! between calls. Its options are the command line's: a session parses the same flags as
//! `raytree render`, with the same defaults, checks and messages, and renders and writes through
//! the same code, so its images are the command's bit for bit.

use std::ffi::OsString;
use std::sync::atomic::AtomicBool;

use clap::Parser;

pub use super::render::Image;
use super::render::{render_image, Job};
use super::{load_and_build, Cli, CliError, Command, Loaded, RenderArgs};
use crate::accel::{Accelerator, Hit, Ray};

/// A loaded and built scene, with the scene options it was loaded with.
pub struct Session {
    loaded: Loaded,
    /// The scene's part of the command line (the file, `--environment`, …).
    scene_args: Vec<OsString>,
    /// What those options parse to, to tell whether a render asks for another load.
    scene_key: String,
}

/// One closest-hit query's answer ([`Session::trace`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceHit {
    /// The hit: distance (in units of the direction), barycentrics, instance and primitive.
    pub hit: Hit,
    /// The triangle's geometric normal, world space, unit.
    pub normal: glam::Vec3,
}

/// `value` as `--json` prints it, read back: its f32 numbers are the printed shortest decimals
/// (a direct conversion would widen them to f64 and print other digits).
pub(super) fn as_printed(value: &impl serde::Serialize) -> Result<serde_json::Value, CliError> {
    serde_json::to_string(value)
        .and_then(|text| serde_json::from_str(&text))
        .map_err(|e| CliError::Usage(format!("JSON: {e}")))
}

/// `raytree COMMAND ARGS` parsed, or the parser's message as a usage error.
fn parse_command(command: &str, args: &[OsString]) -> Result<Command, CliError> {
    let argv = ["raytree", command]
        .into_iter()
        .map(OsString::from)
        .chain(args.iter().cloned());
    let cli = Cli::try_parse_from(argv).map_err(|e| CliError::Usage(clap_message(&e)))?;
    Ok(cli.command)
}

/// `raytree render ARGS` parsed.
fn parse(args: &[OsString]) -> Result<RenderArgs, CliError> {
    match parse_command("render", args)? {
        Command::Render(a) => Ok(a),
        _ => Err(CliError::Usage("not a render command line".into())),
    }
}

/// Joins the parts of a tiled or cropped render into `output` as `raytree merge` does, bit for
/// bit (`args`: the part files, then `-o OUTPUT`).
pub fn merge(args: &[OsString]) -> Result<(), CliError> {
    let mut all = args.to_vec();
    all.push("-q".into());
    match parse_command("merge", &all)? {
        Command::Merge(a) => super::merge::run(&a),
        _ => Err(CliError::Usage("not a merge command line".into())),
    }
}

/// The first line of a clap error, without its `error: ` prefix and usage block.
fn clap_message(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let first = text.lines().next().unwrap_or("invalid options");
    first.trim_start_matches("error: ").trim().to_string()
}

impl Session {
    /// Loads and builds the scene as `raytree render SCENE_ARGS` would (no SCENE: the built-in
    /// scene), without printing its warnings ([`Session::warnings`] has them).
    pub fn load(scene_args: &[OsString]) -> Result<Session, CliError> {
        let a = parse(scene_args)?;
        let loaded = load_and_build(&a.frame.scene, true)?;
        Ok(Session {
            loaded,
            scene_args: scene_args.to_vec(),
            scene_key: format!("{:?}", a.frame.scene),
        })
    }

    /// The loader's warnings, one message each.
    pub fn warnings(&self) -> Vec<String> {
        super::warning_lines(&self.loaded.scene, &self.loaded.name)
    }

    /// What `raytree info --json` reports of the scene.
    pub fn info(&self) -> Result<serde_json::Value, CliError> {
        let a = parse(&self.scene_args)?;
        let report = super::info::report_of(&self.loaded, &a.frame.scene)?;
        as_printed(&report)
    }

    /// Renders as `raytree render SCENE_ARGS RENDER_ARGS` would, the scene loaded once: only
    /// options that change how it loads (`--time`, `--variant`, …) load it again. Setting
    /// `cancel` (from another thread) stops it early with [`RenderError::Cancelled`].
    ///
    /// [`RenderError::Cancelled`]: crate::render::RenderError::Cancelled
    pub fn render(
        &mut self,
        render_args: &[OsString],
        cancel: &AtomicBool,
    ) -> Result<Image, CliError> {
        let mut all = self.scene_args.clone();
        all.extend(render_args.iter().cloned());
        let a = parse(&all)?;
        super::check_pixels(a.frame.width, a.frame.height)?;
        if a.frames.is_some() || a.turntable.is_some() || a.frame_number.is_some() {
            return Err(CliError::Usage(
                "--frames, --turntable and --frame make sequences: render each frame's camera \
                 or time instead"
                    .into(),
            ));
        }
        let key = format!("{:?}", a.frame.scene);
        if key != self.scene_key {
            self.loaded = load_and_build(&a.frame.scene, true)?;
            self.scene_args = all;
            self.scene_key = key;
        }
        let job = Job::single(&a, &self.loaded)?;
        render_image(&a, &self.loaded, &job, false, cancel)
    }

    /// What `raytree explain SCENE_ARGS ARGS --json` reports (`ARGS` with `--pixel X,Y`): the
    /// pixel's ray tree node by node, with every term. Scene options must be the load's.
    pub fn explain(&self, args: &[OsString]) -> Result<serde_json::Value, CliError> {
        let mut all = self.scene_args.clone();
        all.extend(args.iter().cloned());
        let a = match parse_command("explain", &all)? {
            Command::Explain(a) => a,
            _ => return Err(CliError::Usage("not an explain command line".into())),
        };
        if format!("{:?}", a.frame.scene) != self.scene_key {
            return Err(CliError::Usage(
                "explain: scene options (--time, --variant, …) belong to raytree.load()".into(),
            ));
        }
        super::explain::report_json(&a, &self.loaded)
    }

    /// Closest hits of rays from `origins` along `directions` (not necessarily unit; `t` is
    /// in their units) beyond `tmin`: Embree's (or obvhs') answer, as the renderer asks it.
    pub fn trace(&self, rays: &[Ray]) -> Vec<Option<TraceHit>> {
        with_accel!(&self.loaded.accel, |accel| trace_with(
            accel,
            &self.loaded.scene,
            rays
        ))
    }

    /// Whether anything lies on each ray within `[tmin, tmax]`.
    pub fn occluded(&self, rays: &[Ray]) -> Vec<bool> {
        with_accel!(&self.loaded.accel, |accel| rays
            .iter()
            .map(|r| accel.occluded(r))
            .collect())
    }
}

fn trace_with<A: Accelerator>(
    accel: &A,
    scene: &crate::scene::Scene,
    rays: &[Ray],
) -> Vec<Option<TraceHit>> {
    let prepared = crate::render::surface::PreparedScene::new(scene);
    rays.iter()
        .map(|r| {
            let hit = accel.intersect(r)?;
            let normal = prepared
                .surface(&hit)
                .map_or(glam::Vec3::ZERO, |s| s.geometric_normal);
            Some(TraceHit { hit, normal })
        })
        .collect()
}

//! clap definitions of every command and option.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

use crate::accel::{BuildOptions, BuildQuality};
use crate::film::ExrCompression;
use crate::render::CameraOverrides;

/// raytree renders glTF 2.0 and OBJ scenes by Whitted-style ray tracing on Intel Embree and
/// writes scene-linear OpenEXR.
///
/// Start with `raytree render` (the built-in scene, to render.exr), then
/// `raytree render path/to/scene.glb -o out.exr --preview out.png`.
#[derive(Debug, Parser)]
#[command(name = "raytree", version, about, long_about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a scene to a linear OpenEXR file (and optionally an sRGB PNG preview).
    ///
    /// With no SCENE, renders the built-in scene (a mirror and a glass sphere over a
    /// checkered floor, after Whitted 1980).
    #[command(after_help = RENDER_EXAMPLES)]
    Render(RenderArgs),
    /// Print what a scene contains: triangles, meshes, instances, materials, lights, cameras,
    /// bounds, load and BVH build times, and the Embree version linked.
    Info(InfoArgs),
}

const RENDER_EXAMPLES: &str = "Examples:
  raytree render                                   built-in scene -> render.exr
  raytree render bunny.obj -o bunny.exr --preview bunny.png
  raytree render scene.glb --camera 0 --width 1920 --height 1080
  raytree render scene.gltf --look-from 0,1,5 --look-at 0,0.5,0 --fov 35 --half

Conventions: right-handed world, +Y up for the framing camera; pixel (0,0) is the top-left;
at 1 sample per pixel a ray passes through the pixel centre.";

/// The scene and how its BVH is built.
#[derive(Debug, Clone, Args)]
pub struct SceneArgs {
    /// Scene file: .gltf, .glb or .obj. Omitted: the built-in scene.
    pub scene: Option<PathBuf>,

    /// BVH build quality.
    #[arg(long, value_enum, default_value_t = BuildQuality::Medium)]
    pub quality: BuildQuality,

    /// Build with Embree's robust (watertight) traversal: slower, no cracks along edges.
    #[arg(long)]
    pub robust: bool,
}

impl SceneArgs {
    /// The build options these flags select.
    pub fn build_options(&self) -> BuildOptions {
        BuildOptions {
            quality: self.quality,
            robust: self.robust,
        }
    }
}

/// Options of `raytree render`.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,

    /// Output OpenEXR file (written atomically: a failed render leaves no partial file).
    #[arg(short, long, default_value = "render.exr", value_name = "FILE.exr")]
    pub output: PathBuf,

    /// Also write an 8-bit sRGB PNG preview of the colour.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,

    /// Image width in pixels.
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,

    /// Image height in pixels.
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: u32,

    /// Render threads (0 = one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
    pub threads: u16,

    /// Store colour, alpha and normals as 16-bit half floats (Z stays 32-bit).
    #[arg(long)]
    pub half: bool,

    /// EXR compression.
    #[arg(long, value_enum, default_value_t = Compression::Zip)]
    pub compression: Compression,

    /// Trace primary rays one by one instead of in 8-wide packets.
    #[arg(long)]
    pub no_packets: bool,

    /// No progress bar and no summary line.
    #[arg(short, long)]
    pub quiet: bool,

    #[command(flatten)]
    pub camera: CameraArgs,
}

/// Camera selection and overrides.
#[derive(Debug, Clone, Args)]
pub struct CameraArgs {
    /// Use the scene's camera with this name or index (default: the first one, or a camera
    /// that frames the whole scene when the file has none).
    #[arg(long, value_name = "NAME|INDEX")]
    pub camera: Option<String>,

    /// Eye position, overriding the camera's.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_from: Option<Vec3>,

    /// Point to look at.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<Vec3>,

    /// Up direction.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<Vec3>,

    /// Vertical field of view in degrees (makes the camera a perspective one).
    #[arg(long, value_name = "DEGREES")]
    pub fov: Option<f32>,
}

impl CameraArgs {
    /// The overrides these flags give.
    pub fn overrides(&self) -> CameraOverrides {
        CameraOverrides {
            select: self.camera.clone(),
            look_from: self.look_from,
            look_at: self.look_at,
            up: self.up,
            fov_degrees: self.fov,
        }
    }
}

/// Options of `raytree info`.
#[derive(Debug, Clone, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    pub scene: SceneArgs,

    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// EXR compression choices on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Compression {
    /// zlib, 16 scan lines per block (the default; read everywhere).
    Zip,
    /// Wavelet (often smaller for noisy renders).
    Piz,
    /// Uncompressed.
    None,
}

impl From<Compression> for ExrCompression {
    fn from(c: Compression) -> Self {
        match c {
            Compression::Zip => ExrCompression::Zip,
            Compression::Piz => ExrCompression::Piz,
            Compression::None => ExrCompression::None,
        }
    }
}

/// Parses `X,Y,Z` into a finite vector.
pub fn parse_vec3(s: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z (three numbers), got '{s}'"));
    }
    let mut v = [0.0f32; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p
            .parse::<f32>()
            .map_err(|_| format!("'{p}' is not a number"))?;
        if !slot.is_finite() {
            return Err(format!("'{p}' is not a finite number"));
        }
    }
    Ok(Vec3::from_array(v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn vec3_parsing() {
        assert_eq!(parse_vec3("1, -2,3.5").unwrap(), Vec3::new(1.0, -2.0, 3.5));
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,2,nan").is_err());
        assert!(parse_vec3("1,2,x").is_err());
    }
}

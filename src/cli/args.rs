//! clap definitions of every command and option.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

use super::CliError;
use crate::accel::embree::{Device, EmbreeConfig, EmbreeError};
use crate::accel::{Backend, BuildOptions, BuildQuality};
use crate::film::ExrCompression;
use crate::render::{Attenuation, CameraOverrides, RayOffset, ShadowMode};
use crate::scene::{Light, LightKind};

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
    /// bounds, load and BVH build times, the Embree version linked, and the effects plan.
    Info(InfoArgs),
    /// Print one pixel's ray tree: every node's hit, local Phong terms, shadow results, f(d),
    /// edge coefficients and share of the pixel. Takes every option `render` takes.
    #[command(after_help = EXPLAIN_EXAMPLES)]
    Explain(ExplainArgs),
    /// Benchmark the BVH backends on a scene: build times, raw query throughput (primary rays
    /// single and in packets, incoherent bounces, shadow rays) on the same ray sets, a full
    /// render and its thread scaling, and the renderer's efficiency: the render's own queries
    /// replayed bare against the render.
    #[command(after_help = BENCH_EXAMPLES)]
    Bench(BenchArgs),
    /// Show what accuracy costs in time: render the scene under sweeps of max depth, spp,
    /// cutoff, Fresnel, shadows, BVH quality, robust mode, ray offset, packets and backend,
    /// and write a report (CSV, Markdown summary, plots, reference and difference images).
    #[command(after_help = super::study::STUDY_EXAMPLES)]
    Study(super::study::StudyArgs),
    /// Join the parts of one render (`render --tile I/N` or `--crop` files) into the full
    /// frame: checks they belong to the same job and cover the frame exactly once, and writes
    /// every channel (Cryptomatte manifests joined, ray counts summed) bit for bit as one
    /// process would have.
    #[command(after_help = MERGE_EXAMPLES)]
    Merge(MergeArgs),
}

const MERGE_EXAMPLES: &str = "Examples:
  for i in 0 1 2 3; do raytree render scene.glb --tile $i/4 -o part.$i.exr; done
  raytree merge part.*.exr -o frame.exr";

/// Options of `raytree merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The parts: EXR files written by `raytree render --tile` or `--crop` for one job.
    #[arg(required = true, value_name = "PART.exr")]
    pub parts: Vec<PathBuf>,

    /// The full frame's file (written atomically).
    #[arg(short, long, value_name = "FULL.exr")]
    pub output: PathBuf,

    /// No summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

const BENCH_EXAMPLES: &str = "Examples:
  raytree bench scenes/obj/stanford-bunny/stanford-bunny.obj --threads 2
  raytree bench scene.glb --backend embree --width 1280 --height 720 --repeat 5 --json

Rates are medians of --repeat runs, in millions of rays per second. efficiency = time of the
render's own queries (recorded from one render, replayed bare on the same threads) / time of
the render: the share of the render that is the accelerator answering its rays.";

const EXPLAIN_EXAMPLES: &str = "Examples:
  raytree explain --pixel 640,300                       a pixel of the built-in scene
  raytree explain scene.obj --pixel 10,20 --json --max-depth 3

The root's total equals the pixel `render` writes with the same options at --spp 1.";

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
    /// Scene file: .gltf, .glb, .obj, .ply or .stl. Omitted: the built-in scene.
    pub scene: Option<PathBuf>,

    /// BVH build quality. auto: medium below 10⁶ triangles to build, low from there on (a
    /// frame of such a scene takes less time with the faster build: docs/scale.md).
    #[arg(long, value_enum, default_value_t = QualityArg::Auto)]
    pub quality: QualityArg,

    /// Build with Embree's robust (watertight) traversal: slower, no cracks along edges.
    /// Embree only: obvhs has no robust mode.
    #[arg(long)]
    pub robust: bool,

    /// BVH memory layout. compact: Embree's compact mode, leaves that index the vertices
    /// instead of copying them (less memory per triangle, slower tracing: docs/scale.md).
    /// auto: fast below 10⁷ triangles to build, compact from there on (where its smaller,
    /// faster build makes up for the slower tracing of a frame). Embree only.
    #[arg(long, value_enum, default_value_t = BvhLayout::Auto)]
    pub bvh: BvhLayout,

    /// BVH library: Embree, or the pure-Rust CWBVH of the obvhs crate (instances flattened to
    /// world space; --quality low/medium/high = obvhs's fast/medium/slow_build).
    #[arg(long, value_enum, default_value_t = Backend::Embree)]
    pub backend: Backend,

    #[command(flatten)]
    pub embree: EmbreeArgs,

    #[command(flatten)]
    pub environment: EnvironmentArgs,

    /// Pose the scene at this time of its animation, seconds (glTF node translation, rotation
    /// and scale, meshes, cameras and lights alike). Default: the rest pose.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = parse_finite)]
    pub time: Option<f32>,

    /// Which animation --time plays: its name or its index (default 0), or `all` of them
    /// together.
    #[arg(long, value_name = "NAME|INDEX")]
    pub animation: Option<String>,

    /// The material variant to show (glTF `KHR_materials_variants`): its name or its index.
    /// Default: the file's default materials.
    #[arg(long, value_name = "NAME|INDEX")]
    pub variant: Option<String>,
}

/// The surroundings: an environment map.
#[derive(Debug, Clone, Default, Args)]
pub struct EnvironmentArgs {
    /// Equirectangular (lat-long) environment map, .hdr or .exr: rays that leave the scene
    /// take its radiance in their direction (camera rays too, unless --background is given).
    /// It also lights the scene (--environment-lights directions per hit, each with its shadow
    /// ray); a file with no lights of its own is then lit by the map alone. Its centre lies
    /// along +X and its top is +Y (as Blender shows the same map behind an imported glTF scene).
    #[arg(long, value_name = "FILE.hdr|FILE.exr")]
    pub environment: Option<PathBuf>,

    /// Rotate the environment map about the up (+Y) axis, degrees, right-handed (at 90 what
    /// faced +X faces −Z).
    #[arg(long, value_name = "DEGREES", default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_finite)]
    pub environment_rotate: f32,

    /// Scale the environment map's radiance.
    #[arg(long, value_name = "K", default_value_t = 1.0, value_parser = parse_non_negative)]
    pub environment_intensity: f32,
}

/// `--bvh`: Embree's default layout or its compact one, or one chosen by the scene's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BvhLayout {
    /// Fast below [`AUTO_COMPACT_TRIANGLES`] triangles to build, compact from there on.
    Auto,
    /// Leaves that hold copies of their triangles' vertices (fastest to trace).
    Fast,
    /// Leaves that index the vertex buffers (`RTC_SCENE_FLAG_COMPACT`).
    Compact,
}

/// From this many triangles to build (each mesh counted once) `--bvh auto` lays the BVH out
/// compact. Measured with benches/scale.py's unique dragons on 2 cores (docs/scale.md): at 10⁷
/// triangles the compact BVH peaks at 95 bytes a triangle against 138, builds in 1.0 s against
/// 1.3 s and traces a 1080p frame in 0.60 s against 0.53 s, so the whole process is no slower;
/// at 10⁸ it saves 4.3 GB and 3 s. Below, the fast layout's quicker tracing is kept.
pub const AUTO_COMPACT_TRIANGLES: usize = 10_000_000;

impl BvhLayout {
    /// Whether a scene of `unique_triangles` to build gets the compact layout.
    pub fn resolve(self, unique_triangles: usize) -> bool {
        match self {
            BvhLayout::Auto => unique_triangles >= AUTO_COMPACT_TRIANGLES,
            BvhLayout::Fast => false,
            BvhLayout::Compact => true,
        }
    }
}

/// `--quality`: a build quality, or one chosen by the scene's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum QualityArg {
    /// Medium below [`AUTO_LOW_QUALITY_TRIANGLES`] triangles to build, low from there on.
    Auto,
    /// Embree's Morton builder (obvhs's fast build).
    Low,
    /// Embree's binned SAH (obvhs's medium build).
    Medium,
    /// Spatial splits (obvhs's slow build).
    High,
}

/// From this many triangles to build (each mesh counted once, however often it is placed)
/// `--quality auto` builds at low quality. Measured on 2 cores with the dragon scenes of
/// benches/scale.py: at 10⁶ unique triangles the medium build takes 0.33 s and the low one
/// 0.13 s, while a 1080p frame traces ~20 % slower on the low BVH (~0.03 s); at 10⁷, 3.5 s
/// against 1.5 s for +0.09 s of render. Below 10⁶ the builds differ by tens of milliseconds and
/// the medium BVH is kept for its faster queries.
pub const AUTO_LOW_QUALITY_TRIANGLES: usize = 1_000_000;

impl QualityArg {
    /// The quality to build a scene of `unique_triangles` with.
    pub fn resolve(self, unique_triangles: usize) -> BuildQuality {
        match self {
            QualityArg::Auto if unique_triangles >= AUTO_LOW_QUALITY_TRIANGLES => BuildQuality::Low,
            QualityArg::Auto | QualityArg::Medium => BuildQuality::Medium,
            QualityArg::Low => BuildQuality::Low,
            QualityArg::High => BuildQuality::High,
        }
    }
}

impl From<BuildQuality> for QualityArg {
    fn from(q: BuildQuality) -> QualityArg {
        match q {
            BuildQuality::Low => QualityArg::Low,
            BuildQuality::Medium => QualityArg::Medium,
            BuildQuality::High => QualityArg::High,
        }
    }
}

impl SceneArgs {
    /// The build options these flags select for a scene of `unique_triangles` to build.
    pub fn build_options(&self, unique_triangles: usize) -> BuildOptions {
        BuildOptions {
            quality: self.quality.resolve(unique_triangles),
            robust: self.robust,
            compact: self.bvh.resolve(unique_triangles),
        }
    }
}

/// Embree's device configuration.
#[derive(Debug, Clone, Default, Args)]
pub struct EmbreeArgs {
    /// Embree's device configuration, handed to rtcNewDevice: e.g. isa=avx2 (force a kernel
    /// family: sse2, sse4.2, avx, avx2, avx512), threads=N (Embree's build threads),
    /// verbose=1 (Embree prints its CPU, ISA and kernel targets). An isa= name Embree does not
    /// know is refused (Embree would silently run SSE2).
    #[arg(long, value_name = "STRING", env = "RAYTREE_EMBREE_CONFIG")]
    pub embree_config: Option<String>,
}

impl EmbreeArgs {
    /// The configuration, checked; a refused one is a usage error naming where it came from.
    pub fn config(&self) -> Result<EmbreeConfig, CliError> {
        let Some(text) = &self.embree_config else {
            return Ok(EmbreeConfig::default());
        };
        EmbreeConfig::parse(text).map_err(|e| CliError::Usage(format!("{}: {e}", self.source())))
    }

    /// A device with this configuration; a refused configuration is a usage error, any other
    /// failure of Embree's an Embree error.
    pub fn device(&self) -> Result<Device, CliError> {
        Device::with_config(&self.config()?).map_err(|e| match e {
            EmbreeError::Config { .. } => CliError::Usage(format!("{}: {e}", self.source())),
            other => CliError::Embree(other),
        })
    }

    /// Where the configuration came from, for messages.
    fn source(&self) -> &'static str {
        let from_env = std::env::var(crate::accel::embree::config::ENV_VAR).ok();
        if from_env.is_some() && from_env == self.embree_config {
            "RAYTREE_EMBREE_CONFIG"
        } else {
            "--embree-config"
        }
    }
}

/// Options of `raytree render`.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub frame: FrameArgs,

    /// Output OpenEXR file (written atomically: a failed render leaves no partial file).
    #[arg(short, long, default_value = "render.exr", value_name = "FILE.exr")]
    pub output: PathBuf,

    /// Also write an 8-bit sRGB PNG preview of the colour.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,

    /// Render frames A to B (every STEP-th) of the animation in one process, the scene loaded
    /// once: frame F is at F / --fps seconds. -o (and --preview) must hold a run of `#`, the
    /// frame number zero-padded to its length (`shot.####.exr`).
    #[arg(long, value_name = "A..B[:STEP]", value_parser = parse_frames, conflicts_with_all = ["time", "frame_number"])]
    pub frames: Option<Frames>,

    /// Render a turntable of N frames: the camera (the file's, or the one framing the scene)
    /// orbits the scene's up axis (--up, else +Y) through the centre of its bounds, frame F
    /// turned F × 360° / N, the default lights turning with it. Alone it renders frames 0 to
    /// N−1 into a `#` pattern (`-o turn.###.exr`); with --frame F or --frames A..B just those.
    /// The scene stays at its rest pose (or --time).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub turntable: Option<u32>,

    /// Render frame F of the animation, at F / --fps seconds.
    #[arg(
        long = "frame",
        id = "frame_number",
        value_name = "F",
        conflicts_with = "time"
    )]
    pub frame_number: Option<u32>,

    /// Render only this window of the frame: columns X0..X1, rows Y0..Y1 (X1, Y1 exclusive;
    /// 0,0 is the top-left). The EXR holds it as its data window inside the full frame's
    /// display window, each pixel bit-identical to the full render's.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = crate::film::Window::parse, conflicts_with = "tile")]
    pub crop: Option<crate::film::Window>,

    /// Render tile I of N (I from 0 to N−1) of the frame, for a render farm: N bands of
    /// whole rows, equal to within two rows. `raytree merge` joins the N files into the full
    /// frame, bit for bit the single-process render.
    #[arg(long, value_name = "I/N", value_parser = crate::film::Window::parse_tile)]
    pub tile: Option<(u32, u32)>,

    /// Frames per second of --frames and --frame.
    #[arg(long, value_name = "R", default_value_t = 24.0, value_parser = parse_positive)]
    pub fps: f32,

    /// Store colour and alpha as 16-bit half floats too (normals and albedo are half unless
    /// --float-aovs; Z, ids and Cryptomatte stay 32-bit).
    #[arg(long)]
    pub half: bool,

    /// Store normals and albedo as 32-bit floats (default: 16-bit half, which denoisers such
    /// as OIDN and compositors take, at half the bytes).
    #[arg(long, conflicts_with = "half")]
    pub float_aovs: bool,

    /// EXR compression.
    #[arg(long, value_enum, default_value_t = Compression::Zip)]
    pub compression: Compression,

    /// The AOV layers written besides the beauty (RGBA, always), comma-separated: depth (Z),
    /// normal (N), albedo, ids (objectId, materialId), tree (treeDepth), crypto (Cryptomatte
    /// CryptoObject, CryptoMaterial, CryptoAsset), all, none. Default: depth,normal,albedo (what
    /// compositors and denoisers take; ids, tree and crypto on request).
    #[arg(long = "aov", value_name = "LIST", value_parser = crate::film::Aovs::parse)]
    pub aovs: Option<crate::film::Aovs>,

    /// Write a multi-part EXR: the beauty (RGBA) in the first part, each AOV layer in its own
    /// part (rgba, depth, N, albedo, ids, treeDepth, CryptoObject, …), so readers such as Nuke
    /// load only the layers a script uses.
    #[arg(long)]
    pub multipart: bool,

    /// No progress bar, no warnings and no summary line.
    #[arg(short, long)]
    pub quiet: bool,

    /// Print the summary as JSON on stdout: each stage's seconds (load, bvh, render — the
    /// film's allocation included —, of it the tracing alone as trace, write, total), ray
    /// counts, the files written and their sizes.
    #[arg(long)]
    pub json: bool,
}

/// Options of `raytree explain`.
#[derive(Debug, Clone, Args)]
pub struct ExplainArgs {
    #[command(flatten)]
    pub frame: FrameArgs,

    /// The pixel: column, row (0,0 is the top-left).
    #[arg(long, value_name = "X,Y", value_parser = parse_pixel)]
    pub pixel: (u32, u32),

    /// Which of the pixel's --spp camera samples to follow (0 to spp − 1): the tree of one
    /// sample, e.g. the one that makes a firefly.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub sample: u32,

    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Everything that decides an image: scene, size, sampling, threads, camera, lights, tree.
#[derive(Debug, Clone, Args)]
pub struct FrameArgs {
    #[command(flatten)]
    pub scene: SceneArgs,

    /// Image width in pixels.
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,

    /// Image height in pixels.
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: u32,

    /// Camera samples per pixel: stratified jitter placed by the pixel filter (1 = through the
    /// pixel centre).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub spp: u32,

    /// Pixel filter of a render at several samples per pixel: blackman-harris (Cycles' default:
    /// samples spread ± the filter width around the pixel centre, weighted to the centre) or box
    /// (the pixel's own square, as in the course notes).
    #[arg(long, value_enum, default_value_t = crate::render::pixel_filter::PixelFilter::BlackmanHarris)]
    pub filter: crate::render::pixel_filter::PixelFilter,

    /// Width of the Blackman–Harris filter in pixels (Cycles' `filter_width`), up to 8.
    #[arg(long, value_name = "PIXELS", default_value_t = crate::render::pixel_filter::DEFAULT_FILTER_WIDTH, value_parser = parse_filter_width)]
    pub filter_width: f32,

    /// Render threads (0 = one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
    pub threads: u16,

    /// Trace camera rays one by one instead of in 8-wide packets.
    #[arg(long)]
    pub no_packets: bool,

    #[command(flatten)]
    pub camera: CameraArgs,

    #[command(flatten)]
    pub tree: TreeArgs,
}

/// The ray tree and its lighting.
#[derive(Debug, Clone, Args)]
pub struct TreeArgs {
    /// Deepest level of the ray tree (0 = ray casting with local shading only). Default: 5, the
    /// course notes'; 8 for a scene with a glTF material that transmits light under
    /// `--shading gltf` (glass: into a thick base, a total internal reflection or two and out
    /// take more than five edges, which render black at 5; 8 is the bounces the comparison
    /// with Cycles gives Cycles).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub max_depth: Option<u32>,

    /// Prune branches whose weight (product of kr/kt·f(d) from the root) falls below this;
    /// 0 traces every branch to --max-depth.
    #[arg(long, default_value_t = crate::render::whitted::DEFAULT_CUTOFF, value_parser = parse_unit)]
    pub cutoff: f32,

    /// Schlick-Fresnel reflection and transmission weights instead of the constant kr, kt.
    #[arg(long)]
    pub fresnel: bool,

    /// How semi-transparent surfaces shade shadow rays: opaque (as the notes), or transmit kt.
    #[arg(long, value_enum, default_value_t = ShadowMode::Auto)]
    pub shadows: ShadowMode,

    /// Ambient intensity Ia, linear RGB (default: the scene's, else 0.05 grey).
    #[arg(long, value_name = "R,G,B", value_parser = parse_color)]
    pub ambient: Option<Vec3>,

    /// Background intensity for rays that leave the scene, linear RGB (default: the scene's,
    /// else black).
    #[arg(long, value_name = "R,G,B", value_parser = parse_color)]
    pub background: Option<Vec3>,

    /// Distance attenuation f(d) = 1/(a0 + a1 d + a2 d²) of every light at a position and of
    /// every tree edge; 1,0,0 turns attenuation off. Default: the scene's, else a0 = 1, a1 = 0,
    /// a2 = 1/D² (D the scene's diagonal) for edges and command-line lights, glTF's
    /// inverse-square law for a glTF file's lights.
    #[arg(long, value_name = "A0,A1,A2", value_parser = parse_attenuation)]
    pub attenuation: Option<Attenuation>,

    /// A light, repeatable: point:X,Y,Z:R,G,B or dir:X,Y,Z:R,G,B (the direction it shines
    /// along). Added to a glTF file's lights; replaces the default rig.
    #[arg(long, value_name = "KIND:X,Y,Z:R,G,B", value_parser = parse_light, allow_hyphen_values = true)]
    pub light: Vec<Light>,

    /// Without lights in the file or on the command line, render unlit (ambient only)
    /// instead of using the default light rig.
    #[arg(long)]
    pub no_default_lights: bool,

    /// What shades glTF materials: gltf (the glTF BRDF: Lambert diffuse, GGX specular with
    /// Schlick Fresnel, lit by the lights and the environment) or phong (the seed's Phong
    /// formula with the material mapped onto ka, kd, ks, ns, kr, kt). MTL materials and the
    /// built-in scenes always shade with Phong.
    #[arg(long, value_enum, default_value_t = crate::render::Shading::Gltf)]
    pub shading: crate::render::Shading,

    /// Directions drawn from the environment map per hit to light the scene, each with its
    /// shadow ray (N at the root of the tree; below it N times the node's share of the pixel, at
    /// least 1); with --spp S a pixel
    /// gets S × N of them, stratified. 0: the map lights nothing (it is only the background
    /// and what reflections see). Only with --environment.
    #[arg(long, value_name = "N", default_value_t = crate::render::whitted::DEFAULT_ENVIRONMENT_LIGHTS, value_parser = clap::value_parser!(u32).range(0..=1024))]
    pub environment_lights: u32,

    /// Points drawn on the emitting surfaces of glTF materials per hit, each with its shadow
    /// ray, so what glows lights its surroundings (N at the root of the tree; below it N times
    /// the node's share of the pixel, at least 1; triangles drawn by their emitted power). 0:
    /// emission lights nothing (it is still seen). Only with the glTF BRDF.
    #[arg(long, value_name = "N", default_value_t = crate::render::whitted::DEFAULT_EMITTER_SAMPLES, value_parser = clap::value_parser!(u32).range(0..=1024))]
    pub emitter_samples: u32,

    /// How surfaces read their colour textures (base colour, emissive, specular and sheen
    /// colour): footprint (averaged over what the ray that hit covers, from mip levels, so a
    /// distant texture does not alias) or bilinear (the value at the hit point). Data textures
    /// (normal, metallic-roughness, occlusion, ...) are always read bilinearly.
    #[arg(long, value_enum, default_value_t = crate::render::TextureFilter::Footprint)]
    pub texture_filter: crate::render::TextureFilter,

    /// Leave out the scene file's own lights (KHR_lights_punctual): the environment, the
    /// --light lights or, with neither, the default rig light the scene instead.
    #[arg(long)]
    pub no_file_lights: bool,

    /// What the file's light intensities (KHR_lights_punctual: candela, lux) are in the
    /// render's scene-linear units: standard (photometric, 683 lm/W: a light of 683 cd gives the
    /// radiance of one unit of an environment map or of emission, as Blender's glTF importer
    /// has it by default) or unitless (the intensity as it is, Blender's "Unitless" mode and the
    /// Khronos sample viewer's).
    #[arg(long, value_enum, default_value_t = crate::render::lights::LightUnits::Standard)]
    pub light_units: crate::render::lights::LightUnits,

    /// How far spawned rays start off their surface: error-bound (a bound on the hit point's
    /// rounding error, a few ULPs), ulps (Wächter & Binder's 256 ULPs of each coordinate), or a
    /// fixed distance in world units (naive: acne when too small, leaks when too large).
    #[arg(long, value_name = "error-bound|ulps|EPS", default_value = "error-bound", value_parser = parse_ray_offset)]
    pub ray_offset: RayOffset,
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

/// Which backends `bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchBackend {
    /// Embree only.
    Embree,
    /// obvhs only.
    Obvhs,
    /// Both, on the same ray sets, with the Embree/obvhs ratio of every row.
    Both,
}

impl BenchBackend {
    /// The backends, Embree first.
    pub fn backends(self) -> &'static [Backend] {
        match self {
            BenchBackend::Embree => &[Backend::Embree],
            BenchBackend::Obvhs => &[Backend::Obvhs],
            BenchBackend::Both => &[Backend::Embree, Backend::Obvhs],
        }
    }
}

/// Options of `raytree bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Scene file: .gltf, .glb or .obj. Omitted: the built-in scene.
    pub scene: Option<PathBuf>,

    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,

    /// Backends to measure.
    #[arg(long, value_enum, default_value_t = BenchBackend::Both)]
    pub backend: BenchBackend,

    /// Frame width in pixels (one camera ray per pixel).
    #[arg(long, default_value_t = 1920, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,

    /// Frame height in pixels.
    #[arg(long, default_value_t = 1080, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: u32,

    /// Tracing and render threads (0 = one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
    pub threads: u16,

    /// Repetitions of every measurement; the table gives their medians.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,

    /// BVH quality of the query and render rows (the build rows measure all three).
    #[arg(long, value_enum, default_value_t = BuildQuality::Medium)]
    pub quality: BuildQuality,

    #[command(flatten)]
    pub embree: EmbreeArgs,

    #[command(flatten)]
    pub camera: CameraArgs,

    #[command(flatten)]
    pub tree: TreeArgs,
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

/// Parses `X,Y` pixel coordinates.
pub fn parse_pixel(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected X,Y, got '{s}'"))?;
    let p = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("'{t}' is not a pixel coordinate"))
    };
    Ok((p(a)?, p(b)?))
}

/// Parses a non-negative linear RGB colour.
pub fn parse_color(s: &str) -> Result<Vec3, String> {
    let c = parse_vec3(s)?;
    if c.min_element() < 0.0 {
        return Err(format!("colour components must not be negative, got '{s}'"));
    }
    Ok(c)
}

/// Parses a number in [0, 1].
pub fn parse_unit(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !(0.0..=1.0).contains(&v) {
        return Err(format!("expected a value from 0 to 1, got {s}"));
    }
    Ok(v)
}

/// Parses `error-bound`, `ulps` or a finite ε ≥ 0.
pub fn parse_ray_offset(s: &str) -> Result<RayOffset, String> {
    match s.trim() {
        "error-bound" => Ok(RayOffset::ErrorBound),
        "ulps" => Ok(RayOffset::Ulps),
        t => match t.parse::<f32>() {
            Ok(e) if e.is_finite() && e >= 0.0 => Ok(RayOffset::Fixed(e)),
            _ => Err(format!(
                "expected error-bound, ulps or a distance ≥ 0 in world units, got '{s}'"
            )),
        },
    }
}

/// Parses a finite number.
pub fn parse_finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("expected a finite number, got '{s}'")),
    }
}

/// Parses a finite number > 0.
pub fn parse_positive(s: &str) -> Result<f32, String> {
    match parse_finite(s) {
        Ok(v) if v > 0.0 => Ok(v),
        _ => Err(format!("expected a finite number > 0, got '{s}'")),
    }
}

/// Parses a pixel filter width: a finite number in (0, 8].
pub fn parse_filter_width(s: &str) -> Result<f32, String> {
    match parse_finite(s) {
        Ok(v) if v > 0.0 && v <= crate::render::pixel_filter::MAX_FILTER_WIDTH => Ok(v),
        _ => Err(format!(
            "expected a filter width in (0, 8] pixels, got '{s}'"
        )),
    }
}

/// Parses a finite number ≥ 0.
pub fn parse_non_negative(s: &str) -> Result<f32, String> {
    match parse_finite(s) {
        Ok(v) if v >= 0.0 => Ok(v),
        _ => Err(format!("expected a finite number ≥ 0, got '{s}'")),
    }
}

/// Parses `A0,A1,A2`.
pub fn parse_attenuation(s: &str) -> Result<Attenuation, String> {
    let v = parse_vec3(s)?;
    Attenuation::new(v.x, v.y, v.z)
}

/// Parses `point:X,Y,Z:R,G,B` or `dir:X,Y,Z:R,G,B`.
pub fn parse_light(s: &str) -> Result<Light, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [kind, xyz, rgb] = parts.as_slice() else {
        return Err(format!(
            "expected point:X,Y,Z:R,G,B or dir:X,Y,Z:R,G,B, got '{s}'"
        ));
    };
    let v = parse_vec3(xyz)?;
    let color = parse_color(rgb)?;
    let kind = match *kind {
        "point" => LightKind::Point { position: v },
        "dir" | "directional" => LightKind::Directional {
            direction: v
                .try_normalize()
                .ok_or_else(|| format!("a light direction must not be zero: '{s}'"))?,
        },
        other => return Err(format!("unknown light kind '{other}' (point or dir)")),
    };
    Ok(Light {
        name: format!("--light {s}"),
        kind,
        color,
        intensity: 1.0,
        range: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn quality_auto_builds_large_scenes_at_low_quality_and_explicit_ones_are_kept() {
        let n = AUTO_LOW_QUALITY_TRIANGLES;
        assert_eq!(QualityArg::Auto.resolve(n - 1), BuildQuality::Medium);
        assert_eq!(QualityArg::Auto.resolve(n), BuildQuality::Low);
        for q in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
            assert_eq!(QualityArg::from(q).resolve(0), q);
            assert_eq!(QualityArg::from(q).resolve(usize::MAX), q);
        }
        let cli = Cli::try_parse_from(["raytree", "render"]).unwrap();
        let Command::Render(r) = cli.command else {
            panic!("not render")
        };
        assert_eq!(r.frame.scene.quality, QualityArg::Auto);
    }

    #[test]
    fn bvh_auto_lays_large_scenes_out_compact_and_explicit_layouts_are_kept() {
        let n = AUTO_COMPACT_TRIANGLES;
        assert!(!BvhLayout::Auto.resolve(n - 1));
        assert!(BvhLayout::Auto.resolve(n));
        assert!(!BvhLayout::Fast.resolve(usize::MAX));
        assert!(BvhLayout::Compact.resolve(0));
        let cli = Cli::try_parse_from(["raytree", "render"]).unwrap();
        let Command::Render(r) = cli.command else {
            panic!("not render")
        };
        assert_eq!(r.frame.scene.bvh, BvhLayout::Auto);
        assert!(!r.frame.scene.build_options(n - 1).compact);
        assert!(r.frame.scene.build_options(n).compact);
    }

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

    #[test]
    fn light_and_option_parsing() {
        let l = parse_light("point:1,2,3:0.5,0.5,0.5").unwrap();
        assert_eq!(
            l.kind,
            LightKind::Point {
                position: Vec3::new(1.0, 2.0, 3.0)
            }
        );
        let d = parse_light("dir:0,-2,0:1,1,1").unwrap();
        assert_eq!(
            d.kind,
            LightKind::Directional {
                direction: Vec3::NEG_Y
            }
        );
        assert!(parse_light("spot:0,0,0:1,1,1").is_err());
        assert!(parse_light("dir:0,0,0:1,1,1").is_err());
        assert!(parse_light("point:0,0,0:-1,1,1").is_err());
        assert_eq!(parse_pixel("3, 4").unwrap(), (3, 4));
        assert!(parse_pixel("3").is_err());
        assert!(parse_attenuation("0,0,0").is_err());
        assert!(parse_unit("2").is_err());
        assert_eq!(parse_ray_offset("ulps").unwrap(), RayOffset::Ulps);
        assert_eq!(parse_ray_offset("1e-4").unwrap(), RayOffset::Fixed(1e-4));
        assert!(parse_ray_offset("-1").is_err());
        assert!(parse_ray_offset("inf").is_err());
    }
}

/// An inclusive range of frame numbers with a step (`--frames A..B[:STEP]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frames {
    pub first: u32,
    pub last: u32,
    pub step: u32,
}

impl Frames {
    /// The frame numbers, in order.
    pub fn numbers(&self) -> impl Iterator<Item = u32> {
        (self.first..=self.last).step_by(self.step as usize)
    }
}

/// Most frames one `--frames` range may hold.
const MAX_FRAMES: u32 = 1_000_000;

fn parse_frames(text: &str) -> Result<Frames, String> {
    let (range, step) = match text.split_once(':') {
        Some((r, s)) => (r, s),
        None => (text, "1"),
    };
    let (a, b) = range
        .split_once("..")
        .ok_or_else(|| format!("'{text}': expected A..B or A..B:STEP"))?;
    let number = |s: &str, what: &str| {
        s.trim()
            .parse::<u32>()
            .map_err(|_| format!("'{text}': {what} '{s}' is not a whole number ≥ 0"))
    };
    let (first, last, step) = (number(a, "A")?, number(b, "B")?, number(step, "STEP")?);
    if last < first {
        return Err(format!("'{text}': B must not be less than A"));
    }
    if step == 0 {
        return Err(format!("'{text}': STEP must be at least 1"));
    }
    if (last - first) / step >= MAX_FRAMES {
        return Err(format!("'{text}': more than {MAX_FRAMES} frames"));
    }
    Ok(Frames { first, last, step })
}

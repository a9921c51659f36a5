//! `raytree study`: what accuracy costs in time. Renders the scene under sweeps that vary one
//! knob at a time from the defaults, times each setting (median of `--repeat` runs; load and
//! BVH builds timed apart), counts its rays, measures its error against references, and writes
//! the report (CSV, Markdown summary, plots, reference and difference images) into `--out`.
//!
//! The references (see the summary's "Design"): `full` is the most accurate render (deep tree,
//! no cutoff, many samples, high-quality robust BVH); `tree` the converged tree at the
//! defaults' samples (the same camera rays: depth and cutoff errors without aliasing);
//! `sampling` the default tree at the reference's samples (spp errors without the tree's).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;

use super::args::{CameraArgs, EmbreeArgs, FrameArgs, SceneArgs, TreeArgs};
use super::frame::frame;
use super::{load_and_build, Built, CliError};
use crate::accel::embree::{Device, EmbreeScene};
use crate::accel::obvhs::ObvhsScene;
use crate::accel::{Backend, BuildOptions, BuildQuality};
use crate::film::{self, FilmError};
use crate::render::{
    render, RayCounts, RayOffset, RenderCamera, RenderLight, RenderSettings, Shading, ShadowMode,
};
use crate::scene::Scene;
use crate::study::report::{self, DiffBasis, Metric, Row, StudyInfo, FAMILIES, REFERENCE_KNOB};
use crate::study::{self, image_errors, pixel_changes};

/// The `--help` examples of `raytree study`.
pub(super) const STUDY_EXAMPLES: &str = "Examples:
  raytree study                                         the built-in scene -> study/
  raytree study scene.obj --out docs/study --repeat 5
  raytree study scene.glb --quick --width 96 --height 54   a fast look

Each knob is swept alone from the defaults (or from the render options given). Errors are
measured against a reference (max depth 16, cutoff 0, 256 spp, BVH high, robust) and against
each knob's own reference; see summary.md in the output directory.";

/// Options of `raytree study`.
#[derive(Debug, Clone, Args)]
pub struct StudyArgs {
    #[command(flatten)]
    pub scene: SceneArgs,

    /// Directory of the report (created if missing; the report's files in it are replaced).
    #[arg(long, default_value = "study", value_name = "DIR")]
    pub out: PathBuf,

    /// Image width in pixels.
    #[arg(long, default_value_t = 320, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,

    /// Image height in pixels.
    #[arg(long, default_value_t = 180, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: u32,

    /// Default camera samples per pixel (the spp sweep varies it).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub spp: u32,

    /// Timed runs of each setting (interleaved over the settings); the median is reported.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeat: u32,

    /// Samples per pixel of the reference [default: 256, 16 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub reference_spp: Option<u32>,

    /// Max depth of the reference [default: 16, 8 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub reference_depth: Option<u32>,

    /// Short sweeps (depth 0-4, spp 1 and 4, three cutoffs, ε 1e-2 and 0) and a small
    /// reference: a quick look, and what the tests run.
    #[arg(long)]
    pub quick: bool,

    /// Render threads (0 = one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=1024))]
    pub threads: u16,

    #[command(flatten)]
    pub camera: CameraArgs,

    #[command(flatten)]
    pub tree: TreeArgs,

    /// No progress lines and no warnings.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The values each sweep takes (the default's value is added when missing).
struct Sweeps {
    depths: Vec<u32>,
    spps: Vec<u32>,
    cutoffs: Vec<f32>,
    epsilons: Vec<f32>,
    reference_spp: u32,
    reference_depth: u32,
}

impl Sweeps {
    /// The sweeps of `a`, its depth `depth` (asked for, or the scene's default).
    fn new(a: &StudyArgs, depth: u32) -> Result<Sweeps, CliError> {
        let (mut depths, mut spps, mut cutoffs, epsilons): (
            Vec<u32>,
            Vec<u32>,
            Vec<f32>,
            Vec<f32>,
        ) = if a.quick {
            (
                (0..=4).collect(),
                vec![1, 4],
                vec![0.0, 1e-3, 1e-1],
                vec![1e-2, 0.0],
            )
        } else {
            (
                (0..=10).collect(),
                vec![1, 4, 16, 64],
                vec![0.0, 1e-4, 1e-3, 1e-2, 1e-1],
                vec![1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 0.0],
            )
        };
        let reference_spp = a.reference_spp.unwrap_or(if a.quick { 16 } else { 256 });
        let reference_depth = a.reference_depth.unwrap_or(if a.quick { 8 } else { 16 });
        if a.spp > reference_spp {
            return Err(CliError::Usage(format!(
                "--spp {} is more than the reference's {reference_spp} (--reference-spp)",
                a.spp
            )));
        }
        if depth > reference_depth {
            return Err(CliError::Usage(format!(
                "--max-depth {depth} is deeper than the reference's {reference_depth} (--reference-depth)"
            )));
        }
        depths.push(depth);
        depths.retain(|&d| d <= reference_depth);
        depths.sort_unstable();
        depths.dedup();
        spps.push(a.spp);
        spps.retain(|&s| s <= reference_spp);
        spps.sort_unstable();
        spps.dedup();
        cutoffs.push(a.tree.cutoff);
        cutoffs.sort_by(f32::total_cmp);
        cutoffs.dedup();
        Ok(Sweeps {
            depths,
            spps,
            cutoffs,
            epsilons,
            reference_spp,
            reference_depth,
        })
    }
}

/// What a BVH is built with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct BuildKey {
    backend: Backend,
    quality: BuildQuality,
    robust: bool,
}

impl BuildKey {
    fn options(&self) -> BuildOptions {
        BuildOptions {
            quality: self.quality,
            robust: self.robust,
            compact: false,
        }
    }
}

/// A timed run of a setting shorter than this renders it several times back to back (at most
/// [`MAX_BATCH`]) and counts the mean: timer and thread-pool start-up stay out of the noise.
const MIN_RUN_SECONDS: f64 = 0.05;
/// Most renders in one timed run.
const MAX_BATCH: usize = 64;

/// One setting: its image from a first, untimed-for-the-report run, and its timed runs.
struct Measured {
    key: BuildKey,
    settings: RenderSettings,
    colors: Vec<[f32; 3]>,
    /// Render time of the first run (the only time with `--repeat 1`, and of the references).
    first: f64,
    /// Renders per timed run.
    batch: usize,
    /// Timed runs: mean render time of `batch` renders each.
    times: Vec<f64>,
    rays: RayCounts,
}

impl Measured {
    /// The run times the report uses.
    fn run_times(&self) -> Vec<f64> {
        if self.times.is_empty() {
            vec![self.first]
        } else {
            self.times.clone()
        }
    }
}

/// Builds and renders, caching both: a setting that appears in several sweeps (the default
/// appears in all of them) is rendered once.
struct Lab<'a> {
    scene: &'a Scene,
    name: &'a str,
    camera: &'a RenderCamera,
    lights: &'a [RenderLight],
    repeat: usize,
    device: Option<Arc<Device>>,
    /// The Embree configuration of every Embree BVH the study builds.
    embree: &'a EmbreeArgs,
    builds: Vec<(BuildKey, Built, f64)>,
    measured: Vec<Measured>,
    threads: usize,
    quiet: bool,
}

impl Lab<'_> {
    /// The BVH for `key` (built `repeat` times, the median time kept), by index.
    fn build(&mut self, key: BuildKey) -> Result<usize, CliError> {
        if let Some(i) = self.builds.iter().position(|(k, _, _)| *k == key) {
            return Ok(i);
        }
        let mut times = Vec::new();
        let mut built = None;
        // `--repeat` is at least 1 (clap checks it); `max` keeps a build even if not.
        for _ in 0..self.repeat.max(1) {
            let start = Instant::now();
            let b = match key.backend {
                Backend::Embree => {
                    let device = match &self.device {
                        Some(d) => d.clone(),
                        None => {
                            let d = Arc::new(self.embree.device()?);
                            self.device = Some(d.clone());
                            d
                        }
                    };
                    Built::Embree(EmbreeScene::build(device, self.scene, key.options())?)
                }
                Backend::Obvhs => Built::Obvhs(
                    ObvhsScene::build(self.scene, key.options())
                        .map_err(|e| CliError::Usage(format!("{}: {e}", self.name)))?,
                ),
            };
            times.push(start.elapsed().as_secs_f64());
            // Drop the previous build before the next one is timed.
            built = Some(b);
        }
        let built = built.expect("at least one build");
        self.builds.push((key, built, study::median(&times)));
        Ok(self.builds.len() - 1)
    }

    /// The measurement of `settings` on the BVH of `key`: rendered once when new.
    fn measure(&mut self, key: BuildKey, settings: RenderSettings) -> Result<usize, CliError> {
        if let Some(i) = self
            .measured
            .iter()
            .position(|m| m.key == key && m.settings == settings)
        {
            return Ok(i);
        }
        let bi = self.build(key)?;
        let (film, stats) = self.render(bi, &settings)?;
        self.threads = stats.threads;
        let batch = (MIN_RUN_SECONDS / stats.seconds.max(1e-6)).ceil() as usize;
        self.measured.push(Measured {
            key,
            settings,
            colors: film.color(),
            first: stats.seconds,
            batch: batch.clamp(1, MAX_BATCH),
            times: Vec::new(),
            rays: stats.rays,
        });
        Ok(self.measured.len() - 1)
    }

    /// A render of the study's frame with build `bi` and `settings`.
    fn render(
        &self,
        bi: usize,
        settings: &RenderSettings,
    ) -> Result<(crate::film::Film, crate::render::RenderStats), CliError> {
        let built = &self.builds[bi].1;
        Ok(with_accel!(built, |accel| render(
            self.scene,
            accel,
            self.camera,
            self.lights,
            settings
        ))?)
    }

    /// One more timed run of measurement `mi`: `batch` renders, their mean time.
    fn time_again(&mut self, mi: usize) -> Result<(), CliError> {
        let (key, settings) = (self.measured[mi].key, self.measured[mi].settings);
        let bi = self.build(key)?;
        let batch = self.measured[mi].batch;
        let mut total = 0.0;
        for _ in 0..batch {
            let (film, stats) = self.render(bi, &settings)?;
            if film.color() != self.measured[mi].colors && !self.quiet {
                eprintln!(
                    "warning: two renders of one setting differ (the renderer should be deterministic)"
                );
            }
            total += stats.seconds;
        }
        self.measured[mi].times.push(total / batch as f64);
        Ok(())
    }
}

/// The indices of the reference measurements.
struct Refs {
    full: usize,
    tree: usize,
    sampling: usize,
    default: usize,
}

impl Refs {
    fn iso(&self, name: &str) -> usize {
        match name {
            "tree" => self.tree,
            "sampling" => self.sampling,
            "default" => self.default,
            _ => self.full,
        }
    }
}

fn quality_text(q: BuildQuality) -> String {
    format!("{q:?}").to_lowercase()
}

fn backend_text(b: Backend) -> String {
    format!("{b:?}").to_lowercase()
}

fn on_off(b: bool) -> String {
    if b { "on" } else { "off" }.to_string()
}

fn shadows_text(s: ShadowMode) -> String {
    format!("{s:?}").to_lowercase()
}

#[allow(clippy::too_many_arguments)]
fn make_row(
    lab: &Lab<'_>,
    refs: &Refs,
    knob: &str,
    value: String,
    mi: usize,
    iso: &str,
    base: (BuildKey, RenderSettings),
    load_s: f64,
) -> Row {
    let m = &lab.measured[mi];
    let s = &m.settings;
    let build_s = lab
        .builds
        .iter()
        .find(|(k, _, _)| *k == m.key)
        .map_or(0.0, |b| b.2);
    let times = m.run_times();
    let (mut sorted, n) = (times.clone(), times.len());
    sorted.sort_by(f64::total_cmp);
    Row {
        knob: knob.to_string(),
        value,
        is_default: m.key == base.0 && *s == base.1,
        spp: s.spp,
        max_depth: s.trace.max_depth,
        cutoff: s.trace.cutoff,
        fresnel: s.trace.fresnel,
        shadows: shadows_text(s.trace.shadows),
        quality: quality_text(m.key.quality),
        robust: m.key.robust,
        offset: s.trace.ray_offset.name(),
        packets: s.packets,
        backend: backend_text(m.key.backend),
        render_s: study::median(&times),
        render_s_min: sorted[0],
        render_s_max: sorted[n - 1],
        runs: n,
        batch: if m.times.is_empty() { 1 } else { m.batch },
        load_s,
        build_s,
        rays: m.rays,
        vs_reference: image_errors(&m.colors, &lab.measured[refs.full].colors),
        iso_reference: iso.to_string(),
        vs_iso: image_errors(&m.colors, &lab.measured[refs.iso(iso)].colors),
        vs_default: pixel_changes(&m.colors, &lab.measured[refs.default].colors),
    }
}

/// Creates the report directory and checks that files can be written in it.
fn prepare_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| FilmError::io(dir, "cannot create the report directory", e))?;
    if !dir.is_dir() {
        return Err(FilmError::invalid_path(dir, "is not a directory").into());
    }
    film::check_writable(&dir.join("study.csv"))?;
    Ok(())
}

/// Removes a report file left by an earlier study that this one does not write.
fn remove_stale(path: &Path) -> Result<(), CliError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(FilmError::io(path, "cannot remove the stale file", e).into()),
    }
}

fn command_line() -> String {
    std::iter::once("raytree".to_string())
        .chain(std::env::args().skip(1).map(|a| {
            if a.contains(|c: char| c.is_whitespace() || c == '\'') {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a
            }
        }))
        .collect::<Vec<_>>()
        .join(" ")
}

fn describe(key: BuildKey, s: &RenderSettings) -> String {
    format!(
        "max depth {}, {} spp, cutoff {}, {}, {} shadows, BVH {} ({}), robust {}, {} ray offset, packets {}",
        s.trace.max_depth,
        s.spp,
        s.trace.cutoff,
        if s.trace.fresnel {
            "Schlick Fresnel"
        } else {
            "constant kr/kt"
        },
        shadows_text(s.trace.shadows),
        quality_text(key.quality),
        backend_text(key.backend),
        on_off(key.robust),
        s.trace.ray_offset.name(),
        on_off(s.packets)
    )
}

pub(super) fn run(a: &StudyArgs) -> Result<(), CliError> {
    super::check_pixels(a.width, a.height)?;
    let loaded = load_and_build(&a.scene, a.quiet)?;
    let depth = a.tree.max_depth.unwrap_or_else(|| {
        crate::render::whitted::default_max_depth(&loaded.scene, a.tree.shading)
    });
    let sweeps = Sweeps::new(a, depth)?;
    // Fail on an unwritable directory before any rendering (and write nothing on a usage
    // error).
    prepare_dir(&a.out)?;
    let fa = FrameArgs {
        scene: a.scene.clone(),
        width: a.width,
        height: a.height,
        spp: a.spp,
        filter: crate::render::pixel_filter::PixelFilter::default(),
        filter_width: crate::render::pixel_filter::DEFAULT_FILTER_WIDTH,
        threads: a.threads,
        no_packets: false,
        camera: a.camera.clone(),
        tree: a.tree.clone(),
    };
    let fr = frame(&fa, &loaded, false)?;
    let base_settings = fr.settings;
    let base_key = BuildKey {
        backend: a.scene.backend,
        quality: a
            .scene
            .quality
            .resolve(loaded.scene.unique_triangle_count()),
        robust: a.scene.robust && a.scene.backend == Backend::Embree,
    };
    let base = (base_key, base_settings);
    let mut lab = Lab {
        scene: &loaded.scene,
        name: &loaded.name,
        camera: &fr.camera,
        lights: &fr.lights,
        repeat: a.repeat as usize,
        device: None,
        embree: &a.scene.embree,
        builds: Vec::new(),
        measured: Vec::new(),
        threads: 0,
        quiet: a.quiet,
    };
    let say = |text: String| {
        if !a.quiet {
            eprintln!("study: {text}");
        }
    };

    // The references.
    let full_key = BuildKey {
        backend: base_key.backend,
        quality: BuildQuality::High,
        robust: base_key.backend == Backend::Embree,
    };
    let mut full_settings = base_settings;
    full_settings.spp = sweeps.reference_spp;
    full_settings.trace.max_depth = sweeps.reference_depth;
    full_settings.trace.cutoff = 0.0;
    say(format!(
        "reference: {} spp, max depth {}, cutoff 0, {}×{}",
        sweeps.reference_spp, sweeps.reference_depth, a.width, a.height
    ));
    let full = lab.measure(full_key, full_settings)?;
    let mut tree_settings = base_settings;
    tree_settings.trace.max_depth = sweeps.reference_depth;
    tree_settings.trace.cutoff = 0.0;
    let tree = lab.measure(base_key, tree_settings)?;
    let mut sampling_settings = base_settings;
    sampling_settings.spp = sweeps.reference_spp;
    let sampling = lab.measure(base_key, sampling_settings)?;
    let default = lab.measure(base_key, base_settings)?;
    let refs = Refs {
        full,
        tree,
        sampling,
        default,
    };
    let load_s = loaded.load_seconds;
    let mut rows: Vec<Row> = Vec::new();
    // The measurement of each row.
    let mut row_measured: Vec<usize> = Vec::new();
    for (name, mi) in [("full", full), ("tree", tree), ("sampling", sampling)] {
        rows.push(make_row(
            &lab,
            &refs,
            REFERENCE_KNOB,
            name.to_string(),
            mi,
            "reference",
            base,
            load_s,
        ));
        row_measured.push(mi);
    }

    // The sweeps: (knob, value, build, settings).
    let mut plan: Vec<(&str, String, BuildKey, RenderSettings)> = Vec::new();
    for &d in &sweeps.depths {
        let mut s = base_settings;
        s.trace.max_depth = d;
        plan.push(("max_depth", d.to_string(), base_key, s));
    }
    for &n in &sweeps.spps {
        let mut s = base_settings;
        s.spp = n;
        plan.push(("spp", n.to_string(), base_key, s));
    }
    for &c in &sweeps.cutoffs {
        let mut s = base_settings;
        s.trace.cutoff = c;
        plan.push(("cutoff", c.to_string(), base_key, s));
    }
    for f in [false, true] {
        let mut s = base_settings;
        s.trace.fresnel = f;
        plan.push(("fresnel", on_off(f), base_key, s));
    }
    for m in [ShadowMode::Auto, ShadowMode::Opaque, ShadowMode::Transmit] {
        let mut s = base_settings;
        s.trace.shadows = m;
        plan.push(("shadows", shadows_text(m), base_key, s));
    }
    // The environment as a light: how many directions a hit draws (only where the scene has a
    // map), and what shades glTF materials (only where it has any).
    if loaded.scene.environment.is_some() {
        let mut counts = vec![
            0u32,
            1,
            4,
            8,
            16,
            32,
            base_settings.trace.environment_lights,
        ];
        counts.sort_unstable();
        counts.dedup();
        for n in counts {
            let mut s = base_settings;
            s.trace.environment_lights = n;
            plan.push(("environment_lights", n.to_string(), base_key, s));
        }
    }
    // Emitting surfaces as lights: how many points a hit draws on them (only where a glTF
    // material emits).
    let emits = loaded.scene.materials.iter().any(|m| {
        m.pbr
            .as_ref()
            .is_some_and(|p| !p.unlit && p.emissive.max_element() > 0.0)
    });
    if emits {
        let mut counts = vec![0u32, 1, 4, 16, base_settings.trace.emitter_samples];
        counts.sort_unstable();
        counts.dedup();
        for n in counts {
            let mut s = base_settings;
            s.trace.emitter_samples = n;
            plan.push(("emitter_samples", n.to_string(), base_key, s));
        }
    }
    if loaded.scene.materials.iter().any(|m| m.pbr.is_some()) {
        for shading in [Shading::Gltf, Shading::Phong] {
            let mut s = base_settings;
            s.trace.shading = shading;
            plan.push((
                "shading",
                format!("{shading:?}").to_lowercase(),
                base_key,
                s,
            ));
        }
    }
    for q in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
        let key = BuildKey {
            quality: q,
            ..base_key
        };
        plan.push(("quality", quality_text(q), key, base_settings));
    }
    let mut notes = Vec::new();
    if base_key.backend == Backend::Embree {
        for r in [false, true] {
            let key = BuildKey {
                robust: r,
                ..base_key
            };
            plan.push(("robust", on_off(r), key, base_settings));
        }
    } else {
        notes.push("the robust sweep is skipped: obvhs has no robust mode.".to_string());
    }
    let offsets = [RayOffset::ErrorBound, RayOffset::Ulps]
        .into_iter()
        .chain(sweeps.epsilons.iter().map(|&e| RayOffset::Fixed(e)));
    for offset in offsets {
        let mut s = base_settings;
        s.trace.ray_offset = offset;
        plan.push(("offset", offset.name(), base_key, s));
    }
    for p in [true, false] {
        let mut s = base_settings;
        s.packets = p;
        plan.push(("packets", on_off(p), base_key, s));
    }
    for b in [Backend::Embree, Backend::Obvhs] {
        let key = if b == base_key.backend {
            base_key
        } else {
            BuildKey {
                backend: b,
                quality: base_key.quality,
                robust: false,
            }
        };
        plan.push(("backend", backend_text(b), key, base_settings));
    }

    let count = plan.len();
    let mut swept: Vec<(&str, String, usize, &'static str)> = Vec::new();
    for (i, (knob, value, key, settings)) in plan.into_iter().enumerate() {
        let family = report::Family::get(knob).expect("every swept knob has a family");
        let mi = lab.measure(key, settings)?;
        let row = make_row(&lab, &refs, knob, value, mi, family.iso, base, load_s);
        say(format!(
            "[{}/{count}] {knob} = {}: render {} s, RMSE {} vs reference, {} vs {}",
            i + 1,
            row.value,
            study::plot::format_number(row.render_s),
            study::plot::format_number(row.vs_reference.rmse),
            study::plot::format_number(row.vs_iso.rmse),
            family.iso
        ));
        swept.push((knob, row.value, mi, family.iso));
    }
    // The timed runs (with --repeat 1, the first run's time stands), interleaved: each pass
    // renders every setting once, so a change in the machine's load falls on all settings
    // alike rather than on a few.
    let mut unique: Vec<usize> = swept.iter().map(|s| s.2).collect();
    unique.sort_unstable();
    unique.dedup();
    let passes = if lab.repeat > 1 { lab.repeat } else { 0 };
    for pass in 0..passes {
        say(format!(
            "timing pass {}/{} over {} settings",
            pass + 1,
            lab.repeat,
            unique.len()
        ));
        for &mi in &unique {
            lab.time_again(mi)?;
        }
    }
    for (knob, value, mi, iso) in swept {
        rows.push(make_row(&lab, &refs, knob, value, mi, iso, base, load_s));
        row_measured.push(mi);
    }

    // The images.
    let (w, h) = (a.width, a.height);
    let dir = &a.out;
    let mut images = Vec::new();
    let mut put = |name: &str, img: &image::RgbImage| -> Result<(), CliError> {
        study::write_png(&dir.join(name), img)?;
        images.push(name.to_string());
        Ok(())
    };
    put(
        "reference.png",
        &study::preview_image(&lab.measured[full].colors, w, h),
    )?;
    put(
        "default.png",
        &study::preview_image(&lab.measured[default].colors, w, h),
    )?;
    let (diff, _) = study::difference_image(
        &lab.measured[default].colors,
        &lab.measured[full].colors,
        w,
        h,
    );
    put("diff-default.png", &diff)?;
    for family in FAMILIES {
        let fr = report::family_rows(&rows, family.knob);
        let plot_name = format!("plot-{}.png", family.knob);
        let diff_name = format!("diff-{}.png", family.knob);
        if fr.is_empty() {
            remove_stale(&dir.join(&plot_name))?;
            remove_stale(&dir.join(&diff_name))?;
            continue;
        }
        put(
            &plot_name,
            &study::plot::draw(&report::family_plot(family, &fr)),
        )?;
        let basis_rmse = |r: &Row| match family.diff {
            DiffBasis::Reference => r.vs_reference.rmse,
            DiffBasis::Iso => r.vs_iso.rmse,
        };
        let badness = |r: &Row| {
            if family.metric == Metric::Artefacts {
                r.metric(Metric::Artefacts) + basis_rmse(r).min(0.5)
            } else {
                basis_rmse(r)
            }
        };
        // The family has rows (`fr` is not empty), so there is a worst one.
        let Some((worst, mi)) = rows
            .iter()
            .zip(&row_measured)
            .filter(|(r, _)| r.knob == family.knob)
            .max_by(|x, y| badness(x.0).total_cmp(&badness(y.0)))
        else {
            continue;
        };
        if basis_rmse(worst) == 0.0 {
            remove_stale(&dir.join(&diff_name))?;
            continue;
        }
        let against = match family.diff {
            DiffBasis::Reference => full,
            DiffBasis::Iso => refs.iso(family.iso),
        };
        let (img, _) = study::difference_image(
            &lab.measured[*mi].colors,
            &lab.measured[against].colors,
            w,
            h,
        );
        put(&diff_name, &img)?;
    }

    let d = &lab.measured[default];
    let info = StudyInfo {
        scene: loaded.name.clone(),
        triangles: loaded.scene.rendered_triangle_count(),
        width: w,
        height: h,
        threads: lab.threads,
        repeat: lab.repeat,
        backend: lab
            .builds
            .iter()
            .find(|(k, _, _)| *k == base_key)
            .map_or_else(|| loaded.accel.backend_text(), |(_, b, _)| b.backend_text()),
        defaults: describe(base_key, &d.settings),
        reference: format!(
            "max depth {}, cutoff 0, {} spp, BVH high{}, otherwise the defaults",
            sweeps.reference_depth,
            sweeps.reference_spp,
            if full_key.robust { ", robust on" } else { "" }
        ),
        reference_spp: sweeps.reference_spp,
        reference_depth: sweeps.reference_depth,
        command: command_line(),
        images,
        notes,
    };
    study::write_text(&dir.join("study.csv"), &report::csv(&rows))?;
    study::write_text(&dir.join("summary.md"), &report::summary(&info, &rows))?;
    say(format!(
        "{} settings, report in {}",
        rows.len(),
        dir.display()
    ));
    Ok(())
}

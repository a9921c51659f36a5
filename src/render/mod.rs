//! The renderer: camera rays over bands of the film in parallel, the Whitted ray tree of each
//! sample ([`whitted`]), and the pixels they give.
//!
//! The film is split into bands of rows ([`Film::rows_mut`]) rendered on a rayon pool whose
//! threads all set flush-to-zero (Embree asks for it); each thread writes its band's pixels
//! straight into the film and keeps its own ray counters, so nothing is locked, copied or
//! allocated per ray. A band is swept in columns of [`TILE_SIZE`] pixels, each in 4×2-pixel
//! packets: camera rays go to the accelerator as one 8-wide packet, the camera hits' shadow
//! rays as one packet per light, and the trees below them use single rays. Sample positions
//! are a deterministic function of the pixel and sample index and the packets do not depend
//! on the bands, so a render is the same for any number of threads.

pub mod bsdf;
pub mod cache;
pub mod camera;
pub mod environment;
pub mod environment_mips;
pub mod hit_material;
pub mod lights;
pub mod optics;
pub mod phong;
pub mod pixel_filter;
pub mod plan;
pub mod ray_cone;
pub mod sequence;
pub mod surface;
pub mod texture;
mod texture_lookup;
pub mod texture_mips;
pub mod whitted;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::accel::embree::enable_flush_to_zero;
use crate::accel::{lanes, Accelerator, Hit, LaneMask, Ray};
use crate::film::{Film, FilmError, FilmRows, HitSample, PixelAccumulator, PixelSample, Window};
use crate::scene::Scene;
pub use cache::RenderCache;
pub use camera::{CameraError, CameraOverrides, CameraProjection, Raster, RenderCamera};
use environment_mips::EnvironmentMips;
use lights::emitters::EmitterLights;
use lights::environment::EnvironmentLights;
pub use lights::{Attenuation, RenderLight};
pub use plan::{EffectsPlan, Shading, ShadowMode, TextureFilter};
use ray_cone::RayCone;
use sequence::SampleSeed;
use surface::PreparedScene;
use texture_mips::TextureMips;
use whitted::{Integrator, NoObserver, Observer, SampleResult};
pub use whitted::{NodeRecord, RayCounts, RayOffset, TraceSettings, TreeRecorder};

/// Why a render could not run.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The film could not be allocated (bad size).
    #[error(transparent)]
    Film(#[from] FilmError),
    /// The thread pool could not start.
    #[error("cannot start {threads} render threads: {message}")]
    Threads { threads: usize, message: String },
    /// The render was cancelled before it finished.
    #[error("the render was cancelled")]
    Cancelled,
    /// `explain` was asked for a pixel outside the image.
    #[error("pixel {x},{y} is outside the {width}×{height} image")]
    PixelOutside {
        x: u32,
        y: u32,
        width: u32,
        height: u32,
    },
    /// `explain` was asked for a camera sample the pixel does not take.
    #[error("sample {sample} is not one of the pixel's {spp} (they are numbered 0 to {last})", last = spp - 1)]
    SampleOutside { sample: u32, spp: u32 },
}

/// Settings of a render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Camera samples per pixel (stratified, placed by `filter`); 1 = through the centre.
    pub spp: u32,
    /// Where a pixel's samples land around it ([`pixel_filter`]), and the filter's width in
    /// pixels (Blackman–Harris only; the box is the pixel).
    pub filter: pixel_filter::PixelFilter,
    pub filter_width: f32,
    /// Worker threads; 0 uses one per core.
    pub threads: usize,
    /// Trace camera rays in 8-wide packets (4×2 pixels) rather than one by one.
    pub packets: bool,
    /// Show a progress bar on stderr (drawn only when stderr is a terminal).
    pub progress: bool,
    /// The ray tree's settings.
    pub trace: TraceSettings,
    /// Keep per-pixel coverage of (object, material) pairs for Cryptomatte (needed only at
    /// several samples per pixel: one sample's ids are its coverage).
    pub coverage: bool,
    /// Render only this window of the `width × height` frame (a crop, or a tile of a farm
    /// job); the film holds just it, and each of its pixels is bit-identical to the same pixel
    /// of the full render. `None`: the whole frame.
    pub crop: Option<Window>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 1280,
            height: 720,
            spp: 1,
            filter: pixel_filter::PixelFilter::default(),
            filter_width: pixel_filter::DEFAULT_FILTER_WIDTH,
            threads: 0,
            packets: true,
            progress: false,
            trace: TraceSettings::default(),
            coverage: false,
            crop: None,
        }
    }
}

/// What a render measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RenderStats {
    /// Wall time of tracing and shading, seconds.
    pub seconds: f64,
    /// Rays traced, by kind.
    pub rays: RayCounts,
    /// Threads used.
    pub threads: usize,
    /// The plan the integrator followed.
    pub plan: EffectsPlan,
}

/// Edge length of a render tile; 32×32 keeps a tile's rays coherent and gives a 1280×720
/// image 920 tiles to balance over the threads.
pub const TILE_SIZE: u32 = 32;

impl EffectsPlan {
    /// The plan for `scene` lit by `lights` lights under `trace`.
    pub fn derive_for_scene(scene: &Scene, lights: usize, trace: &TraceSettings) -> EffectsPlan {
        let sky = environment_lights(scene, trace);
        let prepared = PreparedScene::new(scene);
        let emitters = emitter_lights(&prepared, trace);
        plan_prepared(&prepared, lights, trace, (sky.as_ref(), emitters.as_ref()))
    }
}

/// Room for the textures' mip pyramids where the plan reads textures over footprints (built on
/// first use): `cache`'s where it holds this scene's.
fn texture_mips<'c>(
    scene: &Scene,
    plan: &EffectsPlan,
    trace: &TraceSettings,
    cache: &'c RenderCache,
) -> Option<cache::Shared<'c, TextureMips>> {
    (plan.textures
        && trace.texture_filter == TextureFilter::Footprint
        && !scene.textures.is_empty())
    .then(|| cache.texture_mips(scene))
}

/// What a render derives from its scene and settings before tracing: the plan, the
/// environment as a light and its coarser levels, the emitters as lights and room for the
/// textures' pyramids (the cached ones from `cache`).
struct Derived<'c> {
    plan: EffectsPlan,
    sky: Option<std::sync::Arc<EnvironmentLights>>,
    emitters: Option<EmitterLights>,
    mips: Option<cache::Shared<'c, EnvironmentMips>>,
    texture_mips: Option<cache::Shared<'c, TextureMips>>,
}

impl<'c> Derived<'c> {
    fn new(
        prepared: &PreparedScene<'_>,
        lights: usize,
        trace: &TraceSettings,
        cache: &'c RenderCache,
    ) -> Derived<'c> {
        let scene = prepared.scene;
        let sky = cached_environment_lights(scene, trace, cache);
        let emitters = emitter_lights(prepared, trace);
        let mips = scene
            .environment
            .as_ref()
            .map(|e| cache.environment_mips(e));
        let plan = plan_prepared(prepared, lights, trace, (sky.as_deref(), emitters.as_ref()));
        let texture_mips = texture_mips(scene, &plan, trace, cache);
        Derived {
            plan,
            sky,
            emitters,
            mips,
            texture_mips,
        }
    }

    /// The parts a [`Tracer`] reads, borrowed.
    fn parts(
        &self,
    ) -> (
        Option<&EnvironmentLights>,
        Option<&EmitterLights>,
        Option<&EnvironmentMips>,
        Option<&TextureMips>,
    ) {
        (
            self.sky.as_deref(),
            self.emitters.as_ref(),
            self.mips.as_deref(),
            self.texture_mips.as_deref(),
        )
    }
}

/// The scene's environment as a light (as [`environment_lights`]), from `cache`.
fn cached_environment_lights(
    scene: &Scene,
    trace: &TraceSettings,
    cache: &RenderCache,
) -> Option<std::sync::Arc<EnvironmentLights>> {
    let env = scene.environment.as_ref()?;
    (trace.environment_lights > 0).then(|| cache.environment_lights(env, trace.environment_lights))
}

/// The scene's environment as a light, when it has one and the settings draw directions from
/// it.
fn environment_lights(scene: &Scene, trace: &TraceSettings) -> Option<EnvironmentLights> {
    let env = scene.environment.as_ref()?;
    (trace.environment_lights > 0).then(|| EnvironmentLights::new(env, trace.environment_lights))
}

/// The scene's emitting surfaces as lights, when the glTF BRDF shades and the settings draw
/// points on them.
fn emitter_lights(prepared: &PreparedScene<'_>, trace: &TraceSettings) -> Option<EmitterLights> {
    (trace.shading == Shading::Gltf)
        .then(|| EmitterLights::new(prepared, trace.emitter_samples))
        .flatten()
}

fn plan_prepared(
    prepared: &PreparedScene<'_>,
    lights: usize,
    trace: &TraceSettings,
    (sky, emitters): (Option<&EnvironmentLights>, Option<&EmitterLights>),
) -> EffectsPlan {
    let table = prepared.phong_table();
    let names = |i: usize| -> &str {
        prepared
            .scene
            .materials
            .get(i)
            .map_or("(default)", |m| m.name.as_str())
    };
    let used = prepared.used_materials();
    let mut plan = EffectsPlan::derive(
        used.iter().map(|&i| (names(i), &table[i])),
        lights,
        trace.max_depth,
    );
    // The texture slots the used materials sample (none: no texture work at all).
    let mut slots: Vec<&'static str> = used
        .iter()
        .filter_map(|&i| prepared.scene.materials.get(i))
        .flat_map(|m| m.texture_slots())
        // Read but not sampled: a ray tracer measures the thickness it crosses.
        .filter(|&slot| slot != "thicknessTexture")
        .collect();
    slots.sort_unstable();
    slots.dedup();
    plan.texture_slots = slots;
    plan.environment = prepared.scene.environment.is_some();
    plan.environment_lights = sky.map_or(0, |s| s.samples);
    plan.emitter_samples = emitters.map_or(0, |e| e.samples);
    plan.emitter_triangles = emitters.map_or(0, EmitterLights::len);
    if emitters.is_none() && trace.emitter_samples > 0 && trace.shading == Shading::Gltf {
        plan.emitters_over_budget = EmitterLights::over_budget(prepared);
    }
    // Shadow rays walk through cut-outs, and through the transmitting surfaces the shadow
    // mode lets light through; the sky's shadow rays as the lights' do.
    let passes = used.iter().filter_map(|&i| table.get(i)).any(|p| {
        let gltf = trace.shading == Shading::Gltf && p.lit && p.c.lobes.is_some();
        p.transmits() && trace.shadows.passes(gltf)
    });
    plan.transmittance_walk =
        (plan.lights > 0 || plan.environment_lights > 0 || plan.emitter_samples > 0)
            && (plan.alpha_mask || passes);
    // The lobes the used materials shade with; under the glTF BRDF every lit glTF material
    // reflects (its specular lobe), so the tree grows where it may.
    let mut lobes: Vec<&'static str> = Vec::new();
    for &i in &used {
        let Some(p) = table.get(i) else { continue };
        let gltf = trace.shading == Shading::Gltf && p.lit && p.c.lobes.is_some();
        if !gltf {
            lobes.push("phong");
            continue;
        }
        lobes.extend(["lambert", "ggx"]);
        if p.pbr.is_some_and(|f| f.clearcoat > 0.0) {
            lobes.push("clearcoat");
        }
        if p.pbr.is_some_and(|f| f.sheen_color.max_element() > 0.0) {
            lobes.push("sheen");
        }
        if p.pbr.is_some_and(|f| f.iridescence > 0.0) {
            lobes.push("iridescence");
        }
        if p.pbr.is_some_and(|f| f.diffuse_transmission > 0.0) {
            lobes.push("diffuse_transmission");
        }
        let anisotropic = prepared.scene.materials.get(i).is_some_and(|m| {
            m.pbr
                .as_ref()
                .is_some_and(|p| p.anisotropy.is_some_and(|a| a.strength > 0.0))
        });
        if anisotropic {
            lobes.push("anisotropy");
        }
        if p.refracts && p.pbr.is_some_and(|f| f.dispersion > 0.0) {
            lobes.push("dispersion");
        }
        if p.transmits() {
            lobes.push("transmission");
        }
        if trace.max_depth > 0 {
            plan.reflection = true;
        }
    }
    lobes.sort_unstable();
    lobes.dedup();
    plan.lobes = lobes;
    plan.vertex_colors = prepared.scene.instances.iter().any(|inst| {
        prepared
            .scene
            .meshes
            .get(inst.mesh)
            .is_some_and(|m| m.primitives.iter().any(|p| !p.colors.is_empty()))
    });
    plan
}

/// A rayon pool of `threads` threads (0 = one per core) whose threads all set flush-to-zero
/// (Embree asks for it): the pool renders run on, and what benchmarks trace on to compare.
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, RenderError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .start_handler(|_| enable_flush_to_zero())
        .build()
        .map_err(|e| RenderError::Threads {
            threads,
            message: e.to_string(),
        })
}

/// Renders `scene` (already built into `accel`) as seen by `camera`, lit by `lights`.
pub fn render<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    camera: &RenderCamera,
    lights: &[RenderLight],
    settings: &RenderSettings,
) -> Result<(Film, RenderStats), RenderError> {
    render_cached(
        scene,
        accel,
        camera,
        lights,
        settings,
        &AtomicBool::new(false),
        &RenderCache::new(),
    )
}

/// [`render`], stopped early when `cancel` becomes true (another thread sets it: the Python
/// package on Ctrl-C: the bands not yet begun are skipped and the render returns
/// [`RenderError::Cancelled`]), with what it derives from `scene` before tracing (texture
/// pyramids, the environment's levels and light directions) taken from `cache`, or built into
/// it: the renders of one scene sharing a cache build each once, and render the same bits as
/// without.
pub fn render_cached<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    camera: &RenderCamera,
    lights: &[RenderLight],
    settings: &RenderSettings,
    cancel: &AtomicBool,
    cache: &RenderCache,
) -> Result<(Film, RenderStats), RenderError> {
    let (width, height) = (settings.width, settings.height);
    // A crop is traced widened to the full frame's 4×2 packets (a pixel's bits can depend on
    // the packet Embree answers it in) and cut to size afterwards.
    let crop = settings.crop;
    if let Some(c) = crop {
        c.check_inside(width, height).map_err(FilmError::from)?;
    }
    let traced = crop.map_or(Window::full(width, height), |c| {
        c.on_packet_grid(width, height)
    });
    let mut film = Film::windowed(width, height, traced)?;
    if settings.coverage && settings.spp > 1 {
        film.keep_coverage()?;
    }
    let prepared = PreparedScene::new(scene);
    let derived = Derived::new(&prepared, lights.len(), &settings.trace, cache);
    let pool = thread_pool(settings.threads)?;
    let threads = pool.current_num_threads();
    let bands = film.rows_mut(band_rows(traced.height(), threads));
    let bar = if settings.progress {
        indicatif::ProgressBar::new(bands.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let start = Instant::now();
    let mut tracer = Tracer::new(
        &prepared,
        accel,
        camera,
        lights,
        settings,
        &derived.plan,
        derived.parts(),
    );
    tracer.origin = (traced.x0, traced.y0);
    let rays = pool.install(|| {
        bands
            .into_par_iter()
            .map(|band| {
                if cancel.load(Ordering::Relaxed) {
                    return RayCounts::default();
                }
                let counts = tracer.band(band);
                bar.inc(1);
                counts
            })
            .reduce(RayCounts::default, |mut a, b| {
                a.add(&b);
                a
            })
    });
    bar.finish_and_clear();
    if cancel.load(Ordering::Relaxed) {
        return Err(RenderError::Cancelled);
    }
    let seconds = start.elapsed().as_secs_f64();
    if let Some(c) = crop.filter(|&c| c != traced) {
        film = film.cropped(c)?;
    }
    Ok((
        film,
        RenderStats {
            seconds,
            rays,
            threads,
            plan: derived.plan,
        },
    ))
}

/// The ray tree of pixel (`x`, `y`) at its first camera sample (the pixel centre at 1 spp),
/// evaluated by the same code as [`render`]: its root total is that pixel's value at `--spp 1`.
pub fn explain<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    camera: &RenderCamera,
    lights: &[RenderLight],
    settings: &RenderSettings,
    x: u32,
    y: u32,
) -> Result<(Vec<NodeRecord>, RayCounts, EffectsPlan), RenderError> {
    explain_sample(scene, accel, camera, lights, settings, (x, y), 0)
}

/// The ray tree of camera sample `sample` (0 to spp − 1) of pixel `(x, y)`, as [`explain`]:
/// the one tree of a render's pixel at several samples that, say, makes a firefly.
pub fn explain_sample<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    camera: &RenderCamera,
    lights: &[RenderLight],
    settings: &RenderSettings,
    (x, y): (u32, u32),
    sample: u32,
) -> Result<(Vec<NodeRecord>, RayCounts, EffectsPlan), RenderError> {
    if x >= settings.width || y >= settings.height {
        return Err(RenderError::PixelOutside {
            x,
            y,
            width: settings.width,
            height: settings.height,
        });
    }
    if sample >= settings.spp.max(1) {
        return Err(RenderError::SampleOutside {
            sample,
            spp: settings.spp.max(1),
        });
    }
    enable_flush_to_zero();
    let cache = &RenderCache::new();
    let prepared = PreparedScene::new(scene);
    let derived = Derived::new(&prepared, lights.len(), &settings.trace, cache);
    let tracer = Tracer::new(
        &prepared,
        accel,
        camera,
        lights,
        settings,
        &derived.plan,
        derived.parts(),
    );
    let mut counts = RayCounts::default();
    // The packet the render traces the pixel in, with the render's active lanes (bands start
    // on even rows and tile columns on multiples of 4, so packets end only at the image's
    // edges), so Embree answers exactly the render's queries; the pixel's lane is followed.
    let (bx, by) = (x & !3, y & !1);
    let lane = (x - bx) + 4 * (y - by);
    let mut recorder = TreeRecorder::of_lane(lane as usize);
    let active = packet_lanes(settings.width - bx, settings.height - by);
    tracer.trace_packet(
        bx,
        by,
        active,
        sample,
        &mut counts,
        &mut recorder,
        |_, _, _| {},
    );
    Ok((recorder.nodes, counts, derived.plan))
}

struct Tracer<'a, A> {
    integrator: Integrator<'a, A>,
    camera: &'a RenderCamera,
    raster: Raster,
    /// One sample per pixel and a black background: a packet that misses entirely leaves its
    /// pixels as the film's initial `PixelSample::EMPTY`.
    skips_black_misses: bool,
    settings: &'a RenderSettings,
    default_material_id: u32,
    /// The frame position of the film's pixel (0, 0): packets are traced at frame
    /// coordinates, stored at film ones.
    origin: (u32, u32),
    /// The pixel filter's inverted CDF (`None`: the box, the stratified positions as they
    /// are).
    filter: Option<pixel_filter::FilterTable>,
    /// Where a pixel's samples lie.
    strata: Strata,
}

/// The lanes of a 4×2 packet whose pixels lie within `columns` columns and `rows` rows of its
/// corner (lane = column + 4 × row).
#[inline]
fn packet_lanes(columns: u32, rows: u32) -> LaneMask {
    let row: LaneMask = !(0xFFu8 << columns.min(4)) & 0x0F;
    match rows {
        0 => 0,
        1 => row,
        _ => row | row << 4,
    }
}

/// Offsets of the pixel centres of a 4×2 packet's lanes from its corner pixel.
const LANE_CENTRE_X: [f32; 8] = [0.5, 1.5, 2.5, 3.5, 0.5, 1.5, 2.5, 3.5];
const LANE_CENTRE_Y: [f32; 8] = [0.5, 0.5, 0.5, 0.5, 1.5, 1.5, 1.5, 1.5];

/// A 32-bit hash (PCG's output permutation) for deterministic per-pixel jitter.
#[inline]
pub(crate) fn hash(mut v: u32) -> u32 {
    v = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let w = ((v >> ((v >> 28) + 4)) ^ v).wrapping_mul(277_803_737);
    (w >> 22) ^ w
}

/// The top 24 bits of `v` as a number in [0, 1).
#[inline]
pub(crate) fn unit(v: u32) -> f32 {
    (v >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Where the `n` samples of a pixel lie: sample `k` in [0, 1)², the centre for one sample;
/// jittered cells of an m×m grid when n = m²; otherwise jittered Latin-hypercube strata (each
/// row and column of an n×n grid used once). What depends on `n` alone is worked out once: for
/// n a power of two the divisions are masks, shifts and multiplications by the exact
/// reciprocal, the same numbers without an integer division per sample.
#[derive(Debug, Clone, Copy)]
struct Strata {
    n: u32,
    m: u32,
    square: bool,
    power_of_two: bool,
    inv_n: f32,
    inv_m: f32,
}

impl Strata {
    fn new(n: u32) -> Strata {
        let m = ((n as f32).sqrt() as u32).max(1);
        Strata {
            n,
            m,
            square: m * m == n,
            power_of_two: n.is_power_of_two(),
            inv_n: 1.0 / n.max(1) as f32,
            inv_m: 1.0 / m as f32,
        }
    }

    /// The position of sample `k` in pixel (`x`, `y`).
    #[inline]
    fn offset(&self, k: u32, x: u32, y: u32) -> (f32, f32) {
        let (n, m) = (self.n, self.m);
        if n <= 1 {
            return (0.5, 0.5);
        }
        let seed = hash(x ^ hash(y ^ hash(k.wrapping_mul(0x9E37_79B9))));
        let (jx, jy) = (unit(seed), unit(hash(seed)));
        match (self.square, self.power_of_two) {
            // m = 2^j too.
            (true, true) => (
                ((k & (m - 1)) as f32 + jx) * self.inv_m,
                ((k >> m.trailing_zeros()) as f32 + jy) * self.inv_m,
            ),
            (true, false) => (
                ((k % m) as f32 + jx) / m as f32,
                ((k / m) as f32 + jy) / m as f32,
            ),
            (false, true) => {
                // Modulo 2^j, the low bits of the 32-bit products are those of the 64-bit ones.
                let shift = hash(x.wrapping_mul(31) ^ y) & (n - 1);
                let row = k.wrapping_mul(7919).wrapping_add(shift) & (n - 1);
                ((k as f32 + jx) * self.inv_n, (row as f32 + jy) * self.inv_n)
            }
            (false, false) => {
                // 7919 is prime and n ≤ 4096, so k ↦ (7919 k + s) mod n is a permutation.
                let shift = hash(x.wrapping_mul(31) ^ y) % n;
                let row = (k as u64 * 7919 + shift as u64) % n as u64;
                ((k as f32 + jx) / n as f32, (row as f32 + jy) / n as f32)
            }
        }
    }
}

impl<'a, A: Accelerator> Tracer<'a, A> {
    /// The tracer `render` and `explain` share, so both evaluate the same trees.
    fn new(
        prepared: &'a PreparedScene<'a>,
        accel: &'a A,
        camera: &'a RenderCamera,
        lights: &'a [RenderLight],
        settings: &'a RenderSettings,
        plan: &'a EffectsPlan,
        (sky, emitters, env_mips, texture_mips): (
            Option<&'a EnvironmentLights>,
            Option<&'a EmitterLights>,
            Option<&'a EnvironmentMips>,
            Option<&'a TextureMips>,
        ),
    ) -> Self {
        let raster = camera.raster(settings.width, settings.height);
        Tracer {
            integrator: Integrator {
                prepared,
                accel,
                lights,
                settings: &settings.trace,
                plan,
                sky,
                emitters,
                env_mips,
                texture_mips,
                camera_cone: RayCone::camera(
                    pixel_angle(&raster, settings.width, settings.height),
                    settings.spp,
                ),
            },
            camera,
            raster,
            skips_black_misses: settings.spp == 1
                && settings.trace.background == Vec3::ZERO
                && !(prepared.scene.environment.is_some()
                    && settings.trace.camera_sees_environment),
            settings,
            default_material_id: prepared.scene.materials.len() as u32 + 1,
            origin: (0, 0),
            filter: pixel_filter::FilterTable::new(settings.filter, settings.filter_width),
            strata: Strata::new(settings.spp),
        }
    }

    /// Every pixel of a band of rows, written into the film: the band is swept in columns
    /// of [`TILE_SIZE`] (so consecutive packets stay coherent) and each column in 4×2-pixel
    /// packets. Never inlined, so profilers can attribute the render loop to it.
    #[inline(never)]
    fn band(&self, mut rows: FilmRows<'_>) -> RayCounts {
        let mut counts = RayCounts::default();
        let (y0, y1, width) = (rows.y0(), rows.y0() + rows.height(), rows.width());
        // Plain counting loops: `step_by` ranges cost ~15 instructions a packet more.
        let mut x0 = 0;
        while x0 < width {
            let x1 = (x0 + TILE_SIZE).min(width);
            let mut by = y0;
            while by < y1 {
                let mut bx = x0;
                while bx < x1 {
                    self.block(bx, by, x1, y1, &mut rows, &mut counts);
                    bx += 4;
                }
                by += 2;
            }
            x0 += TILE_SIZE;
        }
        counts
    }

    /// The 4×2 pixels from (`bx`, `by`) that lie left of `x1` and above `y1`: every sample
    /// (camera rays as one packet per sample index, then each lane's tree), stored in `rows`.
    fn block(
        &self,
        bx: u32,
        by: u32,
        x1: u32,
        y1: u32,
        rows: &mut FilmRows<'_>,
        counts: &mut RayCounts,
    ) {
        let lane_pixel = |lane: u32| (bx + lane % 4, by + lane / 4);
        let active = packet_lanes(x1.saturating_sub(bx), y1.saturating_sub(by));
        let spp = self.settings.spp;
        // Accumulators only for several samples per pixel.
        let mut acc = (spp > 1).then(|| [PixelAccumulator::new(); 8]);
        for k in 0..spp {
            let each = |lane: usize, ray: &Ray, r: SampleResult| {
                if let Some(acc) = acc.as_mut() {
                    match self.film_sample(ray, &r) {
                        Ok(hit) => acc[lane].add_hit(&hit),
                        Err(color) => acc[lane].add_miss(color),
                    }
                    return;
                }
                // One sample is the pixel: no accumulator. The film starts out as
                // `PixelSample::EMPTY`, which a black miss already is.
                let (x, y) = lane_pixel(lane as u32);
                match self.film_sample(ray, &r) {
                    Ok(hit) => rows.set(x, y, &PixelSample::of_hit(&hit)),
                    Err(color) if color != [0.0; 3] => rows.set(x, y, &PixelSample::of_miss(color)),
                    Err(_) => {}
                }
            };
            let (fx, fy) = (bx + self.origin.0, by + self.origin.1);
            self.trace_packet(fx, fy, active, k, counts, &mut NoObserver, each);
        }
        if let Some(acc) = acc {
            let coverage = rows.keeps_coverage();
            for lane in lanes(active) {
                let (x, y) = lane_pixel(lane as u32);
                rows.set(x, y, &acc[lane].finish());
                if coverage {
                    rows.set_coverage(x, y, &acc[lane].coverage());
                }
            }
        }
    }

    /// Sample `k` of the lanes `active` of the 4×2 pixels from (`bx`, `by`): their camera
    /// rays as one packet (or one by one without packets) and their trees, handed to `each`
    /// as (lane, camera ray, result). `render` and `explain` both come here.
    #[allow(clippy::too_many_arguments)]
    fn trace_packet<O: Observer>(
        &self,
        bx: u32,
        by: u32,
        active: LaneMask,
        k: u32,
        counts: &mut RayCounts,
        obs: &mut O,
        mut each: impl FnMut(usize, &Ray, SampleResult),
    ) {
        // Inactive lanes get the rays of pixels outside the band, which the queries ignore.
        let (mut px, mut py) = ([0.0f32; 8], [0.0f32; 8]);
        if self.settings.spp <= 1 {
            // The pixel centres, side by side: x + ½ with x = bx + lane % 4 is the same
            // number as bx + (lane % 4 + ½) below 2²³ (both exact), and saves a conversion
            // per lane (~40 instructions a packet).
            let (fx, fy) = (bx as f32, by as f32);
            for lane in 0..8 {
                px[lane] = fx + LANE_CENTRE_X[lane];
                py[lane] = fy + LANE_CENTRE_Y[lane];
            }
        } else {
            for lane in 0..8 {
                let (x, y) = (bx + lane as u32 % 4, by + lane as u32 / 4);
                let (ox, oy) = self.strata.offset(k, x, y);
                let (ox, oy) = match &self.filter {
                    Some(t) => (0.5 + t.offset(ox), 0.5 + t.offset(oy)),
                    None => (ox, oy),
                };
                px[lane] = x as f32 + ox;
                py[lane] = y as f32 + oy;
            }
        }
        let rays8 = self.raster.rays8(&px, &py);
        let mut hits: [Option<Hit>; 8] = [None; 8];
        let packets = self.settings.packets;
        if packets {
            self.integrator
                .accel
                .intersect8_soa(&rays8, active, &mut hits);
        } else {
            for lane in lanes(active) {
                hits[lane] = self.integrator.accel.intersect(&rays8.ray(lane));
            }
        }
        if !O::ENABLED && hits.iter().all(Option::is_none) {
            counts.primary += u64::from(active.count_ones());
            if self.skips_black_misses {
                // Every lane left the scene into a black background at one sample: nothing
                // to shade and nothing to write (the film starts empty). Most packets of a
                // frame whose object covers part of it are such.
                return;
            }
            // Every lane sees the background: no trees, no sample seeds.
            let colors = self.integrator.camera_misses(&rays8);
            for lane in lanes(active) {
                let miss = SampleResult {
                    intensity: colors[lane],
                    primary: None,
                    tree_depth: 0,
                };
                each(lane, &rays8.ray(lane), miss);
            }
            return;
        }
        let rays = rays8.to_rays();
        let seeds: [SampleSeed; 8] = std::array::from_fn(|lane| {
            SampleSeed::new(
                bx + lane as u32 % 4,
                by + lane as u32 / 4,
                k,
                self.settings.spp,
            )
        });
        self.integrator.sample_packet(
            &rays,
            &hits,
            active,
            packets,
            &seeds,
            counts,
            obs,
            |lane, r| each(lane, &rays[lane], r),
        );
    }

    /// What the film records of a sample: its camera ray's hit, or the colour of a miss.
    #[inline]
    fn film_sample(&self, ray: &Ray, r: &SampleResult) -> Result<HitSample, [f32; 3]> {
        let color = sanitize(r.intensity).to_array();
        match &r.primary {
            Some(p) => Ok(HitSample {
                color,
                depth: p.distance * ray.dir.dot(self.camera.forward),
                normal: p.normal.to_array(),
                albedo: p.albedo.to_array(),
                object_id: p.instance + 1,
                material_id: p
                    .material
                    .map_or(self.default_material_id, |m| m as u32 + 1),
                tree_depth: r.tree_depth,
            }),
            None => Err(color),
        }
    }
}

/// Rows per band of a `height`-pixel image on `threads` threads: about 64 bands per thread
/// so work stealing evens out bands of unequal cost, at most [`TILE_SIZE`], and even so that
/// every band starts on an even row and the 4×2 packets are the same for any thread count
/// (which keeps renders identical across thread counts).
fn band_rows(height: u32, threads: usize) -> u32 {
    let per_band = height / (threads.max(1) as u32).saturating_mul(64).max(1);
    (per_band.clamp(2, TILE_SIZE)) & !1
}

/// The angle between the camera rays through the centres of the frame's middle pixel and its
/// right neighbour: what one pixel subtends (0 for a degenerate camera).
fn pixel_angle(raster: &camera::Raster, width: u32, height: u32) -> f32 {
    let (x, y) = ((width / 2) as f32 + 0.5, (height / 2) as f32 + 0.5);
    let rays = raster.rays8(&[x, x + 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[y; 8]);
    let (a, b) = (
        rays.ray(0).dir.normalize_or_zero(),
        rays.ray(1).dir.normalize_or_zero(),
    );
    // atan2 of |a × b| and a · b: acos of a dot product near 1 loses the small angle.
    let angle = a.cross(b).length().atan2(a.dot(b));
    if angle.is_finite() {
        angle
    } else {
        0.0
    }
}

/// No NaN, infinite or negative value reaches the film: a NaN (which a correct tree never
/// makes) becomes 0, an infinity the largest finite value.
#[inline]
fn sanitize(c: Vec3) -> Vec3 {
    let f = |v: f32| {
        if v.is_nan() {
            0.0
        } else {
            v.clamp(0.0, f32::MAX)
        }
    };
    Vec3::new(f(c.x), f(c.y), f(c.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The positions as first written, one division after another: [`Strata`] must give
    /// these numbers bit for bit.
    fn sample_offset(k: u32, n: u32, x: u32, y: u32) -> (f32, f32) {
        if n <= 1 {
            return (0.5, 0.5);
        }
        let seed = hash(x ^ hash(y ^ hash(k.wrapping_mul(0x9E37_79B9))));
        let (jx, jy) = (unit(seed), unit(hash(seed)));
        let m = (n as f32).sqrt() as u32;
        if m * m == n {
            (
                ((k % m) as f32 + jx) / m as f32,
                ((k / m) as f32 + jy) / m as f32,
            )
        } else {
            let shift = hash(x.wrapping_mul(31) ^ y) % n;
            let row = (k as u64 * 7919 + shift as u64) % n as u64;
            ((k as f32 + jx) / n as f32, (row as f32 + jy) / n as f32)
        }
    }

    #[test]
    fn strata_are_the_positions_as_first_written() {
        for n in (1..=70).chain([128, 256, 1024, 1000, 4096]) {
            let strata = Strata::new(n);
            for (x, y) in [(0u32, 0u32), (3, 9), (1919, 1079), (123_456, 7)] {
                for k in 0..n {
                    let (a, b) = strata.offset(k, x, y);
                    let (c, d) = sample_offset(k, n, x, y);
                    assert_eq!(
                        (a.to_bits(), b.to_bits()),
                        (c.to_bits(), d.to_bits()),
                        "{n} {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn packet_lanes_are_the_pixels_inside() {
        for columns in 0..6 {
            for rows in 0..4 {
                let want = (0..8u32)
                    .filter(|lane| lane % 4 < columns && lane / 4 < rows)
                    .fold(0, |m, lane| m | 1 << lane);
                assert_eq!(packet_lanes(columns, rows), want, "{columns}×{rows}");
            }
        }
    }

    #[test]
    fn lane_centres_are_the_pixel_centres() {
        // The one-sample packets' positions are the sample_offset(…) = (½, ½) positions.
        for corner in [0u32, 4, 1918, 1 << 20, (1 << 23) - 4] {
            for lane in 0..8 {
                let (x, y) = (corner + lane as u32 % 4, corner + lane as u32 / 4);
                let (ox, oy) = sample_offset(0, 1, x, y);
                assert_eq!(corner as f32 + LANE_CENTRE_X[lane], x as f32 + ox);
                assert_eq!(corner as f32 + LANE_CENTRE_Y[lane], y as f32 + oy);
            }
        }
    }

    #[test]
    fn sample_offsets_are_stratified() {
        for n in [4u32, 16, 5, 7] {
            let mut xs: Vec<u32> = (0..n)
                .map(|k| (sample_offset(k, n, 3, 9).0 * n as f32) as u32)
                .collect();
            xs.sort();
            if (n as f32).sqrt().fract() != 0.0 {
                assert_eq!(xs, (0..n).collect::<Vec<_>>(), "n = {n}");
                let mut ys: Vec<u32> = (0..n)
                    .map(|k| (sample_offset(k, n, 3, 9).1 * n as f32) as u32)
                    .collect();
                ys.sort();
                assert_eq!(ys, (0..n).collect::<Vec<_>>(), "n = {n}");
            }
            for k in 0..n {
                let (a, b) = sample_offset(k, n, 3, 9);
                assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
            }
        }
        assert_eq!(sample_offset(0, 1, 5, 5), (0.5, 0.5));
    }

    #[test]
    fn bands_are_even_and_at_most_a_tile_high() {
        assert_eq!(band_rows(1080, 2), 8);
        assert_eq!(band_rows(1080, 1), 16);
        assert_eq!(band_rows(200, 2), 2);
        assert_eq!((band_rows(512, 1), band_rows(512, 2)), (8, 4));
        assert_eq!(band_rows(1, 1), 2);
        assert_eq!(band_rows(100_000, 0), 32);
        for h in [1, 7, 64, 333, 4096] {
            for t in [1, 2, 3, 64] {
                let r = band_rows(h, t);
                assert!(r % 2 == 0 && (2..=TILE_SIZE).contains(&r), "{h} {t}: {r}");
            }
        }
    }

    #[test]
    fn sanitize_removes_non_finite_and_negative() {
        let s = sanitize(Vec3::new(f32::NAN, f32::INFINITY, -1.0));
        assert_eq!(s, Vec3::new(0.0, f32::MAX, 0.0));
    }
}

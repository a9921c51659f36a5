//! `raytree bench`: BVH build times, raw query throughput on fixed ray sets, a full render and
//! the renderer's efficiency, for Embree and obvhs on the same scene and the same rays.
//!
//! Order of work: load the scene and build its Embree BVH (`load_and_build`), resolve the
//! frame as `render` does (camera, lights, default settings), generate the ray sets
//! ([`crate::bench::RaySets`], primary hits from Embree), then per backend: builds at the three
//! qualities, the queries on the ray sets (one untimed warm-up pass each), and full renders.
//! Every figure is the median of `--repeat` runs.
//!
//! Efficiency: one render (one thread, untimed) goes through a [`Recorder`], which keeps every
//! query it makes — the camera packets, the shadow packets and single rays, every reflection,
//! refraction and cut-out continuation — and those queries are then replayed bare on the same
//! pool. Efficiency = replay time ÷ render time: the share of the render that is the
//! accelerator answering the render's own rays, the rest being the renderer's work. Replay
//! and renders alternate round by round, so slow phases of a noisy machine hit both.
//! A second figure estimates the same from the ray sets' rates (`total / Σ(rays of kind /
//! rate of kind)`, the faster of single rays and packets for primary and shadow rays, the
//! incoherent rate for reflection and refraction rays).

use std::io::Write;
use std::sync::Arc;

use serde::Serialize;

use super::args::{BenchArgs, BvhLayout, FrameArgs, SceneArgs};
use super::frame::frame;
use super::{load_and_build, Built, CliError};
use crate::accel::embree::{Device, EmbreeScene};
use crate::accel::obvhs::{ObvhsPreset, ObvhsScene, OBVHS_VERSION};
use crate::accel::{Accelerator, Backend, BuildOptions, BuildQuality};
use crate::bench::replay::Recorder;
use crate::bench::{self, QueryKind, RaySets};
use crate::render::{render, thread_pool, RayCounts, RenderCamera, RenderLight, RenderSettings};
use crate::scene::Scene;

const QUALITIES: [BuildQuality; 3] = [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High];

#[derive(Debug, Serialize)]
struct Report {
    scene: String,
    triangles: usize,
    /// Loading the scene file.
    load_seconds: f64,
    /// The Embree build at `quality` right after loading (once, not a median).
    first_build_seconds: f64,
    width: u32,
    height: u32,
    threads: usize,
    repeat: u32,
    quality: BuildQuality,
    machine: Machine,
    embree_version: String,
    embree_native_packets8: bool,
    obvhs_version: &'static str,
    lights: usize,
    ray_sets: RaySetInfo,
    backends: Vec<BackendReport>,
    /// Embree's speed over obvhs's per row (rates: Embree ÷ obvhs; times: obvhs ÷ Embree).
    ratios: Vec<Ratio>,
    /// VmHWM at the end (over the whole run).
    peak_memory_bytes: Option<u64>,
    /// What the loaded scene and its BVH hold, and their peak while loading and building.
    scene_memory: SceneMemory,
}

/// Resident memory the scene and its Embree BVH take (RSS after loading and building less
/// RSS before), and the peak on the way (VmHWM then, less RSS before), per triangle stored once.
#[derive(Debug, Serialize)]
struct SceneMemory {
    unique_triangles: usize,
    held_bytes: Option<u64>,
    peak_bytes: Option<u64>,
    held_bytes_per_triangle: Option<f64>,
    peak_bytes_per_triangle: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Machine {
    cpu: String,
    logical_cores: usize,
}

#[derive(Debug, Serialize)]
struct RaySetInfo {
    primary: u64,
    primary_hits: u64,
    primary_packets: usize,
    incoherent: u64,
    shadow: u64,
    shadow_packets: usize,
    bytes: usize,
}

#[derive(Debug, Serialize)]
struct BackendReport {
    backend: Backend,
    version: String,
    builds: Vec<BuildRow>,
    queries: Vec<QueryRow>,
    render: RenderRow,
    /// The render's own queries replayed bare.
    replay: ReplayRow,
    /// The renderer's efficiency: replay time ÷ render time, the share of the render that
    /// is ray queries.
    efficiency: Option<f64>,
    /// Estimate from the ray sets: their query rates (faster of single and packets per
    /// kind) on the render's ray mix.
    raw_mix_mrays_per_s: Option<f64>,
    /// Render rate ÷ `raw_mix_mrays_per_s`.
    efficiency_vs_ray_sets: Option<f64>,
    /// VmHWM over this backend's phase (after resetting it), when the reset works.
    phase_peak_memory_bytes: Option<u64>,
}

#[derive(Debug, Serialize)]
struct BuildRow {
    quality: BuildQuality,
    /// obvhs's preset for obvhs, Embree's quality name for Embree.
    preset: &'static str,
    seconds: f64,
}

#[derive(Debug, Serialize)]
struct QueryRow {
    kind: QueryKind,
    query: &'static str,
    rays: u64,
    /// Rays that hit (closest-hit queries) or are occluded (shadow queries).
    hits: u64,
    seconds: f64,
    mrays_per_s: Option<f64>,
}

#[derive(Debug, Serialize)]
struct RenderRow {
    /// Tracing and shading wall time (the renderer's `RenderStats::seconds`).
    seconds: f64,
    rays: RayCounts,
    total_rays: u64,
    mrays_per_s: f64,
    threads: usize,
    packets: bool,
    max_depth: u32,
    /// The same render on one thread (median, interleaved with the others); only when
    /// `threads` > 1.
    one_thread_seconds: Option<f64>,
    /// `one_thread_seconds ÷ seconds`.
    thread_scaling: Option<f64>,
}

/// The render's queries (recorded from one render on one thread) replayed bare on the pool.
#[derive(Debug, Serialize)]
struct ReplayRow {
    /// Accelerator calls (a packet is one call).
    calls: usize,
    /// Rays in them.
    rays: u64,
    /// Whether they are exactly the rays the render counted.
    matches_render: bool,
    /// Memory the recording takes.
    bytes: usize,
    /// Median time of the replay.
    seconds: f64,
    mrays_per_s: f64,
    /// The replay on one thread (only when the pool has several).
    one_thread_seconds: Option<f64>,
    /// `one_thread_seconds ÷ seconds`: how the accelerator's own queries scale.
    thread_scaling: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Ratio {
    row: String,
    embree_over_obvhs: f64,
}

pub(super) fn run(a: &BenchArgs) -> Result<(), CliError> {
    super::check_pixels(a.width, a.height)?;
    let scene_args = SceneArgs {
        scene: a.scene.clone(),
        quality: a.quality.into(),
        robust: false,
        bvh: BvhLayout::Fast,
        backend: Backend::Embree,
        embree: a.embree.clone(),
        environment: Default::default(),
        time: None,
        animation: None,
        variant: None,
    };
    let options = BuildOptions {
        quality: a.quality,
        ..BuildOptions::default()
    };
    let before = bench::resident_memory_bytes();
    let loaded = load_and_build(&scene_args, a.json)?;
    let unique_triangles = loaded.scene.unique_triangle_count();
    let over = |now: Option<u64>| Some(now?.saturating_sub(before?));
    let per = |b: Option<u64>| b.map(|b| b as f64 / unique_triangles.max(1) as f64);
    let (held, peak) = (
        over(bench::resident_memory_bytes()),
        over(bench::peak_memory_bytes()),
    );
    let scene_memory = SceneMemory {
        unique_triangles,
        held_bytes: held,
        peak_bytes: peak,
        held_bytes_per_triangle: per(held),
        peak_bytes_per_triangle: per(peak),
    };
    let frame_args = FrameArgs {
        scene: scene_args,
        width: a.width,
        height: a.height,
        spp: 1,
        filter: crate::render::pixel_filter::PixelFilter::default(),
        filter_width: crate::render::pixel_filter::DEFAULT_FILTER_WIDTH,
        threads: a.threads,
        no_packets: false,
        camera: a.camera.clone(),
        tree: a.tree.clone(),
    };
    let fr = frame(&frame_args, &loaded, false)?;
    let super::Loaded {
        scene,
        name,
        accel,
        load_seconds,
        build_seconds,
        ..
    } = loaded;
    let Built::Embree(embree) = accel else {
        return Err(CliError::Usage("internal: expected an Embree BVH".into()));
    };
    let embree_version = embree.device().version();
    let embree_native_packets8 = embree.device().native_packets8();
    let pool = thread_pool(a.threads as usize)?;
    let sets = pool
        .install(|| RaySets::generate(&scene, &embree, &fr.camera, &fr.lights, a.width, a.height));
    let ctx = Ctx {
        scene: &scene,
        sets: &sets,
        pool: &pool,
        camera: &fr.camera,
        lights: &fr.lights,
        settings: &fr.settings,
        repeat: a.repeat,
    };

    let mut process_peak = bench::peak_memory_bytes();
    let mut embree = Some(embree);
    let mut backends = Vec::new();
    for &backend in a.backend.backends() {
        let reset = bench::reset_peak_memory();
        let report = match backend {
            Backend::Embree => {
                let accel = embree.take().expect("the Embree BVH is measured once");
                let builds = embree_builds(&scene, Arc::new(a.embree.device()?), a.repeat)?;
                ctx.measure(backend, format!("embree {embree_version}"), builds, &accel)?
            }
            Backend::Obvhs => {
                // The Embree BVH is done with (ray sets generated, its rows measured).
                embree = None;
                let builds = obvhs_builds(&scene, a.repeat)?;
                let accel =
                    ObvhsScene::build(&scene, options).map_err(|e| obvhs_error(&name, e))?;
                ctx.measure(backend, format!("obvhs {OBVHS_VERSION}"), builds, &accel)?
            }
        };
        let peak = bench::peak_memory_bytes();
        process_peak = process_peak.max(peak);
        backends.push(BackendReport {
            phase_peak_memory_bytes: if reset { peak } else { None },
            ..report
        });
    }
    drop(embree);
    process_peak = process_peak.max(bench::peak_memory_bytes());

    let report = Report {
        triangles: scene.rendered_triangle_count(),
        scene: name,
        load_seconds,
        first_build_seconds: build_seconds,
        width: a.width,
        height: a.height,
        threads: pool.current_num_threads(),
        repeat: a.repeat,
        quality: a.quality,
        machine: Machine {
            cpu: bench::cpu_model().unwrap_or_else(|| "unknown".into()),
            logical_cores: bench::logical_cores(),
        },
        embree_version,
        embree_native_packets8,
        obvhs_version: OBVHS_VERSION,
        lights: fr.lights.len(),
        ray_sets: RaySetInfo {
            primary: sets.primary_rays,
            primary_hits: sets.primary_hits,
            primary_packets: sets.primary.len(),
            incoherent: sets.incoherent.len() as u64,
            shadow: sets.shadow_rays,
            shadow_packets: sets.shadow.len(),
            bytes: sets.bytes(),
        },
        ratios: ratios(&backends),
        backends,
        peak_memory_bytes: process_peak,
        scene_memory,
    };
    super::print_report(a.json, &report, write_text)
}

fn obvhs_error(name: &str, e: crate::accel::obvhs::ObvhsError) -> CliError {
    CliError::Usage(format!("{name}: {e}"))
}

/// Embree's build rows, on a device of the render's configuration.
fn embree_builds(
    scene: &Scene,
    device: Arc<Device>,
    repeat: u32,
) -> Result<Vec<BuildRow>, CliError> {
    let mut rows = Vec::new();
    for quality in QUALITIES {
        let options = BuildOptions {
            quality,
            ..BuildOptions::default()
        };
        let (seconds, built) = bench::timed(repeat, || {
            EmbreeScene::build(device.clone(), scene, options)
        });
        built?;
        rows.push(BuildRow {
            quality,
            preset: match quality {
                BuildQuality::Low => "low",
                BuildQuality::Medium => "medium",
                BuildQuality::High => "high",
            },
            seconds,
        });
    }
    Ok(rows)
}

fn obvhs_builds(scene: &Scene, repeat: u32) -> Result<Vec<BuildRow>, CliError> {
    let mut rows = Vec::new();
    for quality in QUALITIES {
        let preset = ObvhsPreset::from(quality);
        let (seconds, built) =
            bench::timed(repeat, || ObvhsScene::build_with_preset(scene, preset));
        built.map_err(|e| obvhs_error("scene", e))?;
        rows.push(BuildRow {
            quality,
            preset: preset.name(),
            seconds,
        });
    }
    Ok(rows)
}

/// What every backend is measured on.
struct Ctx<'a> {
    scene: &'a Scene,
    sets: &'a RaySets,
    pool: &'a rayon::ThreadPool,
    camera: &'a RenderCamera,
    lights: &'a [RenderLight],
    settings: &'a RenderSettings,
    repeat: u32,
}

impl Ctx<'_> {
    fn measure<A: Accelerator>(
        &self,
        backend: Backend,
        version: String,
        builds: Vec<BuildRow>,
        accel: &A,
    ) -> Result<BackendReport, CliError> {
        let queries: Vec<QueryRow> = QueryKind::ALL
            .iter()
            .map(|&kind| {
                let rays = self.sets.rays(kind);
                let (seconds, hits) = self.pool.install(|| {
                    bench::trace(accel, self.sets, kind);
                    bench::timed(self.repeat, || bench::trace(accel, self.sets, kind))
                });
                QueryRow {
                    kind,
                    query: kind.query(),
                    rays,
                    hits,
                    seconds,
                    mrays_per_s: (rays > 0 && seconds > 0.0).then(|| rays as f64 / seconds / 1e6),
                }
            })
            .collect();
        // One untimed render on one thread through a recorder: its queries, in the order a
        // thread makes them, are the replay that measures the efficiency.
        let one_thread = RenderSettings {
            threads: 1,
            ..*self.settings
        };
        let recorder = Recorder::new(accel);
        let (_film, recorded) =
            render(self.scene, &recorder, self.camera, self.lights, &one_thread)?;
        let replay = recorder.finish();
        self.pool.install(|| replay.run(accel));
        // Each round: the replay, the render, and (with several threads) the render on one
        // thread, so all three see the same machine and their ratios are fair.
        let several = self.pool.current_num_threads() > 1;
        // The replay on one thread too: how well the accelerator's own queries scale here,
        // the ceiling for the render's scaling.
        let single = if several { Some(thread_pool(1)?) } else { None };
        let mut seconds = Vec::new();
        let mut seconds_one = Vec::new();
        let mut seconds_replay = Vec::new();
        let mut seconds_replay_one = Vec::new();
        let mut last = None;
        for _ in 0..self.repeat.max(1) {
            seconds_replay.push(bench::timed(1, || self.pool.install(|| replay.run(accel))).0);
            let (_film, stats) =
                render(self.scene, accel, self.camera, self.lights, self.settings)?;
            seconds.push(stats.seconds);
            last = Some(stats);
            if let Some(single) = &single {
                let (_film, one) =
                    render(self.scene, accel, self.camera, self.lights, &one_thread)?;
                seconds_one.push(one.seconds);
                seconds_replay_one.push(bench::timed(1, || single.install(|| replay.run(accel))).0);
            }
        }
        let stats = last.expect("rendered at least once");
        let secs = bench::median(&seconds);
        let one_thread_seconds = several.then(|| bench::median(&seconds_one));
        let replay_seconds = bench::median(&seconds_replay);
        let replay_one_thread_seconds = several.then(|| bench::median(&seconds_replay_one));
        let total = stats.rays.total();
        let render_rate = total as f64 / secs.max(1e-12) / 1e6;
        let rate = |k: QueryKind| {
            queries
                .iter()
                .find(|q| q.kind == k)
                .and_then(|q| q.mrays_per_s)
        };
        let best = |a: QueryKind, b: QueryKind| match (rate(a), rate(b)) {
            (Some(x), Some(y)) => Some(x.max(y)),
            (x, y) => x.or(y),
        };
        let raw_best = mix_rate(
            &stats.rays,
            best(QueryKind::PrimarySingle, QueryKind::PrimaryPacket8),
            rate(QueryKind::Incoherent),
            best(QueryKind::ShadowSingle, QueryKind::ShadowPacket8),
        );
        Ok(BackendReport {
            backend,
            version,
            builds,
            queries,
            render: RenderRow {
                seconds: secs,
                rays: stats.rays,
                total_rays: total,
                mrays_per_s: render_rate,
                threads: stats.threads,
                packets: self.settings.packets,
                max_depth: self.settings.trace.max_depth,
                one_thread_seconds,
                thread_scaling: one_thread_seconds.map(|one| one / secs.max(1e-12)),
            },
            replay: ReplayRow {
                calls: replay.calls(),
                rays: replay.rays(),
                matches_render: bench::replay::matches(&replay, &recorded.rays),
                bytes: replay.bytes(),
                seconds: replay_seconds,
                mrays_per_s: replay.rays() as f64 / replay_seconds.max(1e-12) / 1e6,
                one_thread_seconds: replay_one_thread_seconds,
                thread_scaling: replay_one_thread_seconds
                    .map(|one| one / replay_seconds.max(1e-12)),
            },
            efficiency: (replay_seconds > 0.0).then(|| replay_seconds / secs.max(1e-12)),
            raw_mix_mrays_per_s: raw_best,
            efficiency_vs_ray_sets: raw_best.map(|r| render_rate / r),
            phase_peak_memory_bytes: None,
        })
    }
}

/// Mrays/s that raw queries reach on the mix `counts`: total ÷ Σ(count ÷ rate); `None` when a
/// kind the render traced has no measured rate, or the render traced nothing.
fn mix_rate(
    counts: &RayCounts,
    primary: Option<f64>,
    incoherent: Option<f64>,
    shadow: Option<f64>,
) -> Option<f64> {
    let mut micros = 0.0;
    for (n, rate) in [
        (counts.primary, primary),
        (counts.reflection + counts.refraction, incoherent),
        (counts.shadow, shadow),
    ] {
        if n > 0 {
            micros += n as f64 / rate?;
        }
    }
    (micros > 0.0).then(|| counts.total() as f64 / micros)
}

fn ratios(backends: &[BackendReport]) -> Vec<Ratio> {
    let (Some(e), Some(o)) = (
        backends.iter().find(|b| b.backend == Backend::Embree),
        backends.iter().find(|b| b.backend == Backend::Obvhs),
    ) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (be, bo) in e.builds.iter().zip(&o.builds) {
        if be.seconds > 0.0 {
            out.push(Ratio {
                row: format!("build_{}", format!("{:?}", be.quality).to_lowercase()),
                embree_over_obvhs: bo.seconds / be.seconds,
            });
        }
    }
    for (qe, qo) in e.queries.iter().zip(&o.queries) {
        if let (Some(re), Some(ro)) = (qe.mrays_per_s, qo.mrays_per_s) {
            out.push(Ratio {
                row: qe.kind.id().to_string(),
                embree_over_obvhs: re / ro,
            });
        }
    }
    if e.render.seconds > 0.0 {
        out.push(Ratio {
            row: "render".into(),
            embree_over_obvhs: o.render.seconds / e.render.seconds,
        });
    }
    out
}

fn query_label(kind: QueryKind) -> &'static str {
    match kind {
        QueryKind::PrimarySingle => "primary, intersect",
        QueryKind::PrimaryPacket8 => "primary, intersect8 (4×2 px)",
        QueryKind::Incoherent => "incoherent, intersect (bounces)",
        QueryKind::ShadowSingle => "shadow, occluded",
        QueryKind::ShadowPacket8 => "shadow, occluded8 (per light)",
    }
}

fn mb(bytes: u64) -> String {
    format!("{:.0} MB", bytes as f64 / (1024.0 * 1024.0))
}

fn write_text(out: &mut impl Write, r: &Report) -> std::io::Result<()> {
    let s = &r.ray_sets;
    writeln!(out, "raytree bench: {}", r.scene)?;
    writeln!(
        out,
        "scene: {} triangles; load {:.3} s + Embree build ({:?}) {:.3} s; {}×{}, {} light(s)",
        r.triangles, r.load_seconds, r.quality, r.first_build_seconds, r.width, r.height, r.lights
    )?;
    writeln!(
        out,
        "machine: {}, {} logical cores; {} threads; medians of {} run(s)",
        r.machine.cpu, r.machine.logical_cores, r.threads, r.repeat
    )?;
    writeln!(
        out,
        "libraries: Embree {} (native 8-wide packets: {}), obvhs {} (CWBVH)",
        r.embree_version,
        if r.embree_native_packets8 {
            "yes"
        } else {
            "no"
        },
        r.obvhs_version
    )?;
    writeln!(
        out,
        "ray sets: {} primary ({} hit), {} incoherent, {} shadow in {} packets; {}",
        s.primary,
        s.primary_hits,
        s.incoherent,
        s.shadow,
        s.shadow_packets,
        mb(s.bytes as u64)
    )?;
    writeln!(out)?;

    let names: Vec<String> = r
        .backends
        .iter()
        .map(|b| format!("{:?}", b.backend).to_lowercase())
        .collect();
    let both = r.backends.len() == 2;
    let ratio = |row: &str| -> String {
        r.ratios
            .iter()
            .find(|x| x.row == row)
            .map_or_else(|| "—".into(), |x| format!("{:.2}×", x.embree_over_obvhs))
    };
    let mut rows: Vec<(String, Vec<String>, String)> = Vec::new();
    for (i, quality) in QUALITIES.iter().enumerate() {
        let presets: Vec<&str> = r.backends.iter().map(|b| b.builds[i].preset).collect();
        let label = if both {
            format!("BVH build {}", presets.join(" / "))
        } else {
            format!("BVH build {}", presets[0])
        };
        rows.push((
            label,
            r.backends
                .iter()
                .map(|b| format!("{:.1} ms", b.builds[i].seconds * 1e3))
                .collect(),
            ratio(&format!("build_{}", format!("{quality:?}").to_lowercase())),
        ));
    }
    for (i, kind) in QueryKind::ALL.iter().enumerate() {
        rows.push((
            query_label(*kind).to_string(),
            r.backends
                .iter()
                .map(|b| {
                    let q = &b.queries[i];
                    let mark = if kind.is_packet() && b.backend == Backend::Obvhs {
                        "*"
                    } else {
                        ""
                    };
                    q.mrays_per_s
                        .map_or_else(|| "—".into(), |v| format!("{v:.2} Mrays/s{mark}"))
                })
                .collect(),
            ratio(kind.id()),
        ));
    }
    rows.push((
        format!("render {}×{}, time", r.width, r.height),
        r.backends
            .iter()
            .map(|b| format!("{:.4} s", b.render.seconds))
            .collect(),
        ratio("render"),
    ));
    let per_backend = |f: &dyn Fn(&BackendReport) -> String| -> Vec<String> {
        r.backends.iter().map(f).collect()
    };
    let opt_rate = |v: Option<f64>| v.map_or_else(|| "—".into(), |v| format!("{v:.2} Mrays/s"));
    let opt_pct = |v: Option<f64>| v.map_or_else(|| "—".into(), |v| format!("{:.1} %", v * 100.0));
    let opt_secs = |v: Option<f64>| v.map_or_else(|| "—".into(), |v| format!("{v:.4} s"));
    let opt_times = |v: Option<f64>| v.map_or_else(|| "—".into(), |v| format!("{v:.2}×"));
    if r.backends.iter().any(|b| b.render.thread_scaling.is_some()) {
        rows.push((
            "render on 1 thread, time".into(),
            per_backend(&|b| opt_secs(b.render.one_thread_seconds)),
            String::new(),
        ));
        rows.push((
            format!("thread scaling ({} ÷ 1)", r.threads),
            per_backend(&|b| opt_times(b.render.thread_scaling)),
            String::new(),
        ));
    }
    rows.push((
        "render, rays/s".into(),
        per_backend(&|b| format!("{:.2} Mrays/s", b.render.mrays_per_s)),
        String::new(),
    ));
    rows.push((
        "render's queries replayed bare, time".into(),
        per_backend(&|b| format!("{:.4} s", b.replay.seconds)),
        String::new(),
    ));
    if r.backends.iter().any(|b| b.replay.thread_scaling.is_some()) {
        rows.push((
            format!("replay's thread scaling ({} ÷ 1)", r.threads),
            per_backend(&|b| opt_times(b.replay.thread_scaling)),
            String::new(),
        ));
    }
    rows.push((
        "render's queries replayed, rays/s".into(),
        per_backend(&|b| format!("{:.2} Mrays/s", b.replay.mrays_per_s)),
        String::new(),
    ));
    rows.push((
        "efficiency (replay ÷ render)".into(),
        per_backend(&|b| opt_pct(b.efficiency)),
        String::new(),
    ));
    rows.push((
        "ray-set rates on the render's mix".into(),
        per_backend(&|b| opt_rate(b.raw_mix_mrays_per_s)),
        String::new(),
    ));
    rows.push((
        "efficiency vs ray-set rates".into(),
        per_backend(&|b| opt_pct(b.efficiency_vs_ray_sets)),
        String::new(),
    ));
    rows.push((
        "peak memory of the phase".into(),
        per_backend(&|b| b.phase_peak_memory_bytes.map_or_else(|| "—".into(), mb)),
        String::new(),
    ));

    let w0 = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let wc = rows
        .iter()
        .flat_map(|r| r.1.iter().map(|c| c.chars().count()))
        .chain(names.iter().map(|n| n.len()))
        .max()
        .unwrap_or(0);
    let pad = |s: &str, w: usize| format!("{}{s}", " ".repeat(w.saturating_sub(s.chars().count())));
    let mut header = " ".repeat(w0);
    for n in &names {
        header.push_str("  ");
        header.push_str(&pad(n, wc));
    }
    if both {
        header.push_str("  ");
        header.push_str(&pad("embree/obvhs", 12));
    }
    writeln!(out, "{}", header.trim_end())?;
    for (label, cells, ratio) in &rows {
        let mut line = format!("{label}{}", " ".repeat(w0 - label.chars().count()));
        for c in cells {
            line.push_str("  ");
            line.push_str(&pad(c, wc));
        }
        if both {
            line.push_str("  ");
            line.push_str(&pad(ratio, 12));
        }
        writeln!(out, "{}", line.trim_end())?;
    }
    writeln!(out)?;
    if r.backends.iter().any(|b| b.backend == Backend::Obvhs) {
        writeln!(
            out,
            "* obvhs has no packet traversal: intersect8/occluded8 are the trait's per-lane loops."
        )?;
    }
    if both {
        writeln!(
            out,
            "embree/obvhs: ratio of speeds (rates Embree ÷ obvhs, times obvhs ÷ Embree)."
        )?;
    }
    writeln!(
        out,
        "Embree builds on its own threads (all cores); obvhs builds on one thread."
    )?;
    for b in &r.backends {
        let q = |k: QueryKind| b.queries.iter().find(|q| q.kind == k).map_or(0, |q| q.hits);
        writeln!(
            out,
            "{}: hits: primary {}, incoherent {}, shadow occluded {}; render rays: {} primary, {} reflection, {} refraction, {} shadow ({} threads)",
            format!("{:?}", b.backend).to_lowercase(),
            q(QueryKind::PrimarySingle),
            q(QueryKind::Incoherent),
            q(QueryKind::ShadowSingle),
            b.render.rays.primary,
            b.render.rays.reflection,
            b.render.rays.refraction,
            b.render.rays.shadow,
            b.render.threads,
        )?;
    }
    if let Some(p) = r.peak_memory_bytes {
        writeln!(out, "peak memory (VmHWM): {}", mb(p))?;
    }
    let m = &r.scene_memory;
    if let (Some(held), Some(peak)) = (m.held_bytes, m.peak_bytes) {
        writeln!(
            out,
            "scene and BVH: {} held ({:.0} bytes per triangle), {} at peak while loading and building ({:.0} per triangle)",
            mb(held),
            m.held_bytes_per_triangle.unwrap_or(0.0),
            mb(peak),
            m.peak_bytes_per_triangle.unwrap_or(0.0),
        )?;
    }
    let eff: Vec<String> = r
        .backends
        .iter()
        .map(|b| {
            format!(
                "{} ({})",
                opt_pct(b.efficiency),
                format!("{:?}", b.backend).to_lowercase()
            )
        })
        .collect();
    writeln!(out, "efficiency = {}", eff.join(", "))?;
    Ok(())
}

//! `raytree render`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::args::RenderArgs;
use super::frame::frame_orbited;
use super::{job, load_and_build, CliError};
use crate::film::{self, ExrMetadata, ExrOptions, Window};
use crate::render::{render_cached, CameraProjection};

pub(super) fn run(a: &RenderArgs) -> Result<(), CliError> {
    let total = Instant::now();
    let f = &a.frame;
    super::check_pixels(f.width, f.height)?;
    let mut scene_args = f.scene.clone();
    // A turntable's frame numbers choose the camera's angle; the scene stays posed at --time.
    let turntable = a.turntable;
    let orbit = |n: u32| turntable.map(|t| 360.0 * (n % t) as f32 / t as f32);
    if let (Some(n), None) = (a.frame_number, turntable) {
        scene_args.time = Some(n as f32 / a.fps);
    }
    let window = part_window(a)?;
    let numbers: Option<Vec<u32>> = match (a.frames, turntable, a.frame_number) {
        (Some(frames), _, _) => Some(frames.numbers().collect()),
        (None, Some(t), None) => Some((0..t).collect()),
        _ => None,
    };
    let Some(numbers) = numbers else {
        // `--frame F` fills a `#` pattern too, so a farm's task names its own frame.
        let named = |p: &Path| match a.frame_number {
            Some(n) => frame_path(p, n).unwrap_or_else(|| p.to_path_buf()),
            None => p.to_path_buf(),
        };
        let (output, preview) = (named(&a.output), a.preview.as_deref().map(named));
        // Fail on an unwritable output before spending time on loading and rendering.
        film::check_writable(&output)?;
        if let Some(p) = &preview {
            film::check_writable(p)?;
        }
        let loaded = load_and_build(&scene_args, a.quiet)?;
        let job = Job {
            files: job::part_digest(a, &loaded.scene.sources, &window)?,
            window,
            time: scene_args.time,
            orbit: a.frame_number.and_then(orbit),
        };
        return render_one(a, &loaded, &job, &output, preview.as_deref(), total);
    };
    // A sequence: the scene loaded once; an animation's frames posed and its BVH rebuilt per
    // frame, a turntable's only seen from elsewhere.
    let option = if a.frames.is_some() {
        "--frames"
    } else {
        "--turntable"
    };
    let output = |n: u32, p: &Path| {
        frame_path(p, n).ok_or_else(|| {
            CliError::Usage(format!(
                "{option}: {} needs a run of '#' for the frame number (e.g. shot.####.exr)",
                p.display()
            ))
        })
    };
    // Every frame's file is in one folder: one probe of it suffices; the other frames' names
    // are checked only for being folders (each probe creates and deletes a file).
    for (k, &n) in numbers.iter().enumerate() {
        for pattern in std::iter::once(&a.output).chain(&a.preview) {
            let path = output(n, pattern)?;
            if k == 0 || path.is_dir() {
                film::check_writable(&path)?;
            }
        }
    }
    let posed_at = scene_args.time;
    let time = |n: u32| match turntable {
        Some(_) => posed_at,
        None => Some(n as f32 / a.fps),
    };
    scene_args.time = time(numbers[0]);
    let mut loaded = load_and_build(&scene_args, a.quiet)?;
    // Only parts for `merge` carry a job id: a full frame pays no second read of its files.
    let files = job::part_digest(a, &loaded.scene.sources, &window)?;
    // The clips the load posed (a turntable poses nothing per frame).
    let clips = match turntable {
        Some(_) => None,
        None => loaded.animation.clone(),
    };
    for (k, &n) in numbers.iter().enumerate() {
        let start = Instant::now();
        if let (true, Some(index), Some(t)) = (k > 0, clips.as_deref(), time(n)) {
            let posing = Instant::now();
            loaded.scene.pose_clips(index, t);
            loaded.load_seconds = posing.elapsed().as_secs_f64();
            super::rebuild(&f.scene, &mut loaded)?;
        }
        let preview = match &a.preview {
            Some(p) => Some(output(n, p)?),
            None => None,
        };
        let job = Job {
            window: window.clone(),
            files,
            time: time(n),
            orbit: orbit(n),
        };
        render_one(
            a,
            &loaded,
            &job,
            &output(n, &a.output)?,
            preview.as_deref(),
            start,
        )?;
    }
    Ok(())
}

/// `path` with its last run of `#` replaced by `n`, zero-padded to the run's length; `None`
/// when the file name has no `#`.
fn frame_path(path: &Path, n: u32) -> Option<PathBuf> {
    let name = path.file_name()?.to_str()?;
    let end = name.rfind('#')? + 1;
    let start = name[..end].trim_end_matches('#').len();
    let digits = format!("{n:0width$}", width = end - start);
    Some(path.with_file_name(format!("{}{digits}{}", &name[..start], &name[end..])))
}

/// A crop or tile, and the header attribute (name, value) that records it.
type PartWindow = (Window, (&'static str, String));

/// Which part of which render a process makes.
pub(super) struct Job {
    /// The crop or tile, with the attribute naming it; `None`: the whole frame.
    pub window: Option<PartWindow>,
    /// [`job::files_digest`] of the inputs, for a crop or tile.
    pub files: Option<u64>,
    /// The animation time posed, if any.
    pub time: Option<f32>,
    /// A turntable frame's camera turn, degrees.
    pub orbit: Option<f32>,
}

impl Job {
    /// The one image `a` asks of `loaded` (its crop or tile, at the time it was posed), for
    /// a session that renders without the frame loop.
    pub(super) fn single(a: &RenderArgs, loaded: &super::Loaded) -> Result<Job, CliError> {
        let window = part_window(a)?;
        Ok(Job {
            files: job::part_digest(a, &loaded.scene.sources, &window)?,
            window,
            time: a.frame.scene.time,
            orbit: None,
        })
    }
}

/// A rendered image with what its EXR file says besides the pixels, ready to be written as
/// `raytree render` writes it.
pub struct Image {
    pub film: film::Film,
    /// The header attributes (camera, settings, ray counts, times).
    pub meta: ExrMetadata,
    /// The layers, pixel type and compression `--aovs`, `--half`, … chose.
    pub options: ExrOptions,
    /// The ray counts, threads and tracing time.
    pub stats: crate::render::RenderStats,
    /// The samples a pixel took.
    pub spp: u32,
    /// The render phase as users pay it (the film's allocation and set-up included).
    pub render_seconds: f64,
}

impl Image {
    /// Writes the EXR file as `raytree render` does.
    pub fn write_exr(&self, path: &Path) -> Result<(), CliError> {
        film::write_exr(&self.film, path, &self.options, &self.meta)?;
        Ok(())
    }

    /// Writes the sRGB preview PNG as `raytree render --preview` does.
    pub fn write_preview(&self, path: &Path) -> Result<(), CliError> {
        film::write_preview_png(&self.film, path)?;
        Ok(())
    }
}

/// The window `--crop` or `--tile` asks for, checked against the frame, with the header
/// attribute that records it.
fn part_window(a: &RenderArgs) -> Result<Option<PartWindow>, CliError> {
    let (w, h) = (a.frame.width, a.frame.height);
    if let Some(c) = a.crop {
        c.check_inside(w, h)
            .map_err(|e| CliError::Usage(format!("--crop: {e}")))?;
        return Ok(Some((c, ("raytreeCrop", c.to_string()))));
    }
    if let Some((i, n)) = a.tile {
        let t = Window::tile(w, h, i, n).map_err(|e| CliError::Usage(format!("--tile: {e}")))?;
        return Ok(Some((t, ("raytreeTile", format!("{i}/{n}")))));
    }
    Ok(None)
}

/// Renders and writes one image of `loaded` (posed and built) to `output` (and `preview`);
/// `total` is when its work began, for the summary.
fn render_one(
    a: &RenderArgs,
    loaded: &super::Loaded,
    job: &Job,
    output: &Path,
    preview: Option<&Path>,
    total: Instant,
) -> Result<(), CliError> {
    let f = &a.frame;
    let never = std::sync::atomic::AtomicBool::new(false);
    let image = render_image(a, loaded, job, !a.quiet, &never)?;
    let (stats, render_seconds) = (&image.stats, image.render_seconds);
    let r = &stats.rays;
    let writing = Instant::now();
    image.write_exr(output)?;
    let write_seconds = writing.elapsed().as_secs_f64();
    if let Some(p) = preview {
        image.write_preview(p)?;
    }
    if a.json {
        let size = |p: &std::path::Path| std::fs::metadata(p).map(|m| m.len()).ok();
        let summary = serde_json::json!({
            "scene": loaded.name,
            "triangles": loaded.scene.rendered_triangle_count(),
            "backend": loaded.accel.backend_text(),
            "bvh": {
                "quality": format!("{:?}", loaded.build_options.quality).to_lowercase(),
                "robust": loaded.build_options.robust,
                "compact": loaded.build_options.compact,
            },
            "width": f.width,
            "height": f.height,
            "spp": image.spp,
            "threads": stats.threads,
            "seconds": {
                "load": loaded.load_seconds,
                "bvh": loaded.build_seconds,
                "render": render_seconds,
                "trace": stats.seconds,
                "write": write_seconds,
                "total": total.elapsed().as_secs_f64(),
            },
            "rays": {
                "primary": r.primary,
                "reflection": r.reflection,
                "refraction": r.refraction,
                "shadow": r.shadow,
            },
            "output": { "path": output, "bytes": size(output) },
            "preview": preview.map(|p| serde_json::json!({ "path": p, "bytes": size(p) })),
        });
        super::print_report(true, &summary, |_, _| Ok(()))?;
    }
    if !a.quiet {
        let mrays = r.total() as f64 / stats.seconds.max(1e-9) / 1e6;
        eprintln!(
            "{}: {} triangles, load {:.3} s, BVH ({}) {:.3} s, render {}×{} at {} spp {:.3} s, write {:.3} s, total {:.3} s → {}{}",
            loaded.name,
            loaded.scene.rendered_triangle_count(),
            loaded.load_seconds,
            loaded.accel.backend_text(),
            loaded.build_seconds,
            f.width,
            f.height,
            image.spp,
            render_seconds,
            write_seconds,
            total.elapsed().as_secs_f64(),
            output.display(),
            preview
                .map(|p| format!(" + {}", p.display()))
                .unwrap_or_default(),
        );
        eprintln!(
            "rays: {} primary, {} reflection, {} refraction, {} shadow ({:.1} Mrays/s on {} threads)",
            r.primary, r.reflection, r.refraction, r.shadow, mrays, stats.threads
        );
    }
    Ok(())
}

/// Renders the image `job` asks of `loaded` (posed and built) with its EXR header, as
/// `raytree render` writes it; `progress` prints the camera and lights chosen.
pub(super) fn render_image(
    a: &RenderArgs,
    loaded: &super::Loaded,
    job: &Job,
    progress: bool,
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<Image, CliError> {
    let f = &a.frame;
    let aovs = a.aovs.unwrap_or_default();
    let mut fr = frame_orbited(f, loaded, progress, job.orbit)?;
    fr.settings.coverage = aovs.crypto;
    fr.settings.crop = job.window.as_ref().map(|(w, _)| *w);
    // The render phase as users pay it: the film's allocation and the set-up included (the
    // tracing alone is `stats.seconds`, the base of the rays per second).
    let rendering = Instant::now();
    let (film, stats) = with_accel!(&loaded.accel, |accel| render_cached(
        &loaded.scene,
        accel,
        &fr.camera,
        &fr.lights,
        &fr.settings,
        cancel,
        &loaded.cache,
    ))?;
    let render_seconds = rendering.elapsed().as_secs_f64();
    let t = &fr.settings.trace;
    let r = &stats.rays;
    // What traced the rays, to the kernel family: parts must agree on it to the last bit.
    let engine = match loaded.accel.embree_device() {
        Some(d) => format!(
            "{} {} kernels",
            loaded.accel.backend_text(),
            d.kernels().name()
        ),
        None => loaded.accel.backend_text(),
    };
    let camera = &fr.camera;
    let meta = ExrMetadata {
        camera_position: Some(camera.eye),
        world_to_camera: Some(camera.world_to_camera()),
        fov_degrees: match camera.projection {
            CameraProjection::Perspective { .. } => Some(camera.fov_degrees()),
            CameraProjection::Orthographic { .. } => None,
        },
        render_time_seconds: Some(stats.seconds as f32),
        crypto_names: aovs
            .crypto
            .then(|| crypto_names(&loaded.scene, &loaded.name)),
        extra: [
            ("raytreeScene".into(), loaded.name.clone()),
            ("raytreeBackend".into(), loaded.accel.backend_text()),
        ]
        .into_iter()
        // `raytreeEmbree` (the linked version) only when Embree traced the image.
        .chain(
            loaded
                .accel
                .embree_device()
                .map(|d| ("raytreeEmbree".into(), d.version())),
        )
        .chain([
            ("raytreeThreads".into(), stats.threads.to_string()),
            ("raytreeSpp".into(), fr.settings.spp.to_string()),
            (
                "raytreeFilter".into(),
                match fr.settings.filter {
                    crate::render::pixel_filter::PixelFilter::Box => "box".to_string(),
                    crate::render::pixel_filter::PixelFilter::BlackmanHarris => {
                        format!("blackman-harris {}", fr.settings.filter_width)
                    }
                },
            ),
            ("raytreeMaxDepth".into(), t.max_depth.to_string()),
            ("raytreeCutoff".into(), t.cutoff.to_string()),
            ("raytreeFresnel".into(), t.fresnel.to_string()),
            (
                "raytreeShadows".into(),
                format!("{:?}", t.shadows).to_lowercase(),
            ),
            ("raytreeAmbient".into(), vec3_text(t.ambient)),
            ("raytreeBackground".into(), vec3_text(t.background)),
            (
                "raytreeAttenuation".into(),
                format!(
                    "{},{},{}",
                    t.edge_attenuation.a0, t.edge_attenuation.a1, t.edge_attenuation.a2
                ),
            ),
            ("raytreeLights".into(), fr.lights.len().to_string()),
            ("raytreePrimaryRays".into(), r.primary.to_string()),
            ("raytreeReflectionRays".into(), r.reflection.to_string()),
            ("raytreeRefractionRays".into(), r.refraction.to_string()),
            ("raytreeShadowRays".into(), r.shadow.to_string()),
            (
                "raytreeLoadSeconds".into(),
                format!("{:.6}", loaded.load_seconds),
            ),
            (
                "raytreeBuildSeconds".into(),
                format!("{:.6}", loaded.build_seconds),
            ),
            (film::merge::KERNELS_ATTRIBUTE.into(), engine.clone()),
        ])
        // A crop or tile: which, and the job it is part of.
        .chain(job.window.as_ref().zip(job.files).into_iter().flat_map(
            |((_, (name, value)), files)| {
                let pose = (loaded.animation.as_deref(), job.time);
                [
                    (name.to_string(), value.clone()),
                    (
                        film::merge::JOB_ATTRIBUTE.into(),
                        job::job_id(a, pose, job.orbit, files, &engine),
                    ),
                ]
            },
        ))
        .collect(),
    };
    let options = ExrOptions {
        half: a.half,
        float_aovs: a.float_aovs,
        compression: a.compression.into(),
        aovs,
        multipart: a.multipart,
    };
    Ok(Image {
        film,
        meta,
        options,
        stats,
        spp: fr.settings.spp,
        render_seconds,
    })
}

/// The names Cryptomatte shows for the scene's ids: objects by node name (else mesh name, else
/// `object N`), materials by name (the default material `default`), assets by glTF root node
/// (one asset per file for OBJ).
fn crypto_names(scene: &crate::scene::Scene, file: &str) -> film::cryptomatte::CryptoNames {
    use film::cryptomatte::unique_names;
    let objects: Vec<String> = scene
        .instances
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            if !inst.name.is_empty() {
                inst.name.clone()
            } else {
                scene
                    .meshes
                    .get(inst.mesh)
                    .map(|m| m.name.clone())
                    .filter(|n| !n.is_empty())
                    .unwrap_or_else(|| format!("object {}", i + 1))
            }
        })
        .collect();
    let mut materials: Vec<String> = scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| {
            if m.name.is_empty() {
                format!("material {}", i + 1)
            } else {
                m.name.clone()
            }
        })
        .collect();
    materials.push("default".into());
    // Assets: the file's root nodes (glTF), else the file itself.
    let file_name = std::path::Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned());
    let (assets, object_assets) = if scene.assets.is_empty() {
        (vec![file_name], vec![0; objects.len()])
    } else {
        let assets = unique_names(&scene.assets);
        let of = scene
            .instances
            .iter()
            .map(|inst| inst.asset.min(assets.len() - 1))
            .collect();
        (assets, of)
    };
    film::cryptomatte::CryptoNames {
        object_assets,
        objects: unique_names(&objects),
        materials: unique_names(&materials),
        assets,
    }
}

fn vec3_text(v: glam::Vec3) -> String {
    format!("{},{},{}", v.x, v.y, v.z)
}

//! `raytree render`.

use std::time::Instant;

use super::args::RenderArgs;
use super::{load_and_build, CliError};
use crate::film::{self, ExrMetadata, ExrOptions, MAX_PIXELS};
use crate::render::{render, CameraProjection, RenderCamera, RenderSettings};

pub(super) fn run(a: &RenderArgs) -> Result<(), CliError> {
    let total = Instant::now();
    let pixels = a.width as u64 * a.height as u64;
    if pixels > MAX_PIXELS {
        return Err(CliError::Usage(format!(
            "{}×{} is {pixels} pixels; at most {MAX_PIXELS} are supported",
            a.width, a.height
        )));
    }
    // Fail on an unwritable output before spending time on loading and rendering.
    film::check_writable(&a.output)?;
    if let Some(p) = &a.preview {
        film::check_writable(p)?;
    }
    let loaded = load_and_build(a.scene.scene.as_deref(), a.scene.build_options(), a.quiet)?;
    let camera = RenderCamera::resolve(
        &loaded.scene.cameras,
        &loaded.scene.bounds(),
        a.width as f32 / a.height as f32,
        &a.camera.overrides(),
    )?;
    let settings = RenderSettings {
        width: a.width,
        height: a.height,
        threads: a.threads as usize,
        packets: !a.no_packets,
        progress: !a.quiet,
    };
    let (film, stats) = render(&loaded.scene, &loaded.accel, &camera, &settings)?;
    let meta = ExrMetadata {
        camera_position: Some(camera.eye),
        world_to_camera: Some(camera.world_to_camera()),
        fov_degrees: match camera.projection {
            CameraProjection::Perspective { .. } => Some(camera.fov_degrees()),
            CameraProjection::Orthographic { .. } => None,
        },
        render_time_seconds: Some(stats.seconds as f32),
        extra: vec![
            ("raytreeScene".into(), loaded.name.clone()),
            ("raytreeEmbree".into(), loaded.accel.device().version()),
            ("raytreeThreads".into(), stats.threads.to_string()),
            ("raytreePrimaryRays".into(), stats.primary_rays.to_string()),
            (
                "raytreeLoadSeconds".into(),
                format!("{:.6}", loaded.load_seconds),
            ),
            (
                "raytreeBuildSeconds".into(),
                format!("{:.6}", loaded.build_seconds),
            ),
        ],
    };
    let options = ExrOptions {
        half: a.half,
        compression: a.compression.into(),
    };
    film::write_exr(&film, &a.output, &options, &meta)?;
    if let Some(p) = &a.preview {
        film::write_preview_png(&film, p)?;
    }
    if !a.quiet {
        let mrays = stats.primary_rays as f64 / stats.seconds.max(1e-9) / 1e6;
        eprintln!(
            "{}: {} triangles, load {:.3} s, BVH {:.3} s, render {}×{} {:.3} s ({mrays:.1} Mrays/s, {} threads), total {:.3} s → {}{}",
            loaded.name,
            loaded.scene.rendered_triangle_count(),
            loaded.load_seconds,
            loaded.build_seconds,
            a.width,
            a.height,
            stats.seconds,
            stats.threads,
            total.elapsed().as_secs_f64(),
            a.output.display(),
            a.preview
                .as_ref()
                .map(|p| format!(" + {}", p.display()))
                .unwrap_or_default(),
        );
    }
    Ok(())
}

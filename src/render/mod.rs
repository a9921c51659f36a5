//! The renderer: camera rays over tiles in parallel, the nearest hit of each, and its shading.
//!
//! Shading is for now a headlight (base colour × |N·V|), enough to see meshes; the Whitted ray
//! tree replaces it. Tiles are rendered on a rayon pool whose threads all set flush-to-zero
//! (Embree asks for it); each thread fills its own tile buffer, merged into the film at the end.

pub mod camera;
pub mod surface;

use std::time::Instant;

use rayon::prelude::*;

use crate::accel::embree::enable_flush_to_zero;
use crate::accel::{Accelerator, Hit, Ray};
use crate::film::{Film, FilmError, FilmTile, PixelAccumulator, PixelSample, Tile};
pub use camera::{CameraError, CameraOverrides, CameraProjection, RenderCamera};
use surface::PreparedScene;

/// Why a render could not run.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The film could not be allocated (bad size).
    #[error(transparent)]
    Film(#[from] FilmError),
    /// The thread pool could not start.
    #[error("cannot start {threads} render threads: {message}")]
    Threads { threads: usize, message: String },
}

/// Settings of a render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Worker threads; 0 uses one per core.
    pub threads: usize,
    /// Trace primary rays in 8-wide packets (4×2 pixels) rather than one by one.
    pub packets: bool,
    /// Show a progress bar on stderr (drawn only when stderr is a terminal).
    pub progress: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 1280,
            height: 720,
            threads: 0,
            packets: true,
            progress: false,
        }
    }
}

/// What a render measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct RenderStats {
    /// Wall time of tracing and shading, seconds.
    pub seconds: f64,
    /// Primary (camera) rays traced.
    pub primary_rays: u64,
    /// Threads used.
    pub threads: usize,
}

/// Edge length of a render tile; 32×32 keeps a tile's rays coherent and gives a 1280×720
/// image 920 tiles to balance over the threads.
pub const TILE_SIZE: u32 = 32;

/// Renders `scene` (already built into `accel`) as seen by `camera`.
pub fn render<A: Accelerator>(
    scene: &crate::scene::Scene,
    accel: &A,
    camera: &RenderCamera,
    settings: &RenderSettings,
) -> Result<(Film, RenderStats), RenderError> {
    let mut film = Film::new(settings.width, settings.height)?;
    let prepared = PreparedScene::new(scene);
    let tiles = film.tiles(TILE_SIZE);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .start_handler(|_| enable_flush_to_zero())
        .build()
        .map_err(|e| RenderError::Threads {
            threads: settings.threads,
            message: e.to_string(),
        })?;
    let bar = if settings.progress {
        indicatif::ProgressBar::new(tiles.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let start = Instant::now();
    let tracer = Tracer {
        prepared: &prepared,
        accel,
        camera,
        width: settings.width,
        height: settings.height,
    };
    let buffers: Vec<FilmTile> = pool.install(|| {
        tiles
            .par_iter()
            .map(|tile| {
                let buffer = if settings.packets {
                    tracer.tile_packets(*tile)
                } else {
                    tracer.tile_single(*tile)
                };
                bar.inc(1);
                buffer
            })
            .collect()
    });
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    for b in &buffers {
        film.write_tile(b)?;
    }
    Ok((
        film,
        RenderStats {
            seconds,
            primary_rays: film_pixels(settings),
            threads: pool.current_num_threads(),
        },
    ))
}

fn film_pixels(s: &RenderSettings) -> u64 {
    s.width as u64 * s.height as u64
}

struct Tracer<'a, A> {
    prepared: &'a PreparedScene<'a>,
    accel: &'a A,
    camera: &'a RenderCamera,
    width: u32,
    height: u32,
}

impl<A: Accelerator> Tracer<'_, A> {
    fn primary(&self, x: u32, y: u32) -> Ray {
        self.camera
            .ray(x as f32 + 0.5, y as f32 + 0.5, self.width, self.height)
    }

    fn tile_single(&self, tile: Tile) -> FilmTile {
        FilmTile::from_fn(tile, |x, y| {
            let ray = self.primary(x, y);
            let hit = self.accel.intersect(&ray);
            self.shade(&ray, hit.as_ref())
        })
    }

    /// The tile in blocks of 4×2 pixels, each block one 8-wide packet query.
    fn tile_packets(&self, tile: Tile) -> FilmTile {
        let mut buffer = FilmTile::new(tile);
        let mut rays = [self.primary(tile.x0, tile.y0); 8];
        let mut hits = [None; 8];
        for by in (tile.y0..tile.y0 + tile.height).step_by(2) {
            for bx in (tile.x0..tile.x0 + tile.width).step_by(4) {
                let mut active = 0u8;
                for lane in 0..8u32 {
                    let (x, y) = (bx + lane % 4, by + lane / 4);
                    if tile.contains(x, y) {
                        rays[lane as usize] = self.primary(x, y);
                        active |= 1 << lane;
                    }
                }
                self.accel.intersect8(&rays, active, &mut hits);
                for lane in 0..8u32 {
                    if active & (1 << lane) == 0 {
                        continue;
                    }
                    let (x, y) = (bx + lane % 4, by + lane / 4);
                    let sample = self.shade(&rays[lane as usize], hits[lane as usize].as_ref());
                    if let Some(px) = buffer.get_mut(x, y) {
                        *px = sample;
                    }
                }
            }
        }
        buffer
    }

    /// Headlight shading: base colour × |N·V|, N facing the viewer.
    fn shade(&self, ray: &Ray, hit: Option<&Hit>) -> PixelSample {
        let mut acc = PixelAccumulator::new();
        match hit.and_then(|h| Some((h, self.prepared.surface(ray, h)?))) {
            Some((h, s)) => {
                let view = -ray.dir;
                let n = if s.shading_normal.dot(view) < 0.0 {
                    -s.shading_normal
                } else {
                    s.shading_normal
                };
                let c = s.material.base_color() * n.dot(view).max(0.0);
                let depth = h.t * ray.dir.dot(self.camera.forward);
                acc.add_hit(c.to_array(), depth, n.to_array());
            }
            None => acc.add_miss([0.0; 3]),
        }
        acc.finish()
    }
}

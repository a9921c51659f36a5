//! The film: the pixels the renderer fills, and their output as OpenEXR and PNG.
//!
//! A [`Film`] holds eight values per pixel of a `width × height` image (one [`PixelSample`]
//! each), the pixels in one row-major buffer with pixel (0, 0) at the top left (the same
//! orientation as OpenEXR scan lines and PNG rows). "The nearest hit" is the hit nearest to the
//! camera among the camera rays of the pixel's samples; [`PixelAccumulator`] implements these
//! rules.
//!
//! | value         | type       | contents                                                  |
//! |---------------|------------|-----------------------------------------------------------|
//! | `color`       | `[f32; 3]` | scene-linear RGB (Rec.709/sRGB primaries), the average over the pixel's samples |
//! | `alpha`       | `f32`      | fraction of the pixel's samples that hit geometry, in `[0, 1]` |
//! | `depth`       | `f32`      | camera-space depth of the nearest hit: its distance along the camera's viewing axis (not along the ray). `+∞` where no sample hit anything |
//! | `normal`      | `[f32; 3]` | world-space shading normal of the nearest hit; `[0, 0, 0]` where nothing was hit |
//! | `albedo`      | `[f32; 3]` | diffuse reflectance (kd × texture) of the surface each sample's camera ray hit first, averaged over *all* the pixel's samples with misses counting as 0 — so it has the same coverage as `color` (what denoisers expect) |
//! | `object_id`   | `u32`      | id of the object of the nearest hit: 0 = no hit, otherwise the id the renderer gives (instance index + 1) |
//! | `material_id` | `u32`      | id of the material of the nearest hit: 0 = no hit, otherwise the id the renderer gives |
//! | `tree_depth`  | `u32`      | deepest level of the Whitted ray tree reached over the pixel's samples: 0 = only the camera ray's node (and for misses), 1 = a reflection/refraction ray was shaded, ... |
//!
//! A pixel's values lie together (56 bytes, [`FILM_BYTES_PER_PIXEL`], which is what bounds
//! [`MAX_PIXELS`]): the renderer writes a pixel as one contiguous store, and a packet's pixels
//! as a few neighbouring cache lines. (Eight separate buffers made each pixel a write into
//! eight distant lines, which cost the bunny at 1080p 14 % of its render time, `raytree
//! bench`.) The accessors [`Film::color`] and the like copy one value out of every pixel.
//!
//! # Filling a film from many threads
//!
//! [`Film::rows_mut`] lends the film out as bands of rows, each borrowing a disjoint slice of
//! the pixels ([`FilmRows`]): each thread writes its band's pixels in place. This is what the
//! renderer does — no copies, no merge, no locking.
//!
//! When work is not split by rows, split the film into [`Tile`]s with [`Film::tiles`], let each worker render a tile into its
//! own [`FilmTile`] buffer (no sharing, so no locking per pixel), and merge the finished
//! buffers with [`Film::write_tile`] on one thread — the merge is a few row copies per tile:
//!
//! ```
//! use raytree::film::{Film, FilmTile, PixelSample};
//!
//! let mut film = Film::new(64, 48)?;
//! let tiles = film.tiles(16);
//! let (sender, receiver) = std::sync::mpsc::channel();
//! std::thread::scope(|scope| {
//!     for chunk in tiles.chunks(tiles.len().div_ceil(2)) {
//!         let sender = sender.clone();
//!         scope.spawn(move || {
//!             for tile in chunk {
//!                 let buffer = FilmTile::from_fn(*tile, |x, y| PixelSample {
//!                     color: [x as f32, y as f32, 0.0],
//!                     object_id: x + 1,
//!                     ..PixelSample::EMPTY
//!                 });
//!                 // The receiver outlives the scope, so sending cannot fail.
//!                 let _ = sender.send(buffer);
//!             }
//!         });
//!     }
//! });
//! drop(sender);
//! for buffer in receiver {
//!     film.write_tile(&buffer)?;
//! }
//! assert_eq!(film.pixel(63, 47).color, [63.0, 47.0, 0.0]);
//! assert_eq!(film.object_id()[film.pixel_count() - 1], 64);
//! # Ok::<(), raytree::film::FilmError>(())
//! ```
//!
//! # Output
//!
//! [`write_exr`] writes the values as channels `R G B A Z N.X N.Y N.Z albedo.R albedo.G
//! albedo.B objectId materialId treeDepth` of a single-part OpenEXR; [`write_preview_png`]
//! writes an 8-bit sRGB preview of the colour. Both write atomically (see [`write_atomic`]);
//! call [`check_writable`] before a long render so a bad output path fails in milliseconds, not
//! after the render.

mod atomic;
mod channels;
pub mod cryptomatte;
mod deflate;
mod error;
mod exr;
mod exr_zip;
pub mod merge;
mod preview;
mod rows;
mod window;

pub use self::atomic::{check_writable, write_atomic};
pub use self::error::FilmError;
pub use self::exr::{write_exr, Aovs, ExrCompression, ExrMetadata, ExrOptions, SOFTWARE};
pub use self::preview::{linear_to_srgb, linear_to_srgb8, write_preview_png};
pub use self::rows::FilmRows;
pub use self::window::{Window, WindowError};

/// Largest accepted width or height, in pixels.
pub const MAX_DIMENSION: u32 = 65_536;

/// Memory the film takes per pixel, in bytes (one [`PixelSample`]): colour, normal and albedo
/// 12 each; alpha, depth, object id, material id and tree depth 4 each.
pub const FILM_BYTES_PER_PIXEL: u64 = 56;

/// Largest accepted pixel count: 3 × 2^26 ≈ 201 M pixels (e.g. 16384 × 12288 or 65536 × 3072),
/// so that the film stays under 12 GiB (10.5 GiB at [`FILM_BYTES_PER_PIXEL`]).
/// Writing the EXR and rendering need memory on top of that (channel copies, tile buffers).
pub const MAX_PIXELS: u64 = 3 << 26;

/// What one pixel of the film holds; see the [module documentation](self) for the meaning of
/// each field.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct PixelSample {
    /// Scene-linear RGB.
    pub color: [f32; 3],
    /// Fraction of the pixel's samples that hit geometry.
    pub alpha: f32,
    /// Camera-space depth of the nearest hit; `f32::INFINITY` for a miss.
    pub depth: f32,
    /// World-space shading normal of the nearest hit; zero for a miss.
    pub normal: [f32; 3],
    /// Diffuse reflectance, averaged over all samples (misses count as 0); zero for a miss.
    pub albedo: [f32; 3],
    /// Object id of the nearest hit as the renderer gives it; 0 for a miss.
    pub object_id: u32,
    /// Material id of the nearest hit as the renderer gives it; 0 for a miss.
    pub material_id: u32,
    /// Deepest ray-tree level reached over the samples; 0 for a miss.
    pub tree_depth: u32,
}

impl PixelSample {
    /// A pixel where nothing was hit and nothing was seen: black, transparent, infinitely far,
    /// no normal, zero albedo, ids and tree depth 0. Every film and tile buffer starts out
    /// filled with it.
    pub const EMPTY: PixelSample = PixelSample {
        color: [0.0; 3],
        alpha: 0.0,
        depth: f32::INFINITY,
        normal: [0.0; 3],
        albedo: [0.0; 3],
        object_id: 0,
        material_id: 0,
        tree_depth: 0,
    };
}

impl Default for PixelSample {
    fn default() -> Self {
        PixelSample::EMPTY
    }
}

/// One sample whose camera ray hit geometry, as the renderer hands it to
/// [`PixelAccumulator::add_hit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HitSample {
    /// Scene-linear RGB the sample sees (the whole ray tree's contribution).
    pub color: [f32; 3],
    /// Camera-space depth of the camera ray's hit (distance along the viewing axis).
    pub depth: f32,
    /// World-space shading normal at the camera ray's hit.
    pub normal: [f32; 3],
    /// Diffuse reflectance (kd × texture) at the camera ray's hit.
    pub albedo: [f32; 3],
    /// Id of the hit object; 0 is reserved for "no hit", so the renderer passes
    /// instance index + 1.
    pub object_id: u32,
    /// Id of the hit material; 0 is reserved for "no hit", so the renderer passes a value
    /// ≥ 1 (e.g. material index + 1).
    pub material_id: u32,
    /// Deepest level of the sample's Whitted ray tree that was traced: 0 if only the camera
    /// ray's node was shaded, 1 if a reflection or refraction ray from it was, and so on.
    pub tree_depth: u32,
}

/// Distinct (object, material) pairs a pixel's samples hit that [`Coverage`] keeps; a pixel
/// whose samples hit more keeps the first ones met (the rest of its coverage is not matted).
pub const COVERAGE_PAIRS: usize = 4;

/// Which (object id, material id) pairs a pixel's camera samples hit and what fraction of the
/// samples each took, for Cryptomatte (the same box filter as the beauty: the fractions sum
/// to alpha). Object id 0 marks an empty slot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coverage {
    /// (object id, material id) per slot.
    pub ids: [(u32, u32); COVERAGE_PAIRS],
    /// Fraction of the pixel's samples per slot.
    pub weights: [f32; COVERAGE_PAIRS],
}

impl Coverage {
    /// The coverage of a pixel of one sample, `pixel`: its hit's ids, weight 1 (none for a
    /// miss).
    pub fn of_single_sample(pixel: &PixelSample) -> Coverage {
        let mut c = Coverage::default();
        if pixel.object_id != 0 {
            c.ids[0] = (pixel.object_id, pixel.material_id);
            c.weights[0] = pixel.alpha;
        }
        c
    }
}

/// Combines a pixel's individual samples into the [`PixelSample`] the film stores, following
/// the film's conventions:
///
/// - colour is the mean over all samples (misses contribute whatever colour the renderer gives
///   them, e.g. black or the background);
/// - albedo is the mean over all samples, misses contributing 0;
/// - alpha is the fraction of hits;
/// - depth, normal, object id and material id come from the nearest hit (smallest depth; the
///   first one added among equally near hits; hits with a NaN depth never count as nearest);
/// - tree depth is the maximum over all samples, misses contributing 0.
#[derive(Debug, Clone, Copy)]
pub struct PixelAccumulator {
    // f64 so that summing thousands of samples does not lose the small ones.
    color_sum: [f64; 3],
    albedo_sum: [f64; 3],
    samples: u32,
    hits: u32,
    nearest_depth: f32,
    nearest_normal: [f32; 3],
    nearest_object_id: u32,
    nearest_material_id: u32,
    max_tree_depth: u32,
    /// (object, material) pairs hit and how many samples each.
    pairs: [(u32, u32); COVERAGE_PAIRS],
    pair_counts: [u32; COVERAGE_PAIRS],
}

impl Default for PixelAccumulator {
    fn default() -> Self {
        PixelAccumulator {
            color_sum: [0.0; 3],
            albedo_sum: [0.0; 3],
            samples: 0,
            hits: 0,
            nearest_depth: f32::INFINITY,
            nearest_normal: [0.0; 3],
            nearest_object_id: 0,
            nearest_material_id: 0,
            max_tree_depth: 0,
            pairs: [(0, 0); COVERAGE_PAIRS],
            pair_counts: [0; COVERAGE_PAIRS],
        }
    }
}

impl PixelAccumulator {
    /// An accumulator that has seen no samples.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a sample whose camera ray hit geometry.
    pub fn add_hit(&mut self, hit: &HitSample) {
        self.add_color(hit.color);
        if hit.object_id != 0 {
            let pair = (hit.object_id, hit.material_id);
            if let Some(i) =
                (0..COVERAGE_PAIRS).find(|&i| self.pairs[i] == pair || self.pair_counts[i] == 0)
            {
                self.pairs[i] = pair;
                self.pair_counts[i] += 1;
            }
        }
        for (sum, a) in self.albedo_sum.iter_mut().zip(hit.albedo) {
            *sum += f64::from(a);
        }
        self.hits += 1;
        self.max_tree_depth = self.max_tree_depth.max(hit.tree_depth);
        // `<` keeps the first of equally near hits, and ignores NaN depths.
        if hit.depth < self.nearest_depth {
            self.nearest_depth = hit.depth;
            self.nearest_normal = hit.normal;
            self.nearest_object_id = hit.object_id;
            self.nearest_material_id = hit.material_id;
        }
    }

    /// Adds a sample whose camera ray escaped the scene; `color` is what the renderer shows
    /// there (black, or a background/environment colour).
    pub fn add_miss(&mut self, color: [f32; 3]) {
        self.add_color(color);
    }

    fn add_color(&mut self, color: [f32; 3]) {
        for (sum, c) in self.color_sum.iter_mut().zip(color) {
            *sum += f64::from(c);
        }
        self.samples += 1;
    }

    /// The pixel's coverage: each pair's share of all its samples.
    pub fn coverage(&self) -> Coverage {
        let n = self.samples.max(1) as f32;
        let mut c = Coverage::default();
        for i in 0..COVERAGE_PAIRS {
            if self.pair_counts[i] > 0 {
                c.ids[i] = self.pairs[i];
                c.weights[i] = self.pair_counts[i] as f32 / n;
            }
        }
        c
    }

    /// The pixel value; [`PixelSample::EMPTY`] if no samples were added.
    pub fn finish(&self) -> PixelSample {
        if self.samples == 0 {
            return PixelSample::EMPTY;
        }
        let n = f64::from(self.samples);
        PixelSample {
            color: self.color_sum.map(|sum| (sum / n) as f32),
            alpha: (f64::from(self.hits) / n) as f32,
            depth: self.nearest_depth,
            normal: self.nearest_normal,
            albedo: self.albedo_sum.map(|sum| (sum / n) as f32),
            object_id: self.nearest_object_id,
            material_id: self.nearest_material_id,
            tree_depth: self.max_tree_depth,
        }
    }
}

impl PixelSample {
    /// The pixel of exactly one sample, a hit: what [`PixelAccumulator`] gives for it alone,
    /// without the accumulator (the renderer's path at one sample per pixel).
    #[inline]
    pub fn of_hit(hit: &HitSample) -> PixelSample {
        // As in the accumulator, only a depth below +∞ is a nearest hit (never a NaN).
        if hit.depth.is_nan() || hit.depth == f32::INFINITY {
            return PixelSample {
                color: hit.color,
                alpha: 1.0,
                albedo: hit.albedo,
                tree_depth: hit.tree_depth,
                ..PixelSample::EMPTY
            };
        }
        PixelSample {
            color: hit.color,
            alpha: 1.0,
            depth: hit.depth,
            normal: hit.normal,
            albedo: hit.albedo,
            object_id: hit.object_id,
            material_id: hit.material_id,
            tree_depth: hit.tree_depth,
        }
    }

    /// The pixel of exactly one sample, a miss showing `color`.
    #[inline]
    pub fn of_miss(color: [f32; 3]) -> PixelSample {
        PixelSample {
            color,
            ..PixelSample::EMPTY
        }
    }
}

/// A rectangle of film pixels: columns `x0 .. x0 + width`, rows `y0 .. y0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tile {
    /// Leftmost column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Tile {
    /// Number of pixels in the tile.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Whether film pixel (`x`, `y`) lies in the tile.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        // Subtractions instead of `x0 + width` so that no sum can overflow.
        x >= self.x0 && x - self.x0 < self.width && y >= self.y0 && y - self.y0 < self.height
    }
}

/// A per-thread buffer for one [`Tile`]: the renderer fills it without touching the shared
/// [`Film`], then merges it with [`Film::write_tile`].
#[derive(Debug, Clone, PartialEq)]
pub struct FilmTile {
    tile: Tile,
    // Row-major within the tile.
    pixels: Vec<PixelSample>,
}

impl FilmTile {
    /// A buffer for `tile` with every pixel [`PixelSample::EMPTY`].
    pub fn new(tile: Tile) -> FilmTile {
        FilmTile {
            tile,
            pixels: vec![PixelSample::EMPTY; tile.pixel_count()],
        }
    }

    /// A buffer for `tile` with pixel (`x`, `y`) set to `shade(x, y)`; coordinates are film
    /// coordinates, visited row by row.
    pub fn from_fn(tile: Tile, mut shade: impl FnMut(u32, u32) -> PixelSample) -> FilmTile {
        let mut buffer = FilmTile::new(tile);
        for (x, y, pixel) in buffer.pixels_mut() {
            *pixel = shade(x, y);
        }
        buffer
    }

    /// The tile this buffer covers.
    pub fn tile(&self) -> Tile {
        self.tile
    }

    /// Every pixel with its film coordinates (`x`, `y`), row by row, for filling in place.
    pub fn pixels_mut(&mut self) -> impl Iterator<Item = (u32, u32, &mut PixelSample)> + '_ {
        let Tile {
            x0,
            y0,
            width,
            height: _,
        } = self.tile;
        // `width.max(1)` only guards the division; a zero-width tile has no pixels anyway.
        let w = width.max(1) as usize;
        self.pixels.iter_mut().enumerate().map(move |(i, pixel)| {
            // In range: i < width * height and both fit u32.
            let (dx, dy) = ((i % w) as u32, (i / w) as u32);
            (x0 + dx, y0 + dy, pixel)
        })
    }

    /// The pixel at film coordinates (`x`, `y`), or `None` outside the tile.
    pub fn get(&self, x: u32, y: u32) -> Option<&PixelSample> {
        self.index(x, y).map(|i| &self.pixels[i])
    }

    /// The pixel at film coordinates (`x`, `y`) for writing, or `None` outside the tile.
    pub fn get_mut(&mut self, x: u32, y: u32) -> Option<&mut PixelSample> {
        self.index(x, y).map(|i| &mut self.pixels[i])
    }

    fn index(&self, x: u32, y: u32) -> Option<usize> {
        self.tile.contains(x, y).then(|| {
            (y - self.tile.y0) as usize * self.tile.width as usize + (x - self.tile.x0) as usize
        })
    }
}

/// The pixels of a rendered image; see the [module documentation](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Film {
    /// Size of the data window (the pixels held).
    width: u32,
    height: u32,
    /// Where the data window lies in the full frame (OpenEXR's display window), and its size:
    /// `(0, 0)` and `(width, height)` unless the film holds a crop or tile of the frame.
    origin: (u32, u32),
    display: (u32, u32),
    /// Row-major from the top left.
    pixels: Vec<PixelSample>,
    /// Per pixel, the (object, material) pairs its samples hit (empty unless
    /// [`Film::keep_coverage`] asked for it; one sample a pixel needs none: its ids say it).
    coverage: Vec<Coverage>,
}

impl Film {
    /// A `width × height` film with every pixel [`PixelSample::EMPTY`].
    ///
    /// Fails with [`FilmError::InvalidSize`] for a zero dimension, a dimension above
    /// [`MAX_DIMENSION`] or more than [`MAX_PIXELS`] pixels — checked before anything is
    /// allocated — and with [`FilmError::OutOfMemory`] if the pixels cannot be allocated.
    pub fn new(width: u32, height: u32) -> Result<Film, FilmError> {
        let invalid = |reason: String| FilmError::InvalidSize {
            width,
            height,
            reason,
        };
        if width == 0 || height == 0 {
            return Err(invalid("width and height must be at least 1 pixel".into()));
        }
        if width > MAX_DIMENSION || height > MAX_DIMENSION {
            return Err(invalid(format!(
                "width and height must be at most {MAX_DIMENSION} pixels"
            )));
        }
        let pixels = u64::from(width) * u64::from(height);
        if pixels > MAX_PIXELS {
            return Err(invalid(format!(
                "{pixels} pixels exceed the limit of {MAX_PIXELS}"
            )));
        }
        // Fits usize on 64-bit targets; on 32-bit ones the allocation below fails cleanly.
        let n = usize::try_from(pixels).map_err(|_| FilmError::OutOfMemory { width, height })?;
        // `try_reserve` instead of `vec![]` so that a large but allowed size the machine cannot
        // hold becomes an error, not an abort.
        let mut pixels = Vec::new();
        pixels
            .try_reserve_exact(n)
            .map_err(|_| FilmError::OutOfMemory { width, height })?;
        // Filled on every core: the first touch of each page (a page fault) is most of the
        // cost, ~0.05 s for 1080p on one core.
        use rayon::prelude::*;
        pixels.par_extend(rayon::iter::repeat_n(PixelSample::EMPTY, n));
        Ok(Film {
            width,
            height,
            origin: (0, 0),
            display: (width, height),
            pixels,
            coverage: Vec::new(),
        })
    }

    /// A film holding `window` of a `display_width × display_height` frame (a crop or tile of
    /// it), every pixel [`PixelSample::EMPTY`]; coordinates of its pixels are relative to the
    /// window's corner. Fails as [`Film::new`] does, and with [`FilmError::Window`] for a
    /// window that is empty or leaves the frame.
    pub fn windowed(
        display_width: u32,
        display_height: u32,
        window: Window,
    ) -> Result<Film, FilmError> {
        if display_width > MAX_DIMENSION || display_height > MAX_DIMENSION {
            return Err(FilmError::InvalidSize {
                width: display_width,
                height: display_height,
                reason: format!("width and height must be at most {MAX_DIMENSION} pixels"),
            });
        }
        window.check_inside(display_width, display_height)?;
        let mut film = Film::new(window.width(), window.height())?;
        film.origin = (window.x0, window.y0);
        film.display = (display_width, display_height);
        Ok(film)
    }

    /// The pixels of `window` (in frame coordinates, inside this film's data window) as a
    /// film of their own, coverage included.
    pub fn cropped(&self, window: Window) -> Result<Film, FilmError> {
        if !self.data_window().contains(&window) {
            return Err(FilmError::Window(WindowError::Outside {
                window,
                width: self.display.0,
                height: self.display.1,
            }));
        }
        let mut out = Film::windowed(self.display.0, self.display.1, window)?;
        let (dx, w) = (
            (window.x0 - self.origin.0) as usize,
            window.width() as usize,
        );
        let (y0, stride) = ((window.y0 - self.origin.1) as usize, self.width as usize);
        // The window's rows of a per-pixel buffer of this film into `to`.
        fn cut<T: Copy>(from: &[T], to: &mut [T], y0: usize, stride: usize, dx: usize, w: usize) {
            for (k, row) in to.chunks_exact_mut(w).enumerate() {
                let start = (y0 + k) * stride + dx;
                row.copy_from_slice(&from[start..start + w]);
            }
        }
        cut(&self.pixels, &mut out.pixels, y0, stride, dx, w);
        if self.coverage.len() == self.pixels.len() {
            out.keep_coverage()?;
            cut(&self.coverage, &mut out.coverage, y0, stride, dx, w);
        }
        Ok(out)
    }

    /// The full frame's size (OpenEXR's display window): the film's own size unless it
    /// holds a crop or tile.
    pub fn display_size(&self) -> (u32, u32) {
        self.display
    }

    /// The pixels this film holds, in frame coordinates (OpenEXR's data window).
    pub fn data_window(&self) -> Window {
        Window {
            x0: self.origin.0,
            y0: self.origin.1,
            x1: self.origin.0 + self.width,
            y1: self.origin.1 + self.height,
        }
    }

    /// Keeps per-pixel [`Coverage`] as the renderer stores it (for Cryptomatte at several
    /// samples per pixel): [`COVERAGE_PAIRS`] × 12 bytes more per pixel.
    pub fn keep_coverage(&mut self) -> Result<(), FilmError> {
        let mut coverage = Vec::new();
        coverage
            .try_reserve_exact(self.pixels.len())
            .map_err(|_| FilmError::OutOfMemory {
                width: self.width,
                height: self.height,
            })?;
        coverage.resize(self.pixels.len(), Coverage::default());
        self.coverage = coverage;
        Ok(())
    }

    /// Pixel `p`'s coverage (row-major index): what the renderer stored, or for a film without
    /// it (one sample a pixel) the pixel's own ids with weight alpha.
    #[inline]
    pub fn coverage_at(&self, p: usize) -> Coverage {
        match self.coverage.get(p) {
            Some(c) if self.coverage.len() == self.pixels.len() => *c,
            _ => Coverage::of_single_sample(&self.pixels[p]),
        }
    }

    /// Every pixel's coverage, row-major: what the renderer stored, or for a film without it
    /// (one sample a pixel) each pixel's own ids with weight alpha.
    pub fn coverage(&self) -> std::borrow::Cow<'_, [Coverage]> {
        if self.coverage.len() == self.pixels.len() {
            std::borrow::Cow::Borrowed(&self.coverage)
        } else {
            std::borrow::Cow::Owned(self.pixels.iter().map(Coverage::of_single_sample).collect())
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of pixels, `width × height`.
    pub fn pixel_count(&self) -> usize {
        self.pixels.len()
    }

    /// Every pixel, row-major from the top left.
    pub fn pixels(&self) -> &[PixelSample] {
        &self.pixels
    }

    /// One value of every pixel, row-major from the top left (a copy).
    fn channel<T>(&self, value: impl Fn(&PixelSample) -> T) -> Vec<T> {
        self.pixels.iter().map(value).collect()
    }

    /// Scene-linear RGB, row-major from the top left.
    pub fn color(&self) -> Vec<[f32; 3]> {
        self.channel(|p| p.color)
    }

    /// Fraction of each pixel's samples that hit geometry, row-major from the top left.
    pub fn alpha(&self) -> Vec<f32> {
        self.channel(|p| p.alpha)
    }

    /// Camera-space depth of each pixel's nearest hit (distance along the viewing axis),
    /// `+∞` for misses; row-major from the top left.
    pub fn depth(&self) -> Vec<f32> {
        self.channel(|p| p.depth)
    }

    /// World-space shading normal of each pixel's nearest hit, zero for misses; row-major from
    /// the top left.
    pub fn normal(&self) -> Vec<[f32; 3]> {
        self.channel(|p| p.normal)
    }

    /// Diffuse reflectance averaged over each pixel's samples (misses count as 0); row-major
    /// from the top left.
    pub fn albedo(&self) -> Vec<[f32; 3]> {
        self.channel(|p| p.albedo)
    }

    /// Object id of each pixel's nearest hit, 0 for misses; row-major from the top left.
    pub fn object_id(&self) -> Vec<u32> {
        self.channel(|p| p.object_id)
    }

    /// Material id of each pixel's nearest hit, 0 for misses; row-major from the top left.
    pub fn material_id(&self) -> Vec<u32> {
        self.channel(|p| p.material_id)
    }

    /// Deepest ray-tree level reached over each pixel's samples, 0 for misses; row-major from
    /// the top left.
    pub fn tree_depth(&self) -> Vec<u32> {
        self.channel(|p| p.tree_depth)
    }

    /// Index of pixel (`x`, `y`) in `pixels`.
    ///
    /// # Panics
    /// If the pixel is outside the film.
    fn index(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside the {}x{} film",
            self.width,
            self.height
        );
        y as usize * self.width as usize + x as usize
    }

    /// Pixel (`x`, `y`).
    ///
    /// # Panics
    /// If the pixel is outside the film (like slice indexing).
    pub fn pixel(&self, x: u32, y: u32) -> PixelSample {
        self.pixels[self.index(x, y)]
    }

    /// Sets pixel (`x`, `y`).
    ///
    /// # Panics
    /// If the pixel is outside the film (like slice indexing).
    pub fn set_pixel(&mut self, x: u32, y: u32, sample: &PixelSample) {
        let i = self.index(x, y);
        self.pixels[i] = *sample;
    }

    /// Splits the film into tiles of `tile_size × tile_size` pixels (smaller at the right and
    /// bottom edges), row by row from the top left. Together they cover every pixel exactly
    /// once. A `tile_size` of 0 is treated as 1.
    pub fn tiles(&self, tile_size: u32) -> Vec<Tile> {
        let size = tile_size.max(1);
        let mut tiles = Vec::with_capacity(
            self.width.div_ceil(size) as usize * self.height.div_ceil(size) as usize,
        );
        // Each step adds at most the remaining extent, so x0/y0 never exceed width/height and
        // cannot overflow.
        let mut y0 = 0;
        while y0 < self.height {
            let height = size.min(self.height - y0);
            let mut x0 = 0;
            while x0 < self.width {
                let width = size.min(self.width - x0);
                tiles.push(Tile {
                    x0,
                    y0,
                    width,
                    height,
                });
                x0 += width;
            }
            y0 += height;
        }
        tiles
    }

    /// Copies a finished tile buffer into the film.
    ///
    /// Fails with [`FilmError::TileOutOfBounds`] if the buffer's tile does not lie within this
    /// film (e.g. it came from [`Film::tiles`] of a different film).
    pub fn write_tile(&mut self, buffer: &FilmTile) -> Result<(), FilmError> {
        let tile = buffer.tile;
        let fits = u64::from(tile.x0) + u64::from(tile.width) <= u64::from(self.width)
            && u64::from(tile.y0) + u64::from(tile.height) <= u64::from(self.height);
        if !fits {
            return Err(FilmError::TileOutOfBounds {
                tile,
                width: self.width,
                height: self.height,
            });
        }
        if tile.width == 0 {
            return Ok(());
        }
        let (w, film_w) = (tile.width as usize, self.width as usize);
        for (dy, row) in buffer.pixels.chunks_exact(w).enumerate() {
            let start = (tile.y0 as usize + dy) * film_w + tile.x0 as usize;
            self.pixels[start..start + w].copy_from_slice(row);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_sample_pixels_equal_the_accumulators() {
        let hit = HitSample {
            color: [0.1, 0.2, 0.3],
            depth: 4.5,
            normal: [0.0, 1.0, 0.0],
            albedo: [0.5, 0.25, 0.125],
            object_id: 3,
            material_id: 7,
            tree_depth: 2,
        };
        for h in [
            hit,
            HitSample {
                depth: f32::NAN,
                ..hit
            },
            HitSample {
                depth: f32::INFINITY,
                ..hit
            },
        ] {
            let mut acc = PixelAccumulator::new();
            acc.add_hit(&h);
            assert_eq!(PixelSample::of_hit(&h), acc.finish(), "{h:?}");
        }
        let mut acc = PixelAccumulator::new();
        acc.add_miss([0.5, 0.0, 2.0]);
        assert_eq!(PixelSample::of_miss([0.5, 0.0, 2.0]), acc.finish());
    }

    #[test]
    fn new_rejects_zero_and_absurd_sizes() {
        for (w, h) in [
            (0, 1),
            (1, 0),
            (0, 0),
            (MAX_DIMENSION + 1, 1),
            (1, MAX_DIMENSION + 1),
            (u32::MAX, u32::MAX),
            // Each dimension is allowed, the product (2^32) is not. Allocating this would need
            // 128 GiB, so passing the test also shows the check comes before allocation.
            (MAX_DIMENSION, MAX_DIMENSION),
            (
                MAX_DIMENSION,
                (MAX_PIXELS / u64::from(MAX_DIMENSION)) as u32 + 1,
            ),
        ] {
            match Film::new(w, h) {
                Err(FilmError::InvalidSize { width, height, .. }) => {
                    assert_eq!((width, height), (w, h));
                }
                other => panic!("{w}x{h}: expected InvalidSize, got {other:?}"),
            }
        }
        let message = Film::new(0, 5).unwrap_err().to_string();
        assert!(message.contains("0x5"), "{message}");
    }

    #[test]
    fn new_accepts_limits_and_starts_empty() {
        let film = Film::new(1, 1).unwrap();
        assert_eq!(film.pixel(0, 0), PixelSample::EMPTY);
        let film = Film::new(MAX_DIMENSION, 1).unwrap();
        assert_eq!(film.pixel_count(), MAX_DIMENSION as usize);
        let film = Film::new(7, 5).unwrap();
        assert_eq!(
            (film.width(), film.height(), film.pixel_count()),
            (7, 5, 35)
        );
        assert!(film.depth().iter().all(|d| *d == f32::INFINITY));
        assert!(film.alpha().iter().all(|a| *a == 0.0));
        assert!(film.albedo().iter().all(|a| *a == [0.0; 3]));
        assert!(film.object_id().iter().all(|id| *id == 0));
        assert!(film.material_id().iter().all(|id| *id == 0));
        assert!(film.tree_depth().iter().all(|d| *d == 0));
        for len in [
            film.color().len(),
            film.alpha().len(),
            film.depth().len(),
            film.normal().len(),
            film.albedo().len(),
            film.object_id().len(),
            film.material_id().len(),
            film.tree_depth().len(),
        ] {
            assert_eq!(len, 35);
        }
    }

    #[test]
    fn largest_film_stays_under_12_gib() {
        use std::mem::size_of;
        // One of every value; keep in sync with `PixelSample`'s fields (no padding between).
        let per_pixel = 3 * size_of::<[f32; 3]>() + 2 * size_of::<f32>() + 3 * size_of::<u32>();
        assert_eq!(per_pixel as u64, FILM_BYTES_PER_PIXEL);
        assert_eq!(size_of::<PixelSample>() as u64, FILM_BYTES_PER_PIXEL);
        const { assert!(MAX_PIXELS * FILM_BYTES_PER_PIXEL <= 12 << 30) };
        // A 16K 4:3 image still fits.
        const { assert!(16_384 * 12_288 <= MAX_PIXELS) };
        assert_eq!(MAX_PIXELS % u64::from(MAX_DIMENSION), 0);
    }

    #[test]
    fn tiles_cover_every_pixel_exactly_once() {
        for (w, h) in [(1, 1), (7, 5), (64, 64), (65, 33), (100, 1), (1, 100)] {
            let film = Film::new(w, h).unwrap();
            for size in [0, 1, 3, 16, 64, 1000] {
                let mut count = vec![0u32; film.pixel_count()];
                for tile in film.tiles(size) {
                    assert!(tile.width >= 1 && tile.height >= 1, "{tile:?}");
                    assert!(tile.width <= size.max(1) && tile.height <= size.max(1));
                    for y in tile.y0..tile.y0 + tile.height {
                        for x in tile.x0..tile.x0 + tile.width {
                            assert!(x < w && y < h, "{tile:?} leaves the {w}x{h} film");
                            count[(y * w + x) as usize] += 1;
                        }
                    }
                }
                assert!(
                    count.iter().all(|c| *c == 1),
                    "{w}x{h} tile size {size}: coverage {count:?}"
                );
            }
        }
    }

    #[test]
    fn tiles_from_threads_fill_the_film() {
        let (w, h) = (37, 23);
        let mut film = Film::new(w, h).unwrap();
        let tiles = film.tiles(8);
        let shade = |x: u32, y: u32| PixelSample {
            color: [x as f32, y as f32, 0.5],
            alpha: 1.0,
            depth: (x + y) as f32,
            normal: [0.0, 1.0, 0.0],
            albedo: [0.25, x as f32 / 64.0, y as f32 / 64.0],
            object_id: x + 1,
            material_id: y + 1,
            tree_depth: (x * y) % 5,
        };
        let buffers: Vec<FilmTile> = std::thread::scope(|scope| {
            let workers: Vec<_> = tiles
                .chunks(tiles.len().div_ceil(2))
                .map(|chunk| {
                    scope.spawn(move || {
                        chunk
                            .iter()
                            .map(|t| FilmTile::from_fn(*t, shade))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            workers
                .into_iter()
                .flat_map(|worker| worker.join().unwrap())
                .collect()
        });
        for buffer in &buffers {
            film.write_tile(buffer).unwrap();
        }
        for y in 0..h {
            for x in 0..w {
                let want = shade(x, y);
                assert_eq!(film.pixel(x, y), want, "pixel ({x}, {y})");
                let i = (y * w + x) as usize;
                assert_eq!(film.albedo()[i], want.albedo);
                assert_eq!(film.object_id()[i], want.object_id);
                assert_eq!(film.material_id()[i], want.material_id);
                assert_eq!(film.tree_depth()[i], want.tree_depth);
            }
        }
    }

    #[test]
    fn film_tile_coordinates_are_film_coordinates() {
        let tile = Tile {
            x0: 4,
            y0: 2,
            width: 3,
            height: 2,
        };
        let mut buffer = FilmTile::new(tile);
        let coords: Vec<(u32, u32)> = buffer.pixels_mut().map(|(x, y, _)| (x, y)).collect();
        assert_eq!(coords, [(4, 2), (5, 2), (6, 2), (4, 3), (5, 3), (6, 3)]);
        buffer.get_mut(6, 3).unwrap().alpha = 0.25;
        assert_eq!(buffer.get(6, 3).unwrap().alpha, 0.25);
        assert!(buffer.get(7, 3).is_none() && buffer.get(3, 2).is_none());
        assert!(buffer.get(4, 4).is_none() && buffer.get(4, 1).is_none());

        let mut film = Film::new(7, 5).unwrap();
        film.write_tile(&buffer).unwrap();
        assert_eq!(film.pixel(6, 3).alpha, 0.25);
        assert_eq!(film.pixel(5, 3), PixelSample::EMPTY);
    }

    #[test]
    fn write_tile_rejects_foreign_tiles() {
        let big = Film::new(10, 10).unwrap();
        let mut small = Film::new(4, 4).unwrap();
        let last = *big.tiles(4).last().unwrap();
        let err = small.write_tile(&FilmTile::new(last)).unwrap_err();
        assert!(matches!(err, FilmError::TileOutOfBounds { .. }), "{err}");
        let huge = Tile {
            x0: u32::MAX,
            y0: 0,
            width: u32::MAX,
            height: 0,
        };
        assert!(small.write_tile(&FilmTile::new(huge)).is_err());
    }

    fn hit(depth: f32, object_id: u32) -> HitSample {
        HitSample {
            color: [1.0, 0.0, 0.0],
            depth,
            normal: [0.0, 0.0, 1.0],
            albedo: [0.5, 0.5, 0.5],
            object_id,
            material_id: object_id + 10,
            tree_depth: 0,
        }
    }

    /// Coverage: each (object, material) pair's share of all samples, summing to alpha; a
    /// film keeping coverage stores it per pixel, one without derives it from the ids.
    #[test]
    fn coverage_counts_pairs_and_sums_to_alpha() {
        let mut acc = PixelAccumulator::new();
        acc.add_hit(&hit(2.0, 1));
        acc.add_hit(&hit(1.0, 2));
        acc.add_hit(&hit(3.0, 1));
        acc.add_miss([0.0; 3]);
        let c = acc.coverage();
        assert_eq!(c.ids[..2], [(1, 11), (2, 12)]);
        assert_eq!(c.weights[..2], [0.5, 0.25]);
        assert_eq!(c.weights.iter().sum::<f32>(), acc.finish().alpha);
        let mut film = Film::new(2, 1).unwrap();
        assert_eq!(
            film.coverage()[0],
            Coverage::default(),
            "derived from empty pixels"
        );
        film.keep_coverage().unwrap();
        for mut band in film.rows_mut(1) {
            assert!(band.keeps_coverage());
            band.set_coverage(1, 0, &c);
        }
        assert_eq!(film.coverage()[1], c);
    }

    #[test]
    fn accumulator_follows_film_conventions() {
        assert_eq!(PixelAccumulator::new().finish(), PixelSample::EMPTY);
        let mut acc = PixelAccumulator::new();
        acc.add_hit(&HitSample {
            albedo: [0.8, 0.4, 0.0],
            tree_depth: 2,
            ..hit(5.0, 1)
        });
        acc.add_hit(&HitSample {
            normal: [0.0, 1.0, 0.0],
            albedo: [0.4, 0.0, 1.0],
            tree_depth: 1,
            ..hit(3.0, 2)
        });
        acc.add_miss([0.0, 0.0, 1.0]);
        acc.add_miss([0.0, 0.0, 1.0]);
        let p = acc.finish();
        assert_eq!(p.color, [0.5, 0.0, 0.5]);
        assert_eq!(p.alpha, 0.5);
        assert_eq!(p.depth, 3.0);
        assert_eq!(p.normal, [0.0, 1.0, 0.0]);
        // Mean over all four samples, the misses counting as 0.
        assert_eq!(p.albedo, [0.3, 0.1, 0.25]);
        // Ids of the nearest hit, not of the first or the deepest.
        assert_eq!((p.object_id, p.material_id), (2, 12));
        // Deepest tree over the samples, although it is not the nearest hit's.
        assert_eq!(p.tree_depth, 2);

        let mut misses = PixelAccumulator::new();
        misses.add_miss([0.2; 3]);
        let p = misses.finish();
        assert_eq!((p.alpha, p.depth, p.normal), (0.0, f32::INFINITY, [0.0; 3]));
        assert_eq!(p.albedo, [0.0; 3]);
        assert_eq!((p.object_id, p.material_id, p.tree_depth), (0, 0, 0));
        assert_eq!(
            p,
            PixelSample {
                color: [0.2; 3],
                ..PixelSample::EMPTY
            }
        );
    }

    #[test]
    fn accumulator_nearest_hit_ties_and_nan() {
        // Equally near: the first one added wins.
        let mut acc = PixelAccumulator::new();
        acc.add_hit(&hit(2.0, 7));
        acc.add_hit(&hit(2.0, 8));
        assert_eq!(acc.finish().object_id, 7);

        // A NaN depth never becomes the nearest hit, but still counts for coverage, albedo
        // and tree depth.
        let mut acc = PixelAccumulator::new();
        acc.add_hit(&HitSample {
            tree_depth: 4,
            ..hit(f32::NAN, 3)
        });
        acc.add_hit(&hit(9.0, 5));
        let p = acc.finish();
        assert_eq!((p.depth, p.object_id, p.material_id), (9.0, 5, 15));
        assert_eq!((p.alpha, p.albedo, p.tree_depth), (1.0, [0.5; 3], 4));

        // Later nearer hit replaces every nearest-hit field together.
        let mut acc = PixelAccumulator::new();
        acc.add_hit(&hit(9.0, 5));
        acc.add_hit(&HitSample {
            normal: [1.0, 0.0, 0.0],
            ..hit(1.0, 6)
        });
        let p = acc.finish();
        assert_eq!(
            (p.depth, p.normal, p.object_id, p.material_id),
            (1.0, [1.0, 0.0, 0.0], 6, 16)
        );
    }
}

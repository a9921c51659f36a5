//! Bands of film rows lent out to render threads.
//!
//! [`Film::rows_mut`] splits every buffer of the film at the same row boundaries, so each band
//! borrows its own disjoint slices: threads write their pixels straight into the film (no
//! per-tile buffers, no merge, no locking) and the borrow checker proves they cannot overlap.

use super::{Film, PixelSample};

/// Rows `y0 .. y0 + height` of a [`Film`], every buffer, for writing by one thread.
#[derive(Debug)]
pub struct FilmRows<'a> {
    y0: u32,
    height: u32,
    width: u32,
    color: &'a mut [[f32; 3]],
    alpha: &'a mut [f32],
    depth: &'a mut [f32],
    normal: &'a mut [[f32; 3]],
    albedo: &'a mut [[f32; 3]],
    object_id: &'a mut [u32],
    material_id: &'a mut [u32],
    tree_depth: &'a mut [u32],
}

impl<'a> FilmRows<'a> {
    /// Top row of the band, in film coordinates.
    pub fn y0(&self) -> u32 {
        self.y0
    }

    /// Rows in the band.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Width of the film (and of every row).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Whether film pixel (`x`, `y`) lies in the band.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x < self.width && y >= self.y0 && y - self.y0 < self.height
    }

    /// Sets every buffer at film pixel (`x`, `y`).
    ///
    /// # Panics
    /// If the pixel is outside the band (like slice indexing).
    #[inline]
    pub fn set(&mut self, x: u32, y: u32, sample: &PixelSample) {
        assert!(
            self.contains(x, y),
            "pixel ({x}, {y}) outside rows {}..{} of width {}",
            self.y0,
            self.y0 + self.height,
            self.width
        );
        self.store(
            (y - self.y0) as usize * self.width as usize + x as usize,
            sample,
        );
    }

    /// Sets every buffer at index `i` of the band.
    #[inline]
    pub(super) fn store(&mut self, i: usize, sample: &PixelSample) {
        self.color[i] = sample.color;
        self.alpha[i] = sample.alpha;
        self.depth[i] = sample.depth;
        self.normal[i] = sample.normal;
        self.albedo[i] = sample.albedo;
        self.object_id[i] = sample.object_id;
        self.material_id[i] = sample.material_id;
        self.tree_depth[i] = sample.tree_depth;
    }

    /// The band cut after `rows` rows (at most its height): (top, rest).
    fn split(self, rows: u32) -> (FilmRows<'a>, FilmRows<'a>) {
        let rows = rows.min(self.height);
        let n = rows as usize * self.width as usize;
        let (color, color_rest) = self.color.split_at_mut(n);
        let (alpha, alpha_rest) = self.alpha.split_at_mut(n);
        let (depth, depth_rest) = self.depth.split_at_mut(n);
        let (normal, normal_rest) = self.normal.split_at_mut(n);
        let (albedo, albedo_rest) = self.albedo.split_at_mut(n);
        let (object_id, object_id_rest) = self.object_id.split_at_mut(n);
        let (material_id, material_id_rest) = self.material_id.split_at_mut(n);
        let (tree_depth, tree_depth_rest) = self.tree_depth.split_at_mut(n);
        (
            FilmRows {
                y0: self.y0,
                height: rows,
                width: self.width,
                color,
                alpha,
                depth,
                normal,
                albedo,
                object_id,
                material_id,
                tree_depth,
            },
            FilmRows {
                y0: self.y0 + rows,
                height: self.height - rows,
                width: self.width,
                color: color_rest,
                alpha: alpha_rest,
                depth: depth_rest,
                normal: normal_rest,
                albedo: albedo_rest,
                object_id: object_id_rest,
                material_id: material_id_rest,
                tree_depth: tree_depth_rest,
            },
        )
    }
}

impl Film {
    /// The film as bands of `rows` rows each (the last may be shorter), top to bottom, each
    /// writable on its own thread. A `rows` of 0 is treated as 1.
    pub fn rows_mut(&mut self, rows: u32) -> Vec<FilmRows<'_>> {
        let rows = rows.max(1);
        let mut bands = Vec::with_capacity(self.height.div_ceil(rows) as usize);
        let mut rest = self.all_rows();
        while rest.height > 0 {
            let (band, tail) = rest.split(rows);
            bands.push(band);
            rest = tail;
        }
        bands
    }

    /// The whole film as one band.
    pub(super) fn all_rows(&mut self) -> FilmRows<'_> {
        FilmRows {
            y0: 0,
            height: self.height,
            width: self.width,
            color: &mut self.color,
            alpha: &mut self.alpha,
            depth: &mut self.depth,
            normal: &mut self.normal,
            albedo: &mut self.albedo,
            object_id: &mut self.object_id,
            material_id: &mut self.material_id,
            tree_depth: &mut self.tree_depth,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_cover_every_row_once_and_write_through() {
        let mut film = Film::new(5, 7).unwrap();
        let bands = film.rows_mut(2);
        assert_eq!(
            bands
                .iter()
                .map(|b| (b.y0(), b.height()))
                .collect::<Vec<_>>(),
            [(0, 2), (2, 2), (4, 2), (6, 1)]
        );
        for mut band in bands {
            for y in band.y0()..band.y0() + band.height() {
                for x in 0..band.width() {
                    band.set(
                        x,
                        y,
                        &PixelSample {
                            color: [x as f32, y as f32, 1.0],
                            object_id: y * 10 + x,
                            tree_depth: 3,
                            ..PixelSample::EMPTY
                        },
                    );
                }
            }
        }
        for y in 0..7 {
            for x in 0..5 {
                let p = film.pixel(x, y);
                assert_eq!(p.color, [x as f32, y as f32, 1.0]);
                assert_eq!((p.object_id, p.tree_depth), (y * 10 + x, 3));
                assert_eq!(p.depth, f32::INFINITY);
            }
        }
        assert_eq!(film.rows_mut(0).len(), 7);
        assert_eq!(film.rows_mut(100).len(), 1);
    }

    #[test]
    #[should_panic(expected = "outside rows")]
    fn writing_outside_the_band_panics() {
        let mut film = Film::new(4, 4).unwrap();
        let mut bands = film.rows_mut(2);
        bands[0].set(0, 2, &PixelSample::EMPTY);
    }
}

//! Bands of film rows lent out to render threads.
//!
//! [`Film::rows_mut`] splits the film's pixels at row boundaries, so each band borrows its own
//! disjoint slice: threads write their pixels straight into the film (no per-tile buffers, no
//! merge, no locking) and the borrow checker proves they cannot overlap.

use super::{Coverage, Film, PixelSample};

/// Rows `y0 .. y0 + height` of a [`Film`], for writing by one thread.
#[derive(Debug)]
pub struct FilmRows<'a> {
    y0: u32,
    height: u32,
    width: u32,
    /// The rows' pixels, row-major.
    pixels: &'a mut [PixelSample],
    /// Their coverage, where the film keeps it (else empty).
    coverage: &'a mut [Coverage],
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

    /// Sets film pixel (`x`, `y`).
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

    /// Whether the band stores coverage (the film keeps it).
    #[inline]
    pub fn keeps_coverage(&self) -> bool {
        !self.coverage.is_empty()
    }

    /// Sets film pixel (`x`, `y`)'s coverage, where the film keeps it.
    #[inline]
    pub fn set_coverage(&mut self, x: u32, y: u32, coverage: &Coverage) {
        if self.coverage.is_empty() || !self.contains(x, y) {
            return;
        }
        let i = (y - self.y0) as usize * self.width as usize + x as usize;
        self.coverage[i] = *coverage;
    }

    /// Sets pixel `i` of the band.
    #[inline]
    fn store(&mut self, i: usize, sample: &PixelSample) {
        self.pixels[i] = *sample;
    }

    /// The band cut after `rows` rows (at most its height): (top, rest).
    fn split(self, rows: u32) -> (FilmRows<'a>, FilmRows<'a>) {
        let rows = rows.min(self.height);
        let n = rows as usize * self.width as usize;
        let (pixels, rest) = self.pixels.split_at_mut(n);
        let (coverage, coverage_rest) = if self.coverage.is_empty() {
            (Default::default(), Default::default())
        } else {
            self.coverage.split_at_mut(n)
        };
        (
            FilmRows {
                y0: self.y0,
                height: rows,
                width: self.width,
                pixels,
                coverage,
            },
            FilmRows {
                y0: self.y0 + rows,
                height: self.height - rows,
                width: self.width,
                pixels: rest,
                coverage: coverage_rest,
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
    fn all_rows(&mut self) -> FilmRows<'_> {
        FilmRows {
            y0: 0,
            height: self.height,
            width: self.width,
            pixels: &mut self.pixels,
            coverage: &mut self.coverage,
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

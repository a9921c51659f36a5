//! The pixel filter: where a pixel's camera samples land, by filter importance sampling
//! (each sample counts once, for its own pixel, with weight 1, and lands at an offset drawn
//! from the filter's distribution), so a tile or crop of the frame still renders each pixel
//! bit for bit as the whole frame does.
//!
//! - `box`: the pixel's own square, the course notes' filter.
//! - `blackman-harris` of width w (Cycles' default filter, width 1.5): along each axis
//!   independently an offset x ∈ [−w, w] from the pixel centre with density ∝
//!   0.35875 − 0.48829 cos 2πt + 0.14128 cos 4πt − 0.01168 cos 6πt, t = x/(2w) + ½ (Cycles
//!   doubles the width it is given, and draws each axis from one table).
//!
//! One sample a pixel goes through the pixel centre whatever the filter.

/// Which pixel filter a render uses (`--filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PixelFilter {
    /// Samples spread over the pixel's own square, as in the course notes.
    Box,
    /// A Blackman–Harris window (`--filter-width`, Cycles' default filter and width):
    /// softer, without the box's aliasing, and how Blender's renders look.
    #[default]
    BlackmanHarris,
}

/// Cycles' default filter width, in pixels.
pub const DEFAULT_FILTER_WIDTH: f32 = 1.5;

/// The widest filter accepted, in pixels.
pub const MAX_FILTER_WIDTH: f32 = 8.0;

/// Entries of the inverted CDF.
const TABLE_SIZE: usize = 1024;

/// A filter's inverted CDF along one axis: the offset from the pixel centre of a sample
/// drawn at u ∈ [0, 1).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterTable {
    inverse: Vec<f32>,
}

impl FilterTable {
    /// The table of `filter` of `width` pixels; `None` for the box filter (whose offsets are
    /// the stratified positions themselves) and for widths outside (0, [`MAX_FILTER_WIDTH`]].
    pub fn new(filter: PixelFilter, width: f32) -> Option<FilterTable> {
        if filter == PixelFilter::Box || !(width > 0.0 && width <= MAX_FILTER_WIDTH) {
            return None;
        }
        let half = f64::from(width);
        // The CDF over [−w, w] on a fine grid (trapezoids), then inverted.
        let steps = 8 * TABLE_SIZE;
        let density = |x: f64| {
            let t = std::f64::consts::TAU * (x / (2.0 * half) + 0.5);
            (0.35875 - 0.48829 * t.cos() + 0.14128 * (2.0 * t).cos() - 0.01168 * (3.0 * t).cos())
                .max(0.0)
        };
        let x_at = |i: usize| -half + 2.0 * half * i as f64 / steps as f64;
        let mut cdf = vec![0.0f64; steps + 1];
        for i in 1..=steps {
            cdf[i] = cdf[i - 1] + 0.5 * (density(x_at(i - 1)) + density(x_at(i)));
        }
        let total = cdf[steps];
        let mut inverse = Vec::with_capacity(TABLE_SIZE);
        let mut j = 0;
        for k in 0..TABLE_SIZE {
            let u = (k as f64 + 0.5) / TABLE_SIZE as f64 * total;
            while j + 1 < steps && cdf[j + 1] < u {
                j += 1;
            }
            let span = cdf[j + 1] - cdf[j];
            let f = if span > 0.0 { (u - cdf[j]) / span } else { 0.5 };
            inverse.push((x_at(j) + f * (x_at(j + 1) - x_at(j))) as f32);
        }
        Some(FilterTable { inverse })
    }

    /// The offset from the pixel centre of the sample at `u` ∈ [0, 1) along one axis.
    #[inline]
    pub fn offset(&self, u: f32) -> f32 {
        let n = self.inverse.len();
        let x = (u * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let i = (x as usize).min(n - 2);
        let f = x - i as f32;
        self.inverse[i] + (self.inverse[i + 1] - self.inverse[i]) * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drawn offsets are symmetric about the centre, stay inside ±w, and follow the
    /// window: half of them within the distance its CDF puts half the weight in (0.19 px
    /// for Cycles' width 1, by quadrature of the density here).
    #[test]
    fn blackman_harris_offsets_follow_the_window() {
        let t = FilterTable::new(PixelFilter::BlackmanHarris, 1.5).unwrap();
        let n = 10_000;
        let xs: Vec<f32> = (0..n)
            .map(|i| t.offset((i as f32 + 0.5) / n as f32))
            .collect();
        assert!(xs.iter().all(|x| x.abs() <= 1.5), "inside the support");
        let mean = xs.iter().sum::<f32>() / n as f32;
        assert!(mean.abs() < 1e-3, "mean {mean}");
        assert!((t.offset(0.5)).abs() < 1e-3);
        assert!((t.offset(0.25) + t.offset(0.75)).abs() < 1e-3, "symmetric");
        // The median distance from the centre by quadrature of the same density.
        let density = |x: f64| {
            let t = std::f64::consts::TAU * (x / 3.0 + 0.5);
            0.35875 - 0.48829 * t.cos() + 0.14128 * (2.0 * t).cos() - 0.01168 * (3.0 * t).cos()
        };
        let (mut acc, mut total, m) = (0.0, 0.0, 100_000);
        for i in 0..m {
            total += density(1.5 * (i as f64 + 0.5) / m as f64);
        }
        let mut median = 0.0;
        for i in 0..m {
            acc += density(1.5 * (i as f64 + 0.5) / m as f64);
            if acc >= total / 2.0 {
                median = 1.5 * (i as f64 + 0.5) / m as f64;
                break;
            }
        }
        let within = xs.iter().filter(|x| f64::from(x.abs()) <= median).count();
        assert!(
            (within as f64 / n as f64 - 0.5).abs() < 0.01,
            "{within} of {n} within the median {median}"
        );
        // Cycles' width 1 puts half its samples within ±0.19 px of the centre.
        let one = FilterTable::new(PixelFilter::BlackmanHarris, 1.0).unwrap();
        assert!(
            (one.offset(0.75) - 0.19).abs() < 0.01,
            "{}",
            one.offset(0.75)
        );
    }

    #[test]
    fn the_box_and_absurd_widths_have_no_table() {
        assert!(FilterTable::new(PixelFilter::Box, 1.5).is_none());
        for w in [0.0, -1.0, f32::NAN, f32::INFINITY, 100.0] {
            assert!(FilterTable::new(PixelFilter::BlackmanHarris, w).is_none());
        }
    }
}

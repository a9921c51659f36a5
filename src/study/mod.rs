//! What accuracy costs in time: the measures, plots and report of `raytree study`.
//!
//! The command (in `cli::study`) renders a scene under sweeps of settings; this module holds
//! what does not need a renderer: the error measures between two images ([`image_errors`],
//! [`pixel_changes`]), the Pareto front of (time, error) points ([`pareto_front`]), the
//! difference images ([`difference_image`]), the plots ([`plot`], drawn with the built-in
//! bitmap [`font`]) and the CSV and Markdown report ([`report`]).

pub mod font;
pub mod plot;
pub mod report;

use std::io::Write;
use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, Rgb, RgbImage};

use crate::film::{linear_to_srgb8, write_atomic, FilmError};

/// Errors of an image against a reference of the same size, in linear RGB.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ImageErrors {
    /// Root mean square of the differences over every pixel and channel.
    pub rmse: f64,
    /// Largest absolute difference of any channel of any pixel.
    pub max_abs: f64,
    /// ‖image − reference‖₂ / ‖reference‖₂ over all channels (0 when both are zero, ∞ when only
    /// the reference is).
    pub rel_l2: f64,
    /// Fraction of pixels whose 8-bit sRGB preview differs by more than 1/255 in some channel.
    pub srgb_diff_frac: f64,
}

/// The errors of `image` against `reference` (the same pixel count, row-major linear RGB).
pub fn image_errors(image: &[[f32; 3]], reference: &[[f32; 3]]) -> ImageErrors {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    if image.is_empty() {
        return ImageErrors::default();
    }
    let (mut sq, mut ref_sq, mut max_abs) = (0.0f64, 0.0f64, 0.0f64);
    let mut visible = 0usize;
    for (a, r) in image.iter().zip(reference) {
        let mut seen = false;
        for c in 0..3 {
            let d = f64::from(a[c]) - f64::from(r[c]);
            sq += d * d;
            ref_sq += f64::from(r[c]) * f64::from(r[c]);
            max_abs = max_abs.max(d.abs());
            seen |= linear_to_srgb8(a[c]).abs_diff(linear_to_srgb8(r[c])) > 1;
        }
        visible += usize::from(seen);
    }
    let rel_l2 = if ref_sq > 0.0 {
        (sq / ref_sq).sqrt()
    } else if sq > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    ImageErrors {
        rmse: (sq / (3 * image.len()) as f64).sqrt(),
        max_abs,
        rel_l2,
        srgb_diff_frac: visible as f64 / image.len() as f64,
    }
}

/// How an image's pixels differ from a baseline image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct PixelChanges {
    /// Pixels whose colour differs at all (any bit of any channel).
    pub changed: usize,
    /// Pixels whose sRGB preview differs by more than 1/255 and whose linear luminance is lower
    /// than the baseline's: for a ray-offset setting, self-shadowing acne.
    pub darker: usize,
    /// Same, luminance higher: for a ray-offset setting, light leaking past occluders.
    pub brighter: usize,
}

/// Rec. 709 luminance of linear RGB.
fn luminance(c: &[f32; 3]) -> f64 {
    0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
}

/// The changes of `image` against `baseline` (same pixel count).
pub fn pixel_changes(image: &[[f32; 3]], baseline: &[[f32; 3]]) -> PixelChanges {
    assert_eq!(image.len(), baseline.len(), "images of different sizes");
    let mut out = PixelChanges::default();
    for (a, b) in image.iter().zip(baseline) {
        if a == b {
            continue;
        }
        out.changed += 1;
        let visible = (0..3).any(|c| linear_to_srgb8(a[c]).abs_diff(linear_to_srgb8(b[c])) > 1);
        if visible {
            if luminance(a) < luminance(b) {
                out.darker += 1;
            } else {
                out.brighter += 1;
            }
        }
    }
    out
}

/// The median of `values` (the mean of the middle two for an even count); 0 for none.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// For each (time, error) point, whether it is on the Pareto front: no other point is at least
/// as fast and at least as accurate and strictly better in one of the two. Equal points are all
/// on the front.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    points
        .iter()
        .map(|&(t, e)| {
            !points
                .iter()
                .any(|&(t2, e2)| t2 <= t && e2 <= e && (t2 < t || e2 < e))
        })
        .collect()
}

/// The 8-bit sRGB preview of linear colours (`width × height`, row-major).
pub fn preview_image(colors: &[[f32; 3]], width: u32, height: u32) -> RgbImage {
    let bytes = colors
        .iter()
        .flat_map(|c| c.map(linear_to_srgb8))
        .collect::<Vec<u8>>();
    RgbImage::from_raw(width, height, bytes).expect("colour buffer matches the size")
}

/// A heat map of |image − reference| (the largest channel difference of each pixel): black
/// where the pixels are equal, then dark red through yellow to white at the largest
/// difference, on a square-root scale so small errors stay visible; any pixel that differs at
/// all is at least dark red. The scale is written in the top-left corner. Returns the image and
/// the largest difference.
pub fn difference_image(
    image: &[[f32; 3]],
    reference: &[[f32; 3]],
    width: u32,
    height: u32,
) -> (RgbImage, f32) {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    let diffs: Vec<f32> = image
        .iter()
        .zip(reference)
        .map(|(a, r)| (0..3).map(|c| (a[c] - r[c]).abs()).fold(0.0f32, f32::max))
        .collect();
    let max = diffs.iter().copied().fold(0.0f32, f32::max);
    let mut img = RgbImage::new(width, height);
    for (p, d) in img.pixels_mut().zip(&diffs) {
        *p = if *d > 0.0 && max > 0.0 {
            heat((d / max).sqrt().max(0.15))
        } else {
            Rgb([0, 0, 0])
        };
    }
    let label = format!(
        "max diff {} (sqrt scale)",
        plot::format_number(f64::from(max))
    );
    let w = font::text_width(&label, 1) + 4;
    if width >= w && height >= font::HEIGHT + 3 {
        for y in 0..font::HEIGHT + 3 {
            for x in 0..w {
                img.put_pixel(x, y, Rgb([40, 40, 40]));
            }
        }
        font::draw_text(&mut img, 2, 2, &label, 1, Rgb([255, 255, 255]));
    }
    (img, max)
}

/// Black → red → yellow → white for `t` in [0, 1].
fn heat(t: f32) -> Rgb<u8> {
    let t = t.clamp(0.0, 1.0) * 3.0;
    let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    Rgb([c(t), c(t - 1.0), c(t - 2.0)])
}

/// Writes `img` as a PNG at `path`, atomically, compressed as small as the encoder can.
pub fn write_png(path: &Path, img: &RgbImage) -> Result<(), FilmError> {
    write_atomic(path, |writer| {
        PngEncoder::new_with_quality(writer, CompressionType::Best, FilterType::Adaptive)
            .write_image(
                img.as_raw(),
                img.width(),
                img.height(),
                ExtendedColorType::Rgb8,
            )
            .map_err(|source| FilmError::Png {
                path: path.to_path_buf(),
                source,
            })
    })
}

/// Writes `text` to `path`, atomically.
pub fn write_text(path: &Path, text: &str) -> Result<(), FilmError> {
    write_atomic(path, |writer| {
        writer
            .write_all(text.as_bytes())
            .map_err(|e| FilmError::io(path, "cannot write", e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_of_known_images() {
        let r = [[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]];
        let a = [[1.0, 1.0, 0.5], [0.0, 0.0, 0.0]];
        let e = image_errors(&a, &r);
        assert!((e.rmse - (0.25f64 / 6.0).sqrt()).abs() < 1e-12);
        assert_eq!(e.max_abs, 0.5);
        assert!((e.rel_l2 - (0.25f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(e.srgb_diff_frac, 0.5);
        assert_eq!(image_errors(&r, &r), ImageErrors::default());
        // One 8-bit step is not a visible difference; two are.
        let tiny = [[0.5, 0.5, 0.5001]];
        assert_eq!(image_errors(&tiny, &[[0.5, 0.5, 0.5]]).srgb_diff_frac, 0.0);
    }

    #[test]
    fn changes_split_darker_and_brighter() {
        let base = [[0.5, 0.5, 0.5]; 4];
        let img = [
            [0.5, 0.5, 0.5],
            [0.1, 0.1, 0.1],
            [0.9, 0.9, 0.9],
            [0.5, 0.5, 0.50001],
        ];
        let c = pixel_changes(&img, &base);
        assert_eq!(
            c,
            PixelChanges {
                changed: 3,
                darker: 1,
                brighter: 1
            }
        );
    }

    #[test]
    fn pareto_front_keeps_the_undominated() {
        let pts = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 1.0), (2.0, 3.0)];
        assert_eq!(pareto_front(&pts), [true, true, false, true, true]);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn difference_image_marks_every_differing_pixel() {
        let r = vec![[0.0f32; 3]; 200 * 20];
        let mut a = r.clone();
        a[200 * 19 + 199] = [1e-6, 0.0, 0.0];
        a[200 * 19] = [0.5, 0.0, 0.0];
        let (img, max) = difference_image(&a, &r, 200, 20);
        assert_eq!(max, 0.5);
        assert_ne!(*img.get_pixel(199, 19), Rgb([0, 0, 0]));
        assert_eq!(*img.get_pixel(0, 19), Rgb([255, 255, 255]));
        assert_eq!(*img.get_pixel(100, 15), Rgb([0, 0, 0]));
    }
}

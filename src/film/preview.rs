//! 8-bit sRGB PNG preview of the film's colour.
//!
//! The preview is for a quick look, not for compositing (that is what the EXR is for): colour is
//! clamped to `[0, 1]` and encoded with the sRGB transfer function (IEC 61966-2-1, including
//! its linear segment near black). There is no tone mapping and no exposure adjustment, so
//! highlights above 1 clip to white. Alpha is not written: the preview shows the colour buffer
//! exactly as an opaque image.

use std::path::Path;

use image::{codecs::png::PngEncoder, ExtendedColorType, ImageEncoder};

use super::{atomic::write_atomic, Film, FilmError};

/// sRGB-encodes a scene-linear value after clamping it to `[0, 1]`; NaN becomes 0.
pub fn linear_to_srgb(linear: f32) -> f32 {
    // Not `clamp`, which keeps NaN: a NaN from the renderer must show as black.
    let c = if linear > 0.0 {
        f64::from(linear.min(1.0))
    } else {
        0.0
    };
    // f64 so that 1.0 maps to exactly 1.0 (in f32, 1.055 - 0.055 is 0.99999994).
    let encoded = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    encoded as f32
}

/// [`linear_to_srgb`] quantized to 8 bits, rounding to nearest.
pub fn linear_to_srgb8(linear: f32) -> u8 {
    // In [0, 255.5) after the clamp in `linear_to_srgb`, so the cast cannot saturate.
    (linear_to_srgb(linear) * 255.0 + 0.5) as u8
}

/// Writes the film's colour as an 8-bit sRGB RGB PNG at `path`, atomically (see
/// [`write_atomic`]).
///
/// Each component is encoded with [`linear_to_srgb8`]: clamped to `[0, 1]`, sRGB transfer
/// function, no tone mapping or exposure, so highlights above 1 clip to white. Alpha is not
/// written. The preview is for a quick look; the EXR is for compositing.
pub fn write_preview_png(film: &Film, path: &Path) -> Result<(), FilmError> {
    let bytes: Vec<u8> = film
        .pixels()
        .iter()
        .flat_map(|p| p.color.map(linear_to_srgb8))
        .collect();
    write_atomic(path, |writer| {
        PngEncoder::new(writer)
            .write_image(&bytes, film.width(), film.height(), ExtendedColorType::Rgb8)
            .map_err(|source| FilmError::Png {
                path: path.to_path_buf(),
                source,
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_reference_values() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        // The two segments meet at 0.0031308 → 0.04045.
        assert!((linear_to_srgb(0.003_130_8) - 0.040_45).abs() < 1e-6);
        assert!((linear_to_srgb(0.003_130_9) - 0.040_45).abs() < 1e-5);
        assert!((linear_to_srgb(0.5) - 0.735_357).abs() < 1e-5);
        assert!((linear_to_srgb(0.18) - 0.461_356).abs() < 1e-5);
        assert_eq!(linear_to_srgb(1.0), 1.0);

        assert_eq!(linear_to_srgb8(0.0), 0);
        assert_eq!(linear_to_srgb8(0.003_130_8), 10);
        assert_eq!(linear_to_srgb8(0.5), 188);
        assert_eq!(linear_to_srgb8(0.18), 118);
        assert_eq!(linear_to_srgb8(1.0), 255);
    }

    #[test]
    fn srgb_clamps_out_of_range_and_nan() {
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(7.5), 255);
        assert_eq!(linear_to_srgb8(f32::INFINITY), 255);
        assert_eq!(linear_to_srgb8(f32::NEG_INFINITY), 0);
    }

    #[test]
    fn srgb_is_monotonic() {
        let mut previous = 0.0;
        for i in 0..=10_000 {
            let v = linear_to_srgb(i as f32 / 10_000.0);
            assert!(v >= previous, "not monotonic at {i}");
            previous = v;
        }
    }
}

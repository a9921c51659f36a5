//! PNG, JPEG and WebP texture files decoded to RGBA8, the layout the renderer samples.
//!
//! A colour JPEG — nearly every JPEG a real asset carries — is decoded by zune-jpeg (the decoder
//! the `image` crate runs inside) straight into RGBA: its colour conversion writes the fourth
//! channel as it goes, where `image` decodes to RGB, copies every pixel into a second, wider
//! buffer through its generic layout cast, and copies the input first (together 13 % of the
//! CPU time of DamagedHelmet's five 2048² JPEGs). The bytes are the same either way (the tests
//! hold them equal, at widths that are not a multiple of the decoder's SIMD step too: zune-jpeg
//! before 0.5.17 misplaced those). Everything else — PNG, WebP, grey or CMYK JPEGs, and any JPEG
//! whose decode fails, so that errors read as they always did — goes through `image` with its
//! default limits.

use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;

/// The largest decoded image the fast path takes on, in bytes: `image`'s default allocation
/// limit (512 MiB), so a hostile header claiming 65535² pixels is refused as `image` refuses it.
const MAX_DECODED_BYTES: u64 = 512 * 1024 * 1024;

/// A decoded image: width, height and its pixels as RGBA8, row by row from the top.
pub struct Rgba8 {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

/// Decodes `bytes` (PNG, JPEG or WebP) to RGBA8.
pub fn decode_rgba8(bytes: &[u8]) -> Result<Rgba8, image::ImageError> {
    if let Some(decoded) = colour_jpeg(bytes) {
        return Ok(decoded);
    }
    // `into_`, not `to_`: an RGBA PNG keeps its buffer instead of being copied.
    let rgba = image::load_from_memory(bytes)?.into_rgba8();
    Ok(Rgba8 {
        width: rgba.width(),
        height: rgba.height(),
        pixels: rgba.into_raw(),
    })
}

/// A YCbCr or RGB JPEG decoded to RGBA with the options `image` gives zune-jpeg (not strict, no
/// size limit of its own); `None` for anything else, or when decoding fails.
fn colour_jpeg(bytes: &[u8]) -> Option<Rgba8> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    let options = DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(usize::MAX)
        .set_max_height(usize::MAX);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    decoder.decode_headers().ok()?;
    let (w, h) = decoder.dimensions()?;
    if !matches!(
        decoder.input_colorspace()?,
        ColorSpace::YCbCr | ColorSpace::RGB
    ) {
        return None;
    }
    let size = (w as u64).checked_mul(h as u64)?.checked_mul(4)?;
    if size == 0 || size > MAX_DECODED_BYTES {
        return None;
    }
    decoder.set_options(decoder.options().jpeg_set_out_colorspace(ColorSpace::RGBA));
    let pixels = decoder.decode().ok()?;
    if pixels.len() as u64 != size {
        return None;
    }
    Some(Rgba8 {
        width: u32::try_from(w).ok()?,
        height: u32::try_from(h).ok()?,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JPEG of `w × h` pixels encoded by `image` from a colour pattern.
    fn jpeg(w: u32, h: u32) -> Vec<u8> {
        let img = image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 255 / w.max(1)) as u8,
                (y * 255 / h.max(1)) as u8,
                ((x + y) as u8).wrapping_mul(37),
            ])
        });
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
            .encode_image(&img)
            .expect("encoding a JPEG in memory");
        out
    }

    #[test]
    fn a_colour_jpeg_decodes_to_the_bytes_image_gives() {
        for (w, h) in [(1, 1), (17, 9), (33, 7), (64, 48), (101, 3)] {
            let bytes = jpeg(w, h);
            let fast = colour_jpeg(&bytes).expect("a colour JPEG takes the fast path");
            let reference = image::load_from_memory(&bytes).expect("decodes").to_rgba8();
            assert_eq!((fast.width, fast.height), reference.dimensions());
            assert_eq!(fast.pixels, reference.into_raw(), "{w}×{h}");
        }
    }

    #[test]
    fn a_grey_jpeg_and_a_png_take_images_path_with_the_same_result() {
        let grey = image::GrayImage::from_fn(8, 8, |x, y| image::Luma([(x * 30 + y) as u8]));
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new(&mut bytes)
            .encode_image(&grey)
            .expect("encoding");
        assert!(colour_jpeg(&bytes).is_none());
        let decoded = decode_rgba8(&bytes).expect("a grey JPEG decodes");
        let reference = image::load_from_memory(&bytes).expect("decodes").to_rgba8();
        assert_eq!(decoded.pixels, reference.into_raw());

        let mut png = Vec::new();
        image::RgbaImage::from_pixel(3, 2, image::Rgba([1, 2, 3, 4]))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encoding a PNG");
        let decoded = decode_rgba8(&png).expect("a PNG decodes");
        assert_eq!((decoded.width, decoded.height), (3, 2));
        assert_eq!(&decoded.pixels[..4], &[1, 2, 3, 4]);
    }

    #[test]
    fn broken_jpegs_fail_as_image_fails_them() {
        let bytes = jpeg(16, 16);
        for cut in [2, 20, 100] {
            let ours = decode_rgba8(&bytes[..cut]).map(|d| d.pixels);
            let theirs = image::load_from_memory(&bytes[..cut]).map(|i| i.to_rgba8().into_raw());
            assert_eq!(ours.is_ok(), theirs.is_ok(), "cut at {cut}");
            match (&ours, &theirs) {
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (Ok(a), Ok(b)) => assert_eq!(a, b, "cut at {cut}"),
                _ => {}
            }
        }
        // A header claiming 65535 × 65535 pixels is refused, not allocated.
        let mut huge = bytes.clone();
        let sof = huge
            .windows(2)
            .position(|w| w == [0xFF, 0xC0])
            .expect("a baseline JPEG has a SOF0 marker");
        huge[sof + 5..sof + 9].copy_from_slice(&[0xFF, 0xFF, 0xFF, 0xFF]);
        assert!(colour_jpeg(&huge).is_none());
        assert!(decode_rgba8(&huge).is_err());
    }
}

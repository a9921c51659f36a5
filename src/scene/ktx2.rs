//! KTX2 textures with Basis Universal payloads (`KHR_texture_basisu`): ETC1S (BasisLZ) and
//! UASTC, with or without Zstandard supercompression, transcoded by the pure-Rust `basisu`
//! crate (bit-exact with the reference transcoder) to RGBA8 at load. Only the base level is
//! transcoded: the renderer builds its own mip chain from it, as it does for PNG and JPEG.
//!
//! What a hostile file can make us allocate is bounded before the transcoder allocates: the
//! declared size is checked against [`MAX_SIDE`] and against what the file's bytes can honestly
//! expand to ([`max_rgba_bytes`]).

use basisu::{DecodeFlags, SourceFormat, TargetFormat, Transcoder};

/// The 12-byte identifier every KTX2 file starts with (KTX 2.0 specification §3.1).
const KTX2_MAGIC: [u8; 12] = [
    0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A,
];

/// Largest width or height accepted (GPUs' own limit is 16 384).
pub(crate) const MAX_SIDE: u32 = 16_384;

/// RGBA bytes any KTX2 file may decode to, whatever its size (a 4096² texture).
const FLOOR_RGBA_BYTES: u64 = 64 << 20;

/// RGBA bytes per file byte beyond the floor: ETC1S of real textures expands 20–60×, a
/// flat-coloured one far more (its blocks repeat and BasisLZ codes the runs), so the ratio is
/// generous; it only stops a few bytes from declaring gigabytes.
const RGBA_BYTES_PER_FILE_BYTE: u64 = 1024;

/// Whether `bytes` start as a KTX2 file does.
pub(crate) fn is_ktx2(bytes: &[u8]) -> bool {
    bytes.starts_with(&KTX2_MAGIC)
}

/// The RGBA bytes a KTX2 file of `file_bytes` bytes may decode to.
fn max_rgba_bytes(file_bytes: usize) -> u64 {
    FLOOR_RGBA_BYTES.max((file_bytes as u64).saturating_mul(RGBA_BYTES_PER_FILE_BYTE))
}

/// A decoded texture.
#[derive(Debug)]
pub(crate) struct Rgba8Image {
    pub width: u32,
    pub height: u32,
    /// Row-major RGBA8, top row first.
    pub rgba8: Vec<u8>,
    /// The payload's codec for the load's log: `ktx2-etc1s` or `ktx2-uastc`.
    pub codec: &'static str,
}

/// Transcodes the base level of the KTX2 file `bytes` to RGBA8, or says why it cannot.
pub(crate) fn decode(bytes: &[u8]) -> Result<Rgba8Image, String> {
    check_levels(bytes)?;
    let tex =
        Transcoder::new(bytes).map_err(|e| format!("not a readable KTX2 file: {}", why(&e)))?;
    if tex.is_video() {
        return Err("a Basis video (several frames); a texture needs one image".into());
    }
    let codec = match tex.source_format() {
        SourceFormat::Etc1s => "ktx2-etc1s",
        SourceFormat::UastcLdr => "ktx2-uastc",
        other => {
            return Err(format!(
                "a {other:?} KTX2 texture; raytree reads ETC1S and UASTC (LDR) ones"
            ))
        }
    };
    let (width, height) = tex.base_dimensions();
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(format!(
            "the KTX2 image is {width}×{height} pixels; raytree reads 1 to {MAX_SIDE} per side"
        ));
    }
    let rgba_bytes = u64::from(width) * u64::from(height) * 4;
    let allowed = max_rgba_bytes(bytes.len());
    if rgba_bytes > allowed {
        return Err(format!(
            "the KTX2 image declares {width}×{height} pixels ({rgba_bytes} bytes of RGBA) from a \
             file of {} bytes; at most {allowed} bytes are decoded from it",
            bytes.len()
        ));
    }
    let info = tex
        .image_level_info(0)
        .map_err(|e| format!("KTX2 level 0: {}", why(&e)))?;
    if (info.width, info.height) != (width, height) {
        return Err(format!(
            "KTX2 level 0 is {}×{} but the header says {width}×{height}",
            info.width, info.height
        ));
    }
    let rgba = tex
        .transcode(0, TargetFormat::Rgba32, DecodeFlags::NONE)
        .map_err(|e| format!("KTX2 transcoding failed: {}", why(&e)))?;
    if rgba.len() as u64 != rgba_bytes {
        return Err(format!(
            "KTX2 transcoding gave {} bytes for {width}×{height} RGBA",
            rgba.len()
        ));
    }
    Ok(Rgba8Image {
        width,
        height,
        rgba8: rgba,
        codec,
    })
}

/// Byte offset of the level index in a KTX2 file (after the 48-byte header and the 32-byte
/// index of the data format descriptor, key/value data and supercompression global data).
const LEVEL_INDEX: usize = 80;

/// Reads the file's level index before the transcoder does: every level's declared
/// (uncompressed) size must be one the budget allows, for the transcoder allocates a level's
/// declared `uncompressedByteLength` before it inflates it.
fn check_levels(bytes: &[u8]) -> Result<(), String> {
    let u32_at = |o: usize| {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let u64_at = |o: usize| {
        bytes.get(o..o + 8).map(|b| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            u64::from_le_bytes(a)
        })
    };
    let truncated = || "not a readable KTX2 file: its header is truncated".to_string();
    let levels = u32_at(40).ok_or_else(truncated)?.max(1);
    if levels > 32 {
        return Err(format!(
            "the KTX2 file declares {levels} mip levels; at most 32 exist"
        ));
    }
    let allowed = max_rgba_bytes(bytes.len());
    for level in 0..levels as usize {
        let at = LEVEL_INDEX + level * 24;
        let length = u64_at(at + 8).ok_or_else(truncated)?;
        let uncompressed = u64_at(at + 16).ok_or_else(truncated)?;
        if length > bytes.len() as u64 {
            return Err(format!(
                "KTX2 level {level} declares {length} bytes in a file of {}",
                bytes.len()
            ));
        }
        if uncompressed > allowed {
            return Err(format!(
                "KTX2 level {level} declares {uncompressed} uncompressed bytes from a file of {} \
                 bytes; at most {allowed} bytes are decoded from it",
                bytes.len()
            ));
        }
    }
    Ok(())
}

/// The transcoder's error in words (it implements only `Debug`).
fn why(e: &basisu::Error) -> String {
    use basisu::Error;
    match e {
        Error::InvalidData => "not a Basis Universal container, or corrupt".into(),
        Error::Truncated => "truncated, or an offset out of range".into(),
        Error::Unsupported { source, target } => {
            format!("{source:?} cannot be transcoded to {target:?}")
        }
        Error::UnsupportedFeature(what) => format!("unsupported: {what}"),
        Error::VideoRequiresState => "a Basis video".into(),
        Error::InvalidImageOrLevel => "no such image or level".into(),
        Error::OutputTooSmall { needed } => format!("output too small ({needed} bytes needed)"),
        Error::ZstdRequired => "Zstandard supercompression unavailable".into(),
        other => format!("{other:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_magic_alone_is_recognised_and_a_truncated_file_is_an_error() {
        assert!(is_ktx2(&KTX2_MAGIC));
        assert!(!is_ktx2(b"\x89PNG\r\n\x1a\n"));
        let err = decode(&KTX2_MAGIC).unwrap_err();
        assert!(err.contains("KTX2"), "{err}");
    }

    #[test]
    fn the_budget_grows_with_the_file_and_has_a_floor() {
        assert_eq!(max_rgba_bytes(10), FLOOR_RGBA_BYTES);
        assert_eq!(max_rgba_bytes(1 << 20), 1 << 30);
        assert_eq!(max_rgba_bytes(usize::MAX), u64::MAX);
    }
}

//! OpenEXR ZIP scan-line blocks compressed by libdeflate on every core, handed to the `exr`
//! crate's block writer as finished chunks.
//!
//! The `exr` crate stays the format's implementation (headers, offset table, validation); only
//! the compression of each 16-line block is done here: its miniz_oxide deflate (level 4, on
//! rayon's pool) was 44 % of a 1080p bunny render's whole run (perf); libdeflate's fastest level
//! is quicker for a file 1.6 % larger, and blocks of pure background are compressed once.
//! A block is what OpenEXR's `ZIP_COMPRESSION` stores (ImfZip.cpp): the block's scan lines,
//! each holding every channel's samples for the line in the header's channel order, little
//! endian; its bytes split into the even-indexed then the odd-indexed ones; each byte replaced
//! by its difference to the previous one (+128, modulo 256); zlib over that. A block that does
//! not get smaller is stored as it is, as OpenEXR does (readers tell by the size).

use std::collections::HashMap;

use ::exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
use ::exr::block::writer::ChunksWriter;
use ::exr::meta::Headers;
use ::exr::prelude::{AnyChannels, FlatSamples};
use rayon::prelude::*;

/// Scan lines per block of OpenEXR `ZIP_COMPRESSION`.
pub(super) const LINES_PER_BLOCK: usize = 16;

/// libdeflate's level. Measured on the bunny's 1080p film (116 MB of samples, mostly
/// background): level 1 gives 5.908 MB, level 4 5.910 MB, level 6 5.878 MB, the `exr` crate's
/// miniz_oxide level 4 5.817 MB; level 1 is the fastest.
const LEVEL: i32 = 1;

/// The uncompressed bytes of the block of lines `y0..y1` of an image `width` wide with the
/// (name-sorted) `channels`.
fn block_bytes(channels: &AnyChannels<FlatSamples>, width: usize, y0: usize, y1: usize) -> Vec<u8> {
    let per_line: usize = channels
        .list
        .iter()
        .map(|c| width * sample_size(&c.sample_data))
        .sum();
    let mut out = Vec::with_capacity(per_line * (y1 - y0));
    for y in y0..y1 {
        let (a, b) = (y * width, (y + 1) * width);
        for c in &channels.list {
            match &c.sample_data {
                FlatSamples::F16(v) => v[a..b]
                    .iter()
                    .for_each(|s| out.extend_from_slice(&s.to_bits().to_le_bytes())),
                FlatSamples::F32(v) => v[a..b]
                    .iter()
                    .for_each(|s| out.extend_from_slice(&s.to_le_bytes())),
                FlatSamples::U32(v) => v[a..b]
                    .iter()
                    .for_each(|s| out.extend_from_slice(&s.to_le_bytes())),
            }
        }
    }
    out
}

fn sample_size(s: &FlatSamples) -> usize {
    match s {
        FlatSamples::F16(_) => 2,
        FlatSamples::F32(_) | FlatSamples::U32(_) => 4,
    }
}

/// OpenEXR's ZIP preprocessing of `raw`: even-indexed bytes first, then the odd-indexed ones,
/// then each byte as its difference to the one before plus 128.
fn predict(raw: &[u8]) -> Vec<u8> {
    let half = raw.len().div_ceil(2);
    let mut out = vec![0u8; raw.len()];
    let (first, second) = out.split_at_mut(half);
    for (i, pair) in raw.chunks(2).enumerate() {
        first[i] = pair[0];
        if let Some(&odd) = pair.get(1) {
            second[i] = odd;
        }
    }
    let mut previous = out.first().copied().unwrap_or(0);
    for byte in out.iter_mut().skip(1) {
        let current = *byte;
        *byte = current.wrapping_sub(previous).wrapping_add(128);
        previous = current;
    }
    out
}

/// One block compressed as OpenEXR's ZIP: zlib over the predicted bytes, or the raw bytes
/// when that is not smaller.
fn compress(raw: Vec<u8>, compressor: &mut libdeflater::Compressor) -> Vec<u8> {
    let predicted = predict(&raw);
    if predicted.is_empty() {
        return raw;
    }
    let mut out = vec![0u8; compressor.zlib_compress_bound(predicted.len())];
    match compressor.zlib_compress(&predicted, &mut out) {
        Ok(n) if n < raw.len() => {
            out.truncate(n);
            out
        }
        _ => raw,
    }
}

/// The bytes of the first pixel of lines `y0..y1` in every channel, when every pixel of those
/// lines equals it (a block of pure background): such blocks with the same value and line
/// count compress to the same bytes, so one is compressed and the rest reuse it (a third of
/// the bunny's 1080p blocks).
fn uniform_pixel(
    channels: &AnyChannels<FlatSamples>,
    width: usize,
    y0: usize,
    y1: usize,
) -> Option<Vec<u8>> {
    let (a, b) = (y0 * width, y1 * width);
    let mut first = Vec::new();
    for c in &channels.list {
        let same = match &c.sample_data {
            FlatSamples::F16(v) => {
                first.extend_from_slice(&v[a].to_bits().to_le_bytes());
                v[a..b].iter().all(|s| s.to_bits() == v[a].to_bits())
            }
            FlatSamples::F32(v) => {
                first.extend_from_slice(&v[a].to_le_bytes());
                v[a..b].iter().all(|s| s.to_bits() == v[a].to_bits())
            }
            FlatSamples::U32(v) => {
                first.extend_from_slice(&v[a].to_le_bytes());
                v[a..b].iter().all(|&s| s == v[a])
            }
        };
        if !same {
            return None;
        }
    }
    Some(first)
}

/// Writes every block of the single scan-line part with `channels` (name-sorted, as in the
/// part's header) through `writer`, compressed in parallel.
pub(super) fn write_blocks(
    writer: &mut impl ChunksWriter,
    headers: &Headers,
    channels: &AnyChannels<FlatSamples>,
    width: usize,
    height: usize,
) -> ::exr::error::UnitResult {
    debug_assert_eq!(headers.len(), 1);
    let lines = |b: usize| {
        let y0 = b * LINES_PER_BLOCK;
        (y0, (y0 + LINES_PER_BLOCK).min(height))
    };
    let count = height.div_ceil(LINES_PER_BLOCK);
    let uniform: Vec<Option<(usize, Vec<u8>)>> = (0..count)
        .into_par_iter()
        .map(|b| {
            let (y0, y1) = lines(b);
            uniform_pixel(channels, width, y0, y1).map(|p| (y1 - y0, p))
        })
        .collect();
    let compressor = || {
        libdeflater::Compressor::new(libdeflater::CompressionLvl::new(LEVEL).unwrap_or_default())
    };
    // One compressed block per distinct uniform block (usually one or two).
    let mut shared: HashMap<&(usize, Vec<u8>), Vec<u8>> = HashMap::new();
    let mut c = compressor();
    for (b, key) in uniform.iter().enumerate() {
        if let Some(key) = key {
            shared.entry(key).or_insert_with(|| {
                let (y0, y1) = lines(b);
                compress(block_bytes(channels, width, y0, y1), &mut c)
            });
        }
    }
    let varied: Vec<usize> = (0..count).filter(|&b| uniform[b].is_none()).collect();
    // A few blocks per task: compressors are made once per task, not per block.
    let compressed: Vec<Vec<u8>> = varied
        .par_chunks(4)
        .flat_map_iter(|group| {
            let mut c = compressor();
            group
                .iter()
                .map(|&b| {
                    let (y0, y1) = lines(b);
                    compress(block_bytes(channels, width, y0, y1), &mut c)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut compressed = compressed.into_iter();
    for (b, key) in uniform.iter().enumerate() {
        let pixels = match key {
            Some(key) => shared.get(key).cloned().unwrap_or_default(),
            None => compressed.next().unwrap_or_default(),
        };
        let chunk = Chunk {
            layer_index: 0,
            compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                y_coordinate: (b * LINES_PER_BLOCK) as i32,
                compressed_pixels_le: pixels,
            }),
        };
        writer.write_chunk(b, chunk)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A block deflate cannot shrink is stored as it is (readers tell by its size); one it can
    /// is zlib data.
    #[test]
    fn incompressible_blocks_are_stored_raw() {
        let mut c = libdeflater::Compressor::new(libdeflater::CompressionLvl::new(LEVEL).unwrap());
        let mut z = 0x9e37_79b9_7f4a_7c15u64;
        let noise: Vec<u8> = (0..4096)
            .map(|_| {
                z ^= z << 13;
                z ^= z >> 7;
                z ^= z << 17;
                (z >> 24) as u8
            })
            .collect();
        assert_eq!(compress(noise.clone(), &mut c), noise);
        let zeros = vec![0u8; 4096];
        let packed = compress(zeros.clone(), &mut c);
        assert!(packed.len() < 100 && packed[0] == 0x78, "zlib header");
        assert!(compress(Vec::new(), &mut c).is_empty());
    }

    /// The preprocessing inverted as the `exr` crate's reader inverts it (differences summed,
    /// halves interleaved) gives the input back, for even and odd lengths.
    #[test]
    fn prediction_is_what_a_reader_undoes() {
        for len in [0usize, 1, 2, 7, 64, 1001] {
            let raw: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let mut p = predict(&raw);
            for i in 1..p.len() {
                p[i] = p[i - 1].wrapping_add(p[i]).wrapping_sub(128);
            }
            let half = len.div_ceil(2);
            let back: Vec<u8> = (0..len)
                .map(|i| {
                    if i % 2 == 0 {
                        p[i / 2]
                    } else {
                        p[half + i / 2]
                    }
                })
                .collect();
            assert_eq!(back, raw, "length {len}");
        }
    }
}

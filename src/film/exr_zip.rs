//! OpenEXR ZIP scan-line blocks made straight from the film on every core, compressed by the
//! own zlib encoder (`deflate.rs`) and handed to the `exr` crate's block writer as finished
//! chunks.
//!
//! The `exr` crate stays the format's implementation (headers, offset table, validation); only
//! the compression of each 16-line block is done here: its miniz_oxide deflate (level 4) was
//! 44 % of a 1080p bunny render's whole run (perf); blocks of pure background are compressed
//! once.
//! A block is what OpenEXR's `ZIP_COMPRESSION` stores (ImfZip.cpp): the block's scan lines,
//! each holding every channel's samples for the line in the header's channel order, little
//! endian; its bytes split into the even-indexed then the odd-indexed ones; each byte replaced
//! by its difference to the previous one (+128, modulo 256); zlib over that. A block that does
//! not get smaller is stored as it is, as OpenEXR does (readers tell by the size).

use std::collections::HashMap;

use ::exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
use ::exr::block::writer::ChunksWriter;
use rayon::prelude::*;

use super::channels::Channel;
use super::deflate::{Encoder, MAX_DISTANCE, RUN_DISTANCES};
use super::PixelSample;

/// Scan lines per block of OpenEXR `ZIP_COMPRESSION`.
pub(super) const LINES_PER_BLOCK: usize = 16;

/// Most distances the encoder tries besides the runs: each is a byte compare per literal.
const MAX_LAYOUT_DISTANCES: usize = 12;

/// The film's pixels and the file's channels (in the header's order, sorted by name).
pub(super) struct Part<'a> {
    pub pixels: &'a [PixelSample],
    pub channels: &'a [Channel<'a>],
    pub width: usize,
    pub height: usize,
    /// The frame row of the part's first line (the data window's top): blocks are numbered
    /// by frame rows.
    pub y0: usize,
}

impl Part<'_> {
    fn lines(&self, block: usize) -> (usize, usize) {
        let y0 = block * LINES_PER_BLOCK;
        (y0, (y0 + LINES_PER_BLOCK).min(self.height))
    }

    fn bytes_per_line(&self) -> usize {
        self.channels
            .iter()
            .map(|c| self.width * c.kind.size())
            .sum()
    }

    /// Where a repeat of earlier bytes is likely in a block's split halves: runs (1, 2, 4),
    /// the same pixels of an earlier channel of the same sample size (R = G = B of anything
    /// grey; Cryptomatte's empty ranks), and the same channel of the line before.
    fn distances(&self) -> Vec<usize> {
        let mut offsets = Vec::new();
        let mut at = 0;
        for c in self.channels {
            offsets.push((at, c.kind.size()));
            at += self.width * c.kind.size() / 2;
        }
        let mut layout: Vec<usize> = Vec::new();
        for (i, &(a, size)) in offsets.iter().enumerate() {
            for &(b, other) in &offsets[..i] {
                if size == other && a - b <= MAX_DISTANCE && !RUN_DISTANCES.contains(&(a - b)) {
                    layout.push(a - b);
                }
            }
        }
        if at <= MAX_DISTANCE {
            layout.push(at);
        }
        layout.sort_unstable();
        layout.dedup();
        layout.truncate(MAX_LAYOUT_DISTANCES);
        RUN_DISTANCES.iter().copied().chain(layout).collect()
    }

    /// The first pixel's sample bits of lines `y0..y1` in every channel, when every pixel of
    /// those lines has the same ones (a block of pure background): such blocks with the same
    /// bits and line count compress to the same bytes, so one is compressed and the rest reuse
    /// it (a third of the bunny's 1080p blocks).
    fn uniform(&self, y0: usize, y1: usize, line: &mut Vec<u32>) -> Option<Vec<u32>> {
        line.resize(self.width, 0);
        let mut first = Vec::with_capacity(self.channels.len());
        for c in self.channels {
            c.bits(self.pixels, y0 * self.width, &mut line[..1]);
            let value = line[0];
            for y in y0..y1 {
                c.bits(self.pixels, y * self.width, line);
                if line.iter().any(|&b| b != value) {
                    return None;
                }
            }
            first.push(value);
        }
        Some(first)
    }

    /// The block of lines `y0..y1` as ZIP preprocesses it (before the differences): the
    /// even-indexed bytes of its scan lines, then the odd-indexed ones. Written straight from
    /// the film: sample bytes 0 and 2 go to the first half, 1 and 3 to the second.
    fn split(&self, y0: usize, y1: usize, scratch: &mut Scratch) {
        let n = self.bytes_per_line() * (y1 - y0);
        scratch.split.resize(n, 0);
        scratch.line.resize(self.width, 0);
        let (even, odd) = scratch.split.split_at_mut(n / 2);
        let mut at = 0;
        for y in y0..y1 {
            for c in self.channels {
                let bits = &mut scratch.line[..];
                c.bits(self.pixels, y * self.width, bits);
                let len = self.width * c.kind.size() / 2;
                let (e, o) = (&mut even[at..at + len], &mut odd[at..at + len]);
                if c.kind.size() == 4 {
                    for ((e, o), &b) in e.chunks_exact_mut(2).zip(o.chunks_exact_mut(2)).zip(&*bits)
                    {
                        let [b0, b1, b2, b3] = b.to_le_bytes();
                        e.copy_from_slice(&[b0, b2]);
                        o.copy_from_slice(&[b1, b3]);
                    }
                } else {
                    for ((e, o), &b) in e.iter_mut().zip(o.iter_mut()).zip(&*bits) {
                        let [b0, b1, _, _] = b.to_le_bytes();
                        *e = b0;
                        *o = b1;
                    }
                }
                at += len;
            }
        }
    }

    /// Block `b` compressed as OpenEXR's ZIP: zlib over the differences of the split bytes,
    /// or the plain bytes when that is not smaller.
    fn compress(&self, b: usize, distances: &[usize], scratch: &mut Scratch) -> Vec<u8> {
        let (y0, y1) = self.lines(b);
        self.split(y0, y1, scratch);
        let split = &scratch.split;
        if split.is_empty() {
            return Vec::new();
        }
        predict(split, &mut scratch.predicted);
        let out = scratch.encoder.zlib(&scratch.predicted, distances);
        if out.len() < split.len() {
            return out;
        }
        // Stored as it is: the halves interleaved back.
        let (even, odd) = split.split_at(split.len() / 2);
        even.iter().zip(odd).flat_map(|(&e, &o)| [e, o]).collect()
    }
}

/// Buffers one compressing task reuses from block to block.
#[derive(Default)]
struct Scratch {
    line: Vec<u32>,
    split: Vec<u8>,
    predicted: Vec<u8>,
    encoder: Encoder,
}

/// OpenEXR's ZIP predictor over the split bytes: each byte as its difference to the one
/// before, plus 128 (the first stays).
fn predict(split: &[u8], out: &mut Vec<u8>) {
    out.resize(split.len(), 0);
    out[0] = split[0];
    for (p, (&now, &before)) in out[1..].iter_mut().zip(split[1..].iter().zip(split)) {
        *p = now.wrapping_sub(before).wrapping_add(128);
    }
}

/// Writes every block of the scan-line `part`, the file's part number `layer_index`, through
/// `writer`, compressed in parallel.
pub(super) fn write_blocks(
    writer: &mut impl ChunksWriter,
    part: &Part,
    layer_index: usize,
) -> ::exr::error::UnitResult {
    let count = part.height.div_ceil(LINES_PER_BLOCK);
    let distances = part.distances();
    let uniform: Vec<Option<(usize, Vec<u32>)>> = (0..count)
        .into_par_iter()
        .map_init(Vec::new, |line, b| {
            let (y0, y1) = part.lines(b);
            part.uniform(y0, y1, line).map(|p| (y1 - y0, p))
        })
        .collect();
    // One compressed block per distinct uniform block (usually one or two).
    let mut shared: HashMap<&(usize, Vec<u32>), Vec<u8>> = HashMap::new();
    let mut scratch = Scratch::default();
    for (b, key) in uniform.iter().enumerate() {
        if let Some(key) = key {
            shared
                .entry(key)
                .or_insert_with(|| part.compress(b, &distances, &mut scratch));
        }
    }
    let varied: Vec<usize> = (0..count).filter(|&b| uniform[b].is_none()).collect();
    let compressed: Vec<Vec<u8>> = varied
        .par_iter()
        .map_init(Scratch::default, |scratch, &b| {
            part.compress(b, &distances, scratch)
        })
        .collect();
    let mut compressed = compressed.into_iter();
    for (b, key) in uniform.iter().enumerate() {
        let pixels = match key {
            Some(key) => shared.get(key).cloned().unwrap_or_default(),
            None => compressed.next().unwrap_or_default(),
        };
        let chunk = Chunk {
            layer_index,
            compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                y_coordinate: (part.y0 + b * LINES_PER_BLOCK) as i32,
                compressed_pixels_le: pixels,
            }),
        };
        writer.write_chunk(b, chunk)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::channels::{Data, Field, Kind};
    use super::*;

    fn noisy_film(width: usize, height: usize) -> Vec<PixelSample> {
        let mut z = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            z ^= z << 13;
            z ^= z >> 7;
            z ^= z << 17;
            z
        };
        (0..width * height)
            .map(|_| PixelSample {
                color: [0.0; 3].map(|_: f32| f32::from_bits(next() as u32)),
                alpha: f32::from_bits(next() as u32),
                object_id: next() as u32,
                ..PixelSample::EMPTY
            })
            .collect()
    }

    fn channels() -> Vec<Channel<'static>> {
        [
            ("A", Kind::F16, Field::Alpha),
            ("B", Kind::F32, Field::Blue),
            ("G", Kind::F32, Field::Green),
            ("R", Kind::F32, Field::Red),
            ("objectId", Kind::U32, Field::ObjectId),
        ]
        .into_iter()
        .map(|(name, kind, f)| Channel {
            name: name.into(),
            kind,
            data: Data::Pixel(f),
        })
        .collect()
    }

    /// The block's bytes as OpenEXR lays them out: line by line, channel by channel, sample
    /// by sample, little endian.
    fn raw_block(part: &Part, y0: usize, y1: usize) -> Vec<u8> {
        let mut out = Vec::new();
        let mut bits = vec![0u32; part.width];
        for y in y0..y1 {
            for c in part.channels {
                c.bits(part.pixels, y * part.width, &mut bits);
                for b in &bits {
                    out.extend_from_slice(&b.to_le_bytes()[..c.kind.size()]);
                }
            }
        }
        out
    }

    /// The split halves interleaved are the raw block, for f16, f32 and u32 channels and a
    /// short last block.
    #[test]
    fn split_halves_are_the_raw_blocks_even_and_odd_bytes() {
        let (width, height) = (37, 21);
        let pixels = noisy_film(width, height);
        let channels = channels();
        let part = Part {
            pixels: &pixels,
            channels: &channels,
            width,
            height,
            y0: 0,
        };
        let mut scratch = Scratch::default();
        for b in 0..2 {
            let (y0, y1) = part.lines(b);
            part.split(y0, y1, &mut scratch);
            let raw = raw_block(&part, y0, y1);
            let (even, odd) = scratch.split.split_at(raw.len() / 2);
            let back: Vec<u8> = even.iter().zip(odd).flat_map(|(&e, &o)| [e, o]).collect();
            assert_eq!(back, raw, "block {b}");
        }
    }

    /// A block deflate cannot shrink is stored as it is (readers tell by its size); a flat one
    /// is zlib data that inflates to the predicted bytes.
    #[test]
    fn incompressible_blocks_are_stored_raw() {
        let (width, height) = (64, 16);
        let pixels = noisy_film(width, height);
        // 32-bit channels of random bits only (f16 of random floats is often 0 or infinity).
        let channels: Vec<Channel> = channels()
            .into_iter()
            .filter(|c| c.kind != Kind::F16)
            .collect();
        let part = Part {
            pixels: &pixels,
            channels: &channels,
            width,
            height,
            y0: 0,
        };
        let mut scratch = Scratch::default();
        let stored = part.compress(0, &part.distances(), &mut scratch);
        assert_eq!(stored, raw_block(&part, 0, 16));
        let flat = vec![PixelSample::EMPTY; width * height];
        let part = Part {
            pixels: &flat,
            ..part
        };
        let packed = part.compress(0, &part.distances(), &mut scratch);
        assert!(packed.len() < 100 && packed[0] == 0x78, "zlib header");
    }

    /// The layout's distances: runs, R→G→B one channel apart (f32 here), the line.
    #[test]
    fn distances_follow_the_channel_layout() {
        let pixels = vec![PixelSample::EMPTY; 100 * 16];
        let channels = channels();
        let part = Part {
            pixels: &pixels,
            channels: &channels,
            width: 100,
            height: 16,
            y0: 0,
        };
        // Half-space offsets: A 0 (f16), B 100, G 300, R 500, objectId 700, line 900.
        assert_eq!(part.distances(), [1, 2, 4, 200, 400, 600, 900]);
    }

    /// The preprocessing inverted as the `exr` crate's reader inverts it (differences summed)
    /// gives the split bytes back.
    #[test]
    fn prediction_is_what_a_reader_undoes() {
        for len in [1usize, 2, 7, 64, 1001] {
            let split: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let mut p = Vec::new();
            predict(&split, &mut p);
            for i in 1..p.len() {
                p[i] = p[i - 1].wrapping_add(p[i]).wrapping_sub(128);
            }
            assert_eq!(p, split, "length {len}");
        }
    }
}

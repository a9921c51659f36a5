//! A zlib (RFC 1950/1951) encoder for OpenEXR ZIP blocks, several times faster than a general
//! deflate on them.
//!
//! After OpenEXR's ZIP preprocessing (byte halves + differences, see `exr_zip`) a render's
//! block is two kinds of bytes: long runs where the image is flat (background, a matte's
//! constant id, coverage 1, empty Cryptomatte ranks: a repeat at distance 1 for 16-bit and zero
//! data, 2 for 32-bit constants), repeats of another channel's samples of the same pixels (R,
//! G and B of anything grey, the albedo's channels, empty Cryptomatte ranks) at distances the
//! channel layout gives, and noise-like residuals of shaded pixels where a general matcher's
//! hash lookups rarely find anything. So this encoder looks for repeats only at the distances
//! it is given (8 bytes compared at a time; a run costs one token per 258 bytes) and codes
//! everything else as literals with Huffman codes fitted to each stretch of ~32 K tokens. On
//! the bunny's 1080p film it writes a smaller file than libdeflate's fastest level, in less
//! time (figures in the README). Any zlib reader decodes it; the unit tests decode with
//! libdeflate and with the `exr` crate's inflate.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Distances tried for a repeat whatever the layout: runs of 8-, 16- and 32-bit values.
pub(super) const RUN_DISTANCES: [usize; 3] = [1, 2, 4];
/// The farthest a deflate match can reach back.
pub(super) const MAX_DISTANCE: usize = 32768;
/// Literals in a row after which only every fourth position is searched.
const SKIP_AFTER: usize = 16;
/// Shortest and longest deflate match.
const MIN_MATCH: usize = 3;
const MAX_MATCH: usize = 258;
/// Tokens per deflate block: small enough for the codes to follow the data's changes (a line
/// holds every channel in turn), large enough that each block's code tables (~60 bytes) are
/// negligible.
const TOKENS_PER_BLOCK: usize = 1 << 15;
/// Longest code deflate allows for literals/lengths/distances, and for code lengths.
const MAX_CODE_BITS: usize = 15;
const MAX_CODE_LENGTH_BITS: usize = 7;
const END_OF_BLOCK: usize = 256;
/// A token is a literal byte, or `MATCH | length << 16 | (distance − 1)`.
const MATCH: u32 = 1 << 31;
/// The order in which the code-length code's lengths are stored (RFC 1951 §3.2.7).
const CODE_LENGTH_ORDER: [usize; 19] = [
    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
];
/// Base lengths and extra bits of length symbols 257..=285.
const LENGTH_BASE: [u16; 29] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131,
    163, 195, 227, 258,
];
const LENGTH_EXTRA: [u8; 29] = [
    0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
];
/// Base distances and extra bits of distance symbols 0..=29.
const DISTANCE_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
    2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
];
const DISTANCE_EXTRA: [u8; 30] = [
    0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13,
    13,
];

/// Reusable state of one encoding thread (the token buffer; each stream's output is a new
/// buffer handed to the caller).
#[derive(Default)]
pub(super) struct Encoder {
    tokens: Vec<u32>,
    bits: BitWriter,
}

impl Encoder {
    /// `data` as a zlib stream, with repeats looked for at `distances` (ascending, each
    /// 1..=32768).
    pub(super) fn zlib(&mut self, data: &[u8], distances: &[usize]) -> Vec<u8> {
        self.bits.out.clear();
        // CMF: deflate, 32 K window; FLG: fastest level, no dictionary, header check (0x7801 is a
        // multiple of 31).
        self.bits.out.extend_from_slice(&[0x78, 0x01]);
        let mut start = 0;
        loop {
            let end = self.tokenize(data, start, distances);
            let last = end == data.len();
            self.write_block(last);
            if last {
                break;
            }
            start = end;
        }
        self.bits.flush_to_byte();
        let mut out = std::mem::take(&mut self.bits.out);
        out.extend_from_slice(&libdeflater::adler32(data).to_be_bytes());
        out
    }

    /// Fills `self.tokens` from `data[start..]` (repeats may reach back before `start`); returns
    /// where it stopped.
    fn tokenize(&mut self, data: &[u8], start: usize, distances: &[usize]) -> usize {
        self.tokens.clear();
        let mut i = start;
        let mut misses = 0usize;
        while i < data.len() && self.tokens.len() < TOKENS_PER_BLOCK {
            let limit = (data.len() - i).min(MAX_MATCH);
            // Nearest first (the cheapest code); a repeat as long as allowed ends the search,
            // which inside a run is at the first or second try.
            let mut best = (0, 0);
            // After a stretch of literals (shaded pixels' noise), look only at every fourth
            // byte: a repeat starting in between is still found a byte or three later.
            if limit >= MIN_MATCH && (misses < SKIP_AFTER || misses % 4 == 0) {
                let here = data[i];
                for &d in distances {
                    if d <= i && data[i - d] == here {
                        let n = match_length(data, i, d, limit);
                        if n > best.0 {
                            best = (n, d);
                            if n == limit {
                                break;
                            }
                        }
                    }
                }
            }
            if best.0 >= MIN_MATCH {
                self.tokens
                    .push(MATCH | (best.0 as u32) << 16 | (best.1 as u32 - 1));
                i += best.0;
                misses = 0;
            } else {
                self.tokens.push(data[i] as u32);
                i += 1;
                misses += 1;
            }
        }
        i
    }

    /// Writes `self.tokens` as one deflate block with codes fitted to them.
    fn write_block(&mut self, last: bool) {
        let mut literal_freq = [0u32; 286];
        let mut distance_freq = [0u32; 30];
        for &t in &self.tokens {
            if t & MATCH == 0 {
                literal_freq[t as usize] += 1;
            } else {
                let (length, distance) = unpack(t);
                literal_freq[257 + length_symbol(length)] += 1;
                distance_freq[distance_symbol(distance)] += 1;
            }
        }
        literal_freq[END_OF_BLOCK] += 1;
        let literal_lengths = code_lengths(&literal_freq, MAX_CODE_BITS);
        let distance_lengths = code_lengths(&distance_freq, MAX_CODE_BITS);
        let literal_codes = canonical_codes(&literal_lengths);
        let distance_codes = canonical_codes(&distance_lengths);

        let bits = &mut self.bits;
        bits.put(u64::from(last), 1);
        bits.put(2, 2); // dynamic Huffman codes
        write_code_lengths(bits, &literal_lengths, &distance_lengths);
        for &t in &self.tokens {
            if t & MATCH == 0 {
                let s = t as usize;
                bits.put(literal_codes[s] as u64, literal_lengths[s] as u32);
            } else {
                let (length, distance) = unpack(t);
                let ls = length_symbol(length);
                let ds = distance_symbol(distance);
                // Length (code ≤ 15 bits + 5 extra) and distance (≤ 15 + 13) as two puts of at
                // most 28 bits each: a match is up to 48 bits, more than the writer's 64-bit
                // accumulator takes on top of the 31 bits it may hold.
                let length_bits = literal_codes[257 + ls] as u64
                    | ((length - LENGTH_BASE[ls] as usize) as u64) << literal_lengths[257 + ls];
                bits.put(
                    length_bits,
                    literal_lengths[257 + ls] as u32 + LENGTH_EXTRA[ls] as u32,
                );
                let distance_bits = distance_codes[ds] as u64
                    | ((distance - DISTANCE_BASE[ds] as usize) as u64) << distance_lengths[ds];
                bits.put(
                    distance_bits,
                    distance_lengths[ds] as u32 + DISTANCE_EXTRA[ds] as u32,
                );
            }
        }
        bits.put(
            literal_codes[END_OF_BLOCK] as u64,
            literal_lengths[END_OF_BLOCK] as u32,
        );
    }
}

/// How many bytes from `i` (at most `limit`) equal those `d` before them.
#[inline]
fn match_length(data: &[u8], i: usize, d: usize, limit: usize) -> usize {
    let (now, before) = (&data[i..i + limit], &data[i - d..i - d + limit]);
    let mut n = 0;
    for (a, b) in now.chunks_exact(8).zip(before.chunks_exact(8)) {
        let x = word(a) ^ word(b);
        if x != 0 {
            return n + (x.trailing_zeros() / 8) as usize;
        }
        n += 8;
    }
    n + now[n..]
        .iter()
        .zip(&before[n..])
        .take_while(|(a, b)| a == b)
        .count()
}

#[inline]
fn word(bytes: &[u8]) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(bytes);
    u64::from_le_bytes(w)
}

fn unpack(t: u32) -> (usize, usize) {
    (((t >> 16) & 0x1ff) as usize, (t & 0xffff) as usize + 1)
}

/// Index (0..29) of the length symbol for a match of `length` bytes.
fn length_symbol(length: usize) -> usize {
    LENGTH_BASE.partition_point(|&b| b as usize <= length) - 1
}

/// Distance symbol (0..30) of `distance`.
fn distance_symbol(distance: usize) -> usize {
    DISTANCE_BASE.partition_point(|&b| b as usize <= distance) - 1
}

/// Huffman code lengths for `freq`, none longer than `max_bits`. Every decoder accepts the
/// result: at least two symbols get a code (a lone symbol is paired with a neighbour), so the
/// code is always complete.
fn code_lengths(freq: &[u32], max_bits: usize) -> Vec<u8> {
    let mut lengths = vec![0u8; freq.len()];
    let mut used: Vec<usize> = (0..freq.len()).filter(|&s| freq[s] > 0).collect();
    while used.len() < 2 {
        let extra = (0..freq.len()).find(|s| !used.contains(s)).unwrap_or(0);
        used.push(extra);
    }
    // Huffman's tree over the used symbols (parents of leaves and inner nodes), by frequency.
    let weight = |s: usize| u64::from(freq[s].max(1));
    let mut heap: BinaryHeap<Reverse<(u64, usize)>> = used
        .iter()
        .enumerate()
        .map(|(node, &s)| Reverse((weight(s), node)))
        .collect();
    let mut parent = vec![usize::MAX; used.len()];
    while heap.len() > 1 {
        let (Some(Reverse((wa, a))), Some(Reverse((wb, b)))) = (heap.pop(), heap.pop()) else {
            break;
        };
        let node = parent.len();
        parent.push(usize::MAX);
        parent[a] = node;
        parent[b] = node;
        heap.push(Reverse((wa + wb, node)));
    }
    let mut depth = vec![0usize; parent.len()];
    for node in (0..parent.len()).rev() {
        if parent[node] != usize::MAX {
            depth[node] = depth[parent[node]] + 1;
        }
    }
    // Count codes per length, then shorten the longest ones until they fit (as miniz does:
    // lengths past the limit are clamped and the Kraft sum is repaired by lengthening codes).
    let mut count = vec![0usize; 64];
    for node in 0..used.len() {
        count[depth[node].min(63)] += 1;
    }
    for l in max_bits + 1..count.len() {
        count[max_bits] += count[l];
        count[l] = 0;
    }
    let kraft = |count: &[usize]| -> usize {
        (1..=max_bits)
            .map(|l| count[l] << (max_bits - l))
            .sum::<usize>()
    };
    let mut total = kraft(&count);
    while total > 1 << max_bits {
        count[max_bits] -= 1;
        if let Some(l) = (1..max_bits).rev().find(|&l| count[l] > 0) {
            count[l] -= 1;
            count[l + 1] += 2;
        }
        total -= 1;
    }
    // Shortest codes to the most frequent symbols.
    let mut by_freq = used;
    by_freq.sort_by_key(|&s| (Reverse(freq[s]), s));
    let mut next = by_freq.into_iter();
    for (l, &n) in count.iter().enumerate().take(max_bits + 1).skip(1) {
        for s in next.by_ref().take(n) {
            lengths[s] = l as u8;
        }
    }
    lengths
}

/// Canonical codes for `lengths` (RFC 1951 §3.2.2), bit-reversed for LSB-first output.
fn canonical_codes(lengths: &[u8]) -> Vec<u16> {
    let mut count = [0u16; 16];
    for &l in lengths {
        count[l as usize] += 1;
    }
    count[0] = 0;
    let mut next = [0u16; 16];
    let mut code = 0u16;
    for bits in 1..16 {
        code = (code + count[bits - 1]) << 1;
        next[bits] = code;
    }
    lengths
        .iter()
        .map(|&l| {
            if l == 0 {
                return 0;
            }
            let c = next[l as usize];
            next[l as usize] += 1;
            c.reverse_bits() >> (16 - l)
        })
        .collect()
}

/// The dynamic block header: HLIT, HDIST, HCLEN, the code-length code and the run-length coded
/// lengths of both codes.
fn write_code_lengths(bits: &mut BitWriter, literal: &[u8], distance: &[u8]) {
    let hlit = 257.max(literal.iter().rposition(|&l| l > 0).map_or(0, |p| p + 1));
    let hdist = 1.max(distance.iter().rposition(|&l| l > 0).map_or(0, |p| p + 1));
    let all: Vec<u8> = literal[..hlit]
        .iter()
        .chain(&distance[..hdist])
        .copied()
        .collect();
    // (symbol, extra bits value, extra bit count)
    let mut symbols: Vec<(u8, u8, u8)> = Vec::new();
    let mut i = 0;
    while i < all.len() {
        let l = all[i];
        let run = all[i..].iter().take_while(|&&x| x == l).count();
        if l == 0 && run >= 3 {
            let n = run.min(138);
            if n <= 10 {
                symbols.push((17, (n - 3) as u8, 3));
            } else {
                symbols.push((18, (n - 11) as u8, 7));
            }
            i += n;
        } else if l != 0 && run >= 4 {
            symbols.push((l, 0, 0));
            let n = (run - 1).min(6);
            symbols.push((16, (n - 3) as u8, 2));
            i += 1 + n;
        } else {
            symbols.push((l, 0, 0));
            i += 1;
        }
    }
    let mut freq = [0u32; 19];
    for &(s, _, _) in &symbols {
        freq[s as usize] += 1;
    }
    let lengths = code_lengths(&freq, MAX_CODE_LENGTH_BITS);
    let codes = canonical_codes(&lengths);
    let hclen = 4.max(
        CODE_LENGTH_ORDER
            .iter()
            .rposition(|&s| lengths[s] > 0)
            .map_or(0, |p| p + 1),
    );
    bits.put((hlit - 257) as u64, 5);
    bits.put((hdist - 1) as u64, 5);
    bits.put((hclen - 4) as u64, 4);
    for &s in &CODE_LENGTH_ORDER[..hclen] {
        bits.put(lengths[s] as u64, 3);
    }
    for (s, extra, n) in symbols {
        bits.put(codes[s as usize] as u64, lengths[s as usize] as u32);
        bits.put(extra as u64, n as u32);
    }
}

/// Bits written least significant first, as deflate packs them.
#[derive(Default)]
struct BitWriter {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl BitWriter {
    /// Appends the low `n` (≤ 32) bits of `value`. The accumulator holds up to 31 bits
    /// between calls, so 33 more would push bits out of its 64.
    #[inline]
    fn put(&mut self, value: u64, n: u32) {
        assert!(n <= 32, "at most 32 bits at a time");
        debug_assert!(value >> n == 0);
        self.acc |= value << self.n;
        self.n += n;
        if self.n >= 32 {
            self.out.extend_from_slice(&(self.acc as u32).to_le_bytes());
            self.acc >>= 32;
            self.n -= 32;
        }
    }

    fn flush_to_byte(&mut self) {
        while self.n > 0 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n = self.n.saturating_sub(8);
        }
        self.acc = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip(data: &[u8]) -> usize {
        let packed = Encoder::default().zlib(data, &[1, 2, 4, 300, MAX_DISTANCE]);
        let mut out = vec![0u8; data.len()];
        let n = libdeflater::Decompressor::new()
            .zlib_decompress(&packed, &mut out)
            .expect("libdeflate decodes it");
        assert_eq!(n, data.len());
        assert!(out == data, "round trip of {} bytes", data.len());
        // The `exr` crate's own inflate must read it too.
        let back = zune_inflate::DeflateDecoder::new(&packed)
            .decode_zlib()
            .expect("zune-inflate decodes it");
        assert!(back == data);
        packed.len()
    }

    fn noise(len: usize, seed: u64) -> Vec<u8> {
        let mut z = seed | 1;
        (0..len)
            .map(|_| {
                z ^= z << 13;
                z ^= z >> 7;
                z ^= z << 17;
                (z >> 24) as u8
            })
            .collect()
    }

    /// Matches whose length and distance codes are both 15 bits long, with the most extra bits
    /// (a 48-bit token), decode at every bit position the writer can be at. They once went
    /// into the 64-bit accumulator in one piece, and where it held more than 16 bits already
    /// the top bits were lost: OpenEXR's zlib refused the bunny's blocks ("incorrect data
    /// check") while readers that skip the checksum read wrong pixels.
    #[test]
    fn longest_codes_with_most_extra_bits_decode() {
        // Distance symbols used 1, 2, 4, … times make Huffman's tree a chain, so the rarest
        // distance symbol's code is 15 bits long (clamped from 16); a length symbol used once
        // among many literals and matches gets a 15-bit code too.
        let base = noise(40_000, 11);
        for offset in 0..40 {
            let mut enc = Encoder::default();
            let mut data = base[..32_768 + offset].to_vec();
            enc.tokens = data.iter().map(|&b| u32::from(b)).collect();
            let mut add_match = |enc: &mut Encoder, length: usize, distance: usize| {
                for _ in 0..length {
                    data.push(data[data.len() - distance]);
                }
                enc.tokens
                    .push(MATCH | (length as u32) << 16 | (distance as u32 - 1));
            };
            for (symbol, &distance) in DISTANCE_BASE.iter().enumerate().take(29).skip(13) {
                for _ in 0..1usize << (28 - symbol) {
                    add_match(&mut enc, 3, distance as usize);
                }
            }
            // The rarest: length 257 (symbol 284, 5 extra bits), distance 32768 (symbol 29,
            // 13 extra bits).
            add_match(&mut enc, 257, 32_768);
            enc.bits.out.clear();
            enc.write_block(true);
            enc.bits.flush_to_byte();
            let lengths = code_lengths(
                &{
                    let mut f = [0u32; 30];
                    for &t in &enc.tokens {
                        if t & MATCH != 0 {
                            f[distance_symbol(unpack(t).1)] += 1;
                        }
                    }
                    f
                },
                MAX_CODE_BITS,
            );
            assert_eq!(lengths[29], 15, "the case this test is for: {lengths:?}");
            let mut out = vec![0u8; data.len()];
            let n = libdeflater::Decompressor::new()
                .deflate_decompress(&enc.bits.out, &mut out)
                .expect("libdeflate decodes it");
            assert!(n == data.len() && out == data, "offset {offset}");
        }
    }

    /// Empty, tiny, constant, periodic, noisy, skewed and mixed inputs decode to themselves,
    /// across block boundaries (more than 32 K tokens).
    #[test]
    fn every_kind_of_input_round_trips() {
        roundtrip(&[]);
        roundtrip(&[7]);
        roundtrip(&[1, 2]);
        roundtrip(&[5, 5, 5, 5]);
        assert!(roundtrip(&vec![128u8; 1 << 20]) < 20_000);
        let periodic: Vec<u8> = (0..300_000).map(|i| [17u8, 239][i % 2]).collect();
        assert!(roundtrip(&periodic) < 5_000);
        let quad: Vec<u8> = (0..300_000).map(|i| [1u8, 2, 3, 4][i % 4]).collect();
        assert!(roundtrip(&quad) < 5_000);
        let n = noise(200_000, 3);
        let packed = roundtrip(&n);
        assert!(packed < n.len() + n.len() / 50, "noise barely grows");
        // Residual-like: mostly near 128, occasionally far.
        let skewed: Vec<u8> = noise(200_000, 9)
            .iter()
            .map(|&b| if b < 230 { 126 + b % 5 } else { b })
            .collect();
        assert!(roundtrip(&skewed) < skewed.len() / 2);
        let mut mixed = Vec::new();
        for k in 0..50 {
            mixed.extend(std::iter::repeat_n(k as u8, 1000 + k * 37));
            mixed.extend(noise(500 + k * 11, k as u64));
        }
        roundtrip(&mixed);
        // A far repeat (the distance given) is found.
        let far: Vec<u8> = noise(300, 5).repeat(400);
        assert!(roundtrip(&far) < 2_000);
        // One symbol only, and many distinct ones with wildly different frequencies.
        roundtrip(&vec![0u8; 100_000]);
        let steep: Vec<u8> = (0..100_000u32)
            .map(|i| (i.trailing_zeros().min(20) * 12) as u8)
            .collect();
        roundtrip(&steep);
    }

    /// Frequencies spread as Fibonacci numbers give a Huffman tree deeper than deflate allows;
    /// the lengths come out limited and still a complete code.
    #[test]
    fn code_lengths_are_limited_and_complete() {
        let mut freq = vec![0u32; 286];
        let (mut a, mut b) = (1u32, 1u32);
        for f in freq.iter_mut().take(30) {
            *f = a;
            (a, b) = (b, a.saturating_add(b));
        }
        for max in [7usize, 15] {
            let lengths = code_lengths(&freq[..if max == 7 { 19 } else { 286 }], max);
            assert!(lengths.iter().all(|&l| l as usize <= max));
            let kraft: f64 = lengths
                .iter()
                .filter(|&&l| l > 0)
                .map(|&l| 0.5f64.powi(l as i32))
                .sum();
            assert!((kraft - 1.0).abs() < 1e-12, "complete code, max {max}");
        }
        let lone = code_lengths(&[0, 5, 0], 15);
        assert_eq!(lone.iter().filter(|&&l| l == 1).count(), 2);
    }

    #[test]
    fn length_and_distance_symbols_follow_the_tables() {
        assert_eq!(length_symbol(3), 0);
        assert_eq!(length_symbol(10), 7);
        assert_eq!(length_symbol(11), 8);
        assert_eq!(length_symbol(12), 8);
        assert_eq!(length_symbol(257), 27);
        assert_eq!(length_symbol(258), 28);
        assert_eq!(distance_symbol(1), 0);
        assert_eq!(distance_symbol(4), 3);
        assert_eq!(distance_symbol(5), 4);
        assert_eq!(distance_symbol(32768), 29);
    }
}

//! The channels of an EXR file as views of the film: which value of each pixel a channel
//! holds and in which sample type, read line by line without copying the film first.

use ::exr::prelude::{f16, FlatSamples};
use half::slice::HalfFloatSliceExt;
use rayon::prelude::*;

use super::PixelSample;

/// A value every pixel of the film has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Field {
    Red,
    Green,
    Blue,
    Alpha,
    Depth,
    NormalX,
    NormalY,
    NormalZ,
    AlbedoR,
    AlbedoG,
    AlbedoB,
    ObjectId,
    MaterialId,
    TreeDepth,
}

impl Field {
    #[inline]
    fn float(self, p: &PixelSample) -> f32 {
        match self {
            Field::Red => p.color[0],
            Field::Green => p.color[1],
            Field::Blue => p.color[2],
            Field::Alpha => p.alpha,
            Field::Depth => p.depth,
            Field::NormalX => p.normal[0],
            Field::NormalY => p.normal[1],
            Field::NormalZ => p.normal[2],
            Field::AlbedoR => p.albedo[0],
            Field::AlbedoG => p.albedo[1],
            Field::AlbedoB => p.albedo[2],
            Field::ObjectId | Field::MaterialId | Field::TreeDepth => 0.0,
        }
    }

    #[inline]
    fn uint(self, p: &PixelSample) -> u32 {
        match self {
            Field::ObjectId => p.object_id,
            Field::MaterialId => p.material_id,
            Field::TreeDepth => p.tree_depth,
            _ => 0,
        }
    }
}

/// A channel's sample type in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    F16,
    F32,
    U32,
}

impl Kind {
    /// The kind of `samples`.
    pub(super) fn of(samples: &FlatSamples) -> Kind {
        match samples {
            FlatSamples::F16(_) => Kind::F16,
            FlatSamples::F32(_) => Kind::F32,
            FlatSamples::U32(_) => Kind::U32,
        }
    }

    /// Bytes per sample.
    pub(super) fn size(self) -> usize {
        match self {
            Kind::F16 => 2,
            Kind::F32 | Kind::U32 => 4,
        }
    }
}

/// Where a channel's samples come from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Data<'a> {
    /// A field of every film pixel (floats converted to the channel's kind).
    Pixel(Field),
    /// Channel `slot` of a Cryptomatte layer.
    Ranks(&'a super::cryptomatte::CryptoLayer, usize),
    /// Samples read from files (a merge): already of the channel's kind.
    Flat(&'a FlatSamples),
}

/// One channel of the file.
#[derive(Debug, Clone)]
pub(super) struct Channel<'a> {
    pub name: String,
    pub kind: Kind,
    pub data: Data<'a>,
}

impl Channel<'_> {
    /// The sample bits of pixels `range` of `pixels` into `out` (f16 in the low 16 bits).
    #[inline]
    pub(super) fn bits(&self, pixels: &[PixelSample], start: usize, out: &mut [u32]) {
        let n = out.len();
        match (self.data, self.kind) {
            (Data::Pixel(f), Kind::U32) => {
                for (o, p) in out.iter_mut().zip(&pixels[start..start + n]) {
                    *o = f.uint(p);
                }
            }
            (Data::Pixel(f), Kind::F32) => {
                for (o, p) in out.iter_mut().zip(&pixels[start..start + n]) {
                    *o = f.float(p).to_bits();
                }
            }
            (Data::Pixel(f), Kind::F16) => {
                halves(out, |k| f.float(&pixels[start + k]));
            }
            (Data::Flat(samples), _) => match samples {
                FlatSamples::F16(v) => {
                    for (o, x) in out.iter_mut().zip(&v[start..start + n]) {
                        *o = u32::from(x.to_bits());
                    }
                }
                FlatSamples::F32(v) => {
                    for (o, x) in out.iter_mut().zip(&v[start..start + n]) {
                        *o = x.to_bits();
                    }
                }
                FlatSamples::U32(v) => out.copy_from_slice(&v[start..start + n]),
            },
            (Data::Ranks(l, slot), Kind::F16) => halves(out, |k| l.value(start + k, slot)),
            (Data::Ranks(l, slot), _) => {
                for (o, &i) in out.iter_mut().zip(&l.index[start..start + n]) {
                    *o = match i {
                        0 => 0,
                        i => l.values[i as usize - 1][slot].to_bits(),
                    };
                }
            }
        }
    }

    /// Every sample of the channel, for the `exr` crate's own encoders (PIZ, uncompressed).
    pub(super) fn flat_samples(&self, pixels: &[PixelSample]) -> FlatSamples {
        let n = match self.data {
            Data::Pixel(_) => pixels.len(),
            Data::Ranks(l, _) => l.index.len(),
            Data::Flat(samples) => return samples.clone(),
        };
        let mut bits = vec![0u32; n];
        bits.par_chunks_mut(1 << 14)
            .enumerate()
            .for_each(|(k, chunk)| self.bits(pixels, k << 14, chunk));
        match self.kind {
            Kind::U32 => FlatSamples::U32(bits),
            Kind::F32 => FlatSamples::F32(bits.into_iter().map(f32::from_bits).collect()),
            Kind::F16 => {
                FlatSamples::F16(bits.into_iter().map(|b| f16::from_bits(b as u16)).collect())
            }
        }
    }

    /// An empty buffer of the channel's type: enough for the `exr` crate to describe it in the
    /// header when the blocks are written here.
    pub(super) fn empty_samples(&self) -> FlatSamples {
        match self.kind {
            Kind::U32 => FlatSamples::U32(Vec::new()),
            Kind::F32 => FlatSamples::F32(Vec::new()),
            Kind::F16 => FlatSamples::F16(Vec::new()),
        }
    }
}

/// `out[k]` = the f16 bits of `value(k)`, converted 64 at a time (F16C where the CPU has it:
/// one call per value would check for it every time).
#[inline]
fn halves(out: &mut [u32], value: impl Fn(usize) -> f32) {
    let mut floats = [0f32; 64];
    let mut bits = [f16::ZERO; 64];
    for (c, chunk) in out.chunks_mut(64).enumerate() {
        let n = chunk.len();
        for (k, f) in floats[..n].iter_mut().enumerate() {
            *f = value(c * 64 + k);
        }
        bits[..n].convert_from_f32_slice(&floats[..n]);
        for (o, &b) in chunk.iter_mut().zip(&bits[..n]) {
            *o = u32::from(b.to_bits());
        }
    }
}

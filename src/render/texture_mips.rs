//! Texture level of detail: a surface texture read over the footprint of the ray that hit it
//! (its ray cone, Akenine-Möller et al. 2019, "Texture Level of Detail Strategies for Real-Time
//! Ray Tracing"), from a mip pyramid built the first time a texture is minified.
//!
//! A camera sample's cone covers 1/spp of its pixel; where it hits a textured triangle at
//! distance d, its width w = w₀ + γd stands for a footprint of w/√|cos θ| along the surface (the
//! diameter of the circle as large as the ellipse the cone cuts: the area is kept, the
//! elongation of grazing views is not, so they blur no more than a supersampled pixel would),
//! and of w/√|cos θ| · √(A_uv/A) in texture coordinates, A_uv and A being the triangle's area
//! in the UV set the texture is read with and in the world. The texture (W × H texels, its
//! `KHR_texture_transform` scaling coordinates by s_u, s_v) spans F = footprint · √(W·H·|s_u·s_v|)
//! texels and is read at level λ = log₂(F/√3), trilinearly between the levels around λ. The
//! √3 matches the blur to the footprint's: level λ's box of 2^λ texels and its bilinear tent
//! (of 2^λ on either side) together blur by a variance of 4^λ/4, the box of width F by F²/12
//! (so no pixel is blurred more than its samples tile it; measured against Cycles on
//! DamagedHelmet at 320×240, studio map, 1 sample: object FLIP 0.166 bilinear, 0.147 at
//! λ = log₂F, 0.143 at log₂(F/√3)). Below level 0, and for rays without a cone, the lookup is
//! the texture's own bilinear one, bit for bit ([`super::texture::lookup`]).
//!
//! Only colour textures (base colour, emissive, specular and sheen colour) are read so: what
//! they give enters the image linearly, so their average over a footprint is the average of
//! what a supersampled pixel would show. Data textures (normals, metallic-roughness,
//! occlusion, …) stay bilinear: a pixel's average of shaded results is not the shading of the
//! averaged normal or roughness (measured on DamagedHelmet against Cycles, studio map, 320×240,
//! `--spp 8`, λ = log₂F: object FLIP 0.0866 bilinear, 0.0833 with filtered colour textures,
//! 0.0873 with every texture filtered).
//!
//! Level k + 1 averages 2×2 texels of level k (sizes halve, rounding down, to 1×1) in linear
//! light: decoded from sRGB, averaged, encoded to the nearest 8-bit code (alpha, linear,
//! averaged as it is). The pyramids are built lazily, once, by the first lookup that needs one
//! (deterministically: every render reads the same levels), so a scene whose textures are only
//! magnified builds none; renders sharing a [`super::RenderCache`] (a loaded scene's views and
//! frames) share them.

use std::sync::{LazyLock, OnceLock};

use glam::{Vec2, Vec4};

use super::environment_mips::fast_log2;
use super::texture::{bilinear_rgba8, decode_srgb8, holds_rgba8, lookup, lookup_data};
use crate::scene::material::{Texture, TextureRef};

/// log₂ 3: a footprint F texels wide reads level λ = log₂(F / √3) (see the module's
/// documentation).
const LOG2_3: f32 = 1.584_962_5;

/// One coarser level of a texture: RGBA8 like the texture itself.
#[derive(Debug)]
struct Level {
    width: usize,
    height: usize,
    rgba8: Vec<u8>,
}

/// The coarser levels (1, 2, … down to 1×1) of one colour texture.
#[derive(Debug, Default)]
struct Pyramid {
    levels: Vec<Level>,
}

/// The mip pyramids of a scene's textures, each built on first use.
#[derive(Debug, Default)]
pub struct TextureMips {
    /// Per texture.
    slots: Vec<OnceLock<Pyramid>>,
}

impl TextureMips {
    /// Room for the pyramids of `count` textures (nothing is built yet).
    pub fn new(count: usize) -> TextureMips {
        TextureMips {
            slots: (0..count).map(|_| Default::default()).collect(),
        }
    }

    /// How many pyramids are built.
    pub fn built(&self) -> usize {
        self.slots.iter().filter(|s| s.get().is_some()).count()
    }

    /// The pyramid of texture `index` (`tex`), built if it is not yet.
    fn pyramid(&self, index: usize, tex: &Texture) -> Option<&Pyramid> {
        let slot = self.slots.get(index)?;
        Some(slot.get_or_init(|| Pyramid::new(tex)))
    }
}

impl Pyramid {
    fn new(tex: &Texture) -> Pyramid {
        let (mut w, mut h) = (tex.width as usize, tex.height as usize);
        let mut levels: Vec<Level> = Vec::new();
        if !holds_rgba8(w, h, &tex.rgba8) {
            return Pyramid { levels };
        }
        // The render's other threads wait for this pyramid (or have their own work): the
        // largest levels are split over as many threads as the render has.
        let threads = rayon::current_num_threads().clamp(1, 8);
        while w > 1 || h > 1 {
            let src: &[u8] = levels.last().map_or(&tex.rgba8, |l| &l.rgba8);
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let mut rgba8 = vec![0u8; nw * nh * 4];
            let rows = nh.div_ceil(if nh >= 256 { threads } else { 1 });
            let mut chunks = rgba8.chunks_mut(rows * nw * 4);
            let own = chunks.next();
            std::thread::scope(|scope| {
                for (i, out) in chunks.enumerate() {
                    scope.spawn(move || downsample(src, w, h, out, nw, (i + 1) * rows));
                }
                if let Some(out) = own {
                    downsample(src, w, h, out, nw, 0);
                }
            });
            levels.push(Level {
                width: nw,
                height: nh,
                rgba8,
            });
            (w, h) = (nw, nh);
        }
        Pyramid { levels }
    }
}

/// Rows `first..` of the level below the `w` × `h` RGBA8 image `src` (`nw` texels wide) into
/// `out`: each texel the mean of its 2×2 texels, colour in linear light.
fn downsample(src: &[u8], w: usize, h: usize, out: &mut [u8], nw: usize, first: usize) {
    let stride = w * 4;
    for (dy, row) in out.chunks_exact_mut(nw * 4).enumerate() {
        let y = first + dy;
        let (y0, y1) = ((2 * y).min(h - 1), (2 * y + 1).min(h - 1));
        let (r0, r1) = (&src[y0 * stride..][..stride], &src[y1 * stride..][..stride]);
        if w == 2 * nw {
            downsample_even_row(r0, r1, row);
        } else {
            downsample_row(r0, r1, w, row);
        }
    }
}

/// One row of the level below from its two source rows `r0`, `r1` (RGBA8, `w` texels wide):
/// texel x the mean of source texels 2x and 2x + 1 (clamped to the last column) of both rows,
/// colour in linear light.
fn downsample_row(r0: &[u8], r1: &[u8], w: usize, row: &mut [u8]) {
    let (decode, encode) = (&*SRGB8_TO_LINEAR16, &*LINEAR_TO_SRGB8);
    for (x, texel) in row.chunks_exact_mut(4).enumerate() {
        let (x0, x1) = ((2 * x).min(w - 1) * 4, (2 * x + 1).min(w - 1) * 4);
        for c in 0..3 {
            let sum = decode[r0[x0 + c] as usize]
                + decode[r0[x1 + c] as usize]
                + decode[r1[x0 + c] as usize]
                + decode[r1[x1 + c] as usize];
            texel[c] = encode[((sum + 2) >> 2) as usize];
        }
        let alpha = u32::from(r0[x0 + 3])
            + u32::from(r0[x1 + 3])
            + u32::from(r1[x0 + 3])
            + u32::from(r1[x1 + 3]);
        texel[3] = ((alpha + 2) / 4) as u8;
    }
}

/// [`downsample_row`] where the source width is even (every power of two): each texel's 2×2
/// block is two adjacent texels of each row, so there is no column to clamp and the rows go
/// by in 8-byte pairs without index arithmetic (a third fewer instructions; the same sums).
fn downsample_even_row(r0: &[u8], r1: &[u8], row: &mut [u8]) {
    let (decode, encode) = (&*SRGB8_TO_LINEAR16, &*LINEAR_TO_SRGB8);
    let blocks = r0.chunks_exact(8).zip(r1.chunks_exact(8));
    for (texel, (a, b)) in row.chunks_exact_mut(4).zip(blocks) {
        for c in 0..3 {
            let sum = decode[a[c] as usize]
                + decode[a[4 + c] as usize]
                + decode[b[c] as usize]
                + decode[b[4 + c] as usize];
            texel[c] = encode[((sum + 2) >> 2) as usize];
        }
        let alpha = u32::from(a[3]) + u32::from(a[7]) + u32::from(b[3]) + u32::from(b[7]);
        texel[3] = ((alpha + 2) / 4) as u8;
    }
}

/// The linear light of each 8-bit sRGB code in units of 2⁻¹⁶ (code 255: 2¹⁶), rounded.
static SRGB8_TO_LINEAR16: LazyLock<[u32; 256]> = LazyLock::new(|| {
    std::array::from_fn(|v| (f64::from(decode_srgb8(v as u8)) * SRGB_STEPS as f64).round() as u32)
});

/// The 8-bit sRGB code nearest (in linear light) to each of 2¹⁶ + 1 linear values spaced
/// 2⁻¹⁶ apart on [0, 1]: an encoder as exact as the table's spacing, 16× finer than the
/// darkest codes' own steps.
static LINEAR_TO_SRGB8: LazyLock<Vec<u8>> = LazyLock::new(|| {
    let decoded: Vec<f32> = (0..=255u8).map(decode_srgb8).collect();
    (0..=SRGB_STEPS)
        .map(|i| {
            let v = i as f32 / SRGB_STEPS as f32;
            // The first code whose value reaches v, or the one below it if that is nearer.
            let above = decoded.partition_point(|&d| d < v).min(255);
            if above > 0 && v - decoded[above - 1] <= decoded[above] - v {
                (above - 1) as u8
            } else {
                above as u8
            }
        })
        .collect()
});

const SRGB_STEPS: usize = 1 << 16;

/// The 8-bit sRGB code of linear `v` (clamped to [0, 1]).
#[cfg(test)]
fn encode_srgb8(v: f32) -> u8 {
    let i = (v.clamp(0.0, 1.0) * SRGB_STEPS as f32 + 0.5) as usize;
    LINEAR_TO_SRGB8[i.min(SRGB_STEPS)]
}

/// What a hit's texture lookups read from: the scene's textures, their pyramids and the
/// footprint of the ray that hit, in texture coordinates of UV sets 0 and 1 (0: no cone, every
/// lookup the texture's own bilinear one).
#[derive(Clone, Copy)]
pub struct Texels<'a> {
    pub images: &'a [Texture],
    pub mips: Option<&'a TextureMips>,
    pub footprint: [f32; 2],
}

impl<'a> Texels<'a> {
    /// Lookups without a footprint: bilinear, as [`lookup`] (shadow rays' transmittance).
    pub fn sharp(images: &'a [Texture]) -> Texels<'a> {
        Texels {
            images,
            mips: None,
            footprint: [0.0; 2],
        }
    }

    /// The colour (sRGB-decoded) texture slot `r` at `uv` (of its set), over the footprint.
    #[inline]
    pub fn color(&self, r: &TextureRef, uv: Vec2) -> Option<Vec4> {
        self.read(r, uv)
    }

    /// The data texture slot `r` at `uv`: bilinear, whatever the footprint (see the module's
    /// documentation).
    #[inline]
    pub fn data(&self, r: &TextureRef, uv: Vec2) -> Option<Vec4> {
        lookup_data(self.images, r, uv)
    }

    #[inline]
    fn read(&self, r: &TextureRef, uv: Vec2) -> Option<Vec4> {
        let exact = |uv| lookup(self.images, r, uv);
        let footprint = self.footprint[usize::from(r.tex_coord == 1)];
        let Some(mips) = self.mips.filter(|_| footprint > 0.0) else {
            return exact(uv);
        };
        let tex = self.images.get(r.texture)?;
        let scale = r
            .transform
            .as_ref()
            .map_or(1.0, |t| (t.scale.x * t.scale.y).abs());
        let texels = tex.width as f32 * tex.height as f32 * scale;
        let lambda = 0.5 * (fast_log2(footprint * footprint * texels) - LOG2_3);
        if lambda.is_nan() || lambda <= 0.0 {
            return exact(uv);
        }
        let pyramid = mips.pyramid(r.texture, tex)?;
        if pyramid.levels.is_empty() {
            return exact(uv);
        }
        let lambda = lambda.min(pyramid.levels.len() as f32);
        // Truncation is the floor for λ > 0.
        let k = lambda as usize;
        let f = lambda - k as f32;
        let uv = r.transform_uv(uv);
        let at = |level: usize| -> Vec4 {
            let (w, h, rgba8) = match level.checked_sub(1).and_then(|i| pyramid.levels.get(i)) {
                Some(l) => (l.width, l.height, &l.rgba8),
                None => (tex.width as usize, tex.height as usize, &tex.rgba8),
            };
            bilinear_rgba8(w, h, rgba8, r.wrap_s, r.wrap_t, uv, decode_srgb8)
        };
        let fine = at(k);
        if f > 0.0 && k < pyramid.levels.len() {
            Some(fine.lerp(at(k + 1), f))
        } else {
            Some(fine)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::texture::tests::texture;

    #[test]
    fn the_encoder_inverts_the_decoder() {
        for v in 0..=255u8 {
            assert_eq!(encode_srgb8(decode_srgb8(v)), v);
        }
        assert_eq!(encode_srgb8(-1.0), 0);
        assert_eq!(encode_srgb8(2.0), 255);
        assert_eq!(encode_srgb8(f32::NAN), 0);
    }

    /// A checker of 0 and 255 averages to linear ½ (sRGB code 188); alpha averages as it is;
    /// levels halve down to 1×1.
    #[test]
    fn even_rows_downsample_as_the_clamped_rows_do() {
        // Pseudo-random RGBA rows (a fixed LCG), even widths from 2 to 64.
        let mut state = 0x9E37_79B9u32;
        let mut byte = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 24) as u8
        };
        for w in (2..=64).step_by(2) {
            let r0: Vec<u8> = (0..w * 4).map(|_| byte()).collect();
            let r1: Vec<u8> = (0..w * 4).map(|_| byte()).collect();
            let (mut even, mut clamped) = (vec![0u8; w * 2], vec![0u8; w * 2]);
            downsample_even_row(&r0, &r1, &mut even);
            downsample_row(&r0, &r1, w, &mut clamped);
            assert_eq!(even, clamped, "width {w}");
        }
    }

    #[test]
    fn levels_average_in_linear_light() {
        let t = texture(8, 4, |x, y| {
            let v = if (x + y) % 2 == 0 { 255 } else { 0 };
            [v, v, v, v]
        });
        let colour = Pyramid::new(&t);
        let sizes: Vec<_> = colour.levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(4, 2), (2, 1), (1, 1)]);
        for level in &colour.levels {
            assert!(level.rgba8.chunks(4).all(|p| p == [188, 188, 188, 128]));
        }
    }

    /// Without a footprint, or with one under a texel, a lookup is the bilinear one; a
    /// footprint of the whole texture reads its mean (in linear light); data textures stay
    /// bilinear.
    #[test]
    fn footprints_select_levels() {
        let t = texture(64, 64, |x, _| {
            let v = if x % 2 == 0 { 255 } else { 0 };
            [v, v, v, 255]
        });
        let images = [t];
        let mips = TextureMips::new(1);
        let r = TextureRef::new(0);
        let uv = Vec2::new(0.3, 0.7);
        let exact = lookup(&images, &r, uv).unwrap();
        let texels = |footprint: f32| Texels {
            images: &images,
            mips: Some(&mips),
            footprint: [footprint, 0.0],
        };
        let at = |footprint: f32| texels(footprint).color(&r, uv).unwrap();
        assert_eq!(Texels::sharp(&images).color(&r, uv).unwrap(), exact);
        assert_eq!(at(0.0), exact);
        assert_eq!(at(0.5 / 64.0), exact);
        // Under √3 texels: still level 0.
        assert_eq!(at(1.7 / 64.0), exact);
        assert!(mips.slots[0].get().is_none(), "built before it was needed");
        let mean = decode_srgb8(188);
        assert!((at(1.0).x - mean).abs() < 1e-6, "{}", at(1.0));
        // Four texels wide: between levels 1 and 2, whose texels average the stripes.
        assert!((at(4.0 / 64.0).x - mean).abs() < 1e-6);
        // Between levels 0 and 1: between the bilinear value and the mean.
        let between = at(2.5 / 64.0).x;
        let (lo, hi) = (exact.x.min(mean), exact.x.max(mean));
        assert!(between >= lo && between <= hi, "{between}");
        assert_eq!(
            texels(1.0).data(&r, uv),
            lookup_data(&images, &r, uv),
            "data textures are read bilinearly"
        );
        // The second UV set has its own footprint.
        let mut second = r;
        second.tex_coord = 1;
        assert_eq!(texels(1.0).color(&second, uv), lookup(&images, &second, uv));
    }

    /// A degenerate texture never panics and reads as the exact lookup does.
    #[test]
    fn an_empty_texture_reads_white() {
        let images = [Texture {
            name: "e".into(),
            width: 0,
            height: 0,
            rgba8: Vec::new(),
        }];
        let mips = TextureMips::new(1);
        let t = Texels {
            images: &images,
            mips: Some(&mips),
            footprint: [1.0, 1.0],
        };
        assert_eq!(t.color(&TextureRef::new(0), Vec2::ZERO), Some(Vec4::ONE));
        assert_eq!(t.color(&TextureRef::new(3), Vec2::ZERO), None);
    }
}

//! Texture lookup: bilinear filtering of the decoded RGBA8 images, with the sampler's wrap modes
//! and the material's `KHR_texture_transform`.
//!
//! Conventions: (u, v) = (0, 0) is the top-left corner of the image and (1, 1) the bottom-right
//! one (glTF's; the OBJ loader flips `vt` to match); texel (i, j) has its centre at
//! ((i + ½)/w, (j + ½)/h). Colour channels are sRGB-encoded in the files (glTF base colour and
//! emissive textures, and in practice OBJ `map_Kd`) and are decoded to linear before filtering;
//! alpha is linear, `a / 255`. Nothing here panics, whatever the coordinates: NaN and infinite
//! coordinates are taken as 0, and a texture with no pixels (which the loaders refuse) samples as
//! opaque white, the neutral factor.

use std::sync::LazyLock;

use glam::{Vec2, Vec4};

use crate::scene::material::{Material, Texture, TextureRef, Wrap};

/// The sRGB EOTF (IEC 61966-2-1) of every 8-bit code value, computed once in double precision.
static SRGB_TO_LINEAR: LazyLock<[f32; 256]> =
    LazyLock::new(|| std::array::from_fn(|i| srgb_eotf(i as f64 / 255.0) as f32));

/// `v / 255` of every 8-bit code value (data channels and alpha): a load instead of a
/// division per channel, the same values.
static UNIT_OF_CODE: LazyLock<[f32; 256]> =
    LazyLock::new(|| std::array::from_fn(|i| i as f32 / 255.0));

/// The exact sRGB electro-optical transfer function on [0, 1].
fn srgb_eotf(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The linear value of an 8-bit sRGB-encoded colour channel.
pub fn decode_srgb8(v: u8) -> f32 {
    SRGB_TO_LINEAR[v as usize]
}

/// The filtered colour of `tex` at `uv` (linear RGB, linear alpha), with the given wrap modes
/// along u and v. `uv` is the coordinate to look up, i.e. already transformed (see [`lookup`]).
pub fn sample(tex: &Texture, wrap_s: Wrap, wrap_t: Wrap, uv: Vec2) -> Vec4 {
    sample_with(tex, wrap_s, wrap_t, uv, decode_srgb8)
}

/// The filtered values of a data texture (glTF metallic-roughness, occlusion, transmission:
/// stored linearly, `v / 255` in every channel) at `uv`.
pub fn sample_data(tex: &Texture, wrap_s: Wrap, wrap_t: Wrap, uv: Vec2) -> Vec4 {
    let unit = &*UNIT_OF_CODE;
    sample_with(tex, wrap_s, wrap_t, uv, |v| unit[v as usize])
}

/// Bilinear filtering with the colour channels decoded by `decode` (alpha is always linear).
#[inline]
fn sample_with(
    tex: &Texture,
    wrap_s: Wrap,
    wrap_t: Wrap,
    uv: Vec2,
    decode: impl Fn(u8) -> f32,
) -> Vec4 {
    bilinear_rgba8(
        tex.width as usize,
        tex.height as usize,
        &tex.rgba8,
        wrap_s,
        wrap_t,
        uv,
        decode,
    )
}

/// Bilinear filtering of a `w` × `h` RGBA8 image (row-major, top row first) at `uv`, its colour
/// channels decoded by `decode`: opaque white when the image has no pixels or fewer bytes than
/// its size says (also a mip level, [`super::texture_mips`]).
#[inline]
pub(crate) fn bilinear_rgba8(
    w: usize,
    h: usize,
    rgba8: &[u8],
    wrap_s: Wrap,
    wrap_t: Wrap,
    uv: Vec2,
    decode: impl Fn(u8) -> f32,
) -> Vec4 {
    if !holds_rgba8(w, h, rgba8) {
        return Vec4::ONE;
    }
    let (x0, x1, fx) = axis(uv.x, w, wrap_s);
    let (y0, y1, fy) = axis(uv.y, h, wrap_t);
    let unit = &*UNIT_OF_CODE;
    let texel = |x: usize, y: usize| {
        let i = (y * w + x) * 4;
        let p = &rgba8[i..i + 4];
        Vec4::new(
            decode(p[0]),
            decode(p[1]),
            decode(p[2]),
            unit[p[3] as usize],
        )
    };
    let top = texel(x0, y0).lerp(texel(x1, y0), fx);
    let bottom = texel(x0, y1).lerp(texel(x1, y1), fx);
    top.lerp(bottom, fy)
}

/// Whether `rgba8` holds a whole `w` × `h` RGBA8 image (at least one texel).
#[inline]
pub(crate) fn holds_rgba8(w: usize, h: usize, rgba8: &[u8]) -> bool {
    w.checked_mul(h)
        .and_then(|n| n.checked_mul(4))
        .is_some_and(|n| n > 0 && rgba8.len() >= n)
}

/// What a material's texture slot shows at a surface point whose texture coordinates (of the
/// slot's UV set) are `uv`: the slot's transform applied, then [`sample`] with its wrap modes.
/// `None` when the slot names a texture `textures` does not have.
pub fn lookup(textures: &[Texture], r: &TextureRef, uv: Vec2) -> Option<Vec4> {
    let tex = textures.get(r.texture)?;
    Some(sample(tex, r.wrap_s, r.wrap_t, r.transform_uv(uv)))
}

/// [`lookup`] of a data texture ([`sample_data`]: no sRGB decoding).
pub fn lookup_data(textures: &[Texture], r: &TextureRef, uv: Vec2) -> Option<Vec4> {
    let tex = textures.get(r.texture)?;
    Some(sample_data(tex, r.wrap_s, r.wrap_t, r.transform_uv(uv)))
}

/// The alpha that glTF's `alphaMode` uses at a surface point with texture coordinates `uv`
/// (`TEXCOORD_0`, untransformed): `baseColorFactor` alpha × the base-colour texture's alpha (1
/// without a texture). For `AlphaMode::Mask` a hit with alpha below `alpha_cutoff` is a hole.
/// Materials without PBR parameters (OBJ) give 1: MTL's `d` is a blend, not a cut-out.
pub fn base_alpha(material: &Material, textures: &[Texture], uv: Vec2) -> f32 {
    let Some(pbr) = &material.pbr else {
        return 1.0;
    };
    let texture_alpha = pbr
        .base_color_texture
        .and_then(|r| lookup(textures, &r, uv))
        .map_or(1.0, |c| c.w);
    pbr.base_color.w * texture_alpha
}

/// The two texel indices along one axis of `n` texels that bilinear filtering at coordinate `c`
/// blends, and the weight of the second.
#[inline]
fn axis(c: f32, n: usize, wrap: Wrap) -> (usize, usize, f32) {
    let c = if c.is_finite() { c as f64 } else { 0.0 };
    // Through i64: one conversion instruction where usize → f64 takes several on baseline
    // x86-64 (the same value: sizes are far below 2⁶³).
    let nf = n as i64 as f64;
    // Continuous texel coordinate: texel i's centre is at i. Reduce it to one period (or the
    // clamped range) first, so that the integer part is small whatever the input.
    let x = c * nf - 0.5;
    // Inside the image (the common case) the reduction is the identity and both texels are
    // in range: no division. (x − ⌊x⌋ equals the reduced coordinate's fraction exactly, so this
    // is bit-identical to the general path.)
    let inner = floor(x);
    if inner >= 0.0 && inner < nf - 1.0 {
        let i = inner as i64 as usize;
        return (i, i + 1, ((x - inner) as f32).clamp(0.0, 1.0));
    }
    // The repeating modes wrap the texel indices, not the coordinate: ⌊x⌋ and x − ⌊x⌋ are
    // exact below 2⁵², and wrapping ⌊x⌋ by whole periods (integer remainders) gives the same
    // texels and fraction as reducing x by f64's remainder first (a software fmod, ~100
    // instructions, which UVs outside [0, 1] — common in real assets — paid at every lookup).
    if matches!(wrap, Wrap::Repeat | Wrap::MirroredRepeat) && x.abs() < 4.0e15 {
        let i = floor(x);
        let f = ((x - i) as f32).clamp(0.0, 1.0);
        let (i0, i1) = wrap_pair(i as i64, n, wrap);
        return (i0, i1, f);
    }
    let x = match wrap {
        Wrap::Repeat => x.rem_euclid(nf),
        Wrap::MirroredRepeat => x.rem_euclid(2.0 * nf),
        Wrap::ClampToEdge => x.clamp(-1.0, nf),
    };
    let i = x.floor();
    let f = ((x - i) as f32).clamp(0.0, 1.0);
    let i = i as i64;
    (wrap_index(i, n, wrap), wrap_index(i + 1, n, wrap), f)
}

/// ⌊x⌋ without a call to libm's floor (baseline x86-64 has no rounding instruction): exact,
/// since a double beyond 2⁵² is an integer already.
#[inline]
fn floor(x: f64) -> f64 {
    if x.abs() < 4.0e15 {
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x.floor()
    }
}

/// The texel indices `i` and `i + 1` (`i` any integer) of a row of `n > 0` texels under a
/// repeating `wrap`, the same as two [`wrap_index`] calls: one reduction by the period (a mask
/// for the power-of-two sizes of most real textures, else one integer division) instead of
/// two divisions. UVs outside [0, 1], common in real assets, take this path at every lookup.
#[inline]
fn wrap_pair(i: i64, n: usize, wrap: Wrap) -> (usize, usize) {
    let reduce = |period: usize| -> usize {
        if period.is_power_of_two() {
            // Two's complement: the low bits are the Euclidean remainder.
            (i as u64 & (period as u64 - 1)) as usize
        } else {
            i.rem_euclid(period as i64) as usize
        }
    };
    let next = |m: usize, period: usize| if m + 1 == period { 0 } else { m + 1 };
    match wrap {
        Wrap::Repeat => {
            let m = reduce(n);
            (m, next(m, n))
        }
        Wrap::MirroredRepeat => {
            let mirror = |m: usize| if m < n { m } else { 2 * n - 1 - m };
            let m = reduce(2 * n);
            (mirror(m), mirror(next(m, 2 * n)))
        }
        Wrap::ClampToEdge => (wrap_index(i, n, wrap), wrap_index(i + 1, n, wrap)),
    }
}

/// Texel index `i` (any integer) of a row of `n > 0` texels under `wrap`.
fn wrap_index(i: i64, n: usize, wrap: Wrap) -> usize {
    let n = n as i64;
    let j = match wrap {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
        Wrap::ClampToEdge => i.clamp(0, n - 1),
    };
    j as usize
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scene::material::{PbrMaterial, TextureTransform};
    use crate::scene::AlphaMode;

    fn eotf(v: u8) -> f32 {
        let c = v as f64 / 255.0;
        (if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }) as f32
    }

    /// A texture whose texel (x, y) is `f(x, y)` (also the mip pyramids' tests').
    pub(crate) fn texture(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> Texture {
        let mut rgba8 = Vec::new();
        for y in 0..h {
            for x in 0..w {
                rgba8.extend_from_slice(&f(x, y));
            }
        }
        Texture {
            name: "test".into(),
            width: w,
            height: h,
            rgba8,
        }
    }

    /// 4×2, red = 60·x, green = 200·y, blue 0, alpha = 40 + 50·x.
    fn ramp() -> Texture {
        texture(4, 2, |x, y| {
            [60 * x as u8, 200 * y as u8, 0, 40 + 50 * x as u8]
        })
    }

    fn centre(tex: &Texture, x: u32, y: u32) -> Vec2 {
        Vec2::new(
            (x as f32 + 0.5) / tex.width as f32,
            (y as f32 + 0.5) / tex.height as f32,
        )
    }

    fn close(a: Vec4, b: Vec4) -> bool {
        (a - b).abs().max_element() < 1e-6
    }

    fn expected(p: [u8; 4]) -> Vec4 {
        Vec4::new(eotf(p[0]), eotf(p[1]), eotf(p[2]), p[3] as f32 / 255.0)
    }

    #[test]
    fn srgb_decode_of_0_128_255_follows_the_formula() {
        assert_eq!(decode_srgb8(0), 0.0);
        assert_eq!(decode_srgb8(255), 1.0);
        let c = 128.0f64 / 255.0;
        let by_formula = ((c + 0.055) / 1.055).powf(2.4) as f32;
        assert!((decode_srgb8(128) - by_formula).abs() < 1e-7);
        assert!((decode_srgb8(128) - 0.215_860_5).abs() < 1e-6);
        // The linear segment: 10/255 < 0.04045.
        assert!((decode_srgb8(10) - (10.0 / 255.0 / 12.92) as f32).abs() < 1e-9);
        for v in 0..=255u8 {
            assert!((decode_srgb8(v) - eotf(v)).abs() < 1e-7, "{v}");
        }
    }

    #[test]
    fn texel_centres_give_the_texel_exactly() {
        let t = ramp();
        for wrap in [Wrap::Repeat, Wrap::MirroredRepeat, Wrap::ClampToEdge] {
            for y in 0..2 {
                for x in 0..4 {
                    let p = [60 * x as u8, 200 * y as u8, 0, 40 + 50 * x as u8];
                    let got = sample(&t, wrap, wrap, centre(&t, x, y));
                    assert!(close(got, expected(p)), "{wrap:?} ({x},{y}): {got}");
                }
            }
        }
    }

    #[test]
    fn midpoints_blend_linear_values_equally() {
        let t = ramp();
        // Between texels (1,0) and (2,0): u = 2/4, v = centre of row 0.
        let got = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.5, 0.25));
        let want = (expected([60, 0, 0, 90]) + expected([120, 0, 0, 140])) / 2.0;
        assert!(close(got, want), "{got} vs {want}");
        // The centre of the four texels (1,0), (2,0), (1,1), (2,1).
        let got = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.5, 0.5));
        let want = (expected([60, 0, 0, 90])
            + expected([120, 0, 0, 140])
            + expected([60, 200, 0, 90])
            + expected([120, 200, 0, 140]))
            / 4.0;
        assert!(close(got, want), "{got} vs {want}");
        // A quarter of the way: weights 3/4 and 1/4.
        let got = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.4375, 0.25));
        let want = expected([60, 0, 0, 90]) * 0.75 + expected([120, 0, 0, 140]) * 0.25;
        assert!(close(got, want), "{got} vs {want}");
    }

    #[test]
    fn repeat_wraps_around_the_edge() {
        let t = ramp();
        let row0 = |x: u32| expected([60 * x as u8, 0, 0, 40 + 50 * x as u8]);
        // u = 0 lies between the last texel (wrapped) and the first.
        let got = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.0, 0.25));
        assert!(close(got, (row0(3) + row0(0)) / 2.0), "{got}");
        // Whole periods away, in either direction, give the same value.
        for k in [-3.0, -1.0, 1.0, 2.0, 1000.0] {
            let uv = centre(&t, 2, 0) + Vec2::new(k, 0.0);
            assert!(
                close(sample(&t, Wrap::Repeat, Wrap::Repeat, uv), row0(2)),
                "{k}"
            );
        }
        // v wraps too: v = 1 is between row 1 and row 0.
        let got = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.125, 1.0));
        let want = (expected([0, 0, 0, 40]) + expected([0, 200, 0, 40])) / 2.0;
        assert!(close(got, want), "{got}");
    }

    #[test]
    fn clamp_to_edge_continues_the_edge_texels() {
        let t = ramp();
        let row0 = |x: u32| expected([60 * x as u8, 0, 0, 40 + 50 * x as u8]);
        for u in [0.0, -0.5, -7.0, -1e30] {
            let got = sample(&t, Wrap::ClampToEdge, Wrap::ClampToEdge, Vec2::new(u, 0.25));
            assert!(close(got, row0(0)), "{u}: {got}");
        }
        for u in [1.0, 1.5, 1e30] {
            let got = sample(&t, Wrap::ClampToEdge, Wrap::ClampToEdge, Vec2::new(u, 0.25));
            assert!(close(got, row0(3)), "{u}: {got}");
        }
        // v clamped to the top row while u still filters.
        let got = sample(&t, Wrap::Repeat, Wrap::ClampToEdge, Vec2::new(0.5, -3.0));
        assert!(close(got, (row0(1) + row0(2)) / 2.0), "{got}");
    }

    #[test]
    fn mirrored_repeat_reflects_every_other_copy() {
        let t = ramp();
        let row0 = |x: u32| expected([60 * x as u8, 0, 0, 40 + 50 * x as u8]);
        let m = |u: f32| sample(&t, Wrap::MirroredRepeat, Wrap::Repeat, Vec2::new(u, 0.25));
        // At the edges the texel meets its own mirror image.
        assert!(close(m(0.0), row0(0)));
        assert!(close(m(1.0), row0(3)));
        // u and 2 − u, and u and −u, show the same; the period is 2.
        for u in [0.125, 0.3, 0.5, 0.875] {
            assert!(close(m(2.0 - u), m(u)), "{u}");
            assert!(close(m(-u), m(u)), "{u}");
            assert!(close(m(u + 2.0), m(u)), "{u}");
            assert!(close(m(u - 4.0), m(u)), "{u}");
        }
        // The first mirrored copy runs backwards: u = 1 + 1/8 is texel 3's centre mirrored.
        assert!(close(m(1.125), row0(3)));
        assert!(close(m(1.875), row0(0)));
    }

    #[test]
    fn any_coordinate_and_tiny_or_empty_textures_are_safe() {
        let t = ramp();
        let one = texture(1, 1, |_, _| [255, 128, 0, 51]);
        let empty = Texture {
            name: "empty".into(),
            width: 0,
            height: 0,
            rgba8: Vec::new(),
        };
        let short = Texture {
            rgba8: vec![0; 5],
            ..t.clone()
        };
        let wild = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            -0.0,
            1e-45,
            16_777_217.0,
        ];
        for wrap in [Wrap::Repeat, Wrap::MirroredRepeat, Wrap::ClampToEdge] {
            for &u in &wild {
                for &v in &wild {
                    let uv = Vec2::new(u, v);
                    assert!(sample(&t, wrap, wrap, uv).is_finite());
                    assert!(close(
                        sample(&one, wrap, wrap, uv),
                        expected([255, 128, 0, 51])
                    ));
                    assert_eq!(sample(&empty, wrap, wrap, uv), Vec4::ONE);
                    assert_eq!(sample(&short, wrap, wrap, uv), Vec4::ONE);
                }
            }
        }
        // NaN is taken as 0.
        let nan = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(f32::NAN, 0.25));
        let zero = sample(&t, Wrap::Repeat, Wrap::Repeat, Vec2::new(0.0, 0.25));
        assert_eq!(nan, zero);
    }

    #[test]
    fn lookup_applies_the_transform_and_the_wrap_modes() {
        let textures = vec![ramp()];
        let r = TextureRef {
            transform: Some(TextureTransform {
                offset: Vec2::new(0.5, 0.0),
                rotation: 0.0,
                scale: Vec2::new(0.5, 1.0),
            }),
            ..TextureRef::new(0)
        };
        // u = 0.25 → 0.25·0.5 + 0.5 = 0.625, texel 2's centre.
        let got = lookup(&textures, &r, Vec2::new(0.25, 0.25)).unwrap();
        assert!(close(got, expected([120, 0, 0, 140])), "{got}");
        assert!(lookup(&textures, &TextureRef::new(1), Vec2::ZERO).is_none());
    }

    #[test]
    fn base_alpha_multiplies_factor_and_texture_alpha() {
        let textures = vec![ramp()];
        let mut m = Material {
            pbr: Some(PbrMaterial {
                base_color: Vec4::new(1.0, 1.0, 1.0, 0.5),
                alpha_mode: AlphaMode::Mask,
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(base_alpha(&m, &textures, Vec2::ZERO), 0.5);
        m.pbr.as_mut().unwrap().base_color_texture = Some(TextureRef::new(0));
        let a = base_alpha(&m, &textures, centre(&textures[0], 3, 1));
        assert!((a - 0.5 * 190.0 / 255.0).abs() < 1e-6, "{a}");
        // OBJ materials are never cut out.
        assert_eq!(base_alpha(&Material::default(), &textures, Vec2::ZERO), 1.0);
    }

    #[test]
    fn the_wrapped_pair_is_two_wrapped_indices() {
        for n in [1usize, 2, 3, 4, 7, 8, 640, 1024, 2048] {
            for wrap in [Wrap::Repeat, Wrap::MirroredRepeat, Wrap::ClampToEdge] {
                let far = [i64::MIN / 4, -(1 << 40) - 3, 1 << 40, i64::MAX / 4];
                for i in (-5 * n as i64 - 3..5 * n as i64 + 3).chain(far) {
                    let pair = wrap_pair(i, n, wrap);
                    assert_eq!(
                        pair,
                        (wrap_index(i, n, wrap), wrap_index(i + 1, n, wrap)),
                        "i {i}, n {n}, {wrap:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn data_codes_are_their_value_over_255() {
        for v in 0..=255u8 {
            assert_eq!(
                UNIT_OF_CODE[v as usize].to_bits(),
                (v as f32 / 255.0).to_bits()
            );
        }
    }
}

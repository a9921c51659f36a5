//! The environment map's mip pyramid, for rays that leave the scene carrying a footprint: a
//! ray reflected off a curved mirror covers a solid angle of the sky that grows with the
//! curvature (a ray cone, Akenine-Möller et al. 2019, "Texture Level of Detail Strategies for
//! Real-Time Ray Tracing"), and the radiance it brings back is the map's average over that
//! solid angle, not one texel's. A camera sample's cone covers 1/spp of its pixel, so the
//! samples of a pixel tile the sky its reflection shows; without it, eight point samples of the
//! ~1,000 texels a pixel of a small mirror sphere reflects miss the lamps in them.
//!
//! Level 0 is the map; level k + 1 averages 2×2 texels of level k (the last odd row or
//! column averaged with itself), down to 1×1. A footprint of solid angle Ω at polar angle θ
//! reads level λ = ½·log₂(Ω / Ω_texel(θ)), Ω_texel = (2π/W)(π/H)·sin θ (the geometric mean of
//! the footprint's extent in columns and rows; filtered importance sampling's rule, Křivánek
//! & Colbert 2008), trilinearly between the two levels around λ. Below level 0 the lookup is
//! the map's own bilinear one, bit for bit.

use std::f32::consts::PI;

use glam::Vec3;

use super::environment::{bilinear, map_coordinates};
use crate::scene::environment::Environment;

/// One level of the pyramid.
#[derive(Debug, Clone)]
struct Level {
    width: usize,
    height: usize,
    texels: Vec<Vec3>,
}

/// The coarser levels of an environment map (level 0 is the map itself).
#[derive(Debug, Clone, Default)]
pub struct EnvironmentMips {
    /// Levels 1, 2, … down to 1×1.
    coarser: Vec<Level>,
}

impl EnvironmentMips {
    /// The pyramid of `env` (empty for an empty map).
    pub fn new(env: &Environment) -> EnvironmentMips {
        let (mut w, mut h) = (env.width as usize, env.height as usize);
        let mut coarser: Vec<Level> = Vec::new();
        if w == 0 || h == 0 || env.texels.len() < w * h {
            return EnvironmentMips { coarser };
        }
        while w > 1 || h > 1 {
            let src: &[Vec3] = coarser.last().map_or(&env.texels, |l| &l.texels);
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let mut texels = Vec::with_capacity(nw * nh);
            for y in 0..nh {
                let (y0, y1) = ((2 * y).min(h - 1), (2 * y + 1).min(h - 1));
                for x in 0..nw {
                    let (x0, x1) = ((2 * x).min(w - 1), (2 * x + 1).min(w - 1));
                    let sum =
                        src[y0 * w + x0] + src[y0 * w + x1] + src[y1 * w + x0] + src[y1 * w + x1];
                    texels.push(sum * 0.25);
                }
            }
            coarser.push(Level {
                width: nw,
                height: nh,
                texels,
            });
            (w, h) = (nw, nh);
        }
        EnvironmentMips { coarser }
    }

    /// The radiance `env` sends towards a ray along `dir` whose footprint on the sky is
    /// `solid_angle` steradians, times its intensity: the map's average over the footprint
    /// (its bilinear lookup where the footprint is below a texel).
    #[inline]
    pub fn radiance(&self, env: &Environment, dir: Vec3, solid_angle: f32) -> Vec3 {
        let (s, t, sin_theta) = map_coordinates(env.rotation, dir.normalize_or(Vec3::Y));
        let (w, h) = (env.width as f32, env.height as f32);
        let texel = (2.0 * PI / w) * (PI / h) * sin_theta.max(1e-6);
        let lambda = 0.5 * fast_log2(solid_angle / texel);
        let fine = if lambda.is_finite() { lambda } else { 0.0 };
        if fine <= 0.0 || self.coarser.is_empty() {
            return bilinear(env.width as usize, env.height as usize, &env.texels, s, t)
                * env.intensity;
        }
        let last = self.coarser.len() as f32;
        let lambda = fine.min(last);
        // Truncation is the floor for λ > 0.
        let k = lambda as usize;
        let f = lambda - k as f32;
        let at = |level: usize| -> Vec3 {
            if level == 0 {
                bilinear(env.width as usize, env.height as usize, &env.texels, s, t)
            } else {
                let l = &self.coarser[level - 1];
                bilinear(l.width, l.height, &l.texels, s, t)
            }
        };
        let lower = at(k);
        let value = if f > 0.0 && k < self.coarser.len() {
            lower.lerp(at(k + 1), f)
        } else {
            lower
        };
        value * env.intensity
    }
}

/// log₂ x to within 0.01 for positive normal x (the exponent's bits and a quadratic in the
/// mantissa): a level of detail needs no more, and libm's is a call. −∞ for 0, NaN for
/// negative or NaN x.
#[inline]
pub(crate) fn fast_log2(x: f32) -> f32 {
    if x.is_nan() || x < 0.0 {
        return f32::NAN;
    }
    if x == 0.0 || x == f32::INFINITY {
        return if x == 0.0 { f32::NEG_INFINITY } else { x };
    }
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
                                                                // log₂ m ≈ (m − 1)(1.3466 − 0.3466 (m − 1)): exact at 1 and 2, within 0.01 between.
    let f = m - 1.0;
    exponent as f32 + f * (1.346_607 - 0.346_607 * f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(width: u32, height: u32, texel: impl Fn(u32, u32) -> Vec3) -> Environment {
        Environment {
            name: "test".into(),
            width,
            height,
            texels: (0..width * height)
                .map(|i| texel(i % width, i / width))
                .collect(),
            rotation: 0.0,
            intensity: 1.0,
        }
    }

    /// Every level keeps the map's mean (for power-of-two sizes), and the pyramid ends at 1×1.
    #[test]
    fn levels_average_two_by_two_down_to_one_texel() {
        let env = map(64, 32, |x, y| {
            Vec3::new((x * 7 % 13) as f32, (y % 5) as f32, 1.0)
        });
        let mips = EnvironmentMips::new(&env);
        assert_eq!(mips.coarser.len(), 6);
        let last = mips.coarser.last().expect("levels");
        assert_eq!((last.width, last.height), (1, 1));
        let mean = env.texels.iter().copied().sum::<Vec3>() / env.texels.len() as f32;
        for l in &mips.coarser {
            let m = l.texels.iter().copied().sum::<Vec3>() / l.texels.len() as f32;
            assert!((m - mean).length() < 1e-4, "{m} {mean}");
        }
        // Odd sizes too: 5×3 → 2×1 → 1×1.
        let odd = EnvironmentMips::new(&map(5, 3, |_, _| Vec3::ONE));
        let sizes: Vec<_> = odd.coarser.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, [(2, 1), (1, 1)]);
        assert!(odd
            .coarser
            .iter()
            .all(|l| l.texels.iter().all(|&t| t == Vec3::ONE)));
    }

    #[test]
    fn fast_log2_is_close_to_libms() {
        let mut x = 1e-30f32;
        while x < 1e30 {
            assert!((fast_log2(x) - x.log2()).abs() < 0.01, "{x}");
            x *= 1.37;
        }
        assert_eq!(fast_log2(0.0), f32::NEG_INFINITY);
        assert!(fast_log2(-1.0).is_nan() && fast_log2(f32::NAN).is_nan());
    }

    /// A footprint below a texel is the map's own lookup, bit for bit; a footprint of the whole
    /// sphere is the map's mean; a uniform map is uniform at every footprint (the furnace).
    #[test]
    fn footprints_select_levels() {
        let env = map(64, 32, |x, y| Vec3::splat(((x + 3 * y) % 4) as f32));
        let mips = EnvironmentMips::new(&env);
        for d in [Vec3::X, Vec3::new(0.3, 0.5, -0.8), Vec3::NEG_Z] {
            let sharp = super::super::environment::radiance(&env, d);
            assert_eq!(mips.radiance(&env, d, 0.0), sharp);
            assert_eq!(mips.radiance(&env, d, 1e-6), sharp);
            let whole = mips.radiance(&env, d, 4.0 * PI);
            assert!((whole - Vec3::splat(1.5)).length() < 1e-4, "{whole}");
        }
        let uniform = map(64, 32, |_, _| Vec3::splat(0.7));
        let mips = EnvironmentMips::new(&uniform);
        for omega in [0.0, 1e-4, 1e-2, 0.3, 4.0] {
            assert_eq!(
                mips.radiance(&uniform, Vec3::new(0.2, 0.9, 0.1), omega),
                Vec3::splat(0.7)
            );
        }
    }
}

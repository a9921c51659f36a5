//! The environment map as a light (image-based lighting, Debevec 1998): the radiance arriving
//! at a point from the visible sky, L = ∫ f · L_env(ω) · vis(ω) · (N·ω) dω, estimated with
//! directions drawn from a piecewise-constant distribution over the map (pbrt-v4 §A.5: the
//! marginal over rows, the conditional over columns, each texel weighted by its luminance and
//! by sin θ, the solid angle its row covers). A direction ω drawn with density p(ω) is one
//! more light of the seed's formula, at infinity, of intensity L_env(ω) / (K · p(ω)) for K
//! directions a hit; its shadow ray decides vis(ω).
//!
//! The map is drawn from once, when the scene is prepared: M = 2¹⁶ directions at the points
//! of a (0, 2)-sequence (van der Corput × Sobol's second dimension), each stored with its
//! radiance over its density ([`EnvironmentLights::pool`]). A node takes K consecutive
//! directions of an aligned block of the pool, the block chosen by a hash of the pixel, the
//! sample and the depth ([`crate::render::sequence`]): every aligned block of 2^k points of
//! such a sequence is a (0, k, 2)-net, so the K directions are stratified over the map as a
//! K-point Hammersley set is, and a node pays a few loads instead of two CDF inversions, a
//! bilinear lookup and four transcendental functions per direction (a third of
//! DamagedHelmet's render). The pool is a quadrature of the map finer than its texels are
//! lit (65 536 directions; a 1k map's 512 × 1024 texels mostly dark); the choice is a
//! deterministic function of the pixel, so a tile or a crop renders the same bits as the
//! full frame.

use std::f32::consts::{PI, TAU};

use glam::Vec3;
use rayon::prelude::*;

#[cfg(test)]
use crate::render::environment::radiance;
use crate::render::environment::{map_coordinates, radiance_at};
use crate::render::sequence::PoolPick;
use crate::scene::environment::Environment;

/// The map turned into a distribution of directions.
#[derive(Debug, Clone)]
pub struct EnvironmentLights {
    width: usize,
    height: usize,
    /// Per row, the conditional CDF over its columns (width + 1 entries each, from 0 to 1).
    conditional: Vec<f32>,
    /// The marginal CDF over rows (height + 1 entries).
    marginal: Vec<f32>,
    /// Guide tables (Chen & Asau): for each CDF, where the bins of u = g/GUIDE start, so an
    /// inversion reads one or two cache lines instead of a binary search's ten (the draws
    /// were a fifth of DamagedHelmet's render).
    conditional_guide: Vec<u32>,
    marginal_guide: Vec<u32>,
    /// The weight of each texel over the mean weight: the density in (s, t) ∈ [0, 1]².
    density: Vec<f32>,
    /// Directions per hit (K).
    pub samples: u32,
    /// The map's rotation about +Y (radians).
    rotation: f32,
    /// The directions drawn once (`POOL` of them, or none for an empty map).
    pool: Vec<SkyLight>,
}

/// Directions in the pool: a power of two, so aligned blocks of K = 2^k are nets.
pub const POOL: usize = 1 << 16;

/// One direction of the pool: a light at infinity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkyLight {
    /// Unit direction from a point towards the sky.
    pub dir: Vec3,
    /// p(ω), per solid angle, with which the direction was drawn (0: not drawable).
    pub pdf: f32,
    /// L_env(ω) / p(ω).
    pub radiance_over_pdf: Vec3,
}

/// A direction towards the sky, drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkySample {
    /// Unit direction from the point towards the sky.
    pub dir: Vec3,
    /// p(ω), per solid angle.
    pub pdf: f32,
    /// Where it is on the map (column and row fractions), for [`SkySample::radiance`].
    pub s: f32,
    pub t: f32,
}

impl SkySample {
    /// L_env(ω): the map's radiance along the direction (looked up only for directions a
    /// surface can see).
    #[inline]
    pub fn radiance(&self, env: &Environment) -> Vec3 {
        radiance_at(env, self.s, self.t)
    }
}

impl EnvironmentLights {
    /// The distribution of `env`, drawing `samples` directions per hit. Every texel keeps a
    /// small floor of density, so every direction the map lights can be drawn (its bilinear
    /// lookup spreads a bright texel into its neighbours).
    pub fn new(env: &Environment, samples: u32) -> EnvironmentLights {
        let (w, h) = (env.width as usize, env.height as usize);
        let lum = super::emitters::luminance;
        let mut weight = vec![0.0f32; w * h];
        if env.texels.len() >= w * h && w > 0 && h > 0 {
            for y in 0..h {
                let sin_theta = (PI * (y as f32 + 0.5) / h as f32).sin();
                let up = y.saturating_sub(1);
                let down = (y + 1).min(h - 1);
                for x in 0..w {
                    // The brightest of the texel and its neighbours: the bilinear lookup's reach.
                    let left = (x + w - 1) % w;
                    let right = (x + 1) % w;
                    let mut m = 0.0f32;
                    for yy in [up, y, down] {
                        for xx in [left, x, right] {
                            m = m.max(lum(env.texels[yy * w + xx]));
                        }
                    }
                    weight[y * w + x] = m * sin_theta;
                }
            }
        }
        let total: f64 = weight.iter().map(|&v| f64::from(v)).sum();
        let mean = if w * h > 0 {
            total / (w * h) as f64
        } else {
            0.0
        };
        // The floor: 1 % of the mean (a black map gets a uniform distribution).
        let floor = if mean > 0.0 {
            (mean * 0.01) as f32
        } else {
            1.0
        };
        for (i, v) in weight.iter_mut().enumerate() {
            let y = i / w.max(1);
            let sin_theta = (PI * (y as f32 + 0.5) / h.max(1) as f32).sin();
            *v += floor * sin_theta;
        }
        let total: f64 = weight.iter().map(|&v| f64::from(v)).sum();
        let mean = (total / (w * h).max(1) as f64) as f32;
        let mut conditional = vec![0.0f32; h * (w + 1)];
        let mut rows = vec![0.0f64; h];
        for y in 0..h {
            let row = &weight[y * w..(y + 1) * w];
            let sum: f64 = row.iter().map(|&v| f64::from(v)).sum();
            rows[y] = sum;
            let cdf = &mut conditional[y * (w + 1)..(y + 1) * (w + 1)];
            let mut acc = 0.0f64;
            for x in 0..w {
                acc += f64::from(row[x]);
                cdf[x + 1] = if sum > 0.0 {
                    (acc / sum) as f32
                } else {
                    (x + 1) as f32 / w as f32
                };
            }
            cdf[w] = 1.0;
        }
        let mut marginal = vec![0.0f32; h + 1];
        let mut acc = 0.0f64;
        for y in 0..h {
            acc += rows[y];
            marginal[y + 1] = if total > 0.0 {
                (acc / total) as f32
            } else {
                1.0
            };
        }
        marginal[h] = 1.0;
        let marginal_guide = guide(&marginal);
        let mut conditional_guide = Vec::with_capacity(h * (GUIDE + 1));
        for y in 0..h {
            conditional_guide.extend(guide(&conditional[y * (w + 1)..(y + 1) * (w + 1)]));
        }
        let density = weight.iter().map(|&v| v / mean).collect();
        let mut lights = EnvironmentLights {
            width: w,
            height: h,
            conditional,
            marginal,
            conditional_guide,
            marginal_guide,
            density,
            samples,
            rotation: env.rotation,
            pool: Vec::new(),
        };
        if w > 0 && h > 0 {
            lights.pool = (0..POOL as u32)
                .into_par_iter()
                .map(|i| lights.pool_light(env, i))
                .collect();
        }
        lights
    }

    /// Pool direction `i`: the sequence's point i drawn from the map.
    fn pool_light(&self, env: &Environment, i: u32) -> SkyLight {
        let (u1, u2) = sequence_point(i);
        match self.sample(u1, u2) {
            Some(s) => {
                let l = s.radiance(env) / s.pdf;
                if l.is_finite() {
                    SkyLight {
                        dir: s.dir,
                        pdf: s.pdf,
                        radiance_over_pdf: l,
                    }
                } else {
                    SkyLight::NONE
                }
            }
            None => SkyLight::NONE,
        }
    }

    /// The `k` directions `pick` takes: the first k of an aligned block of k rounded up to a
    /// power of two; the block is `pick.slot` of a group of `pick.slots` (rounded up likewise)
    /// consecutive blocks, the group chosen by `pick.group`. Empty for an empty map.
    #[inline]
    pub fn draws(&self, pick: PoolPick, k: u32) -> &[SkyLight] {
        let k = (k as usize).clamp(1, POOL);
        if self.pool.len() != POOL {
            return &[];
        }
        let block = k.next_power_of_two();
        let group = (pick.slots.max(1) as usize)
            .next_power_of_two()
            .min(POOL / block);
        let groups = (POOL / (block * group)) as u64;
        let g = ((u64::from(pick.group) * groups) >> 32) as usize;
        let b = g * group + pick.slot as usize % group;
        &self.pool[b * block..b * block + k]
    }

    /// The direction drawn for the uniform numbers (u1, u2).
    #[inline]
    pub fn sample(&self, u1: f32, u2: f32) -> Option<SkySample> {
        if self.width == 0 || self.height == 0 {
            return None;
        }
        let (y, fy) = invert(&self.marginal, &self.marginal_guide, u1);
        let row = &self.conditional[y * (self.width + 1)..(y + 1) * (self.width + 1)];
        let row_guide = &self.conditional_guide[y * (GUIDE + 1)..(y + 1) * (GUIDE + 1)];
        let (x, fx) = invert(row, row_guide, u2);
        let s = (x as f32 + fx) / self.width as f32;
        let t = (y as f32 + fy) / self.height as f32;
        let density = self.density[y * self.width + x];
        let theta = t * PI;
        let sin_theta = theta.sin();
        if sin_theta.is_nan() || sin_theta <= 0.0 || density.is_nan() || density <= 0.0 {
            return None;
        }
        let dir = self.direction(s, theta);
        let pdf = density / (2.0 * PI * PI * sin_theta);
        Some(SkySample { dir, pdf, s, t })
    }

    /// p(ω) of a unit direction `dir` (world space): what [`Self::sample`] draws it with.
    #[inline]
    pub fn pdf(&self, dir: Vec3) -> f32 {
        if self.width == 0 || self.height == 0 {
            return 0.0;
        }
        let (s, t, sin_theta) = map_coordinates(self.rotation, dir);
        let x = ((s * self.width as f32) as usize).min(self.width - 1);
        let y = ((t * self.height as f32) as usize).min(self.height - 1);
        if sin_theta.is_nan() || sin_theta <= 0.0 {
            return 0.0;
        }
        self.density[y * self.width + x] / (2.0 * PI * PI * sin_theta)
    }

    /// The world direction seen at column fraction `s` and polar angle `theta` of the map
    /// (the inverse of [`radiance`]'s lookup, the map's rotation included).
    #[inline]
    fn direction(&self, s: f32, theta: f32) -> Vec3 {
        let phi = (s - 0.5) * TAU;
        let (sin_t, cos_t) = theta.sin_cos();
        let (sin_p, cos_p) = phi.sin_cos();
        let d = Vec3::new(sin_t * cos_p, cos_t, sin_t * sin_p);
        let (sin, cos) = self.rotation.sin_cos();
        Vec3::new(cos * d.x + sin * d.z, d.y, -sin * d.x + cos * d.z)
    }
}

impl SkyLight {
    /// A pool entry no surface uses (the map could not be drawn there).
    const NONE: SkyLight = SkyLight {
        dir: Vec3::Y,
        pdf: 0.0,
        radiance_over_pdf: Vec3::ZERO,
    };
}

/// Point `i` of the (0, 2)-sequence in base 2 the pool is drawn at: the van der Corput
/// radical inverse and Sobol's second dimension (direction numbers v₁ = ½, vₖ = vₖ₋₁ ⊕
/// vₖ₋₁/2), each at the centre of its 2⁻¹⁶ cell.
fn sequence_point(i: u32) -> (f32, f32) {
    let a = i.reverse_bits();
    let mut b = 0u32;
    let mut v = 1u32 << 31;
    let mut bits = i;
    while bits != 0 {
        if bits & 1 != 0 {
            b ^= v;
        }
        bits >>= 1;
        v ^= v >> 1;
    }
    let cell = |x: u32| ((x >> 16) as f32 + 0.5) / 65_536.0;
    (cell(a), cell(b))
}

/// Bins of a guide table.
const GUIDE: usize = 128;

/// The guide table of `cdf` (n + 1 ascending entries from 0 to 1): entry g is the last bin
/// whose start is ≤ g/GUIDE.
fn guide(cdf: &[f32]) -> Vec<u32> {
    let n = cdf.len() - 1;
    (0..=GUIDE)
        .map(|g| {
            let u = g as f32 / GUIDE as f32;
            cdf.partition_point(|&c| c <= u)
                .saturating_sub(1)
                .min(n.saturating_sub(1)) as u32
        })
        .collect()
}

/// The bin of CDF `cdf` (n + 1 ascending entries from 0 to 1) holding `u`, and where in it:
/// the last entry ≤ u, searched between the guide table's starts of u's bin and the next.
#[inline]
fn invert(cdf: &[f32], guide: &[u32], u: f32) -> (usize, f32) {
    let n = cdf.len() - 1;
    let g = ((u * GUIDE as f32) as usize).min(GUIDE);
    // The answer lies between the starts of u's guide bin and of the next one: a short
    // binary search there (a bin can span many texels of a dark part of the map).
    let lo = guide[g] as usize;
    let hi = (guide[(g + 1).min(GUIDE)] as usize).clamp(lo, n - 1);
    let i = if hi - lo <= 16 {
        let mut i = lo;
        while i < hi && cdf[i + 1] <= u {
            i += 1;
        }
        i
    } else {
        lo + cdf[lo + 1..=hi].partition_point(|&c| c <= u)
    };
    let (a, b) = (cdf[i], cdf[i + 1]);
    let f = if b > a {
        ((u - a) / (b - a)).clamp(0.0, 0.999_999)
    } else {
        0.5
    };
    (i, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> Vec3) -> Environment {
        Environment {
            name: "test".into(),
            width: w,
            height: h,
            texels: (0..w * h).map(|i| f(i % w, i / w)).collect(),
            rotation: 0.3,
            intensity: 1.0,
        }
    }

    /// A 64 × 32 map: a gradient sky and a small sun 500 times brighter.
    fn sky_with_a_sun() -> Environment {
        map(64, 32, |x, y| {
            if (20..23).contains(&x) && (8..10).contains(&y) {
                Vec3::splat(500.0)
            } else {
                Vec3::new(0.2, 0.5, 1.0) * (y as f32 / 32.0)
            }
        })
    }

    /// Drawn directions carry the radiance of the map where they point, with the density
    /// `pdf` gives them; ∫ L dω estimated by the draws matches the map's own sum.
    #[test]
    fn draws_are_unbiased_and_their_density_is_the_pdf() {
        let env = sky_with_a_sun();
        let lights = EnvironmentLights::new(&env, 8);
        let n = 256;
        let mut est = Vec3::ZERO;
        for i in 0..n * n {
            let u1 = ((i / n) as f32 + 0.5) / n as f32;
            let u2 = ((i % n) as f32 + 0.5) / n as f32;
            let s = lights.sample(u1, u2).unwrap();
            assert!((s.dir.length() - 1.0).abs() < 1e-4);
            let p = lights.pdf(s.dir);
            assert!((p - s.pdf).abs() <= 1e-3 * s.pdf, "{p} vs {}", s.pdf);
            assert!(
                (s.radiance(&env) - radiance(&env, s.dir)).length()
                    < 1e-3 * (1.0 + radiance(&env, s.dir).length())
            );
            est += s.radiance(&env) / s.pdf;
        }
        est /= (n * n) as f32;
        let quad = integral(&env);
        assert!(
            (est - quad).length() < 0.01 * quad.length(),
            "{est} vs {quad}"
        );
    }

    /// ∫ L dω by quadrature of the bilinear lookup.
    fn integral(env: &Environment) -> Vec3 {
        let mut quad = Vec3::ZERO;
        let (nt, np) = (512, 1024);
        for i in 0..nt {
            let theta = (i as f32 + 0.5) / nt as f32 * PI;
            for j in 0..np {
                let phi = (j as f32 + 0.5) / np as f32 * TAU;
                let d = Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                );
                quad += radiance(env, d) * theta.sin() * (PI / nt as f32) * (TAU / np as f32);
            }
        }
        quad
    }

    /// A uniform map draws directions uniformly over the sphere: p = 1/4π everywhere.
    /// The guided inversion finds what a binary search finds.
    #[test]
    fn guided_inversion_is_the_binary_search() {
        let mut cdf = vec![0.0f32];
        let mut acc = 0.0;
        let weights: Vec<f32> = (0..300)
            .map(|i| {
                if i % 37 == 0 {
                    50.0
                } else if i % 5 == 0 {
                    0.0
                } else {
                    1.0
                }
            })
            .collect();
        let total: f32 = weights.iter().sum();
        for w in &weights {
            acc += w;
            cdf.push(acc / total);
        }
        *cdf.last_mut().unwrap() = 1.0;
        let g = guide(&cdf);
        for k in 0..10_000 {
            let u = (k as f32 + 0.5) / 10_000.0;
            let want = cdf.partition_point(|&c| c <= u).saturating_sub(1).min(299);
            assert_eq!(invert(&cdf, &g, u).0, want, "u {u}");
        }
    }

    /// Every aligned block of 2^k points of the pool's sequence is a (0, k, 2)-net: one point
    /// in each of the 2^k cells of every elementary shape 2^a × 2^(k−a).
    #[test]
    fn aligned_blocks_of_the_sequence_are_nets() {
        for k in 0..=6u32 {
            let n = 1u32 << k;
            for block in [0u32, 1, 7, 1000] {
                for a in 0..=k {
                    let (cols, rows) = (1u32 << a, 1u32 << (k - a));
                    let mut seen = vec![false; n as usize];
                    for j in 0..n {
                        let (u, v) = sequence_point(block * n + j);
                        let cell = (u * cols as f32) as u32 * rows + (v * rows as f32) as u32;
                        assert!(
                            !seen[cell as usize],
                            "k {k} block {block} shape {cols}×{rows}"
                        );
                        seen[cell as usize] = true;
                    }
                }
            }
        }
    }

    /// The pool's directions are the map's draws: ∫ L dω over all of them is the map's, and
    /// a node's K directions come from one block.
    #[test]
    fn the_pool_estimates_the_map() {
        let env = sky_with_a_sun();
        let lights = EnvironmentLights::new(&env, 8);
        let mut est = Vec3::ZERO;
        let (spp, groups) = (4u32, (POOL / 32) as u32);
        for g in 0..groups {
            for slot in 0..spp {
                let group = ((u64::from(g) << 32) / u64::from(groups)) as u32 + 1;
                let d = lights.draws(
                    PoolPick {
                        group,
                        slot,
                        slots: spp,
                    },
                    8,
                );
                assert_eq!(d.len(), 8);
                assert_eq!(d[0], lights.pool[((g * spp + slot) * 8) as usize]);
                est += d.iter().map(|l| l.radiance_over_pdf).sum::<Vec3>();
            }
        }
        est /= POOL as f32;
        let quad = integral(&env);
        assert!(
            (est - quad).length() < 0.01 * quad.length(),
            "{est} vs {quad}"
        );
        let pick = PoolPick {
            group: u32::MAX,
            slot: 1000,
            slots: 1_000_000,
        };
        assert_eq!(lights.draws(pick, 3).len(), 3);
        let empty = EnvironmentLights::new(&map(0, 0, |_, _| Vec3::ONE), 8);
        assert!(empty.draws(pick, 8).is_empty());
    }

    #[test]
    fn a_uniform_map_is_sampled_uniformly() {
        let env = map(512, 256, |_, _| Vec3::ONE);
        let lights = EnvironmentLights::new(&env, 4);
        for d in [
            Vec3::X,
            Vec3::new(0.3, 0.8, -0.2).normalize(),
            Vec3::new(0.1, -0.7, 0.7).normalize(),
        ] {
            let p = lights.pdf(d);
            assert!((p * 4.0 * PI - 1.0).abs() < 0.02, "{d}: {}", p * 4.0 * PI);
        }
    }
}

//! Emissive surfaces as lights: the triangles of glTF materials that emit (emissiveFactor ×
//! emissiveStrength × emissiveTexture), each an area light of radiance L_e, so what glows
//! also lights what is around it, as it does in Blender.
//!
//! The light an emitter sends to a point p is L = ∫_A f · L_e(x) · vis(p, x) · cos θ_p ·
//! cos θ_x / |x − p|² dA(x), estimated by drawing a triangle T with probability P(T) ∝ its
//! estimated power Φ(T) = Y(L̄_e(T)) · A(T) (the emission's luminance averaged over seven
//! points of the triangle, its corners, edge midpoints and centroid, times its area), then a
//! point x uniformly on it: per solid angle, p(ω) = P(T) / A(T) · |x − p|² / |cos θ_x|.
//! Emission is two-sided, as Blender's emission shader is (a camera ray sees it on both
//! faces too).
//!
//! A triangle whose seven points show no emission (a black part of an emissive texture) is
//! not drawn: the estimate misses emission only where a texture lights up inside a triangle
//! and nowhere on its corners, midpoints or centre.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::accel::Hit;
use crate::render::surface::PreparedScene;
use crate::render::texture;

/// The emissive triangles of a scene and the distribution they are drawn from.
#[derive(Debug, Clone)]
pub struct EmitterLights {
    /// The emitting triangles (as the hit that names them).
    triangles: Vec<Emitter>,
    /// The CDF over `triangles` by power: `triangles.len() + 1` entries from 0 to 1.
    cdf: Vec<f32>,
    /// A guide table (Chen & Asau): entry g is the triangle u = g/G draws (G + 1 entries), so
    /// a draw searches only between two neighbouring entries.
    guide: Vec<u32>,
    /// Points drawn per hit (K at the tree's root).
    pub samples: u32,
    /// The summed power estimate Σ Y(L̄_e)·A, in luminance × area.
    pub power: f64,
}

/// One emitting triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Emitter {
    pub instance: u32,
    pub primitive: u32,
    pub triangle: u32,
    /// World-space area.
    pub area: f32,
    /// World-space corners and unit normal (a point and its cosine without the surface
    /// evaluated).
    pub corners: [Vec3; 3],
    pub normal: Vec3,
    /// The luminance of its emission averaged over the seven points (the power estimate over
    /// the area).
    pub mean: f32,
}

/// A triangle drawn: which, and with what probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn<'a> {
    pub emitter: &'a Emitter,
    /// P(T).
    pub probability: f32,
}

/// Luminance (Rec. 709 weights) of a linear RGB colour.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Barycentrics (of the second and third corner) of the seven points a triangle's emission is
/// averaged over.
const ESTIMATE_POINTS: [(f32, f32); 7] = [
    (0.0, 0.0),
    (1.0, 0.0),
    (0.0, 1.0),
    (0.5, 0.0),
    (0.0, 0.5),
    (0.5, 0.5),
    (1.0 / 3.0, 1.0 / 3.0),
];

/// The most emitting triangles (placed: an instanced emitter counts once per placement) the
/// table holds, ~300 MB of it: beyond, emission lights nothing and the plan says so
/// ([`crate::render::EffectsPlan::emitters_over_budget`]), rather than a file of many
/// instanced emitters exhausting memory.
pub const MAX_EMITTER_TRIANGLES: usize = 1 << 22;

impl EmitterLights {
    /// The emitters of `prepared`: the triangles of every placed primitive whose material is a
    /// lit glTF material that emits. `None` when nothing emits, `samples` is 0 or more than
    /// [`MAX_EMITTER_TRIANGLES`] triangles would emit.
    pub fn new(prepared: &PreparedScene<'_>, samples: u32) -> Option<EmitterLights> {
        if samples == 0 {
            return None;
        }
        let groups = emitting_primitives(prepared);
        if groups.is_empty() || placed_triangles(prepared, &groups) > MAX_EMITTER_TRIANGLES {
            return None;
        }
        let default = prepared.phong_table().len() - 1;
        let per_group: Vec<Vec<(Emitter, f32)>> = groups
            .par_iter()
            .map(|&(ii, pi)| primitive_emitters(prepared, ii, pi, default))
            .collect();
        let mut pairs: Vec<(Emitter, f32)> = per_group.into_iter().flatten().collect();
        // `find` searches by (instance, primitive, triangle): the groups come in that order
        // already, so this only guards the invariant.
        let key = |e: &Emitter| (e.instance, e.primitive, e.triangle);
        if !pairs.windows(2).all(|w| key(&w[0].0) < key(&w[1].0)) {
            pairs.sort_by_key(|(e, _)| key(e));
        }
        let mut triangles = Vec::with_capacity(pairs.len());
        let mut powers = Vec::with_capacity(pairs.len());
        for (e, w) in pairs {
            triangles.push(e);
            powers.push(w);
        }
        let total: f64 = powers.iter().map(|&w| f64::from(w)).sum();
        if triangles.is_empty() || !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut cdf = Vec::with_capacity(powers.len() + 1);
        let mut acc = 0.0f64;
        cdf.push(0.0);
        for w in &powers {
            acc += f64::from(*w);
            cdf.push((acc / total) as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let guide = guide_table(&cdf);
        Some(EmitterLights {
            triangles,
            cdf,
            guide,
            samples,
            power: total,
        })
    }

    /// How many placed triangles emit, when more than [`MAX_EMITTER_TRIANGLES`] do (the
    /// emitters then light nothing); 0 otherwise.
    pub fn over_budget(prepared: &PreparedScene<'_>) -> usize {
        let n = placed_triangles(prepared, &emitting_primitives(prepared));
        if n > MAX_EMITTER_TRIANGLES {
            n
        } else {
            0
        }
    }

    /// How many triangles emit.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether no triangle emits (never, for a built distribution).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The emitting triangle a ray hit (`instance`, `primitive`, `triangle` as the hit names
    /// it), with the probability a draw picks it: `None` for a triangle the table does not
    /// hold (no emission at its seven points), which light sampling never finds. Binary
    /// search: the table is ordered by that key (instances, their primitives and their
    /// triangles are visited in order).
    #[inline]
    pub fn find(&self, instance: u32, primitive: u32, triangle: u32) -> Option<Drawn<'_>> {
        let key = (instance, primitive, triangle);
        let i = self
            .triangles
            .binary_search_by(|e| (e.instance, e.primitive, e.triangle).cmp(&key))
            .ok()?;
        let probability = self.cdf.get(i + 1)? - self.cdf.get(i)?;
        let emitter = self.triangles.get(i)?;
        (probability > 0.0).then_some(Drawn {
            emitter,
            probability,
        })
    }

    /// The triangle `u` ∈ [0, 1) draws, with its probability (the CDF's step at it, so the
    /// estimator divides by exactly the probability it drew with).
    #[inline]
    pub fn draw(&self, u: f32) -> Option<Drawn<'_>> {
        let n = self.triangles.len();
        let g = self.guide.len() - 1;
        let cell = ((u * g as f32) as usize).min(g - 1);
        let (lo, hi) = (self.guide[cell] as usize, self.guide[cell + 1] as usize);
        // The triangle t with cdf[t] ≤ u < cdf[t + 1] lies in lo..=hi.
        let i = (lo + self.cdf.get(lo + 1..=hi)?.partition_point(|&c| c <= u)).min(n - 1);
        let probability = self.cdf.get(i + 1)? - self.cdf.get(i)?;
        let emitter = self.triangles.get(i)?;
        (probability > 0.0).then_some(Drawn {
            emitter,
            probability,
        })
    }
}

/// The placed primitives (instance, primitive) whose material is a lit glTF material that
/// emits.
fn emitting_primitives(prepared: &PreparedScene<'_>) -> Vec<(u32, u32)> {
    let scene = prepared.scene;
    let table = prepared.phong_table();
    let default = table.len() - 1;
    let mut groups = Vec::new();
    for (ii, inst) in scene.instances.iter().enumerate() {
        let Some(mesh) = scene.meshes.get(inst.mesh) else {
            continue;
        };
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let m = inst.material(pi, prim).unwrap_or(default).min(default);
            let Some(p) = table.get(m) else { continue };
            if p.lit && p.emits() && p.pbr.is_some() && !prim.triangles.is_empty() {
                groups.push((ii as u32, pi as u32));
            }
        }
    }
    groups
}

/// The triangles of the placed primitives `groups`.
fn placed_triangles(prepared: &PreparedScene<'_>, groups: &[(u32, u32)]) -> usize {
    let scene = prepared.scene;
    groups
        .iter()
        .filter_map(|&(ii, pi)| {
            let inst = scene.instances.get(ii as usize)?;
            let prim = scene.meshes.get(inst.mesh)?.primitives.get(pi as usize)?;
            Some(prim.triangles.len())
        })
        .sum()
}

/// Entry g of G + 1 (G = a power of two near the triangle count, at most 4096): the triangle
/// u = g/G draws from `cdf`, the last entry the last triangle.
fn guide_table(cdf: &[f32]) -> Vec<u32> {
    let n = cdf.len().saturating_sub(1).max(1);
    let g = n.next_power_of_two().clamp(1, 4096);
    (0..=g)
        .map(|k| {
            let u = k as f32 / g as f32;
            (cdf.partition_point(|&c| c <= u).clamp(1, n) - 1) as u32
        })
        .collect()
}

/// The emitting triangles of primitive `pi` of instance `ii`, with their power estimates
/// (only those with positive power).
fn primitive_emitters(
    prepared: &PreparedScene<'_>,
    ii: u32,
    pi: u32,
    default: usize,
) -> Vec<(Emitter, f32)> {
    let scene = prepared.scene;
    let Some(inst) = scene.instances.get(ii as usize) else {
        return Vec::new();
    };
    let Some(prim) = scene
        .meshes
        .get(inst.mesh)
        .and_then(|m| m.primitives.get(pi as usize))
    else {
        return Vec::new();
    };
    let table = prepared.phong_table();
    let m = inst
        .material(pi as usize, prim)
        .unwrap_or(default)
        .min(default);
    let Some(factor) = table.get(m).and_then(|p| p.pbr).map(|f| f.emission) else {
        return Vec::new();
    };
    let material = scene.material_at(inst.material(pi as usize, prim));
    let emissive = material.pbr.as_ref().and_then(|p| p.emissive_texture);
    let uvs = match emissive {
        Some(r) if r.tex_coord == 1 => &prim.uvs1,
        _ => &prim.uvs,
    };
    let mut out = Vec::new();
    for (t, corners) in prim.triangles.iter().enumerate() {
        let hit = Hit {
            t: 0.0,
            u: 0.0,
            v: 0.0,
            instance: ii,
            primitive: pi,
            triangle: t as u32,
        };
        let Some(world) = prepared.world_corners(&hit) else {
            continue;
        };
        let face = (world[1] - world[0]).cross(world[2] - world[0]);
        let area = 0.5 * face.length();
        if !(area > 0.0 && area.is_finite()) {
            continue;
        }
        let mean = match emissive {
            Some(r) => {
                let [a, b, c] = corners.map(|i| uvs.get(i as usize).copied().unwrap_or(Vec2::ZERO));
                let mut sum = Vec3::ZERO;
                for (u, v) in ESTIMATE_POINTS {
                    let uv = a * (1.0 - u - v) + b * u + c * v;
                    let texel = texture::lookup(&scene.textures, &r, uv)
                        .map_or(Vec3::ONE, |c| c.truncate());
                    sum += texel;
                }
                factor * sum / ESTIMATE_POINTS.len() as f32
            }
            None => factor,
        };
        let mean = luminance(mean.max(Vec3::ZERO));
        let power = mean * area;
        if power > 0.0 && power.is_finite() {
            out.push((
                Emitter {
                    instance: ii,
                    primitive: pi,
                    triangle: t as u32,
                    area,
                    corners: world,
                    normal: face / (2.0 * area),
                    mean,
                },
                power,
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lights(powers: &[f32]) -> EmitterLights {
        let total: f64 = powers.iter().map(|&w| f64::from(w)).sum();
        let mut cdf = vec![0.0];
        let mut acc = 0.0;
        for &w in powers {
            acc += f64::from(w);
            cdf.push((acc / total) as f32);
        }
        let guide = guide_table(&cdf);
        EmitterLights {
            triangles: (0..powers.len())
                .map(|t| Emitter {
                    instance: 0,
                    primitive: 0,
                    triangle: t as u32,
                    area: 1.0,
                    corners: [Vec3::ZERO, Vec3::X, Vec3::Y],
                    normal: Vec3::Z,
                    mean: 1.0,
                })
                .collect(),
            cdf,
            guide,
            samples: 1,
            power: total,
        }
    }

    /// An instanced emitter counts once per placement toward the budget, and only emitting
    /// primitives count.
    #[test]
    fn placed_emitting_triangles_are_counted_per_instance() {
        use crate::scene::{Instance, Material, Mesh, PbrMaterial, Primitive, Scene};
        let quad = |material| Primitive {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            normals: vec![Vec3::Z; 4],
            triangles: vec![[0, 1, 2], [0, 2, 3]].into(),
            material: Some(material),
            ..Default::default()
        };
        let pbr = |emissive| Material {
            pbr: Some(PbrMaterial {
                emissive,
                ..Default::default()
            }),
            ..Default::default()
        };
        let scene = Scene {
            meshes: vec![Mesh {
                name: "m".into(),
                primitives: vec![quad(0), quad(1)],
            }],
            instances: (0..3)
                .map(|i| {
                    Instance::new(
                        0,
                        glam::Mat4::from_translation(Vec3::Z * i as f32),
                        String::new(),
                    )
                })
                .collect(),
            materials: vec![pbr(Vec3::ONE), pbr(Vec3::ZERO)],
            ..Default::default()
        };
        let prepared = PreparedScene::new(&scene);
        let groups = emitting_primitives(&prepared);
        assert_eq!(groups, vec![(0, 0), (1, 0), (2, 0)]);
        assert_eq!(placed_triangles(&prepared, &groups), 6);
        assert_eq!(EmitterLights::over_budget(&prepared), 0);
        let lights = EmitterLights::new(&prepared, 2).unwrap();
        assert_eq!(lights.len(), 6);
        // Every triangle is found by the key a hit names it with, with the probability a
        // draw gives it (the table's order is the key's).
        for e in &lights.triangles {
            let found = lights.find(e.instance, e.primitive, e.triangle).unwrap();
            assert_eq!(found.emitter, e);
            assert!((found.probability - 1.0 / 6.0).abs() < 1e-6);
        }
        assert!(lights.find(0, 1, 0).is_none(), "a non-emitting primitive");
        assert!(lights.find(3, 0, 0).is_none(), "no such instance");
        assert!(EmitterLights::new(&prepared, 0).is_none());
    }

    /// The guide table draws what a search of the whole CDF draws, for every u.
    #[test]
    fn the_guide_table_draws_what_the_cdf_says() {
        let powers: Vec<f32> = (0..1000)
            .map(|i| {
                if i % 7 == 0 {
                    0.0
                } else {
                    ((i * 37) % 101) as f32 + 0.5
                }
            })
            .collect();
        let l = lights(&powers);
        for k in 0..100_000 {
            let u = k as f32 / 100_000.0;
            let want = l.cdf.partition_point(|&c| c <= u).clamp(1, powers.len()) - 1;
            assert_eq!(l.draw(u).unwrap().emitter.triangle as usize, want, "u {u}");
        }
    }

    /// Triangles are drawn in proportion to their power, and the probability returned is the
    /// share of [0, 1) that draws them.
    #[test]
    fn triangles_are_drawn_by_power() {
        let l = lights(&[1.0, 3.0, 0.0, 4.0]);
        let mut counts = [0u32; 4];
        let n = 8000;
        for i in 0..n {
            let d = l.draw((i as f32 + 0.5) / n as f32).unwrap();
            counts[d.emitter.triangle as usize] += 1;
            let expected = [0.125, 0.375, 0.0, 0.5][d.emitter.triangle as usize];
            assert!((d.probability - expected).abs() < 1e-6);
        }
        assert_eq!(counts, [1000, 3000, 0, 4000]);
        assert_eq!(l.draw(0.0).unwrap().emitter.triangle, 0);
        assert_eq!(l.draw(0.999_999_9).unwrap().emitter.triangle, 3);
    }
}

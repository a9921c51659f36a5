//! A second, pure-Rust BVH backend: a compressed wide BVH8 (CWBVH) built and traversed by the
//! [`obvhs`](https://docs.rs/obvhs/0.4) crate, behind the same [`Accelerator`] trait as
//! Embree.
//!
//! What obvhs provides and what this module adds:
//! - obvhs builds the tree ([`build_cwbvh_from_tris`]: PLOC, reinsertion, optional spatial
//!   pre-splits, then BVH2 → CWBVH) and walks it ([`CwBvh::ray_traverse`] for the closest hit,
//!   [`CwBvh::ray_traverse_miss`] for occlusion, stopping at the first hit). Both call back with
//!   the index of a primitive in the BVH's *reordered* order; `bvh.primitive_indices[i]` is the
//!   input triangle it stands for.
//! - obvhs's own `Triangle::intersect` returns `t` only (no barycentrics, and its edge test
//!   rejects `-0.0`), so the triangle test here is our own: Embree's Möller–Trumbore variant
//!   (the same edge vectors `e1 = v0 − v1`, `e2 = v2 − v0`, `Ng = e2 × e1` and sign handling as
//!   Embree's `triangle_intersector_moeller.h`), which gives `u`, `v` in Embree's convention:
//!   point = (1 − u − v)·v0 + u·v1 + v·v2 of the triangle's vertices in their stored order.
//! - At build time the per-triangle data (`TriData` and the id table) is laid out in the BVH's
//!   order, so a callback's index reads them directly with no `primitive_indices` indirection.
//!
//! ## Instancing and memory
//! obvhs has no instancing (its TLAS/BLAS traversal is a reference sketch without ray
//! transforms), so every instance's triangles are transformed to world space and stored
//! separately: a mesh of `T` triangles placed by `N` instances costs `N·T` triangles here,
//! where Embree stores `T` once plus `N` small instance records. Per stored triangle this
//! backend keeps 48 bytes of intersection data (`TriData`: v0, e1, e2, Ng) + 8 bytes of ids
//! (`TriId`), plus the CWBVH's 80-byte nodes (about one per 4–8 triangles with obvhs's leaves
//! of up to 3 primitives), so roughly 70–80 bytes per flattened triangle; building needs about
//! twice that again transiently (obvhs's input triangles, AABBs and BVH2). Spatial pre-splits
//! (`SlowBuild`, `VerySlowBuild`) can list a triangle in several leaves, and it is then stored
//! once per reference.
//!
//! ## Differences from Embree worth knowing
//! - obvhs's node test clamps the entry distance to `1e-4` (its `EPSILON`, "ray.tmin?" in its
//!   source) instead of using `ray.tmin`: a hit closer than `1e-4` (in units of the ray's
//!   direction) is missed when its whole leaf box lies that close to the origin. Our triangle
//!   test applies the ray's own `[tmin, tmax]`.
//! - obvhs's rays replace a direction component of magnitude ≤ `f32::EPSILON` by ±1/EPSILON
//!   in the inverse direction (its `safe_inverse`), which only matters for hits millions of
//!   units away.
//! - There is no robust (watertight) mode; [`BuildOptions::robust`] is ignored.
//! - obvhs has no packet traversal: the trait's per-lane loops serve `intersect8` and
//!   `occluded8`.

use std::time::Duration;

use ::obvhs::cwbvh::builder::build_cwbvh_from_tris;
use ::obvhs::cwbvh::CwBvh;
use ::obvhs::ray::{Ray as ObvhsRay, RayHit};
use ::obvhs::triangle::Triangle;
use ::obvhs::BvhBuildParams;
use glam::Vec3;

use crate::accel::{Accelerator, BuildOptions, BuildQuality, Hit, Ray};
use crate::scene::Scene;

/// The obvhs release this backend is written against (as in `Cargo.toml`).
pub const OBVHS_VERSION: &str = "0.4";

/// Why an obvhs scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ObvhsError {
    /// More triangles (after flattening instances) than obvhs's 32-bit primitive ids hold.
    #[error("scene too large for obvhs's 32-bit primitive indices: {0}")]
    TooLarge(String),
}

/// obvhs's build presets, the associated functions of [`BvhBuildParams`] of the same names
/// (`fastest_build()` … `very_slow_build()`). Faster builds give slower queries; the two slow
/// ones split large triangles' boxes (`pre_split`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObvhsPreset {
    /// `BvhBuildParams::fastest_build()`: search distance 1, no reinsertion, 1 primitive/leaf.
    FastestBuild,
    /// `BvhBuildParams::very_fast_build()`.
    VeryFastBuild,
    /// `BvhBuildParams::fast_build()` ([`BuildQuality::Low`]).
    FastBuild,
    /// `BvhBuildParams::medium_build()` ([`BuildQuality::Medium`]): "around the same build time
    /// as Embree but with faster traversal", says obvhs.
    #[default]
    MediumBuild,
    /// `BvhBuildParams::slow_build()` ([`BuildQuality::High`]): spatial pre-splits.
    SlowBuild,
    /// `BvhBuildParams::very_slow_build()`.
    VerySlowBuild,
}

impl ObvhsPreset {
    /// Every preset, fastest build first.
    pub const ALL: [ObvhsPreset; 6] = [
        ObvhsPreset::FastestBuild,
        ObvhsPreset::VeryFastBuild,
        ObvhsPreset::FastBuild,
        ObvhsPreset::MediumBuild,
        ObvhsPreset::SlowBuild,
        ObvhsPreset::VerySlowBuild,
    ];

    /// obvhs's parameters of this preset.
    pub fn params(self) -> BvhBuildParams {
        match self {
            ObvhsPreset::FastestBuild => BvhBuildParams::fastest_build(),
            ObvhsPreset::VeryFastBuild => BvhBuildParams::very_fast_build(),
            ObvhsPreset::FastBuild => BvhBuildParams::fast_build(),
            ObvhsPreset::MediumBuild => BvhBuildParams::medium_build(),
            ObvhsPreset::SlowBuild => BvhBuildParams::slow_build(),
            ObvhsPreset::VerySlowBuild => BvhBuildParams::very_slow_build(),
        }
    }

    /// obvhs's name of the preset, e.g. `medium_build`.
    pub fn name(self) -> &'static str {
        match self {
            ObvhsPreset::FastestBuild => "fastest_build",
            ObvhsPreset::VeryFastBuild => "very_fast_build",
            ObvhsPreset::FastBuild => "fast_build",
            ObvhsPreset::MediumBuild => "medium_build",
            ObvhsPreset::SlowBuild => "slow_build",
            ObvhsPreset::VerySlowBuild => "very_slow_build",
        }
    }
}

impl From<BuildQuality> for ObvhsPreset {
    /// Low → `fast_build`, Medium → `medium_build`, High → `slow_build` (with spatial splits,
    /// as Embree's high quality).
    fn from(q: BuildQuality) -> Self {
        match q {
            BuildQuality::Low => ObvhsPreset::FastBuild,
            BuildQuality::Medium => ObvhsPreset::MediumBuild,
            BuildQuality::High => ObvhsPreset::SlowBuild,
        }
    }
}

/// A world-space triangle as Embree's Möller test wants it (48 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TriData {
    v0: Vec3,
    /// v0 − v1.
    e1: Vec3,
    /// v2 − v0.
    e2: Vec3,
    /// e2 × e1 (unnormalised).
    ng: Vec3,
}

impl TriData {
    fn new(v0: Vec3, v1: Vec3, v2: Vec3) -> TriData {
        let e1 = v0 - v1;
        let e2 = v2 - v0;
        TriData {
            v0,
            e1,
            e2,
            ng: e2.cross(e1),
        }
    }

    /// `(t, u, v)` where the line `o + t·d` crosses the triangle (either side), if it does;
    /// `t` is not range-checked. Embree's `MoellerTrumboreIntersector1` arithmetic.
    #[inline(always)]
    fn intersect(&self, o: Vec3, d: Vec3) -> Option<(f32, f32, f32)> {
        let c = self.v0 - o;
        let r = c.cross(d);
        let den = self.ng.dot(d);
        let abs_den = den.abs();
        let sign = den.to_bits() & 0x8000_0000;
        let u = f32::from_bits(r.dot(self.e2).to_bits() ^ sign);
        let v = f32::from_bits(r.dot(self.e1).to_bits() ^ sign);
        if !(den != 0.0 && u >= 0.0 && v >= 0.0 && u + v <= abs_den) {
            return None;
        }
        let t = f32::from_bits(self.ng.dot(c).to_bits() ^ sign);
        let rcp = 1.0 / abs_den;
        Some((t * rcp, u * rcp, v * rcp))
    }
}

/// Which scene triangle a stored triangle is: `geom` indexes [`ObvhsScene::geoms`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct TriId {
    geom: u32,
    triangle: u32,
}

/// A CWBVH over every triangle of a [`Scene`] in world space, with the table back to the
/// scene's (instance, primitive, triangle). See the [module docs](self) for the memory cost of
/// flattening instances.
pub struct ObvhsScene {
    bvh: CwBvh,
    /// Intersection data in the BVH's primitive order (index = obvhs's primitive id).
    tris: Vec<TriData>,
    /// Scene ids in the same order.
    ids: Vec<TriId>,
    /// (instance, primitive) of each flattened primitive.
    geoms: Vec<(u32, u32)>,
    preset: ObvhsPreset,
}

fn to_u32(n: usize, what: &str) -> Result<u32, ObvhsError> {
    u32::try_from(n).map_err(|_| ObvhsError::TooLarge(format!("{n} {what}")))
}

/// The smallest float above `x` (`f32::next_up`, stable only since Rust 1.86).
#[inline]
fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        x
    } else if x == 0.0 {
        f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() + 1)
    } else {
        f32::from_bits(x.to_bits() - 1)
    }
}

impl ObvhsScene {
    /// Builds the BVH with the preset [`BuildQuality`] maps to; `robust` is ignored.
    pub fn build(scene: &Scene, options: BuildOptions) -> Result<ObvhsScene, ObvhsError> {
        ObvhsScene::build_with_preset(scene, options.quality.into())
    }

    /// Builds the BVH with one of obvhs's presets.
    pub fn build_with_preset(scene: &Scene, preset: ObvhsPreset) -> Result<ObvhsScene, ObvhsError> {
        let total = scene.rendered_triangle_count();
        to_u32(total, "triangles after flattening instances")?;
        let mut input = Vec::with_capacity(total);
        let mut data = Vec::with_capacity(total);
        let mut ids = Vec::with_capacity(total);
        let mut geoms = Vec::new();
        let mut world: Vec<Vec3> = Vec::new();
        for (ii, inst) in scene.instances.iter().enumerate() {
            let instance = to_u32(ii, "instances")?;
            let Some(mesh) = scene.meshes.get(inst.mesh) else {
                continue;
            };
            for (pi, prim) in mesh.primitives.iter().enumerate() {
                let geom = to_u32(geoms.len(), "primitives")?;
                geoms.push((instance, to_u32(pi, "primitives")?));
                world.clear();
                world.extend(
                    prim.positions
                        .iter()
                        .map(|p| inst.transform.transform_point3(*p)),
                );
                for (ti, tri) in prim.triangles.iter().enumerate() {
                    let [a, b, c] = tri.map(|i| world[i as usize]);
                    input.push(Triangle {
                        v0: a.to_array().into(),
                        v1: b.to_array().into(),
                        v2: c.to_array().into(),
                    });
                    data.push(TriData::new(a, b, c));
                    ids.push(TriId {
                        geom,
                        triangle: to_u32(ti, "triangles")?,
                    });
                }
            }
        }
        let mut bvh = if input.is_empty() {
            // obvhs's builder divides by the triangle count; an empty CwBvh traverses to a miss.
            CwBvh::default()
        } else {
            build_cwbvh_from_tris(&input, preset.params(), &mut Duration::default())
        };
        drop(input);
        // Lay the data out in the BVH's order; the BVH itself no longer needs the indices.
        let order = std::mem::take(&mut bvh.primitive_indices);
        let tris = order.iter().map(|&i| data[i as usize]).collect();
        let ids = order.iter().map(|&i| ids[i as usize]).collect();
        Ok(ObvhsScene {
            bvh,
            tris,
            ids,
            geoms,
            preset,
        })
    }

    /// The preset the BVH was built with.
    pub fn preset(&self) -> ObvhsPreset {
        self.preset
    }

    /// Flattened (instance, primitive) pairs: every primitive of every instance, in world space
    /// (the analogue of Embree's top-level geometries with everything baked).
    pub fn top_level_geometries(&self) -> usize {
        self.geoms.len()
    }

    /// Triangle references in the BVH's leaves (the scene's rendered triangles, plus the
    /// duplicates spatial pre-splits make).
    pub fn triangle_references(&self) -> usize {
        self.tris.len()
    }

    /// CWBVH nodes (80 bytes each).
    pub fn nodes(&self) -> usize {
        self.bvh.nodes.len()
    }

    /// Bytes held for queries: nodes, triangle data and id tables.
    pub fn memory_bytes(&self) -> usize {
        self.bvh.nodes.len() * std::mem::size_of::<::obvhs::cwbvh::node::CwBvhNode>()
            + self.tris.len() * std::mem::size_of::<TriData>()
            + self.ids.len() * std::mem::size_of::<TriId>()
            + self.geoms.len() * std::mem::size_of::<(u32, u32)>()
    }

    /// obvhs's ray, with `tmax` nudged up one ulp: obvhs accepts `t < tmax`, the trait's
    /// interval is closed. `None` for rays obvhs cannot take (non-finite origin or direction,
    /// or an empty or NaN interval), which meet nothing.
    #[inline]
    fn obvhs_ray(ray: &Ray) -> Option<ObvhsRay> {
        if !(ray.origin.is_finite() && ray.dir.is_finite() && ray.tmin <= ray.tmax) {
            return None;
        }
        Some(ObvhsRay::new(
            ray.origin.to_array().into(),
            ray.dir.to_array().into(),
            ray.tmin,
            next_up(ray.tmax),
        ))
    }

    /// `t`, `u`, `v` of stored triangle `i` if the ray meets it in `[tmin, limit)`.
    #[inline(always)]
    fn test(&self, ray: &Ray, i: usize, limit: f32) -> Option<(f32, f32, f32)> {
        match self.tris[i].intersect(ray.origin, ray.dir) {
            Some(h) if h.0 >= ray.tmin && h.0 < limit => Some(h),
            _ => None,
        }
    }
}

impl Accelerator for ObvhsScene {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let oray = ObvhsScene::obvhs_ray(ray)?;
        let mut hit = RayHit::none();
        let mut uv = (0.0, 0.0);
        // obvhs keeps the candidate whose returned t is below its ray's current tmax (the
        // closest so far) and then lowers tmax to it; the same comparison here decides whose
        // barycentrics to keep, so `uv` always belongs to `hit.primitive_id`.
        let found = self
            .bvh
            .ray_traverse(oray, &mut hit, |r, i| match self.test(ray, i, r.tmax) {
                Some((t, u, v)) => {
                    uv = (u, v);
                    t
                }
                None => f32::INFINITY,
            });
        if !found {
            return None;
        }
        let id = self.ids[hit.primitive_id as usize];
        let (instance, primitive) = self.geoms[id.geom as usize];
        Some(Hit {
            t: hit.t,
            u: uv.0,
            v: uv.1,
            instance,
            primitive,
            triangle: id.triangle,
        })
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        let Some(oray) = ObvhsScene::obvhs_ray(ray) else {
            return false;
        };
        // Stops at the first primitive whose returned t is below tmax.
        !self.bvh.ray_traverse_miss(oray, |r, i| {
            self.test(ray, i, r.tmax).map_or(f32::INFINITY, |h| h.0)
        })
    }
}

#[cfg(test)]
mod tests {
    use glam::Mat4;

    use super::*;
    use crate::scene::{Instance, Mesh, Primitive};

    fn quad() -> Mesh {
        Mesh {
            name: "quad".into(),
            primitives: vec![Primitive {
                positions: vec![
                    Vec3::new(0.0, 0.0, 0.0),
                    Vec3::new(1.0, 0.0, 0.0),
                    Vec3::new(1.0, 1.0, 0.0),
                    Vec3::new(0.0, 1.0, 0.0),
                ],
                triangles: vec![[0, 1, 2], [0, 2, 3]].into(),
                ..Default::default()
            }],
        }
    }

    fn scene(meshes: Vec<Mesh>, placements: &[(usize, Mat4)]) -> Scene {
        Scene {
            meshes,
            instances: placements
                .iter()
                .map(|(m, t)| Instance::new(*m, *t, String::new()))
                .collect(),
            ..Default::default()
        }
    }

    fn down(x: f32, y: f32, z: f32) -> Ray {
        Ray {
            origin: Vec3::new(x, y, z),
            dir: Vec3::NEG_Z,
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    }

    #[test]
    fn a_known_quad_gives_exact_t_u_v_in_embrees_convention() {
        let s = scene(vec![quad()], &[(0, Mat4::IDENTITY)]);
        for preset in ObvhsPreset::ALL {
            let accel = ObvhsScene::build_with_preset(&s, preset).unwrap();
            // (0.75, 0.25) in triangle 0 = (0,0,0) (1,0,0) (1,1,0): u = 0.5, v = 0.25.
            let h = accel.intersect(&down(0.75, 0.25, 5.0)).expect("hit");
            assert_eq!(
                (h.t, h.u, h.v, h.triangle),
                (5.0, 0.5, 0.25, 0),
                "{preset:?}"
            );
            // (0.25, 0.75) in triangle 1 = (0,0,0) (1,1,0) (0,1,0): u = 0.25, v = 0.5.
            let h = accel.intersect(&down(0.25, 0.75, 2.0)).expect("hit");
            assert_eq!(
                (h.t, h.u, h.v, h.triangle),
                (2.0, 0.25, 0.5, 1),
                "{preset:?}"
            );
            assert_eq!((h.instance, h.primitive), (0, 0));
            // From behind (two-sided, like Embree): the same point and barycentrics.
            let mut up = down(0.75, 0.25, -3.0);
            up.dir = Vec3::Z;
            let h = accel.intersect(&up).expect("hit from behind");
            assert_eq!((h.t, h.u, h.v, h.triangle), (3.0, 0.5, 0.25, 0));
        }
    }

    #[test]
    fn the_interval_is_closed_and_misses_miss() {
        let s = scene(vec![quad()], &[(0, Mat4::IDENTITY)]);
        let accel = ObvhsScene::build(&s, BuildOptions::default()).unwrap();
        assert!(accel.intersect(&down(1.5, 0.5, 5.0)).is_none());
        assert!(!accel.occluded(&down(1.5, 0.5, 5.0)));
        let mut r = down(0.5, 0.25, 5.0);
        r.tmax = 4.999;
        assert!(accel.intersect(&r).is_none());
        assert!(!accel.occluded(&r));
        r.tmax = 5.0;
        assert_eq!(accel.intersect(&r).map(|h| h.t), Some(5.0));
        assert!(accel.occluded(&r));
        r.tmin = 5.0;
        assert_eq!(accel.intersect(&r).map(|h| h.t), Some(5.0));
        r.tmin = 5.001;
        r.tmax = 9.0;
        assert!(accel.intersect(&r).is_none());
        assert!(!accel.occluded(&r));
        // Pointing away: nothing behind the origin.
        let mut away = down(0.5, 0.25, 5.0);
        away.dir = Vec3::Z;
        assert!(accel.intersect(&away).is_none());
        // Rays obvhs cannot take meet nothing instead of panicking.
        let mut bad = down(0.5, 0.25, 5.0);
        bad.dir = Vec3::new(f32::NAN, 0.0, -1.0);
        assert!(accel.intersect(&bad).is_none() && !accel.occluded(&bad));
    }

    #[test]
    fn the_closest_of_stacked_quads_wins_and_instances_map_back() {
        // One mesh placed at z = 0, −1, −2 (flattened three times) and a second mesh once.
        let placements: Vec<(usize, Mat4)> = (0..3)
            .map(|i| (0, Mat4::from_translation(Vec3::new(0.0, 0.0, -(i as f32)))))
            .chain([(1, Mat4::from_translation(Vec3::new(3.0, 0.0, 0.0)))])
            .collect();
        let s = scene(vec![quad(), quad()], &placements);
        let accel = ObvhsScene::build(&s, BuildOptions::default()).unwrap();
        assert_eq!(accel.top_level_geometries(), 4);
        assert_eq!(accel.triangle_references(), 8);
        let h = accel.intersect(&down(0.75, 0.25, 5.0)).unwrap();
        assert_eq!((h.t, h.instance, h.primitive, h.triangle), (5.0, 0, 0, 0));
        let mut r = down(0.75, 0.25, 5.0);
        r.tmin = 5.5;
        let h = accel.intersect(&r).unwrap();
        assert_eq!((h.t, h.instance, h.u, h.v), (6.0, 1, 0.5, 0.25));
        let h = accel.intersect(&down(3.25, 0.75, 1.0)).unwrap();
        assert_eq!((h.t, h.instance, h.triangle), (1.0, 3, 1));
        assert_eq!((h.u, h.v), (0.25, 0.5));
    }

    #[test]
    fn packets_use_the_per_lane_defaults_and_agree_with_single_rays() {
        let s = scene(vec![quad()], &[(0, Mat4::IDENTITY)]);
        let accel = ObvhsScene::build(&s, BuildOptions::default()).unwrap();
        let rays: [Ray; 8] =
            std::array::from_fn(|i| down(-0.1 + 0.17 * i as f32, 0.3, 1.0 + i as f32));
        let mut hits = [None; 8];
        accel.intersect8(&rays, 0b1011_0111, &mut hits);
        let mask = accel.occluded8(&rays, 0b1011_0111);
        for (i, r) in rays.iter().enumerate() {
            let on = 0b1011_0111 & (1 << i) != 0;
            assert_eq!(hits[i], if on { accel.intersect(r) } else { None });
            assert_eq!(mask & (1 << i) != 0, on && accel.occluded(r));
        }
    }

    #[test]
    fn a_single_triangle_builds_and_hits() {
        let mut m = quad();
        std::sync::Arc::make_mut(&mut m.primitives[0].triangles).truncate(1);
        let s = scene(vec![m], &[(0, Mat4::from_scale(Vec3::splat(2.0)))]);
        let accel = ObvhsScene::build(&s, BuildOptions::default()).unwrap();
        let h = accel.intersect(&down(1.5, 0.5, 5.0)).expect("hit");
        assert_eq!((h.t, h.u, h.v, h.triangle), (5.0, 0.5, 0.25, 0));
        assert!(accel.intersect(&down(0.5, 1.5, 5.0)).is_none());
    }

    #[test]
    fn an_empty_scene_misses_everything() {
        let accel = ObvhsScene::build(&Scene::default(), BuildOptions::default()).unwrap();
        assert_eq!(accel.nodes(), 0);
        assert!(accel.intersect(&down(0.0, 0.0, 1.0)).is_none());
        assert!(!accel.occluded(&down(0.0, 0.0, 1.0)));
    }

    #[test]
    fn quality_maps_to_obvhs_presets() {
        assert_eq!(ObvhsPreset::from(BuildQuality::Low), ObvhsPreset::FastBuild);
        assert_eq!(
            ObvhsPreset::from(BuildQuality::Medium),
            ObvhsPreset::MediumBuild
        );
        assert_eq!(
            ObvhsPreset::from(BuildQuality::High),
            ObvhsPreset::SlowBuild
        );
        assert!(ObvhsPreset::SlowBuild.params().pre_split);
        assert_eq!(ObvhsPreset::default().name(), "medium_build");
    }

    #[test]
    fn next_up_is_one_ulp() {
        assert_eq!(next_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_up(f32::INFINITY), f32::INFINITY);
        assert!(next_up(0.0) > 0.0);
        assert!(next_up(-1.0) > -1.0 && next_up(-1.0) < -0.99999);
    }

    #[test]
    fn the_scene_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<ObvhsScene>();
    }
}

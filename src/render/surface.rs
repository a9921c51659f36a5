//! What the renderer knows about a hit: world position, normals, texture coordinates and
//! material, computed from the scene's own data (not from the accelerator's), so every
//! backend shades the same.

use glam::{Mat3, Vec2, Vec3, Vec3A, Vec3Swizzles, Vec4};

use super::optics::gamma;
use super::phong::{self, Phong};
use crate::accel::Hit;
use crate::scene::{Material, Scene};

/// Per-instance data the renderer derives once before tracing.
#[derive(Debug, Clone)]
pub struct PreparedScene<'s> {
    /// The scene.
    pub scene: &'s Scene,
    /// Per instance, what a hit on it needs (one lookup per hit).
    instances: Vec<PreparedInstance>,
    /// Shading coefficients per material (index = material), then the default material's.
    phong: Vec<Phong>,
}

/// What the renderer derives from an instance's transform.
#[derive(Debug, Clone)]
struct PreparedInstance {
    /// The matrix that takes object-space normals to world space (inverse transpose of the
    /// upper 3×3; correct under non-uniform and negative scale).
    normal_matrix: Mat3,
    /// Whether the transform is the identity, so hits skip the matrix products.
    identity: bool,
    /// Whether it mirrors (negative determinant), which reverses the winding of the
    /// world-space vertices.
    mirrored: bool,
    /// For a mesh placed several times or moved by the animation posed, with a transform
    /// other than the identity (Embree intersects those in object space, after transforming
    /// the ray): how much the transforms' rounding adds to the hit point's error. obvhs
    /// flattens every instance into world space and needs none of it; the bound is kept for it
    /// too (the renderer does not know the backend), a few ULPs more than it needs.
    error: Option<InstanceError>,
}

/// The largest cancellation of Embree's plane normal the offset bound allows for (see
/// `PreparedScene::plane_test_error`).
const MAX_TILT: f32 = 1024.0;

/// What an instance transform adds to the error of a hit point on an instanced mesh, which
/// Embree intersects in object space: the world point is made of the object's vertices
/// transformed (here, ≤ γ(4) of the magnitudes per coordinate), and a ray spawned from it is
/// transformed back into object space by Embree with its own inverse of the matrix (the
/// product ≤ γ(4), the inverse's entries ≤ ~γ(5) for a well-conditioned matrix, more for an
/// ill-conditioned one).
#[derive(Debug, Clone, Copy)]
struct InstanceError {
    /// |M| (the linear part's absolute values) and |t| (its translation's).
    abs_linear: Mat3,
    abs_translation: Vec3,
    /// |M⁻¹| and the inverse's |t|.
    abs_inverse: Mat3,
    abs_inverse_translation: Vec3,
    /// How ill-conditioned the matrix is beyond a rotation and uniform scale: its condition
    /// (max-row-sum norms of M and M⁻¹ multiplied, at most 3 for those) over 3, at least 1.
    /// Embree's rounded inverse is off by about this much more.
    excess_condition: f32,
}

impl InstanceError {
    fn of(m: &glam::Mat4) -> Option<InstanceError> {
        let linear = Mat3::from_mat4(*m);
        let inverse = m.inverse();
        let inv_linear = Mat3::from_mat4(inverse);
        let abs = |a: Mat3| Mat3::from_cols(a.x_axis.abs(), a.y_axis.abs(), a.z_axis.abs());
        let row_sum = |a: Mat3| {
            let t = abs(a).transpose();
            (t.x_axis.element_sum())
                .max(t.y_axis.element_sum())
                .max(t.z_axis.element_sum())
        };
        let condition = row_sum(linear) * row_sum(inv_linear);
        condition.is_finite().then(|| InstanceError {
            abs_linear: abs(linear),
            abs_translation: m.w_axis.truncate().abs(),
            abs_inverse: abs(inv_linear),
            abs_inverse_translation: inverse.w_axis.truncate().abs(),
            excess_condition: (condition / 3.0).max(1.0),
        })
    }

    /// The bound, per world coordinate, for a hit whose object-space point has magnitudes
    /// `local_sum` (Σ |bᵢ|·|pᵢ|, componentwise) and whose world point has at most the
    /// magnitudes `world`: the vertices'
    /// transform γ(4)·(|M|·Σ|bᵢ||pᵢ| + Σ|bᵢ|·|t|), and the spawned origin's way back into object
    /// space, γ(9)·(|M⁻¹|·|p| + |t⁻¹|) (product and inverse) mapped to world by |M| and
    /// scaled by the excess condition.
    #[inline]
    fn bound(&self, local_sum: Vec3, weights: f32, world: Vec3) -> Vec3 {
        let forward = self.abs_linear * local_sum + weights * self.abs_translation;
        let back =
            self.abs_linear * (self.abs_inverse * world.abs() + self.abs_inverse_translation);
        gamma(4) * forward + gamma(9) * self.excess_condition * back
    }
}

/// The surface at a hit.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceHit<'s> {
    /// World-space hit point.
    pub position: Vec3,
    /// A bound on the distance, along the geometric normal, between `position` and the surface
    /// as the accelerator intersects it, plus what the accelerator's own plane test may err by:
    /// a ray spawned farther than this from `position` on one side starts on that side of the
    /// surface for any Embree kernel (see [`PreparedScene::surface`]).
    pub offset: f32,
    /// Unit geometric normal, world space, on the triangle's front side (counter-clockwise
    /// winding in object space; glTF's mirroring rule holds because normals transform by the
    /// inverse transpose).
    pub geometric_normal: Vec3,
    /// Unit interpolated shading normal, world space.
    pub shading_normal: Vec3,
    /// Interpolated tangent, world space (xyz, not normalised) with the bitangent's handedness
    /// in w: zero when the mesh has no tangents (only meshes a normal map is drawn on have).
    pub tangent: Vec4,
    /// Interpolated texture coordinates (zero when the mesh has none).
    pub uv: Vec2,
    /// The second set (`TEXCOORD_1`), likewise.
    pub uv1: Vec2,
    /// Interpolated vertex colour (`COLOR_0`, RGBA), multiplying the base colour; `None` when
    /// the mesh has none. An array rather than a `Vec4`: 20 bytes instead of 32 (`Vec4` is
    /// 16-byte aligned), in a struct every hit copies (measured: +4 M memcpy instructions in
    /// the bunny's render loop with the `Vec4`).
    pub color: Option<[f32; 4]>,
    /// The hit primitive's material.
    pub material: &'s Material,
    /// Its index in the scene's materials; `None` for the default material.
    pub material_index: Option<usize>,
    /// Its shading coefficients.
    pub phong: &'s Phong,
}

impl SurfaceHit<'_> {
    /// The texture coordinates texture reference `r` looks up with (its `TEXCOORD_n`).
    #[inline]
    pub fn uv_for(&self, r: &crate::scene::material::TextureRef) -> Vec2 {
        if r.tex_coord == 1 {
            self.uv1
        } else {
            self.uv
        }
    }
}

impl<'s> PreparedScene<'s> {
    /// Precomputes the normal matrices of every instance.
    pub fn new(scene: &'s Scene) -> PreparedScene<'s> {
        let counts = scene.instance_counts();
        let instances = scene
            .instances
            .iter()
            .map(|i| {
                let linear = Mat3::from_mat4(i.transform);
                let identity = i.transform == glam::Mat4::IDENTITY;
                // Embree instances: meshes placed several times, and those an animation moves.
                let shared = counts.get(i.mesh).is_some_and(|&c| c > 1) || i.animated;
                PreparedInstance {
                    normal_matrix: linear.inverse().transpose(),
                    identity,
                    mirrored: linear.determinant() < 0.0,
                    error: (shared && !identity)
                        .then(|| InstanceError::of(&i.transform))
                        .flatten(),
                }
            })
            .collect();
        let mut phong: Vec<Phong> = scene.materials.iter().map(phong::from_material).collect();
        phong.push(phong::from_material(
            &crate::scene::material::DEFAULT_MATERIAL,
        ));
        PreparedScene {
            scene,
            instances,
            phong,
        }
    }

    /// Shading coefficients of every material, the default material's last.
    pub fn phong_table(&self) -> &[Phong] {
        &self.phong
    }

    /// The materials primitives actually use (indices into [`Self::phong_table`]).
    pub fn used_materials(&self) -> Vec<usize> {
        let default = self.phong.len() - 1;
        let mut used = vec![false; self.phong.len()];
        for inst in &self.scene.instances {
            for (i, p) in self.scene.meshes[inst.mesh].primitives.iter().enumerate() {
                used[inst.material(i, p).unwrap_or(default).min(default)] = true;
            }
        }
        (0..used.len()).filter(|&i| used[i]).collect()
    }

    /// A bound on the distance along the unit geometric `normal` between a point interpolated
    /// with barycentric `weights` (absolute values) from the world-space vertices `world`
    /// (object-space `local`) of the instance `prepared` and the surface as the accelerator intersects it
    /// (see [`Self::surface`]).
    #[inline(always)]
    fn point_error(
        prepared: &PreparedInstance,
        local: &[Vec3; 3],
        world: &[Vec3; 3],
        weights: Vec3,
        normal: Vec3,
    ) -> f32 {
        // Σ|bᵢ|·|Wᵢ| in 4-wide SIMD (Vec3A): ~30 instructions a hit fewer than scalar Vec3.
        let [w0, w1, w2] = world.map(Vec3A::from);
        let magnitudes = w0.abs() * weights.x + w1.abs() * weights.y + w2.abs() * weights.z;
        let n = Vec3A::from(normal).abs();
        let mut d = gamma(7) * n.dot(magnitudes);
        if let Some(ie) = &prepared.error {
            let [p0, p1, p2] = local;
            let object = p0.abs() * weights.x + p1.abs() * weights.y + p2.abs() * weights.z;
            d += Vec3::from(n).dot(ie.bound(object, weights.element_sum(), magnitudes.into()));
        }
        if d.is_finite() {
            d
        } else {
            // Only coordinates near f32::MAX overflow: 256 ULPs of them instead (Wächter &
            // Binder's offset), still off the surface.
            256.0 * f32::EPSILON * magnitudes.max_element()
        }
    }

    /// What Embree's own plane test may err by, as a distance, for a ray starting near the
    /// triangle with world-space edges `e1`, `e2` (squared lengths `q1`, `q2`) and
    /// `inv_area` = 1 / |e₁ × e₂|.
    ///
    /// Embree's t for a ray from o is Ng·(v₀ − o) / Ng·d. The difference v₀ − o rounds by ε of
    /// itself and the dot product by γ(3); Ng, a cross product of rounded edges, errs per
    /// component by γ(3) of the same cross product taken over the edges' absolute values,
    /// |e₁| ×₊ |e₂| — which, relative to |Ng|, is large where the product cancels (a sliver not
    /// aligned with the axes, whose plane Embree's arithmetic really does tilt). So the
    /// distance errs by at most γ(5)·|v₀ − o|·(1 + |e₁ ×₊ e₂| / |Ng|), and |v₀ − o| is at most
    /// the longest edge, ≤ |e₁| + |e₂| ≤ √(2(|e₁|² + |e₂|²)).
    #[inline(always)]
    fn plane_test_error(e1: Vec3, e2: Vec3, q1: f32, q2: f32, inv_area: f32) -> f32 {
        let (a, b) = (Vec3A::from(e1).abs(), Vec3A::from(e2).abs());
        let cross_abs = a.yzx() * b.zxy() + a.zxy() * b.yzx();
        // The cancellation squared, t² = |e₁ ×₊ e₂|² / |Ng|², capped at 1024² (slivers ~1/1000
        // as wide as long, turned off the axes): beyond it the bound would grow to a sizeable
        // part of the triangle (10⁻⁵-wide slivers: up to 10⁵ ULPs), lifting shadow rays
        // visibly off it, while a re-hit needs a ray nearly along the sliver that crosses its
        // tilted plane within its width. Measured on 10⁻⁵-wide slivers
        // (tests/spawn_offsets.rs): no self-hit with the cap at 1024, 1 in 7588 rays at 256,
        // 7 at 64.
        let t2 = (cross_abs.length_squared() * inv_area * inv_area).min(MAX_TILT * MAX_TILT);
        // reach·(1 + t) ≤ √(2(|e₁|² + |e₂|²))·√(2(1 + t²)): one root (divisions and roots are
        // what a hit's surface costs most time in).
        let d = gamma(5) * 2.0 * ((q1 + q2) * (1.0 + t2)).sqrt();
        // Squares overflow only for coordinates near f32::MAX, and a degenerate triangle has
        // no area (inv_area infinite): the point's own bound is what is left.
        if d.is_finite() {
            d
        } else {
            0.0
        }
    }

    /// Evaluates the surface at `hit`. `None` only if the accelerator returned ids
    /// that do not exist in the scene (it never should).
    ///
    /// The hit point is interpolated from the triangle's world-space vertices — for a mesh placed
    /// once, the very floats the accelerator holds (each vertex transformed as the backends
    /// transform them) — with w = 1 − u − v from the accelerator's barycentrics. The weights
    /// sum to 1 up to w's own rounding, so whatever error an Embree kernel makes in u and v
    /// moves the point *along* the triangle's plane, never off it; only the interpolation's
    /// rounding does, by at most γ(7)·Σ|bᵢ·Wᵢ| per coordinate (pbrt-v4's bound; five roundings
    /// take place). The offset adds what Embree's own plane test may err by for a ray starting
    /// near the triangle (`plane_test_error`: γ(5) of |v₀ − o| times one plus how much Ng's
    /// cross product cancels, large for slivers); and for an instanced mesh, the transforms'
    /// rounding (`InstanceError`). Relative to the coordinates this is a few ULPs for a
    /// well-shaped triangle small against its distance from the origin, more for a triangle
    /// much larger than the coordinates of its points (the plane test: ~10⁻⁶ of its size)
    /// and for a sliver.
    #[inline(always)]
    pub fn surface<'p>(&'p self, hit: &Hit) -> Option<SurfaceHit<'p>> {
        let (inst, pi, prim, corners) = self.hit_triangle(hit)?;
        let [a, b, c] = corners.map(|i| i as usize);
        let (p0, p1, p2) = (prim.positions[a], prim.positions[b], prim.positions[c]);
        let (u, v) = (hit.u, hit.v);
        let w = 1.0 - u - v;
        let n = prim.normals[a] * w + prim.normals[b] * u + prim.normals[c] * v;
        let (w0, w1, w2, n) = if pi.identity {
            (p0, p1, p2, n)
        } else {
            let m = &inst.transform;
            let (w0, w1, w2) = (
                m.transform_point3(p0),
                m.transform_point3(p1),
                m.transform_point3(p2),
            );
            (w0, w1, w2, pi.normal_matrix * n)
        };
        // From the barycentrics rather than origin + t·dir: far more precise far from the
        // ray's origin, which the spawned rays' offset relies on.
        let interpolated = w0 * w + w1 * u + w2 * v;
        let (e1, e2) = (w1 - w0, w2 - w0);
        // The world-space winding is the object's mirrored where the transform mirrors
        // (det < 0); the front side stays the object's (glTF's rule: normals transform by the
        // inverse transpose).
        let face = if pi.mirrored {
            e2.cross(e1)
        } else {
            e1.cross(e2)
        };
        let area = face.length();
        // One division for the normal and the plane test (three for face / area).
        let inv_area = 1.0 / area;
        let geometric_normal = if area > 0.0 {
            face * inv_area
        } else {
            Vec3::ZERO
        };
        let (q1, q2, q3) = (
            e1.length_squared(),
            e2.length_squared(),
            (w2 - w1).length_squared(),
        );
        let (local, world) = ([p0, p1, p2], [w0, w1, w2]);
        let plane_test = Self::plane_test_error(e1, e2, q1, q2, inv_area);
        let weights = Vec3::new(w.abs(), u.abs(), v.abs());
        let offset = Self::point_error(pi, &local, &world, weights, geometric_normal) + plane_test;
        // The point kept 2·offset inside each of the triangle's edges (barycentrics raised to
        // at least 2·offset / altitude): one within rounding of an edge — at a concave corner,
        // within rounding of the adjacent surface (a wall meeting the ceiling) — would start
        // its spawned rays on that surface, which they then pass. An in-plane move of a few
        // ULPs, invisible in shading; where the triangle is too narrow for the margin (a
        // sliver narrower than 4·offset) the point stays where it is.
        let (position, offset) = {
            // bᵢ < 2·offset·|opposite edge| / area, by squares (no root on the common path).
            let k = 4.0 * offset * offset;
            let near = |b: f32, q: f32| {
                let s = b * area;
                s < 0.0 || s * s < k * q
            };
            if (near(w, q3) || near(u, q2) || near(v, q1)) && area > 0.0 {
                let floor = Vec3::new(q3.sqrt(), q2.sqrt(), q1.sqrt()) * (2.0 * offset / area);
                if floor.element_sum() < 1.0 {
                    let raised = Vec3::new(w, u, v).max(floor);
                    let inside = raised / raised.element_sum();
                    let pulled = w0 * inside.x + w1 * inside.y + w2 * inside.z;
                    // The bound of the point actually used (its weights changed a little).
                    let again = Self::point_error(pi, &local, &world, inside, geometric_normal)
                        + plane_test;
                    (pulled, offset.max(again))
                } else {
                    (interpolated, offset)
                }
            } else {
                (interpolated, offset)
            }
        };
        // Interpolated normals can cancel on sharp creases; fall back to the face's.
        let shading_normal = n.try_normalize().unwrap_or(geometric_normal);
        let tangent = if prim.tangents.is_empty() {
            Vec4::ZERO
        } else {
            let t = prim.tangents[a] * w + prim.tangents[b] * u + prim.tangents[c] * v;
            // Tangents are directions along the surface: the linear part of the transform
            // carries them (normals take its inverse transpose); w is the first vertex's.
            let xyz = if pi.identity {
                t.truncate()
            } else {
                Mat3::from_mat4(inst.transform) * t.truncate()
            };
            // A mirroring transform (det < 0) turns N × T the other way round relative to the
            // bitangent it carries (M·B): the handedness flips with it.
            let w = prim.tangents[a].w;
            xyz.extend(if pi.mirrored { -w } else { w })
        };
        let interpolate = |set: &[Vec2]| {
            if set.is_empty() {
                Vec2::ZERO
            } else {
                set[a] * w + set[b] * u + set[c] * v
            }
        };
        let (uv, uv1) = (interpolate(&prim.uvs), interpolate(&prim.uvs1));
        let color = (!prim.colors.is_empty())
            .then(|| (prim.colors[a] * w + prim.colors[b] * u + prim.colors[c] * v).to_array());
        let material_index = inst
            .material(hit.primitive as usize, prim)
            .filter(|&m| m < self.phong.len() - 1);
        let phong = &self.phong[material_index.unwrap_or(self.phong.len() - 1)];
        Some(SurfaceHit {
            position,
            offset,
            geometric_normal,
            shading_normal,
            tangent,
            uv,
            uv1,
            color,
            material: self.scene.material_at(material_index),
            material_index,
            phong,
        })
    }

    /// The instance, its prepared transforms, the primitive and the vertex indices of the
    /// triangle `hit` names (`None` for ids the scene does not have).
    #[inline(always)]
    fn hit_triangle(
        &self,
        hit: &Hit,
    ) -> Option<(
        &crate::scene::Instance,
        &PreparedInstance,
        &crate::scene::Primitive,
        [u32; 3],
    )> {
        let inst = self.scene.instances.get(hit.instance as usize)?;
        let prim = self
            .scene
            .meshes
            .get(inst.mesh)?
            .primitives
            .get(hit.primitive as usize)?;
        let &corners = prim.triangles.get(hit.triangle as usize)?;
        let pi = self.instances.get(hit.instance as usize)?;
        Some((inst, pi, prim, corners))
    }

    /// The world-space corners of the triangle `hit` names (its barycentrics unused).
    pub fn world_corners(&self, hit: &Hit) -> Option<[Vec3; 3]> {
        let (inst, pi, prim, corners) = self.hit_triangle(hit)?;
        Self::placed_corners(inst, pi, prim, corners)
    }

    /// The corners `corners` of `prim` placed in the world by `inst`.
    #[inline]
    fn placed_corners(
        inst: &crate::scene::Instance,
        pi: &PreparedInstance,
        prim: &crate::scene::Primitive,
        corners: [u32; 3],
    ) -> Option<[Vec3; 3]> {
        let [p0, p1, p2] = corners.map(|i| prim.positions.get(i as usize).copied());
        let (p0, p1, p2) = (p0?, p1?, p2?);
        Some(if pi.identity {
            [p0, p1, p2]
        } else {
            let m = &inst.transform;
            [p0, p1, p2].map(|p| m.transform_point3(p))
        })
    }

    /// How many units of each UV set (0 and 1) a unit of length on the hit's triangle spans,
    /// world space: √(A_uv / A) of its areas in the set and in the world (0 where the mesh has
    /// no such set or the triangle no area). What turns a ray cone's width into a texture
    /// footprint ([`super::texture_mips`]).
    pub fn uv_density(&self, hit: &Hit) -> [f32; 2] {
        let none = [0.0; 2];
        let Some((inst, pi, prim, [a, b, c])) = self.hit_triangle(hit) else {
            return none;
        };
        let Some([p0, p1, p2]) = Self::placed_corners(inst, pi, prim, [a, b, c]) else {
            return none;
        };
        let area = (p1 - p0).cross(p2 - p0).length();
        let density = |set: &[glam::Vec2]| -> f32 {
            let uv = [a, b, c].map(|i| set.get(i as usize).copied());
            let [Some(t0), Some(t1), Some(t2)] = uv else {
                return 0.0;
            };
            let uv_area = (t1 - t0).perp_dot(t2 - t0).abs();
            let d = (uv_area / area).sqrt();
            if d.is_finite() {
                d
            } else {
                0.0
            }
        };
        [density(&prim.uvs), density(&prim.uvs1)]
    }

    /// The world-space corners of the triangle `hit` names with their unit vertex normals.
    fn world_corner_normals(&self, hit: &Hit) -> Option<[(Vec3, Vec3); 3]> {
        let (inst, pi, prim, [a, b, c]) = self.hit_triangle(hit)?;
        let corner = |i: u32| -> Option<(Vec3, Vec3)> {
            let (p, n) = (
                *prim.positions.get(i as usize)?,
                *prim.normals.get(i as usize)?,
            );
            Some(if pi.identity {
                (p, n.normalize_or_zero())
            } else {
                (
                    inst.transform.transform_point3(p),
                    (pi.normal_matrix * n).normalize_or_zero(),
                )
            })
        };
        Some([corner(a)?, corner(b)?, corner(c)?])
    }

    /// The curvature of the shading normals across the hit's triangle, world space, per unit
    /// length: positive where the surface bulges towards the side `facing` (a unit normal on
    /// the side the ray came from), as a sphere of radius r seen from outside (1/r), negative
    /// inside it, 0 on flat shading. The mean over the triangle's edges of Δn·Δp / |Δp|² of
    /// the unit vertex normals: what widens a ray cone a mirror reflects (the reflected
    /// directions turn by 2κ per unit of the cone's width).
    pub fn curvature(&self, hit: &Hit, facing: Vec3) -> f32 {
        let Some([v0, v1, v2]) = self.world_corner_normals(hit) else {
            return 0.0;
        };
        let mut sum = 0.0;
        let mut edges = 0;
        for ((pa, na), (pb, nb)) in [(v0, v1), (v1, v2), (v2, v0)] {
            let dp = pb - pa;
            let len2 = dp.length_squared();
            if len2 > 0.0 {
                sum += (nb - na).dot(dp) / len2;
                edges += 1;
            }
        }
        if edges == 0 {
            return 0.0;
        }
        let k = sum / edges as f32;
        let side = (v0.1 + v1.1 + v2.1).dot(facing);
        let k = if side < 0.0 { -k } else { k };
        if k.is_finite() {
            k
        } else {
            0.0
        }
    }

    /// Where a shadow ray of a smooth-shaded hit starts towards a light that is above its
    /// shading normal but below its flat triangle (the shadow terminator): the point lifted
    /// onto the smooth surface the vertex normals describe (Hanika 2021, "Hacking the Shadow
    /// Terminator", Ray Tracing Gems II ch. 4). With P the hit point, b_i its barycentrics and
    /// V_i, n_i the corners and their unit normals (turned to the side `facing`, a unit
    /// normal on the side the ray came from), P is projected onto each corner's tangent plane
    /// where it lies below it and the projections are averaged with the barycentrics:
    /// P′ = P + Σ b_i · max(0, (V_i − P)·n_i) · n_i. On a convex patch P′ sits above the flat
    /// triangle by about the patch's bulge, so a light just past the triangle's horizon is
    /// seen over the neighbouring triangles as the smooth surface would see it (Cycles lifts
    /// its shadow rays the same way). `None` where the lift is nothing (flat shading, a
    /// concave patch) or the hit names no triangle.
    pub fn terminator_point(&self, hit: &Hit, facing: Vec3) -> Option<Vec3> {
        let corners = self.world_corner_normals(hit)?;
        let flip = if (corners[0].1 + corners[1].1 + corners[2].1).dot(facing) < 0.0 {
            -1.0
        } else {
            1.0
        };
        let weights = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let p = corners[0].0 * weights[0] + corners[1].0 * weights[1] + corners[2].0 * weights[2];
        let mut lift = Vec3::ZERO;
        for ((v, n), b) in corners.into_iter().zip(weights) {
            let n = n * flip;
            lift += n * (b * (v - p).dot(n).max(0.0));
        }
        let lifted = p + lift;
        (lift.dot(facing) > 0.0 && lifted.is_finite()).then_some(lifted)
    }
}

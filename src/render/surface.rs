//! What the renderer knows about a hit: world position, normals, texture coordinates and
//! material, computed from the scene's own data (not from the accelerator's), so every
//! backend shades the same.

use glam::{Mat3, Vec2, Vec3};

use super::optics::gamma;
use super::phong::{self, Phong};
use crate::accel::Hit;
use crate::scene::{Material, Scene};

/// Per-instance data the renderer derives once before tracing.
#[derive(Debug, Clone)]
pub struct PreparedScene<'s> {
    /// The scene.
    pub scene: &'s Scene,
    /// Per instance: the matrix that takes object-space normals to world space (inverse
    /// transpose of the upper 3×3; correct under non-uniform and negative scale).
    normal_matrices: Vec<Mat3>,
    /// Per instance: whether its transform is the identity, so hits skip the matrix products.
    identity: Vec<bool>,
    /// Per instance of a mesh placed several times with a transform other than the identity
    /// (Embree intersects those in object space, after transforming the ray): how much the
    /// transforms' rounding adds to the hit point's error ([`InstanceError`]).
    instance_error: Vec<Option<InstanceError>>,
    /// Shading coefficients per material (index = material), then the default material's.
    phong: Vec<Phong>,
}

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
    /// `local_sum` (Σ |bᵢ|·|pᵢ|, componentwise) and whose world point is `world`: the vertices'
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
    /// Interpolated texture coordinates (zero when the mesh has none).
    pub uv: Vec2,
    /// The hit primitive's material.
    pub material: &'s Material,
    /// Its index in the scene's materials; `None` for the default material.
    pub material_index: Option<usize>,
    /// Its shading coefficients.
    pub phong: &'s Phong,
}

impl<'s> PreparedScene<'s> {
    /// Precomputes the normal matrices of every instance.
    pub fn new(scene: &'s Scene) -> PreparedScene<'s> {
        let normal_matrices = scene
            .instances
            .iter()
            .map(|i| Mat3::from_mat4(i.transform).inverse().transpose())
            .collect();
        let identity: Vec<bool> = scene
            .instances
            .iter()
            .map(|i| i.transform == glam::Mat4::IDENTITY)
            .collect();
        let counts = scene.instance_counts();
        let instance_error = scene
            .instances
            .iter()
            .zip(&identity)
            .map(|(i, &id)| {
                let shared = counts.get(i.mesh).is_some_and(|&c| c > 1);
                (shared && !id)
                    .then(|| InstanceError::of(&i.transform))
                    .flatten()
            })
            .collect();
        let mut phong: Vec<Phong> = scene.materials.iter().map(phong::from_material).collect();
        phong.push(phong::from_material(
            &crate::scene::material::DEFAULT_MATERIAL,
        ));
        PreparedScene {
            scene,
            normal_matrices,
            identity,
            instance_error,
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
            for p in &self.scene.meshes[inst.mesh].primitives {
                used[p.material.unwrap_or(default).min(default)] = true;
            }
        }
        (0..used.len()).filter(|&i| used[i]).collect()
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
    /// near the triangle: its t = Ng·(v₀ − o) / Ng·d rounds ~γ(6) of |v₀ − o| times the
    /// triangle's shape factor |e₁||e₂| / |e₁ × e₂| (large for slivers); and for an instanced
    /// mesh, the transforms' rounding ([`InstanceError`]).
    #[inline(always)]
    pub fn surface<'p>(&'p self, hit: &Hit) -> Option<SurfaceHit<'p>> {
        let inst = self.scene.instances.get(hit.instance as usize)?;
        let prim = self
            .scene
            .meshes
            .get(inst.mesh)?
            .primitives
            .get(hit.primitive as usize)?;
        let [a, b, c] = prim
            .triangles
            .get(hit.triangle as usize)?
            .map(|i| i as usize);
        let (p0, p1, p2) = (prim.positions[a], prim.positions[b], prim.positions[c]);
        let (u, v) = (hit.u, hit.v);
        let w = 1.0 - u - v;
        let n = prim.normals[a] * w + prim.normals[b] * u + prim.normals[c] * v;
        let i = hit.instance as usize;
        let (w0, w1, w2, n) = if self.identity[i] {
            (p0, p1, p2, n)
        } else {
            let m = &inst.transform;
            let (w0, w1, w2) = (
                m.transform_point3(p0),
                m.transform_point3(p1),
                m.transform_point3(p2),
            );
            (w0, w1, w2, self.normal_matrices[i] * n)
        };
        // From the barycentrics rather than origin + t·dir: far more precise far from the
        // ray's origin, which the spawned rays' offset relies on.
        let interpolated = w0 * w + w1 * u + w2 * v;
        let (e1, e2) = (w1 - w0, w2 - w0);
        let (l1, l2) = (e1.length(), e2.length());
        let face = e1.cross(e2);
        let area = face.length();
        let geometric_normal = if area > 0.0 { face / area } else { Vec3::ZERO };
        let offset = {
            let n_abs = geometric_normal.abs();
            let weights = Vec3::new(w.abs(), u.abs(), v.abs());
            let magnitudes = w0.abs() * weights.x + w1.abs() * weights.y + w2.abs() * weights.z;
            let mut error = gamma(7) * magnitudes;
            if let Some(ie) = &self.instance_error[i] {
                let local = p0.abs() * weights.x + p1.abs() * weights.y + p2.abs() * weights.z;
                error += ie.bound(local, weights.element_sum(), interpolated);
            }
            let reach = (w0 - interpolated)
                .abs()
                .max((w1 - interpolated).abs())
                .max((w2 - interpolated).abs())
                .element_sum();
            let shape = if area > 0.0 { l1 * l2 / area } else { 1.0 };
            let plane_test = gamma(6) * reach * (1.0 + shape);
            let d = n_abs.dot(error) + plane_test;
            // Finite for every triangle that reaches the renderer (degenerate ones are
            // dropped at loading); a NaN or infinity would poison the ray's origin.
            if d.is_finite() {
                d
            } else {
                0.0
            }
        };
        // The point kept 2·offset inside each of the triangle's edges (barycentrics raised to
        // at least 2·offset / altitude): one within rounding of an edge — at a concave corner,
        // within rounding of the adjacent surface (a wall meeting the ceiling) — would start
        // its spawned rays on that surface, which they then pass. An in-plane move of a few
        // ULPs, invisible in shading.
        let position = {
            let b = Vec3::new(w, u, v);
            let opposite = Vec3::new((w2 - w1).length(), l2, l1);
            let floor = opposite * (2.0 * offset / area);
            if b.cmplt(floor).any() && area > 0.0 {
                let inside = if floor.element_sum() < 1.0 {
                    let raised = b.max(floor);
                    raised / raised.element_sum()
                } else {
                    // A triangle smaller than the error: its centroid.
                    Vec3::splat(1.0 / 3.0)
                };
                w0 * inside.x + w1 * inside.y + w2 * inside.z
            } else {
                interpolated
            }
        };
        // Interpolated normals can cancel on sharp creases; fall back to the face's.
        let shading_normal = n.try_normalize().unwrap_or(geometric_normal);
        let uv = if prim.uvs.is_empty() {
            Vec2::ZERO
        } else {
            prim.uvs[a] * w + prim.uvs[b] * hit.u + prim.uvs[c] * hit.v
        };
        let material_index = prim.material.filter(|&m| m < self.phong.len() - 1);
        let phong = &self.phong[material_index.unwrap_or(self.phong.len() - 1)];
        Some(SurfaceHit {
            position,
            offset,
            geometric_normal,
            shading_normal,
            uv,
            material: self.scene.material_of(prim),
            material_index,
            phong,
        })
    }
}

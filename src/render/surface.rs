//! What the renderer knows about a hit: world position, normals, texture coordinates and
//! material, computed from the scene's own data (not from the accelerator's), so every
//! backend shades the same.

use glam::{Mat3, Vec2, Vec3};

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
    /// Per instance: whether its transform is the identity (meshes placed once are baked into
    /// world space), so hits skip both matrix products.
    identity: Vec<bool>,
    /// Shading coefficients per material (index = material), then the default material's.
    phong: Vec<Phong>,
}

/// The surface at a hit.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceHit<'s> {
    /// World-space hit point.
    pub position: Vec3,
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
        let identity = scene
            .instances
            .iter()
            .map(|i| i.transform == glam::Mat4::IDENTITY)
            .collect();
        let mut phong: Vec<Phong> = scene.materials.iter().map(phong::from_material).collect();
        phong.push(phong::from_material(
            &crate::scene::material::DEFAULT_MATERIAL,
        ));
        PreparedScene {
            scene,
            normal_matrices,
            identity,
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
        let w = 1.0 - hit.u - hit.v;
        // From the barycentrics rather than origin + t·dir: far more precise far from the
        // ray's origin, which the spawned rays' offset relies on.
        let local = p0 * w + p1 * hit.u + p2 * hit.v;
        let face = (p1 - p0).cross(p2 - p0);
        let n = prim.normals[a] * w + prim.normals[b] * hit.u + prim.normals[c] * hit.v;
        let i = hit.instance as usize;
        let (position, face, n) = if self.identity[i] {
            (local, face, n)
        } else {
            let nm = self.normal_matrices[i];
            (inst.transform.transform_point3(local), nm * face, nm * n)
        };
        let geometric_normal = face.normalize_or_zero();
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
            geometric_normal,
            shading_normal,
            uv,
            material: self.scene.material_of(prim),
            material_index,
            phong,
        })
    }
}

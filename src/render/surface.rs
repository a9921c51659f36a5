//! What the renderer knows about a hit: world position, normals, texture coordinates and
//! material, computed from the scene's own data (not from the accelerator's), so every
//! backend shades the same.

use glam::{Mat3, Vec2, Vec3};

use crate::accel::{Hit, Ray};
use crate::scene::{Material, Scene};

/// Per-instance data the renderer derives once before tracing.
#[derive(Debug, Clone)]
pub struct PreparedScene<'s> {
    /// The scene.
    pub scene: &'s Scene,
    /// Per instance: the matrix that takes object-space normals to world space (inverse
    /// transpose of the upper 3×3; correct under non-uniform and negative scale).
    normal_matrices: Vec<Mat3>,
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
}

impl<'s> PreparedScene<'s> {
    /// Precomputes the normal matrices of every instance.
    pub fn new(scene: &'s Scene) -> PreparedScene<'s> {
        let normal_matrices = scene
            .instances
            .iter()
            .map(|i| Mat3::from_mat4(i.transform).inverse().transpose())
            .collect();
        PreparedScene {
            scene,
            normal_matrices,
        }
    }

    /// Evaluates the surface at `hit` on `ray`. `None` only if the accelerator returned ids
    /// that do not exist in the scene (it never should).
    #[inline]
    pub fn surface(&self, ray: &Ray, hit: &Hit) -> Option<SurfaceHit<'s>> {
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
        let nm = self.normal_matrices[hit.instance as usize];
        let (p0, p1, p2) = (prim.positions[a], prim.positions[b], prim.positions[c]);
        let geometric_normal = (nm * (p1 - p0).cross(p2 - p0)).normalize_or_zero();
        let w = 1.0 - hit.u - hit.v;
        let n = prim.normals[a] * w + prim.normals[b] * hit.u + prim.normals[c] * hit.v;
        // Interpolated normals can cancel on sharp creases; fall back to the face's.
        let shading_normal = (nm * n).try_normalize().unwrap_or(geometric_normal);
        let uv = if prim.uvs.is_empty() {
            Vec2::ZERO
        } else {
            prim.uvs[a] * w + prim.uvs[b] * hit.u + prim.uvs[c] * hit.v
        };
        Some(SurfaceHit {
            position: ray.origin + ray.dir * hit.t,
            geometric_normal,
            shading_normal,
            uv,
            material: self.scene.material_of(prim),
        })
    }
}

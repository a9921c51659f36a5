//! Tangents for normal maps (and the other tangent frames: the coat's normal map, the
//! anisotropy direction): where a primitive is drawn with such a material and the file gives no
//! `TANGENT`, glTF asks for MikkTSpace tangents computed from the positions, normals and the
//! texture's texture coordinates. They are generated with the maintained
//! port `bevy_mikktspace` (byte-identical to the reference implementation), only for the
//! primitives that need them: a scene without normal maps generates none.
//!
//! MikkTSpace gives a tangent per triangle corner; a vertex whose corners get different
//! tangents (a UV seam, a mirrored chart) is split into one vertex per tangent.

use std::collections::HashMap;

use glam::{Vec2, Vec3, Vec4};

use super::{Primitive, Scene};

/// Generates the tangents every primitive drawn with a material needing a tangent frame needs (none where the file
/// gave them or the primitive has no texture coordinates); returns how many primitives got
/// them.
pub fn generate_where_needed(scene: &mut Scene) -> usize {
    // (mesh, primitive) → the UV set tangents follow (the normal texture's, …).
    let mut needed: HashMap<(usize, usize), u32> = HashMap::new();
    for inst in &scene.instances {
        let Some(mesh) = scene.meshes.get(inst.mesh) else {
            continue;
        };
        for (i, prim) in mesh.primitives.iter().enumerate() {
            if !prim.tangents.is_empty() {
                continue;
            }
            let material = scene.material_at(inst.material(i, prim));
            if let Some(set) = material.pbr.as_ref().and_then(|p| p.tangent_uv_set()) {
                if !uv_set(prim, set).is_empty() {
                    needed.entry((inst.mesh, i)).or_insert(set);
                }
            }
        }
    }
    let count = needed.len();
    for ((mesh, prim), set) in needed {
        if let Some(p) = scene
            .meshes
            .get_mut(mesh)
            .and_then(|m| m.primitives.get_mut(prim))
        {
            generate(p, set);
        }
    }
    count
}

/// MikkTSpace over one primitive, on the normal texture's UV set with v flipped: glTF's v runs
/// down the image while a normal map's +Y (green) points up it, which is MikkTSpace's +v with
/// the origin at the bottom (as Blender's exporter does). The set is taken untransformed, as a
/// file's own `TANGENT`s are: the texture's `KHR_texture_transform` turns either frame at the
/// hit (`render::hit_material`), so generated and given tangents agree.
fn generate(prim: &mut Primitive, set: u32) {
    let uvs: Vec<Vec2> = uv_set(prim, set)
        .iter()
        .map(|&uv| Vec2::new(uv.x, 1.0 - uv.y))
        .collect();
    let mut geometry = Corners {
        prim,
        uvs: &uvs,
        tangents: vec![None; prim.triangles.len() * 3],
    };
    // An error means a mesh MikkTSpace cannot work on (no triangles); keep the fallback.
    let _ = bevy_mikktspace::generate_tangents(&mut geometry);
    let corners = geometry.tangents;
    split_by_tangent(prim, &corners);
}

/// The texture coordinates of UV set `set` (`TEXCOORD_1`, or `_0` for any other).
fn uv_set(prim: &Primitive, set: u32) -> &[Vec2] {
    if set == 1 {
        &prim.uvs1
    } else {
        &prim.uvs
    }
}

/// The primitive's vertices re-indexed so that each vertex has one tangent: corner `c` of
/// triangle `t` gets `corners[3t + c]` (a corner MikkTSpace left without one gets a tangent
/// perpendicular to its normal).
fn split_by_tangent(prim: &mut Primitive, corners: &[Option<Vec4>]) {
    let n = prim.positions.len();
    let mut tangents: Vec<Option<Vec4>> = vec![None; n];
    let mut extra: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let key = |t: Vec4| t.to_array().map(f32::to_bits);
    for (t, tri) in std::sync::Arc::make_mut(&mut prim.triangles)
        .iter_mut()
        .enumerate()
    {
        for (c, v) in tri.iter_mut().enumerate() {
            let vi = *v as usize;
            let tangent = corners
                .get(3 * t + c)
                .copied()
                .flatten()
                .unwrap_or_else(|| fallback(prim.normals[vi]));
            match tangents[vi] {
                None => tangents[vi] = Some(tangent),
                Some(existing) if key(existing) == key(tangent) => {}
                Some(_) => {
                    let split = *extra.entry((*v, key(tangent))).or_insert_with(|| {
                        prim.positions.push(prim.positions[vi]);
                        prim.normals.push(prim.normals[vi]);
                        if !prim.uvs.is_empty() {
                            prim.uvs.push(prim.uvs[vi]);
                        }
                        if !prim.uvs1.is_empty() {
                            prim.uvs1.push(prim.uvs1[vi]);
                        }
                        if !prim.colors.is_empty() {
                            prim.colors.push(prim.colors[vi]);
                        }
                        tangents.push(Some(tangent));
                        prim.copied_from.push(vi as u32);
                        (prim.positions.len() - 1) as u32
                    });
                    *v = split;
                }
            }
        }
    }
    prim.tangents = tangents
        .into_iter()
        .zip(&prim.normals)
        .map(|(t, &n)| t.unwrap_or_else(|| fallback(n)))
        .collect();
}

/// A unit tangent perpendicular to `n`, right-handed: for vertices no triangle gives one.
fn fallback(n: Vec3) -> Vec4 {
    n.any_orthonormal_vector().extend(1.0)
}

/// The primitive as MikkTSpace reads it (triangles, corner by corner) and the tangents it
/// writes back, per corner.
struct Corners<'p> {
    prim: &'p Primitive,
    uvs: &'p [Vec2],
    tangents: Vec<Option<Vec4>>,
}

impl Corners<'_> {
    fn vertex(&self, face: usize, vert: usize) -> usize {
        self.prim.triangles[face][vert] as usize
    }
}

impl bevy_mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.prim.triangles.len()
    }

    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }

    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.prim.positions[self.vertex(face, vert)].to_array()
    }

    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.prim.normals[self.vertex(face, vert)].to_array()
    }

    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[self.vertex(face, vert)].to_array()
    }

    fn set_tangent(
        &mut self,
        tangent_space: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        if let (Some(ts), Some(slot)) = (tangent_space, self.tangents.get_mut(face * 3 + vert)) {
            *slot = Some(Vec4::from(ts.tangent_encoded()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Primitive;

    /// A quad in z = 0 whose u runs along +x and v along −y (glTF's v points down the image):
    /// the tangent is +x, and the bitangent B = w·(N × T) must point up the image, +y; N × T
    /// is +y, so w = +1.
    #[test]
    fn a_quad_gets_the_tangent_along_u() {
        let mut p = Primitive {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            normals: vec![Vec3::Z; 4],
            uvs: vec![
                Vec2::new(0.0, 1.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 0.0),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]].into(),
            ..Default::default()
        };
        generate(&mut p, 0);
        assert_eq!(p.tangents.len(), p.positions.len());
        for t in &p.tangents {
            assert!((t.truncate() - Vec3::X).length() < 1e-5, "{t}");
            assert_eq!(t.w, 1.0, "{t}");
        }
    }
}

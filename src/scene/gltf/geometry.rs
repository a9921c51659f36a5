//! glTF meshes → [`Mesh`]es: one per glTF mesh, one [`Primitive`] per triangle primitive —
//! except that glTF meshes whose primitives read the same accessors (differing at most in
//! their materials) share one `Mesh`, placed with each one's materials.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::{accessor, Context};
use crate::scene::{LoadError, Mesh, Primitive, Warnings};

/// How a glTF mesh is placed: the scene mesh holding its geometry, and its materials where
/// they differ from that mesh's (one per primitive).
#[derive(Debug, Clone)]
pub(super) struct MeshUse {
    pub mesh: usize,
    pub materials: Option<Arc<[Option<usize>]>>,
}

/// What a primitive's geometry is read from: its mode and its POSITION, NORMAL, TEXCOORD_0,
/// TEXCOORD_1, TANGENT, COLOR_0 and index accessors. Two glTF meshes with the same list have
/// the same geometry (AnisotropyStrengthTest's 49 meshes share one, tangents included).
type GeometryKey = Vec<(u32, usize, [Option<usize>; 6])>;

/// Converts every mesh of the document; `uses[i]` says how glTF mesh `i` is placed. A mesh
/// whose geometry another mesh already has (the 100 spheres of one grid, each with its own
/// material) is not decoded again: it shares that mesh (so shared geometry costs its memory
/// once, in the scene and in the accelerator, which instances it).
pub(super) fn meshes(
    cx: &Context<'_>,
    warnings: &mut Warnings,
) -> Result<(Vec<Mesh>, Vec<MeshUse>), LoadError> {
    let mut meshes = Vec::new();
    let mut uses = Vec::new();
    let mut seen: HashMap<GeometryKey, usize> = HashMap::new();
    for mesh in cx.document.meshes() {
        let key = geometry_key(&mesh);
        if let Some(&shared) = key.as_ref().and_then(|k| seen.get(k)) {
            let materials: Vec<Option<usize>> = mesh
                .primitives()
                .filter(|p| TriangleMode::of(p.mode()).is_some())
                .map(|p| p.material().index())
                .collect();
            uses.push(MeshUse {
                mesh: shared,
                materials: Some(materials.into()),
            });
            continue;
        }
        let index = meshes.len();
        meshes.push(convert_mesh(cx, &mesh, warnings)?);
        if let Some(k) = key {
            seen.insert(k, index);
        }
        uses.push(MeshUse {
            mesh: index,
            materials: None,
        });
    }
    Ok((meshes, uses))
}

/// The mesh's [`GeometryKey`]; `None` (never shared) for a mesh with morph targets, whose
/// identity is more than its base shape's accessors.
fn geometry_key(mesh: &gltf::Mesh<'_>) -> Option<GeometryKey> {
    mesh.primitives()
        .map(|p| {
            let index = |s: gltf::Semantic| p.get(&s).map(|a| a.index());
            (p.morph_targets().len() == 0).then(|| {
                (
                    p.mode().as_gl_enum(),
                    index(gltf::Semantic::Positions).unwrap_or(usize::MAX),
                    [
                        index(gltf::Semantic::Normals),
                        index(gltf::Semantic::TexCoords(0)),
                        index(gltf::Semantic::TexCoords(1)),
                        index(gltf::Semantic::Tangents),
                        index(gltf::Semantic::Colors(0)),
                        p.indices().map(|a| a.index()),
                    ],
                )
            })
        })
        .collect()
}

fn convert_mesh(
    cx: &Context<'_>,
    mesh: &gltf::Mesh<'_>,
    warnings: &mut Warnings,
) -> Result<Mesh, LoadError> {
    let name = mesh
        .name()
        .map_or_else(|| format!("mesh {}", mesh.index()), super::bounded_name);
    let mut primitives = Vec::new();
    for prim in mesh.primitives() {
        let Some(kind) = TriangleMode::of(prim.mode()) else {
            warnings.skipped_non_triangle_primitives += 1;
            continue;
        };
        let where_ = format!("mesh '{name}' primitive {}", prim.index());
        primitives.push(convert_primitive(cx, &prim, kind, &where_, warnings)?);
    }
    Ok(Mesh { name, primitives })
}

fn convert_primitive(
    cx: &Context<'_>,
    prim: &gltf::Primitive<'_>,
    kind: TriangleMode,
    where_: &str,
    warnings: &mut Warnings,
) -> Result<Primitive, LoadError> {
    let bad = |e: String| LoadError::invalid(cx.path, format!("{where_}: {e}"));
    let positions_accessor = prim
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| bad("no POSITION attribute".into()))?;
    let positions: Vec<Vec3> =
        accessor::read_floats::<3>(&positions_accessor, cx.buffers, &cx.budget)
            .map_err(bad)?
            .into_iter()
            .map(Vec3::from)
            .collect();
    let n = positions.len();
    // An optional attribute of N floats per vertex, empty when the primitive has none.
    fn attribute<const N: usize, T: From<[f32; N]>>(
        cx: &Context<'_>,
        prim: &gltf::Primitive<'_>,
        semantic: gltf::Semantic,
    ) -> Result<Vec<T>, String> {
        match prim.get(&semantic) {
            Some(a) => Ok(accessor::read_floats::<N>(&a, cx.buffers, &cx.budget)?
                .into_iter()
                .map(T::from)
                .collect()),
            None => Ok(Vec::new()),
        }
    }
    // Missing normals are generated by validate::clean.
    let normals: Vec<Vec3> = attribute::<3, _>(cx, prim, gltf::Semantic::Normals).map_err(bad)?;
    let uvs: Vec<Vec2> = attribute::<2, _>(cx, prim, gltf::Semantic::TexCoords(0)).map_err(bad)?;
    let uvs1: Vec<Vec2> = attribute::<2, _>(cx, prim, gltf::Semantic::TexCoords(1)).map_err(bad)?;
    let tangents: Vec<Vec4> = attribute::<4, _>(cx, prim, gltf::Semantic::Tangents).map_err(bad)?;
    let colors = vertex_colors(cx, prim).map_err(bad)?;
    for (what, len) in [
        ("NORMAL", normals.len()),
        ("COLOR_0", colors.len()),
        ("TEXCOORD_0", uvs.len()),
        ("TEXCOORD_1", uvs1.len()),
        ("TANGENT", tangents.len()),
    ] {
        if len != 0 && len != n {
            return Err(bad(format!("{len} {what} values for {n} positions")));
        }
    }
    let indices: Vec<u32> = match prim.indices() {
        Some(a) => accessor::read_indices(&a, cx.buffers, &cx.budget).map_err(bad)?,
        None => {
            let n =
                u32::try_from(n).map_err(|_| bad(format!("{n} vertices exceed 32-bit indices")))?;
            (0..n).collect()
        }
    };
    if kind == TriangleMode::List && indices.len() % 3 != 0 {
        warnings.messages.push(format!(
            "{where_}: {} indices is not a multiple of 3; the last {} ignored",
            indices.len(),
            indices.len() % 3
        ));
    }
    Ok(Primitive {
        positions,
        normals,
        uvs,
        uvs1,
        tangents,
        colors,
        triangles: triangulate(kind, &indices).into(),
        material: prim.material().index(),
        copied_from: Vec::new(),
    })
}

/// `COLOR_0` as linear RGBA: VEC3 or VEC4, float or normalised unsigned byte/short (the
/// accessor reader normalises), alpha 1 for VEC3. Empty without the attribute.
fn vertex_colors(cx: &Context<'_>, prim: &gltf::Primitive<'_>) -> Result<Vec<Vec4>, String> {
    let Some(a) = prim.get(&gltf::Semantic::Colors(0)) else {
        return Ok(Vec::new());
    };
    Ok(match a.dimensions() {
        gltf::accessor::Dimensions::Vec3 => accessor::read_floats::<3>(&a, cx.buffers, &cx.budget)?
            .into_iter()
            .map(|c| Vec3::from(c).extend(1.0))
            .collect(),
        _ => accessor::read_floats::<4>(&a, cx.buffers, &cx.budget)?
            .into_iter()
            .map(Vec4::from)
            .collect(),
    })
}

/// The primitive modes that describe triangles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum TriangleMode {
    List,
    Strip,
    Fan,
}

impl TriangleMode {
    /// `None` for points and lines, which a ray tracer cannot hit.
    pub(super) fn of(mode: Mode) -> Option<TriangleMode> {
        match mode {
            Mode::Triangles => Some(TriangleMode::List),
            Mode::TriangleStrip => Some(TriangleMode::Strip),
            Mode::TriangleFan => Some(TriangleMode::Fan),
            Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => None,
        }
    }
}

/// Expands an index sequence to triangles, keeping the winding glTF specifies
/// (§3.7.2.1 "Topology types"): strip triangle `i` is `(p_i, p_{i+1+i%2}, p_{i+2-i%2})`, fan
/// triangle `i` is `(p_{i+1}, p_{i+2}, p_0)`. Degenerate ones (repeated indices, used to join
/// strips) are left for `validate::clean` to drop and count.
pub(super) fn triangulate(mode: TriangleMode, idx: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        TriangleMode::List => idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        TriangleMode::Strip => (0..idx.len().saturating_sub(2))
            .map(|i| {
                let odd = i % 2;
                [idx[i], idx[i + 1 + odd], idx[i + 2 - odd]]
            })
            .collect(),
        TriangleMode::Fan => (0..idx.len().saturating_sub(2))
            .map(|i| [idx[i + 1], idx[i + 2], idx[0]])
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_ignores_a_trailing_partial_triangle() {
        assert_eq!(
            triangulate(TriangleMode::List, &[0, 1, 2, 3, 4]),
            vec![[0, 1, 2]]
        );
    }

    #[test]
    fn strip_alternates_to_keep_the_winding() {
        // A quad 0-1-2-3 as a strip: both triangles counter-clockwise like the first.
        assert_eq!(
            triangulate(TriangleMode::Strip, &[0, 1, 2, 3, 4]),
            vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]
        );
        assert!(triangulate(TriangleMode::Strip, &[0, 1]).is_empty());
    }

    #[test]
    fn fan_pivots_on_the_first_vertex() {
        assert_eq!(
            triangulate(TriangleMode::Fan, &[7, 1, 2, 3]),
            vec![[1, 2, 7], [2, 3, 7]]
        );
        assert!(triangulate(TriangleMode::Fan, &[]).is_empty());
    }

    #[test]
    fn strip_and_fan_windings_agree_with_the_list_for_a_planar_quad() {
        // Quad in the XY plane, counter-clockwise seen from +Z.
        let p = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let normal = |t: [u32; 3]| {
            let [a, b, c] = t.map(|i| p[i as usize]);
            (b - a).cross(c - a).z
        };
        let strip = triangulate(TriangleMode::Strip, &[0, 1, 3, 2]);
        let fan = triangulate(TriangleMode::Fan, &[0, 1, 2, 3]);
        assert!(strip.iter().chain(&fan).all(|&t| normal(t) > 0.0));
    }
}

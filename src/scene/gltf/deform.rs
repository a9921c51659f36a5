//! glTF skins and morph targets → [`Deformation`]s: for every placed node whose mesh has morph
//! targets or whose node has a skin, the joints' influences (`JOINTS_n`/`WEIGHTS_n`, every
//! set, integer or normalised weights), the morph targets' POSITION/NORMAL/TANGENT
//! displacements (sparse ones included), the weights at rest and the skin's joints and inverse
//! bind matrices. Each glTF mesh's data and each skin are read once however many nodes use
//! them; each placement gets a posed copy of its mesh ([`crate::scene::deform`]).

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Mat4, Vec3};

use super::geometry::TriangleMode;
use super::{accessor, Context};
use crate::scene::deform::{
    normalise, Deformation, Influences, MorphTarget, PrimitiveDeformation, Skin,
};
use crate::scene::{LoadError, Scene};

/// Finds the deformed placements among `scene`'s instances and gives each its posed mesh.
pub(super) fn attach(cx: &Context<'_>, scene: &mut Scene) -> Result<(), LoadError> {
    let nodes: Vec<gltf::Node<'_>> = cx.document.nodes().collect();
    let mut meshes: HashMap<usize, Arc<[PrimitiveDeformation]>> = HashMap::new();
    let mut skins: HashMap<usize, Skin> = HashMap::new();
    for i in 0..scene.instances.len() {
        let Some(placement) = scene.instances[i].placement else {
            continue;
        };
        let Some(node) = scene
            .visits
            .get(placement.visit)
            .and_then(|v| nodes.get(v.node))
        else {
            continue;
        };
        let Some(mesh) = node.mesh() else {
            continue;
        };
        let morphs = triangle_primitives(&mesh).any(|p| p.morph_targets().len() > 0);
        let skin = match node.skin() {
            Some(s) => Some(match skins.get(&s.index()) {
                Some(k) => k.clone(),
                None => {
                    let k = read_skin(cx, &s)?;
                    skins.insert(s.index(), k.clone());
                    k
                }
            }),
            None => None,
        };
        if !morphs && skin.is_none() {
            continue;
        }
        let joints = skin.as_ref().map_or(0, |s| s.joints.len());
        let data = match meshes.get(&mesh.index()) {
            Some(d) => d.clone(),
            None => {
                let d: Arc<[PrimitiveDeformation]> = read_mesh(cx, &mesh, skin.is_some())?.into();
                meshes.insert(mesh.index(), d.clone());
                d
            }
        };
        if let Some((j, _)) = data
            .iter()
            .flat_map(|p| p.influences.iter().flatten())
            .find(|(j, _)| *j as usize >= joints && skin.is_some())
        {
            return Err(LoadError::invalid(
                cx.path,
                format!(
                    "node {}: mesh {} names joint {j}, but its skin has {joints} joints",
                    node.index(),
                    mesh.index()
                ),
            ));
        }
        let targets = data.iter().map(|p| p.targets.len()).max().unwrap_or(0);
        let mut weights: Vec<f32> = node
            .weights()
            .or_else(|| mesh.weights())
            .map(<[f32]>::to_vec)
            .unwrap_or_default();
        weights.resize(targets, 0.0);
        let rest_mesh = scene.instances[i].mesh;
        // Each placement's posed copy comes out of the file's decoding budget: a thousand
        // nodes sharing one skinned mesh cannot make a small file allocate a thousand copies.
        let copy_bytes = scene.meshes.get(rest_mesh).map_or(0, |m| {
            m.primitives
                .iter()
                .map(|p| {
                    p.positions.len() * (12 + 12)
                        + p.tangents.len() * 16
                        + (p.uvs.len() + p.uvs1.len()) * 8
                        + p.colors.len() * 16
                        + p.triangles.len() * 12
                })
                .sum()
        });
        cx.budget.take(copy_bytes).map_err(|e| {
            LoadError::invalid(
                cx.path,
                format!(
                    "node {}: the posed copy of its deformed mesh: {e}",
                    node.index()
                ),
            )
        })?;
        let Some(copy) = scene.meshes.get(rest_mesh).cloned() else {
            continue;
        };
        let posed_mesh = scene.meshes.len();
        scene.meshes.push(copy);
        let inst = &mut scene.instances[i];
        inst.mesh = posed_mesh;
        if skin.is_some() {
            // Placed by its joints: the posed vertices are in world space.
            inst.transform = placement.local;
            inst.placement = None;
        }
        scene.deformations.push(Deformation {
            rest_mesh,
            posed_mesh,
            instance: i,
            node: node.index(),
            primitives: data,
            weights,
            skin,
        });
    }
    Ok(())
}

/// The primitives the geometry loader converts, in its order.
fn triangle_primitives<'a>(
    mesh: &gltf::Mesh<'a>,
) -> impl Iterator<Item = gltf::Primitive<'a>> + 'a {
    mesh.primitives()
        .filter(|p| TriangleMode::of(p.mode()).is_some())
}

/// A skin's joints and inverse bind matrices (identity where the file gives none).
fn read_skin(cx: &Context<'_>, skin: &gltf::Skin<'_>) -> Result<Skin, LoadError> {
    let bad = |e: String| LoadError::invalid(cx.path, format!("skin {}: {e}", skin.index()));
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let inverse_bind = match skin.inverse_bind_matrices() {
        Some(a) => {
            let m: Vec<Mat4> = accessor::read_floats::<16>(&a, cx.buffers, &cx.budget)
                .map_err(|e| bad(format!("inverseBindMatrices: {e}")))?
                .into_iter()
                .map(|c| Mat4::from_cols_array(&c))
                .collect();
            if m.len() < joints.len() {
                return Err(bad(format!(
                    "{} inverse bind matrices for {} joints",
                    m.len(),
                    joints.len()
                )));
            }
            if let Some(k) = m.iter().position(|m| !m.is_finite()) {
                return Err(bad(format!("inverse bind matrix {k} is not finite")));
            }
            m
        }
        None => vec![Mat4::IDENTITY; joints.len()],
    };
    Ok(Skin {
        joints,
        inverse_bind,
    })
}

/// Per triangle primitive of `mesh`: its influences (when `skinned`) and morph targets.
fn read_mesh(
    cx: &Context<'_>,
    mesh: &gltf::Mesh<'_>,
    skinned: bool,
) -> Result<Vec<PrimitiveDeformation>, LoadError> {
    let mut out = Vec::new();
    for prim in triangle_primitives(mesh) {
        let where_ = format!("mesh {} primitive {}", mesh.index(), prim.index());
        let bad = |e: String| LoadError::invalid(cx.path, format!("{where_}: {e}"));
        let n = prim
            .get(&gltf::Semantic::Positions)
            .map_or(0, |a| a.count());
        let influences = if skinned {
            read_influences(cx, &prim, n).map_err(bad)?
        } else {
            Vec::new()
        };
        let mut targets = Vec::new();
        for (k, t) in prim.morph_targets().enumerate() {
            let read = |a: Option<gltf::Accessor<'_>>, what: &str| -> Result<Vec<Vec3>, String> {
                let Some(a) = a else {
                    return Ok(Vec::new());
                };
                let v: Vec<Vec3> = accessor::read_floats::<3>(&a, cx.buffers, &cx.budget)
                    .map_err(|e| format!("morph target {k} {what}: {e}"))?
                    .into_iter()
                    .map(Vec3::from)
                    .collect();
                if v.len() != n {
                    return Err(format!(
                        "morph target {k} {what}: {} values for {n} vertices",
                        v.len()
                    ));
                }
                if v.iter().any(|d| !d.is_finite()) {
                    return Err(format!("morph target {k} {what}: non-finite displacement"));
                }
                Ok(v)
            };
            targets.push(MorphTarget {
                positions: read(t.positions(), "POSITION").map_err(bad)?,
                normals: read(t.normals(), "NORMAL").map_err(bad)?,
                tangents: read(t.tangents(), "TANGENT").map_err(bad)?,
            });
        }
        out.push(PrimitiveDeformation {
            influences,
            targets,
        });
    }
    Ok(out)
}

/// Every `JOINTS_n`/`WEIGHTS_n` set of a primitive of `n` vertices, joined per vertex and
/// normalised. A set with joints but no weights (or the reverse) is an error.
fn read_influences(
    cx: &Context<'_>,
    prim: &gltf::Primitive<'_>,
    n: usize,
) -> Result<Vec<Influences>, String> {
    let mut out: Vec<Influences> = vec![Vec::new(); n];
    for set in 0u32.. {
        let joints = prim.get(&gltf::Semantic::Joints(set));
        let weights = prim.get(&gltf::Semantic::Weights(set));
        let (joints, weights) = match (joints, weights) {
            (None, None) => break,
            (Some(j), Some(w)) => (j, w),
            _ => return Err(format!("JOINTS_{set} and WEIGHTS_{set} must come together")),
        };
        if !matches!(
            joints.data_type(),
            gltf::accessor::DataType::U8 | gltf::accessor::DataType::U16
        ) || joints.normalized()
        {
            return Err(format!(
                "JOINTS_{set} must be unsigned bytes or shorts, found {:?}",
                joints.data_type()
            ));
        }
        let j = accessor::read_floats::<4>(&joints, cx.buffers, &cx.budget)
            .map_err(|e| format!("JOINTS_{set}: {e}"))?;
        let w = accessor::read_floats::<4>(&weights, cx.buffers, &cx.budget)
            .map_err(|e| format!("WEIGHTS_{set}: {e}"))?;
        if j.len() != n || w.len() != n {
            return Err(format!(
                "JOINTS_{set}/WEIGHTS_{set}: {}/{} values for {n} vertices",
                j.len(),
                w.len()
            ));
        }
        for (v, (j, w)) in j.iter().zip(&w).enumerate() {
            for c in 0..4 {
                if w[c] != 0.0 {
                    out[v].push((j[c] as u16, w[c]));
                }
            }
        }
    }
    for i in &mut out {
        normalise(i);
    }
    Ok(out)
}

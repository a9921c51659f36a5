//! `KHR_materials_variants`: the root's list of variant names and each primitive's mappings
//! (material → variants), read from the JSON (the gltf crate's feature is off) and checked:
//! a mapping naming a material or variant that does not exist is skipped with a warning.

use serde_json::Value;

use super::geometry::TriangleMode;
use super::Context;
use crate::scene::variants::{Mapping, Variants};
use crate::scene::Scene;

/// The file's variants, and a mapping per (instance, primitive, variant) of `scene`'s
/// instances (which the nodes have already placed).
pub(super) fn read(cx: &Context<'_>, scene: &mut Scene) {
    let root = cx.document.as_json();
    let names: Vec<String> = root
        .extensions
        .as_ref()
        .and_then(|e| e.others.get("KHR_materials_variants"))
        .and_then(|v| v.get("variants"))
        .and_then(Value::as_array)
        .map(|list| {
            list.iter()
                .enumerate()
                .map(|(i, v)| match v.get("name").and_then(Value::as_str) {
                    Some(n) if !n.is_empty() => super::bounded_name(n),
                    _ => format!("variant {i}"),
                })
                .collect()
        })
        .unwrap_or_default();
    if names.is_empty() {
        return;
    }
    let materials = cx.document.materials().len();
    let nodes: Vec<gltf::Node<'_>> = cx.document.nodes().collect();
    let mut mappings = Vec::new();
    // Bad mappings counted once per primitive of the file, however many nodes place it.
    let mut skipped = 0usize;
    let mut counted = std::collections::HashSet::new();
    // A skinned instance has no placement (posing cleared it): its deformation names the node.
    let deformed: std::collections::HashMap<usize, usize> = scene
        .deformations
        .iter()
        .map(|d| (d.instance, d.node))
        .collect();
    for (instance, inst) in scene.instances.iter().enumerate() {
        let node = inst
            .placement
            .and_then(|p| scene.visits.get(p.visit))
            .map(|v| v.node)
            .or_else(|| deformed.get(&instance).copied());
        let Some(mesh) = node.and_then(|n| nodes.get(n)).and_then(gltf::Node::mesh) else {
            continue;
        };
        let triangles = mesh
            .primitives()
            .filter(|p| TriangleMode::of(p.mode()).is_some());
        for (primitive, prim) in triangles.enumerate() {
            let first = counted.insert((mesh.index(), prim.index()));
            let json = &root.meshes[mesh.index()].primitives[prim.index()];
            let Some(list) = json
                .extensions
                .as_ref()
                .and_then(|e| e.others.get("KHR_materials_variants"))
                .and_then(|v| v.get("mappings"))
                .and_then(Value::as_array)
            else {
                continue;
            };
            for m in list {
                let material = m.get("material").and_then(Value::as_u64);
                let variants = m.get("variants").and_then(Value::as_array);
                let (Some(material), Some(variants)) = (material, variants) else {
                    skipped += usize::from(first);
                    continue;
                };
                for v in variants {
                    match (v.as_u64(), usize::try_from(material)) {
                        (Some(v), Ok(material))
                            if (v as usize) < names.len() && material < materials =>
                        {
                            mappings.push(Mapping {
                                instance,
                                primitive,
                                variant: v as usize,
                                material,
                            })
                        }
                        _ => skipped += usize::from(first),
                    }
                }
            }
        }
    }
    if skipped > 0 {
        scene.warnings.messages.push(format!(
            "{}: {skipped} KHR_materials_variants mapping(s) name a material or variant that does not exist; skipped",
            cx.path.display()
        ));
    }
    scene.variants = Variants { names, mappings };
}

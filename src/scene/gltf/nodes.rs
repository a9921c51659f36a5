//! The node hierarchy: world transforms, mesh instances (including `EXT_mesh_gpu_instancing`),
//! cameras and `KHR_lights_punctual` lights.
//!
//! Traversal is depth-first, pre-order, children in the order the file lists them, starting from
//! the default scene's root nodes (else the first scene's; with no scenes at all, every node that
//! is nobody's child, in index order). Instances, cameras and lights are appended in that order,
//! so `Scene::cameras[0]` is the first camera met in that traversal, stably from run to run.

use glam::{Mat4, Quat, Vec3};
use gltf::json::camera::Type as CameraType;
use gltf::json::validation::Checked;
use serde_json::Value;

use super::geometry::MeshUse;
use super::{accessor, Context};
use crate::scene::animation::{Local, Trs};
use crate::scene::{
    Attached, Camera, Instance, Light, LightKind, LoadError, NodeVisit, Placement, Projection,
    Scene,
};

/// A DAG (a node with several parents, which glTF forbids) can make the number of paths through
/// the hierarchy exponential; past this many visits per node the file is refused.
const VISITS_PER_NODE: usize = 8;

/// Walks the scene's node trees and appends instances, cameras and lights to `scene`; `uses`
/// maps glTF meshes to the scene's (see `geometry::meshes`).
pub(super) fn place(
    cx: &Context<'_>,
    uses: &[MeshUse],
    scene: &mut Scene,
) -> Result<(), LoadError> {
    let node_count = cx.document.nodes().len();
    let budget = node_count.saturating_mul(VISITS_PER_NODE).max(1024);
    let mut visits = 0usize;
    let roots = root_nodes(cx.document);
    // Each root node is an asset, named by the node; an unnamed root by the file where it is
    // the only one, else `node N`.
    let file = cx
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let first_asset = scene.assets.len();
    scene.assets.extend(roots.iter().map(|n| {
        match n.name().map(super::bounded_name).filter(|s| !s.is_empty()) {
            Some(name) => name,
            None if roots.len() == 1 && !file.is_empty() => file.clone(),
            None => format!("node {}", n.index()),
        }
    }));
    // Every node's rest transform, for posing the scene at a time of an animation.
    scene.nodes = cx
        .document
        .nodes()
        .map(|n| match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                Local::Matrix(Mat4::from_cols_array_2d(&matrix))
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => Local::Trs(Trs {
                translation: Vec3::from(translation),
                rotation: Quat::from_array(rotation),
                scale: Vec3::from(scale),
            }),
        })
        .collect();
    // (node, parent's world transform, depth, asset, the parent's visit); popped in
    // pre-order.
    let mut stack: Vec<(gltf::Node<'_>, Mat4, usize, usize, Option<usize>)> = roots
        .into_iter()
        .enumerate()
        .rev()
        .map(|(i, n)| (n, Mat4::IDENTITY, 1, first_asset + i, None))
        .collect();
    while let Some((node, parent, depth, asset, parent_visit)) = stack.pop() {
        // A path longer than the node count repeats a node: the hierarchy has a cycle.
        if depth > node_count {
            return Err(LoadError::invalid(
                cx.path,
                format!("node hierarchy has a cycle (through node {})", node.index()),
            ));
        }
        visits += 1;
        if visits > budget {
            return Err(LoadError::invalid(
                cx.path,
                format!("node hierarchy is not a tree: more than {budget} node visits"),
            ));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let this = scene.visits.len();
        scene.visits.push(NodeVisit {
            node: node.index(),
            parent: parent_visit,
        });
        visit(cx, uses, &node, world, asset, this, scene)?;
        let children: Vec<_> = node.children().collect();
        stack.extend(
            children
                .into_iter()
                .rev()
                .map(|c| (c, world, depth + 1, asset, Some(this))),
        );
    }
    Ok(())
}

/// The nodes traversal starts from.
fn root_nodes(doc: &gltf::Document) -> Vec<gltf::Node<'_>> {
    if let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) {
        return scene.nodes().collect();
    }
    let mut is_child = vec![false; doc.nodes().len()];
    for child in doc.nodes().flat_map(|n| n.children()) {
        if let Some(flag) = is_child.get_mut(child.index()) {
            *flag = true;
        }
    }
    doc.nodes().filter(|n| !is_child[n.index()]).collect()
}

/// Records what one node carries, placed by its world transform.
fn visit(
    cx: &Context<'_>,
    uses: &[MeshUse],
    node: &gltf::Node<'_>,
    world: Mat4,
    asset: usize,
    visit: usize,
    scene: &mut Scene,
) -> Result<(), LoadError> {
    let name = super::bounded_name(node.name().unwrap_or_default());
    if let Some(mesh) = node.mesh() {
        // A negative determinant mirrors the mesh and, per glTF, flips its front faces. The
        // transform is kept as is; the renderer flips the geometric normal back for such
        // instances (render/surface.rs).
        let placements = match gpu_instances(cx, node)? {
            Some(locals) => locals,
            None => vec![Mat4::IDENTITY],
        };
        let used = uses.get(mesh.index()).ok_or_else(|| {
            LoadError::invalid(
                cx.path,
                format!(
                    "node {}: mesh {} does not exist",
                    node.index(),
                    mesh.index()
                ),
            )
        })?;
        // What compositors list the placement as: the node's name, else the mesh's (taken
        // from the mesh where it is shown), else `node N`.
        let shown = if name.is_empty() && mesh.name().is_none_or(str::is_empty) {
            format!("node {}", node.index())
        } else {
            name.clone()
        };
        scene
            .instances
            .extend(placements.into_iter().map(|local| Instance {
                mesh: used.mesh,
                transform: world * local,
                name: shown.clone(),
                materials: used.materials.clone(),
                asset,
                placement: Some(Placement { visit, local }),
                animated: false,
            }));
    }
    if let Some(camera) = node.camera() {
        let camera = convert_camera(cx, camera.index(), &name, world)?;
        scene.cameras.push(camera);
        scene.attached.push(Attached::Camera {
            index: scene.cameras.len() - 1,
            visit,
        });
    }
    if let Some(light) = node.light() {
        match convert_light(&light, &name, world) {
            Some(l) => {
                scene.lights.push(l);
                scene.attached.push(Attached::Light {
                    index: scene.lights.len() - 1,
                    visit,
                });
            }
            None => scene.warnings.messages.push(format!(
                "node {} '{name}': light skipped, its transform has no direction",
                node.index()
            )),
        }
    }
    Ok(())
}

/// The per-instance transforms of `EXT_mesh_gpu_instancing`, relative to the node; `None` when
/// the node does not use the extension.
fn gpu_instances(cx: &Context<'_>, node: &gltf::Node<'_>) -> Result<Option<Vec<Mat4>>, LoadError> {
    let Some(ext) = node.extension_value("EXT_mesh_gpu_instancing") else {
        return Ok(None);
    };
    let bad = |e: String| {
        LoadError::invalid(
            cx.path,
            format!("node {} EXT_mesh_gpu_instancing: {e}", node.index()),
        )
    };
    let attributes = ext
        .get("attributes")
        .and_then(Value::as_object)
        .ok_or_else(|| bad("no 'attributes' object".into()))?;
    let accessor_of = |name: &str| -> Result<Option<gltf::Accessor<'_>>, LoadError> {
        let Some(v) = attributes.get(name) else {
            return Ok(None);
        };
        let index = v
            .as_u64()
            .ok_or_else(|| bad(format!("{name} is not an accessor index")))?;
        cx.document
            .accessors()
            .nth(usize::try_from(index).unwrap_or(usize::MAX))
            .map(Some)
            .ok_or_else(|| bad(format!("{name} accessor {index} does not exist")))
    };
    let read3 = |name| -> Result<Option<Vec<Vec3>>, LoadError> {
        accessor_of(name)?
            .map(|a| {
                accessor::read_floats::<3>(&a, cx.buffers, &cx.budget)
                    .map(|v| v.into_iter().map(Vec3::from).collect())
            })
            .transpose()
            .map_err(bad)
    };
    let translations = read3("TRANSLATION")?;
    let scales = read3("SCALE")?;
    let rotations = accessor_of("ROTATION")?
        .map(|a| accessor::read_floats::<4>(&a, cx.buffers, &cx.budget))
        .transpose()
        .map_err(bad)?;
    instance_transforms(
        translations.as_deref(),
        rotations.as_deref(),
        scales.as_deref(),
    )
    .map(Some)
    .map_err(bad)
}

/// Combines the instancing attributes (any of which may be absent) into `T * R * S` matrices.
/// Rotations are normalised, since normalised-integer quaternions are only nearly unit length.
pub(super) fn instance_transforms(
    translations: Option<&[Vec3]>,
    rotations: Option<&[[f32; 4]]>,
    scales: Option<&[Vec3]>,
) -> Result<Vec<Mat4>, String> {
    let counts = [
        translations.map(<[_]>::len),
        rotations.map(<[_]>::len),
        scales.map(<[_]>::len),
    ];
    let mut present = counts.iter().flatten();
    let Some(&count) = present.next() else {
        return Err("none of TRANSLATION, ROTATION, SCALE given".into());
    };
    if present.any(|&c| c != count) {
        return Err(format!(
            "attribute counts differ: {counts:?} (TRANSLATION, ROTATION, SCALE)"
        ));
    }
    (0..count)
        .map(|i| {
            let t = translations.map_or(Vec3::ZERO, |v| v[i]);
            let s = scales.map_or(Vec3::ONE, |v| v[i]);
            let r = match rotations {
                None => Quat::IDENTITY,
                Some(v) => {
                    let q = Quat::from_array(v[i]);
                    if q.is_finite() && q.length_squared() > 0.0 {
                        q.normalize()
                    } else {
                        return Err(format!(
                            "instance {i}: rotation {:?} is not a quaternion",
                            v[i]
                        ));
                    }
                }
            };
            Ok(Mat4::from_scale_rotation_translation(s, r, t))
        })
        .collect()
}

/// Reads camera `index` from the JSON (the `gltf` crate's `projection()` unwraps the projection
/// object matching `type`, which the validator does not check is present).
fn convert_camera(
    cx: &Context<'_>,
    index: usize,
    node_name: &str,
    world: Mat4,
) -> Result<Camera, LoadError> {
    let bad = |e: &str| LoadError::invalid(cx.path, format!("camera {index}: {e}"));
    let json = cx
        .document
        .as_json()
        .cameras
        .get(index)
        .ok_or_else(|| bad("does not exist"))?;
    let projection = match json.type_ {
        Checked::Valid(CameraType::Perspective) => {
            let p = json
                .perspective
                .as_ref()
                .ok_or_else(|| bad("type is perspective but 'perspective' is missing"))?;
            Projection::Perspective {
                yfov: p.yfov,
                aspect_ratio: p.aspect_ratio,
            }
        }
        Checked::Valid(CameraType::Orthographic) => {
            let o = json
                .orthographic
                .as_ref()
                .ok_or_else(|| bad("type is orthographic but 'orthographic' is missing"))?;
            Projection::Orthographic {
                xmag: o.xmag,
                ymag: o.ymag,
            }
        }
        Checked::Invalid => return Err(bad("unknown type")),
    };
    Ok(Camera {
        name: json
            .name
            .as_deref()
            .map_or_else(|| node_name.to_string(), super::bounded_name),
        projection,
        world_from_camera: world,
    })
}

/// A punctual light at the node: position from the origin, direction from local −Z. `None` when
/// the transform collapses the direction (zero scale).
fn convert_light(
    light: &gltf::khr_lights_punctual::Light<'_>,
    node_name: &str,
    world: Mat4,
) -> Option<Light> {
    use gltf::khr_lights_punctual::Kind;
    let position = world.transform_point3(Vec3::ZERO);
    let direction = || world.transform_vector3(Vec3::NEG_Z).try_normalize();
    let kind = match light.kind() {
        Kind::Point => LightKind::Point { position },
        Kind::Directional => LightKind::Directional {
            direction: direction()?,
        },
        Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => LightKind::Spot {
            position,
            direction: direction()?,
            inner_cone: inner_cone_angle,
            outer_cone: outer_cone_angle,
        },
    };
    Some(Light {
        name: light
            .name()
            .map_or_else(|| node_name.to_string(), super::bounded_name),
        kind,
        color: Vec3::from(light.color()),
        intensity: light.intensity(),
        range: light.range(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_1_SQRT_2;

    #[test]
    fn instancing_applies_scale_then_rotation_then_translation() {
        let t = [Vec3::new(10.0, 0.0, 0.0)];
        // 90° about +Z, as (x, y, z, w).
        let r = [[0.0, 0.0, FRAC_1_SQRT_2, FRAC_1_SQRT_2]];
        let s = [Vec3::new(2.0, 1.0, 1.0)];
        let m = instance_transforms(Some(&t), Some(&r), Some(&s)).unwrap();
        // (1,0,0) → scaled (2,0,0) → rotated (0,2,0) → translated (10,2,0).
        assert!(m[0]
            .transform_point3(Vec3::X)
            .abs_diff_eq(Vec3::new(10.0, 2.0, 0.0), 1e-5));
    }

    #[test]
    fn instancing_defaults_missing_attributes_and_normalises_rotations() {
        let r = [[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0]];
        let m = instance_transforms(None, Some(&r), None).unwrap();
        assert_eq!(m.len(), 2);
        assert!(m[0].abs_diff_eq(Mat4::IDENTITY, 1e-6));
    }

    #[test]
    fn instancing_rejects_mismatched_counts_zero_quaternions_and_no_attributes() {
        let t = [Vec3::ZERO, Vec3::ONE];
        let s = [Vec3::ONE];
        assert!(instance_transforms(Some(&t), None, Some(&s)).is_err());
        assert!(instance_transforms(None, Some(&[[0.0; 4]]), None).is_err());
        assert!(instance_transforms(None, None, None).is_err());
    }
}

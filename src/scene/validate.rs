//! The checks every loaded scene passes before it reaches an acceleration structure.
//!
//! Loaders report what the file says; this pass guarantees what the later stages rely on:
//! indices in range, finite positions and transforms, finite material, light and camera
//! parameters, unit normals, no zero-area triangles, and at least one triangle. Errors name the
//! file; skipped triangles and repaired normals are counted in [`Warnings`](super::Warnings).

use std::path::Path;

use glam::{Vec3, Vec4};

use super::{LightKind, LoadError, Projection, Scene};

/// Validates and repairs `scene` in place. `path` is only used in messages.
pub fn clean(scene: &mut Scene, path: &Path) -> Result<(), LoadError> {
    let material_count = scene.materials.len();
    for mesh in &mut scene.meshes {
        for (pi, prim) in mesh.primitives.iter_mut().enumerate() {
            let where_ = format!("mesh '{}' primitive {}", mesh.name, pi);
            let n = prim.positions.len();
            if let Some(v) = prim.positions.iter().position(|p| !p.is_finite()) {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "{where_}: vertex {v} has a non-finite position {:?}",
                        prim.positions[v]
                    ),
                ));
            }
            if let Some((t, tri)) = prim
                .triangles
                .iter()
                .enumerate()
                .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
            {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "{where_}: triangle {t} has index {tri:?} out of range (vertex count {n})"
                    ),
                ));
            }
            if let Some(m) = prim.material {
                if m >= material_count {
                    return Err(LoadError::invalid(
                        path,
                        format!("{where_}: material {m} out of range ({material_count} materials)"),
                    ));
                }
            }
            for set in [&prim.uvs, &prim.uvs1] {
                if !set.is_empty() && set.len() != n {
                    return Err(LoadError::invalid(
                        path,
                        format!(
                            "{where_}: {} texture coordinates for {n} vertices",
                            set.len()
                        ),
                    ));
                }
            }
            if prim.uvs.iter().chain(&prim.uvs1).any(|uv| !uv.is_finite()) {
                return Err(LoadError::invalid(
                    path,
                    format!("{where_}: non-finite texture coordinate"),
                ));
            }
            // Vertex colours: a set of the wrong length is an error; non-finite values are
            // refused (they would make the whole tree NaN), others clamped to [0, 1] as the
            // attribute's range is.
            if !prim.colors.is_empty() && prim.colors.len() != n {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "{where_}: {} COLOR_0 values for {n} vertices",
                        prim.colors.len()
                    ),
                ));
            }
            if prim.colors.iter().any(|c| !c.is_finite()) {
                return Err(LoadError::invalid(
                    path,
                    format!("{where_}: non-finite COLOR_0 value"),
                ));
            }
            for c in &mut prim.colors {
                *c = c.clamp(Vec4::ZERO, Vec4::ONE);
            }
            // Tangents: a set of the wrong length is an error; one with a non-finite or zero
            // tangent is dropped (MikkTSpace makes them where a normal map needs them), the
            // rest normalised with w = ±1.
            if !prim.tangents.is_empty() && prim.tangents.len() != n {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "{where_}: {} tangents for {n} vertices",
                        prim.tangents.len()
                    ),
                ));
            }
            if prim.tangents.iter().any(|t| {
                let l = t.truncate().length_squared();
                !(t.is_finite() && l > 1e-20)
            }) {
                scene.warnings.messages.push(format!(
                    "{where_}: zero or non-finite TANGENT values; tangents generated instead"
                ));
                prim.tangents.clear();
            }
            for t in &mut prim.tangents {
                let w = if t.w < 0.0 { -1.0 } else { 1.0 };
                *t = t.truncate().normalize().extend(w);
            }
            // Zero-area triangles can never be hit meaningfully and give no normal: drop them.
            let before = prim.triangles.len();
            let positions = &prim.positions;
            std::sync::Arc::make_mut(&mut prim.triangles).retain(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                let area2 = (b - a).cross(c - a).length_squared();
                area2 > 0.0 && area2.is_finite()
            });
            scene.warnings.degenerate_triangles += before - prim.triangles.len();
            // Shading normals: regenerate a missing set; repair single bad ones from the faces.
            if prim.normals.len() != n {
                prim.normals = super::generate_normals(&prim.positions, &prim.triangles);
            } else {
                let bad: Vec<usize> = (0..n)
                    .filter(|&i| {
                        let l = prim.normals[i].length_squared();
                        !(l.is_finite() && l > 1e-20)
                    })
                    .collect();
                if !bad.is_empty() {
                    let generated = super::generate_normals(&prim.positions, &prim.triangles);
                    for &i in &bad {
                        prim.normals[i] = generated[i];
                    }
                    scene.warnings.repaired_normals += bad.len();
                }
                for nrm in &mut prim.normals {
                    *nrm = nrm.normalize();
                }
            }
        }
    }
    // Primitives left without triangles go; so do their entries in the placements' material
    // lists, which are per primitive.
    let kept: Vec<Vec<bool>> = scene
        .meshes
        .iter()
        .map(|m| {
            m.primitives
                .iter()
                .map(|p| !p.triangles.is_empty())
                .collect()
        })
        .collect();
    for mesh in &mut scene.meshes {
        mesh.primitives.retain(|p| !p.triangles.is_empty());
    }
    let mesh_count = scene.meshes.len();
    for inst in &mut scene.instances {
        if inst.mesh >= mesh_count {
            return Err(LoadError::invalid(
                path,
                format!(
                    "instance '{}' refers to mesh {} of {mesh_count}",
                    inst.name, inst.mesh
                ),
            ));
        }
        if let Some(materials) = &inst.materials {
            let keep = &kept[inst.mesh];
            if materials.len() != keep.len() {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "instance '{}' names {} materials for the {} primitives of its mesh",
                        inst.name,
                        materials.len(),
                        keep.len()
                    ),
                ));
            }
            if let Some(m) = materials.iter().flatten().find(|&&m| m >= material_count) {
                return Err(LoadError::invalid(
                    path,
                    format!(
                        "instance '{}': material {m} out of range ({material_count} materials)",
                        inst.name
                    ),
                ));
            }
            if keep.iter().any(|k| !k) {
                let left: Vec<Option<usize>> = materials
                    .iter()
                    .zip(keep)
                    .filter(|(_, k)| **k)
                    .map(|(m, _)| *m)
                    .collect();
                inst.materials = Some(left.into());
            }
        }
        if !inst.transform.is_finite() {
            return Err(LoadError::invalid(
                path,
                format!("node '{}' has a non-finite transform", inst.name),
            ));
        }
    }
    check_parameters(scene, path)?;
    // An instance whose transform collapses space (zero scale) has no visible surface.
    scene
        .instances
        .retain(|i| i.transform.determinant().abs() > 0.0);
    if scene.rendered_triangle_count() == 0 {
        return Err(LoadError::Empty(path.to_path_buf()));
    }
    Ok(())
}

/// Material, light and camera parameters must be finite: a colour of `nan` in an MTL or a glTF
/// factor of `1e39` (infinite as `f32`) would make NaN and Inf pixels. The first bad value is
/// named by the file's own key.
fn check_parameters(scene: &Scene, path: &Path) -> Result<(), LoadError> {
    let bad = |what: String, key: &str, values: &[f32]| {
        LoadError::invalid(path, format!("{what}: {key} {values:?} is not finite"))
    };
    let first_bad = |fields: &[(&'static str, &[f32])]| {
        fields
            .iter()
            .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
            .map(|(k, v)| (*k, v.to_vec()))
    };
    for m in &scene.materials {
        let what = format!("material '{}'", m.name);
        // glTF parameters first: the Phong fields are derived from them.
        if let Some(p) = &m.pbr {
            let fields: [(&str, &[f32]); 12] = [
                ("baseColorFactor", &p.base_color.to_array()),
                ("metallicFactor", &[p.metallic]),
                ("roughnessFactor", &[p.roughness]),
                ("emissiveFactor", &p.emissive.to_array()),
                ("emissiveStrength", &[p.emissive_strength]),
                ("transmissionFactor", &[p.transmission]),
                ("ior", &[p.ior]),
                ("thicknessFactor", &[p.thickness]),
                ("attenuationColor", &p.attenuation_color.to_array()),
                ("specularFactor", &[p.specular_factor]),
                ("specularColorFactor", &p.specular_color.to_array()),
                ("alphaCutoff", &[p.alpha_cutoff]),
            ];
            if let Some((k, v)) = first_bad(&fields) {
                return Err(bad(what, k, &v));
            }
        }
        let fields: [(&str, &[f32]); 8] = [
            ("Ka", &m.ambient.to_array()),
            ("Kd", &m.diffuse.to_array()),
            ("Ks", &m.specular.to_array()),
            ("Ns", &[m.shininess]),
            ("Ni", &[m.ior]),
            ("d", &[m.dissolve]),
            ("Tf", &m.transmission_filter.to_array()),
            ("Ke", &m.emission.to_array()),
        ];
        if let Some((k, v)) = first_bad(&fields) {
            return Err(bad(what, k, &v));
        }
    }
    for l in &scene.lights {
        let what = format!("light '{}'", l.name);
        let (position, direction, cones) = match l.kind {
            LightKind::Point { position } => (position, Vec3::ZERO, [0.0; 2]),
            LightKind::Directional { direction } => (Vec3::ZERO, direction, [0.0; 2]),
            LightKind::Spot {
                position,
                direction,
                inner_cone,
                outer_cone,
            } => (position, direction, [inner_cone, outer_cone]),
        };
        let fields: [(&str, &[f32]); 6] = [
            ("color", &l.color.to_array()),
            ("intensity", &[l.intensity]),
            ("range", &[l.range.unwrap_or(0.0)]),
            ("position (node transform)", &position.to_array()),
            ("direction (node transform)", &direction.to_array()),
            ("spot cone angles", &cones),
        ];
        if let Some((k, v)) = first_bad(&fields) {
            return Err(bad(what, k, &v));
        }
    }
    for c in &scene.cameras {
        let what = format!("camera '{}'", c.name);
        let projection = match c.projection {
            Projection::Perspective { yfov, aspect_ratio } => [yfov, aspect_ratio.unwrap_or(1.0)],
            Projection::Orthographic { xmag, ymag } => [xmag, ymag],
        };
        let fields: [(&str, &[f32]); 2] = [
            ("projection", &projection),
            ("node transform", &c.world_from_camera.to_cols_array()),
        ];
        if let Some((k, v)) = first_bad(&fields) {
            return Err(bad(what, k, &v));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Instance, Mesh, Primitive};
    use glam::{Mat4, Vec3};

    fn one_triangle(positions: Vec<Vec3>, tri: [u32; 3]) -> Scene {
        Scene {
            meshes: vec![Mesh {
                name: "m".into(),
                primitives: vec![Primitive {
                    positions,
                    triangles: vec![tri].into(),
                    ..Default::default()
                }],
            }],
            instances: vec![Instance::new(0, Mat4::IDENTITY, String::new())],
            ..Default::default()
        }
    }

    #[test]
    fn out_of_range_index_is_an_error() {
        let mut s = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::Y], [0, 1, 3]);
        let e = clean(&mut s, Path::new("f.obj")).unwrap_err().to_string();
        assert!(e.contains("f.obj") && e.contains("out of range"), "{e}");
    }

    #[test]
    fn nan_position_is_an_error() {
        let mut s = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::NAN], [0, 1, 2]);
        let e = clean(&mut s, Path::new("f.obj")).unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
    }

    #[test]
    fn zero_area_triangles_are_counted_and_an_empty_result_is_an_error() {
        let mut s = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], [0, 1, 2]);
        let e = clean(&mut s, Path::new("f.obj")).unwrap_err();
        assert!(matches!(e, LoadError::Empty(_)));
        assert_eq!(s.warnings.degenerate_triangles, 1);
    }

    #[test]
    fn a_placement_keeps_its_materials_when_an_empty_primitive_goes() {
        // Two primitives, the first only a zero-area triangle (dropped); the placement's
        // materials are per primitive, so its list loses the first entry with it.
        let mut s = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], [0, 1, 2]);
        s.meshes[0].primitives.push(Primitive {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            triangles: vec![[0, 1, 2]].into(),
            ..Default::default()
        });
        s.materials = vec![crate::scene::Material::default(); 2];
        s.instances[0].materials = Some(vec![Some(0), Some(1)].into());
        clean(&mut s, Path::new("f.gltf")).unwrap();
        assert_eq!(s.meshes[0].primitives.len(), 1);
        assert_eq!(s.instances[0].materials.as_deref(), Some(&[Some(1)][..]));
        let p = &s.meshes[0].primitives[0];
        assert_eq!(s.instances[0].material(0, p), Some(1));
        // A material out of range is refused as for a primitive's own.
        let mut bad = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::Y], [0, 1, 2]);
        bad.instances[0].materials = Some(vec![Some(7)].into());
        let e = clean(&mut bad, Path::new("f.gltf"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("material 7 out of range"), "{e}");
    }

    #[test]
    fn missing_normals_are_generated_facing_the_winding() {
        let mut s = one_triangle(vec![Vec3::ZERO, Vec3::X, Vec3::Y], [0, 1, 2]);
        clean(&mut s, Path::new("f.obj")).unwrap();
        assert_eq!(s.meshes[0].primitives[0].normals, vec![Vec3::Z; 3]);
    }
}

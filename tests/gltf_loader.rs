//! Integration tests of the glTF loader on the Khronos sample models in `scenes/gltf/` and on
//! small hand-written files.
//!
//! Expected values are derived independently of the loader: from the `.gltf` JSON (accessor
//! counts, accessor `min`/`max`, node matrices and TRS values, camera objects) read here with
//! `serde_json`, and, where the check needs binary data, from the `.bin` read here directly.

use std::fs;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{Mat4, Quat, Vec3, Vec4};
use raytree::scene::{AlphaMode, Bounds, LightKind, LoadError, Projection, Scene};
use serde_json::{json, Value};

// ---------------------------------------------------------------------------------------------
// Helpers: paths, JSON, independent expectations
// ---------------------------------------------------------------------------------------------

fn scene_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/gltf")
        .join(rel)
}

fn load(rel: &str) -> Scene {
    let path = scene_path(rel);
    Scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn read_json(rel: &str) -> Value {
    let text = fs::read(scene_path(rel)).unwrap();
    serde_json::from_slice(&text).unwrap()
}

/// The JSON chunk of a GLB: header (12 bytes), chunk length (4), chunk type (4), JSON.
fn glb_json(rel: &str) -> Value {
    let bytes = fs::read(scene_path(rel)).unwrap();
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    assert_eq!(&bytes[16..20], b"JSON");
    serde_json::from_slice(&bytes[20..20 + len]).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn vec3(v: &Value) -> Vec3 {
    Vec3::from_slice(&floats(v))
}

/// A node's local transform per the glTF specification: `matrix` (column-major) or T * R * S.
fn local_matrix(node: &Value) -> Mat4 {
    if let Some(m) = node.get("matrix") {
        return Mat4::from_cols_slice(&floats(m));
    }
    let (t, r, s) = json_trs(node);
    Mat4::from_translation(t) * Mat4::from_quat(r) * Mat4::from_scale(s)
}

/// A node's translation, rotation and scale as the JSON gives them (glTF's defaults where
/// absent).
fn json_trs(node: &Value) -> (Vec3, Quat, Vec3) {
    (
        node.get("translation").map_or(Vec3::ZERO, vec3),
        node.get("rotation")
            .map_or(Quat::IDENTITY, |q| Quat::from_slice(&floats(q))),
        node.get("scale").map_or(Vec3::ONE, vec3),
    )
}

/// (mesh index, world transform) for every node with a mesh, depth first from the default
/// scene, children in order. EXT_mesh_gpu_instancing is expanded by [`expected_gpu_instances`].
fn mesh_nodes(gltf: &Value) -> Vec<(usize, Mat4, usize)> {
    fn walk(gltf: &Value, node: usize, parent: Mat4, out: &mut Vec<(usize, Mat4, usize)>) {
        let n = &gltf["nodes"][node];
        let world = parent * local_matrix(n);
        if let Some(mesh) = n.get("mesh") {
            out.push((mesh.as_u64().unwrap() as usize, world, node));
        }
        for c in n
            .get("children")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            walk(gltf, c.as_u64().unwrap() as usize, world, out);
        }
    }
    let scene = gltf.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
    let mut out = Vec::new();
    for root in gltf["scenes"][scene]["nodes"].as_array().unwrap() {
        walk(
            gltf,
            root.as_u64().unwrap() as usize,
            Mat4::IDENTITY,
            &mut out,
        );
    }
    out
}

fn accessor(gltf: &Value, index: &Value) -> Value {
    gltf["accessors"][index.as_u64().unwrap() as usize].clone()
}

/// Triangles of one mesh from accessor counts (mode 4 only, the mode these samples use).
fn mesh_triangles(gltf: &Value, mesh: usize) -> usize {
    gltf["meshes"][mesh]["primitives"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            assert_eq!(p.get("mode").and_then(Value::as_u64).unwrap_or(4), 4);
            let counted = p
                .get("indices")
                .map(|i| accessor(gltf, i))
                .unwrap_or_else(|| accessor(gltf, &p["attributes"]["POSITION"]));
            counted["count"].as_u64().unwrap() as usize / 3
        })
        .sum()
}

/// World bounds of the transformed corners of each POSITION accessor's min/max box. Contains the
/// true bounds; equals them when the mesh has vertices at its box corners (boxes, flat quads) or
/// the transform is axis-aligned.
fn corner_bounds(gltf: &Value, placements: &[(usize, Mat4)]) -> Bounds {
    let mut b = Bounds::empty();
    for (mesh, m) in placements {
        for p in gltf["meshes"][*mesh]["primitives"].as_array().unwrap() {
            let a = accessor(gltf, &p["attributes"]["POSITION"]);
            let (lo, hi) = (vec3(&a["min"]), vec3(&a["max"]));
            for i in 0..8 {
                let corner = Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                b.grow(m.transform_point3(corner));
            }
        }
    }
    b
}

fn assert_bounds_eq(actual: Bounds, expected: Bounds) {
    let ok =
        actual.min.abs_diff_eq(expected.min, 1e-4) && actual.max.abs_diff_eq(expected.max, 1e-4);
    assert!(ok, "bounds {actual:?}, expected {expected:?}");
}

fn contains(outer: Bounds, inner: Bounds) -> bool {
    let e = 1e-4;
    outer.min.cmple(inner.min + e).all() && outer.max.cmpge(inner.max - e).all()
}

/// `count` tightly packed little-endian f32 vectors of `n` components at an accessor.
fn raw_floats(gltf: &Value, bin: &[u8], accessor_index: &Value, n: usize) -> Vec<Vec<f32>> {
    let a = accessor(gltf, accessor_index);
    assert_eq!(a["componentType"], 5126, "test reads float accessors only");
    let view = &gltf["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    assert!(
        view.get("byteStride").is_none(),
        "test reads packed views only"
    );
    let start = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize
        + a.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
    (0..a["count"].as_u64().unwrap() as usize)
        .map(|i| {
            (0..n)
                .map(|c| {
                    let o = start + (i * n + c) * 4;
                    f32::from_le_bytes(bin[o..o + 4].try_into().unwrap())
                })
                .collect()
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Khronos sample models
// ---------------------------------------------------------------------------------------------

#[test]
fn box_has_12_triangles_and_its_accessor_bounds() {
    let gltf = read_json("Box/glTF/Box.gltf");
    let scene = load("Box/glTF/Box.gltf");
    let placements: Vec<_> = mesh_nodes(&gltf)
        .into_iter()
        .map(|(m, t, _)| (m, t))
        .collect();
    assert_eq!(mesh_triangles(&gltf, 0), 12);
    assert_eq!(scene.rendered_triangle_count(), 12);
    assert_eq!(scene.meshes.len(), gltf["meshes"].as_array().unwrap().len());
    assert_eq!(scene.instances.len(), placements.len());
    assert!(scene.instances[0]
        .transform
        .abs_diff_eq(placements[0].1, 1e-6));
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &placements));
    // The file has normals: kept, one per position.
    let prim = &scene.meshes[0].primitives[0];
    assert_eq!(prim.normals.len(), prim.positions.len());
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
}

#[test]
fn box_material_maps_pbr_to_phong() {
    let gltf = read_json("Box/glTF/Box.gltf");
    let scene = load("Box/glTF/Box.gltf");
    let json_mat = &gltf["materials"][0];
    let base = Vec4::from_slice(&floats(
        &json_mat["pbrMetallicRoughness"]["baseColorFactor"],
    ));
    let m = &scene.materials[0];
    assert_eq!(m.name, json_mat["name"].as_str().unwrap());
    let pbr = m.pbr.as_ref().unwrap();
    assert_eq!(pbr.base_color, base);
    assert_eq!(pbr.metallic, 0.0); // metallicFactor 0 in the file
    assert_eq!(pbr.roughness, 1.0); // default
    assert_eq!(pbr.alpha_mode, AlphaMode::Opaque);
    // Non-metal: diffuse is the base colour, specular the dielectric 4 %.
    assert!(m.diffuse.abs_diff_eq(base.truncate(), 1e-6));
    assert!(m.specular.abs_diff_eq(Vec3::splat(0.04), 1e-6));
    assert_eq!(m.shininess, 1.0);
    assert_eq!(m.ior, 1.5);
    assert_eq!(scene.meshes[0].primitives[0].material, Some(0));
}

#[test]
fn box_gltf_glb_and_embedded_forms_load_identically() {
    let forms = [
        "Box/glTF/Box.gltf",
        "Box/glTF-Binary/Box.glb",
        "Box/glTF-Embedded/Box.gltf",
    ];
    let scenes: Vec<Scene> = forms.iter().map(|f| load(f)).collect();
    // The GLB's own JSON agrees on what the box is.
    let glb = glb_json(forms[1]);
    assert_eq!(mesh_triangles(&glb, 0), 12);
    let reference = &scenes[0];
    for (form, s) in forms.iter().zip(&scenes).skip(1) {
        assert_eq!(s.meshes.len(), reference.meshes.len(), "{form}");
        for (a, b) in s.meshes.iter().zip(&reference.meshes) {
            assert_eq!(a.primitives.len(), b.primitives.len(), "{form}");
            for (p, q) in a.primitives.iter().zip(&b.primitives) {
                assert_eq!(p.positions, q.positions, "{form}");
                assert_eq!(p.normals, q.normals, "{form}");
                assert_eq!(p.triangles, q.triangles, "{form}");
                assert_eq!(p.material, q.material, "{form}");
            }
        }
        let transforms = |s: &Scene| {
            s.instances
                .iter()
                .map(|i| (i.mesh, i.transform))
                .collect::<Vec<_>>()
        };
        assert_eq!(transforms(s), transforms(reference), "{form}");
        assert_eq!(s.materials, reference.materials, "{form}");
        assert_eq!(s.rendered_triangle_count(), 12, "{form}");
    }
}

#[test]
fn box_interleaved_reads_strided_attributes() {
    let gltf = read_json("BoxInterleaved/glTF/BoxInterleaved.gltf");
    // The point of the sample: positions and normals share one view with byteStride 24.
    assert_eq!(gltf["bufferViews"][1]["byteStride"], 24);
    let scene = load("BoxInterleaved/glTF/BoxInterleaved.gltf");
    let placements: Vec<_> = mesh_nodes(&gltf)
        .into_iter()
        .map(|(m, t, _)| (m, t))
        .collect();
    assert_eq!(scene.rendered_triangle_count(), mesh_triangles(&gltf, 0));
    assert_eq!(scene.rendered_triangle_count(), 12);
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &placements));
    // Same box as the non-interleaved sample, vertex for vertex.
    let plain = load("Box/glTF/Box.gltf");
    let (p, q) = (
        &scene.meshes[0].primitives[0],
        &plain.meshes[0].primitives[0],
    );
    assert_eq!(p.positions, q.positions);
    assert_eq!(p.triangles, q.triangles);
    // Every normal is an axis of the box (a strided read gone wrong would mix in positions).
    for n in &p.normals {
        assert!(
            (n.abs().max_element() - 1.0).abs() < 1e-6 && n.abs().element_sum() < 1.0 + 1e-6,
            "{n}"
        );
    }
}

#[test]
fn simple_sparse_accessor_substitutes_the_sparse_values() {
    let rel = "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf";
    let gltf = read_json(rel);
    let bin = fs::read(scene_path(
        "SimpleSparseAccessor/glTF/SimpleSparseAccessor.bin",
    ))
    .unwrap();
    let scene = load(rel);
    assert_eq!(scene.rendered_triangle_count(), mesh_triangles(&gltf, 0));
    assert_eq!(scene.rendered_triangle_count(), 12);
    let positions = &scene.meshes[0].primitives[0].positions;
    let acc = &gltf["accessors"][1];
    assert_eq!(positions.len(), acc["count"].as_u64().unwrap() as usize);
    // Read the sparse indices (u16) and values (vec3 f32) straight from the .bin.
    let sparse = &acc["sparse"];
    assert_eq!(sparse["indices"]["componentType"], 5123);
    let view_offset = |v: &Value| {
        gltf["bufferViews"][v.as_u64().unwrap() as usize]["byteOffset"]
            .as_u64()
            .unwrap() as usize
    };
    let idx_at = view_offset(&sparse["indices"]["bufferView"]);
    let val_at = view_offset(&sparse["values"]["bufferView"]);
    let base_at = view_offset(&acc["bufferView"]);
    let f = |o: usize| f32::from_le_bytes(bin[o..o + 4].try_into().unwrap());
    let mut substituted = vec![false; positions.len()];
    for k in 0..sparse["count"].as_u64().unwrap() as usize {
        let i = u16::from_le_bytes([bin[idx_at + 2 * k], bin[idx_at + 2 * k + 1]]) as usize;
        let v = Vec3::new(
            f(val_at + 12 * k),
            f(val_at + 12 * k + 4),
            f(val_at + 12 * k + 8),
        );
        assert_eq!(positions[i], v, "sparse element {i}");
        substituted[i] = true;
    }
    for (i, p) in positions
        .iter()
        .enumerate()
        .filter(|(i, _)| !substituted[*i])
    {
        let o = base_at + 12 * i;
        assert_eq!(*p, Vec3::new(f(o), f(o + 4), f(o + 8)), "base element {i}");
    }
    // For a sparse accessor, min/max describe the substituted data; the mesh is flat (z = 0),
    // so the box of its corners is exact.
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &[(0, Mat4::IDENTITY)]));
}

#[test]
fn triangle_without_indices_is_one_triangle() {
    let rel = "TriangleWithoutIndices/glTF/TriangleWithoutIndices.gltf";
    let gltf = read_json(rel);
    assert!(gltf["meshes"][0]["primitives"][0].get("indices").is_none());
    let scene = load(rel);
    assert_eq!(scene.rendered_triangle_count(), 1);
    assert_eq!(*scene.meshes[0].primitives[0].triangles, vec![[0, 1, 2]]);
    assert_eq!(scene.meshes[0].primitives[0].material, None);
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &[(0, Mat4::IDENTITY)]));
    // No normals in the file: generated by validation, unit length.
    let prim = &scene.meshes[0].primitives[0];
    assert_eq!(prim.normals.len(), 3);
    assert!(prim.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
}

#[test]
fn cameras_match_the_json_in_traversal_order() {
    let rel = "Cameras/glTF/Cameras.gltf";
    let gltf = read_json(rel);
    let scene = load(rel);
    assert_eq!(scene.cameras.len(), 2);
    // Camera-carrying nodes in scene order, each with its camera object and world matrix.
    let roots = gltf["scenes"][0]["nodes"].as_array().unwrap();
    let with_camera: Vec<&Value> = roots
        .iter()
        .map(|n| &gltf["nodes"][n.as_u64().unwrap() as usize])
        .filter(|n| n.get("camera").is_some())
        .collect();
    assert_eq!(with_camera.len(), scene.cameras.len());
    for (node, cam) in with_camera.iter().zip(&scene.cameras) {
        let json_cam = &gltf["cameras"][node["camera"].as_u64().unwrap() as usize];
        match (json_cam["type"].as_str().unwrap(), cam.projection) {
            ("perspective", Projection::Perspective { yfov, aspect_ratio }) => {
                let p = &json_cam["perspective"];
                assert_eq!(yfov, p["yfov"].as_f64().unwrap() as f32);
                assert_eq!(aspect_ratio, p["aspectRatio"].as_f64().map(|a| a as f32));
            }
            ("orthographic", Projection::Orthographic { xmag, ymag }) => {
                let o = &json_cam["orthographic"];
                assert_eq!(xmag, o["xmag"].as_f64().unwrap() as f32);
                assert_eq!(ymag, o["ymag"].as_f64().unwrap() as f32);
            }
            (t, p) => panic!("JSON type {t} loaded as {p:?}"),
        }
        assert!(cam.world_from_camera.abs_diff_eq(local_matrix(node), 1e-6));
        assert_eq!(cam.position(), vec3(&node["translation"]));
        assert!(cam.forward().abs_diff_eq(Vec3::NEG_Z, 1e-6));
    }
    assert!(matches!(
        scene.cameras[0].projection,
        Projection::Perspective { .. }
    ));
    assert!(matches!(
        scene.cameras[1].projection,
        Projection::Orthographic { .. }
    ));
    // The square: 2 triangles, rotated about X; flat, so the box of its corners is exact.
    let placements: Vec<_> = mesh_nodes(&gltf)
        .into_iter()
        .map(|(m, t, _)| (m, t))
        .collect();
    assert_eq!(scene.rendered_triangle_count(), 2);
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &placements));
}

/// AnisotropyStrengthTest's 49 spheres read the same accessors, TANGENT included: one mesh
/// decoded once (decoded per use, its 9 accessors exceeded the file's budget), placed 49 times
/// with each one's material.
/// `raytree` with `args`.
fn raytree_cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_raytree"))
        .args(args)
        .output()
        .unwrap()
}

/// `KHR_materials_variants`: the default materials load; `--variant` by name or index swaps
/// the mapped primitives' materials; a mapping to a missing material is a warning; an unknown
/// variant is a usage error listing the file's.
#[test]
fn material_variants_are_listed_and_selected() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = quad_document(json!({
        "extensionsUsed": ["KHR_materials_variants"],
        "extensions": {"KHR_materials_variants": {"variants": [{"name": "Red"}, {"name": "Blue"}]}},
        "materials": [
            {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}},
            {"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}},
            {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 1, 1]}}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0,
            "extensions": {"KHR_materials_variants": {"mappings": [
                {"material": 1, "variants": [0]},
                {"material": 2, "variants": [1]},
                {"material": 9, "variants": [0]}
            ]}}}]}]
    }));
    doc["nodes"] = json!([{"mesh": 0}, {"mesh": 0, "translation": [2, 0, 0]}]);
    doc["scenes"] = json!([{"nodes": [0, 1]}]);
    let path = write_json(dir.path(), "variants.gltf", &doc);
    let mut s = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.variants.names, ["Red", "Blue"]);
    assert!(s.instances.iter().all(|i| i.materials.is_none()));
    assert!(
        s.warnings
            .messages
            .iter()
            .any(|m| m.contains("1 KHR_materials_variants mapping")),
        "{:?}",
        s.warnings.messages
    );
    assert!(!s.warnings.messages.iter().any(|m| m.contains("ignores")));
    s.select_variant("Blue").unwrap();
    for inst in &s.instances {
        assert_eq!(inst.materials.as_deref(), Some(&[Some(2)][..]));
    }
    s.select_variant("0").unwrap();
    assert_eq!(s.instances[1].materials.as_deref(), Some(&[Some(1)][..]));
    let o = raytree_cli(&[
        "render",
        path.to_str().unwrap(),
        "--variant",
        "Green",
        "-o",
        dir.path().join("x.exr").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no such variant (the scene has 2: Red, Blue)")
    );
    assert!(!dir.path().join("x.exr").exists());
    let o = raytree_cli(&["info", path.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout)
        .contains("variants     2 (render --variant NAME|INDEX): Red, Blue"));
}

#[test]
fn meshes_reading_the_same_accessors_with_tangents_share_one_mesh() {
    let scene = load("AnisotropyStrengthTest/glTF/AnisotropyStrengthTest.gltf");
    assert_eq!(scene.instances.len(), 50);
    assert_eq!(scene.meshes.len(), 2);
    let spheres: Vec<_> = scene
        .instances
        .iter()
        .filter(|i| i.mesh == scene.instances[0].mesh)
        .collect();
    assert_eq!(spheres.len(), 49);
    assert!(spheres.iter().all(|i| i.materials.is_some() || i.mesh == 0));
    assert!(!scene.meshes[spheres[0].mesh].primitives[0]
        .tangents
        .is_empty());
}

#[test]
fn simple_instancing_places_125_instances_of_one_mesh() {
    let rel = "SimpleInstancing/glTF/SimpleInstancing.gltf";
    let gltf = read_json(rel);
    let bin = fs::read(scene_path(
        "SimpleInstancing/glTF/SimpleInstancing_data.bin",
    ))
    .unwrap();
    let scene = load(rel);
    let attrs = &gltf["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"];
    let t = raw_floats(&gltf, &bin, &attrs["TRANSLATION"], 3);
    let r = raw_floats(&gltf, &bin, &attrs["ROTATION"], 4);
    let s = raw_floats(&gltf, &bin, &attrs["SCALE"], 3);
    assert_eq!(t.len(), 125);
    assert_eq!(scene.meshes.len(), 1);
    assert_eq!(scene.instances.len(), 125);
    assert_eq!(scene.instance_counts(), vec![125]);
    assert_eq!(scene.unique_triangle_count(), 12);
    assert_eq!(
        scene.rendered_triangle_count(),
        125 * mesh_triangles(&gltf, 0)
    );
    assert_eq!(scene.rendered_triangle_count(), 1500);
    // The node has no transform of its own: instance = T * R * S from the raw attributes.
    let node_world = local_matrix(&gltf["nodes"][0]);
    let mut placements = Vec::new();
    for (i, inst) in scene.instances.iter().enumerate() {
        let expected = node_world
            * Mat4::from_translation(Vec3::from_slice(&t[i]))
            * Mat4::from_quat(Quat::from_slice(&r[i]).normalize())
            * Mat4::from_scale(Vec3::from_slice(&s[i]));
        assert!(inst.transform.abs_diff_eq(expected, 1e-5), "instance {i}");
        assert_eq!(inst.mesh, 0);
        placements.push((0, expected));
    }
    // A cube has vertices at its box corners: the transformed-corner box is exact.
    assert_bounds_eq(scene.bounds(), corner_bounds(&gltf, &placements));
}

#[test]
fn orientation_test_has_524_triangles_and_plausible_bounds() {
    let rel = "OrientationTest/glTF/OrientationTest.gltf";
    let gltf = read_json(rel);
    let scene = load(rel);
    let nodes = mesh_nodes(&gltf);
    let expected_tris: usize = nodes
        .iter()
        .map(|(m, _, _)| mesh_triangles(&gltf, *m))
        .sum();
    assert_eq!(expected_tris, 524);
    assert_eq!(scene.rendered_triangle_count(), 524);
    assert_eq!(scene.instances.len(), nodes.len());
    // Instances in traversal order with the JSON's node transforms (matrix and TRS forms).
    for (inst, (mesh, world, node)) in scene.instances.iter().zip(&nodes) {
        assert_eq!(inst.mesh, *mesh);
        assert!(inst.transform.abs_diff_eq(*world, 1e-5), "node {node}");
        assert_eq!(inst.name, gltf["nodes"][*node]["name"].as_str().unwrap());
    }
    // The arrows are rotated off-axis, so the transformed-corner box only contains the true
    // bounds; the untransformed target/base nodes' accessor boxes are exact and must be inside.
    let placements: Vec<_> = nodes.iter().map(|(m, t, _)| (*m, *t)).collect();
    let identity: Vec<_> = placements
        .iter()
        .filter(|(_, t)| *t == Mat4::IDENTITY)
        .copied()
        .collect();
    assert!(!identity.is_empty());
    let b = scene.bounds();
    assert!(contains(corner_bounds(&gltf, &placements), b), "{b:?}");
    assert!(contains(b, corner_bounds(&gltf, &identity)), "{b:?}");
    assert_eq!(
        scene.materials.len(),
        gltf["materials"].as_array().unwrap().len()
    );
}

// ---------------------------------------------------------------------------------------------
// Hand-written files: modes, textures, lights, materials
// ---------------------------------------------------------------------------------------------

fn data_uri(bytes: &[u8]) -> String {
    format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

fn le_f32(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A document with one buffer of four positions (a unit quad in z = 0, counter-clockwise from
/// +Z: 0 = (0,0), 1 = (1,0), 2 = (1,1), 3 = (0,1)) as accessor 0, and `extra` merged in.
fn quad_document(extra: Value) -> Value {
    let positions = le_f32(&[0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.]);
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": positions.len(), "uri": data_uri(&positions)}],
        "bufferViews": [{"buffer": 0, "byteLength": positions.len()}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    merge(&mut doc, extra);
    doc
}

fn merge(doc: &mut Value, extra: Value) {
    if let (Some(d), Value::Object(e)) = (doc.as_object_mut(), extra) {
        for (k, v) in e {
            d.insert(k, v);
        }
    }
}

/// Adds `bytes` as buffer 1 with one buffer view (1) over all of it.
fn append_buffer(doc: &mut Value, bytes: &[u8]) {
    doc["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": bytes.len(), "uri": data_uri(bytes)}));
    doc["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 1, "byteLength": bytes.len()}));
}

fn write_json(dir: &Path, name: &str, doc: &Value) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, serde_json::to_vec_pretty(doc).unwrap()).unwrap();
    path
}

#[test]
fn strips_and_fans_become_triangles_and_points_and_lines_are_counted() {
    let dir = tempfile::tempdir().unwrap();
    let doc = quad_document(json!({"meshes": [{"primitives": [
        {"attributes": {"POSITION": 0}, "mode": 5},  // strip 0 1 3 2
        {"attributes": {"POSITION": 0}, "mode": 6},  // fan 0 1 2 3
        {"attributes": {"POSITION": 0}, "mode": 0},  // points
        {"attributes": {"POSITION": 0}, "mode": 3}   // line strip
    ]}]}));
    // The strip needs the order 0 1 3 2 to cover the quad: give it an index buffer.
    let mut doc = doc;
    let indices: Vec<u8> = [0u16, 1, 3, 2]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    doc["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 8, "uri": data_uri(&indices)}));
    doc["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 1, "byteLength": 8}));
    doc["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"bufferView": 1, "componentType": 5123, "count": 4, "type": "SCALAR"}));
    doc["meshes"][0]["primitives"][0]["indices"] = json!(1);
    let path = write_json(dir.path(), "modes.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.warnings.skipped_non_triangle_primitives, 2);
    let prims = &scene.meshes[0].primitives;
    assert_eq!(prims.len(), 2);
    for p in prims {
        assert_eq!(p.triangles.len(), 2);
        // Both cover the quad with front faces towards +Z.
        for t in p.triangles.iter() {
            let [a, b, c] = t.map(|i| p.positions[i as usize]);
            assert!((b - a).cross(c - a).z > 0.0, "{t:?}");
        }
    }
}

fn png(width: u32, height: u32, rgba: &[u8]) -> Vec<u8> {
    let img = image::RgbaImage::from_raw(width, height, rgba.to_vec()).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

#[test]
fn base_colour_and_emissive_textures_are_decoded_once_each() {
    let dir = tempfile::tempdir().unwrap();
    fs::create_dir(dir.path().join("tex")).unwrap();
    fs::write(
        dir.path().join("tex/red green.png"),
        png(2, 1, &[255, 0, 0, 255, 0, 255, 0, 255]),
    )
    .unwrap();
    let blue = png(1, 1, &[0, 0, 255, 128]);
    let doc = quad_document(json!({
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 1}]}],
        "images": [
            {"uri": "tex/red%20green.png"},
            {"uri": format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(&blue))},
            {"uri": "normal.png"}
        ],
        "textures": [{"source": 0}, {"source": 1}, {"source": 0}, {"source": 2}],
        "materials": [
            {"name": "a", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
            {"name": "b", "pbrMetallicRoughness": {"baseColorTexture": {"index": 2}},
             "emissiveTexture": {"index": 1}, "normalTexture": {"index": 3}}
        ]
    }));
    fs::write(
        dir.path().join("normal.png"),
        png(1, 1, &[128, 128, 255, 255]),
    )
    .unwrap();
    let path = write_json(dir.path(), "textured.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    // Image 0 is shared by textures 0 and 2; image 2 is the normal map, decoded last.
    assert_eq!(scene.textures.len(), 3);
    let t0 = &scene.textures[0];
    assert_eq!((t0.width, t0.height), (2, 1));
    assert_eq!(t0.rgba8, vec![255, 0, 0, 255, 0, 255, 0, 255]);
    assert_eq!(t0.name, "tex/red%20green.png");
    assert_eq!(scene.textures[1].rgba8, vec![0, 0, 255, 128]);
    let (a, b) = (&scene.materials[0], &scene.materials[1]);
    assert_eq!(a.base_color_texture().map(|t| t.texture), Some(0));
    assert_eq!(b.base_color_texture().map(|t| t.texture), Some(0));
    assert_eq!(
        b.pbr.as_ref().unwrap().emissive_texture.map(|t| t.texture),
        Some(1)
    );
    assert_eq!(scene.meshes[0].primitives[0].material, Some(1));
}

#[test]
fn khr_material_extensions_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let doc = quad_document(json!({
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume",
                           "KHR_materials_specular", "KHR_materials_emissive_strength"],
        "extensionsRequired": ["KHR_materials_volume"],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "materials": [{
            "name": "glass",
            "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.7, 0.5], "metallicFactor": 0.0,
                                     "roughnessFactor": 0.5},
            "emissiveFactor": [1.0, 0.5, 0.25],
            "alphaMode": "BLEND", "doubleSided": true,
            "extensions": {
                "KHR_materials_transmission": {"transmissionFactor": 1.0},
                "KHR_materials_ior": {"ior": 1.33},
                "KHR_materials_volume": {"thicknessFactor": 0.2, "attenuationDistance": 3.0,
                                         "attenuationColor": [0.5, 0.6, 0.7]},
                "KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1.0, 0.5, 0.0]},
                "KHR_materials_emissive_strength": {"emissiveStrength": 4.0}
            }
        }]
    }));
    let path = write_json(dir.path(), "glass.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    let m = &scene.materials[0];
    let p = m.pbr.as_ref().unwrap();
    assert_eq!(p.transmission, 1.0);
    assert_eq!(p.ior, 1.33);
    assert_eq!(p.thickness, 0.2);
    assert_eq!(p.attenuation_distance, Some(3.0));
    assert_eq!(p.attenuation_color, Vec3::new(0.5, 0.6, 0.7));
    assert_eq!(p.specular_factor, 0.5);
    assert_eq!(p.specular_color, Vec3::new(1.0, 0.5, 0.0));
    assert_eq!(p.emissive_strength, 4.0);
    assert_eq!(p.alpha_mode, AlphaMode::Blend);
    assert!(p.double_sided);
    assert_eq!(m.ior, 1.33);
    assert_eq!(m.dissolve, 0.5);
    assert!(m.emission.abs_diff_eq(Vec3::new(4.0, 2.0, 1.0), 1e-6));
    // 0.04 * 0.5 * (1, 0.5, 0); shininess 2 / 0.5^4 - 2 = 30.
    assert!(m.specular.abs_diff_eq(Vec3::new(0.02, 0.01, 0.0), 1e-6));
    assert!((m.shininess - 30.0).abs() < 1e-3);
}

#[test]
fn punctual_lights_take_their_node_transforms() {
    let dir = tempfile::tempdir().unwrap();
    // Node 1: directional, rotated 90° about +X, so its local -Z points along world +Y.
    // Node 2: spot, translated, child of node 3 (a point light) which translates further.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let doc = quad_document(json!({
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "directional", "name": "sun", "color": [1.0, 0.9, 0.8], "intensity": 3.0},
            {"type": "spot", "intensity": 10.0, "range": 20.0,
             "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}},
            {"type": "point"}
        ]}},
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [
            {"mesh": 0},
            {"rotation": [h, 0.0, 0.0, h], "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"translation": [1.0, 2.0, 3.0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
            {"translation": [10.0, 0.0, 0.0], "children": [2], "name": "rig",
             "extensions": {"KHR_lights_punctual": {"light": 2}}}
        ],
        "scenes": [{"nodes": [0, 1, 3]}]
    }));
    let path = write_json(dir.path(), "lights.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.lights.len(), 3);
    let sun = &scene.lights[0];
    assert_eq!(sun.name, "sun");
    assert_eq!(sun.intensity, 3.0);
    assert_eq!(sun.color, Vec3::new(1.0, 0.9, 0.8));
    match sun.kind {
        // Rotating -Z by +90° about X gives +Y.
        LightKind::Directional { direction } => {
            assert!(direction.abs_diff_eq(Vec3::Y, 1e-6), "{direction}")
        }
        k => panic!("{k:?}"),
    }
    // Pre-order: the parent "rig" (point) comes before its child (spot).
    match scene.lights[1].kind {
        LightKind::Point { position } => assert_eq!(position, Vec3::new(10.0, 0.0, 0.0)),
        k => panic!("{k:?}"),
    }
    assert_eq!(scene.lights[1].name, "rig");
    assert_eq!(scene.lights[1].range, None);
    match scene.lights[2].kind {
        LightKind::Spot {
            position,
            direction,
            inner_cone,
            outer_cone,
        } => {
            assert_eq!(position, Vec3::new(11.0, 2.0, 3.0));
            assert_eq!(direction, Vec3::NEG_Z);
            assert_eq!((inner_cone, outer_cone), (0.1, 0.5));
        }
        k => panic!("{k:?}"),
    }
    assert_eq!(scene.lights[2].range, Some(20.0));
}

#[test]
fn mesh_reuse_gives_instances_not_copies_and_no_scenes_means_all_roots() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = quad_document(json!({
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [
            {"mesh": 0, "translation": [5.0, 0.0, 0.0]},
            {"children": [2], "scale": [-1.0, 1.0, 1.0]},
            {"mesh": 0}
        ]
    }));
    let obj = doc.as_object_mut().unwrap();
    obj.remove("scenes");
    obj.remove("scene");
    let path = write_json(dir.path(), "reuse.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.meshes.len(), 1);
    assert_eq!(scene.instance_counts(), vec![2]);
    assert_eq!(
        scene.rendered_triangle_count(),
        2 * scene.unique_triangle_count()
    );
    assert_eq!(
        scene.instances[0].transform,
        Mat4::from_translation(Vec3::new(5.0, 0.0, 0.0))
    );
    // The mirrored instance keeps its negative-determinant transform as is.
    assert!(scene.instances[1].transform.determinant() < 0.0);
}

// ---------------------------------------------------------------------------------------------
// Bad input: typed errors that name the file, never panics
// ---------------------------------------------------------------------------------------------

/// A change to a document's JSON.
type Edit = Box<dyn Fn(&mut Value)>;

/// Copies Box.gltf (JSON only) into `dir` after `edit`.
fn box_copy(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut doc = read_json("Box/glTF/Box.gltf");
    edit(&mut doc);
    write_json(dir, name, &doc)
}

fn copy_box_bin(dir: &Path) {
    fs::copy(scene_path("Box/glTF/Box0.bin"), dir.join("Box0.bin")).unwrap();
}

fn load_err(path: &Path) -> LoadError {
    let e = Scene::load(path).expect_err("loading should fail");
    let text = e.to_string();
    assert!(
        text.contains(&path.display().to_string()),
        "message does not name the file: {text}"
    );
    e
}

#[test]
fn truncated_json_is_a_gltf_error() {
    let dir = tempfile::tempdir().unwrap();
    let text = fs::read(scene_path("Box/glTF/Box.gltf")).unwrap();
    let path = dir.path().join("Box.gltf");
    fs::write(&path, &text[..text.len() / 2]).unwrap();
    copy_box_bin(dir.path());
    let e = load_err(&path);
    assert!(matches!(e, LoadError::Gltf { .. }), "{e}");
    assert!(
        e.to_string().contains("EOF"),
        "parser's message expected: {e}"
    );
}

#[test]
fn truncated_glb_is_a_gltf_error() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = fs::read(scene_path("Box/glTF-Binary/Box.glb")).unwrap();
    for (i, cut) in [6, 100, bytes.len() / 2, bytes.len() - 8]
        .into_iter()
        .enumerate()
    {
        let path = dir.path().join(format!("cut{i}.glb"));
        fs::write(&path, &bytes[..cut]).unwrap();
        let e = load_err(&path);
        assert!(matches!(e, LoadError::Gltf { .. }), "cut at {cut}: {e}");
    }
    // A header that declares fewer bytes than the header itself.
    let mut bad = bytes.clone();
    bad[8..12].copy_from_slice(&4u32.to_le_bytes());
    let path = dir.path().join("short-header.glb");
    fs::write(&path, &bad).unwrap();
    assert!(matches!(load_err(&path), LoadError::Gltf { .. }));
}

#[test]
fn missing_bin_is_a_missing_reference_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = box_copy(dir.path(), "Box.gltf", |_| {});
    let e = load_err(&path);
    match &e {
        LoadError::MissingReference { referenced, .. } => assert_eq!(referenced, "Box0.bin"),
        other => panic!("expected MissingReference, got {other}"),
    }
    assert!(e.to_string().contains("Box0.bin"));
}

#[test]
fn buffer_uri_escaping_the_folder_or_absolute_is_invalid() {
    let dir = tempfile::tempdir().unwrap();
    for (i, uri) in [
        "../../etc/passwd",
        "/etc/passwd",
        "file:///etc/passwd",
        "sub/../../x.bin",
    ]
    .iter()
    .enumerate()
    {
        let path = box_copy(dir.path(), &format!("evil{i}.gltf"), |d| {
            d["buffers"][0]["uri"] = json!(uri)
        });
        let e = load_err(&path);
        assert!(matches!(e, LoadError::Invalid { .. }), "{uri}: {e}");
    }
}

#[test]
fn buffer_shorter_than_its_byte_length_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fs::read(scene_path("Box/glTF/Box0.bin")).unwrap();
    fs::write(dir.path().join("Box0.bin"), &bin[..100]).unwrap();
    let path = box_copy(dir.path(), "Box.gltf", |_| {});
    let e = load_err(&path);
    assert!(matches!(e, LoadError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("byteLength"), "{e}");
}

#[test]
fn out_of_bounds_views_strides_and_indices_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    let edits: Vec<(&str, Edit)> = vec![
        (
            "view past the buffer",
            Box::new(|d| d["bufferViews"][1]["byteOffset"] = json!(600)),
        ),
        (
            "accessor past the view",
            Box::new(|d| d["accessors"][2]["count"] = json!(1000)),
        ),
        (
            "stride under the element",
            Box::new(|d| d["bufferViews"][1]["byteStride"] = json!(4)),
        ),
        (
            "huge offset",
            Box::new(|d| d["accessors"][2]["byteOffset"] = json!(u64::MAX / 2)),
        ),
        (
            "POSITION accessor missing",
            Box::new(|d| d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)),
        ),
        (
            "float indices",
            Box::new(|d| d["meshes"][0]["primitives"][0]["indices"] = json!(1)),
        ),
        (
            "VEC2 positions",
            Box::new(|d| d["accessors"][2]["type"] = json!("VEC2")),
        ),
    ];
    for (i, (what, edit)) in edits.iter().enumerate() {
        let path = box_copy(dir.path(), &format!("bad{i}.gltf"), |d| edit(d));
        let e = load_err(&path);
        assert!(
            matches!(e, LoadError::Invalid { .. } | LoadError::Gltf { .. }),
            "{what}: {e}"
        );
    }
}

#[test]
fn node_cycles_are_errors_not_stack_overflows() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    let path = box_copy(dir.path(), "cycle.gltf", |d| {
        d["nodes"][1]["children"] = json!([0])
    });
    let e = load_err(&path);
    assert!(
        matches!(e, LoadError::Invalid { .. }) && e.to_string().contains("cycle"),
        "{e}"
    );
    let path = box_copy(dir.path(), "self.gltf", |d| {
        d["nodes"][0]["children"] = json!([0])
    });
    assert!(matches!(load_err(&path), LoadError::Invalid { .. }));
}

#[test]
fn undecodable_and_missing_textures_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    fs::write(dir.path().join("bad.png"), b"this is not a png").unwrap();
    let with_texture = |uri: &'static str| {
        move |d: &mut Value| {
            d["images"] = json!([{"uri": uri}]);
            d["textures"] = json!([{"source": 0}]);
            d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        }
    };
    let path = box_copy(dir.path(), "badtex.gltf", with_texture("bad.png"));
    match load_err(&path) {
        LoadError::Texture { texture, .. } => assert_eq!(texture, "bad.png"),
        e => panic!("expected Texture, got {e}"),
    }
    let path = box_copy(dir.path(), "notex.gltf", with_texture("nowhere.png"));
    match load_err(&path) {
        LoadError::MissingReference { referenced, .. } => assert_eq!(referenced, "nowhere.png"),
        e => panic!("expected MissingReference, got {e}"),
    }
    let path = box_copy(dir.path(), "evtex.gltf", with_texture("../x.png"));
    assert!(matches!(load_err(&path), LoadError::Invalid { .. }));
}

#[test]
fn camera_without_its_projection_object_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    let path = box_copy(dir.path(), "cam.gltf", |d| {
        d["cameras"] = json!([{"type": "perspective", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}]);
        d["nodes"][0]["camera"] = json!(0);
    });
    assert!(matches!(load_err(&path), LoadError::Invalid { .. }));
}

#[test]
fn a_utf8_byte_order_mark_before_the_json_is_tolerated() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    let mut text = b"\xEF\xBB\xBF".to_vec();
    text.extend(fs::read(scene_path("Box/glTF/Box.gltf")).unwrap());
    let path = dir.path().join("bom.gltf");
    fs::write(&path, text).unwrap();
    assert_eq!(Scene::load(&path).unwrap().rendered_triangle_count(), 12);
}

// ---------------------------------------------------------------------------------------------
// Texture references: samplers, KHR_texture_transform, UV sets; scene settings
// ---------------------------------------------------------------------------------------------

/// CRC-32 as the PNG specification defines it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG written by hand (encoders refuse zero sizes): 8-bit RGBA, `width`×`height` declared,
/// `raw` (filter bytes and pixels) as one stored, uncompressed deflate block.
fn png_by_hand(width: u32, height: u32, raw: &[u8]) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]); // 8-bit RGBA, deflate, no filter, no interlace
                                              // zlib: header, one final stored block (length, its complement, bytes), Adler-32.
    let len = raw.len() as u16;
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend_from_slice(&len.to_le_bytes());
    z.extend_from_slice(&(!len).to_le_bytes());
    z.extend_from_slice(raw);
    let (mut a, mut b) = (1u32, 0u32);
    for &x in raw {
        a = (a + x as u32) % 65521;
        b = (b + a) % 65521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

#[test]
fn the_hand_written_png_decodes_when_its_size_is_real() {
    // Otherwise the zero-size test below could pass for the wrong reason.
    let one = png_by_hand(1, 1, &[0, 10, 20, 30, 40]);
    let img = image::load_from_memory(&one).unwrap().to_rgba8();
    assert_eq!((img.width(), img.height()), (1, 1));
    assert_eq!(img.into_raw(), vec![10, 20, 30, 40]);
}

#[test]
fn an_image_without_pixels_is_a_texture_error() {
    let dir = tempfile::tempdir().unwrap();
    copy_box_bin(dir.path());
    for (name, w, h) in [("zero.png", 0, 0), ("flat.png", 4, 0), ("thin.png", 0, 4)] {
        fs::write(dir.path().join(name), png_by_hand(w, h, &[])).unwrap();
        let path = box_copy(dir.path(), &format!("{name}.gltf"), |d| {
            d["images"] = json!([{"uri": name}]);
            d["textures"] = json!([{"source": 0}]);
            d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        });
        match load_err(&path) {
            LoadError::Texture { texture, .. } => assert_eq!(texture, name),
            e => panic!("{name}: expected Texture, got {e}"),
        }
    }
}

#[test]
fn texture_refs_carry_sampler_wraps_transforms_and_uv_sets() {
    use raytree::scene::material::{TextureTransform, Wrap};
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("a.png"), png(2, 2, &[9; 16])).unwrap();
    let doc = quad_document(json!({
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "images": [{"uri": "a.png"}],
        // 33071 CLAMP_TO_EDGE, 33648 MIRRORED_REPEAT, 10497 REPEAT.
        "samplers": [{"wrapS": 33071, "wrapT": 33648}, {}],
        "textures": [{"source": 0, "sampler": 0}, {"source": 0, "sampler": 1}, {"source": 0}],
        "extensionsUsed": ["KHR_texture_transform"],
        "materials": [
            {"name": "t",
             "pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {
                 "KHR_texture_transform": {"offset": [0.25, -0.5], "rotation": 0.75,
                                           "scale": [2, 3]}}}},
             "emissiveTexture": {"index": 1, "texCoord": 1}},
            {"name": "u",
             "pbrMetallicRoughness": {"baseColorTexture": {"index": 2, "extensions": {
                 "KHR_texture_transform": {"texCoord": 1}}}}},
            {"name": "v",
             "pbrMetallicRoughness": {"baseColorTexture": {"index": 2, "texCoord": 1,
                 "extensions": {"KHR_texture_transform": {"texCoord": 0}}}}}
        ]
    }));
    let path = write_json(dir.path(), "refs.gltf", &doc);
    let scene = Scene::load(&path).unwrap();
    // One image, three textures with two samplers: decoded once.
    assert_eq!(scene.textures.len(), 1);
    let pbr = |i: usize| scene.materials[i].pbr.clone().unwrap();
    let base = pbr(0).base_color_texture.unwrap();
    assert_eq!(base.texture, 0);
    assert_eq!(
        (base.wrap_s, base.wrap_t),
        (Wrap::ClampToEdge, Wrap::MirroredRepeat)
    );
    assert_eq!(base.tex_coord, 0);
    assert_eq!(
        base.transform,
        Some(TextureTransform {
            offset: glam::Vec2::new(0.25, -0.5),
            rotation: 0.75,
            scale: glam::Vec2::new(2.0, 3.0),
        })
    );
    assert_eq!(scene.materials[0].base_color_texture(), Some(base));
    assert_eq!(scene.materials[0].diffuse_texture, Some(0));
    let emissive = pbr(0).emissive_texture.unwrap();
    assert_eq!(
        (emissive.wrap_s, emissive.wrap_t),
        (Wrap::Repeat, Wrap::Repeat)
    );
    assert_eq!((emissive.tex_coord, emissive.transform), (1, None));
    // The extension's texCoord overrides the textureInfo's, both ways; an extension with only
    // texCoord has the identity transform.
    let u = pbr(1).base_color_texture.unwrap();
    assert_eq!(u.tex_coord, 1);
    assert_eq!(u.transform, Some(TextureTransform::default()));
    assert_eq!(pbr(2).base_color_texture.unwrap().tex_coord, 0);
    // Sets 0 and 1 are both loaded: no warning (only a set beyond 1 has one).
    let uv1: Vec<_> = scene
        .warnings
        .messages
        .iter()
        .filter(|m| m.contains("TEXCOORD_"))
        .collect();
    assert!(uv1.is_empty(), "{:?}", scene.warnings.messages);
}

#[test]
fn a_texture_transform_too_large_for_f32_is_invalid() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("a.png"), png(1, 1, &[9; 4])).unwrap();
    let doc = quad_document(json!({
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "images": [{"uri": "a.png"}],
        "textures": [{"source": 0}],
        "materials": [{"name": "huge", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
            "extensions": {"KHR_texture_transform": {"scale": [1e39, 1]}}}}}]
    }));
    let path = write_json(dir.path(), "huge.gltf", &doc);
    match load_err(&path) {
        e @ LoadError::Invalid { .. } => {
            assert!(e.to_string().contains("KHR_texture_transform"), "{e}")
        }
        e => panic!("expected Invalid, got {e}"),
    }
}

/// The quad document with `scene_extras` on scene 0 and `asset_extras` on the asset.
fn settings_document(scene_extras: Option<Value>, asset_extras: Option<Value>) -> Value {
    let mut doc =
        quad_document(json!({"meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]}));
    if let Some(e) = scene_extras {
        doc["scenes"][0]["extras"] = e;
    }
    if let Some(e) = asset_extras {
        doc["asset"]["extras"] = e;
    }
    doc
}

#[test]
fn scene_settings_come_from_the_scene_extras_else_the_asset_extras() {
    use raytree::scene::SceneSettings;
    let dir = tempfile::tempdir().unwrap();
    let load_doc =
        |name: &str, doc: &Value| Scene::load(&write_json(dir.path(), name, doc)).unwrap();

    let none = load_doc("none.gltf", &settings_document(None, None));
    assert_eq!(none.settings, SceneSettings::default());
    // Extras of other tools, and not even objects, are left alone.
    let foreign = load_doc(
        "foreign.gltf",
        &settings_document(Some(json!({"blender": 1})), Some(json!("a string"))),
    );
    assert_eq!(foreign.settings, SceneSettings::default());

    let full = json!({"raytree": {"attenuation": [1, 0.5, 0.25], "background": [0.1, 0.2, 0.3],
                                  "ambient": [0, 0, 0.5]}});
    let from_scene = load_doc("scene.gltf", &settings_document(Some(full.clone()), None));
    assert_eq!(
        from_scene.settings,
        SceneSettings {
            attenuation: Some([1.0, 0.5, 0.25]),
            background: Some(Vec3::new(0.1, 0.2, 0.3)),
            ambient: Some(Vec3::new(0.0, 0.0, 0.5)),
        }
    );
    let from_asset = load_doc("asset.gltf", &settings_document(None, Some(full.clone())));
    assert_eq!(from_asset.settings, from_scene.settings);
    // The scene's object wins as a whole over the asset's.
    let both = load_doc(
        "both.gltf",
        &settings_document(Some(json!({"raytree": {"ambient": [1, 1, 1]}})), Some(full)),
    );
    assert_eq!(
        both.settings,
        SceneSettings {
            ambient: Some(Vec3::ONE),
            ..Default::default()
        }
    );
    // Unknown keys are warnings, not silence.
    let unknown = load_doc(
        "unknown.gltf",
        &settings_document(Some(json!({"raytree": {"ambiant": [1, 1, 1]}})), None),
    );
    assert_eq!(unknown.settings, SceneSettings::default());
    assert!(
        unknown
            .warnings
            .messages
            .iter()
            .any(|m| m.contains("scenes[0].extras.raytree.ambiant")),
        "{:?}",
        unknown.warnings.messages
    );
}

#[test]
fn the_default_scene_is_the_one_whose_settings_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = settings_document(Some(json!({"raytree": {"ambient": [1, 1, 1]}})), None);
    doc["scenes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"nodes": [0], "extras": {"raytree": {"ambient": [0.5, 0.5, 0.5]}}}));
    doc["scene"] = json!(1);
    let scene = Scene::load(&write_json(dir.path(), "two.gltf", &doc)).unwrap();
    assert_eq!(scene.settings.ambient, Some(Vec3::splat(0.5)));
}

#[test]
fn invalid_scene_settings_name_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (json!({"attenuation": [1, 0]}), "attenuation"),
        (json!({"attenuation": [1, 0, 0, 0]}), "attenuation"),
        (json!({"attenuation": [0, 0, 0]}), "attenuation"),
        (json!({"attenuation": [1, -1, 0]}), "attenuation"),
        (json!({"attenuation": [1, 1e39, 0]}), "attenuation"),
        (json!({"background": [0.5, "x", 0]}), "background"),
        (json!({"background": 0.5}), "background"),
        (json!({"ambient": [-0.1, 0, 0]}), "ambient"),
        (json!({"ambient": [0, 0, null]}), "ambient"),
    ];
    for (i, (raytree, key)) in cases.into_iter().enumerate() {
        for on_scene in [true, false] {
            let extras = json!({ "raytree": raytree });
            let doc = if on_scene {
                settings_document(Some(extras), None)
            } else {
                settings_document(None, Some(extras))
            };
            let path = write_json(dir.path(), &format!("bad{i}-{on_scene}.gltf"), &doc);
            let e = load_err(&path);
            let want = if on_scene {
                format!("scenes[0].extras.raytree.{key}")
            } else {
                format!("asset.extras.raytree.{key}")
            };
            assert!(
                matches!(e, LoadError::Invalid { .. }) && e.to_string().contains(&want),
                "{raytree}: {e}"
            );
        }
    }
    // `raytree` itself must be an object.
    let doc = settings_document(Some(json!({"raytree": [1, 2, 3]})), None);
    let e = load_err(&write_json(dir.path(), "notobj.gltf", &doc));
    assert!(matches!(e, LoadError::Invalid { .. }), "{e}");
}

#[test]
fn each_root_node_is_an_asset_holding_its_subtree() {
    // Cryptomatte's CryptoAsset groups objects by the file's root nodes: MetalRoughSpheres has
    // three ("Gray Spheres", "Golden Spheres", "Labels"), each with many mesh nodes below it.
    let rel = "MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf";
    let gltf = read_json(rel);
    let s = load(rel);
    let roots: Vec<usize> = gltf["scenes"][0]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap() as usize)
        .collect();
    let names: Vec<&str> = roots
        .iter()
        .map(|&r| gltf["nodes"][r]["name"].as_str().unwrap())
        .collect();
    assert_eq!(s.assets, names);
    // Which root each mesh node hangs under, from the JSON.
    fn under(gltf: &Value, node: usize, root: usize, out: &mut Vec<usize>) {
        if gltf["nodes"][node].get("mesh").is_some() {
            out.push(root);
        }
        for c in gltf["nodes"][node]
            .get("children")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            under(gltf, c.as_u64().unwrap() as usize, root, out);
        }
    }
    let mut expected = Vec::new();
    for (i, &r) in roots.iter().enumerate() {
        under(&gltf, r, i, &mut expected);
    }
    let actual: Vec<usize> = s.instances.iter().map(|i| i.asset).collect();
    assert_eq!(actual, expected);
    assert!(expected.contains(&0) && expected.contains(&1));
    // A single unnamed root is the file.
    assert_eq!(load("Box/glTF/Box.gltf").assets, ["Box.gltf"]);
}

#[test]
fn interpolation_test_clips_sample_as_computed_by_hand_from_the_keyframes() {
    // InterpolationTest: 9 clips, STEP / LINEAR / CUBICSPLINE on scale, rotation and
    // translation. The keyframes are read here from the .bin; the expected values between them
    // are computed here from glTF's Appendix C (glam's slerp for rotations).
    use raytree::scene::animation::{Interpolation, Property};
    let rel = "InterpolationTest/glTF/InterpolationTest.gltf";
    let gltf = read_json(rel);
    let bin = fs::read(scene_path("InterpolationTest/glTF/interpolation.bin")).unwrap();
    let s = load(rel);
    let clips = gltf["animations"].as_array().unwrap();
    assert_eq!(s.animations.len(), clips.len());
    assert_eq!(s.animations.len(), 9);
    for (a, clip) in s.animations.iter().zip(clips) {
        assert_eq!(a.name, clip["name"].as_str().unwrap());
        assert_eq!(a.channels.len(), clip["channels"].as_array().unwrap().len());
        for (c, json) in a.channels.iter().zip(clip["channels"].as_array().unwrap()) {
            let sampler = &clip["samplers"][json["sampler"].as_u64().unwrap() as usize];
            let path = json["target"]["path"].as_str().unwrap();
            let n = if path == "rotation" { 4 } else { 3 };
            assert_eq!(c.node as u64, json["target"]["node"].as_u64().unwrap());
            let times: Vec<f32> = raw_floats(&gltf, &bin, &sampler["input"], 1)
                .into_iter()
                .map(|t| t[0])
                .collect();
            let values = raw_floats(&gltf, &bin, &sampler["output"], n);
            let v4 = |v: &Vec<f32>| Vec4::new(v[0], v[1], v[2], if n == 4 { v[3] } else { 0.0 });
            assert_eq!(c.times, times, "{}", a.name);
            let cubic = sampler["interpolation"] == "CUBICSPLINE";
            assert_eq!(c.interpolation == Interpolation::CubicSpline, cubic);
            assert_eq!(
                c.property,
                match path {
                    "rotation" => Property::Rotation,
                    "scale" => Property::Scale,
                    _ => Property::Translation,
                }
            );
            let key = |k: usize| v4(&values[if cubic { 3 * k + 1 } else { k }]);
            let unit = |v: Vec4| if n == 4 { v.normalize() } else { v };
            for k in 0..times.len() - 1 {
                let (t0, t1) = (times[k], times[k + 1]);
                for s_ in [0.0f32, 0.25, 0.5, 0.8] {
                    let t = t0 + s_ * (t1 - t0);
                    let want = match sampler["interpolation"].as_str().unwrap() {
                        "STEP" => key(k),
                        "LINEAR" if n == 4 => Vec4::from(
                            Quat::from_vec4(key(k)).slerp(Quat::from_vec4(key(k + 1)), s_),
                        ),
                        "LINEAR" => key(k) + (key(k + 1) - key(k)) * s_,
                        _ => {
                            let dt = t1 - t0;
                            let (b0, a1) = (v4(&values[3 * k + 2]), v4(&values[3 * (k + 1)]));
                            let (s2, s3) = (s_ * s_, s_ * s_ * s_);
                            key(k) * (2.0 * s3 - 3.0 * s2 + 1.0)
                                + b0 * dt * (s3 - 2.0 * s2 + s_)
                                + key(k + 1) * (-2.0 * s3 + 3.0 * s2)
                                + a1 * dt * (s3 - s2)
                        }
                    };
                    let got = c.sample(t);
                    assert!(
                        (got - unit(want)).abs().max_element() < 1e-4,
                        "{} at {t}: {got} vs {}",
                        a.name,
                        unit(want)
                    );
                }
            }
            // Clamped outside the keyframes.
            assert_eq!(c.sample(times[0] - 1.0), unit(key(0)));
            assert_eq!(
                c.sample(times[times.len() - 1] + 1.0),
                unit(key(times.len() - 1))
            );
        }
        assert!(a.duration() > 0.0);
    }
    assert!(s.warnings.messages.is_empty(), "{:?}", s.warnings.messages);
}

/// A LINEAR channel at `t` by hand (glTF Appendix C): lerp between the keys around `t`, slerp
/// for rotations (`n == 4`), the first or last key outside them.
fn linear_by_hand(times: &[f32], values: &[Vec<f32>], n: usize, t: f32) -> Vec4 {
    let v4 = |v: &Vec<f32>| Vec4::new(v[0], v[1], v[2], if n == 4 { v[3] } else { 0.0 });
    let last = times.len() - 1;
    if t <= times[0] {
        return v4(&values[0]);
    }
    if t >= times[last] {
        return v4(&values[last]);
    }
    let k = times.iter().rposition(|&k| k <= t).unwrap();
    let s = (t - times[k]) / (times[k + 1] - times[k]);
    let (a, b) = (v4(&values[k]), v4(&values[k + 1]));
    if n == 4 {
        Vec4::from(Quat::from_vec4(a).slerp(Quat::from_vec4(b), s))
    } else {
        a + (b - a) * s
    }
}

/// One animation channel as the file stores it.
struct Keyed {
    node: usize,
    path: String,
    times: Vec<f32>,
    values: Vec<Vec<f32>>,
}

#[test]
fn nested_animated_nodes_pose_as_computed_by_hand_from_the_keyframes() {
    // BoxAnimated: a box turning under a translated parent, its rotation keyed from 1.25 s
    // only (clamped before). CesiumMilkTruck: two wheels, each under an offset node under the
    // truck under a Y-up-to-Z-up root. Each placement is the product down its node chain of
    // the JSON TRS with the animated properties sampled here from the .bin's keyframes; exactly
    // the placements under an animated node are marked animated (Embree instances), the rest
    // are baked into the static part.
    let cases: [(&str, &str, &[f32]); 2] = [
        (
            "BoxAnimated/glTF/BoxAnimated.gltf",
            "BoxAnimated/glTF/BoxAnimated0.bin",
            &[0.0, 0.6, 1.25, 1.6, 1.9, 2.5, 3.1, 3.70833, 5.0],
        ),
        (
            "CesiumMilkTruck/glTF/CesiumMilkTruck.gltf",
            "CesiumMilkTruck/glTF/CesiumMilkTruck_data.bin",
            &[0.0, 0.1, 0.37, 0.9, 1.2, 1.25, 2.0],
        ),
    ];
    for (rel, bin, times) in cases {
        let gltf = read_json(rel);
        let bin = fs::read(scene_path(bin)).unwrap();
        let rest = load(rel);
        assert!(
            rest.warnings.messages.is_empty(),
            "{rel}: {:?}",
            rest.warnings.messages
        );
        let clip = &gltf["animations"][0];
        // Each channel's node, path and keyframes, read from the .bin.
        let keyed: Vec<Keyed> = clip["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                let sampler = &clip["samplers"][c["sampler"].as_u64().unwrap() as usize];
                assert_eq!(sampler["interpolation"], "LINEAR");
                let path = c["target"]["path"].as_str().unwrap().to_string();
                let n = if path == "rotation" { 4 } else { 3 };
                let times = raw_floats(&gltf, &bin, &sampler["input"], 1)
                    .into_iter()
                    .map(|t| t[0])
                    .collect();
                let values = raw_floats(&gltf, &bin, &sampler["output"], n);
                let node = c["target"]["node"].as_u64().unwrap() as usize;
                Keyed {
                    node,
                    path,
                    times,
                    values,
                }
            })
            .collect();
        let animated_node = |n: usize| keyed.iter().any(|k| k.node == n);
        let local_at = |n: usize, t: f32| -> Mat4 {
            let (mut tr, mut r, mut sc) = json_trs(&gltf["nodes"][n]);
            for Keyed {
                path,
                times,
                values,
                ..
            } in keyed.iter().filter(|k| k.node == n)
            {
                match path.as_str() {
                    "rotation" => {
                        r = Quat::from_vec4(linear_by_hand(times, values, 4, t)).normalize()
                    }
                    "translation" => tr = linear_by_hand(times, values, 3, t).truncate(),
                    _ => sc = linear_by_hand(times, values, 3, t).truncate(),
                }
            }
            Mat4::from_translation(tr) * Mat4::from_quat(r) * Mat4::from_scale(sc)
        };
        // The placements are the JSON's mesh nodes, in traversal order.
        let mesh_node: Vec<usize> = mesh_nodes(&gltf).iter().map(|m| m.2).collect();
        assert_eq!(mesh_node.len(), rest.instances.len(), "{rel}");
        let mut moved = false;
        let swept = rest.swept_bounds(&[0]);
        for &t in times {
            let mut s = rest.clone();
            assert_eq!(s.pose(0, t), 0, "{rel}");
            // What the default camera is fitted to holds every pose (sampled: BoxAnimated's
            // box is widest between two samples, by 0.3 % of the diagonal).
            let slack = 0.01 * swept.diagonal();
            let pose = s.bounds();
            assert!(
                swept.min.cmple(pose.min + slack).all() && swept.max.cmpge(pose.max - slack).all(),
                "{rel} at {t}: {pose:?} outside {swept:?}"
            );
            for (i, (inst, &n)) in s.instances.iter().zip(&mesh_node).enumerate() {
                let p = inst.placement.unwrap();
                assert_eq!(s.visits[p.visit].node, n, "{rel}");
                let (mut want, mut visit, mut under_animated) = (p.local, Some(p.visit), false);
                while let Some(v) = visit {
                    let node = s.visits[v].node;
                    want = local_at(node, t) * want;
                    under_animated |= animated_node(node);
                    visit = s.visits[v].parent;
                }
                assert!(
                    inst.transform.abs_diff_eq(want, 1e-5),
                    "{rel} at {t}: node {n}\n{}\nvs\n{want}",
                    inst.transform
                );
                assert_eq!(inst.animated, under_animated, "{rel}: node {n}");
                moved |= !inst
                    .transform
                    .abs_diff_eq(rest.instances[i].transform, 1e-4);
            }
        }
        assert!(moved, "{rel}: nothing moved");
    }
}

#[test]
fn unreadable_channels_and_weights_without_targets_are_skipped_with_a_warning() {
    // A broken animation must not stop the rest pose from loading: times that go backwards
    // and weights of a mesh without morph targets are skipped with one warning naming the
    // first channel and counting the rest; a good channel in the same clip stays.
    let dir = tempfile::tempdir().unwrap();
    let keys = le_f32(&[0.0, 1.0, 0.5, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
    let mut doc =
        quad_document(json!({"meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]}));
    append_buffer(&mut doc, &keys);
    doc["accessors"].as_array_mut().unwrap().extend([
        // 1: times 0, 1 (good); 2: times 0, 1, 0.5 (backwards); 3: two VEC3 values
        json!({"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]}),
        json!({"bufferView": 1, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0], "max": [1]}),
        json!({"bufferView": 1, "byteOffset": 12, "componentType": 5126, "count": 2, "type": "VEC3"}),
        json!({"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR"}),
    ]);
    doc["animations"] = json!([{"name": "clip", "samplers": [
        {"input": 1, "output": 3},
        {"input": 2, "output": 3},
        {"input": 1, "output": 4}
    ], "channels": [
        {"sampler": 0, "target": {"node": 0, "path": "translation"}},
        {"sampler": 1, "target": {"node": 0, "path": "translation"}},
        {"sampler": 2, "target": {"node": 0, "path": "weights"}}
    ]}]);
    let path = write_json(dir.path(), "anim.gltf", &doc);
    let s = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.animations.len(), 1);
    assert_eq!(s.animations[0].channels.len(), 1);
    let c = &s.animations[0].channels[0];
    assert_eq!(c.sample(0.5), Vec4::new(0.5, 1.0, 1.5, 0.0));
    let m = &s.warnings.messages;
    assert!(
        m.iter()
            .any(|w| w.contains("channel 1 skipped") && w.contains("increasing")),
        "{m:?}"
    );
    assert!(m.iter().any(|w| w.contains("1 more channels")), "{m:?}");
    assert!(s.animations[0].weights.is_empty());
}

#[test]
fn posing_at_a_time_moves_exactly_the_animated_nodes() {
    // Every clip of InterpolationTest at a few times: each mesh node's placement is its JSON
    // TRS with the clip's sampled property in place (all its nodes are roots), other nodes
    // stay at rest.
    let rel = "InterpolationTest/glTF/InterpolationTest.gltf";
    let gltf = read_json(rel);
    let rest = load(rel);
    let mesh_node: Vec<usize> = mesh_nodes(&gltf).iter().map(|m| m.2).collect();
    assert_eq!(mesh_node.len(), rest.instances.len());
    for (k, clip) in rest.animations.iter().enumerate() {
        for t in [0.3f32, 1.1, 5.0] {
            let mut s = rest.clone();
            assert_eq!(s.pose(k, t), 0);
            for (inst, &n) in s.instances.iter().zip(&mesh_node) {
                let (mut translation, mut rotation, mut scale) = json_trs(&gltf["nodes"][n]);
                for c in clip.channels.iter().filter(|c| c.node == n) {
                    let v = c.sample(t);
                    match c.property {
                        raytree::scene::animation::Property::Translation => {
                            translation = v.truncate()
                        }
                        raytree::scene::animation::Property::Rotation => {
                            rotation = Quat::from_vec4(v)
                        }
                        raytree::scene::animation::Property::Scale => scale = v.truncate(),
                        raytree::scene::animation::Property::Weight => {}
                    }
                }
                let want = Mat4::from_scale_rotation_translation(scale, rotation, translation);
                assert!(
                    inst.transform.abs_diff_eq(want, 1e-5),
                    "{} at {t}: node {n}",
                    clip.name
                );
            }
        }
    }
    // The rest pose is the loaded scene.
    let mut again = rest.clone();
    again.pose(usize::MAX, 1.0);
    assert!(again
        .instances
        .iter()
        .zip(&rest.instances)
        .all(|(a, b)| a.transform == b.transform));
}

#[test]
fn posing_moves_cameras_and_lights_with_their_nodes() {
    // A camera under an animated parent and an animated point light: after posing, the camera
    // sits at parent translation + its own offset, the light at its sampled translation.
    let dir = tempfile::tempdir().unwrap();
    let keys = le_f32(&[0.0, 2.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0]);
    let mut doc = quad_document(json!({
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point"}]}}
    }));
    doc["nodes"] = json!([
        {"mesh": 0},
        {"children": [2]},
        {"camera": 0, "translation": [0, 1, 5]},
        {"extensions": {"KHR_lights_punctual": {"light": 0}}}
    ]);
    doc["scenes"] = json!([{"nodes": [0, 1, 3]}]);
    append_buffer(&mut doc, &keys);
    doc["accessors"].as_array_mut().unwrap().extend([
        json!({"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [2]}),
        json!({"bufferView": 1, "byteOffset": 8, "componentType": 5126, "count": 2, "type": "VEC3"}),
    ]);
    doc["animations"] = json!([{"samplers": [{"input": 1, "output": 2}], "channels": [
        {"sampler": 0, "target": {"node": 1, "path": "translation"}},
        {"sampler": 0, "target": {"node": 3, "path": "translation"}}
    ]}]);
    let path = write_json(dir.path(), "rig.gltf", &doc);
    let mut s = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(s.cameras[0]
        .position()
        .abs_diff_eq(Vec3::new(0.0, 1.0, 5.0), 1e-6));
    s.pose(0, 1.0);
    assert!(s.cameras[0]
        .position()
        .abs_diff_eq(Vec3::new(5.0, 1.0, 5.0), 1e-6));
    match s.lights[0].kind {
        LightKind::Point { position } => {
            assert!(position.abs_diff_eq(Vec3::new(5.0, 0.0, 0.0), 1e-6))
        }
        ref other => panic!("{other:?}"),
    }
    assert_eq!(s.animations[0].name, "animation 0");
}

/// The gltf crate does not validate animation channel targets, and its accessors panic on an
/// unknown path or node (found by the fuzzer on AnimatedTriangle with `"path": "roTation"`):
/// such channels are skipped with a warning, the rest pose loads, good channels still play.
#[test]
fn animation_channels_with_unknown_targets_are_skipped_not_panicked_on() {
    let src = scene_path("AnimatedTriangle/glTF");
    let mut gltf: Value =
        serde_json::from_slice(&fs::read(src.join("AnimatedTriangle.gltf")).unwrap()).unwrap();
    let good = gltf["animations"][0]["channels"][0].clone();
    let mut bad_path = good.clone();
    bad_path["target"]["path"] = json!("roTation");
    let mut bad_node = good.clone();
    bad_node["target"]["node"] = json!(99);
    gltf["animations"][0]["channels"] = json!([bad_path, bad_node, good]);
    let dir = tempfile::tempdir().unwrap();
    for bin in ["simpleTriangle.bin", "animation.bin"] {
        fs::copy(src.join(bin), dir.path().join(bin)).unwrap();
    }
    let path = dir.path().join("AnimatedTriangle.gltf");
    fs::write(&path, serde_json::to_vec(&gltf).unwrap()).unwrap();
    let scene = Scene::load(&path).unwrap();
    let warnings = scene.warnings.messages.join("\n");
    assert!(
        warnings.contains("channel 0 skipped: target path"),
        "{warnings}"
    );
    assert!(warnings.contains("1 more channels"), "{warnings}");
    assert_eq!(
        scene.animations[0].channels.len(),
        1,
        "the good channel plays"
    );
}

#[test]
fn sources_are_the_files_the_buffers_and_images_name() {
    // What a farm's job id digests beside the scene file: each named file once, data URIs and
    // GLB chunks none.
    let folder = scene_path("TextureCoordinateTest/glTF");
    assert_eq!(
        load("TextureCoordinateTest/glTF/TextureCoordinateTest.gltf").sources,
        [
            folder.join("TextureCoordinateTest.bin"),
            folder.join("TextureCoordinateTemplate.png")
        ]
    );
    assert_eq!(
        load("Box/glTF/Box.gltf").sources,
        [scene_path("Box/glTF/Box0.bin")]
    );
    assert!(load("Box/glTF-Embedded/Box.gltf").sources.is_empty());
    assert!(load("Box/glTF-Binary/Box.glb").sources.is_empty());
}

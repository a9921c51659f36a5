//! Compressed glTF files load as their uncompressed originals do within quantisation error:
//! `EXT_meshopt_compression` (made from shipped models by `@gltf-transform/cli meshopt`, which
//! also quantizes them with `KHR_mesh_quantization`) and `KHR_draco_mesh_compression` (the
//! Khronos sample models' own Draco variants). Hostile streams are clear errors.

mod common;

use glam::Vec3;
use raytree::scene::Scene;
use serde_json::json;

fn load(rel: &str) -> Scene {
    Scene::load(&common::scene_path(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// Every placed vertex of `scene`, posed with all its clips at `t`, in world space.
fn world_vertices(scene: &Scene, t: f32) -> Vec<Vec3> {
    let mut s = scene.clone();
    let clips: Vec<usize> = (0..s.animations.len()).collect();
    if !clips.is_empty() {
        s.pose_clips(&clips, t);
    }
    common::world_vertices(&s)
}

/// The largest distance from a point of `a` to the nearest of `b`, over the bounds' diagonal.
fn relative_distance(a: &[Vec3], b: &[Vec3]) -> f32 {
    let (lo, hi) = a.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let worst = a
        .iter()
        .map(|p| {
            b.iter()
                .map(|q| p.distance_squared(*q))
                .fold(f32::INFINITY, f32::min)
        })
        .fold(0.0, f32::max)
        .sqrt();
    worst / (hi - lo).length()
}

#[test]
fn compressed_files_load_as_their_originals_within_quantisation() {
    for (original, compressed, t) in [
        (
            "gltf/Box/glTF/Box.gltf",
            "gltf/Box/glTF-Draco/Box.gltf",
            0.0,
        ),
        (
            "gltf/RiggedSimple/glTF/RiggedSimple.gltf",
            "gltf/RiggedSimple/glTF-Draco/RiggedSimple.gltf",
            0.5,
        ),
        (
            "gltf/MorphPrimitivesTest/glTF/MorphPrimitivesTest.gltf",
            "gltf/MorphPrimitivesTest/glTF-Draco/MorphPrimitivesTest.gltf",
            0.0,
        ),
        (
            "gltf/Box/glTF/Box.gltf",
            "gltf/Box/glTF-Meshopt/Box.glb",
            0.0,
        ),
        (
            "gltf/RiggedFigure/glTF/RiggedFigure.gltf",
            "gltf/RiggedFigure/glTF-Meshopt/RiggedFigure.glb",
            0.5,
        ),
    ] {
        let (a, b) = (load(original), load(compressed));
        assert!(
            !b.warnings.messages.iter().any(|m| m.contains("ignores")),
            "{compressed}: {:?}",
            b.warnings.messages
        );
        assert_eq!(a.rendered_triangle_count(), b.rendered_triangle_count());
        assert_eq!(a.deformations.len(), b.deformations.len());
        let (va, vb) = (world_vertices(&a, t), world_vertices(&b, t));
        let (d1, d2) = (relative_distance(&va, &vb), relative_distance(&vb, &va));
        // 16-bit positions (gltf-transform's default quantisation), Draco's 11–14 bits, 8-bit
        // joint weights.
        assert!(d1 < 2e-3 && d2 < 2e-3, "{compressed}: {d1} / {d2}");
    }
}

/// A compressed view whose stream is garbage, or which declares more than its bytes can hold,
/// is an error naming the view and the extension.
#[test]
fn hostile_meshopt_streams_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let stream = vec![0xA0u8, 1, 2, 3, 4, 5, 6, 7];
    let b64 = {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD.encode(&stream)
    };
    let doc = |count: u64| {
        json!({
            "asset": {"version": "2.0"},
            "extensionsUsed": ["EXT_meshopt_compression"],
            "extensionsRequired": ["EXT_meshopt_compression"],
            "buffers": [
                {"byteLength": stream.len(), "uri": format!("data:application/octet-stream;base64,{b64}")},
                {"byteLength": count * 12, "extensions": {"EXT_meshopt_compression": {"fallback": true}}}
            ],
            "bufferViews": [{"buffer": 1, "byteLength": count * 12, "byteStride": 12,
                "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteLength": stream.len(),
                    "byteStride": 12, "count": count, "mode": "ATTRIBUTES"}}}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3",
                           "min": [0, 0, 0], "max": [1, 1, 1]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "nodes": [{"mesh": 0}],
            "scenes": [{"nodes": [0]}],
            "scene": 0
        })
    };
    for (count, needle) in [(3u64, "does not decode"), (1 << 28, "cannot decode to the")] {
        let path = dir.path().join(format!("meshopt-{count}.gltf"));
        std::fs::write(&path, doc(count).to_string()).unwrap();
        let e = Scene::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("buffer view 0 (EXT_meshopt_compression)") && e.contains(needle),
            "{e}"
        );
        assert!(e.contains(&path.display().to_string()), "{e}");
    }
}

/// A Draco primitive whose stream is garbage, or whose accessors declare more than its bytes
/// can hold, is an error naming the primitive and the extension.
#[test]
fn hostile_draco_streams_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let stream = b"DRACO\x02\x02\x01\x01\x00\x00garbage".to_vec();
    let b64 = {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD.encode(&stream)
    };
    let doc = |count: u64| {
        json!({
            "asset": {"version": "2.0"},
            "extensionsUsed": ["KHR_draco_mesh_compression"],
            "extensionsRequired": ["KHR_draco_mesh_compression"],
            "buffers": [{"byteLength": stream.len(), "uri": format!("data:application/octet-stream;base64,{b64}")}],
            "bufferViews": [{"buffer": 0, "byteLength": stream.len()}],
            "accessors": [
                {"componentType": 5126, "count": count, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 1]},
                {"componentType": 5125, "count": count, "type": "SCALAR"}
            ],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1,
                "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}}]}],
            "nodes": [{"mesh": 0}],
            "scenes": [{"nodes": [0]}],
            "scene": 0
        })
    };
    // The last: an attribute whose declared count overflowed the byte limit's sum (a panic
    // in debug builds before the sum saturated).
    let mut absurd = doc(3);
    absurd["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"componentType": 5126, "count": 4611686018427387904u64, "type": "VEC2"}));
    absurd["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(2);
    for (count, needle) in [(3u64, "does not decode"), (1 << 30, "cannot hold"), (0, "")] {
        let path = dir.path().join(format!("draco-{count}.gltf"));
        let json = if count == 0 {
            absurd.clone()
        } else {
            doc(count)
        };
        std::fs::write(&path, json.to_string()).unwrap();
        let e = Scene::load(&path).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string()) && e.contains(needle),
            "{e}"
        );
    }
}

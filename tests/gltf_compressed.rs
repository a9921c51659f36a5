//! Compressed glTF files load as their uncompressed originals do within quantisation error:
//! `EXT_meshopt_compression` (made from shipped models by `@gltf-transform/cli meshopt`, which
//! also quantizes them with `KHR_mesh_quantization`) and `KHR_draco_mesh_compression` (the
//! Khronos sample models' own Draco variants) and `KHR_texture_basisu` (KTX2 textures made by
//! Basis Universal's encoder). Hostile streams are clear errors.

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

/// Mean absolute difference of two textures' texels, in 8-bit steps.
fn mean_texel_difference(a: &raytree::scene::Texture, b: &raytree::scene::Texture) -> f64 {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "{} / {}",
        a.name,
        b.name
    );
    let sum: u64 = a
        .rgba8
        .iter()
        .zip(&b.rgba8)
        .map(|(x, y)| u64::from(x.abs_diff(*y)))
        .sum();
    sum as f64 / a.rgba8.len() as f64
}

/// KTX2 textures (`KHR_texture_basisu`, made from BoxTextured's PNG by Basis Universal's own
/// encoder, tests/independent/make_ktx2_variant.py) decode to the PNG's texels within the
/// codec's error (UASTC near-lossless, ETC1S lossy), and the codec log names them.
#[test]
fn ktx2_textures_decode_within_their_codecs_error_of_the_png() {
    let png = load("gltf/BoxTextured/glTF/BoxTextured.gltf");
    for (variant, codec, limit) in [("etc1s", "ktx2-etc1s", 6.0), ("uastc", "ktx2-uastc", 2.0)] {
        let ktx = load(&format!(
            "gltf/BoxTextured/glTF-KTX2-{variant}/BoxTextured.gltf"
        ));
        assert_eq!(ktx.textures.len(), 1, "{variant}");
        let d = mean_texel_difference(&png.textures[0], &ktx.textures[0]);
        assert!(
            d <= limit,
            "{variant}: mean texel difference {d:.2} > {limit}"
        );
        assert!(
            d > 0.0,
            "{variant}: identical texels; was the PNG read instead?"
        );
        assert_eq!(ktx.decoded.len(), 1, "{:?}", ktx.decoded);
        assert_eq!(ktx.decoded[0].codec, codec);
        assert_eq!(ktx.decoded[0].output_bytes, 256 * 256 * 4);
        assert!(ktx.extensions.iter().any(|e| e == "KHR_texture_basisu"));
    }
}

/// A KTX2 file that is truncated, declares absurd dimensions, or declares more pixels than
/// its bytes can honestly hold is a texture error naming the file and the image (exit 3 from
/// the command line), before anything large is allocated.
#[test]
fn hostile_ktx2_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let src = common::scene_path("gltf/BoxTextured/glTF-KTX2-etc1s");
    for f in ["BoxTextured.gltf", "BoxTextured0.bin"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let good = std::fs::read(src.join("CesiumLogoFlat.ktx2")).unwrap();
    let with_size = |w: u32, h: u32| {
        let mut b = good.clone();
        b[20..24].copy_from_slice(&w.to_le_bytes());
        b[24..28].copy_from_slice(&h.to_le_bytes());
        b
    };
    let with_level_size = |n: u64| {
        let mut b = good.clone();
        b[96..104].copy_from_slice(&n.to_le_bytes());
        b
    };
    let gltf = dir.path().join("BoxTextured.gltf");
    for (bytes, needle) in [
        (good[..good.len() / 2].to_vec(), "KTX2"),
        (good[..40].to_vec(), "KTX2"),
        (with_size(60_000, 256), "16384 per side"),
        (with_size(16_384, 16_384), "at most"),
        // A level whose declared uncompressed size is absurd (the transcoder would allocate
        // it before inflating: a capacity-overflow panic the fuzzer found).
        (with_level_size(u64::MAX), "uncompressed bytes"),
        (with_level_size(1 << 40), "uncompressed bytes"),
    ] {
        std::fs::write(dir.path().join("CesiumLogoFlat.ktx2"), &bytes).unwrap();
        let e = Scene::load(&gltf).unwrap_err().to_string();
        assert!(
            e.contains("BoxTextured.gltf")
                && e.contains("CesiumLogoFlat.ktx2")
                && e.contains(needle),
            "{needle}: {e}"
        );
    }
    let out = common::raytree(&[
        "render",
        gltf.to_str().unwrap(),
        "-o",
        dir.path().join("out.exr").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", common::stderr(&out));
    assert!(!dir.path().join("out.exr").exists());
}

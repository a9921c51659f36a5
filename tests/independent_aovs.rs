//! The albedo and N AOVs held against an independent implementation: `independent/
//! material_aovs.py` reads the glTF itself, casts the camera rays itself and evaluates the
//! materials from the README's mapping (not raytree's code), on real models and on a generated
//! one with what the shipped models lack (COLOR_0, specular-glossiness, BLEND, a texture
//! transform). It needs numpy and Pillow (`setup.sh` installs Debian's); without them the test
//! says so and passes.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use base64::Engine;
use serde_json::json;

/// A Python with numpy and Pillow: `RAYTREE_PYTHON`, the system's, or the first on PATH.
fn python() -> Option<String> {
    let candidates = std::env::var("RAYTREE_PYTHON")
        .into_iter()
        .chain(["/usr/bin/python3".to_string(), "python3".to_string()]);
    candidates.into_iter().find(|p| {
        Command::new(p)
            .args(["-c", "import numpy, PIL"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// Runs the checker on `model`; panics with its report when the AOVs disagree.
fn check(python: &str, model: &Path) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/material_aovs.py");
    let work = tempfile::tempdir().unwrap();
    let out = Command::new(python)
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_raytree"))
        .arg(model)
        .args(["--size", "48", "36", "--work"])
        .arg(work.path())
        .output()
        .unwrap();
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{report}");
    assert!(out.status.success(), "{}: {report}", model.display());
}

fn png(width: u32, height: u32, rgba: Vec<u8>) -> String {
    let img = image::RgbaImage::from_raw(width, height, rgba).unwrap();
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes.into_inner())
    )
}

/// Three quads side by side, each a primitive with its own material: metallic-roughness with
/// COLOR_0 (normalised bytes), textures and a rotated, scaled base-colour texture;
/// specular-glossiness with textures; BLEND with float RGB COLOR_0.
fn generated_model(dir: &Path) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bytes: Vec<u8>, accessor: serde_json::Value| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        bin.extend_from_slice(&bytes);
        let mut a = accessor;
        a["bufferView"] = json!(views.len() - 1);
        accessors.push(a);
        accessors.len() - 1
    };
    let floats = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut primitives = Vec::new();
    for q in 0..3 {
        let x0 = q as f32 * 1.2 - 1.8;
        let pos = [
            x0,
            -0.5,
            0.0,
            x0 + 1.0,
            -0.5,
            0.0,
            x0 + 1.0,
            0.5,
            0.2,
            x0,
            0.5,
            0.2,
        ];
        let p = push(
            floats(&pos),
            json!({"componentType": 5126, "count": 4, "type": "VEC3",
                   "min": [x0, -0.5, 0.0], "max": [x0 + 1.0, 0.5, 0.2]}),
        );
        let uv = push(
            floats(&[0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
            json!({"componentType": 5126, "count": 4, "type": "VEC2"}),
        );
        let idx = push(
            [0u16, 1, 2, 0, 2, 3]
                .iter()
                .flat_map(|i| i.to_le_bytes())
                .collect(),
            json!({"componentType": 5123, "count": 6, "type": "SCALAR"}),
        );
        // Per-vertex normals leaning away from the plane's (0, −0.196, 0.981) differently at
        // each corner, so that interpolation shows.
        let normals: Vec<f32> = [
            [-0.2, -0.2, 1.0],
            [0.2, -0.2, 1.0],
            [0.2, 0.0, 1.0],
            [-0.2, 0.1, 1.0],
        ]
        .iter()
        .flat_map(|n: &[f32; 3]| {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            n.map(|c| c / l)
        })
        .collect();
        let nrm = push(
            floats(&normals),
            json!({"componentType": 5126, "count": 4, "type": "VEC3"}),
        );
        let mut attributes = json!({"POSITION": p, "NORMAL": nrm, "TEXCOORD_0": uv});
        match q {
            0 => {
                let c = push(
                    vec![
                        255, 40, 40, 255, 40, 255, 40, 255, 40, 40, 255, 255, 255, 255, 40, 255,
                    ],
                    json!({"componentType": 5121, "normalized": true, "count": 4,
                           "type": "VEC4"}),
                );
                attributes["COLOR_0"] = json!(c);
            }
            2 => {
                let c = push(
                    floats(&[1.0, 0.5, 0.2, 0.2, 1.0, 0.5, 0.5, 0.2, 1.0, 1.0, 1.0, 1.0]),
                    json!({"componentType": 5126, "count": 4, "type": "VEC3"}),
                );
                attributes["COLOR_0"] = json!(c);
            }
            _ => {}
        }
        primitives.push(json!({"attributes": attributes, "indices": idx, "material": q}));
    }
    let checker: Vec<u8> = (0..16)
        .flat_map(|i| {
            if (i + i / 4) % 2 == 0 {
                [230, 200, 90, 255]
            } else {
                [40, 90, 200, 255]
            }
        })
        .collect();
    let ramp: Vec<u8> = (0..16)
        .flat_map(|i| [0, 255, (i * 17) as u8, 255])
        .collect();
    let spec_gloss: Vec<u8> = (0..16)
        .flat_map(|i| [60 + i as u8 * 8, 60, 60, 255 - i as u8 * 10])
        .collect();
    let doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_pbrSpecularGlossiness", "KHR_texture_transform"],
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bin))}],
        "bufferViews": views,
        "accessors": accessors,
        "images": [{"uri": png(4, 4, checker)}, {"uri": png(4, 4, ramp)},
                   {"uri": png(4, 4, spec_gloss)}],
        "samplers": [{"wrapS": 33648, "wrapT": 33071}],
        "textures": [{"source": 0, "sampler": 0}, {"source": 1}, {"source": 2}],
        "materials": [
            {"name": "coloured metal-rough", "pbrMetallicRoughness": {
                "baseColorFactor": [0.9, 0.8, 0.7, 1.0], "metallicFactor": 0.8,
                "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
                    "rotation": 0.4, "scale": [2.0, 1.5], "offset": [0.1, -0.2]}}},
                "metallicRoughnessTexture": {"index": 1}}},
            {"name": "spec-gloss", "extensions": {"KHR_materials_pbrSpecularGlossiness": {
                "diffuseFactor": [0.7, 0.9, 0.6, 1.0], "diffuseTexture": {"index": 0},
                "specularFactor": [0.5, 0.4, 0.3],
                "specularGlossinessTexture": {"index": 2}}}},
            {"name": "blended", "alphaMode": "BLEND", "pbrMetallicRoughness": {
                "baseColorFactor": [0.8, 0.8, 0.8, 0.6], "metallicFactor": 0.0}}
        ],
        "meshes": [{"primitives": primitives}],
        "nodes": [{"mesh": 0, "rotation": [0.0, 0.2588190, 0.0, 0.9659258]}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = dir.join("generated.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// Writes the generated model to `RAYTREE_GENERATED_MODEL` (to render and look at it).
#[test]
fn the_generated_model_can_be_written_out() {
    if let Ok(dir) = std::env::var("RAYTREE_GENERATED_MODEL") {
        generated_model(Path::new(&dir));
    }
}

#[test]
fn albedo_and_normal_aovs_match_an_independent_implementation() {
    let Some(python) = python() else {
        println!(
            "skipped: no Python with numpy and Pillow (./setup.sh installs python3-numpy and \
             python3-pil; RAYTREE_PYTHON names another interpreter)"
        );
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    check(&python, &generated_model(dir.path()));
    for model in [
        "gltf/DamagedHelmet/glTF/DamagedHelmet.gltf",
        "gltf/MultiUVTest/glTF/MultiUVTest.gltf",
        "gltf/TextureCoordinateTest/glTF/TextureCoordinateTest.gltf",
        "gltf/UnlitTest/glTF/UnlitTest.gltf",
        "gltf/AttenuationTest/glTF/AttenuationTest.gltf",
        "gltf/LightsPunctualLamp/glTF/LightsPunctualLamp.gltf",
        "glass-bunny/glass-bunny.glb",
    ] {
        check(&python, &common::scene_path(model));
    }
}

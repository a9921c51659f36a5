//! glTF materials evaluated per hit (DESIGN §8): metallic-roughness, occlusion and transmission
//! textures, emission that shades, and materials per placement of a shared mesh. Each case is a
//! tiny generated glTF with a known answer, or a real Khronos model.

mod common;

use std::path::{Path, PathBuf};

use base64::Engine;
use common::{accel, settings};
use glam::Vec3;
use raytree::render::{
    explain, render, Attenuation, CameraProjection, RenderCamera, RenderLight, TraceSettings,
};
use raytree::scene::Scene;
use serde_json::{json, Value};

fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

fn png(width: u32, height: u32, rgba: &[u8]) -> Vec<u8> {
    let img = image::RgbaImage::from_raw(width, height, rgba.to_vec()).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// A glTF of the unit quad [0,1]² in z = 0 facing +Z, with UVs (u = x, v = 1 − y: glTF's v
/// runs down the image), one material `material` and the images `images` (PNG bytes), each
/// its own texture, as a file in `dir`.
fn textured_quad(dir: &Path, material: Value, images: &[Vec<u8>]) -> PathBuf {
    quad_with(dir, material, images, None)
}

/// [`textured_quad`] with, optionally, a `TANGENT` attribute of this value at every vertex.
fn quad_with(
    dir: &Path,
    material: Value,
    images: &[Vec<u8>],
    tangent: Option<[f32; 4]>,
) -> PathBuf {
    let mut bin = Vec::new();
    for v in [0f32, 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0f32, 1., 1., 1., 1., 0., 0., 0.] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(&[0, 0]); // 4-byte alignment for the tangents
    for _ in 0..4 {
        for v in tangent.unwrap_or([0.0; 4]) {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut attributes = json!({"POSITION": 0, "TEXCOORD_0": 1});
    if tangent.is_some() {
        attributes["TANGENT"] = json!(3);
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len(), "uri": data_uri("application/octet-stream", &bin)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12},
            {"buffer": 0, "byteOffset": 92, "byteLength": 64}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC4"}
        ],
        "meshes": [{"primitives": [{"attributes": attributes, "indices": 2, "material": 0}]}],
        "materials": [material],
        "images": images.iter().map(|b| json!({"uri": data_uri("image/png", b)})).collect::<Vec<_>>(),
        "textures": (0..images.len()).map(|i| json!({"source": i})).collect::<Vec<_>>(),
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = dir.join("quad.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// A camera 2 units in front of the quad's centre, looking at it; the quad fills the middle of
/// a 40×40 image.
fn quad_camera() -> RenderCamera {
    RenderCamera::look_at(
        Vec3::new(0.5, 0.5, 2.0),
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.3 },
    )
    .unwrap()
}

/// A white directional light shining straight down the −Z axis onto the quad (N·L = 1).
fn head_on_light() -> RenderLight {
    RenderLight {
        name: "head-on".into(),
        source: raytree::render::lights::LightSource::CommandLine,
        position: None,
        direction: Vec3::NEG_Z,
        intensity: Vec3::ONE,
        attenuation: Attenuation::NONE,
        range: None,
        cone: None,
    }
}

const SIZE: u32 = 40;

/// The pixel over the quad point (x, y) ∈ [0, 1]² (the quad spans pixels ~6…33).
fn pixel_over(x: f32, y: f32) -> (u32, u32) {
    let span = 1.0 / (2.0 * 2.0 * 0.3); // quad width in image widths
    let px = (0.5 + (x - 0.5) * span) * SIZE as f32;
    let py = (0.5 - (y - 0.5) * span) * SIZE as f32;
    (px as u32, py as u32)
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

#[test]
fn a_metallic_texture_half_0_half_1_makes_half_the_quad_metal() {
    let dir = tempfile::tempdir().unwrap();
    // 8×1 metallic-roughness texture: the left four texels B = 0 (dielectric), the right four
    // B = 255 (metal); G = 255 (roughness 1: no mirror reflection). Bilinear filtering blends
    // only between neighbouring texels, so away from the middle (and the wrap-around edge) each
    // half is exact.
    let mr: Vec<u8> = (0..8)
        .flat_map(|i| [0, 255, if i < 4 { 0 } else { 255 }, 255])
        .collect();
    let mr = png(8, 1, &mr);
    let material = json!({"pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.6, 0.4, 1.0], "metallicFactor": 1.0, "roughnessFactor": 1.0,
        "metallicRoughnessTexture": {"index": 0}}});
    let scene = Scene::load(&textured_quad(dir.path(), material, &[mr])).unwrap();
    // Only what the scene calls for: no normal map, no tangents.
    assert!(scene.meshes[0].primitives[0].tangents.is_empty());
    let trace = TraceSettings::default();
    let (film, _) = render(
        &scene,
        &accel(&scene),
        &quad_camera(),
        &[head_on_light()],
        &settings(SIZE, SIZE, trace),
    )
    .unwrap();
    let albedo = |x: f32, y: f32| {
        let (px, py) = pixel_over(x, y);
        Vec3::from_array(film.pixel(px, py).albedo)
    };
    // The albedo AOV is base × (1 − metallic) × (1 − transmission), per texel.
    let base = Vec3::new(0.8, 0.6, 0.4);
    for y in [0.2, 0.5, 0.8] {
        assert!(close(albedo(0.15, y), base, 1e-5), "{}", albedo(0.15, y));
        assert!(
            close(albedo(0.85, y), Vec3::ZERO, 1e-5),
            "{}",
            albedo(0.85, y)
        );
    }
    // Before per-texel evaluation the factor (metallic 1) made all of it a black metal.
    let (px, py) = pixel_over(0.15, 0.5);
    let c = Vec3::from_array(film.pixel(px, py).color);
    assert!(c.min_element() > 0.3, "the dielectric half is lit: {c}");
}

#[test]
fn emission_is_added_to_a_shaded_surface_and_a_pure_emitter_is_a_light_source() {
    // Kd 0.5, Ke 0.25 lit head-on by a white light (N·L = 1), no ambient: I = 0.25 + 0.5.
    let glow = raytree::scene::Material {
        name: "glow".into(),
        ambient: Vec3::ZERO,
        diffuse: Vec3::splat(0.5),
        specular: Vec3::ZERO,
        emission: Vec3::splat(0.25),
        illum: Some(1),
        ..Default::default()
    };
    let lamp = raytree::scene::Material {
        name: "lamp".into(),
        diffuse: Vec3::ZERO,
        specular: Vec3::ZERO,
        emission: Vec3::splat(0.25),
        illum: Some(1),
        ..Default::default()
    };
    for (material, want, terminal) in [(glow, 0.75, "surface"), (lamp, 0.25, "light source")] {
        let scene = common::material_scene(vec![(
            common::quad(
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ),
            material,
        )]);
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            ..Default::default()
        };
        let s = settings(SIZE, SIZE, trace);
        let a = accel(&scene);
        let (film, _) = render(&scene, &a, &quad_camera(), &[head_on_light()], &s).unwrap();
        let (px, py) = pixel_over(0.5, 0.5);
        let c = Vec3::from_array(film.pixel(px, py).color);
        assert!(close(c, Vec3::splat(want), 1e-5), "{terminal}: {c}");
        let (nodes, _, _) =
            explain(&scene, &a, &quad_camera(), &[head_on_light()], &s, px, py).unwrap();
        assert_eq!(nodes[0].terminal, terminal);
        assert!(close(nodes[0].emission, Vec3::splat(0.25), 1e-6));
    }
}

#[test]
fn occlusion_scales_the_ambient_term_only() {
    let dir = tempfile::tempdir().unwrap();
    // Occlusion R = 64 with strength 0.5: ao = 1 + 0.5·(64/255 − 1).
    let occlusion = png(1, 1, &[64, 255, 255, 255]);
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "occlusionTexture": {"index": 0, "strength": 0.5}});
    let scene = Scene::load(&textured_quad(dir.path(), material, &[occlusion])).unwrap();
    let ao = 1.0 + 0.5 * (64.0 / 255.0 - 1.0);
    let ia = 0.2;
    for (lights, want) in [
        (vec![], 0.5 * ia * ao),
        // kd = 0.5, N·L = 1: the diffuse term is not occluded.
        (vec![head_on_light()], 0.5 * ia * ao + 0.5),
    ] {
        let trace = TraceSettings {
            ambient: Vec3::splat(ia),
            ..Default::default()
        };
        let (film, _) = render(
            &scene,
            &accel(&scene),
            &quad_camera(),
            &lights,
            &settings(SIZE, SIZE, trace),
        )
        .unwrap();
        let (px, py) = pixel_over(0.5, 0.5);
        let c = Vec3::from_array(film.pixel(px, py).color);
        // A dielectric (F0 = 0.04) also has a highlight towards a head-on light: ks (V·R)^ns
        // with roughness 1 (ns = 1) adds 0.04·(V·R); V·R ≤ 1.
        let slack = if lights.is_empty() { 1e-5 } else { 0.041 };
        assert!(
            c.x >= want - 1e-5 && c.x <= want + slack,
            "{} lights: {c}, want {want}",
            lights.len()
        );
    }
}

#[test]
fn a_transmission_texture_scales_kt_per_texel() {
    let dir = tempfile::tempdir().unwrap();
    let transmission = png(1, 1, &[128, 0, 0, 255]);
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "extensions": {"KHR_materials_transmission": {
            "transmissionFactor": 1.0, "transmissionTexture": {"index": 0}}}});
    let scene = Scene::load(&textured_quad(dir.path(), material, &[transmission])).unwrap();
    let trace = TraceSettings {
        cutoff: 0.0,
        ..Default::default()
    };
    let s = settings(SIZE, SIZE, trace);
    let a = accel(&scene);
    let (px, py) = pixel_over(0.5, 0.5);
    let (nodes, _, plan) = explain(&scene, &a, &quad_camera(), &[], &s, px, py).unwrap();
    assert!(plan.refraction, "{plan:?}");
    let through = nodes
        .iter()
        .find(|n| n.kind == raytree::render::whitted::RayKind::Refraction)
        .expect("a refraction child");
    // kt = base · transmission · (1 − metallic), transmission = 1 × 128/255.
    let want = 128.0 / 255.0;
    assert!(
        close(through.edge_coefficient, Vec3::splat(want), 1e-5),
        "{}",
        through.edge_coefficient
    );
}

#[test]
fn meshes_differing_only_in_material_share_their_geometry() {
    // MetalRoughSpheresNoTextures: 98 glTF meshes read the same sphere accessors, each with its
    // own material. Each used to be decoded again, until the hostile-input budget refused the
    // file; now they are one mesh placed 98 times with its materials.
    let path = common::scene_path(
        "gltf/MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf",
    );
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.materials.len(), 98);
    assert!(scene.meshes.len() <= 5, "{} meshes", scene.meshes.len());
    assert_eq!(scene.instances.len(), 102);
    let prepared = raytree::render::surface::PreparedScene::new(&scene);
    // The 98 sphere materials, and the default one of the labels.
    assert_eq!(prepared.used_materials().len(), 99);
    let cam =
        RenderCamera::resolve(&scene.cameras, &scene.bounds(), 1.0, &Default::default()).unwrap();
    let (film, stats) = render(
        &scene,
        &accel(&scene),
        &cam,
        &[head_on_light()],
        &settings(160, 160, TraceSettings::default()),
    )
    .unwrap();
    let mut ids = film.material_id();
    ids.sort_unstable();
    ids.dedup();
    // Nearly every sphere is seen, each with its own material (0 = background).
    assert!(ids.len() > 90, "{} materials seen", ids.len());
    assert!(stats.rays.reflection > 0, "the smooth metals reflect");
}

#[test]
fn a_normal_map_tilts_the_normal_by_its_texel_in_the_tangent_frame() {
    // A uniform normal map whose texel is the tangent-space normal (sin θ, 0, cos θ) or
    // (0, sin θ, cos θ), θ = 30°: on the quad (u along +x, the image's up along +y, N = +z)
    // the N AOV must be that normal in world space, whether the tangents come from the file
    // (TANGENT (1, 0, 0, 1)) or from MikkTSpace. glTF's +Y (green) is up the image.
    let theta = 30f32.to_radians();
    let encode = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
    let decode = |b: u8| 2.0 * b as f32 / 255.0 - 1.0;
    for (axis, world) in [(0usize, Vec3::X), (1, Vec3::Y)] {
        let mut n = [0.0f32; 3];
        n[axis] = theta.sin();
        n[2] = theta.cos();
        let texel = [encode(n[0]), encode(n[1]), encode(n[2]), 255];
        let want = Vec3::new(decode(texel[0]), decode(texel[1]), decode(texel[2])).normalize();
        assert!(want.dot(world) > 0.45, "the texel tilts towards {world}");
        for tangent in [Some([1.0, 0.0, 0.0, 1.0]), None] {
            let dir = tempfile::tempdir().unwrap();
            let material = json!({
                "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0],
                                         "metallicFactor": 0.0, "roughnessFactor": 1.0},
                "normalTexture": {"index": 0, "scale": 1.0}});
            let path = quad_with(dir.path(), material, &[png(1, 1, &texel)], tangent);
            let scene = Scene::load(&path).unwrap();
            let prim = &scene.meshes[0].primitives[0];
            assert_eq!(
                prim.tangents.len(),
                prim.positions.len(),
                "tangents {tangent:?}"
            );
            let (film, _) = render(
                &scene,
                &accel(&scene),
                &quad_camera(),
                &[head_on_light()],
                &settings(SIZE, SIZE, TraceSettings::default()),
            )
            .unwrap();
            for (x, y) in [(0.3, 0.3), (0.7, 0.6)] {
                let (px, py) = pixel_over(x, y);
                let got = Vec3::from_array(film.pixel(px, py).normal);
                assert!(
                    close(got, want, 1e-4),
                    "axis {axis}, tangents {tangent:?}: N {got}, want {want}"
                );
            }
        }
    }
}

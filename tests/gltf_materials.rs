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
    quad_with_colors(dir, material, images, tangent, None)
}

/// [`quad_with`] with, optionally, a `COLOR_0` (float RGBA) per vertex: corners (0,0), (1,0),
/// (1,1), (0,1).
fn quad_with_colors(
    dir: &Path,
    material: Value,
    images: &[Vec<u8>],
    tangent: Option<[f32; 4]>,
    colors: Option<[[f32; 4]; 4]>,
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
    // 92 bytes so far: the tangents' view starts 4-byte aligned.
    assert_eq!(bin.len(), 92);
    for _ in 0..4 {
        for v in tangent.unwrap_or([0.0; 4]) {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    for c in colors.unwrap_or([[0.0; 4]; 4]) {
        for v in c {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut attributes = json!({"POSITION": 0, "TEXCOORD_0": 1});
    if tangent.is_some() {
        attributes["TANGENT"] = json!(3);
    }
    if colors.is_some() {
        attributes["COLOR_0"] = json!(4);
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len(), "uri": data_uri("application/octet-stream", &bin)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12},
            {"buffer": 0, "byteOffset": 92, "byteLength": 64},
            {"buffer": 0, "byteOffset": 156, "byteLength": 64}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5126, "count": 4, "type": "VEC4"}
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

/// The settings these tests render with: the seed's Phong formula with the glTF material
/// mapped onto its coefficients (`--shading phong`), whose mapping they check term by term.
/// The glTF BRDF has its own checks (tests/gltf_brdf.rs).
fn phong() -> TraceSettings {
    TraceSettings {
        shading: raytree::render::Shading::Phong,
        ..Default::default()
    }
}

/// `scene` seen by the quad camera, lit by the head-on light, default settings.
fn quad_render(scene: &Scene) -> (raytree::film::Film, raytree::render::RenderStats) {
    render(
        scene,
        &accel(scene),
        &quad_camera(),
        &[head_on_light()],
        &settings(SIZE, SIZE, phong()),
    )
    .unwrap()
}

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
    let trace = phong();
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
            ..phong()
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
            ..phong()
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

/// A uniform white environment of radiance 1.
fn white_sky() -> raytree::scene::environment::Environment {
    raytree::scene::environment::Environment {
        name: "white".into(),
        width: 8,
        height: 4,
        texels: vec![Vec3::ONE; 32],
        rotation: 0.0,
        intensity: 1.0,
    }
}

/// The environment's light is not dimmed by the occlusion map: each sky direction's shadow ray
/// already finds what occludes it (Cycles, through Blender's importer, ignores the map too). The
/// same quad with and without the map, under a uniform white sky, shades the same.
#[test]
fn an_occlusion_map_does_not_dim_the_environments_light() {
    let dir = tempfile::tempdir().unwrap();
    let occlusion = png(1, 1, &[64, 255, 255, 255]);
    let pbr = json!({"baseColorFactor": [0.5, 0.5, 0.5, 1.0],
                     "metallicFactor": 0.0, "roughnessFactor": 1.0});
    let lit = |material: Value, images: &[Vec<u8>], name: &str| {
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).unwrap();
        let mut scene = Scene::load(&textured_quad(&sub, material, images)).unwrap();
        scene.environment = Some(white_sky());
        let (film, _) = render(
            &scene,
            &accel(&scene),
            &quad_camera(),
            &[],
            &settings(SIZE, SIZE, TraceSettings::default()),
        )
        .unwrap();
        let (px, py) = pixel_over(0.5, 0.5);
        Vec3::from_array(film.pixel(px, py).color)
    };
    let bare = lit(json!({"pbrMetallicRoughness": pbr}), &[], "bare");
    let baked = lit(
        json!({"pbrMetallicRoughness": pbr, "occlusionTexture": {"index": 0}}),
        &[occlusion],
        "baked",
    );
    // A half-grey Lambert quad under a white sky shows about 0.5 (plus its Fresnel).
    assert!(bare.x > 0.4 && bare.x < 0.7, "{bare}");
    assert!(
        close(bare, baked, 1e-6),
        "without the map {bare}, with it {baked}"
    );
}

/// A normal map's bevel tilted away from a view at 45°: the bent normal's mirror direction
/// would leave through the surface, and the smooth metal's reflection child was dropped (the
/// DamagedHelmet's bevels rendered black where Cycles shows them catching the light). As in
/// Cycles, the specular lobes then shade with the normal turned just far enough towards the
/// geometric one to keep the mirror direction above the surface: under a white sky a white
/// mirror shows white.
#[test]
fn a_mirror_whose_normal_map_tilts_from_the_view_still_reflects_the_sky() {
    let dir = tempfile::tempdir().unwrap();
    // Tangent-space normal tilted 30° towards −u (away from a camera on the +x side).
    let (sin, cos) = 30f32.to_radians().sin_cos();
    let texel = [-sin, 0.0, cos].map(|c| ((c + 1.0) * 0.5 * 255.0).round() as u8);
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                 "metallicFactor": 1.0, "roughnessFactor": 0.0},
        "normalTexture": {"index": 0}});
    let image = png(1, 1, &[texel[0], texel[1], texel[2], 255]);
    let path = quad_with(dir.path(), material, &[image], Some([1.0, 0.0, 0.0, 1.0]));
    let mut scene = Scene::load(&path).unwrap();
    scene.environment = Some(white_sky());
    let camera = RenderCamera::look_at(
        Vec3::new(2.5, 0.5, 2.0),
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.1 },
    )
    .unwrap();
    let (film, _) = render(
        &scene,
        &accel(&scene),
        &camera,
        &[],
        &settings(SIZE, SIZE, TraceSettings::default()),
    )
    .unwrap();
    let centre = Vec3::from_array(film.pixel(SIZE / 2, SIZE / 2).color);
    assert!(
        close(centre, Vec3::ONE, 0.02),
        "the mirror shows {centre}, not the white sky"
    );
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
    let through = centre_node(&scene, raytree::render::whitted::RayKind::Refraction);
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
        &settings(160, 160, phong()),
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
            // The file's tangents are read as given (a misaligned view once made them
            // garbage, silently replaced by MikkTSpace's).
            assert!(scene.warnings.messages.is_empty(), "{:?}", scene.warnings);
            let prim = &scene.meshes[0].primitives[0];
            assert_eq!(
                prim.tangents.len(),
                prim.positions.len(),
                "tangents {tangent:?}"
            );
            let (film, _) = quad_render(&scene);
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

/// The albedo AOV at the quad's centre of the quad glTF `material` (textures `images`).
fn centre_albedo(scene: &Scene) -> Vec3 {
    let (film, _) = quad_render(scene);
    let (px, py) = pixel_over(0.5, 0.5);
    Vec3::from_array(film.pixel(px, py).albedo)
}

/// The first node of `kind` in the tree of the pixel over the quad's centre, without lights
/// and with the cut-off at 0 (every child is traced).
fn centre_node(
    scene: &Scene,
    kind: raytree::render::whitted::RayKind,
) -> raytree::render::NodeRecord {
    let trace = TraceSettings {
        cutoff: 0.0,
        ..phong()
    };
    let s = settings(SIZE, SIZE, trace);
    let (px, py) = pixel_over(0.5, 0.5);
    let (nodes, _, _) = explain(scene, &accel(scene), &quad_camera(), &[], &s, px, py).unwrap();
    nodes
        .into_iter()
        .find(|n| n.kind == kind)
        .unwrap_or_else(|| panic!("no {kind:?} node"))
}

#[test]
fn an_unlit_material_shows_its_colour_whatever_the_lights() {
    // KHR_materials_unlit: base colour × texture (sRGB 128 → 0.2158605) and nothing else, as
    // MTL illum 0. No shadow rays, no reflection, the same with and without lights.
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 1.0, 0.25, 1.0],
                                 "metallicFactor": 1.0, "roughnessFactor": 0.0,
                                 "baseColorTexture": {"index": 0}},
        "emissiveFactor": [1.0, 1.0, 1.0],
        "extensions": {"KHR_materials_unlit": {}}});
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[128, 128, 128, 255])]);
    let scene = Scene::load(&path).unwrap();
    let tex = 0.215_860_5;
    let want = Vec3::new(0.5, 1.0, 0.25) * tex;
    for lights in [vec![], vec![head_on_light()]] {
        let (film, stats) = render(
            &scene,
            &accel(&scene),
            &quad_camera(),
            &lights,
            &settings(SIZE, SIZE, phong()),
        )
        .unwrap();
        let (px, py) = pixel_over(0.5, 0.5);
        let c = Vec3::from_array(film.pixel(px, py).color);
        assert!(
            close(c, want, 1e-5),
            "{} lights: {c}, want {want}",
            lights.len()
        );
        assert_eq!(
            stats.rays.shadow + stats.rays.reflection,
            0,
            "{:?}",
            stats.rays
        );
    }
}

#[test]
fn specular_glossiness_maps_onto_kd_ks_and_ns() {
    // KHR_materials_pbrSpecularGlossiness: kd = diffuse·(1 − max(specular)), ks = specular,
    // roughness = 1 − glossiness × texture alpha (linear), specular × texture RGB (sRGB).
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0]},
        "extensions": {"KHR_materials_pbrSpecularGlossiness": {
            "diffuseFactor": [0.8, 0.4, 0.2, 1.0],
            "specularFactor": [0.2, 0.1, 0.1],
            "glossinessFactor": 1.0,
            "specularGlossinessTexture": {"index": 0}}}});
    // Specular texel sRGB 255 (1.0), gloss alpha 128/255.
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[255, 255, 255, 128])]);
    let scene = Scene::load(&path).unwrap();
    assert!(scene.materials[0]
        .pbr
        .as_ref()
        .unwrap()
        .specular_glossiness
        .is_some());
    let albedo = centre_albedo(&scene);
    let want = Vec3::new(0.8, 0.4, 0.2) * (1.0 - 0.2);
    assert!(close(albedo, want, 1e-5), "albedo {albedo}, want {want}");
    // The mirror child: kr = ks·gloss² with gloss = 128/255.
    let mirror = centre_node(&scene, raytree::render::whitted::RayKind::Reflection);
    let gloss = 128.0f32 / 255.0;
    let want_kr = Vec3::new(0.2, 0.1, 0.1) * gloss * gloss;
    assert!(
        close(mirror.edge_coefficient, want_kr, 1e-5),
        "kr {}, want {want_kr}",
        mirror.edge_coefficient
    );
}

#[test]
fn a_clear_coat_adds_its_own_reflection_and_takes_from_what_lies_beneath() {
    // A rough dielectric (no mirror reflection of its own) under a coat of 0.5 with coat
    // roughness 0.2: kr = 0.5·0.04·(1 − 0.2)², kd = base·(1 − 0.5·0.04).
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.3, 0.1, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "extensions": {"KHR_materials_clearcoat": {
            "clearcoatFactor": 0.5, "clearcoatRoughnessFactor": 0.2}}});
    let path = textured_quad(dir.path(), material, &[]);
    let scene = Scene::load(&path).unwrap();
    let albedo = centre_albedo(&scene);
    let want = Vec3::new(0.6, 0.3, 0.1) * (1.0 - 0.5 * 0.04);
    assert!(close(albedo, want, 1e-5), "albedo {albedo}, want {want}");
    // The coat reflects (the reflection child exists at all).
    let mirror = centre_node(&scene, raytree::render::whitted::RayKind::Reflection);
    let want_kr = 0.5 * 0.04 * 0.8 * 0.8;
    assert!(
        close(mirror.edge_coefficient, Vec3::splat(want_kr), 1e-6),
        "kr {}, want {want_kr}",
        mirror.edge_coefficient
    );
    // Without the coat the same material spawns no reflection rays at all.
    let bare = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.3, 0.1, 1.0],
                                               "metallicFactor": 0.0, "roughnessFactor": 1.0}});
    let bare = Scene::load(&textured_quad(dir.path(), bare, &[])).unwrap();
    let (_, stats) = quad_render(&bare);
    assert_eq!(stats.rays.reflection, 0);
}

/// `KHR_materials_sheen` is read (colour and roughness factors, both textures) and shaded:
/// the material lists it as used, not ignored, and the plan names the sheen lobe.
#[test]
fn a_sheen_is_read_with_its_textures_and_shaded() {
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.3, 0.1, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "extensions": {"KHR_materials_sheen": {
            "sheenColorFactor": [0.9, 0.8, 0.7], "sheenRoughnessFactor": 0.4,
            "sheenColorTexture": {"index": 0}, "sheenRoughnessTexture": {"index": 0}}}});
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[255, 255, 255, 128])]);
    let scene = Scene::load(&path).unwrap();
    let p = scene.materials[0].pbr.as_ref().unwrap();
    let sheen = p.sheen.expect("the sheen");
    assert_eq!(sheen.color, Vec3::new(0.9, 0.8, 0.7));
    assert_eq!(sheen.roughness, 0.4);
    assert!(sheen.color_texture.is_some() && sheen.roughness_texture.is_some());
    assert!(p.extensions.iter().any(|e| e == "KHR_materials_sheen"));
    assert!(
        p.ignored.iter().all(|i| !i.contains("sheen")),
        "{:?}",
        p.ignored
    );
    assert!(scene.warnings.messages.iter().all(|m| !m.contains("sheen")));
    let out = common::raytree(&["info", path.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    let lobes = info["plan"]["lobes"].as_array().unwrap();
    assert!(lobes.iter().any(|l| l == "sheen"), "{lobes:?}");
}

/// `KHR_materials_iridescence` is read with the specification's defaults (film index 1.3,
/// thickness 100–400 nm) and both textures, and the plan names the thin-film lobe.
#[test]
fn an_iridescent_film_is_read_with_its_defaults_and_textures() {
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.3},
        "extensions": {"KHR_materials_iridescence": {
            "iridescenceFactor": 0.8, "iridescenceTexture": {"index": 0},
            "iridescenceThicknessTexture": {"index": 0}}}});
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[255, 128, 0, 255])]);
    let scene = Scene::load(&path).unwrap();
    let p = scene.materials[0].pbr.as_ref().unwrap();
    let film = p.iridescence.expect("the film");
    assert_eq!(
        (
            film.factor,
            film.ior,
            film.thickness_min,
            film.thickness_max
        ),
        (0.8, 1.3, 100.0, 400.0)
    );
    assert!(film.texture.is_some() && film.thickness_texture.is_some());
    assert!(
        p.ignored.iter().all(|i| !i.contains("iridescence")),
        "{:?}",
        p.ignored
    );
    let out = common::raytree(&["info", path.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    let lobes = info["plan"]["lobes"].as_array().unwrap();
    assert!(lobes.iter().any(|l| l == "iridescence"), "{lobes:?}");
}

#[test]
fn vertex_colours_multiply_the_base_colour() {
    // COLOR_0 red at x = 0, blue at x = 1 (interpolated), times baseColorFactor: the albedo
    // AOV is base × colour at every hit, and a mesh without COLOR_0 is unchanged.
    let dir = tempfile::tempdir().unwrap();
    let material = json!({"pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}});
    let (red, blue) = ([1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0]);
    let path = quad_with_colors(
        dir.path(),
        material,
        &[],
        None,
        Some([red, blue, blue, red]),
    );
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.meshes[0].primitives[0].colors.len(), 4);
    let (film, _) = quad_render(&scene);
    for x in [0.2f32, 0.5, 0.8] {
        let (px, py) = pixel_over(x, 0.5);
        let got = Vec3::from_array(film.pixel(px, py).albedo);
        // The pixel's centre is not exactly over x: compare with the colour its own blend
        // gives, red + blue = 0.8 at every point.
        assert!(
            (got.x + got.z - 0.8).abs() < 1e-5 && got.y == 0.0,
            "x {x}: {got}"
        );
        let want_blue = 0.8 * x;
        assert!((got.z - want_blue).abs() < 0.03, "x {x}: {got}");
    }
}

#[test]
fn a_volume_absorbs_along_the_refracted_segment_by_beer_lambert() {
    // KHR_materials_volume: a unit cube of clear glass (transmission 1, η 1.5) with
    // attenuationColor (0.5, 0.8, 1.0) at attenuationDistance 0.5: a refracted ray crossing d
    // keeps attenuationColor^(d / 0.5). Seen from the quad camera, the centre ray crosses
    // about 1 unit, i.e. (0.25, 0.64, 1.0).
    let glass = raytree::scene::Material {
        name: "absorbing glass".into(),
        pbr: Some(raytree::scene::PbrMaterial {
            base_color: glam::Vec4::ONE,
            metallic: 0.0,
            roughness: 0.0,
            transmission: 1.0,
            thickness: 1.0,
            attenuation_color: Vec3::new(0.5, 0.8, 1.0),
            attenuation_distance: Some(0.5),
            ..Default::default()
        }),
        ..Default::default()
    };
    let scene = common::material_scene(vec![(
        common::cuboid(Vec3::new(0.0, 0.0, -1.0), Vec3::new(1.0, 1.0, 0.0)),
        glass,
    )]);
    let trace = TraceSettings {
        cutoff: 0.0,
        ..phong()
    };
    let s = settings(SIZE, SIZE, trace);
    let (px, py) = pixel_over(0.5, 0.5);
    let (nodes, _, _) = explain(&scene, &accel(&scene), &quad_camera(), &[], &s, px, py).unwrap();
    let inside = nodes
        .iter()
        .find(|n| n.kind == raytree::render::whitted::RayKind::Refraction && n.depth == 1)
        .expect("the refracted ray inside the cube");
    let hit = inside.hit.as_ref().expect("it reaches the back face");
    let d = hit.distance * inside.direction.length();
    assert!((d - 1.0).abs() < 0.01, "crosses {d}");
    let want = Vec3::new(0.5f32.powf(d / 0.5), 0.8f32.powf(d / 0.5), 1.0);
    assert!(
        close(inside.medium_transmittance, want, 1e-5),
        "kept {}, want {want}",
        inside.medium_transmittance
    );
    // The camera ray, its reflection in air and the ray that leaves the cube lose nothing to
    // the medium.
    let outside = nodes.iter().filter(|n| {
        n.depth == 0
            || (n.depth == 1 && n.kind == raytree::render::whitted::RayKind::Reflection)
            || (n.depth == 2 && n.kind == raytree::render::whitted::RayKind::Refraction)
    });
    assert!(outside.clone().count() >= 3);
    for n in outside {
        assert_eq!(n.medium_transmittance, Vec3::ONE, "node {}", n.id);
    }
}

/// The quad glTF with `extensionsUsed` and `extensionsRequired` set.
fn quad_with_extensions(dir: &Path, used: &[&str], required: &[&str]) -> PathBuf {
    let material = json!({"pbrMetallicRoughness": {"metallicFactor": 0.0}});
    let path = textured_quad(dir, material, &[]);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    doc["extensionsUsed"] = json!(used);
    doc["extensionsRequired"] = json!(required);
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// A file that requires any of the Khronos material extensions loads without a warning that
/// raytree ignores it: each of them is shaded.
#[test]
fn every_required_khronos_material_extension_loads_without_being_ignored() {
    for ext in [
        "KHR_materials_anisotropy",
        "KHR_materials_clearcoat",
        "KHR_materials_diffuse_transmission",
        "KHR_materials_dispersion",
        "KHR_materials_iridescence",
        "KHR_materials_sheen",
        "KHR_materials_specular",
        "KHR_materials_transmission",
        "KHR_materials_volume",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = quad_with_extensions(dir.path(), &[ext], &[ext]);
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{ext}: {e}"));
        assert!(
            !scene
                .warnings
                .messages
                .iter()
                .any(|m| m.contains("ignores")),
            "{ext}: {:?}",
            scene.warnings.messages
        );
    }
}

#[test]
fn a_required_extension_raytree_cannot_honour_is_an_error_naming_it() {
    for ext in ["EXT_made_up_extension", "ADOBE_materials_thin_transparency"] {
        let dir = tempfile::tempdir().unwrap();
        let path = quad_with_extensions(dir.path(), &[ext], &[ext]);
        let err = Scene::load(&path).expect_err(ext).to_string();
        assert!(err.contains(ext) && err.contains("quad.gltf"), "{err}");
        let out = common::raytree(&[
            "render",
            path.to_str().unwrap(),
            "-o",
            dir.path().join("out.exr").to_str().unwrap(),
        ]);
        assert_eq!(
            out.status.code(),
            Some(3),
            "{ext}: {}",
            common::stderr(&out)
        );
        assert!(common::stderr(&out).contains(ext));
        assert!(
            !dir.path().join("out.exr").exists(),
            "no output for a refused file"
        );
    }
}

#[test]
fn an_extension_only_used_is_a_warning_and_supported_ones_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = quad_with_extensions(dir.path(), &["EXT_lights_image_based"], &[]);
    let scene = Scene::load(&path).unwrap();
    assert!(
        scene
            .warnings
            .messages
            .iter()
            .any(|m| m.contains("EXT_lights_image_based") && m.contains("ignores")),
        "{:?}",
        scene.warnings
    );
    // What raytree honours may be required.
    for ext in [
        "KHR_materials_unlit",
        "KHR_materials_pbrSpecularGlossiness",
        "KHR_texture_transform",
        "KHR_mesh_quantization",
    ] {
        let path = quad_with_extensions(dir.path(), &[ext], &[ext]);
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{ext}: {e}"));
        assert!(
            scene.warnings.messages.is_empty(),
            "{ext}: {:?}",
            scene.warnings
        );
    }
}

#[test]
fn ext_texture_webp_images_are_decoded_in_place_of_the_fallback() {
    // The texture's `source` is a red PNG (the fallback for viewers without WebP); its
    // EXT_texture_webp source a green WebP, which raytree decodes and uses.
    let dir = tempfile::tempdir().unwrap();
    let mut webp = std::io::Cursor::new(Vec::new());
    image::RgbaImage::from_raw(1, 1, vec![0, 255, 0, 255])
        .unwrap()
        .write_to(&mut webp, image::ImageFormat::WebP)
        .unwrap();
    let material = json!({"pbrMetallicRoughness": {
        "metallicFactor": 0.0, "roughnessFactor": 1.0, "baseColorTexture": {"index": 0}}});
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[255, 0, 0, 255])]);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    doc["images"]
        .as_array_mut()
        .unwrap()
        .push(json!({"uri": data_uri("image/webp", &webp.into_inner())}));
    doc["textures"][0]["extensions"] = json!({"EXT_texture_webp": {"source": 1}});
    doc["extensionsUsed"] = json!(["EXT_texture_webp"]);
    doc["extensionsRequired"] = json!(["EXT_texture_webp"]);
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let scene = Scene::load(&path).unwrap();
    assert!(scene.warnings.messages.is_empty(), "{:?}", scene.warnings);
    let albedo = centre_albedo(&scene);
    assert!(close(albedo, Vec3::new(0.0, 1.0, 0.0), 1e-5), "{albedo}");
}

/// `scene` rendered from its framing camera at `size`², default rig, default settings.
fn framed_render(scene: &Scene, size: u32) -> (raytree::film::Film, raytree::render::RenderStats) {
    let cam =
        RenderCamera::resolve(&scene.cameras, &scene.bounds(), 1.0, &Default::default()).unwrap();
    let bounds = scene.bounds();
    let lights = raytree::render::lights::build_lights(
        &scene.lights,
        &[],
        None,
        Attenuation::NONE,
        &cam,
        &bounds,
        true,
    );
    render(
        scene,
        &accel(scene),
        &cam,
        &lights,
        &settings(size, size, phong()),
    )
    .unwrap()
}

/// The colours of the pixels of a `size`² film that see the scene (material id ≠ 0).
fn hit_colours(film: &raytree::film::Film, size: u32) -> Vec<Vec3> {
    let ids = film.material_id();
    (0..size)
        .flat_map(|y| (0..size).map(move |x| (x, y)))
        .filter(|&(x, y)| ids[(y * size + x) as usize] != 0)
        .map(|(x, y)| Vec3::from_array(film.pixel(x, y).color))
        .collect()
}

#[test]
fn unlit_test_shows_its_two_base_colours_exactly() {
    // Khronos UnlitTest: an orange and a blue cube, KHR_materials_unlit. Every pixel that
    // sees one is its base colour, whatever the lights; no shadow rays are traced.
    let scene = Scene::load(&common::scene_path("gltf/UnlitTest/glTF/UnlitTest.gltf")).unwrap();
    let (film, stats) = framed_render(&scene, 96);
    assert_eq!(stats.rays.shadow, 0);
    let colours: Vec<Vec3> = scene
        .materials
        .iter()
        .map(|m| m.pbr.as_ref().unwrap().base_color.truncate())
        .collect();
    let mut seen = [0usize; 2];
    for y in 0..96 {
        for x in 0..96 {
            let id = film.material_id()[(y * 96 + x) as usize];
            if id == 0 {
                continue;
            }
            let c = Vec3::from_array(film.pixel(x, y).color);
            let want = colours[id as usize - 1];
            // One sample a pixel: each pixel is one hit's colour.
            assert!(close(c, want, 1e-6), "({x}, {y}): {c}, want {want}");
            seen[id as usize - 1] += 1;
        }
    }
    assert!(seen[0] > 100 && seen[1] > 100, "{seen:?}");
}

#[test]
fn clear_coat_test_coats_add_reflections_the_bare_materials_lack() {
    // Khronos ClearCoatTest: its sample materials have KHR_materials_clearcoat; their
    // coats add reflection rays a render without them does not trace.
    let path = common::scene_path("gltf/ClearCoatTest/glTF/ClearCoatTest.gltf");
    let scene = Scene::load(&path).unwrap();
    let coated = scene
        .materials
        .iter()
        .filter(|m| m.pbr.as_ref().is_some_and(|p| p.clearcoat.is_some()))
        .count();
    assert!(coated >= 5, "{coated} coated materials");
    let (_, with) = framed_render(&scene, 96);
    let mut bare = scene.clone();
    for m in &mut bare.materials {
        if let Some(p) = m.pbr.as_mut() {
            p.clearcoat = None;
        }
    }
    let (_, without) = framed_render(&bare, 96);
    assert!(
        with.rays.reflection > without.rays.reflection,
        "{} vs {}",
        with.rays.reflection,
        without.rays.reflection
    );
}

#[test]
fn attenuation_test_absorbs_inside_its_blue_glass() {
    // Khronos AttenuationTest: tinted glass cubes (attenuationColor (0.1, 0.5, 0.9)). Light
    // crossing them loses red far more than blue; without absorption the glass is clear.
    let path = common::scene_path("gltf/AttenuationTest/glTF/AttenuationTest.gltf");
    let scene = Scene::load(&path).unwrap();
    let (film, stats) = framed_render(&scene, 96);
    assert!(stats.rays.refraction > 0);
    let mut clear = scene.clone();
    for m in &mut clear.materials {
        if let Some(p) = m.pbr.as_mut() {
            p.attenuation_distance = None;
        }
    }
    let (clear_film, _) = framed_render(&clear, 96);
    let sum = |f: &raytree::film::Film| {
        (0..96)
            .flat_map(|y| (0..96).map(move |x| (x, y)))
            .map(|(x, y)| Vec3::from_array(f.pixel(x, y).color))
            .sum::<Vec3>()
    };
    let (absorbed, clear_sum) = (sum(&film), sum(&clear_film));
    let kept = absorbed / clear_sum;
    assert!(kept.x < 0.97 && kept.x < kept.z, "kept {kept}");
    // The thickness texture is read and listed as not needed by a ray tracer.
    let textured = scene
        .materials
        .iter()
        .find(|m| m.name == "R3_ThicknessTex_Mat")
        .unwrap();
    assert!(textured.texture_slots().contains(&"thicknessTexture"));
    assert!(textured
        .pbr
        .as_ref()
        .unwrap()
        .ignored
        .iter()
        .any(|i| i.contains("thickness")));
}

#[test]
fn a_rotated_normal_texture_turns_file_and_generated_tangents_alike() {
    // KHR_texture_transform rotation π/2 on the normal texture: u' = v, so the texture's +x
    // runs along +v, down the image: world −y on the quad. A texel tilted towards tangent-space
    // +x must tilt N towards −y, whether the file gives TANGENT (1, 0, 0, 1) (the
    // untransformed frame: once left unturned) or MikkTSpace makes them.
    let theta = 30f32.to_radians();
    let encode = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
    let texel = [encode(theta.sin()), encode(0.0), encode(theta.cos()), 255];
    let want = Vec3::new(0.0, -theta.sin(), theta.cos());
    for tangent in [Some([1.0, 0.0, 0.0, 1.0]), None] {
        let dir = tempfile::tempdir().unwrap();
        let material = json!({
            "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 1.0},
            "normalTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
                "rotation": std::f32::consts::FRAC_PI_2}}}});
        let path = quad_with(dir.path(), material, &[png(1, 1, &texel)], tangent);
        let scene = Scene::load(&path).unwrap();
        let (film, _) = quad_render(&scene);
        let (px, py) = pixel_over(0.4, 0.6);
        let got = Vec3::from_array(film.pixel(px, py).normal);
        assert!(
            close(got, want, 0.01),
            "tangents {tangent:?}: N {got}, want {want}"
        );
    }
}

#[test]
fn lights_punctual_lamp_is_lit_by_its_own_lights_not_a_black_silhouette() {
    // Khronos LightsPunctualLamp: a brass lamp, a glowing bulb with its point lights, a
    // transmitting shade. It once rendered as a black silhouette: an emissive material was a
    // pure light source, the metallic-roughness texture was ignored, and a metal had nothing
    // but black to reflect.
    // Measured at 96×96 with the file's lights: before, 0.2 % of the lamp's pixels were above
    // 0.002 (mean colour 0.002); now 91 % (mean 0.39, 0.20, 0.09).
    let path = common::scene_path("gltf/LightsPunctualLamp/glTF/LightsPunctualLamp.gltf");
    let scene = Scene::load(&path).unwrap();
    assert!(scene.lights.len() >= 2, "{} lights", scene.lights.len());
    let (film, stats) = framed_render(&scene, 96);
    assert!(stats.rays.refraction > 0, "the shade transmits");
    let hit = hit_colours(&film, 96);
    assert!(hit.len() > 500, "{} pixels see the lamp", hit.len());
    let mean = hit.iter().sum::<Vec3>() / hit.len() as f32;
    assert!(mean.x > 0.2, "mean colour of the lamp {mean}");
    let lit = hit.iter().filter(|c| c.max_element() > 0.002).count();
    assert!(
        lit * 10 > hit.len() * 8,
        "{lit} of {} lamp pixels lit",
        hit.len()
    );
}

#[test]
fn damaged_helmet_is_shaded_not_black() {
    // Khronos DamagedHelmet: base colour, metallic-roughness, normal, occlusion and emissive
    // maps. Measured at 96×96 with the default rig: before per-texel materials 12 % of its
    // pixels were above 0.002 (an emissive material was a pure light source, metallic 1 from
    // the factor zeroed kd); now 95 %.
    let path = common::scene_path("gltf/DamagedHelmet/glTF/DamagedHelmet.gltf");
    let scene = Scene::load(&path).unwrap();
    let slots = scene.materials[0].texture_slots();
    for slot in [
        "baseColorTexture",
        "metallicRoughnessTexture",
        "normalTexture",
        "occlusionTexture",
        "emissiveTexture",
    ] {
        assert!(slots.contains(&slot), "{slot} in {slots:?}");
    }
    assert!(
        !scene.meshes[0].primitives[0].tangents.is_empty(),
        "MikkTSpace tangents"
    );
    let (film, _) = framed_render(&scene, 96);
    let hit = hit_colours(&film, 96);
    let lit = hit.iter().filter(|c| c.max_element() > 0.002).count();
    assert!(
        lit * 10 > hit.len() * 9,
        "{lit} of {} pixels lit",
        hit.len()
    );
}

#[test]
fn emissive_strength_scales_the_emission_of_shaded_surfaces() {
    // Khronos EmissiveStrengthTest: black dielectrics (kd 0 but a 4 % highlight and mirror,
    // so they are shaded surfaces, not pure light sources) emitting (0.1, 0.5, 0.9) × strength
    // 1, 2, 4, 8, 16.
    let path = common::scene_path("gltf/EmissiveStrengthTest/glTF/EmissiveStrengthTest.gltf");
    let scene = Scene::load(&path).unwrap();
    let mut seen = 0;
    for m in &scene.materials {
        let Some(strength) = m
            .name
            .strip_prefix("Emit")
            .and_then(|s| s.parse::<f32>().ok())
        else {
            continue;
        };
        let p = raytree::render::phong::from_material(m);
        let want = Vec3::new(0.1, 0.5, 0.9) * strength;
        assert!(
            close(p.c.emission, want, 1e-5),
            "{}: {}",
            m.name,
            p.c.emission
        );
        assert!(!p.c.light_only(), "{} is shaded as well", m.name);
        seen += 1;
    }
    assert_eq!(seen, 5);
}

#[test]
fn a_bent_normal_never_lets_in_light_from_below_the_surface() {
    // A normal map that tilts N 72° towards +x on a quad facing +z. A light from +x just
    // below the quad's plane faces the bent normal but not the surface: it must add nothing,
    // at every pixel (no speckles). A light from +x just above the plane lights every pixel of
    // the quad alike.
    let tilt = 72f32.to_radians();
    let encode = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
    let texel = [encode(tilt.sin()), encode(0.0), encode(tilt.cos()), 255];
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "normalTexture": {"index": 0}});
    let path = quad_with(dir.path(), material, &[png(1, 1, &texel)], None);
    let scene = Scene::load(&path).unwrap();
    let light = |elevation_deg: f32| {
        let e = elevation_deg.to_radians();
        RenderLight {
            // Shining along −x, tilted to come from above (+z) or below (−z) the plane.
            direction: Vec3::new(-e.cos(), 0.0, -e.sin()),
            ..head_on_light()
        }
    };
    let quad_pixels = |lights: &[RenderLight]| {
        let (film, _) = render(
            &scene,
            &accel(&scene),
            &quad_camera(),
            lights,
            &settings(SIZE, SIZE, phong()),
        )
        .unwrap();
        let mut out = Vec::new();
        for y in [0.2f32, 0.4, 0.6, 0.8] {
            for x in [0.2f32, 0.4, 0.6, 0.8] {
                let (px, py) = pixel_over(x, y);
                out.push(Vec3::from_array(film.pixel(px, py).color));
            }
        }
        out
    };
    let dark = quad_pixels(&[]);
    let below = quad_pixels(&[light(-5.0)]);
    assert_eq!(below, dark, "a light below the surface adds nothing");
    let above = quad_pixels(&[light(5.0)]);
    for (a, d) in above.iter().zip(&dark) {
        assert!(a.x > d.x + 0.3, "lit {a} vs unlit {d}");
    }
    let (lo, hi) = above
        .iter()
        .fold((f32::MAX, 0f32), |(lo, hi), c| (lo.min(c.x), hi.max(c.x)));
    assert!(hi - lo < 0.05 * hi, "uniformly lit: {lo} … {hi}");
}

#[test]
fn the_same_surface_in_specular_glossiness_and_metallic_roughness_shades_alike() {
    // Khronos SpecGlossVsMetalRough renders one bottle in each workflow; the specular-
    // glossiness one was 3× darker under the default rig: its ambient term took c_diff,
    // which is 0 for a metal, while metallic-roughness's takes the base colour. Here: a rough
    // gold metal in both (MR base c, metallic 1; SG diffuse 0, specular c, glossiness 0),
    // lit by ambient only, and a dielectric (MR base d, metallic 0; SG diffuse d/0.96,
    // specular 0.04).
    let gold = [0.9, 0.6, 0.2];
    let cases = [
        (
            json!({"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.6, 0.2, 1.0],
                   "metallicFactor": 1.0, "roughnessFactor": 1.0}}),
            json!({"extensions": {"KHR_materials_pbrSpecularGlossiness": {
                   "diffuseFactor": [0.0, 0.0, 0.0, 1.0], "specularFactor": gold,
                   "glossinessFactor": 0.0}}}),
            1e-6,
        ),
        (
            json!({"pbrMetallicRoughness": {"baseColorFactor": [0.48, 0.24, 0.12, 1.0],
                   "metallicFactor": 0.0, "roughnessFactor": 1.0}}),
            json!({"extensions": {"KHR_materials_pbrSpecularGlossiness": {
                   "diffuseFactor": [0.5, 0.25, 0.125, 1.0],
                   "specularFactor": [0.04, 0.04, 0.04], "glossinessFactor": 0.0}}}),
            // c_diff + 0.04 against the base colour: the 4 % the MR mapping leaves out.
            0.2 * 0.04 + 1e-6,
        ),
    ];
    let trace = TraceSettings {
        ambient: Vec3::splat(0.2),
        ..phong()
    };
    for (mr, sg, tol) in cases {
        let seen = |material: Value| {
            let dir = tempfile::tempdir().unwrap();
            let scene = Scene::load(&textured_quad(dir.path(), material, &[])).unwrap();
            let (film, _) = render(
                &scene,
                &accel(&scene),
                &quad_camera(),
                &[],
                &settings(SIZE, SIZE, trace),
            )
            .unwrap();
            let (px, py) = pixel_over(0.5, 0.5);
            Vec3::from_array(film.pixel(px, py).color)
        };
        let (a, b) = (seen(mr), seen(sg));
        assert!(a.max_element() > 0.02, "lit: {a}");
        assert!(
            close(a, b, tol),
            "metallic-roughness {a} vs specular-glossiness {b}"
        );
    }
}

#[test]
fn a_normal_map_on_a_mirrored_node_bends_towards_the_mirrored_tangent_frame() {
    // The quad placed by a node with scale (−1, 1, 1) (and moved back over [0, 1]²): u now
    // runs along world −x while the image's up stays +y. A texel tilted towards tangent-space
    // +x must tilt N towards −x, one tilted towards +y (green) towards +y — with the file's
    // TANGENT and with MikkTSpace's. (The bitangent N × T flips under a mirror; its handedness
    // once did not, inverting green on every mirrored node.)
    let theta = 30f32.to_radians();
    let encode = |v: f32| ((v * 0.5 + 0.5) * 255.0).round() as u8;
    for (axis, world) in [(0usize, Vec3::NEG_X), (1, Vec3::Y)] {
        let mut n = [0.0f32; 3];
        n[axis] = theta.sin();
        n[2] = theta.cos();
        let texel = [encode(n[0]), encode(n[1]), encode(n[2]), 255];
        for tangent in [Some([1.0, 0.0, 0.0, 1.0]), None] {
            let dir = tempfile::tempdir().unwrap();
            let material = json!({
                "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 1.0},
                "normalTexture": {"index": 0}});
            let path = quad_with(dir.path(), material, &[png(1, 1, &texel)], tangent);
            let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
            doc["nodes"][0] = json!({"mesh": 0, "scale": [-1.0, 1.0, 1.0],
                                     "translation": [1.0, 0.0, 0.0]});
            std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
            let scene = Scene::load(&path).unwrap();
            let (film, _) = quad_render(&scene);
            let (px, py) = pixel_over(0.5, 0.5);
            let got = Vec3::from_array(film.pixel(px, py).normal);
            assert!(
                got.dot(world) > 0.45 && got.z > 0.8,
                "axis {axis}, tangents {tangent:?}: N {got}, want towards {world}"
            );
        }
    }
}

/// `KHR_materials_specular`'s textures reach the glTF BRDF: specularTexture's A scales the
/// specular weight, specularColorTexture's RGB (sRGB) tints the dielectric's F0.
#[test]
fn specular_textures_scale_the_weight_and_tint_f0() {
    let dir = tempfile::tempdir().unwrap();
    // A = 64/255 for the weight; the colour texel sRGB (255, 128, 0).
    let weight = png(1, 1, &[255, 255, 255, 64]);
    let tint = png(1, 1, &[255, 128, 0, 255]);
    let material = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 0.5},
        "extensions": {"KHR_materials_specular": {
            "specularFactor": 0.5, "specularTexture": {"index": 0},
            "specularColorFactor": [1.0, 1.0, 1.0], "specularColorTexture": {"index": 1}}}});
    let path = textured_quad(dir.path(), material, &[weight, tint]);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    doc["extensionsUsed"] = json!(["KHR_materials_specular"]);
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let scene = Scene::load(&path).unwrap();
    assert!(
        scene.materials[0]
            .texture_slots()
            .contains(&"specularTexture"),
        "{:?}",
        scene.materials[0].texture_slots()
    );
    let s = settings(SIZE, SIZE, TraceSettings::default());
    let (px, py) = pixel_over(0.5, 0.5);
    let (nodes, _, _) = explain(&scene, &accel(&scene), &quad_camera(), &[], &s, px, py).unwrap();
    let l = nodes[0].lobes.expect("the glTF BRDF shades the quad");
    assert!(
        (l.specular_weight - 0.5 * 64.0 / 255.0).abs() < 1e-4,
        "{l:?}"
    );
    // F0 = 0.04 × (1, sRGB⁻¹(128/255), 0).
    assert!(
        (l.f0.x - 0.04).abs() < 1e-4 && (l.f0.y - 0.04 * 0.2158605).abs() < 1e-4,
        "{l:?}"
    );
    assert!(l.f0.z.abs() < 1e-6, "{l:?}");
}

/// `KHR_materials_anisotropy` (strength, rotation, direction texture) and the coat's
/// `clearcoatNormalTexture` (with its scale) are read, nothing of them is listed as ignored,
/// the mesh gets tangents (the file gives none) and the plan names the anisotropy lobe.
#[test]
fn anisotropy_and_the_coat_normal_are_read_and_get_tangents() {
    let dir = tempfile::tempdir().unwrap();
    let material = json!({
        "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.2},
        "extensions": {
            "KHR_materials_anisotropy": {
                "anisotropyStrength": 0.7, "anisotropyRotation": 0.25,
                "anisotropyTexture": {"index": 0}},
            "KHR_materials_clearcoat": {
                "clearcoatFactor": 1.0,
                "clearcoatNormalTexture": {"index": 0, "scale": 0.5}}}});
    let path = textured_quad(dir.path(), material, &[png(1, 1, &[255, 128, 255, 255])]);
    let scene = Scene::load(&path).unwrap();
    let p = scene.materials[0].pbr.as_ref().unwrap();
    let a = p.anisotropy.expect("the anisotropy");
    assert_eq!((a.strength, a.rotation), (0.7, 0.25));
    assert!(a.texture.is_some());
    let coat = p.clearcoat.expect("the coat");
    assert!(coat.normal_texture.is_some());
    assert_eq!(coat.normal_scale, 0.5);
    assert!(p.ignored.is_empty(), "{:?}", p.ignored);
    let prim = &scene.meshes[0].primitives[0];
    assert_eq!(prim.tangents.len(), prim.positions.len());
    let out = common::raytree(&["info", path.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    let lobes = info["plan"]["lobes"].as_array().unwrap();
    assert!(lobes.iter().any(|l| l == "anisotropy"), "{lobes:?}");
}

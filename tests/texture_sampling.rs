//! Texture sampling on loaded scenes, checked against expectations computed here independently:
//! the images decoded with the `image` crate, the sRGB transfer function and the
//! `KHR_texture_transform` matrices written out below from their specifications.

use std::fs;
use std::path::{Path, PathBuf};

use glam::{Vec2, Vec4};
use raytree::render::texture::{base_alpha, decode_srgb8, lookup, sample};
use raytree::scene::material::{TextureRef, TextureTransform, Wrap};
use raytree::scene::{LoadError, Scene};
use serde_json::json;

fn scene_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(rel)
}

/// IEC 61966-2-1 sRGB EOTF of an 8-bit code value.
fn srgb_to_linear(v: u8) -> f32 {
    let c = v as f64 / 255.0;
    let l = if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    };
    l as f32
}

/// Pixel (x, y) of a decoded image as linear RGB + linear alpha.
fn linear_pixel(img: &image::RgbaImage, x: u32, y: u32) -> Vec4 {
    let p = img.get_pixel(x, y).0;
    Vec4::new(
        srgb_to_linear(p[0]),
        srgb_to_linear(p[1]),
        srgb_to_linear(p[2]),
        p[3] as f32 / 255.0,
    )
}

fn texel_centre(img: &image::RgbaImage, x: u32, y: u32) -> Vec2 {
    Vec2::new(
        (x as f32 + 0.5) / img.width() as f32,
        (y as f32 + 0.5) / img.height() as f32,
    )
}

fn close(a: Vec4, b: Vec4) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// Texels spread over the image, corners included.
fn probe_texels(w: u32, h: u32) -> Vec<(u32, u32)> {
    let mut out = vec![(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)];
    for k in 1..8 {
        out.push((w * k / 8, h * (8 - k) / 9));
        out.push(((w * k * 5 / 8) % w, (h * k * 3 / 8) % h));
    }
    out
}

#[test]
fn decode_srgb8_is_the_srgb_formula() {
    for v in 0..=255u8 {
        assert!((decode_srgb8(v) - srgb_to_linear(v)).abs() < 1e-7, "{v}");
    }
}

#[test]
fn teapot_texture_samples_to_its_png_at_texel_centres() {
    let path = scene_path("obj/utah-teapot/teapot.obj");
    let scene = Scene::load(&path).unwrap();
    let png = image::open(scene_path("obj/utah-teapot/default.png"))
        .unwrap()
        .to_rgba8();
    let material = scene
        .materials
        .iter()
        .find(|m| m.name == "default")
        .expect("the teapot's material");
    let r = material.base_color_texture().expect("map_Kd default.png");
    assert_eq!(r, TextureRef::new(r.texture));
    assert_eq!(
        (r.wrap_s, r.wrap_t, r.tex_coord),
        (Wrap::Repeat, Wrap::Repeat, 0)
    );
    let tex = &scene.textures[r.texture];
    assert_eq!((tex.width, tex.height), png.dimensions());
    // The image uses more than one colour, so the probes do compare something.
    let distinct: std::collections::HashSet<_> = png.pixels().map(|p| p.0).collect();
    assert!(distinct.len() > 1);
    for (x, y) in probe_texels(png.width(), png.height()) {
        let want = linear_pixel(&png, x, y);
        let got = lookup(&scene.textures, &r, texel_centre(&png, x, y)).unwrap();
        assert!(close(got, want), "texel ({x}, {y}): {got} vs {want}");
        // One period further, repeating.
        let got = lookup(
            &scene.textures,
            &r,
            texel_centre(&png, x, y) + Vec2::new(1.0, -2.0),
        );
        assert!(close(got.unwrap(), want), "texel ({x}, {y}) repeated");
    }
    // OBJ materials are never cut out.
    assert_eq!(
        base_alpha(material, &scene.textures, Vec2::new(0.3, 0.7)),
        1.0
    );
}

#[test]
fn texture_coordinate_test_loads_its_texture_and_orients_it_top_left_first() {
    let rel = "gltf/TextureCoordinateTest/glTF/TextureCoordinateTest.gltf";
    let scene = Scene::load(&scene_path(rel)).unwrap();
    let png = image::open(scene_path(
        "gltf/TextureCoordinateTest/glTF/TextureCoordinateTemplate.png",
    ))
    .unwrap()
    .to_rgba8();
    assert_eq!(scene.textures.len(), 1);
    assert_eq!(
        (scene.textures[0].width, scene.textures[0].height),
        (512, 512)
    );
    assert_eq!(scene.textures[0].rgba8, png.as_raw().clone());
    for name in [
        "TopLeftMat",
        "TopRightMat",
        "BottomLeftMat",
        "BottomRightMat",
    ] {
        let m = scene.materials.iter().find(|m| m.name == name).unwrap();
        let r = m.base_color_texture().unwrap();
        // The file's sampler is `{}`: repeat both ways; no transform.
        assert_eq!(r, TextureRef::new(0), "{name}");
        // Factor alpha 1 × texture alpha.
        for (x, y) in probe_texels(512, 512) {
            let a = base_alpha(m, &scene.textures, texel_centre(&png, x, y));
            assert!((a - png.get_pixel(x, y).0[3] as f32 / 255.0).abs() < 1e-6);
        }
    }
    let back = scene
        .materials
        .iter()
        .find(|m| m.name == "BackPlaneMat")
        .unwrap();
    assert_eq!(back.base_color_texture(), None);

    // The top-left quad (highest y, lowest x in the model) carries the smallest texture
    // coordinates: (0, 0) is the image's top-left corner, as glTF defines.
    let top_left_material = scene
        .materials
        .iter()
        .position(|m| m.name == "TopLeftMat")
        .unwrap();
    let prim = scene
        .meshes
        .iter()
        .flat_map(|m| &m.primitives)
        .find(|p| p.material == Some(top_left_material))
        .unwrap();
    let corner = (0..prim.positions.len())
        .max_by(|&a, &b| {
            let score = |i: usize| prim.positions[i].y - prim.positions[i].x;
            score(a).total_cmp(&score(b))
        })
        .unwrap();
    assert!(
        prim.uvs[corner].abs_diff_eq(Vec2::ZERO, 1e-5),
        "{}",
        prim.uvs[corner]
    );
    for uv in &prim.uvs {
        assert!(uv.cmpge(Vec2::ZERO).all() && uv.cmple(Vec2::splat(0.4 + 1e-6)).all());
    }

    // Texel centres and a bilinear midpoint against the PNG decoded here.
    let r = TextureRef::new(0);
    for (x, y) in probe_texels(512, 512) {
        let got = lookup(&scene.textures, &r, texel_centre(&png, x, y)).unwrap();
        let want = linear_pixel(&png, x, y);
        assert!(close(got, want), "({x}, {y}): {got} vs {want}");
    }
    let (x, y) = (300, 77);
    let mid = Vec2::new((x as f32 + 1.0) / 512.0, (y as f32 + 1.0) / 512.0);
    let want = (linear_pixel(&png, x, y)
        + linear_pixel(&png, x + 1, y)
        + linear_pixel(&png, x, y + 1)
        + linear_pixel(&png, x + 1, y + 1))
        / 4.0;
    let got = sample(&scene.textures[0], Wrap::Repeat, Wrap::Repeat, mid);
    assert!(close(got, want), "{got} vs {want}");
}

// ---------------------------------------------------------------------------------------------
// KHR_texture_transform on a hand-written file
// ---------------------------------------------------------------------------------------------

type Mat3 = [[f64; 3]; 3];

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

/// The extension specification's `translation * rotation * scale`, its matrices as printed
/// there, row by row, applied to (u, v, 1).
fn spec_transform(offset: [f64; 2], rotation: f64, scale: [f64; 2], uv: [f64; 2]) -> [f64; 2] {
    let (s, c) = rotation.sin_cos();
    let translation = [
        [1.0, 0.0, offset[0]],
        [0.0, 1.0, offset[1]],
        [0.0, 0.0, 1.0],
    ];
    let rotation = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
    let scale = [[scale[0], 0.0, 0.0], [0.0, scale[1], 0.0], [0.0, 0.0, 1.0]];
    let m = mul(&mul(&translation, &rotation), &scale);
    let p = [uv[0], uv[1], 1.0];
    let row = |r: &[f64; 3]| r[0] * p[0] + r[1] * p[1] + r[2] * p[2];
    [row(&m[0]), row(&m[1])]
}

/// An 8×8 texture with every texel different, PNG-encoded.
fn gradient_png() -> (image::RgbaImage, Vec<u8>) {
    let img = image::RgbaImage::from_fn(8, 8, |x, y| {
        image::Rgba([
            (x * 32) as u8,
            (y * 32) as u8,
            (x * 8 + y * 16) as u8,
            255 - (x * y) as u8,
        ])
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    (img, bytes.into_inner())
}

/// One triangle with TEXCOORD_0, one material whose base colour texture has `texture_info`.
fn transformed_document(
    texture_info: serde_json::Value,
    sampler: serde_json::Value,
) -> serde_json::Value {
    let floats: Vec<u8> = [0f32, 0., 0., 1., 0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 1.]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::Engine::encode(&base64::engine::general_purpose::STANDARD, &floats)
    );
    json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_texture_transform"],
        "buffers": [{"byteLength": 60, "uri": uri}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
        "images": [{"uri": "gradient.png"}],
        "samplers": [sampler],
        "textures": [{"source": 0, "sampler": 0}],
        "materials": [{"name": "atlas", "alphaMode": "MASK", "alphaCutoff": 0.25,
                       "pbrMetallicRoughness": {"baseColorTexture": texture_info,
                                                "baseColorFactor": [1, 1, 1, 0.5]}}]
    })
}

fn load_transformed(
    dir: &Path,
    texture_info: serde_json::Value,
    sampler: serde_json::Value,
) -> Scene {
    let (_, png) = gradient_png();
    fs::write(dir.join("gradient.png"), png).unwrap();
    let path = dir.join("atlas.gltf");
    fs::write(
        &path,
        serde_json::to_vec(&transformed_document(texture_info, sampler)).unwrap(),
    )
    .unwrap();
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn texture_transform_round_trips_and_matches_the_specification() {
    let dir = tempfile::tempdir().unwrap();
    // The specification's example: the lower-left quadrant of the image, rotated 90°.
    let (offset, rotation, scale) = ([0.0f64, 1.0], std::f64::consts::FRAC_PI_2, [0.5f64, 0.5]);
    let scene = load_transformed(
        dir.path(),
        json!({"index": 0, "extensions": {"KHR_texture_transform":
            {"offset": offset, "rotation": rotation, "scale": scale}}}),
        json!({}),
    );
    let m = &scene.materials[0];
    let r = m.base_color_texture().unwrap();
    let t = r.transform.expect("the transform is kept");
    assert_eq!(
        t,
        TextureTransform {
            offset: Vec2::new(0.0, 1.0),
            rotation: std::f64::consts::FRAC_PI_2 as f32,
            scale: Vec2::splat(0.5),
        }
    );
    let mut in_lower_left = 0;
    for i in 0..=10 {
        for j in 0..=10 {
            let uv = [i as f64 / 10.0, j as f64 / 10.0];
            let want = spec_transform(offset, rotation, scale, uv);
            let got = t.apply(Vec2::new(uv[0] as f32, uv[1] as f32));
            assert!(
                (got.x as f64 - want[0]).abs() < 1e-6 && (got.y as f64 - want[1]).abs() < 1e-6,
                "{uv:?}: {got} vs {want:?}"
            );
            assert_eq!(r.transform_uv(Vec2::new(uv[0] as f32, uv[1] as f32)), got);
            // [0, 1]² lands in the lower-left quadrant (v grows downwards), as the
            // specification's example says.
            if (-1e-6..=0.5 + 1e-6).contains(&got.x) && (0.5 - 1e-6..=1.0 + 1e-6).contains(&got.y) {
                in_lower_left += 1;
            }
        }
    }
    assert_eq!(in_lower_left, 121);

    // The lookup samples at the transformed coordinates: texel centres of the PNG.
    let (img, _) = gradient_png();
    for (x, y) in [(0u32, 4u32), (3, 7), (2, 5), (1, 6)] {
        // Find the uv whose transform is texel (x, y)'s centre: invert the spec's map.
        let target = texel_centre(&img, x, y);
        // u' = v/2, v' = 1 − u/2  ⇒  u = 2(1 − v'), v = 2u'.
        let uv = Vec2::new(2.0 * (1.0 - target.y), 2.0 * target.x);
        let got = lookup(&scene.textures, &r, uv).unwrap();
        assert!(close(got, linear_pixel(&img, x, y)), "({x}, {y}): {got}");
    }

    // Alpha for the cut-out: factor 0.5 × texture alpha at the transformed coordinates.
    let uv = Vec2::new(
        2.0 * (1.0 - texel_centre(&img, 3, 7).y),
        2.0 * texel_centre(&img, 3, 7).x,
    );
    let a = base_alpha(m, &scene.textures, uv);
    assert!((a - 0.5 * (255 - 21) as f32 / 255.0).abs() < 1e-6, "{a}");
}

#[test]
fn transform_with_clamped_and_mirrored_samplers() {
    let dir = tempfile::tempdir().unwrap();
    let (offset, rotation, scale) = ([0.3f64, -0.2], 0.4, [1.5f64, -2.0]);
    // 33071 CLAMP_TO_EDGE along s, 33648 MIRRORED_REPEAT along t.
    let scene = load_transformed(
        dir.path(),
        json!({"index": 0, "extensions": {"KHR_texture_transform":
            {"offset": offset, "rotation": rotation, "scale": scale}}}),
        json!({"wrapS": 33071, "wrapT": 33648}),
    );
    let r = scene.materials[0].base_color_texture().unwrap();
    assert_eq!(
        (r.wrap_s, r.wrap_t),
        (Wrap::ClampToEdge, Wrap::MirroredRepeat)
    );
    let (img, _) = gradient_png();
    for uv in [
        [0.1f64, 0.2],
        [0.9, 0.1],
        [0.5, 0.5],
        [-0.4, 1.3],
        [0.77, 0.01],
    ] {
        let [u, v] = spec_transform(offset, rotation, scale, uv);
        // Wrap the transformed coordinate the way the samplers say, in texels.
        let u = u.clamp(0.5 / 8.0, 7.5 / 8.0);
        let m = v.rem_euclid(2.0);
        let v = if m > 1.0 { 2.0 - m } else { m }.clamp(0.5 / 8.0, 7.5 / 8.0);
        // Bilinear at (u, v) from the PNG.
        let (x, y) = (u * 8.0 - 0.5, v * 8.0 - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let px = |dx: f64, dy: f64| {
            linear_pixel(&img, ((x0 + dx) as u32).min(7), ((y0 + dy) as u32).min(7))
        };
        let want = px(0.0, 0.0)
            .lerp(px(1.0, 0.0), fx)
            .lerp(px(0.0, 1.0).lerp(px(1.0, 1.0), fx), fy);
        let got = lookup(&scene.textures, &r, Vec2::new(uv[0] as f32, uv[1] as f32)).unwrap();
        assert!(
            (got - want).abs().max_element() < 1e-4,
            "{uv:?}: {got} vs {want}"
        );
    }
}

#[test]
fn an_obj_texture_without_pixels_is_a_texture_error() {
    // A PNG declaring 0×0 pixels, written by hand (encoders refuse it).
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
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    for (kind, data) in [
        (&b"IHDR"[..], &[0u8, 0, 0, 0, 0, 0, 0, 0, 8, 6, 0, 0, 0][..]),
        (b"IDAT", &[0x78, 0x01, 0x01, 0, 0, 0xFF, 0xFF, 0, 0, 0, 1]),
        (b"IEND", &[]),
    ] {
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("empty.png"), png).unwrap();
    fs::write(dir.path().join("m.mtl"), "newmtl a\nmap_Kd empty.png\n").unwrap();
    let obj = dir.path().join("t.obj");
    fs::write(
        &obj,
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    )
    .unwrap();
    match Scene::load(&obj) {
        Err(e @ LoadError::Texture { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("empty.png") && text.contains("t.obj"),
                "{text}"
            );
        }
        Err(e) => panic!("expected a texture error, got {e}"),
        Ok(s) => panic!(
            "loaded a {}×{} texture",
            s.textures[0].width, s.textures[0].height
        ),
    }
}

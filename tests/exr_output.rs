//! End-to-end checks of the film's file output through the public API: EXR channels, values,
//! compression and attributes as another reader sees them; atomic writes; the PNG preview.

use std::fs;
use std::path::Path;

use exr::prelude::{
    f16, read_all_flat_layers_from_file, AttributeValue, Compression, FlatImage, FlatSamples, Text,
};
use glam::{Mat4, Vec3};
use raytree::film::{
    check_writable, write_exr, write_preview_png, ExrCompression, ExrMetadata, ExrOptions, Film,
    FilmError, FilmTile, PixelSample, SOFTWARE,
};

const W: u32 = 7;
const H: u32 = 5;

/// Distinct, exactly known values per pixel; every third pixel is a miss.
fn expected(x: u32, y: u32) -> PixelSample {
    let i = (y * W + x) as f32;
    if (x + y) % 3 == 0 {
        PixelSample {
            color: [0.01 * i, 0.0, 0.25],
            ..PixelSample::EMPTY
        }
    } else {
        PixelSample {
            color: [0.1 * i, 1.0 + y as f32, 1000.5 + x as f32],
            alpha: if x % 2 == 0 { 1.0 } else { 0.75 },
            // Large depth with fractional part: would not survive f16.
            depth: 1234.567 + i,
            normal: [0.6, -0.8, 0.0],
        }
    }
}

fn test_film() -> Film {
    let mut film = Film::new(W, H).unwrap();
    for tile in film.tiles(4) {
        film.write_tile(&FilmTile::from_fn(tile, expected)).unwrap();
    }
    film
}

fn test_meta() -> ExrMetadata {
    ExrMetadata {
        camera_position: Some(Vec3::new(1.0, 2.0, 3.0)),
        world_to_camera: Some(Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0)).inverse()),
        fov_degrees: Some(39.6),
        render_time_seconds: Some(12.5),
        extra: vec![
            ("raytree/spp".into(), "16".into()),
            ("raytree/scene".into(), "Szene_ü_日本.gltf".into()),
        ],
    }
}

fn read(path: &Path) -> FlatImage {
    read_all_flat_layers_from_file(path).unwrap()
}

fn channel<'a>(image: &'a FlatImage, name: &str) -> &'a FlatSamples {
    let layer = &image.layer_data[0];
    &layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name == *name)
        .unwrap_or_else(|| panic!("no channel {name}"))
        .sample_data
}

fn f32_values(samples: &FlatSamples) -> &[f32] {
    match samples {
        FlatSamples::F32(v) => v,
        other => panic!("expected f32 samples, got {other:?}"),
    }
}

fn f16_values(samples: &FlatSamples) -> Vec<f32> {
    match samples {
        FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
        other => panic!("expected f16 samples, got {other:?}"),
    }
}

/// Per-pixel value of a channel as the film defines it.
fn reference(name: &str) -> Vec<f32> {
    let mut values = Vec::new();
    for y in 0..H {
        for x in 0..W {
            let p = expected(x, y);
            values.push(match name {
                "R" => p.color[0],
                "G" => p.color[1],
                "B" => p.color[2],
                "A" => p.alpha,
                "Z" => p.depth,
                "N.X" => p.normal[0],
                "N.Y" => p.normal[1],
                "N.Z" => p.normal[2],
                _ => unreachable!(),
            });
        }
    }
    values
}

const CHANNELS: [&str; 8] = ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z"];

fn channel_names(image: &FlatImage) -> Vec<String> {
    image.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect()
}

fn no_stray_files(dir: &Path, expected: &[&str]) {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut expected: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(names, expected);
}

#[test]
fn f32_exr_round_trips_exactly_with_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("beauty.exr");
    write_exr(&test_film(), &path, &ExrOptions::default(), &test_meta()).unwrap();
    no_stray_files(dir.path(), &["beauty.exr"]);

    let image = read(&path);
    assert_eq!(image.layer_data.len(), 1, "a single part");
    let layer = &image.layer_data[0];
    assert_eq!(channel_names(&image), CHANNELS);
    assert!(
        layer.attributes.layer_name.is_none(),
        "no part name to prefix channels with"
    );
    assert_eq!((layer.size.x(), layer.size.y()), (W as usize, H as usize));
    assert_eq!(layer.encoding.compression, Compression::ZIP16);

    for name in CHANNELS {
        let got = f32_values(channel(&image, name));
        let want = reference(name);
        // Bit-exact, including +inf depth of misses.
        assert_eq!(got, want.as_slice(), "channel {name}");
    }
    let z = f32_values(channel(&image, "Z"));
    assert_eq!(z[0], f32::INFINITY, "pixel (0, 0) is a miss");
    assert_eq!(f32_values(channel(&image, "A"))[0], 0.0);

    // Attributes.
    let attrs = &layer.attributes;
    assert_eq!(attrs.software_name, Some(Text::from(SOFTWARE)));
    assert!(SOFTWARE.starts_with("raytree "), "{SOFTWARE}");
    let m = attrs.world_to_camera.expect("worldToCamera");
    // A point 5 units in front of the camera has camera-space z = +5 (OpenEXR convention).
    let p = [1.0f32, 2.0, -2.0, 1.0];
    let q: Vec<f32> = (0..4)
        .map(|c| (0..4).map(|r| p[r] * m[4 * r + c]).sum())
        .collect();
    assert_eq!(q, [0.0, 0.0, 5.0, 1.0]);
    let other = |name: &str| attrs.other.get(&Text::from(name)).cloned();
    assert_eq!(other("fov"), Some(AttributeValue::F32(39.6)));
    assert_eq!(other("renderTimeSeconds"), Some(AttributeValue::F32(12.5)));
    assert_eq!(
        other("cameraPosition"),
        Some(AttributeValue::FloatVec3((1.0, 2.0, 3.0)))
    );
    match other("raytree/spp") {
        Some(AttributeValue::Text(t)) => assert_eq!(t.as_slice(), b"16"),
        v => panic!("raytree/spp: {v:?}"),
    }
    match other("raytree/scene") {
        // Stored as UTF-8 bytes, which is how OpenEXR tools read strings.
        Some(AttributeValue::Text(t)) => assert_eq!(t.as_slice(), "Szene_ü_日本.gltf".as_bytes()),
        v => panic!("raytree/scene: {v:?}"),
    }
    let chroma = image.attributes.chromaticities.expect("chromaticities");
    assert_eq!((chroma.red.x(), chroma.red.y()), (0.64, 0.33));
}

#[test]
fn raw_header_has_exact_attribute_names_and_types() {
    // Independent of the exr crate's parsing into struct fields: look for the attribute
    // name/type pairs as bytes in the header (name\0type\0).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raw.exr");
    write_exr(&test_film(), &path, &ExrOptions::default(), &test_meta()).unwrap();
    let bytes = fs::read(&path).unwrap();
    let has = |pattern: &[u8]| bytes.windows(pattern.len()).any(|w| w == pattern);
    for (name, ty) in [
        ("software", "string"),
        ("worldToCamera", "m44f"),
        ("cameraPosition", "v3f"),
        ("fov", "float"),
        ("renderTimeSeconds", "float"),
        ("compression", "compression"),
        ("channels", "chlist"),
    ] {
        let pattern = format!("{name}\0{ty}\0");
        assert!(
            has(pattern.as_bytes()),
            "missing attribute {name} of type {ty}"
        );
    }
    // The channel list spells the names exactly (each is NUL-terminated in the chlist).
    for name in ["R\0", "G\0", "B\0", "A\0", "Z\0", "N.X\0", "N.Y\0", "N.Z\0"] {
        assert!(has(name.as_bytes()), "channel {name:?}");
    }
}

#[test]
fn half_exr_keeps_depth_f32_and_others_within_half_precision() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("half.exr");
    let options = ExrOptions {
        half: true,
        ..ExrOptions::default()
    };
    write_exr(&test_film(), &path, &options, &ExrMetadata::default()).unwrap();

    let image = read(&path);
    assert_eq!(channel_names(&image), CHANNELS);
    assert_eq!(image.layer_data[0].encoding.compression, Compression::ZIP16);
    for name in ["R", "G", "B", "A", "N.X", "N.Y", "N.Z"] {
        let got = f16_values(channel(&image, name));
        for (i, (g, w)) in got.iter().zip(reference(name)).enumerate() {
            // f16 has 11 significant bits: relative error at most 2^-11 after rounding.
            assert!(
                (g - w).abs() <= w.abs() * (1.0 / 2048.0),
                "{name}[{i}]: {g} vs {w}"
            );
            assert_eq!(
                *g,
                f16::from_f32(w).to_f32(),
                "{name}[{i}] rounds to nearest"
            );
        }
    }
    assert_eq!(f32_values(channel(&image, "Z")), reference("Z").as_slice());
    // Default metadata still names the software.
    assert_eq!(
        image.layer_data[0].attributes.software_name,
        Some(Text::from(SOFTWARE))
    );
}

#[test]
fn piz_and_uncompressed_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for (compression, expected) in [
        (ExrCompression::Piz, Compression::PIZ),
        (ExrCompression::None, Compression::Uncompressed),
    ] {
        for half in [false, true] {
            let path = dir.path().join(format!("{compression:?}-{half}.exr"));
            let options = ExrOptions { half, compression };
            write_exr(&test_film(), &path, &options, &ExrMetadata::default()).unwrap();
            let image = read(&path);
            assert_eq!(image.layer_data[0].encoding.compression, expected);
            assert_eq!(f32_values(channel(&image, "Z")), reference("Z").as_slice());
        }
    }
}

#[test]
fn write_into_missing_directory_fails_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("out.exr");
    let err = write_exr(&test_film(), &path, &ExrOptions::default(), &test_meta()).unwrap_err();
    assert!(matches!(err, FilmError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains(&*path.to_string_lossy()), "{err}");
    assert!(!path.exists());
    no_stray_files(dir.path(), &[]);

    let png = dir.path().join("missing").join("out.png");
    assert!(write_preview_png(&test_film(), &png).is_err());
    no_stray_files(dir.path(), &[]);
}

#[test]
fn rejected_metadata_does_not_touch_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.exr");
    fs::write(&path, b"previous render").unwrap();
    let meta = ExrMetadata {
        extra: vec![("channels".into(), "evil".into())],
        ..ExrMetadata::default()
    };
    let err = write_exr(&test_film(), &path, &ExrOptions::default(), &meta).unwrap_err();
    assert!(matches!(err, FilmError::InvalidMetadata { .. }), "{err:?}");
    assert_eq!(fs::read(&path).unwrap(), b"previous render");
    no_stray_files(dir.path(), &["out.exr"]);
}

#[test]
fn overwrite_replaces_file_and_leaves_no_temp() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.exr");
    fs::write(&path, b"previous render").unwrap();
    write_exr(&test_film(), &path, &ExrOptions::default(), &test_meta()).unwrap();
    assert_eq!(
        f32_values(channel(&read(&path), "Z")),
        reference("Z").as_slice()
    );
    no_stray_files(dir.path(), &["out.exr"]);
}

#[test]
fn check_writable_fails_fast_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    fs::create_dir(&sub).unwrap();
    let file = dir.path().join("plain");
    fs::write(&file, b"").unwrap();

    for bad in [
        sub.clone(),                              // the target is a directory
        dir.path().join("missing").join("x.exr"), // parent does not exist
        file.join("x.exr"),                       // parent is a file
    ] {
        let err = check_writable(&bad).unwrap_err();
        let message = err.to_string();
        assert!(
            message.contains(&*bad.to_string_lossy()),
            "{message:?} should name {}",
            bad.display()
        );
    }
    // Writing to a directory path is refused before encoding, too.
    assert!(write_exr(&test_film(), &sub, &ExrOptions::default(), &test_meta()).is_err());
    assert!(sub.is_dir());

    check_writable(&dir.path().join("ok.exr")).unwrap();
    no_stray_files(dir.path(), &["plain", "sub"]);
}

#[test]
fn preview_png_is_srgb_encoded() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.png");
    let mut film = Film::new(3, 2).unwrap();
    let colored = |color| PixelSample {
        color,
        ..PixelSample::EMPTY
    };
    film.set_pixel(0, 0, &colored([0.5, 0.0, 1.0]));
    film.set_pixel(1, 0, &colored([0.003_130_8, 0.18, 4.0]));
    film.set_pixel(2, 1, &colored([-1.0, f32::NAN, 0.2]));
    write_preview_png(&film, &path).unwrap();
    no_stray_files(dir.path(), &["preview.png"]);

    let png = image::open(&path).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (3, 2));
    assert_eq!(png.get_pixel(0, 0).0, [188, 0, 255]);
    assert_eq!(png.get_pixel(1, 0).0, [10, 118, 255]);
    assert_eq!(png.get_pixel(0, 1).0, [0, 0, 0]);
    // Negative and NaN clamp to 0; 0.2 linear is sRGB 0.4845 → 123.55 → 124.
    assert_eq!(png.get_pixel(2, 1).0, [0, 0, 124]);
}

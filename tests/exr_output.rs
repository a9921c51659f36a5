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
    FilmError, FilmTile, HitSample, PixelAccumulator, PixelSample, SOFTWARE,
};

const W: u32 = 7;
const H: u32 = 5;

/// Distinct, exactly known values per pixel; every third pixel is a miss.
fn expected(x: u32, y: u32) -> PixelSample {
    let n = y * W + x;
    let i = n as f32;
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
            albedo: [0.8, 0.01 * i, 1.0 / 3.0],
            // Above f16's exact integer range (2048) and above 2^24 (f32's): must stay u32.
            object_id: 1 + n,
            material_id: if n % 2 == 0 {
                u32::MAX - n
            } else {
                16_777_217 + n
            },
            tree_depth: n % 6,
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

/// Every layer but Cryptomatte, normals and albedo in f32: what these tests check value by
/// value (the defaults are checked in `default_layers_and_types`).
fn all_layers() -> ExrOptions {
    ExrOptions {
        aovs: raytree::film::Aovs {
            crypto: false,
            ..raytree::film::Aovs::ALL
        },
        float_aovs: true,
        ..ExrOptions::default()
    }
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
        crypto_names: None,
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

fn u32_values(samples: &FlatSamples) -> &[u32] {
    match samples {
        FlatSamples::U32(v) => v,
        other => panic!("expected u32 samples, got {other:?}"),
    }
}

/// Per-pixel value of a float channel as the film defines it.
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
                "albedo.R" => p.albedo[0],
                "albedo.G" => p.albedo[1],
                "albedo.B" => p.albedo[2],
                _ => unreachable!("{name}"),
            });
        }
    }
    values
}

/// Per-pixel value of a u32 channel as the film defines it.
fn reference_u32(name: &str) -> Vec<u32> {
    let mut values = Vec::new();
    for y in 0..H {
        for x in 0..W {
            let p = expected(x, y);
            values.push(match name {
                "objectId" => p.object_id,
                "materialId" => p.material_id,
                "treeDepth" => p.tree_depth,
                _ => unreachable!("{name}"),
            });
        }
    }
    values
}

/// Every channel, in the order OpenEXR requires (byte-wise by name).
const CHANNELS: [&str; 14] = [
    "A",
    "B",
    "G",
    "N.X",
    "N.Y",
    "N.Z",
    "R",
    "Z",
    "albedo.B",
    "albedo.G",
    "albedo.R",
    "materialId",
    "objectId",
    "treeDepth",
];
/// The channels holding u32 ids and depths, whatever the precision option.
const U32_CHANNELS: [&str; 3] = ["materialId", "objectId", "treeDepth"];
/// The channels that become f16 with `half`.
const HALF_CHANNELS: [&str; 10] = [
    "R", "G", "B", "A", "N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B",
];

/// Checks every u32 channel bit-exactly.
fn check_u32_channels(image: &FlatImage) {
    for name in U32_CHANNELS {
        assert_eq!(
            u32_values(channel(image, name)),
            reference_u32(name).as_slice(),
            "channel {name}"
        );
    }
}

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
    write_exr(&test_film(), &path, &all_layers(), &test_meta()).unwrap();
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

    for name in CHANNELS.iter().filter(|n| !U32_CHANNELS.contains(n)) {
        let got = f32_values(channel(&image, name));
        let want = reference(name);
        // Bit-exact, including +inf depth of misses.
        assert_eq!(got, want.as_slice(), "channel {name}");
    }
    check_u32_channels(&image);
    let z = f32_values(channel(&image, "Z"));
    assert_eq!(z[0], f32::INFINITY, "pixel (0, 0) is a miss");
    assert_eq!(f32_values(channel(&image, "A"))[0], 0.0);
    // A miss has no albedo, no ids and tree depth 0; pixel (1, 0) is a hit.
    for name in ["albedo.R", "albedo.G", "albedo.B"] {
        assert_eq!(f32_values(channel(&image, name))[0], 0.0, "{name}");
    }
    for name in U32_CHANNELS {
        assert_eq!(u32_values(channel(&image, name))[0], 0, "{name}");
    }
    assert_eq!(u32_values(channel(&image, "objectId"))[1], 2);
    assert_eq!(u32_values(channel(&image, "materialId"))[1], 16_777_218);
    assert_eq!(u32_values(channel(&image, "treeDepth"))[1], 1);
    assert_eq!(f32_values(channel(&image, "albedo.B"))[1], 1.0 / 3.0);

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

/// Without options: the beauty, Z and N/albedo (f16), nothing else; colour and Z f32.
#[test]
fn default_layers_and_types() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("default.exr");
    write_exr(
        &test_film(),
        &path,
        &ExrOptions::default(),
        &ExrMetadata::default(),
    )
    .unwrap();
    let image = read(&path);
    assert_eq!(
        channel_names(&image),
        ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z", "albedo.B", "albedo.G", "albedo.R"]
    );
    for name in ["R", "G", "B", "A", "Z"] {
        assert_eq!(
            f32_values(channel(&image, name)),
            reference(name).as_slice(),
            "{name}"
        );
    }
    for name in ["N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B"] {
        let want: Vec<f32> = reference(name)
            .into_iter()
            .map(|v| f16::from_f32(v).to_f32())
            .collect();
        assert_eq!(f16_values(channel(&image, name)), want, "{name}");
    }
}

#[test]
fn raw_header_has_exact_attribute_names_and_types() {
    // Independent of the exr crate's parsing into struct fields: look for the attribute
    // name/type pairs as bytes in the header (name\0type\0).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raw.exr");
    write_exr(&test_film(), &path, &all_layers(), &test_meta()).unwrap();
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
    for name in CHANNELS {
        assert!(has(format!("{name}\0").as_bytes()), "channel {name:?}");
    }
    // Each chlist entry is name\0, then the pixel type as a little-endian i32: 0 = UINT,
    // 1 = HALF, 2 = FLOAT.
    let chlist_type = |name: &str| -> i32 {
        let pattern = format!("\0{name}\0");
        let at = bytes
            .windows(pattern.len())
            .position(|w| w == pattern.as_bytes())
            .unwrap_or_else(|| panic!("no chlist entry {name}"))
            + pattern.len();
        i32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
    };
    for name in U32_CHANNELS {
        assert_eq!(chlist_type(name), 0, "{name} is UINT");
    }
    for name in ["albedo.R", "albedo.G", "albedo.B", "N.X", "Z"] {
        assert_eq!(chlist_type(name), 2, "{name} is FLOAT");
    }
}

#[test]
fn half_exr_keeps_depth_f32_and_others_within_half_precision() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("half.exr");
    let options = ExrOptions {
        half: true,
        ..all_layers()
    };
    write_exr(&test_film(), &path, &options, &ExrMetadata::default()).unwrap();

    let image = read(&path);
    assert_eq!(channel_names(&image), CHANNELS);
    assert_eq!(image.layer_data[0].encoding.compression, Compression::ZIP16);
    for name in HALF_CHANNELS {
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
    // Ids and tree depths are never halved: values above 2048 (and 2^24) survive exactly.
    check_u32_channels(&image);
    // Default metadata still names the software.
    assert_eq!(
        image.layer_data[0].attributes.software_name,
        Some(Text::from(SOFTWARE))
    );
}

#[test]
fn accumulated_aovs_reach_the_file() {
    // Pixel (0, 0): two hits and two misses; pixel (1, 0): misses only; pixel (2, 0) untouched.
    let mut acc = PixelAccumulator::new();
    let far = HitSample {
        color: [1.0, 1.0, 1.0],
        depth: 8.0,
        normal: [0.0, 0.0, 1.0],
        albedo: [0.5, 0.25, 1.0],
        object_id: 3,
        material_id: 4,
        tree_depth: 5,
    };
    acc.add_hit(&far);
    acc.add_miss([0.0; 3]);
    acc.add_hit(&HitSample {
        depth: 2.0,
        normal: [1.0, 0.0, 0.0],
        albedo: [0.5, 0.75, 0.0],
        object_id: 9,
        material_id: 1,
        tree_depth: 1,
        ..far
    });
    acc.add_miss([0.0; 3]);
    let mut misses = PixelAccumulator::new();
    misses.add_miss([0.5; 3]);
    misses.add_miss([0.5; 3]);

    let mut film = Film::new(3, 1).unwrap();
    film.set_pixel(0, 0, &acc.finish());
    film.set_pixel(1, 0, &misses.finish());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("aov.exr");
    write_exr(&film, &path, &all_layers(), &ExrMetadata::default()).unwrap();
    let image = read(&path);
    let f = |name: &str| f32_values(channel(&image, name)).to_vec();
    let u = |name: &str| u32_values(channel(&image, name)).to_vec();
    assert_eq!(f("A"), [0.5, 0.0, 0.0]);
    assert_eq!(f("Z"), [2.0, f32::INFINITY, f32::INFINITY]);
    // Albedo: mean over all four samples, misses counting 0 (like the beauty's coverage).
    assert_eq!(f("albedo.R"), [0.25, 0.0, 0.0]);
    assert_eq!(f("albedo.G"), [0.25, 0.0, 0.0]);
    assert_eq!(f("albedo.B"), [0.25, 0.0, 0.0]);
    // Ids from the nearest hit; tree depth the maximum over the samples.
    assert_eq!(u("objectId"), [9, 0, 0]);
    assert_eq!(u("materialId"), [1, 0, 0]);
    assert_eq!(u("treeDepth"), [5, 0, 0]);
    assert_eq!(f("N.X"), [1.0, 0.0, 0.0]);
    assert_eq!(f("R"), [0.5, 0.5, 0.0]);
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
            let options = ExrOptions {
                half,
                compression,
                ..all_layers()
            };
            write_exr(&test_film(), &path, &options, &ExrMetadata::default()).unwrap();
            let image = read(&path);
            assert_eq!(image.layer_data[0].encoding.compression, expected);
            assert_eq!(channel_names(&image), CHANNELS);
            assert_eq!(f32_values(channel(&image, "Z")), reference("Z").as_slice());
            check_u32_channels(&image);
            let albedo = channel(&image, "albedo.G");
            if half {
                let want: Vec<f32> = reference("albedo.G")
                    .into_iter()
                    .map(|v| f16::from_f32(v).to_f32())
                    .collect();
                assert_eq!(f16_values(albedo), want);
            } else {
                assert_eq!(f32_values(albedo), reference("albedo.G").as_slice());
            }
        }
    }
}

#[test]
fn write_into_missing_directory_fails_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("out.exr");
    let err = write_exr(&test_film(), &path, &all_layers(), &test_meta()).unwrap_err();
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
    let err = write_exr(&test_film(), &path, &all_layers(), &meta).unwrap_err();
    assert!(matches!(err, FilmError::InvalidMetadata { .. }), "{err:?}");
    assert_eq!(fs::read(&path).unwrap(), b"previous render");
    no_stray_files(dir.path(), &["out.exr"]);
}

#[test]
fn overwrite_replaces_file_and_leaves_no_temp() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.exr");
    fs::write(&path, b"previous render").unwrap();
    write_exr(&test_film(), &path, &all_layers(), &test_meta()).unwrap();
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
    assert!(write_exr(&test_film(), &sub, &all_layers(), &test_meta()).is_err());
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

/// A `w × h` film whose pixels are a hash of their position: noise, which deflate cannot
/// shrink, next to constant rows it shrinks to almost nothing; the bottom half is empty
/// (whole blocks of background, which the writer compresses once and reuses).
fn noisy_film(w: u32, h: u32) -> Film {
    let mut film = Film::new(w, h).unwrap();
    let value = |x: u32, y: u32| {
        if y % 20 < 4 || y >= h / 2 {
            return PixelSample::default();
        }
        let mut z = (x as u64) << 32 | y as u64;
        z = (z ^ (z >> 33)).wrapping_mul(0xff51afd7ed558ccd);
        z ^= z >> 29;
        let f = |k: u32| f32::from_bits(0x3f00_0000 | ((z >> k) as u32 & 0x007f_ffff));
        PixelSample {
            color: [f(0), f(7), f(14)],
            alpha: f(21),
            depth: f(3) * 100.0,
            normal: [f(5), f(9), f(11)],
            albedo: [f(2), f(4), f(6)],
            object_id: (z >> 40) as u32,
            material_id: (z >> 20) as u32,
            tree_depth: (z % 7) as u32,
        }
    };
    for tile in film.tiles(4) {
        film.write_tile(&FilmTile::from_fn(tile, value)).unwrap();
    }
    film
}

#[test]
fn zip_blocks_compressed_in_parallel_read_back_as_the_uncompressed_file() {
    // raytree compresses ZIP blocks itself (libdeflate, all cores) and hands them to the exr
    // crate's block writer: every channel must read back (exr crate's own decoder) exactly as
    // the uncompressed file's, for partial last blocks, f16 and f32, and for noisy blocks that
    // deflate cannot shrink (stored as they are).
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(1, 1), (37, 35), (129, 64)] {
        let film = noisy_film(w, h);
        for half in [false, true] {
            let write = |compression, name: &str| {
                let path = dir.path().join(format!("{name}-{w}x{h}-{half}.exr"));
                let options = ExrOptions {
                    half,
                    compression,
                    ..Default::default()
                };
                write_exr(&film, &path, &options, &ExrMetadata::default()).unwrap();
                read(&path)
            };
            let zip = write(ExrCompression::Zip, "zip");
            let raw = write(ExrCompression::None, "raw");
            assert_eq!(zip.layer_data[0].encoding.compression, Compression::ZIP16);
            assert_eq!(channel_names(&zip), channel_names(&raw));
            for (a, b) in zip.layer_data[0]
                .channel_data
                .list
                .iter()
                .zip(&raw.layer_data[0].channel_data.list)
            {
                let same = match (&a.sample_data, &b.sample_data) {
                    (FlatSamples::F32(x), FlatSamples::F32(y)) => x
                        .iter()
                        .map(|v| v.to_bits())
                        .eq(y.iter().map(|v| v.to_bits())),
                    (FlatSamples::F16(x), FlatSamples::F16(y)) => x == y,
                    (FlatSamples::U32(x), FlatSamples::U32(y)) => x == y,
                    _ => false,
                };
                assert!(same, "{w}×{h} half {half}: channel {:?} differs", a.name);
            }
        }
    }
}

#[test]
fn aov_selection_writes_the_beauty_and_exactly_the_layers_asked_for() {
    use raytree::film::Aovs;
    let dir = tempfile::tempdir().unwrap();
    for (list, want) in [
        ("none", vec!["A", "B", "G", "R"]),
        ("beauty", vec!["A", "B", "G", "R"]),
        (
            "depth,normal",
            vec!["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z"],
        ),
        (
            "albedo, ids",
            vec![
                "A",
                "B",
                "G",
                "R",
                "albedo.B",
                "albedo.G",
                "albedo.R",
                "materialId",
                "objectId",
            ],
        ),
        ("tree", vec!["A", "B", "G", "R", "treeDepth"]),
    ] {
        let aovs = Aovs::parse(list).unwrap();
        for compression in [ExrCompression::Zip, ExrCompression::None] {
            let path = dir
                .path()
                .join(format!("aov-{}-{compression:?}.exr", want.len()));
            let options = ExrOptions {
                aovs,
                compression,
                ..Default::default()
            };
            write_exr(&test_film(), &path, &options, &ExrMetadata::default()).unwrap();
            let image = read(&path);
            assert_eq!(channel_names(&image), want, "--aov {list}");
            assert_eq!(f32_values(channel(&image, "R")), reference("R").as_slice());
        }
    }
    assert_eq!(Aovs::parse("all").unwrap(), Aovs::ALL);
    let err = Aovs::parse("depth,crypto-ish").unwrap_err();
    assert!(
        err.contains("crypto-ish") && err.contains("albedo"),
        "{err}"
    );
    // On the command line: an unknown layer is a usage error naming it.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_raytree"))
        .args(["render", "--aov", "depth,nope", "-o"])
        .arg(dir.path().join("x.exr"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown AOV 'nope'"));
    assert!(!dir.path().join("x.exr").exists());
}

#[test]
fn multipart_puts_the_beauty_first_and_each_layer_in_its_own_part() {
    // `--multipart`: the same channels, bit for bit, split into one part per layer, the beauty
    // first; the first part's header carries the attributes (Cryptomatte's included).
    let dir = tempfile::tempdir().unwrap();
    let film = test_film();
    for compression in [
        ExrCompression::Zip,
        ExrCompression::Piz,
        ExrCompression::None,
    ] {
        let write = |multipart: bool| {
            let path = dir.path().join(format!("{compression:?}-{multipart}.exr"));
            let options = ExrOptions {
                aovs: raytree::film::Aovs::ALL,
                compression,
                multipart,
                ..ExrOptions::default()
            };
            write_exr(&film, &path, &options, &test_meta()).unwrap();
            read(&path)
        };
        let (single, multi) = (write(false), write(true));
        let names: Vec<String> = multi
            .layer_data
            .iter()
            .map(|l| l.attributes.layer_name.as_ref().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "rgba",
                "depth",
                "N",
                "albedo",
                "ids",
                "treeDepth",
                "CryptoObject",
                "CryptoMaterial",
                "CryptoAsset",
            ],
            "{compression:?}"
        );
        let part_channels = |i: usize| -> Vec<String> {
            multi.layer_data[i]
                .channel_data
                .list
                .iter()
                .map(|c| c.name.to_string())
                .collect()
        };
        assert_eq!(part_channels(0), ["A", "B", "G", "R"]);
        assert_eq!(part_channels(2), ["N.X", "N.Y", "N.Z"]);
        assert_eq!(part_channels(4), ["materialId", "objectId"]);
        assert_eq!(part_channels(6).len(), 12);
        // Every channel once, with the single-part file's samples.
        let mut all: Vec<(String, &FlatSamples)> = multi
            .layer_data
            .iter()
            .flat_map(|l| l.channel_data.list.iter())
            .map(|c| (c.name.to_string(), &c.sample_data))
            .collect();
        all.sort_by(|a, b| a.0.cmp(&b.0));
        let one: Vec<(String, &FlatSamples)> = single.layer_data[0]
            .channel_data
            .list
            .iter()
            .map(|c| (c.name.to_string(), &c.sample_data))
            .collect();
        assert_eq!(all, one, "{compression:?}");
        let crypto_attributes = |i: usize| {
            multi.layer_data[i]
                .attributes
                .other
                .keys()
                .filter(|k| k.to_string().starts_with("cryptomatte/"))
                .count()
        };
        assert_eq!(crypto_attributes(0), 12);
        assert!((1..names.len()).all(|i| crypto_attributes(i) == 0));
    }
}

//! A deterministic mutation fuzzer of the scene loaders that runs on stable Rust (no
//! `cargo fuzz`, no nightly, no instrumentation).
//!
//! ```text
//! cargo run --example fuzz_loaders -- [--runs N] [--seconds S] [--seed X] [--target NAME]...
//!                                     [--crashes DIR] [--max-rss-mb M] [--hang-seconds H]
//! cargo run --example fuzz_loaders -- --replay FILE...
//! ```
//!
//! Defaults: `--runs 100000 --seconds 60 --seed 1`, every target; the run stops at whichever
//! limit comes first. `--replay` loads the given scene files (e.g. a saved crash) and prints what
//! happens.
//!
//! Targets, each fed from small scenes in `scenes/` plus a few seeds written here:
//! - `obj`: the OBJ text (its `.mtl` and texture untouched),
//! - `mtl`: the MTL text (the `.obj` that names it untouched),
//! - `gltf`: the glTF JSON (its `.bin` and images untouched),
//! - `glb`: the GLB container (JSON chunk, BIN chunk, header),
//! - `bin`: the external `.bin` buffer of a `.gltf` (the JSON untouched),
//! - `mesh`: PLY (ASCII and binary) and STL (ASCII and binary) files written here,
//! - `ktx2`: a `KHR_texture_basisu` texture (ETC1S and UASTC with Zstandard; the glTF naming
//!   it untouched).
//!
//! Each execution takes a seed, applies 1–4 mutations (bit flips, byte insertions and deletions,
//! truncation, chunks spliced in from another seed, numbers replaced with extreme values such as
//! -1, 0, 2147483648, 1e39 or nan, and for JSON edits of the parsed document: keys removed or
//! added, values swapped for other parts of the document), writes the result next to the
//! untouched files it references in a temporary folder and loads it with
//! [`raytree::scene::Scene::load`] inside [`std::panic::catch_unwind`].
//!
//! A failure is a panic, a load slower than `--hang-seconds` (default 10), a peak resident set
//! above `--max-rss-mb` (default 1024) or an error whose message does not name the scene file.
//! The input is then saved under `--crashes` (default `target/fuzz-crashes/`) with a README of
//! what happened, and the run exits with status 1. An allocation too large for the machine
//! aborts the process instead (Rust's allocation-failure handler); the working folder, printed
//! at the start, is then left behind and its file `current` names the input that did it.
//! Otherwise the run prints the executions per target and `no crash`.
//!
//! The sequence of inputs depends only on `--seed` (default 1) and `--target`: a run stopped by
//! `--seconds` has executed a prefix of the run with the same seed and a larger `--runs`.
//! Targets take turns, so each gets an equal share of the executions.
//!
//! Build it with the default (dev) profile to fuzz with overflow checks and debug assertions on
//! in raytree and in its dependencies (tobj, gltf, image): arithmetic that would only wrap in a
//! release build panics and is found. `--release` runs about three times as many inputs.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use raytree::scene::Scene;
use serde_json::{json, Value};

// ---------------------------------------------------------------------------------------------
// Command line

struct Options {
    runs: u64,
    seconds: f64,
    seed: u64,
    targets: Vec<String>,
    crashes: PathBuf,
    max_rss_mb: u64,
    hang_seconds: f64,
    replay: Vec<PathBuf>,
}

const TARGETS: [&str; 7] = ["obj", "mtl", "gltf", "glb", "bin", "mesh", "ktx2"];

fn usage() -> ! {
    eprintln!(
        "usage: fuzz_loaders [--runs N] [--seconds S] [--seed X] [--target {}]... \
         [--crashes DIR] [--max-rss-mb M] [--hang-seconds H]\n       fuzz_loaders --replay FILE...",
        TARGETS.join("|")
    );
    std::process::exit(2)
}

fn parse_options() -> Options {
    let mut o = Options {
        runs: 100_000,
        seconds: 60.0,
        seed: 1,
        targets: Vec::new(),
        crashes: Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes"),
        max_rss_mb: 1024,
        hang_seconds: 10.0,
        replay: Vec::new(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--runs" => o.runs = value().parse().unwrap_or_else(|_| usage()),
            "--seconds" => o.seconds = value().parse().unwrap_or_else(|_| usage()),
            "--seed" => o.seed = value().parse().unwrap_or_else(|_| usage()),
            "--target" => {
                let t = value();
                if !TARGETS.contains(&t.as_str()) {
                    usage()
                }
                o.targets.push(t)
            }
            "--crashes" => o.crashes = PathBuf::from(value()),
            "--max-rss-mb" => o.max_rss_mb = value().parse().unwrap_or_else(|_| usage()),
            "--hang-seconds" => o.hang_seconds = value().parse().unwrap_or_else(|_| usage()),
            "--replay" => {
                o.replay.extend(args.by_ref().map(PathBuf::from));
            }
            _ => usage(),
        }
    }
    if o.targets.is_empty() {
        o.targets = TARGETS.iter().map(|s| s.to_string()).collect();
    }
    o
}

// ---------------------------------------------------------------------------------------------
// Deterministic randomness

/// SplitMix64: small, fast, and good enough to drive mutations.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// FNV-1a, to derive one stream per target from the seed.
fn hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

// ---------------------------------------------------------------------------------------------
// Seeds

/// One starting point: the file that is mutated, the file that is loaded (the same one, or the
/// `.obj` naming a mutated `.mtl`, or the `.gltf` of a mutated `.bin`) and the untouched files.
struct Seed {
    /// Where it came from, for messages.
    origin: String,
    /// Name of the mutated file in the scene folder.
    fuzzed: String,
    /// Name of the file given to `Scene::load`.
    scene: String,
    bytes: Vec<u8>,
    /// Other files of the scene folder, written once.
    siblings: Vec<(String, Vec<u8>)>,
}

/// Files larger than this are not used as seeds: small inputs mean many executions.
const MAX_SEED_BYTES: usize = 24 * 1024;

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn read(rel: &str) -> Vec<u8> {
    let p = scenes_dir().join(rel);
    std::fs::read(&p).unwrap_or_else(|e| panic!("seed {}: {e}", p.display()))
}

fn file_name(rel: &str) -> String {
    Path::new(rel)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

const CORNELL: [&str; 5] = ["Original", "Mirror", "Empty-CO", "Empty-RG", "Empty-White"];

/// glTF seeds: (JSON file, files it references).
const GLTF: [(&str, &[&str]); 14] = [
    ("gltf/Box/glTF/Box.gltf", &["Box0.bin"]),
    // Animated: a rotation channel (LINEAR), its keyframes in a second buffer.
    (
        "gltf/AnimatedTriangle/glTF/AnimatedTriangle.gltf",
        &["simpleTriangle.bin", "animation.bin"],
    ),
    // Animated, nested: translation and rotation channels three nodes deep, interleaved
    // vertices, keyframe times sharing one view at two offsets.
    (
        "gltf/BoxAnimated/glTF/BoxAnimated.gltf",
        &["BoxAnimated0.bin"],
    ),
    // Every interpolation (STEP, LINEAR, CUBICSPLINE) on every property: 34 KB as shipped,
    // 13 KB compacted.
    (
        "gltf/InterpolationTest/glTF/InterpolationTest.gltf",
        &["interpolation.bin", "l.jpg"],
    ),
    ("gltf/Box/glTF-Embedded/Box.gltf", &[]),
    (
        "gltf/BoxInterleaved/glTF/BoxInterleaved.gltf",
        &["BoxInterleaved.bin"],
    ),
    (
        "gltf/SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf",
        &["SimpleSparseAccessor.bin"],
    ),
    (
        "gltf/TriangleWithoutIndices/glTF/TriangleWithoutIndices.gltf",
        &["triangleWithoutIndices.bin"],
    ),
    ("gltf/Cameras/glTF/Cameras.gltf", &["simpleSquare.bin"]),
    (
        "gltf/SimpleInstancing/glTF/SimpleInstancing.gltf",
        &["SimpleInstancing_data.bin"],
    ),
    (
        "gltf/TextureCoordinateTest/glTF/TextureCoordinateTest.gltf",
        &["TextureCoordinateTest.bin", "TextureCoordinateTemplate.png"],
    ),
    // A skin: JOINTS_0/WEIGHTS_0, inverse bind matrices, joints animated.
    (
        "gltf/SimpleSkin/glTF/SimpleSkin.gltf",
        &[
            "skinGeometry.bin",
            "skinningData.bin",
            "inverseBindMatrices.bin",
            "skinAnimation.bin",
        ],
    ),
    // A Draco-compressed primitive (its stream in the .bin, which the `bin` target mutates).
    ("gltf/Box/glTF-Draco/Box.gltf", &["Box.bin"]),
    // Morph targets with mesh.weights and a weights channel.
    (
        "gltf/SimpleMorph/glTF/SimpleMorph.gltf",
        &["simpleMorphGeometry.bin", "simpleMorphAnimation.bin"],
    ),
];

/// A small OBJ using what the Cornell boxes do not: texture coordinates, normals, relative
/// indices, polygons, points and lines, groups, a texture and the raytree directives.
const FEATURES_OBJ: &str = "# raytree: attenuation 1 0 0.1\n# raytree: background 0.1 0.2 0.3\n\
mtllib features.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nv 0.5 0.5 1\n\
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nvn 0 0 -1\nusemtl tex\nf 1/1/1 2/2/1 3/3/1 4/4/1\n\
g fan\nusemtl glass\nf -5//-2 -4//-2 -3//-1 -2//-1 -1//-1\nusemtl nothing\nf 1 2 5\np 1\nl 1 2\n\
l 1 2 3\nf 1/1 2/2 5/3\n";

const FEATURES_MTL: &str = "newmtl tex\nKa 0.1 0.1 0.1\nKd 0.8 0.8 0.8\nKs 0.2 0.2 0.2\nNs 20\n\
map_Kd -bm 1 tex.png\nillum 2\nnewmtl glass\nKd 0 0 0\nKs 1 1 1\nNi 1.5\nd 0.1\nTr 0.9\n\
Tf 0.9 0.8 0.7\nKe 0 0 0\nillum 7\n";

/// A small glTF using what the sample models do not: lights, material extensions, texture
/// transforms, strips and fans, points, morph targets, a sparse accessor without a buffer view,
/// normalised integer attributes, a camera per type and `extras.raytree`.
fn features_gltf() -> Vec<u8> {
    let mut bin = Vec::new();
    for v in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    // 48: indices u8 0 1 2 3 (strip/fan), padded to 52.
    bin.extend_from_slice(&[0, 1, 2, 3]);
    // 52: normalised i8 normals (VEC3 padded to 4 bytes each), 16 bytes.
    for _ in 0..4 {
        bin.extend_from_slice(&[0, 0, 127, 0]);
    }
    // 68: normalised u16 texture coordinates, 16 bytes.
    for uv in [[0u16, 0], [65535, 0], [65535, 65535], [0, 65535]] {
        for c in uv {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    // 84: sparse indices (u8 2, padded) and one VEC3 value.
    bin.extend_from_slice(&[2, 0, 0, 0]);
    for c in [0.5f32, 0.5, 0.5] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    // 100: a 1×1 PNG would be nice, but the images below use a data URI.
    use base64::Engine as _;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
    let png_1x1 = "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8DwHwAFBQIAX8jx0gAAAABJRU5ErkJggg==";
    let doc = json!({
        "asset": {"version": "2.0", "extras": {"raytree": {"ambient": [0.1, 0.1, 0.1]}}},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior",
            "KHR_materials_volume", "KHR_materials_specular", "KHR_materials_emissive_strength",
            "KHR_texture_transform", "KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "point", "color": [1, 1, 1], "intensity": 10, "range": 100},
            {"type": "spot", "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}},
            {"type": "directional", "name": "sun"}
        ]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 3, 4], "extras": {"raytree": {"attenuation": [1, 0, 0.01], "background": [0, 0, 0]}}}],
        "nodes": [
            {"mesh": 0, "children": [1, 2], "translation": [0, 0, -1], "rotation": [0, 0, 0, 1], "scale": [1, 1, 1]},
            {"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0, 2, 0]},
            {"extensions": {"KHR_lights_punctual": {"light": 1}}, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,3,1]},
            {"extensions": {"KHR_lights_punctual": {"light": 2}}, "rotation": [-0.383, 0, 0, 0.924]},
            {"camera": 0, "children": [5], "translation": [0, 0, 5]},
            {"camera": 1, "mesh": 1}
        ],
        "cameras": [
            {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "aspectRatio": 1.5}},
            {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 100}}
        ],
        "meshes": [
            {"name": "strip", "primitives": [
                {"attributes": {"POSITION": 0, "NORMAL": 2, "TEXCOORD_0": 3}, "indices": 1, "mode": 5, "material": 0},
                {"attributes": {"POSITION": 0}, "indices": 1, "mode": 6, "material": 1,
                 "targets": [{"POSITION": 4}]},
                {"attributes": {"POSITION": 0}, "mode": 0}
            ]},
            {"primitives": [{"attributes": {"POSITION": 4}}]}
        ],
        "materials": [
            {"name": "textured", "pbrMetallicRoughness": {
                "baseColorFactor": [1, 0.5, 0.5, 1], "metallicFactor": 0.2, "roughnessFactor": 0.4,
                "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
                    "offset": [0.5, 0], "rotation": 0.3, "scale": [2, 2], "texCoord": 0}}}},
             "emissiveTexture": {"index": 0, "texCoord": 1}, "emissiveFactor": [1, 1, 1],
             "alphaMode": "MASK", "alphaCutoff": 0.3, "doubleSided": true,
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2}}},
            {"name": "glass", "alphaMode": "BLEND", "extensions": {
                "KHR_materials_transmission": {"transmissionFactor": 1},
                "KHR_materials_ior": {"ior": 1.33},
                "KHR_materials_volume": {"thicknessFactor": 0.1, "attenuationDistance": 2, "attenuationColor": [1, 0.9, 0.8]},
                "KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 1, 1]}}}
        ],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 33648, "wrapT": 33071}],
        "images": [{"uri": png_1x1, "name": "pixel"}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5121, "count": 4, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5120, "normalized": true, "count": 4, "type": "VEC3"},
            {"bufferView": 3, "componentType": 5123, "normalized": true, "count": 4, "type": "VEC2"},
            {"componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5],
             "sparse": {"count": 1,
                "indices": {"bufferView": 4, "componentType": 5121},
                "values": {"bufferView": 5}}}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48, "byteStride": 12},
            {"buffer": 0, "byteOffset": 48, "byteLength": 4},
            {"buffer": 0, "byteOffset": 52, "byteLength": 16, "byteStride": 4},
            {"buffer": 0, "byteOffset": 68, "byteLength": 16},
            {"buffer": 0, "byteOffset": 84, "byteLength": 1},
            {"buffer": 0, "byteOffset": 88, "byteLength": 12}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{b64}")}]
    });
    serde_json::to_vec_pretty(&doc).unwrap()
}

/// A GLB of `json` whose buffer 0 (if external) becomes the BIN chunk.
fn to_glb(json: &[u8], bin: Option<&[u8]>) -> Option<Vec<u8>> {
    let mut doc: Value = serde_json::from_slice(json).ok()?;
    let bin = match bin {
        Some(b) => {
            doc["buffers"][0].as_object_mut()?.remove("uri");
            Some(b)
        }
        None => None,
    };
    Some(glb_pack(&serde_json::to_vec(&doc).ok()?, bin))
}

fn glb_pack(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let mut chunks = Vec::new();
    let mut chunk = |kind: &[u8; 4], data: &[u8], pad: u8| {
        let padded = data.len().div_ceil(4) * 4;
        chunks.extend_from_slice(&(padded as u32).to_le_bytes());
        chunks.extend_from_slice(kind);
        chunks.extend_from_slice(data);
        chunks.resize(chunks.len() + padded - data.len(), pad);
    };
    chunk(b"JSON", json, b' ');
    if let Some(b) = bin {
        chunk(b"BIN\0", b, 0);
    }
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + chunks.len()) as u32).to_le_bytes());
    out.extend_from_slice(&chunks);
    out
}

/// The JSON and BIN chunks of a well-formed GLB (`None` once mutations broke the container).
fn glb_unpack(bytes: &[u8]) -> Option<(Vec<u8>, Option<Vec<u8>>)> {
    if bytes.get(..4)? != b"glTF" {
        return None;
    }
    let mut at = 12;
    let mut json = None;
    let mut bin = None;
    while at + 8 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().ok()?) as usize;
        let kind = &bytes[at + 4..at + 8];
        let data = bytes
            .get(at + 8..at.checked_add(8)?.checked_add(len)?)?
            .to_vec();
        match kind {
            b"JSON" => json = Some(data),
            b"BIN\0" => bin = Some(data),
            _ => {}
        }
        at += 8 + len;
    }
    Some((json?, bin))
}

/// The JSON without its indentation (keys sorted, numbers as serde_json writes them): the
/// same document in fewer bytes, so larger files fit [`MAX_SEED_BYTES`]. Bytes that are not
/// JSON are kept as they are.
fn compact_json(bytes: Vec<u8>) -> Vec<u8> {
    serde_json::from_slice::<serde_json::Value>(&bytes)
        .and_then(|v| serde_json::to_vec(&v))
        .unwrap_or(bytes)
}

fn seeds_for(target: &str) -> Vec<Seed> {
    let mut seeds = Vec::new();
    let tex_png = read("obj/utah-teapot/default.png");
    match target {
        "obj" | "mtl" => {
            for c in CORNELL {
                let obj = format!("CornellBox-{c}.obj");
                let mtl = format!("CornellBox-{c}.mtl");
                let obj_bytes = read(&format!("obj/cornell-box/{obj}"));
                let mtl_bytes = read(&format!("obj/cornell-box/{mtl}"));
                let (fuzzed, bytes, sibling) = if target == "obj" {
                    (obj.clone(), obj_bytes, (mtl, mtl_bytes))
                } else {
                    (mtl, mtl_bytes, (obj.clone(), obj_bytes))
                };
                seeds.push(Seed {
                    origin: format!("scenes/obj/cornell-box/{fuzzed}"),
                    fuzzed,
                    scene: obj,
                    bytes,
                    siblings: vec![sibling],
                });
            }
            let (fuzzed, bytes, sibling) = if target == "obj" {
                (
                    "features.obj",
                    FEATURES_OBJ.as_bytes(),
                    ("features.mtl", FEATURES_MTL.as_bytes()),
                )
            } else {
                (
                    "features.mtl",
                    FEATURES_MTL.as_bytes(),
                    ("features.obj", FEATURES_OBJ.as_bytes()),
                )
            };
            seeds.push(Seed {
                origin: format!("{fuzzed} (written by the fuzzer)"),
                fuzzed: fuzzed.into(),
                scene: "features.obj".into(),
                bytes: bytes.to_vec(),
                siblings: vec![
                    (sibling.0.into(), sibling.1.to_vec()),
                    ("tex.png".into(), tex_png.clone()),
                ],
            });
        }
        "gltf" | "glb" | "bin" => {
            for (json_rel, refs) in GLTF {
                let json = compact_json(read(json_rel));
                if json.len() > MAX_SEED_BYTES {
                    continue;
                }
                let dir = Path::new(json_rel).parent().unwrap();
                let refs: Vec<(String, Vec<u8>)> = refs
                    .iter()
                    .map(|r| (r.to_string(), read(&dir.join(r).to_string_lossy())))
                    .collect();
                let name = file_name(json_rel);
                let origin = format!("scenes/{json_rel}");
                match target {
                    "gltf" => seeds.push(Seed {
                        origin,
                        fuzzed: name.clone(),
                        scene: name,
                        bytes: json,
                        siblings: refs,
                    }),
                    "glb" => {
                        // The first .bin becomes the BIN chunk; images stay files.
                        let bin = refs.iter().find(|(n, _)| n.ends_with(".bin"));
                        let Some(glb) = to_glb(&json, bin.map(|(_, b)| b.as_slice())) else {
                            continue;
                        };
                        let others = refs
                            .iter()
                            .filter(|(n, _)| !n.ends_with(".bin"))
                            .cloned()
                            .collect();
                        let name = name.replace(".gltf", ".glb");
                        seeds.push(Seed {
                            origin: format!("{origin} packed as GLB"),
                            fuzzed: name.clone(),
                            scene: name,
                            bytes: glb,
                            siblings: others,
                        });
                    }
                    _ => {
                        for (i, (bin_name, bin)) in refs.iter().enumerate() {
                            if !bin_name.ends_with(".bin") {
                                continue;
                            }
                            let mut siblings: Vec<_> = refs
                                .iter()
                                .enumerate()
                                .filter(|&(j, _)| j != i)
                                .map(|(_, f)| f.clone())
                                .collect();
                            siblings.push((name.clone(), json.clone()));
                            seeds.push(Seed {
                                origin: format!("{origin}: {bin_name}"),
                                fuzzed: bin_name.clone(),
                                scene: name.clone(),
                                bytes: bin.clone(),
                                siblings,
                            });
                        }
                    }
                }
            }
            match target {
                "gltf" => seeds.push(Seed {
                    origin: "features.gltf (written by the fuzzer)".into(),
                    fuzzed: "features.gltf".into(),
                    scene: "features.gltf".into(),
                    bytes: features_gltf(),
                    siblings: Vec::new(),
                }),
                "glb" => {
                    seeds.push(Seed {
                        origin: "features.gltf as GLB (written by the fuzzer)".into(),
                        fuzzed: "features.glb".into(),
                        scene: "features.glb".into(),
                        bytes: to_glb(&features_gltf(), None).unwrap(),
                        siblings: Vec::new(),
                    });
                    seeds.push(Seed {
                        origin: "scenes/gltf/Box/glTF-Binary/Box.glb".into(),
                        fuzzed: "Box.glb".into(),
                        scene: "Box.glb".into(),
                        bytes: read("gltf/Box/glTF-Binary/Box.glb"),
                        siblings: Vec::new(),
                    });
                    // EXT_meshopt_compression streams (vertex and index codecs, quantized).
                    seeds.push(Seed {
                        origin: "scenes/gltf/Box/glTF-Meshopt/Box.glb".into(),
                        fuzzed: "Box-meshopt.glb".into(),
                        scene: "Box-meshopt.glb".into(),
                        bytes: read("gltf/Box/glTF-Meshopt/Box.glb"),
                        siblings: Vec::new(),
                    });
                }
                _ => {}
            }
        }
        "ktx2" => {
            for variant in ["etc1s", "uastc"] {
                let dir = format!("gltf/BoxTextured/glTF-KTX2-{variant}");
                seeds.push(Seed {
                    origin: format!("scenes/{dir}/CesiumLogoFlat.ktx2"),
                    fuzzed: "CesiumLogoFlat.ktx2".into(),
                    scene: "BoxTextured.gltf".into(),
                    bytes: read(&format!("{dir}/CesiumLogoFlat.ktx2")),
                    siblings: vec![
                        (
                            "BoxTextured.gltf".into(),
                            read(&format!("{dir}/BoxTextured.gltf")),
                        ),
                        (
                            "BoxTextured0.bin".into(),
                            read(&format!("{dir}/BoxTextured0.bin")),
                        ),
                    ],
                });
            }
        }
        "mesh" => {
            for (name, bytes) in mesh_seeds() {
                seeds.push(Seed {
                    origin: format!("{name} (written by the fuzzer)"),
                    fuzzed: name.clone(),
                    scene: name,
                    bytes,
                    siblings: Vec::new(),
                });
            }
        }
        _ => unreachable!(),
    }
    seeds
}

/// A unit cube as PLY (ASCII with colours and a list property, binary little- and
/// big-endian) and STL (binary and ASCII).
fn mesh_seeds() -> Vec<(String, Vec<u8>)> {
    let corners: Vec<[f32; 3]> = (0..8)
        .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let header = |format: &str, colours: bool| {
        let mut h = format!(
            "ply\nformat {format} 1.0\ncomment cube\nelement vertex 8\nproperty float x\n\
             property float y\nproperty float z\n"
        );
        if colours {
            h.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
        }
        h.push_str("element face 6\nproperty list uchar int vertex_indices\nend_header\n");
        h
    };
    let mut ascii = header("ascii", true);
    for (i, c) in corners.iter().enumerate() {
        ascii.push_str(&format!("{} {} {} {} 0 255\n", c[0], c[1], c[2], i * 30));
    }
    for q in &quads {
        ascii.push_str(&format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]));
    }
    let binary = |big: bool| {
        let mut b = header(
            if big {
                "binary_big_endian"
            } else {
                "binary_little_endian"
            },
            false,
        )
        .into_bytes();
        for c in &corners {
            for v in c {
                b.extend(if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
        }
        for q in &quads {
            b.push(4);
            for &i in q {
                b.extend(if big {
                    (i as i32).to_be_bytes()
                } else {
                    (i as i32).to_le_bytes()
                });
            }
        }
        b
    };
    let triangles: Vec<[usize; 3]> = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    let mut stl = vec![b' '; 80];
    stl.extend((triangles.len() as u32).to_le_bytes());
    let mut ascii_stl = String::from("solid cube\n");
    for t in &triangles {
        stl.extend([0u8; 12]);
        ascii_stl.push_str(" facet normal 0 0 0\n  outer loop\n");
        for &i in t {
            for v in corners[i] {
                stl.extend(v.to_le_bytes());
            }
            let c = corners[i];
            ascii_stl.push_str(&format!("   vertex {} {} {}\n", c[0], c[1], c[2]));
        }
        stl.extend([0u8; 2]);
        ascii_stl.push_str("  endloop\n endfacet\n");
    }
    ascii_stl.push_str("endsolid cube\n");
    vec![
        ("cube.ply".into(), ascii.into_bytes()),
        ("cube-le.ply".into(), binary(false)),
        ("cube-be.ply".into(), binary(true)),
        ("cube.stl".into(), stl),
        ("cube-ascii.stl".into(), ascii_stl.into_bytes()),
    ]
}

// ---------------------------------------------------------------------------------------------
// Mutations

/// Numbers that sit on the edges loaders get wrong: signs, zero, type limits, f32 overflow and
/// underflow, non-finite values, glTF enums.
const EXTREME_NUMBERS: &[&str] = &[
    "-1",
    "0",
    "1",
    "2",
    "3",
    "-2",
    "4",
    "12",
    "255",
    "256",
    "65535",
    "65536",
    "2147483647",
    "2147483648",
    "-2147483649",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775809",
    "18446744073709551615",
    "99999999999999999999",
    "1e39",
    "-1e39",
    "1e308",
    "1e309",
    "3.4028235e38",
    "1e-45",
    "1e-320",
    "-0",
    "0.5",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "5120",
    "5121",
    "5123",
    "5125",
    "5126",
    "252",
];

/// Bytes worth inserting into text formats: structure characters and separators.
const TEXT_BYTES: &[u8] = b"{}[]\",:-+./\\ \n\t0123456789eE#%\0\xff";

/// Words worth swapping in: keywords of the formats.
const WORDS: &[&str] = &[
    "v ",
    "vt ",
    "vn ",
    "f ",
    "l ",
    "p ",
    "g ",
    "o ",
    "usemtl ",
    "mtllib ",
    "newmtl ",
    "map_Kd ",
    "illum ",
    "Tf ",
    "Tr ",
    "d ",
    "Ni ",
    "# raytree: ",
    "attenuation ",
    "\"bufferView\":",
    "\"byteOffset\":",
    "\"byteStride\":",
    "\"count\":",
    "\"sparse\":",
    "\"children\":",
    "\"mode\":",
    "\"uri\":",
    "\"../x.bin\"",
    "\"/etc/passwd\"",
    "\"data:,\"",
];

/// Strings for JSON string values.
const STRINGS: &[&str] = &[
    "",
    "../x.bin",
    "/etc/passwd",
    "file:///etc/passwd",
    "C:/x.bin",
    "data:,",
    "data:;base64,AAAA",
    "data:application/octet-stream;base64,@@",
    "%",
    "%zz",
    "a%00b",
    "%2E%2E/x",
    ".",
    "SCALAR",
    "VEC2",
    "VEC3",
    "VEC4",
    "MAT2",
    "MAT4",
    "perspective",
    "orthographic",
    "point",
    "spot",
    "directional",
    "OPAQUE",
    "MASK",
    "BLEND",
    "KHR_mesh_quantization",
    "EXT_mesh_gpu_instancing",
    "KHR_texture_transform",
    "KHR_draco_mesh_compression",
    "POSITION",
    "NORMAL",
    "TEXCOORD_0",
    "2.0",
    "1.0",
];

/// Keys a mutation may add to an object.
const KEYS: &[&str] = &[
    "bufferView",
    "byteOffset",
    "byteStride",
    "byteLength",
    "count",
    "componentType",
    "normalized",
    "type",
    "sparse",
    "indices",
    "values",
    "children",
    "mesh",
    "camera",
    "skin",
    "matrix",
    "translation",
    "rotation",
    "scale",
    "mode",
    "material",
    "targets",
    "attributes",
    "uri",
    "buffer",
    "source",
    "sampler",
    "index",
    "texCoord",
    "extensions",
    "extras",
    "raytree",
    "perspective",
    "orthographic",
    "light",
    "scene",
    "nodes",
];

fn json_number(rng: &mut Rng) -> Value {
    match rng.below(12) {
        0 => json!(-1),
        1 => json!(0),
        2 => json!(1),
        3 => json!(2147483648u64),
        4 => json!(4294967296u64),
        5 => json!(u64::MAX),
        6 => json!(1e39),
        7 => json!(-1e39),
        8 => json!(1e-45),
        9 => json!(rng.below(8)),
        10 => json!(0.5),
        _ => json!(i64::MIN),
    }
}

fn json_small(rng: &mut Rng) -> Value {
    match rng.below(9) {
        0 => Value::Null,
        1 => json!(""),
        2 => json!([]),
        3 => json!({}),
        4 => json!([0]),
        5 => json!([0, 0]),
        6 => json!(true),
        7 => json!(*rng.pick(STRINGS)),
        _ => json_number(rng),
    }
}

fn count_nodes(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count_nodes).sum(),
        Value::Object(o) => o.values().map(count_nodes).sum(),
        _ => 0,
    }
}

/// A copy of the `k`-th value of `v` in pre-order.
fn nth(v: &Value, k: &mut usize) -> Option<Value> {
    if *k == 0 {
        return Some(v.clone());
    }
    *k -= 1;
    match v {
        Value::Array(a) => a.iter().find_map(|c| nth(c, k)),
        Value::Object(o) => o.values().find_map(|c| nth(c, k)),
        _ => None,
    }
}

/// Applies `edit` to the `k`-th value of `v` in pre-order; false if there are fewer.
fn edit_nth(v: &mut Value, k: &mut usize, edit: &mut dyn FnMut(&mut Value)) -> bool {
    if *k == 0 {
        edit(v);
        return true;
    }
    *k -= 1;
    match v {
        Value::Array(a) => a.iter_mut().any(|c| edit_nth(c, k, edit)),
        Value::Object(o) => o.values_mut().any(|c| edit_nth(c, k, edit)),
        _ => false,
    }
}

/// One edit of a parsed JSON document.
fn mutate_json(rng: &mut Rng, doc: &mut Value) {
    let n = count_nodes(doc);
    let donor = nth(doc, &mut rng.below(n)).unwrap_or(Value::Null);
    let mut k = rng.below(n);
    edit_nth(doc, &mut k, &mut |target| {
        edit_value(rng, target, donor.clone())
    });
}

fn edit_value(rng: &mut Rng, target: &mut Value, donor: Value) {
    match (rng.below(4), &mut *target) {
        (0, _) => *target = donor,
        (1, _) => *target = json_small(rng),
        (_, Value::Number(_)) => *target = json_number(rng),
        (_, Value::String(_)) => *target = json!(*rng.pick(STRINGS)),
        (_, Value::Bool(b)) => *b = !*b,
        (_, Value::Array(a)) => match rng.below(4) {
            0 if !a.is_empty() => {
                a.remove(rng.below(a.len()));
            }
            1 if !a.is_empty() => {
                let e = a[rng.below(a.len())].clone();
                a.insert(rng.below(a.len() + 1), e);
            }
            2 => a.clear(),
            _ => a.push(json_small(rng)),
        },
        (_, Value::Object(o)) => {
            if !o.is_empty() && rng.chance(2) {
                let key = o.keys().nth(rng.below(o.len())).unwrap().clone();
                o.remove(&key);
            } else {
                let value = if rng.chance(2) {
                    donor
                } else {
                    json_small(rng)
                };
                o.insert(rng.pick(KEYS).to_string(), value);
            }
        }
        (_, Value::Null) => *target = json_small(rng),
    }
}

/// Byte ranges of the numbers in a text: runs of `[0-9.eE+-]` holding a digit, or `nan`/`inf`.
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let is_num = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'+' | b'-');
    let mut i = 0;
    while i < text.len() {
        let start = i;
        if is_num(text[i]) && (i == 0 || !text[i - 1].is_ascii_alphabetic()) {
            while i < text.len() && is_num(text[i]) {
                i += 1;
            }
            if text[start..i].iter().any(u8::is_ascii_digit) {
                spans.push((start, i));
            }
        } else {
            i += 1;
        }
    }
    spans
}

/// Interesting 32-bit patterns for binary data: counts, offsets, indices and float specials.
const WORDS32: &[u32] = &[
    0,
    1,
    2,
    3,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x7fc0_0000, // f32 NaN
    0x7f80_0000, // f32 +inf
    0xff80_0000, // f32 -inf
    0x0000_0001, // f32 smallest subnormal
    0x7f7f_ffff, // f32::MAX
    0x3f80_0000, // 1.0
    0xbf80_0000, // -1.0
];

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Text,
    Json,
    Glb,
    Binary,
}

fn format_of(target: &str) -> Format {
    match target {
        "obj" | "mtl" => Format::Text,
        "gltf" => Format::Json,
        "glb" => Format::Glb,
        _ => Format::Binary,
    }
}

/// One raw edit of a byte string; `other` is another seed for splicing.
fn mutate_bytes(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8], text: bool) {
    let len = data.len();
    match rng.below(if text { 10 } else { 8 }) {
        0 if len > 0 => {
            let i = rng.below(len);
            data[i] ^= 1 << rng.below(8);
        }
        1 => {
            let b = if text && rng.chance(2) {
                *rng.pick(TEXT_BYTES)
            } else {
                rng.below(256) as u8
            };
            data.insert(rng.below(len + 1), b);
        }
        2 if len > 0 => {
            let i = rng.below(len);
            let n = 1 + rng.below(16.min(len - i));
            data.drain(i..i + n);
        }
        3 if len > 0 => data.truncate(rng.below(len)),
        4 if !other.is_empty() => {
            // Splice: a chunk of another seed, inserted or written over this one.
            let a = rng.below(other.len());
            let n = 1 + rng.below((other.len() - a).min(256));
            let chunk = &other[a..a + n];
            let at = rng.below(len + 1);
            if rng.chance(2) {
                data.splice(at..at, chunk.iter().copied());
            } else {
                let end = (at + n).min(len);
                data.splice(at..end, chunk.iter().copied());
            }
        }
        5 if len > 0 => {
            // Duplicate a chunk (a line, an array element...).
            let a = rng.below(len);
            let n = 1 + rng.below((len - a).min(128));
            let chunk = data[a..a + n].to_vec();
            let at = rng.below(len + 1);
            data.splice(at..at, chunk);
        }
        6 | 7 if !text && len >= 4 => {
            let i = if rng.chance(2) {
                rng.below(len / 4) * 4
            } else {
                rng.below(len - 3)
            };
            let w = *rng.pick(WORDS32);
            data[i..i + 4].copy_from_slice(&w.to_le_bytes());
        }
        6..=8 => {
            let spans = number_spans(data);
            if !spans.is_empty() {
                let (a, b) = *rng.pick(&spans);
                data.splice(a..b, rng.pick(EXTREME_NUMBERS).bytes());
            }
        }
        9 => {
            let at = rng.below(len + 1);
            data.splice(at..at, rng.pick(WORDS).bytes());
        }
        _ => {}
    }
}

fn mutate(rng: &mut Rng, seed: &Seed, other: &Seed, format: Format) -> Vec<u8> {
    let mut data = seed.bytes.clone();
    for _ in 0..1 + rng.below(4) {
        match format {
            Format::Text | Format::Binary => {
                mutate_bytes(rng, &mut data, &other.bytes, format == Format::Text)
            }
            Format::Json => {
                if rng.chance(2) {
                    if let Ok(mut doc) = serde_json::from_slice::<Value>(&data) {
                        mutate_json(rng, &mut doc);
                        data = serde_json::to_vec(&doc).unwrap();
                        continue;
                    }
                }
                mutate_bytes(rng, &mut data, &other.bytes, true)
            }
            Format::Glb => {
                // Mostly edit the JSON chunk and repack (lengths stay right), else the raw bytes.
                if rng.below(3) > 0 {
                    if let Some((json, bin)) = glb_unpack(&data) {
                        let json = match serde_json::from_slice::<Value>(&json) {
                            Ok(mut doc) if rng.chance(2) => {
                                mutate_json(rng, &mut doc);
                                serde_json::to_vec(&doc).unwrap()
                            }
                            _ => {
                                let mut j = json;
                                mutate_bytes(rng, &mut j, &other.bytes, true);
                                j
                            }
                        };
                        let bin = bin.map(|mut b| {
                            if rng.chance(3) {
                                mutate_bytes(rng, &mut b, &[], false);
                            }
                            b
                        });
                        data = glb_pack(&json, bin.as_deref());
                        continue;
                    }
                }
                mutate_bytes(rng, &mut data, &other.bytes, false)
            }
        }
    }
    data
}

// ---------------------------------------------------------------------------------------------
// Running

/// The message and backtrace of the last panic, recorded by the hook.
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// What the watchdog watches: when the current execution started and where its input is.
#[derive(Default)]
struct Current {
    started: Option<Instant>,
    dir: PathBuf,
    scene: String,
    what: String,
}

/// Peak resident set size of this process in MiB (Linux; 0 elsewhere).
fn peak_rss_mb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb / 1024)
}

/// Copies the input folder to the crash folder with a README; returns the saved scene path.
fn save(crashes: &Path, dir: &Path, scene: &str, name: &str, report: &str) -> PathBuf {
    let out = crashes.join(name);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("create the crash folder");
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.path().is_file() {
                let _ = std::fs::copy(e.path(), out.join(e.file_name()));
            }
        }
    }
    let scene_path = out.join(scene);
    let readme = format!(
        "{report}\n\nReproduce:\n  cargo run --example fuzz_loaders -- --replay {}\n  \
         cargo run -- info {}\n",
        scene_path.display(),
        scene_path.display()
    );
    std::fs::write(out.join("README.txt"), readme).expect("write the crash README");
    scene_path
}

/// Loads `path` as the binary would; `Err` holds the panic message.
fn load(path: &Path) -> Result<Result<Scene, String>, String> {
    *LAST_PANIC.lock().unwrap() = None;
    match catch_unwind(AssertUnwindSafe(|| Scene::load(path))) {
        Ok(r) => Ok(r.map_err(|e| e.to_string())),
        Err(_) => Err(LAST_PANIC
            .lock()
            .unwrap()
            .take()
            .unwrap_or_else(|| "panic without a message".into())),
    }
}

fn replay(files: &[PathBuf]) -> i32 {
    let mut status = 0;
    for f in files {
        match load(f) {
            Ok(Ok(s)) => println!(
                "{}: loaded, {} triangles, {} warnings",
                f.display(),
                s.rendered_triangle_count(),
                s.warnings.messages.len()
            ),
            Ok(Err(e)) => println!("{}: error: {e}", f.display()),
            Err(p) => {
                println!("{}: PANIC: {p}", f.display());
                status = 1;
            }
        }
    }
    status
}

#[derive(Default)]
struct Tally {
    executions: u64,
    loaded: u64,
    errors: u64,
    slowest: Duration,
}

fn main() {
    let options = parse_options();
    std::panic::set_hook(Box::new(|info| {
        let bt = std::backtrace::Backtrace::force_capture();
        *LAST_PANIC.lock().unwrap() = Some(format!("{info}\n\nbacktrace:\n{bt}"));
    }));
    if !options.replay.is_empty() {
        std::process::exit(replay(&options.replay));
    }

    // Every execution rewrites a file: in memory (tmpfs) that is twenty times faster than on a
    // disk file system.
    let work = tempfile::Builder::new()
        .prefix("fuzz_loaders")
        .tempdir_in("/dev/shm")
        .or_else(|_| tempfile::tempdir())
        .expect("a temporary folder");
    let targets: Vec<(String, Vec<Seed>)> = options
        .targets
        .iter()
        .map(|t| (t.clone(), seeds_for(t)))
        .collect();
    // One folder per seed, siblings written once; only the fuzzed file is rewritten.
    for (t, seeds) in &targets {
        for (i, s) in seeds.iter().enumerate() {
            let dir = work.path().join(format!("{t}-{i}"));
            std::fs::create_dir_all(&dir).unwrap();
            for (name, bytes) in &s.siblings {
                std::fs::write(dir.join(name), bytes).unwrap();
            }
        }
    }
    // An allocation failure aborts the process before anything can be saved: the input being
    // loaded is then the one `current` names (the folder is left behind by an abort).
    let current_file = work.path().join("current");
    let seed_count: usize = targets.iter().map(|(_, s)| s.len()).sum();
    println!(
        "fuzz_loaders: seed {}, up to {} executions or {} s over {} ({seed_count} seeds)",
        options.seed,
        options.runs,
        options.seconds,
        options.targets.join(", ")
    );
    println!(
        "inputs under {} (after an abort, {} names the last one)",
        work.path().display(),
        current_file.display()
    );

    // The seeds themselves should load: one that is refused as it is explores little.
    let mut refused = 0;
    for (t, seeds) in &targets {
        for (i, s) in seeds.iter().enumerate() {
            let dir = work.path().join(format!("{t}-{i}"));
            std::fs::write(dir.join(&s.fuzzed), &s.bytes).unwrap();
            match load(&dir.join(&s.scene)) {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    refused += 1;
                    println!("  note: seed {} is refused as it is: {e}", s.origin);
                }
                Err(p) => {
                    eprintln!("PANIC loading the unmodified seed {}:\n{p}", s.origin);
                    std::process::exit(1);
                }
            }
        }
    }
    println!(
        "{} of {seed_count} seeds load unmodified",
        seed_count - refused
    );

    let current = Arc::new(Mutex::new(Current::default()));
    {
        // The watchdog: a load that hangs cannot be interrupted, so save its input and exit.
        let current = Arc::clone(&current);
        let crashes = options.crashes.clone();
        let limit = Duration::from_secs_f64(options.hang_seconds);
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(100));
            let c = current.lock().unwrap();
            if let Some(t) = c.started {
                if t.elapsed() > limit {
                    let report = format!("HANG: {} took more than {limit:?}", c.what);
                    let saved = save(&crashes, &c.dir, &c.scene, "hang", &report);
                    eprintln!("{report}\ninput saved: {}", saved.display());
                    std::process::exit(1);
                }
            }
        });
    }

    let start = Instant::now();
    let deadline = start + Duration::from_secs_f64(options.seconds);
    let mut rngs: Vec<Rng> = targets
        .iter()
        .map(|(t, _)| Rng::new(options.seed ^ hash(t)))
        .collect();
    let mut tallies: BTreeMap<String, Tally> = BTreeMap::new();
    let mut total = 0u64;
    let mut failure: Option<(String, PathBuf)> = None;
    'outer: while total < options.runs && Instant::now() < deadline {
        for (ti, (t, seeds)) in targets.iter().enumerate() {
            if total >= options.runs {
                break;
            }
            let rng = &mut rngs[ti];
            let si = rng.below(seeds.len());
            let seed = &seeds[si];
            let other = &seeds[rng.below(seeds.len())];
            let input = mutate(rng, seed, other, format_of(t));
            let dir = work.path().join(format!("{t}-{si}"));
            std::fs::write(dir.join(&seed.fuzzed), &input).unwrap();
            let scene_path = dir.join(&seed.scene);
            let what = format!(
                "{t} execution {total} from {} → {}",
                seed.origin, seed.scene
            );
            std::fs::write(&current_file, format!("{}\n{what}\n", scene_path.display())).unwrap();
            {
                let mut c = current.lock().unwrap();
                c.started = Some(Instant::now());
                c.dir = dir.clone();
                c.scene = seed.scene.clone();
                c.what = what.clone();
            }
            let began = Instant::now();
            let result = load(&scene_path);
            let took = began.elapsed();
            current.lock().unwrap().started = None;
            total += 1;
            let tally = tallies.entry(t.clone()).or_default();
            tally.executions += 1;
            tally.slowest = tally.slowest.max(took);
            let problem = match result {
                Ok(Ok(_)) => {
                    tally.loaded += 1;
                    None
                }
                Ok(Err(e)) => {
                    tally.errors += 1;
                    // Every message names the file it is about.
                    (!e.contains(&*scene_path.to_string_lossy()))
                        .then(|| format!("ERROR WITHOUT THE FILE NAME in {what}: {e}"))
                }
                Err(panic) => Some(format!("PANIC in {what}:\n{panic}")),
            };
            let problem = problem.or_else(|| {
                let rss = peak_rss_mb();
                (rss > options.max_rss_mb).then(|| {
                    format!(
                        "MEMORY: peak RSS {rss} MiB > {} MiB after {what}",
                        options.max_rss_mb
                    )
                })
            });
            if let Some(report) = problem {
                let name = format!("{t}-seed{}-exec{total}", options.seed);
                let saved = save(&options.crashes, &dir, &seed.scene, &name, &report);
                failure = Some((report, saved));
                break 'outer;
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let mut out = std::io::stdout().lock();
    for (t, tally) in &tallies {
        let _ = writeln!(
            out,
            "  {t:5} {:8} executions ({} loaded, {} errors), slowest {:.1} ms",
            tally.executions,
            tally.loaded,
            tally.errors,
            tally.slowest.as_secs_f64() * 1e3
        );
    }
    let _ = writeln!(
        out,
        "{total} executions in {seconds:.1} s ({:.0}/s), peak RSS {} MiB",
        total as f64 / seconds.max(1e-9),
        peak_rss_mb()
    );
    match failure {
        None => {
            let _ = writeln!(out, "no crash");
        }
        Some((report, saved)) => {
            let _ = out.flush();
            eprintln!("{report}\ninput saved: {}", saved.display());
            std::process::exit(1);
        }
    }
}

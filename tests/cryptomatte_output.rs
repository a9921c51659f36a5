//! Cryptomatte in raytree's EXR, read the way a compositor's decoder reads it (written here
//! from the specification, not from raytree's writer): the manifest names each id, a name's
//! matte at a pixel is the sum of the coverages of the rank slots holding its id.

mod common;

use std::collections::{HashMap, HashSet};
use std::path::Path;

use exr::prelude::{read_all_flat_layers_from_file, AttributeValue, FlatSamples};

const LAYERS: [&str; 3] = ["CryptoObject", "CryptoMaterial", "CryptoAsset"];

/// One (id, coverage) slot of a rank, per pixel: id bits and coverages.
type Slot = (Vec<u32>, Vec<f32>);

struct Decoded {
    alpha: Vec<f32>,
    object_id: Vec<u32>,
    /// layer → name → id bits (from the manifest).
    manifests: HashMap<String, HashMap<String, u32>>,
    /// layer → rank slots, in rank order.
    slots: HashMap<String, Vec<Slot>>,
    /// The file's header attribute names.
    attribute_names: Vec<String>,
}

fn murmur3(bytes: &[u8]) -> u32 {
    // MurmurHash3_x86_32, seed 0 (Appleby's reference), for the layer keys: written here
    // again on purpose, so that the decoder shares no code with the writer it checks.
    let (c1, c2) = (0xcc9e_2d51u32, 0x1b87_3593u32);
    let mut h = 0u32;
    let mut chunks = bytes.chunks_exact(4);
    for b in &mut chunks {
        let k = u32::from_le_bytes([b[0], b[1], b[2], b[3]])
            .wrapping_mul(c1)
            .rotate_left(15)
            .wrapping_mul(c2);
        h = (h ^ k)
            .rotate_left(13)
            .wrapping_mul(5)
            .wrapping_add(0xe654_6b64);
    }
    let mut k = 0u32;
    for (i, &b) in chunks.remainder().iter().enumerate() {
        k |= u32::from(b) << (8 * i);
    }
    if !chunks.remainder().is_empty() {
        h ^= k.wrapping_mul(c1).rotate_left(15).wrapping_mul(c2);
    }
    h ^= bytes.len() as u32;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    h = h.wrapping_mul(0xc2b2_ae35);
    h ^ (h >> 16)
}

fn decode(path: &Path) -> Decoded {
    let image = read_all_flat_layers_from_file(path).unwrap();
    assert_eq!(image.layer_data.len(), 1);
    let layer = &image.layer_data[0];
    let find = |name: &str| {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| &c.sample_data)
    };
    let f32s = |name: &str| match find(name) {
        Some(FlatSamples::F32(v)) => v.clone(),
        other => panic!("{name}: {other:?} (id channels must be f32)"),
    };
    let alpha = match find("A") {
        Some(FlatSamples::F32(v)) => v.clone(),
        Some(FlatSamples::F16(v)) => v.iter().map(|h| h.to_f32()).collect(),
        other => panic!("A: {other:?}"),
    };
    let object_id = match find("objectId") {
        Some(FlatSamples::U32(v)) => v.clone(),
        _ => Vec::new(),
    };
    let mut texts: HashMap<String, String> = HashMap::new();
    for (name, value) in layer.attributes.other.iter() {
        if let AttributeValue::Text(t) = value {
            texts.insert(
                name.to_string(),
                String::from_utf8_lossy(t.as_slice()).into_owned(),
            );
        }
    }
    let mut manifests = HashMap::new();
    let mut slots = HashMap::new();
    for l in LAYERS {
        let key = format!("{:08x}", murmur3(l.as_bytes()))[..7].to_string();
        let attr = |field: &str| texts.get(&format!("cryptomatte/{key}/{field}")).cloned();
        assert_eq!(
            attr("name").as_deref(),
            Some(l),
            "layer {l} under key {key}"
        );
        assert_eq!(attr("hash").as_deref(), Some("MurmurHash3_32"));
        assert_eq!(attr("conversion").as_deref(), Some("uint32_to_float32"));
        let manifest: serde_json::Value = serde_json::from_str(&attr("manifest").unwrap()).unwrap();
        let manifest: HashMap<String, u32> = manifest
            .as_object()
            .unwrap()
            .iter()
            .map(|(n, h)| {
                (
                    n.clone(),
                    u32::from_str_radix(h.as_str().unwrap(), 16).unwrap(),
                )
            })
            .collect();
        manifests.insert(l.to_string(), manifest);
        let mut s = Vec::new();
        for rank in 0..3 {
            let c = |ch: &str| f32s(&format!("{l}{rank:02}.{ch}"));
            s.push((c("R").iter().map(|v| v.to_bits()).collect(), c("G")));
            s.push((c("B").iter().map(|v| v.to_bits()).collect(), c("A")));
        }
        // Numbered without gaps: no rank 03.
        assert!(find(&format!("{l}03.R")).is_none());
        slots.insert(l.to_string(), s);
    }
    Decoded {
        alpha,
        object_id,
        manifests,
        slots,
        attribute_names: texts.keys().cloned().collect(),
    }
}

impl Decoded {
    /// The matte of `name` in `layer`, per pixel.
    fn matte(&self, layer: &str, name: &str) -> Vec<f32> {
        let id = self.manifests[layer][name];
        let slots = &self.slots[layer];
        (0..self.alpha.len())
            .map(|p| {
                slots
                    .iter()
                    .filter(|(ids, _)| ids[p] == id)
                    .map(|(_, c)| c[p])
                    .sum()
            })
            .collect()
    }
}

fn render(dir: &Path, extra: &[&str]) -> Decoded {
    decode(&render_file(dir, extra))
}

/// Renders MetalRoughSpheresNoTextures at 64×64 with every AOV into `dir`; the file's path.
fn render_file(dir: &Path, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join("crypto.exr");
    let model = common::scene_path(
        "gltf/MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf",
    );
    let mut args = vec![
        "render",
        model.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "64",
        "--aov",
        "all",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = common::raytree(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    out
}

#[test]
fn at_one_sample_each_objects_matte_is_its_object_id_mask() {
    let dir = tempfile::tempdir().unwrap();
    let d = render(dir.path(), &["--spp", "1"]);
    let mut ids_seen = HashSet::new();
    for name in d.manifests["CryptoObject"].keys() {
        let matte = d.matte("CryptoObject", name);
        let ids: HashSet<u32> = (0..matte.len())
            .filter(|&p| matte[p] > 0.0)
            .map(|p| d.object_id[p])
            .collect();
        assert_eq!(ids.len(), 1, "{name}: one object id, got {ids:?}");
        let id = *ids.iter().next().unwrap();
        assert!(
            id != 0 && ids_seen.insert(id),
            "{name}: object id {id} twice"
        );
        for (p, (&m, &o)) in matte.iter().zip(&d.object_id).enumerate() {
            let want = if o == id { 1.0 } else { 0.0 };
            assert_eq!(m, want, "{name} at pixel {p}");
        }
    }
    // Every object seen has a name in the manifest, and the manifest only names those seen.
    let seen: HashSet<u32> = d.object_id.iter().copied().filter(|&i| i != 0).collect();
    assert_eq!(ids_seen, seen);
}

#[test]
fn at_sixteen_samples_mattes_are_antialiased_and_sum_to_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let d = render(dir.path(), &["--spp", "16", "--half"]);
    let mut fractional = 0;
    for layer in LAYERS {
        let slots = &d.slots[layer];
        let known: HashSet<u32> = d.manifests[layer].values().copied().collect();
        let mut named = HashSet::new();
        for p in 0..d.alpha.len() {
            let mut total = 0.0;
            let mut previous = f32::INFINITY;
            for (ids, cov) in slots {
                if cov[p] == 0.0 {
                    assert_eq!(ids[p], 0, "{layer} pixel {p}: an empty slot has id 0");
                    continue;
                }
                assert!(
                    known.contains(&ids[p]),
                    "{layer} pixel {p}: id not in the manifest"
                );
                assert!(f32::from_bits(ids[p]).is_normal());
                assert!(cov[p] <= previous, "{layer} pixel {p}: ranks by coverage");
                previous = cov[p];
                total += cov[p];
                named.insert(ids[p]);
            }
            // --half rounds alpha to f16; the coverages are f32.
            let a = d.alpha[p];
            assert!(
                (total - a).abs() <= 1e-3,
                "{layer} pixel {p}: {total} vs alpha {a}"
            );
            if layer == "CryptoObject" && total > 0.0 && total < 1.0 {
                fractional += 1;
            }
        }
        assert_eq!(
            named, known,
            "{layer}: the manifest names exactly the ids present"
        );
    }
    assert!(fractional > 20, "{fractional} anti-aliased edge pixels");
    // Metadata keys exactly `cryptomatte/<key>/<field>`, no prefix: 3 layers × 4 fields.
    let crypto: Vec<&String> = d
        .attribute_names
        .iter()
        .filter(|n| n.contains("cryptomatte"))
        .collect();
    assert_eq!(crypto.len(), 12, "{crypto:?}");
    assert!(crypto.iter().all(
        |n| n.starts_with("cryptomatte/") && n.split('/').nth(1).is_some_and(|k| k.len() == 7)
    ));
}

#[test]
fn blenders_cryptomatte_node_extracts_the_same_mattes() {
    // A real compositor as the judge: Blender's Cryptomatte node (Python module from PyPI)
    // must pick, for an object and for a material, the matte our own decoder reads, at 16 spp
    // (anti-aliased edges). Measured: identical to the last bit (max difference 0).
    if !common::python_has("bpy") {
        eprintln!(
            "Blender's Python module (pip install bpy) is not installed: Blender check skipped"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = render_file(dir.path(), &["--spp", "16"]);
    let d = decode(&file);
    for (layer, name) in [("CryptoObject", "g_m0%_r0%"), ("CryptoMaterial", "mat_55")] {
        let ours = d.matte(layer, name);
        assert!(
            ours.iter().any(|&m| m > 0.0 && m < 1.0),
            "{name}: an anti-aliased matte"
        );
        let out = dir.path().join(format!("blender-{layer}.exr"));
        let args = [
            file.as_os_str(),
            layer.as_ref(),
            name.as_ref(),
            "64".as_ref(),
            "64".as_ref(),
        ];
        common::run_blender_script("cryptomatte.py", &[&args[..], &[out.as_os_str()]].concat());
        let image = read_all_flat_layers_from_file(&out).unwrap();
        let r = image.layer_data[0]
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == "R")
            .expect("Blender's R");
        let theirs: Vec<f32> = match &r.sample_data {
            FlatSamples::F32(v) => v.clone(),
            FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
            other => panic!("{other:?}"),
        };
        let worst = ours
            .iter()
            .zip(&theirs)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(
            worst <= 1e-6,
            "{layer} {name}: Blender's matte differs by {worst}"
        );
    }
}

#[test]
fn asset_mattes_are_the_root_nodes_holding_the_objects() {
    // CryptoAsset groups objects by the glTF file's root nodes. At 1 spp a pixel's asset is the
    // root its object (objectId = placement in traversal order, from 1) hangs under, which is
    // read here from the JSON.
    let dir = tempfile::tempdir().unwrap();
    let d = render(dir.path(), &["--spp", "1"]);
    let model = common::scene_path(
        "gltf/MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf",
    );
    let gltf: serde_json::Value = serde_json::from_slice(&std::fs::read(model).unwrap()).unwrap();
    fn under(gltf: &serde_json::Value, node: u64, root: &str, out: &mut Vec<String>) {
        let n = &gltf["nodes"][node as usize];
        if n.get("mesh").is_some() {
            out.push(root.to_string());
        }
        for c in n["children"].as_array().into_iter().flatten() {
            under(gltf, c.as_u64().unwrap(), root, out);
        }
    }
    let mut root_of_object = Vec::new();
    for r in gltf["scenes"][0]["nodes"].as_array().unwrap() {
        let r = r.as_u64().unwrap();
        let name = gltf["nodes"][r as usize]["name"].as_str().unwrap();
        under(&gltf, r, name, &mut root_of_object);
    }
    let assets = &d.manifests["CryptoAsset"];
    assert!(assets.contains_key("Gray Spheres") && assets.contains_key("Golden Spheres"));
    let mattes: HashMap<&str, Vec<f32>> = assets
        .keys()
        .map(|n| (n.as_str(), d.matte("CryptoAsset", n)))
        .collect();
    for (p, &o) in d.object_id.iter().enumerate() {
        for (name, m) in &mattes {
            let want = o != 0 && root_of_object[o as usize - 1] == *name;
            assert_eq!(m[p], f32::from(u8::from(want)), "{name} at pixel {p}");
        }
    }
}

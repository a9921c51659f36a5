//! raytree's Cryptomatte naming (ids, layer keys, manifests) held against real files other
//! renderers wrote: the Cryptomatte repository's sample images (tests/data/cryptomatte, BSD
//! 3-clause), read with the `exr` crate as a compositor reads them.

use std::collections::HashMap;
use std::path::Path;

use exr::prelude::{read_all_flat_layers_from_file, AttributeValue, FlatSamples};
use raytree::film::cryptomatte::{layer_key, CryptoId};

/// The `cryptomatte/<key>/<field>` attributes of the file's first part: key → field → text.
fn crypto_attributes(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let image = read_all_flat_layers_from_file(path).unwrap();
    let mut out: HashMap<String, HashMap<String, String>> = HashMap::new();
    let attributes = image.layer_data[0]
        .attributes
        .other
        .iter()
        .chain(&image.attributes.other);
    for (name, value) in attributes {
        let name = name.to_string();
        let Some(rest) = name.strip_prefix("cryptomatte/") else {
            continue;
        };
        let Some((key, field)) = rest.split_once('/') else {
            continue;
        };
        if let AttributeValue::Text(t) = value {
            // The bytes are UTF-8 (the Text's own Display reads them as Latin-1).
            let text = String::from_utf8_lossy(t.as_slice()).into_owned();
            out.entry(key.to_string())
                .or_default()
                .insert(field.to_string(), text);
        }
    }
    out
}

#[test]
fn our_ids_and_keys_are_the_ones_in_other_renderers_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cryptomatte");
    let mut layers = 0;
    let mut names = 0;
    for file in ["special_chars.exr", "multichannel.exr"] {
        let path = dir.join(file);
        for (key, fields) in crypto_attributes(&path) {
            assert_eq!(fields["hash"], "MurmurHash3_32");
            assert_eq!(fields["conversion"], "uint32_to_float32");
            assert_eq!(
                layer_key(&fields["name"]),
                key,
                "{file}: layer {}",
                fields["name"]
            );
            let manifest: serde_json::Value = serde_json::from_str(&fields["manifest"]).unwrap();
            for (name, hex) in manifest.as_object().unwrap() {
                assert_eq!(
                    CryptoId::of(name).hex(),
                    hex.as_str().unwrap(),
                    "{file}: {name}"
                );
                names += 1;
            }
            layers += 1;
        }
    }
    assert_eq!(
        layers, 4,
        "special_chars + multichannel's asset, material and object layers"
    );
    assert!(names > 100, "{names} names checked");
}

#[test]
fn the_sample_files_rank_ids_as_we_read_the_specification() {
    // special_chars.exr: ranks `special_chars00..02`, RGBA each = id, coverage, id, coverage.
    // Every id present is a manifest name's (or 0, the background); coverages of a pixel sum to at most 1 and come
    // in descending order across the ranks.
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cryptomatte/special_chars.exr");
    let attributes = crypto_attributes(&path);
    let manifest: serde_json::Value =
        serde_json::from_str(&attributes[&layer_key("special_chars")]["manifest"]).unwrap();
    // Id 0 is the background (this file gives it full coverage where nothing was hit).
    let known: Vec<u32> = manifest
        .as_object()
        .unwrap()
        .values()
        .map(|h| u32::from_str_radix(h.as_str().unwrap(), 16).unwrap())
        .chain([0])
        .collect();
    let image = read_all_flat_layers_from_file(&path).unwrap();
    let layer = &image.layer_data[0];
    let channel = |name: &str| -> Vec<f32> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        match &c.sample_data {
            FlatSamples::F32(v) => v.clone(),
            other => panic!("{name} is not f32: {other:?}"),
        }
    };
    let mut slots = Vec::new();
    for rank in 0..3 {
        for (id, coverage) in [("red", "green"), ("blue", "alpha")] {
            slots.push((
                channel(&format!("special_chars0{rank}.{id}")),
                channel(&format!("special_chars0{rank}.{coverage}")),
            ));
        }
    }
    let pixels = slots[0].0.len();
    let mut covered = 0;
    for p in 0..pixels {
        let mut total = 0.0;
        let mut previous = f32::INFINITY;
        for (ids, coverages) in &slots {
            let (id, c) = (ids[p].to_bits(), coverages[p]);
            if c == 0.0 {
                continue;
            }
            assert!(
                known.contains(&id),
                "pixel {p}: id {id:08x} not in the manifest"
            );
            assert!(c <= previous + 1e-6, "pixel {p}: ranks out of order");
            previous = c;
            total += c;
        }
        assert!(total <= 1.0 + 1e-4, "pixel {p}: coverage {total}");
        covered += usize::from(total > 0.0);
    }
    assert!(
        covered > pixels / 10,
        "{covered} of {pixels} pixels covered"
    );
}

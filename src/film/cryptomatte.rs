//! Cryptomatte ids, layer keys and manifests (Psyop's Cryptomatte specification v1.2): the
//! naming half of the mattes compositors read; what the film stores per pixel is elsewhere.
//!
//! - A name's id is MurmurHash3_x86_32 (seed 0) of its UTF-8 bytes, its bits read as an f32;
//!   where those bits would make a NaN, an infinity or a denormal (exponent bits all 0 or all
//!   1), bit 23 is flipped first, so every id is a normal float and survives a compositor's
//!   float arithmetic.
//! - A layer's metadata live under `cryptomatte/<key>/`, `<key>` being the first 7 hex digits
//!   of the hash (before the fix-up) of the layer's name.
//! - The manifest maps each name present to the 8 hex digits of its id's bits *after* the
//!   fix-up, as JSON.
//! - Each pixel's ids are ranked by coverage, largest first; rank slots past the ids present
//!   hold id 0, coverage 0.

use std::collections::{BTreeMap, HashMap};

use rayon::prelude::*;

/// MurmurHash3_x86_32 of `bytes` with `seed` (Austin Appleby's reference `MurmurHash3_x86_32`).
pub fn murmur3_x86_32(bytes: &[u8], seed: u32) -> u32 {
    const C1: u32 = 0xcc9e_2d51;
    const C2: u32 = 0x1b87_3593;
    let mut h = seed;
    let mut blocks = bytes.chunks_exact(4);
    for block in &mut blocks {
        let mut k = u32::from_le_bytes([block[0], block[1], block[2], block[3]]);
        k = k.wrapping_mul(C1).rotate_left(15).wrapping_mul(C2);
        h ^= k;
        h = h.rotate_left(13).wrapping_mul(5).wrapping_add(0xe654_6b64);
    }
    let tail = blocks.remainder();
    if !tail.is_empty() {
        let mut k = 0u32;
        for (i, &b) in tail.iter().enumerate() {
            k |= u32::from(b) << (8 * i);
        }
        h ^= k.wrapping_mul(C1).rotate_left(15).wrapping_mul(C2);
    }
    // `len` is taken modulo 2^32, as the reference's `int len` is.
    h ^= bytes.len() as u32;
    h ^= h >> 16;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    h = h.wrapping_mul(0xc2b2_ae35);
    h ^ (h >> 16)
}

/// A name's Cryptomatte id: the bits of the float stored in the id channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CryptoId(pub u32);

impl CryptoId {
    /// The id of `name`: its hash with bit 23 flipped where the exponent bits are all 0 or
    /// all 1.
    pub fn of(name: &str) -> CryptoId {
        let h = murmur3_x86_32(name.as_bytes(), 0);
        let exponent = (h >> 23) & 0xff;
        CryptoId(if exponent == 0 || exponent == 0xff {
            h ^ (1 << 23)
        } else {
            h
        })
    }

    /// The value written into an id channel.
    pub fn as_f32(self) -> f32 {
        f32::from_bits(self.0)
    }

    /// The manifest's spelling: 8 lowercase hex digits of the bits.
    pub fn hex(self) -> String {
        format!("{:08x}", self.0)
    }
}

/// The `<key>` of a layer's `cryptomatte/<key>/…` attributes: the first 7 hex digits of the
/// hash of the layer's name.
pub fn layer_key(layer: &str) -> String {
    let mut hex = format!("{:08x}", murmur3_x86_32(layer.as_bytes(), 0));
    hex.truncate(7);
    hex
}

/// The JSON manifest of `names`: each name once, with its id's hex; keys sorted (the
/// specification leaves the order open, sorting makes files reproducible).
pub fn manifest<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let map: BTreeMap<&str, String> = names
        .into_iter()
        .map(|n| (n, CryptoId::of(n).hex()))
        .collect();
    // A map of strings always serialises.
    serde_json::to_string(&map).unwrap_or_default()
}

/// `names` made unique deterministically: the first of several equal names keeps it, the k-th
/// (k ≥ 2) becomes `name (k)` — a spelling no earlier name already has.
pub fn unique_names(names: &[String]) -> Vec<String> {
    let mut taken: HashMap<String, usize> = names.iter().map(|n| (n.clone(), 0)).collect();
    let mut seen: HashMap<&str, usize> = HashMap::new();
    let mut out = Vec::with_capacity(names.len());
    for name in names {
        let count = seen.entry(name.as_str()).or_insert(0);
        *count += 1;
        if *count == 1 {
            out.push(name.clone());
            continue;
        }
        let mut k = *count;
        let unique = loop {
            let candidate = format!("{name} ({k})");
            if !taken.contains_key(&candidate) {
                break candidate;
            }
            k += 1;
        };
        taken.insert(unique.clone(), 0);
        out.push(unique);
    }
    out
}

/// A pixel's `(id, coverage)` pairs ranked as the specification asks: coverage descending;
/// equal coverages by id bits ascending (deterministic); ids with zero coverage dropped; the
/// same id given twice merged.
pub fn ranked(pairs: &[(CryptoId, f32)]) -> Vec<(CryptoId, f32)> {
    let mut buf = pairs.to_vec();
    let k = rank_in_place(&mut buf);
    buf.truncate(k);
    buf
}

/// [`ranked`] without allocating: `buf`'s pairs merged, filtered and sorted into its first
/// elements; their count.
fn rank_in_place(buf: &mut [(CryptoId, f32)]) -> usize {
    let mut k = 0;
    for j in 0..buf.len() {
        let (id, c) = buf[j];
        match buf[..k].iter().position(|(i, _)| *i == id) {
            Some(at) => buf[at].1 += c,
            None => {
                buf[k] = (id, c);
                k += 1;
            }
        }
    }
    let mut kept = 0;
    for j in 0..k {
        if buf[j].1 > 0.0 {
            buf[kept] = buf[j];
            kept += 1;
        }
    }
    buf[..kept].sort_unstable_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    kept
}

/// The names a render's ids stand for: `objects[id − 1]` for object id `id`,
/// `materials[id − 1]` for material id `id`, and `assets[object_assets[id − 1]]` the asset
/// object `id` belongs to. Names should be unique within each list ([`unique_names`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CryptoNames {
    pub objects: Vec<String>,
    pub materials: Vec<String>,
    pub assets: Vec<String>,
    pub object_assets: Vec<usize>,
}

/// Id ranks written per layer (`<layer>00`, `01`, `02`: RGBA = id, coverage, id, coverage).
pub const RANKS: usize = 3;

/// Values per pixel of one layer's rank channels: `[k]` is channel `k` of
/// [`CryptoLayer::channels`] (id, coverage, id, coverage of rank 00, then 01, 02).
pub type RankValues = [f32; RANKS * 4];

/// One Cryptomatte layer of the file: its name, the names of its rank channels
/// (`CryptoObject00.R` …), their values and the manifest of the names present in it.
///
/// The values are stored for the pixels with an id only (usually a fraction of the frame):
/// `index[p]` is 0 for a pixel without one (all its channels 0), else 1 + its place in
/// `values`.
#[derive(Debug, Clone, PartialEq)]
pub struct CryptoLayer {
    pub name: &'static str,
    pub channels: Vec<String>,
    pub index: Vec<u32>,
    pub values: Vec<RankValues>,
    pub manifest: String,
}

impl CryptoLayer {
    /// Value `slot` (a channel of [`CryptoLayer::channels`]) of pixel `p`.
    #[inline]
    pub fn value(&self, p: usize, slot: usize) -> f32 {
        match self.index[p] {
            0 => 0.0,
            i => self.values[i as usize - 1][slot],
        }
    }
}

/// A layer's names: the given ones (id `i` has `given[i − 1]`), then a generated `object N`
/// for each id present beyond them (or 0), so a film with ids up to 2³² − 1 costs only the ids
/// it has.
struct LayerNames {
    list: Vec<String>,
    given: usize,
    extra: HashMap<u32, usize>,
}

impl LayerNames {
    fn new(given: &[String], present: impl Iterator<Item = u32>, fallback: &str) -> LayerNames {
        let mut list = given.to_vec();
        let mut extra = HashMap::new();
        for id in present {
            if id == 0 || id as usize > given.len() {
                extra.entry(id).or_insert_with(|| {
                    list.push(format!("{fallback} {id}"));
                    list.len() - 1
                });
            }
        }
        LayerNames {
            list,
            given: given.len(),
            extra,
        }
    }

    /// The index in `list` of id `id` (present in the film, or given).
    fn index(&self, id: u32) -> usize {
        let i = id as usize;
        if (1..=self.given).contains(&i) {
            i - 1
        } else {
            self.extra.get(&id).copied().unwrap_or(0)
        }
    }
}

/// Which of a layer's names an (object id, material id) pair has.
type NameIndex<'a> = dyn Fn(u32, u32) -> usize + Sync + 'a;

/// The object, material and asset layers of a film whose pixels have `coverage`, named by
/// `names` (an id without a name is called `object N` / `material N`, N the id). Each name is
/// hashed once; a pixel costs a few table lookups per pair.
pub fn layers(coverage: &[super::Coverage], names: &CryptoNames) -> Vec<CryptoLayer> {
    layers_with(coverage.len(), |p| coverage[p], names)
}

/// [`layers`] of a film's pixels, without a copy of their coverage.
pub fn film_layers(film: &super::Film, names: &CryptoNames) -> Vec<CryptoLayer> {
    layers_with(film.pixel_count(), |p| film.coverage_at(p), names)
}

/// Pixels per parallel task.
const CHUNK: usize = 1 << 12;

/// The distinct values `f` gives over pixels `0..n`'s counted slots, in parallel; neighbours
/// repeat, so each task drops repeats of the value before and the few left are merged.
fn distinct<T: Copy + Ord + Send>(
    n: usize,
    each: impl Fn(usize, &mut dyn FnMut(T)) + Sync,
) -> Vec<T> {
    let mut all: Vec<T> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|k| {
            let mut found: Vec<T> = Vec::new();
            for p in k * CHUNK..((k + 1) * CHUNK).min(n) {
                each(p, &mut |v| {
                    if found.last() != Some(&v) {
                        found.push(v);
                    }
                });
            }
            found.sort_unstable();
            found.dedup();
            found
        })
        .flatten()
        .collect();
    all.sort_unstable();
    all.dedup();
    all
}

fn layers_with(
    n: usize,
    coverage: impl Fn(usize) -> super::Coverage + Sync,
    names: &CryptoNames,
) -> Vec<CryptoLayer> {
    let slots = |p: usize, out: &mut dyn FnMut((u32, u32))| {
        let c = coverage(p);
        for (&pair, &w) in c.ids.iter().zip(&c.weights) {
            if pair.0 != 0 && w > 0.0 {
                out(pair);
            }
        }
    };
    let pairs = distinct(n, slots);
    let objects = LayerNames::new(&names.objects, pairs.iter().map(|p| p.0), "object");
    let materials = LayerNames::new(&names.materials, pairs.iter().map(|p| p.1), "material");
    let mut assets = names.assets.clone();
    if assets.is_empty() {
        assets.push("scene".into());
    }
    // The asset of object id `o`: its listed one, else the first.
    let asset_of = |o: u32| {
        names
            .object_assets
            .get(o as usize - 1)
            .copied()
            .filter(|&a| a < assets.len())
            .unwrap_or(0)
    };
    let (objects, object_index) = (&objects.list, |o| objects.index(o));
    let (materials, material_index) = (&materials.list, |m| materials.index(m));
    // Each layer: its names, and which name an (object, material) pair has.
    let kinds: [(&'static str, &[String], &NameIndex); 3] = [
        ("CryptoObject", objects, &|o, _| object_index(o)),
        ("CryptoMaterial", materials, &|_, m| material_index(m)),
        ("CryptoAsset", &assets, &|o, _| asset_of(o)),
    ];
    kinds
        .iter()
        .map(|&(layer, list, name_of)| {
            let ids: Vec<CryptoId> = list.iter().map(|n| CryptoId::of(n)).collect();
            // The names present: those of the film's distinct pairs.
            let mut present = vec![false; list.len()];
            for &(o, m) in &pairs {
                present[name_of(o, m)] = true;
            }
            // Each pixel's ranks, in parallel: the ids of its pairs merged and sorted by
            // coverage, without allocating; kept for pixels with an id only.
            let ranks = |p: usize| {
                let c = coverage(p);
                let mut merged = [(CryptoId(0), 0f32); super::COVERAGE_PAIRS];
                let mut k = 0;
                for (&(o, m), &w) in c.ids.iter().zip(&c.weights) {
                    if o != 0 && w > 0.0 {
                        merged[k] = (ids[name_of(o, m)], w);
                        k += 1;
                    }
                }
                let k = rank_in_place(&mut merged[..k]);
                if k == 0 {
                    return None;
                }
                let merged = &merged[..k];
                let mut v = [0f32; RANKS * 4];
                for (slot, &(id, w)) in merged.iter().take(RANKS * 2).enumerate() {
                    v[slot * 2] = id.as_f32();
                    v[slot * 2 + 1] = w;
                }
                Some(v)
            };
            let pieces: Vec<(Vec<u32>, Vec<RankValues>)> = (0..n.div_ceil(CHUNK))
                .into_par_iter()
                .map(|k| {
                    let range = k * CHUNK..((k + 1) * CHUNK).min(n);
                    let mut index = Vec::with_capacity(range.len());
                    let mut values = Vec::new();
                    for p in range {
                        match ranks(p) {
                            Some(v) => {
                                values.push(v);
                                index.push(values.len() as u32);
                            }
                            None => index.push(0),
                        }
                    }
                    (index, values)
                })
                .collect();
            let mut index = Vec::with_capacity(n);
            let mut values = Vec::new();
            for (local, v) in pieces {
                let base = values.len() as u32;
                index.extend(local.iter().map(|&i| if i == 0 { 0 } else { base + i }));
                values.extend_from_slice(&v);
            }
            CryptoLayer {
                name: layer,
                channels: (0..RANKS * 4)
                    .map(|i| format!("{layer}{:02}.{}", i / 4, ["R", "G", "B", "A"][i % 4]))
                    .collect(),
                index,
                values,
                manifest: manifest(
                    list.iter()
                        .zip(&present)
                        .filter(|(_, &seen)| seen)
                        .map(|(n, _)| n.as_str()),
                ),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values of MurmurHash3_x86_32 (SMHasher's verification values and widely
    /// published test vectors).
    #[test]
    fn murmur3_matches_the_reference() {
        assert_eq!(murmur3_x86_32(b"", 0), 0);
        assert_eq!(murmur3_x86_32(b"", 1), 0x514e_28b7);
        assert_eq!(murmur3_x86_32(b"", 0xffff_ffff), 0x81f1_6f39);
        assert_eq!(murmur3_x86_32(&[0, 0, 0, 0], 0), 0x2362_f9de);
        assert_eq!(murmur3_x86_32(b"Hello, world!", 1234), 0xfaf6_cdb3);
        assert_eq!(
            murmur3_x86_32(b"The quick brown fox jumps over the lazy dog", 0x9747_b28c),
            0x2fa8_26cd
        );
        assert_eq!(murmur3_x86_32(b"aaaa", 0x9747_b28c), 0x5a97_808a);
        assert_eq!(murmur3_x86_32(b"abc", 0), 0xb3dd_93fa);
    }

    /// Names, ids and layer keys from the Cryptomatte repository's sample images
    /// (`sample_images/special_chars.exr`, `multichannel.exr`, `cornellBox_CryptoWildcard`;
    /// BSD 3-clause, Psyop): what Arnold, Houdini and the reference tools wrote.
    #[test]
    fn ids_and_keys_match_the_specifications_sample_files() {
        let manifest = [
            ("name containing a \"quote\"  ", "af8bfa09"),
            ("name_containing/slash", "b0a04231"),
            ("равнина", "9623511e"),
            ("name, with, comma", "62fa4db8"),
            ("ball_asset", "79b62f5e"),
            ("toroidal_asset", "1539c043"),
            ("/shop/mat1/standard_surface1", "ff43f211"),
            ("/shop/mat3/standard_surface1", "0247c000"),
            ("/obj/box:polygons:1", "9d416418"),
            ("rect_[_top", "c1fa3f1f"),
            ("has_*_asterisk", "5def0d04"),
            ("sphere_?_2", "86de553a"),
        ];
        for (name, hex) in manifest {
            let id = CryptoId::of(name);
            assert_eq!(id.hex(), hex, "{name}");
            assert!(id.as_f32().is_normal(), "{name}: {}", id.as_f32());
        }
        for (layer, key) in [
            ("special_chars", "fbb35e3"),
            ("uCryptoWildcard", "2ae4678"),
            ("crypto_asset", "28322e9"),
            ("crypto_material", "bda530a"),
            ("crypto_object", "f834d0a"),
        ] {
            assert_eq!(layer_key(layer), key, "{layer}");
        }
    }

    /// Bit 23 is flipped exactly where the exponent bits are all 0 or all 1.
    #[test]
    fn ids_are_never_nan_infinite_or_denormal() {
        let mut flipped = 0;
        for i in 0..20_000u32 {
            let name = format!("object {i}");
            let h = murmur3_x86_32(name.as_bytes(), 0);
            let id = CryptoId::of(&name);
            let e = (h >> 23) & 0xff;
            if e == 0 || e == 0xff {
                assert_eq!(id.0, h ^ (1 << 23));
                flipped += 1;
            } else {
                assert_eq!(id.0, h);
            }
            assert!(id.as_f32().is_normal());
        }
        assert!(
            flipped > 0,
            "some of 20000 hashes need the fix-up (expected ~156)"
        );
    }

    #[test]
    fn manifests_are_json_with_every_name_once() {
        let m = manifest(["b", "a \"q\"", "b", "равнина"]);
        let v: serde_json::Value = serde_json::from_str(&m).unwrap();
        let o = v.as_object().unwrap();
        assert_eq!(o.len(), 3);
        assert_eq!(o["равнина"], "9623511e");
        assert_eq!(o["b"], CryptoId::of("b").hex());
    }

    #[test]
    fn duplicate_names_become_unique_deterministically() {
        let names: Vec<String> = ["cube", "cube", "cube (2)", "cube", "sphere"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let u = unique_names(&names);
        assert_eq!(u, ["cube", "cube (3)", "cube (2)", "cube (4)", "sphere"]);
        let set: std::collections::HashSet<_> = u.iter().collect();
        assert_eq!(set.len(), u.len());
        assert_eq!(unique_names(&names), u, "deterministic");
    }

    #[test]
    fn ranks_are_by_coverage_then_id() {
        let (a, b, c) = (CryptoId(5), CryptoId(9), CryptoId(2));
        let r = ranked(&[(a, 0.25), (b, 0.5), (c, 0.25), (a, 0.0), (CryptoId(7), 0.0)]);
        assert_eq!(r, [(b, 0.5), (c, 0.25), (a, 0.25)]);
        assert_eq!(ranked(&[(a, 0.5), (a, 0.25)]), [(a, 0.75)]);
    }

    /// Ids far past the names given (a library user's film, ids up to u32::MAX) cost only the
    /// ids present: named `object N` / `material N`, listed in the manifests. This once
    /// allocated a name for every id up to the largest (100 GB for u32::MAX).
    #[test]
    fn huge_ids_are_named_without_a_table_up_to_them() {
        let mut c = super::super::Coverage::default();
        c.ids[0] = (u32::MAX, u32::MAX - 1);
        c.weights[0] = 1.0;
        c.ids[1] = (3, 0);
        c.weights[1] = 0.5;
        let names = CryptoNames {
            objects: vec!["a".into()],
            ..CryptoNames::default()
        };
        let l = layers(&[c], &names);
        assert!(l[0].manifest.contains(&format!("\"object {}\"", u32::MAX)));
        assert!(l[0].manifest.contains("\"object 3\"") && !l[0].manifest.contains("\"a\""));
        assert!(l[1]
            .manifest
            .contains(&format!("\"material {}\"", u32::MAX - 1)));
        assert!(l[1].manifest.contains("\"material 0\""));
        assert_eq!(
            l[0].value(0, 0),
            CryptoId::of(&format!("object {}", u32::MAX)).as_f32()
        );
    }
}

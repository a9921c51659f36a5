//! `KHR_draco_mesh_compression`: primitives whose attributes and indices are one Draco stream
//! (what most web pipelines and Sketchfab downloads use), decoded once at load by `draco-core`
//! (a pure-Rust Draco decoder, byte-exact with Google's 1.5.7 on the formats it reads). The
//! decoded values of each attribute the extension names, and the faces, become the bytes of the
//! primitive's accessors ([`accessor::Buffers`]), in each accessor's own component type, so
//! the rest of the loader reads them as any other accessor.
//!
//! Streams are untrusted. The decoder runs under limits from what the JSON declares (the
//! POSITION accessor's count, the indices' count), and what it declares must be what an honest
//! stream of its size can hold (EdgeBreaker spends at least a few bits on a face; see
//! [`MAX_FACES_PER_BYTE`]); a decoded count that differs from its accessor's is an error.

use std::collections::HashMap;
use std::path::Path;

use draco_core::{DecodeLimits, DecoderBuffer, FaceIndex, Mesh, MeshDecoder};
use gltf::accessor::DataType;
use serde_json::Value;

use super::accessor::view_bytes;
use crate::scene::decoded::{record, Decoded};
use crate::scene::LoadError;
use std::time::Instant;

/// Faces an honest stream can hold per byte (EdgeBreaker's symbols, entropy-coded, take about
/// a bit a face at best; a mesh of one repeated symbol a little less).
const MAX_FACES_PER_BYTE: usize = 64;
const SLACK_FACES: usize = 1 << 16;

/// Every Draco primitive of `document` decoded: the bytes of each accessor it fills.
pub(super) fn decode_primitives(
    path: &Path,
    document: &gltf::Document,
    buffers: &[Vec<u8>],
    log: &mut Vec<Decoded>,
) -> Result<HashMap<usize, Vec<u8>>, LoadError> {
    let mut out = HashMap::new();
    let root = document.as_json();
    for mesh in document.meshes() {
        for prim in mesh.primitives() {
            let json = &root.meshes[mesh.index()].primitives[prim.index()];
            let Some(ext) = json
                .extensions
                .as_ref()
                .and_then(|e| e.others.get("KHR_draco_mesh_compression"))
            else {
                continue;
            };
            let bad = |why: String| {
                LoadError::invalid(
                    path,
                    format!(
                        "mesh {} primitive {} (KHR_draco_mesh_compression): {why}",
                        mesh.index(),
                        prim.index()
                    ),
                )
            };
            let start = Instant::now();
            let (input, output) =
                decode_one(document, &prim, ext, buffers, &mut out).map_err(bad)?;
            record(log, "draco", input, output, start.elapsed().as_secs_f64());
        }
    }
    Ok(out)
}

fn decode_one(
    document: &gltf::Document,
    prim: &gltf::Primitive<'_>,
    ext: &Value,
    buffers: &[Vec<u8>],
    out: &mut HashMap<usize, Vec<u8>>,
) -> Result<(usize, usize), String> {
    let view_index = ext
        .get("bufferView")
        .and_then(Value::as_u64)
        .ok_or("no bufferView")? as usize;
    let view = document
        .views()
        .nth(view_index)
        .ok_or_else(|| format!("buffer view {view_index} does not exist"))?;
    let stream = view_bytes(&view, buffers)?;
    let attributes = ext
        .get("attributes")
        .and_then(Value::as_object)
        .ok_or("no attributes")?;
    let points = prim
        .get(&gltf::Semantic::Positions)
        .map(|a| a.count())
        .ok_or("no POSITION accessor")?;
    let faces = prim.indices().map_or(points / 3, |a| a.count() / 3);
    let honest = stream
        .len()
        .saturating_mul(MAX_FACES_PER_BYTE)
        .saturating_add(SLACK_FACES);
    if faces > honest || points > honest.saturating_mul(3) {
        return Err(format!(
            "{} stream bytes cannot hold the {faces} faces and {points} points declared",
            stream.len()
        ));
    }
    // Counts are the file's: saturating, so an absurd one is refused by the limit, not a
    // panic.
    let declared_bytes = prim
        .attributes()
        .map(|(_, a)| a.count().saturating_mul(a.size()))
        .fold(0usize, usize::saturating_add);
    let limits = DecodeLimits::default()
        .with_max_points(points as u64)
        .with_max_faces(faces as u64)
        .with_max_decoded_bytes(
            (declared_bytes as u64)
                .saturating_mul(2)
                .saturating_add(1 << 20),
        );
    let mut buffer = DecoderBuffer::new(stream).with_limits(limits);
    let mut mesh = Mesh::new();
    MeshDecoder::new()
        .decode(&mut buffer, &mut mesh)
        .map_err(|e| format!("the stream does not decode: {e}"))?;
    let n = mesh.num_points();
    if n != points {
        return Err(format!(
            "the stream has {n} points, the POSITION accessor {points}"
        ));
    }
    // Bytes written into accessors, for the load's codec log.
    let mut output = 0usize;
    for (semantic, accessor) in prim.attributes() {
        let name = semantic.to_string();
        let Some(id) = attributes.get(&name).and_then(Value::as_u64) else {
            continue;
        };
        let attribute = u32::try_from(id)
            .ok()
            .and_then(|id| mesh.attribute_by_unique_id(id))
            .ok_or_else(|| format!("{name}: the stream has no attribute {id}"))?;
        if accessor.count() != n {
            return Err(format!(
                "{name}: accessor {} has {} elements for {n} points",
                accessor.index(),
                accessor.count()
            ));
        }
        let components = accessor.dimensions().multiplicity();
        let values = attribute.read_f32s(n, components);
        let bytes = encode(&values, accessor.data_type());
        output += bytes.len();
        out.insert(accessor.index(), bytes);
    }
    if let Some(indices) = prim.indices() {
        let count = mesh.num_faces() * 3;
        if indices.count() != count {
            return Err(format!(
                "indices: accessor {} has {} elements, the stream {count}",
                indices.index(),
                indices.count()
            ));
        }
        let mut flat = Vec::with_capacity(count);
        for f in 0..mesh.num_faces() {
            for p in mesh.face(FaceIndex(f as u32)) {
                flat.push(p.0 as f32);
            }
        }
        let bytes = encode(&flat, indices.data_type());
        output += bytes.len();
        out.insert(indices.index(), bytes);
    }
    Ok((stream.len(), output))
}

/// Values as the little-endian bytes of `ty` (integers as they are: Draco keeps a normalised
/// attribute's integers, which the accessor reader normalises).
fn encode(values: &[f32], ty: DataType) -> Vec<u8> {
    let mut b = Vec::with_capacity(values.len() * ty.size());
    for &v in values {
        match ty {
            DataType::F32 => b.extend(v.to_le_bytes()),
            DataType::U8 => b.push(v as u8),
            DataType::I8 => b.push((v as i8) as u8),
            DataType::U16 => b.extend((v as u16).to_le_bytes()),
            DataType::I16 => b.extend((v as i16).to_le_bytes()),
            DataType::U32 => b.extend((v as u32).to_le_bytes()),
        }
    }
    b
}

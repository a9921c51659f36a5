//! `EXT_meshopt_compression`: buffer views whose bytes are a meshoptimizer stream (what
//! gltfpack and gltf-transform's `meshopt` write), decoded once at load by the pure-Rust port
//! of meshoptimizer's codecs (`meshoptimizer-rs`, byte-identical to the reference decoder):
//! ATTRIBUTES (the vertex codec) with the NONE, OCTAHEDRAL, QUATERNION and EXPONENTIAL
//! filters, TRIANGLES and INDICES (the index codecs). The decoded bytes stand in for the
//! view's ([`accessor::Buffers`]); the view's own buffer is usually a fallback without data.
//!
//! Streams are untrusted. What a view declares (count × byteStride) must be its byteLength,
//! and no more than an honest stream of its size can produce: the vertex codec's densest
//! blocks hold 16 bytes in 2 header bits (64 : 1), the index codecs one triangle in a byte; a
//! larger claim is refused before anything is allocated, and the decoder itself runs under a
//! byte and work limit of that size.

use std::collections::HashMap;
use std::path::Path;

use meshoptimizer_rs::codec::{decode_buffer_view, Filter, Mode};
use serde_json::Value;

use crate::scene::decoded::{record, Decoded};
use crate::scene::LoadError;
use std::time::Instant;

/// The largest expansion an honest stream has (decoded bytes per stream byte), and the
/// slack a tiny stream gets (its header and tail).
const MAX_EXPANSION: usize = 64;
const SLACK_BYTES: usize = 1 << 16;

/// Every compressed view of `document` decoded, by view index.
pub(super) fn decode_views(
    path: &Path,
    document: &gltf::Document,
    buffers: &[Vec<u8>],
    log: &mut Vec<Decoded>,
) -> Result<HashMap<usize, Vec<u8>>, LoadError> {
    let mut out = HashMap::new();
    for (index, view) in document.as_json().buffer_views.iter().enumerate() {
        let Some(ext) = view
            .extensions
            .as_ref()
            .and_then(|e| e.others.get("EXT_meshopt_compression"))
        else {
            continue;
        };
        let bad = |why: String| {
            LoadError::invalid(
                path,
                format!("buffer view {index} (EXT_meshopt_compression): {why}"),
            )
        };
        let start = Instant::now();
        let decoded = decode_one(ext, view.byte_length.0 as usize, buffers).map_err(bad)?;
        let input = ext.get("byteLength").and_then(Value::as_u64).unwrap_or(0) as usize;
        record(
            log,
            "meshopt",
            input,
            decoded.len(),
            start.elapsed().as_secs_f64(),
        );
        out.insert(index, decoded);
    }
    Ok(out)
}

/// One view's stream, as the extension's JSON describes it.
fn decode_one(ext: &Value, view_length: usize, buffers: &[Vec<u8>]) -> Result<Vec<u8>, String> {
    let number = |key: &str| -> Result<Option<usize>, String> {
        match ext.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .map(Some)
                .ok_or_else(|| format!("{key} is not a non-negative integer")),
        }
    };
    let required = |key: &str| number(key)?.ok_or_else(|| format!("no {key}"));
    let buffer = required("buffer")?;
    let offset = number("byteOffset")?.unwrap_or(0);
    let length = required("byteLength")?;
    let stride = required("byteStride")?;
    let count = required("count")?;
    let text = |key: &str, default: &str| -> Result<String, String> {
        match ext.get(key) {
            None => Ok(default.to_string()),
            Some(Value::String(s)) => Ok(s.clone()),
            Some(_) => Err(format!("{key} is not a string")),
        }
    };
    let mode_name = text("mode", "")?;
    let mode = Mode::parse(&mode_name).map_err(|_| format!("unknown mode '{mode_name}'"))?;
    let filter_name = text("filter", "NONE")?;
    let filter =
        Filter::parse(&filter_name).map_err(|_| format!("unknown filter '{filter_name}'"))?;
    let data = buffers
        .get(buffer)
        .ok_or_else(|| format!("buffer {buffer} does not exist"))?;
    let source = offset
        .checked_add(length)
        .and_then(|end| data.get(offset..end))
        .ok_or_else(|| {
            format!(
                "bytes {offset}..+{length} lie outside buffer {buffer} ({} bytes)",
                data.len()
            )
        })?;
    let declared = count
        .checked_mul(stride)
        .ok_or_else(|| format!("{count} elements of {stride} bytes overflow"))?;
    if declared != view_length {
        return Err(format!(
            "count × byteStride is {declared} bytes, but the view's byteLength is {view_length}"
        ));
    }
    let honest = length
        .saturating_mul(MAX_EXPANSION)
        .saturating_add(SLACK_BYTES);
    if declared > honest {
        return Err(format!(
            "{length} compressed bytes cannot decode to the {declared} bytes declared \
             (at most {honest})"
        ));
    }
    let limits = meshoptimizer_rs::Limits {
        max_bytes: declared.saturating_mul(2).saturating_add(SLACK_BYTES),
        max_work: (declared as u64).saturating_mul(64).saturating_add(1 << 20),
    };
    let mut workspace = meshoptimizer_rs::Workspace::new(limits);
    decode_buffer_view(mode, filter, count, stride, source, &mut workspace)
        .map_err(|e| format!("the {mode_name} stream does not decode: {e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn ext(count: usize, stride: usize, length: usize) -> Value {
        json!({"buffer": 0, "byteLength": length, "byteStride": stride, "count": count,
               "mode": "ATTRIBUTES"})
    }

    #[test]
    fn declarations_beyond_the_stream_are_refused_before_decoding() {
        let buffers = vec![vec![0u8; 16]];
        let e = decode_one(&ext(1 << 24, 16, 16), 16 << 24, &buffers).unwrap_err();
        assert!(e.contains("cannot decode"), "{e}");
        let e = decode_one(&ext(4, 16, 16), 60, &buffers).unwrap_err();
        assert!(e.contains("byteLength is 60"), "{e}");
        let e = decode_one(&ext(4, 16, 64), 64, &buffers).unwrap_err();
        assert!(e.contains("outside buffer 0"), "{e}");
        let mut bad_mode = ext(4, 16, 16);
        bad_mode["mode"] = json!("ZIP");
        assert!(decode_one(&bad_mode, 64, &buffers)
            .unwrap_err()
            .contains("unknown mode 'ZIP'"));
        // Sixteen zero bytes are no vertex stream (its header byte is 0xA0).
        let e = decode_one(&ext(4, 16, 16), 64, &buffers).unwrap_err();
        assert!(e.contains("does not decode"), "{e}");
    }

    #[test]
    fn an_encoded_vertex_buffer_decodes_to_its_bytes() {
        let vertices: Vec<u8> = (0..64u32 * 12).map(|i| (i * 7 % 251) as u8).collect();
        // Version 0: the version EXT_meshopt_compression allows.
        let encoding = meshoptimizer_rs::codec::VertexEncoding::new(0, 0).unwrap();
        let mut workspace = meshoptimizer_rs::Workspace::new(meshoptimizer_rs::Limits::default());
        let encoded = meshoptimizer_rs::codec::encode_vertex_buffer(
            &vertices,
            64,
            12,
            encoding,
            &mut workspace,
        )
        .unwrap();
        let buffers = vec![encoded.clone()];
        let got = decode_one(&ext(64, 12, encoded.len()), 64 * 12, &buffers).unwrap();
        assert_eq!(got, vertices);
    }
}

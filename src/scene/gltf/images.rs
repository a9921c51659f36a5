//! The images a file's materials sample: which image a texture shows (an extension's KTX2 or
//! WebP source before the core PNG/JPEG fallback), where its bytes are, and their decoding —
//! all of them in parallel before the materials are converted, since decoding 2048² JPEGs is
//! most of a textured file's load.

use std::borrow::Cow;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::Value;

use super::uri::{self, UriError};
use super::{accessor, document, Context};
use crate::scene::{ktx2, LoadError, Texture};

/// How one image's decoding went, for the load's codec log.
pub(super) struct DecodeLog {
    pub codec: &'static str,
    pub input_bytes: usize,
    pub seconds: f64,
}

/// A decoded image (or why it is not), as [`decode`] gives it.
pub(super) type Fetched = Result<(Texture, DecodeLog), LoadError>;

/// The image texture `texture` shows: `KHR_texture_basisu`'s or `EXT_texture_webp`'s source,
/// which raytree decodes, before the core `source` (then the fallback for viewers that cannot).
pub(super) fn image_of(document: &gltf::Document, texture: &gltf::Texture<'_>) -> usize {
    document::IMAGE_SOURCE_EXTENSIONS
        .iter()
        .find_map(|name| {
            texture
                .extension_value(name)
                .and_then(|w| w.get("source"))
                .and_then(Value::as_u64)
                .and_then(|i| usize::try_from(i).ok())
                .filter(|&i| i < document.images().len())
        })
        .unwrap_or_else(|| texture.source().index())
}

/// Where image `image`'s bytes are (`view N`, `uri U`): images sharing their bytes are decoded
/// once (else a thousand images naming one small PNG of 10⁸ pixels would each decode it).
pub(super) fn source_key(document: &gltf::Document, image: usize) -> Option<String> {
    document
        .as_json()
        .images
        .get(image)
        .map(|json| match (&json.buffer_view, &json.uri) {
            (Some(view), _) => format!("view {}", view.value()),
            (None, Some(u)) => format!("uri {u}"),
            (None, None) => format!("image {image}"),
        })
}

/// The texture indices of a material's JSON: every `…Texture` object's `index`, in the core
/// material and its extensions.
fn texture_indices(value: &Value, out: &mut Vec<usize>) {
    let Value::Object(map) = value else {
        return;
    };
    for (key, v) in map {
        if key.ends_with("Texture") {
            if let Some(i) = v.get("index").and_then(Value::as_u64) {
                if let Ok(i) = usize::try_from(i) {
                    out.push(i);
                }
            }
        }
        texture_indices(v, out);
    }
}

/// Every image the materials' slots name, decoded in parallel, by image index. An image that
/// fails keeps its error, raised when (if) a slot asks for it, so errors come in the order
/// they did when images were decoded one at a time.
pub(super) fn prefetch(cx: &Context<'_>) -> HashMap<usize, Fetched> {
    let root = cx.document.as_json();
    let mut textures = Vec::new();
    for m in &root.materials {
        if let Ok(json) = serde_json::to_value(m) {
            texture_indices(&json, &mut textures);
        }
    }
    let mut seen_images = HashSet::new();
    let mut seen_sources = HashSet::new();
    let mut wanted = Vec::new();
    for t in textures {
        let Some(texture) = cx.document.textures().nth(t) else {
            continue;
        };
        let image = image_of(cx.document, &texture);
        if !seen_images.insert(image) {
            continue;
        }
        if let Some(key) = source_key(cx.document, image) {
            if !seen_sources.insert(key) {
                continue;
            }
        }
        wanted.push(image);
    }
    // Largest first, one image per task: a big (often progressive) JPEG started last would
    // leave one core decoding it alone at the end.
    wanted.sort_by_key(|&image| std::cmp::Reverse(encoded_size(cx, image)));
    let (path, document, buffers) = (cx.path, cx.document, cx.buffers);
    wanted
        .into_par_iter()
        .with_max_len(1)
        .map(|image| (image, decode(path, document, buffers, image)))
        .collect()
}

/// The encoded size of image `image` in bytes (its buffer view's, its data URI's, or its file's
/// as the file system tells it), for ordering the decodes; 0 where it cannot tell.
fn encoded_size(cx: &Context<'_>, image: usize) -> u64 {
    let Some(json) = cx.document.as_json().images.get(image) else {
        return 0;
    };
    match (&json.buffer_view, &json.uri) {
        (Some(view), _) => cx
            .document
            .views()
            .nth(view.value())
            .map_or(0, |v| v.length() as u64),
        (None, Some(u)) if uri::is_data_uri(u) => u.len() as u64,
        (None, Some(u)) => uri::relative_path(u)
            .ok()
            .and_then(|r| std::fs::metadata(document::base_folder(cx.path).join(r)).ok())
            .map_or(0, |m| m.len()),
        (None, None) => 0,
    }
}

/// Reads and decodes image `index` (from a buffer view, a data URI or a file).
pub(super) fn decode(
    path: &Path,
    document: &gltf::Document,
    buffers: &accessor::Buffers,
    index: usize,
) -> Fetched {
    let json = document
        .as_json()
        .images
        .get(index)
        .ok_or_else(|| LoadError::invalid(path, format!("image {index} does not exist")))?;
    let name = image_name(index, json);
    let texture_error = |message: String| LoadError::Texture {
        path: path.to_path_buf(),
        texture: name.clone(),
        message,
    };
    let bytes = match (&json.buffer_view, &json.uri) {
        (Some(view), _) => {
            let view = document.views().nth(view.value()).ok_or_else(|| {
                texture_error(format!("buffer view {} does not exist", view.value()))
            })?;
            // Decoded where it lies: a GLB's images are most of its binary chunk.
            Cow::Borrowed(
                accessor::view_slice(&view, buffers)
                    .map_err(|e| LoadError::invalid(path, format!("image {index}: {e}")))?,
            )
        }
        (None, Some(u)) => Cow::Owned(uri::read(document::base_folder(path), u).map_err(
            |e| match e {
                UriError::Unsafe(why) => LoadError::invalid(
                    path,
                    format!("image {index} uri '{}': {why}", document::short(u)),
                ),
                UriError::Malformed(why) => texture_error(why),
                UriError::Unreadable(io) => LoadError::MissingReference {
                    path: path.to_path_buf(),
                    referenced: u.clone(),
                    message: io.to_string(),
                },
            },
        )?),
        (None, None) => return Err(texture_error("neither a uri nor a bufferView".into())),
    };
    let start = Instant::now();
    let (width, height, rgba8, codec) = if ktx2::is_ktx2(&bytes) {
        let k = ktx2::decode(&bytes).map_err(texture_error)?;
        (k.width, k.height, k.rgba8, k.codec)
    } else {
        let rgba = crate::scene::image_decode::decode_rgba8(&bytes)
            .map_err(|e| texture_error(format!("not a decodable PNG/JPEG/WebP/KTX2 image: {e}")))?;
        (rgba.width, rgba.height, rgba.pixels, codec_of(&bytes))
    };
    if width == 0 || height == 0 {
        return Err(texture_error(format!(
            "the image is {width}×{height} pixels; a texture needs at least one"
        )));
    }
    let log = DecodeLog {
        codec,
        input_bytes: bytes.len(),
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok((
        Texture {
            name,
            width,
            height,
            rgba8,
        },
        log,
    ))
}

/// The codec of an image's bytes, named for the load's log.
fn codec_of(bytes: &[u8]) -> &'static str {
    match image::guess_format(bytes) {
        Ok(image::ImageFormat::Png) => "png",
        Ok(image::ImageFormat::Jpeg) => "jpeg",
        Ok(image::ImageFormat::WebP) => "webp",
        _ => "image",
    }
}

/// A name for messages and for [`Texture::name`]: the file it came from, else its glTF name,
/// else its index.
fn image_name(index: usize, json: &gltf::json::Image) -> String {
    match (&json.uri, &json.name) {
        (Some(u), _) if !uri::is_data_uri(u) => document::short(u),
        (_, Some(n)) => n.clone(),
        _ => format!("image #{index}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn slots_are_found_in_the_core_and_in_extensions() {
        let m = json!({
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                     "metallicRoughnessTexture": {"index": 1}},
            "normalTexture": {"index": 2, "scale": 1.0},
            "extensions": {
                "KHR_materials_clearcoat": {"clearcoatTexture": {"index": 3},
                                            "clearcoatNormalTexture": {"index": 4}},
                "KHR_materials_anisotropy": {"anisotropyTexture": {"index": 5}}
            }
        });
        let mut out = Vec::new();
        texture_indices(&m, &mut out);
        out.sort_unstable();
        assert_eq!(out, vec![0, 1, 2, 3, 4, 5]);
    }
}

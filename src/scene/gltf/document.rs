//! Reading the file: `.gltf` JSON or `.glb` container, checks the `gltf` crate's validator
//! needs before it can run safely, and the buffers with their URIs resolved by us.
//!
//! Buffers are loaded here instead of by `gltf::import` so that every failure becomes a typed
//! [`LoadError`] naming the file (and because the importer's URI handling follows `..` and
//! absolute paths, and panics on some malformed percent escapes).

use std::borrow::Cow;
use std::fs;
use std::path::Path;

use gltf::json;

use super::uri::{self, UriError};
use crate::scene::LoadError;

/// Extensions this loader handles although the `gltf` crate's validator does not list them as
/// enabled (it rejects files that *require* an extension outside its list).
const HANDLED_HERE: &[&str] = &[
    "EXT_mesh_gpu_instancing",
    // Draco-compressed primitives, decoded by `draco`.
    "KHR_draco_mesh_compression",
    // Compressed buffer views, decoded by `meshopt`.
    "EXT_meshopt_compression",
    // The WebP source of a texture (the `image` crate decodes WebP).
    "EXT_texture_webp",
    // The KTX2 source of a texture (Basis Universal, transcoded by `ktx2`).
    "KHR_texture_basisu",
    // Read from the material's JSON (the gltf crate does not parse it).
    "KHR_materials_clearcoat",
    "KHR_materials_volume",
    "KHR_materials_specular",
    "KHR_materials_sheen",
    "KHR_materials_iridescence",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_anisotropy",
    // Read from the root's and the primitives' JSON (`variants`).
    "KHR_materials_variants",
    // Integer positions/normals/texture coordinates: the accessor reader decodes every
    // component type, normalised or not.
    "KHR_mesh_quantization",
];

/// Size of the GLB file header: magic, version, total length.
const GLB_HEADER_LEN: usize = 12;

/// A parsed and validated glTF document with the GLB binary chunk, if any.
pub(super) struct Parsed {
    pub document: gltf::Document,
    pub blob: Option<Vec<u8>>,
    /// Extensions the file uses (without requiring them) that raytree ignores.
    pub ignored_extensions: Vec<String>,
    /// Every extension the file uses (`extensionsUsed`), in the file's order.
    pub extensions_used: Vec<String>,
}

/// Reads and parses `path`, choosing GLB or JSON by the file's magic bytes.
pub(super) fn open(path: &Path) -> Result<Parsed, LoadError> {
    let bytes = fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let gltf_error = |message: String| LoadError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    if bytes.is_empty() {
        return Err(gltf_error("the file is empty (0 bytes)".into()));
    }
    let (json_bytes, blob) = if bytes.starts_with(b"glTF") {
        split_glb(&bytes).map_err(gltf_error)?
    } else {
        // JSON must not start with a byte-order mark, but some exporters write one; skip it.
        let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
        (Cow::Borrowed(text), None)
    };
    let mut root: json::Root =
        json::deserialize::from_slice(&json_bytes).map_err(|e| gltf_error(format!("JSON: {e}")))?;
    check_before_validation(&root).map_err(gltf_error)?;
    fill_texture_sources(&mut root);
    check_required_extensions(&root.extensions_required)
        .map_err(|message| LoadError::invalid(path, message))?;
    let extensions_used = root.extensions_used.clone();
    let ignored_extensions = root
        .extensions_used
        .iter()
        .filter(|e| {
            !SUPPORTED_REQUIRED.contains(&e.as_str())
                && !HANDLED_HERE.contains(&e.as_str())
                && !METADATA.contains(&e.as_str())
        })
        .cloned()
        .collect();
    root.extensions_required
        .retain(|ext| !HANDLED_HERE.contains(&ext.as_str()));
    let document = validated(root).map_err(|e| gltf_error(describe(&e)))?;
    Ok(Parsed {
        document,
        blob,
        ignored_extensions,
        extensions_used,
    })
}

/// The document, validated as the gltf crate validates it, except that the accessors a
/// `KHR_draco_mesh_compression` primitive fills from its stream may have no buffer view
/// (the extension's own rule; the crate does not know the extension).
fn validated(root: json::Root) -> Result<gltf::Document, gltf::Error> {
    use json::validation::Validate;
    let mut draco_filled = std::collections::HashSet::new();
    for mesh in &root.meshes {
        for prim in &mesh.primitives {
            let draco = prim
                .extensions
                .as_ref()
                .is_some_and(|e| e.others.contains_key("KHR_draco_mesh_compression"));
            if draco {
                draco_filled.extend(prim.attributes.values().map(|a| a.value()));
                draco_filled.extend(prim.indices.as_ref().map(|a| a.value()));
            }
        }
    }
    let mut errors = Vec::new();
    root.validate(&root, json::Path::new, &mut |path, error| {
        let path = path();
        let filled = draco_filled
            .iter()
            .any(|i| path.as_str() == format!("accessors[{i}].bufferView"));
        if !(filled && matches!(error, json::validation::Error::Missing)) {
            errors.push((path, error));
        }
    });
    if errors.is_empty() {
        Ok(gltf::Document::from_json_without_validation(root))
    } else {
        Err(gltf::Error::Validation(errors))
    }
}

/// Extensions a file may require that raytree cannot honour, with what to do instead (none
/// today; the list keeps the refusal's wording in one place for the next such extension).
const REFUSED: &[(&str, &str)] = &[];

/// Extensions the loader honours when a file requires them (the gltf crate's enabled ones and
/// [`HANDLED_HERE`]).
const SUPPORTED_REQUIRED: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_texture_transform",
];

/// Extensions that carry metadata only: nothing to render, so nothing to warn of.
const METADATA: &[&str] = &["KHR_xmp", "KHR_xmp_json_ld"];

/// A file that requires an extension raytree cannot honour is refused with its name: rendering
/// it without would give an empty or garbled scene.
fn check_required_extensions(required: &[String]) -> Result<(), String> {
    for ext in required {
        if let Some((_, why)) = REFUSED.iter().find(|(name, _)| name == ext) {
            return Err(format!("the file requires {ext}: {why}"));
        }
        if !SUPPORTED_REQUIRED.contains(&ext.as_str()) && !HANDLED_HERE.contains(&ext.as_str()) {
            return Err(format!(
                "the file requires {ext}, an extension raytree does not support"
            ));
        }
    }
    Ok(())
}

/// Validation errors listed in a message: a file can have one per element (10 000 primitives
/// without `min`/`max`), which would make a message of megabytes.
const MAX_LISTED_ERRORS: usize = 5;

/// The `gltf` crate's error, with at most [`MAX_LISTED_ERRORS`] validation errors spelled out.
fn describe(e: &gltf::Error) -> String {
    match e {
        gltf::Error::Validation(errors) if errors.len() > MAX_LISTED_ERRORS => {
            let mut s = String::from("invalid glTF:");
            for (path, error) in &errors[..MAX_LISTED_ERRORS] {
                s.push_str(&format!(" {path}: {error};"));
            }
            s.push_str(&format!(
                " and {} more errors",
                errors.len() - MAX_LISTED_ERRORS
            ));
            s
        }
        e => e.to_string(),
    }
}

/// The JSON chunk of a GLB (borrowed from the file's bytes) and its binary chunk, if any.
type GlbChunks<'a> = (Cow<'a, [u8]>, Option<Vec<u8>>);

/// Splits a GLB container into its JSON chunk and optional binary chunk.
fn split_glb(bytes: &[u8]) -> Result<GlbChunks<'_>, String> {
    // The gltf crate subtracts the header size from the declared length without checking it;
    // a declared length under 12 would underflow, so it is refused here first.
    let declared = bytes
        .get(8..GLB_HEADER_LEN)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    match declared {
        None => {
            return Err(format!(
                "GLB: truncated header ({} of {GLB_HEADER_LEN} bytes)",
                bytes.len()
            ))
        }
        Some(n) if n < GLB_HEADER_LEN => {
            return Err(format!(
                "GLB: declared length {n} is shorter than the header"
            ))
        }
        Some(_) => {}
    }
    let glb = gltf::Glb::from_slice(bytes).map_err(|e| {
        format!(
            "GLB: {e} (header says {} bytes, the file has {})",
            declared.unwrap_or(0),
            bytes.len()
        )
    })?;
    Ok((glb.json, glb.bin.map(Cow::into_owned)))
}

/// Checks that the `gltf` crate's validator assumes rather than checks: it indexes the accessor
/// of every primitive's `POSITION` directly, so an out-of-range index would panic inside it.
fn check_before_validation(root: &json::Root) -> Result<(), String> {
    let accessor_count = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= accessor_count {
                    return Err(format!(
                        "meshes[{m}].primitives[{p}].attributes.{}: accessor {} out of range \
                         ({accessor_count} accessors)",
                        semantic.to_string(),
                        index.value()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// What raytree does with extension `name`, in a few words (`info` prints it per extension the
/// file uses; docs/gltf-extensions.md says more).
pub fn extension_status(name: &str) -> &'static str {
    match name {
        "KHR_lights_punctual" => {
            "honoured: point, spot and directional lights (photometric, 683 lm/W: --light-units)"
        }
        "KHR_materials_emissive_strength" => "honoured (emitting surfaces light others)",
        "KHR_materials_unlit" | "KHR_texture_transform" => "honoured",
        "KHR_materials_ior" | "KHR_materials_specular" => "honoured (the glTF BRDF's F0)",
        "KHR_materials_transmission" => "honoured: the ray tree's refracted child (thin-walled without a volume: straight through, blurred by roughness, lit from behind)",
        "KHR_materials_volume" => "honoured: Beer–Lambert attenuation inside",
        "KHR_materials_clearcoat" => "honoured: a GGX coat over the base, with its own normal",
        "KHR_materials_anisotropy" => "honoured: anisotropic GGX along the rotated tangent",
        "KHR_materials_sheen" => "honoured: the Charlie sheen lobe over the base",
        "KHR_materials_iridescence" => "honoured: thin-film Fresnel (Belcour & Barla)",
        "KHR_materials_diffuse_transmission" => "honoured: diffuse light through thin sheets",
        "KHR_materials_dispersion" => "honoured: the refracted child split into R, G, B bands",
        "KHR_materials_pbrSpecularGlossiness" => "honoured: mapped to metal/rough per hit",
        "KHR_materials_variants" => "honoured: --variant selects one",
        "KHR_mesh_quantization" => "honoured: every integer component type",
        "KHR_draco_mesh_compression" => "decoded (draco-core)",
        "EXT_meshopt_compression" => "decoded (meshoptimizer-rs)",
        "KHR_texture_basisu" => "decoded: ETC1S and UASTC KTX2 (basisu)",
        "EXT_texture_webp" => "decoded (image)",
        "EXT_mesh_gpu_instancing" => "honoured: one Embree instance per placement",
        "KHR_xmp" | "KHR_xmp_json_ld" => "metadata: nothing to render",
        _ => "ignored (not supported)",
    }
}

/// Extensions that give a texture's image in their own `source`.
pub(super) const IMAGE_SOURCE_EXTENSIONS: &[&str] = &["KHR_texture_basisu", "EXT_texture_webp"];

/// A texture whose only image is an extension's `source` (a file requiring
/// `KHR_texture_basisu` or `EXT_texture_webp` may leave the core `source` out) gets that
/// image as its core source, so that the validator accepts it and every later reader sees one
/// image index.
fn fill_texture_sources(root: &mut json::Root) {
    let images = root.images.len();
    for texture in &mut root.textures {
        if texture.source.value() != u32::MAX as usize {
            continue;
        }
        let Some(ext) = texture.extensions.as_ref() else {
            continue;
        };
        let found = IMAGE_SOURCE_EXTENSIONS.iter().find_map(|name| {
            ext.others
                .get(*name)
                .and_then(|e| e.get("source"))
                .and_then(serde_json::Value::as_u64)
                .filter(|&i| i < images as u64)
        });
        if let Some(i) = found {
            texture.source = json::Index::new(i as u32);
        }
    }
}

/// Loads every buffer of the document, each cut to its declared `byteLength` so that later
/// bounds checks hold against what the file declares.
pub(super) fn load_buffers(
    path: &Path,
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>, LoadError> {
    let base = base_folder(path);
    let mut buffers = Vec::with_capacity(document.buffers().len());
    for buffer in document.buffers() {
        // A meshopt fallback buffer (no URI) holds nothing: its views are decoded from
        // compressed streams elsewhere (`meshopt`).
        let fallback = document.as_json().buffers[buffer.index()]
            .extensions
            .as_ref()
            .and_then(|e| e.others.get("EXT_meshopt_compression"))
            .and_then(|e| e.get("fallback"))
            .and_then(serde_json::Value::as_bool)
            == Some(true);
        if fallback && matches!(buffer.source(), gltf::buffer::Source::Bin) {
            buffers.push(Vec::new());
            continue;
        }
        let mut data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| LoadError::Gltf {
                path: path.to_path_buf(),
                message: format!(
                    "buffer {} refers to the GLB binary chunk, but there is none",
                    buffer.index()
                ),
            })?,
            gltf::buffer::Source::Uri(u) => read_buffer_uri(path, base, buffer.index(), u)?,
        };
        let declared = buffer.length();
        if data.len() < declared {
            return Err(LoadError::invalid(
                path,
                format!(
                    "buffer {} ({}): {} bytes, but its byteLength is {declared}",
                    buffer.index(),
                    describe_uri(buffer.source()),
                    data.len()
                ),
            ));
        }
        data.truncate(declared);
        buffers.push(data);
    }
    Ok(buffers)
}

/// The folder relative URIs are resolved against.
pub(super) fn base_folder(path: &Path) -> &Path {
    path.parent().unwrap_or(Path::new(""))
}

fn read_buffer_uri(
    path: &Path,
    base: &Path,
    index: usize,
    uri: &str,
) -> Result<Vec<u8>, LoadError> {
    uri::read(base, uri).map_err(|e| match e {
        UriError::Unsafe(why) => {
            LoadError::invalid(path, format!("buffer {index} uri '{}': {why}", short(uri)))
        }
        UriError::Malformed(why) => LoadError::Gltf {
            path: path.to_path_buf(),
            message: format!("buffer {index} uri '{}': {why}", short(uri)),
        },
        UriError::Unreadable(io) => LoadError::MissingReference {
            path: path.to_path_buf(),
            referenced: uri.to_string(),
            message: io.to_string(),
        },
    })
}

fn describe_uri(source: gltf::buffer::Source<'_>) -> String {
    match source {
        gltf::buffer::Source::Bin => "GLB binary chunk".into(),
        gltf::buffer::Source::Uri(u) => short(u),
    }
}

/// A URI fit for a message: data URIs can be megabytes long.
pub(super) fn short(uri: &str) -> String {
    if uri::is_data_uri(uri) {
        "data: URI".into()
    } else if uri.chars().count() > 200 {
        format!("{}...", uri.chars().take(200).collect::<String>())
    } else {
        uri.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(declared_len: u32, rest: &[u8]) -> Vec<u8> {
        let mut v = b"glTF".to_vec();
        v.extend_from_slice(&2u32.to_le_bytes());
        v.extend_from_slice(&declared_len.to_le_bytes());
        v.extend_from_slice(rest);
        v
    }

    #[test]
    fn glb_with_a_header_length_under_12_is_an_error_not_an_underflow() {
        let e = split_glb(&glb(4, &[])).unwrap_err();
        assert!(e.contains("shorter than the header"), "{e}");
        assert!(split_glb(b"glTF\x02\0")
            .unwrap_err()
            .contains("truncated header"));
    }

    #[test]
    fn glb_json_chunk_is_found() {
        let json = br#"{"asset":{"version":"2.0"}} "#; // 28 bytes, 4-aligned
        let mut rest = (json.len() as u32).to_le_bytes().to_vec();
        rest.extend_from_slice(b"JSON");
        rest.extend_from_slice(json);
        let bytes = glb((12 + rest.len()) as u32, &rest);
        let (j, bin) = split_glb(&bytes).unwrap();
        assert_eq!(&*j, json);
        assert!(bin.is_none());
        // Cut short: the declared length no longer fits.
        let e = split_glb(&bytes[..bytes.len() - 5]).unwrap_err();
        assert!(e.starts_with("GLB: "), "{e}");
    }

    #[test]
    fn out_of_range_position_accessor_is_reported_before_the_validator_sees_it() {
        let text = br#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":7}}]}]}"#;
        let root: json::Root = json::deserialize::from_slice(text).unwrap();
        let e = check_before_validation(&root).unwrap_err();
        assert!(e.contains("accessor 7 out of range"), "{e}");
    }
}

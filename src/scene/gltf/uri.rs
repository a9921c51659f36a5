//! The URIs a glTF file uses to reference buffers and images: `data:` URIs and paths relative to
//! the scene's folder.
//!
//! Scene files are untrusted input, so a reference may only name a file inside the scene's folder
//! (or below it): absolute paths, other schemes (`file:`, `http:`, drive letters) and `..` steps
//! that climb above the folder are refused before the file system is touched.

use std::path::{Path, PathBuf};

use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig};
use base64::engine::DecodePaddingMode;
use base64::Engine as _;

/// Why the bytes behind a URI could not be had.
#[derive(Debug)]
pub(super) enum UriError {
    /// The URI points outside the scene's folder or uses a scheme that is not allowed.
    Unsafe(String),
    /// The URI itself is malformed (bad percent escape, bad base64, ...).
    Malformed(String),
    /// The referenced file could not be read.
    Unreadable(std::io::Error),
}

/// Base64 as exporters write it: standard alphabet, padding optional (some omit it).
const BASE64: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// Returns the bytes a URI refers to: decoded inline data, or the contents of a file that is
/// resolved against `base` (the scene file's folder) after the safety check.
pub(super) fn read(base: &Path, uri: &str) -> Result<Vec<u8>, UriError> {
    if let Some(data) = decode_data_uri(uri) {
        return data;
    }
    let relative = relative_path(uri)?;
    crate::scene::read_referenced_file(&base.join(relative)).map_err(UriError::Unreadable)
}

/// The files the document's buffers and images name (not `data:` URIs, not URIs the safety
/// check refuses), resolved against the folder of the scene file `path`, each once.
pub(super) fn referenced_files(path: &Path, document: &gltf::Document) -> Vec<PathBuf> {
    let buffers = document.buffers().filter_map(|b| match b.source() {
        gltf::buffer::Source::Uri(u) => Some(u),
        gltf::buffer::Source::Bin => None,
    });
    let images = document.images().filter_map(|i| match i.source() {
        gltf::image::Source::Uri { uri, .. } => Some(uri),
        gltf::image::Source::View { .. } => None,
    });
    let base = super::document::base_folder(path);
    let (mut files, mut seen) = (Vec::new(), std::collections::HashSet::new());
    for uri in buffers.chain(images).filter(|u| !is_data_uri(u)) {
        if let Ok(relative) = relative_path(uri) {
            let file = base.join(relative);
            if seen.insert(file.clone()) {
                files.push(file);
            }
        }
    }
    files
}

/// True for `data:` URIs (which carry their bytes inline and name no file).
pub(super) fn is_data_uri(uri: &str) -> bool {
    uri.get(..5)
        .is_some_and(|s| s.eq_ignore_ascii_case("data:"))
}

/// Decodes a `data:[<media type>][;base64],<data>` URI (RFC 2397); `None` if `uri` is not one.
pub(super) fn decode_data_uri(uri: &str) -> Option<Result<Vec<u8>, UriError>> {
    if !is_data_uri(uri) {
        return None;
    }
    let rest = &uri[5..];
    let Some((meta, payload)) = rest.split_once(',') else {
        return Some(Err(UriError::Malformed(
            "data URI without a ',' before its data".into(),
        )));
    };
    let is_base64 = meta
        .rsplit(';')
        .next()
        .is_some_and(|p| p.eq_ignore_ascii_case("base64"));
    Some(if is_base64 {
        BASE64
            .decode(payload)
            .map_err(|e| UriError::Malformed(format!("data URI is not valid base64: {e}")))
    } else {
        percent_decode(payload).map_err(UriError::Malformed)
    })
}

/// Turns a relative URI reference into a normalised relative path that stays inside the scene's
/// folder, or refuses it.
pub(super) fn relative_path(uri: &str) -> Result<PathBuf, UriError> {
    if uri.is_empty() {
        return Err(UriError::Malformed("empty URI".into()));
    }
    if let Some(scheme) = scheme_of(uri) {
        return Err(UriError::Unsafe(format!(
            "URI scheme '{scheme}:' is not allowed (only paths relative to the scene file and \
             data: URIs are)"
        )));
    }
    let bytes = percent_decode(uri).map_err(UriError::Malformed)?;
    let decoded = String::from_utf8(bytes)
        .map_err(|_| UriError::Malformed("URI does not decode to UTF-8".into()))?;
    if decoded.contains('\0') {
        return Err(UriError::Unsafe("URI contains a NUL character".into()));
    }
    if decoded.starts_with(['/', '\\']) {
        return Err(UriError::Unsafe(
            "absolute path (must be relative to the scene file)".into(),
        ));
    }
    normalise(&decoded)
}

/// Resolves `.` and `..` lexically. Both separators count, so a Windows-style `..\..\x` is
/// refused on every platform; a `:` in a segment could be a drive (`C:x`) and is refused too.
fn normalise(decoded: &str) -> Result<PathBuf, UriError> {
    let mut segments: Vec<&str> = Vec::new();
    for segment in decoded.split(['/', '\\']) {
        match segment {
            "" | "." => {}
            ".." => {
                if segments.pop().is_none() {
                    return Err(UriError::Unsafe(
                        "path leaves the scene's folder ('..')".into(),
                    ));
                }
            }
            s if s.contains(':') => {
                return Err(UriError::Unsafe(format!(
                    "path segment '{s}' looks like a drive"
                )))
            }
            s => segments.push(s),
        }
    }
    if segments.is_empty() {
        return Err(UriError::Malformed("URI names no file".into()));
    }
    Ok(segments.iter().collect())
}

/// The scheme of an absolute URI (RFC 3986: a letter, then letters, digits, `+`, `-`, `.`,
/// then `:` before any `/`, `?` or `#`). A Windows drive letter (`C:`) counts as one.
fn scheme_of(uri: &str) -> Option<&str> {
    let end = uri.find([':', '/', '?', '#'])?;
    if uri.as_bytes()[end] != b':' {
        return None;
    }
    let scheme = &uri[..end];
    let mut chars = scheme.chars();
    let first_ok = chars.next().is_some_and(|c| c.is_ascii_alphabetic());
    let rest_ok = chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'));
    (first_ok && rest_ok).then_some(scheme)
}

/// Decodes `%XX` escapes (URIs in glTF are percent-encoded, e.g. `Box%20Textured.png`).
fn percent_decode(s: &str) -> Result<Vec<u8>, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent escape at byte {i} of the URI"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unsafe_(uri: &str) -> bool {
        matches!(relative_path(uri), Err(UriError::Unsafe(_)))
    }

    #[test]
    fn plain_and_nested_relative_paths_are_accepted() {
        assert_eq!(
            relative_path("Box0.bin").unwrap(),
            PathBuf::from("Box0.bin")
        );
        assert_eq!(
            relative_path("./tex/a.png").unwrap(),
            PathBuf::from("tex").join("a.png")
        );
        // Climbing back down inside the folder is fine.
        assert_eq!(
            relative_path("tex/../b.bin").unwrap(),
            PathBuf::from("b.bin")
        );
    }

    #[test]
    fn percent_escapes_are_decoded() {
        assert_eq!(
            relative_path("Box%20Textured.png").unwrap(),
            PathBuf::from("Box Textured.png")
        );
        assert!(matches!(
            relative_path("bad%2"),
            Err(UriError::Malformed(_))
        ));
    }

    #[test]
    fn escaping_and_absolute_paths_are_refused() {
        assert!(unsafe_("../../etc/passwd"));
        assert!(unsafe_("a/../../x.bin"));
        assert!(unsafe_("..\\..\\windows\\win.ini"));
        assert!(unsafe_("%2E%2E/secret")); // percent-encoded ".."
        assert!(unsafe_("/etc/passwd"));
        assert!(unsafe_("\\\\server\\share\\x.bin"));
        assert!(unsafe_("file:///etc/passwd"));
        assert!(unsafe_("http://example.com/x.bin"));
        assert!(unsafe_("C:/Windows/x.bin"));
        assert!(unsafe_("a/%00.bin"));
    }

    #[test]
    fn colon_after_a_slash_is_not_a_scheme_but_still_refused_as_a_drive() {
        assert!(scheme_of("dir/a:b").is_none());
        assert!(unsafe_("dir/C:x"));
    }

    #[test]
    fn data_uris_decode_base64_with_or_without_padding_and_plain_text() {
        let d = |u: &str| decode_data_uri(u).unwrap().unwrap();
        assert_eq!(
            d("data:application/octet-stream;base64,AAEC"),
            vec![0, 1, 2]
        );
        assert_eq!(d("data:application/gltf-buffer;base64,AAE="), vec![0, 1]);
        assert_eq!(d("DATA:;base64,AAE"), vec![0, 1]);
        assert_eq!(d("data:,a%20b"), b"a b".to_vec());
        assert!(decode_data_uri("Box0.bin").is_none());
        assert!(matches!(
            decode_data_uri("data:;base64,@@@"),
            Some(Err(UriError::Malformed(_)))
        ));
        assert!(matches!(
            decode_data_uri("data:nocomma"),
            Some(Err(UriError::Malformed(_)))
        ));
    }
}

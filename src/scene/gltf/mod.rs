//! glTF 2.0 loader: `.gltf` (external or embedded buffers) and `.glb`.
//!
//! What it produces, in glTF terms:
//! - one [`Mesh`](crate::scene::Mesh) per glTF mesh and one
//!   [`Primitive`](crate::scene::Primitive) per triangle primitive (strips and fans expanded;
//!   points and lines skipped and counted in
//!   [`Warnings::skipped_non_triangle_primitives`](crate::scene::Warnings)); glTF meshes that
//!   read the same accessors and differ only in materials share one mesh, each placement with
//!   its own materials ([`Instance::materials`](crate::scene::Instance));
//! - one [`Instance`](crate::scene::Instance) per node with a mesh (one per entry with
//!   `EXT_mesh_gpu_instancing`), sharing the mesh rather than copying it;
//! - skinned and morphed placements with a posed copy of their mesh each (`deform`), posed at
//!   rest once the scene is cleaned;
//! - materials in document order with their PBR parameters, and the base-colour/emissive images
//!   decoded;
//! - cameras and `KHR_lights_punctual` lights with world transforms, in depth-first traversal
//!   order of the scene's nodes: pre-order, children in file order, starting from the default
//!   scene (else the first scene, else every parentless node);
//! - [`SceneSettings`](crate::scene::SceneSettings) from `extras.raytree` of that scene, else of
//!   `asset` (see `settings`).
//!
//! Files are untrusted: every offset, length, stride and index is checked, URIs may not leave the
//! scene's folder (and must name regular files), and malformed data gives a [`LoadError`] naming
//! the file, never a panic. Memory is bounded by the data the file has: all accessor decoding
//! together may produce at most 16 × the bytes of its buffers + 1 MiB (so an accessor without a
//! buffer view, or one read by thousands of primitives, cannot make a small file allocate
//! gigabytes), names are cut to 200 characters before they are copied into instances, and an
//! image is decoded once however many images, textures and materials refer to its bytes.
//! Index ranges, NaNs and normals are checked afterwards by `validate::clean`.

mod accessor;
mod animations;
mod deform;
mod document;
mod draco;
mod geometry;
mod images;
mod materials;
mod meshopt;
mod nodes;
mod settings;
mod uri;
mod variants;

use std::path::Path;

pub use document::extension_status;

use super::{LoadError, Scene};

/// What the conversion steps share: the file (for messages and URIs), the document, its buffers
/// and the decoding budget.
struct Context<'a> {
    path: &'a Path,
    document: &'a gltf::Document,
    buffers: &'a accessor::Buffers,
    /// What accessor decoding may still allocate (bounded by the buffers' size).
    budget: accessor::Budget,
}

/// Longest name (in characters) kept from the file for a mesh, node, camera or light.
const MAX_NAME_CHARS: usize = 200;

/// A name from the file as the scene keeps it: cut to [`MAX_NAME_CHARS`]. Names are copied into
/// every instance, camera and warning that a node or mesh gives (a node reached 8 000 times
/// through a DAG, 10 000 primitives of one mesh), so an uncut megabyte-long name would multiply
/// into gigabytes.
fn bounded_name(name: &str) -> String {
    match name.char_indices().nth(MAX_NAME_CHARS) {
        Some((cut, _)) => format!("{}…", &name[..cut]),
        None => name.to_string(),
    }
}

/// Loads a `.gltf` or `.glb` file (format chosen by its magic bytes, not its extension).
///
/// Errors: [`LoadError::Io`] when the file cannot be read; [`LoadError::Gltf`] for malformed JSON,
/// GLB or glTF structure; [`LoadError::MissingReference`] when a buffer or texture file is missing
/// or unreadable; [`LoadError::Invalid`] for a URI that is absolute or leaves the scene's folder,
/// buffers shorter than declared, out-of-range accessors, node cycles, non-finite
/// `KHR_texture_transform` values or bad `extras.raytree` settings;
/// [`LoadError::Texture`] for an image that does not decode or has no pixels.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let parsed = document::open(path)?;
    let data = document::load_buffers(path, &parsed.document, parsed.blob)?;
    let mut decoded = Vec::new();
    let views = meshopt::decode_views(path, &parsed.document, &data, &mut decoded)?;
    let accessors = draco::decode_primitives(path, &parsed.document, &data, &mut decoded)?;
    let buffers = accessor::Buffers {
        data,
        views,
        accessors,
    };
    let cx = Context {
        path,
        document: &parsed.document,
        buffers: &buffers,
        budget: accessor::Budget::for_buffers(&buffers),
    };
    let scene = Scene {
        decoded,
        extensions: parsed.extensions_used.clone(),
        ..Scene::default()
    };
    // The images — most of a textured file's load — decode on the other core while this one
    // builds the rest of the scene and its tangents; their pixels are put in afterwards.
    let (assembled, prefetched) = rayon::join(
        || assemble(&cx, &parsed.ignored_extensions, scene),
        || images::prefetch(&cx),
    );
    let (mut scene, pending) = assembled?;
    materials::fill_textures(
        &cx,
        pending,
        prefetched,
        &mut scene.textures,
        &mut scene.decoded,
    )?;
    Ok(scene)
}

/// Everything of the scene but its images' pixels: geometry, materials (their textures still
/// without pixels: the images [`materials::PendingImage`] names), placements, deformations,
/// variants, animations and settings, checked and with the tangents its normal maps need.
fn assemble(
    cx: &Context<'_>,
    ignored_extensions: &[String],
    mut scene: Scene,
) -> Result<(Scene, Vec<materials::PendingImage>), LoadError> {
    let path = cx.path;
    for ext in ignored_extensions {
        scene.warnings.messages.push(format!(
            "{}: uses {ext}, which raytree ignores (the file renders without it)",
            path.display()
        ));
    }
    let (meshes, uses) = geometry::meshes(cx, &mut scene.warnings)?;
    scene.meshes = meshes;
    let (materials, pending) = materials::materials(cx, &mut scene.textures, &mut scene.warnings)?;
    scene.materials = materials;
    nodes::place(cx, &uses, &mut scene)?;
    deform::attach(cx, &mut scene)?;
    variants::read(cx, &mut scene);
    scene.animations = animations::animations(cx, &mut scene.warnings);
    scene.settings = settings::settings(cx, &mut scene.warnings)?;
    scene.sources = uri::referenced_files(path, cx.document);
    scene.prepare(path)?;
    Ok((scene, pending))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_names_are_cut_at_a_character_boundary() {
        assert_eq!(bounded_name("Box"), "Box");
        let long = "é".repeat(1000);
        let cut = bounded_name(&long);
        assert_eq!(cut.chars().count(), MAX_NAME_CHARS + 1);
        assert!(cut.ends_with('…'));
    }
}

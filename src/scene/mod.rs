//! The scene: everything the loaders read from files, in one format-independent description.
//!
//! Data flows one way: files → [`Scene`] → acceleration structure → renderer → film → files.
//! This module knows nothing of Embree or of rendering; the loaders ([`obj`], [`gltf`]) fill it,
//! [`validate::clean`] checks it, and later stages only read it.

pub mod animation;
pub mod bounds;
pub mod builtin;
pub mod camera;
pub mod decoded;
pub mod deform;
pub mod environment;
pub mod error;
pub mod gltf;
mod image_decode;
mod ktx2;
pub mod material;
pub mod obj;
mod obj_parse;
pub mod ply;
pub mod stl;
mod sweep;
pub mod tangents;
pub mod validate;
pub mod variants;

use std::path::{Path, PathBuf};

use glam::{Mat4, Vec2, Vec3, Vec4};

pub use bounds::Bounds;
pub use camera::{Camera, Projection};
pub use error::LoadError;
pub use material::{AlphaMode, Material, PbrMaterial, Texture};

/// One triangle set with one material: a glTF mesh primitive or one OBJ model/material group.
/// Geometry is in the mesh's object space; [`Instance`]s place it in the world.
#[derive(Debug, Clone, Default)]
pub struct Primitive {
    /// Vertex positions, object space.
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals, unit length, same length as `positions` (generated when the
    /// file has none).
    pub normals: Vec<Vec3>,
    /// Per-vertex texture coordinates (TEXCOORD_0 / `vt`); empty when the file has none.
    pub uvs: Vec<Vec2>,
    /// The second set (glTF `TEXCOORD_1`, which texture slots may name); empty when absent.
    pub uvs1: Vec<Vec2>,
    /// Per-vertex tangents for normal maps: xyz the unit tangent (along +u), w = ±1 the
    /// handedness of the bitangent (glTF `TANGENT`). Empty unless the file gives them or a
    /// normal map needs them (then generated with MikkTSpace, as glTF requires).
    pub tangents: Vec<Vec4>,
    /// Per-vertex colours (glTF `COLOR_0`, linear RGBA; RGB files get alpha 1), multiplying the
    /// material's base colour; empty when the file has none.
    pub colors: Vec<Vec4>,
    /// Triangles as indices into the vertex arrays, counter-clockwise seen from the front.
    /// Shared: the Embree scene built from the primitive reads this very buffer (it holds a
    /// clone of the `Arc`), so the index data is stored once; change it with `Arc::make_mut`.
    pub triangles: std::sync::Arc<Vec<[u32; 3]>>,
    /// Index into [`Scene::materials`]; `None` uses the default material.
    pub material: Option<usize>,
    /// For the vertices tangent generation appended (the last `copied_from.len()`), the vertex
    /// each copies: a skin or morph target, given per file vertex, moves them with it.
    pub copied_from: Vec<u32>,
}

/// A named group of primitives that is placed in the world by one or more instances.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// The mesh's name in the file (or a generated one).
    pub name: String,
    /// Its triangle sets, one per material.
    pub primitives: Vec<Primitive>,
}

impl Mesh {
    /// Number of triangles over all primitives.
    pub fn triangle_count(&self) -> usize {
        self.primitives.iter().map(|p| p.triangles.len()).sum()
    }
}

/// A placement of a mesh in the world.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// Object-to-world transform (node transforms accumulated, instancing applied).
    pub transform: Mat4,
    /// The node's name, where it has one.
    pub name: String,
    /// Per primitive of the mesh, the material this placement uses instead of the primitive's
    /// own (`None`: the primitives' materials). glTF meshes that differ only in their
    /// materials share one mesh this way, their geometry decoded and stored once.
    pub materials: Option<std::sync::Arc<[Option<usize>]>>,
    /// Index into [`Scene::assets`]: the asset (glTF root node) the placement belongs to.
    pub asset: usize,
    /// Where the transform comes from in the file's node hierarchy, for posing the scene at a
    /// time of an animation; `None` for files without hierarchy (OBJ).
    pub placement: Option<Placement>,
    /// Whether the animation the scene is posed at moves it ([`Scene::pose`] sets it): the
    /// BVH then places it so that it can be moved per frame (an Embree instance), and the
    /// renderer bounds its hit points' error as an instance's.
    pub animated: bool,
}

/// What places an instance in the node hierarchy: `transform` = the world transform of
/// [`Scene::visits`]`[visit]` times `local` (an `EXT_mesh_gpu_instancing` transform, else the
/// identity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub visit: usize,
    pub local: Mat4,
}

/// A camera or light of the file and the node visit that placed it, for posing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Attached {
    /// `Scene::cameras[index]`.
    Camera { index: usize, visit: usize },
    /// `Scene::lights[index]`.
    Light { index: usize, visit: usize },
}

/// One visit of a node in the traversal of the hierarchy (pre-order: a parent's visit comes
/// before its children's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeVisit {
    /// The node (glTF node index, into [`Scene::nodes`]).
    pub node: usize,
    /// The visit of its parent; `None` for a root.
    pub parent: Option<usize>,
}

impl Instance {
    /// A placement of `mesh` by `transform`, with the primitives' own materials.
    pub fn new(mesh: usize, transform: Mat4, name: String) -> Instance {
        Instance {
            mesh,
            transform,
            name,
            materials: None,
            asset: 0,
            placement: None,
            animated: false,
        }
    }

    /// The material index primitive `index` (`prim`) of the mesh has in this placement.
    #[inline]
    pub fn material(&self, index: usize, prim: &Primitive) -> Option<usize> {
        match &self.materials {
            Some(m) => m.get(index).copied().flatten(),
            None => prim.material,
        }
    }
}

/// How a punctual light emits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// Emits in all directions from `position`.
    Point { position: Vec3 },
    /// A light at infinity shining along `direction` (unit, world space, from the light).
    Directional { direction: Vec3 },
    /// A cone from `position` along `direction`; angles in radians from the axis.
    Spot {
        position: Vec3,
        direction: Vec3,
        inner_cone: f32,
        outer_cone: f32,
    },
}

impl LightKind {
    /// The light as a node with world transform `world` places it: at its origin, shining
    /// along its −Z (world −Z where a degenerate transform, e.g. a scale animated to 0, loses
    /// the direction: a function of this pose alone, so a frame of a sequence and the same
    /// frame rendered alone agree).
    pub fn placed(&self, world: &Mat4) -> LightKind {
        let position = world.transform_point3(Vec3::ZERO);
        let direction = world
            .transform_vector3(Vec3::NEG_Z)
            .try_normalize()
            .unwrap_or(Vec3::NEG_Z);
        match *self {
            LightKind::Point { .. } => LightKind::Point { position },
            LightKind::Directional { .. } => LightKind::Directional { direction },
            LightKind::Spot {
                inner_cone,
                outer_cone,
                ..
            } => LightKind::Spot {
                position,
                direction,
                inner_cone,
                outer_cone,
            },
        }
    }
}

/// A light source: glTF `KHR_lights_punctual`, or one given on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    /// The light's name (may be empty).
    pub name: String,
    /// Geometry of the emission.
    pub kind: LightKind,
    /// Linear RGB colour, multiplied by `intensity` to give Il.
    pub color: Vec3,
    /// glTF intensity (candela for point/spot, lux for directional); 1 for lights from the CLI.
    pub intensity: f32,
    /// glTF `range`: beyond it the light contributes nothing. `None` means unlimited.
    pub range: Option<f32>,
}

/// What a loader skipped or repaired, counted so that users can see it (never silent).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Warnings {
    /// Primitives that are not triangles (points, lines), skipped.
    pub skipped_non_triangle_primitives: usize,
    /// Zero-area triangles (or ones with a NaN/Inf-free but collinear shape), dropped.
    pub degenerate_triangles: usize,
    /// Vertex normals that were zero-length or not finite and were regenerated.
    pub repaired_normals: usize,
    /// Free-form messages (missing .mtl, unknown extension, ...).
    pub messages: Vec<String>,
}

impl Warnings {
    /// True when nothing was skipped or repaired.
    pub fn is_empty(&self) -> bool {
        self.skipped_non_triangle_primitives == 0
            && self.degenerate_triangles == 0
            && self.repaired_normals == 0
            && self.messages.is_empty()
    }
}

/// Rendering defaults a scene file may carry: glTF `extras.raytree` on the scene or the asset
/// (`{"attenuation": [a0, a1, a2], "background": [r, g, b], "ambient": [r, g, b]}`), OBJ comment
/// lines `# raytree: attenuation a0 a1 a2` (likewise `background`, `ambient`). The command line
/// overrides them.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SceneSettings {
    /// Distance attenuation coefficients (a0, a1, a2) of f(d) = 1 / (a0 + a1 d + a2 d²).
    pub attenuation: Option<[f32; 3]>,
    /// Background intensity (linear RGB) for rays that leave the scene.
    pub background: Option<Vec3>,
    /// Ambient intensity Ia (linear RGB).
    pub ambient: Option<Vec3>,
}

/// A loaded scene.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Unique geometry.
    pub meshes: Vec<Mesh>,
    /// Placements of meshes in the world; a mesh may be placed many times.
    pub instances: Vec<Instance>,
    /// Materials referenced by [`Primitive::material`].
    pub materials: Vec<Material>,
    /// Decoded textures referenced by materials.
    pub textures: Vec<Texture>,
    /// The assets instances belong to, as compositors group objects (Cryptomatte's
    /// `CryptoAsset`): a glTF file's root nodes; empty for files without hierarchy (OBJ), which
    /// are one asset.
    pub assets: Vec<String>,
    /// Keyframe animations of node transforms (glTF), in file order; [`Scene::pose`] applies
    /// one at a time (the loaded scene is the rest pose).
    pub animations: Vec<animation::Animation>,
    /// Every node's local transform at rest (glTF node index), for [`Scene::pose`].
    pub nodes: Vec<animation::Local>,
    /// The traversal of the node hierarchy that placed the instances.
    pub visits: Vec<NodeVisit>,
    /// The file's cameras and lights with the visits that placed them.
    pub attached: Vec<Attached>,
    /// Punctual lights.
    pub lights: Vec<Light>,
    /// Cameras defined by the file, with world transforms.
    pub cameras: Vec<Camera>,
    /// The other files the scene file names (glTF buffer and image URIs, an OBJ's material
    /// libraries and texture maps), resolved against its folder, each once, in the order
    /// named: with the scene file, what a farm's job id digests.
    pub sources: Vec<PathBuf>,
    /// What the loader skipped or repaired.
    pub warnings: Warnings,
    /// Rendering defaults the file carries.
    pub settings: SceneSettings,
    /// The file's material variants (glTF `KHR_materials_variants`), by name, and which
    /// material each selects where ([`Scene::select_variant`]).
    pub variants: variants::Variants,
    /// Placements whose meshes skins or morph targets deform, posed by [`Scene::pose`] (and
    /// at rest by [`Scene::load`]).
    pub deformations: Vec<deform::Deformation>,
    /// The surroundings, when an environment map is given (`--environment`): rays that leave
    /// the scene take its radiance.
    pub environment: Option<environment::Environment>,
    /// What each codec (Draco, meshopt, KTX2, PNG, JPEG, WebP) decoded while loading, and how
    /// long it took.
    pub decoded: Vec<decoded::Decoded>,
    /// The file's glTF extensions (`extensionsUsed`); [`gltf::extension_status`] says what
    /// raytree does with each.
    pub extensions: Vec<String>,
}

impl Scene {
    /// Places the instances, cameras and lights as animation `index` has them at `t` seconds:
    /// each node's rest transform with the clip's channels applied, multiplied along the
    /// hierarchy. Returns how many channels drive nodes that cannot be animated (given as a
    /// matrix, or not in the file) and were left alone.
    pub fn pose(&mut self, index: usize, t: f32) -> usize {
        self.pose_clips(&[index], t)
    }

    /// [`Scene::pose`] with the channels of every animation in `clips` applied together (in
    /// order, so where two drive the same property the later wins): `--animation all` plays
    /// a file's clips at once, as viewers do.
    pub fn pose_clips(&mut self, clips: &[usize], t: f32) -> usize {
        let (world, ignored) = self.visit_transforms(clips, t);
        self.deform(&world, clips, t);
        let moving = self.moving_instances_of(clips);
        for (inst, moves) in self.instances.iter_mut().zip(moving) {
            inst.animated = moves;
            if let Some(p) = &inst.placement {
                if let Some(w) = world.get(p.visit) {
                    inst.transform = *w * p.local;
                }
            }
        }
        for a in &self.attached {
            match *a {
                Attached::Camera { index, visit } => {
                    if let (Some(c), Some(w)) = (self.cameras.get_mut(index), world.get(visit)) {
                        c.world_from_camera = *w;
                    }
                }
                Attached::Light { index, visit } => {
                    if let (Some(l), Some(w)) = (self.lights.get_mut(index), world.get(visit)) {
                        l.kind = l.kind.placed(w);
                    }
                }
            }
        }
        ignored
    }

    /// The world transform of every visit of the hierarchy with the channels of `clips`
    /// applied at `t` seconds, and how many channels drive nodes that cannot be animated.
    pub(crate) fn visit_transforms(&self, clips: &[usize], t: f32) -> (Vec<Mat4>, usize) {
        let mut locals = self.nodes.clone();
        let mut ignored = 0;
        for animation in clips.iter().filter_map(|&i| self.animations.get(i)) {
            for channel in &animation.channels {
                match locals.get_mut(channel.node) {
                    Some(animation::Local::Trs(trs)) => *trs = trs.with(channel, t),
                    _ => ignored += 1,
                }
            }
        }
        // World transforms visit by visit: a parent's is ready before its children's.
        let mut world: Vec<Mat4> = Vec::with_capacity(self.visits.len());
        for v in &self.visits {
            let local = locals
                .get(v.node)
                .map_or(Mat4::IDENTITY, animation::Local::matrix);
            let parent = v.parent.and_then(|p| world.get(p).copied());
            world.push(parent.unwrap_or(Mat4::IDENTITY) * local);
        }
        (world, ignored)
    }

    /// Which instances animation `index` moves: those placed under a node (the placing node
    /// or an ancestor) that one of its channels drives. A sequence keeps the others where they
    /// are and needs to move only these.
    pub fn moving_instances(&self, index: usize) -> Vec<bool> {
        self.moving_instances_of(&[index])
    }

    /// [`Scene::moving_instances`] of the animations `clips` played together.
    pub fn moving_instances_of(&self, clips: &[usize]) -> Vec<bool> {
        let mut driven = vec![false; self.nodes.len()];
        for animation in clips.iter().filter_map(|&i| self.animations.get(i)) {
            for channel in &animation.channels {
                if let (Some(d), Some(animation::Local::Trs(_))) =
                    (driven.get_mut(channel.node), self.nodes.get(channel.node))
                {
                    *d = true;
                }
            }
        }
        // A visit moves when its node is driven or its parent's visit moves; parents come
        // first in `visits`.
        let mut moves: Vec<bool> = Vec::with_capacity(self.visits.len());
        for v in &self.visits {
            let parent = v
                .parent
                .and_then(|p| moves.get(p).copied())
                .unwrap_or(false);
            moves.push(parent || driven.get(v.node).copied().unwrap_or(false));
        }
        self.instances
            .iter()
            .map(|inst| {
                inst.placement
                    .as_ref()
                    .is_some_and(|p| moves.get(p.visit).copied().unwrap_or(false))
            })
            .collect()
    }

    /// Loads a scene, choosing the loader by file extension (`.obj`, `.gltf`, `.glb`, `.ply`,
    /// `.stl`).
    pub fn load(path: &Path) -> Result<Scene, LoadError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        if path.is_dir() {
            return Err(LoadError::NotAFile(path.to_path_buf()));
        }
        let mut scene = match ext.as_deref() {
            Some("obj") => obj::load(path)?,
            // Prepared while its images decode.
            Some("gltf") | Some("glb") => gltf::load(path)?,
            Some("ply") => ply::load(path)?,
            Some("stl") => stl::load(path)?,
            _ => return Err(LoadError::UnknownFormat(path.to_path_buf())),
        };
        if !matches!(ext.as_deref(), Some("gltf") | Some("glb")) {
            scene.prepare(path)?;
        }
        if !scene.deformations.is_empty() {
            let (world, _) = scene.visit_transforms(&[], 0.0);
            scene.deform(&world, &[], 0.0);
        }
        Ok(scene)
    }

    /// Checks and cleans a loaded scene ([`validate::clean`]) and generates the tangents its
    /// normal maps need ([`tangents::generate_where_needed`]).
    pub(crate) fn prepare(&mut self, path: &Path) -> Result<(), LoadError> {
        validate::clean(self, path)?;
        tangents::generate_where_needed(self);
        Ok(())
    }

    /// Triangles as rendered: every instance's mesh counted once per instance.
    pub fn rendered_triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| self.meshes.get(i.mesh).map_or(0, Mesh::triangle_count))
            .sum()
    }

    /// Triangles stored once per unique mesh.
    pub fn unique_triangle_count(&self) -> usize {
        self.meshes.iter().map(Mesh::triangle_count).sum()
    }

    /// World-space bounds over every instance.
    ///
    /// Placements that share a mesh and a linear part (a grid of copies, glTF's GPU
    /// instancing by translation) share one pass over the mesh's vertices: rounding is
    /// monotonic, so the extremes of fl(A·p + t) are fl(extremes of A·p + t), and the bounds are
    /// bit for bit those of transforming every vertex of every placement.
    pub fn bounds(&self) -> Bounds {
        let mut linear: std::collections::HashMap<(usize, [u32; 9]), Bounds> =
            std::collections::HashMap::new();
        let mut b = Bounds::empty();
        for inst in &self.instances {
            let Some(mesh) = self.meshes.get(inst.mesh) else {
                continue;
            };
            let m = inst.transform;
            let key = (inst.mesh, {
                let (x, y, z) = (m.x_axis, m.y_axis, m.z_axis);
                [x.x, x.y, x.z, y.x, y.y, y.z, z.x, z.y, z.z].map(f32::to_bits)
            });
            let extent = linear.entry(key).or_insert_with(|| {
                let mut e = Bounds::empty();
                for prim in &mesh.primitives {
                    for p in &prim.positions {
                        e.grow(m.transform_vector3(*p));
                    }
                }
                e
            });
            if !extent.is_empty() {
                let t = m.w_axis.truncate();
                b.grow(extent.min + t);
                b.grow(extent.max + t);
            }
        }
        b
    }

    /// How many instances place each mesh (index = mesh).
    pub fn instance_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.meshes.len()];
        for inst in &self.instances {
            if let Some(c) = counts.get_mut(inst.mesh) {
                *c += 1;
            }
        }
        counts
    }

    /// Material `index` (`None`, or out of range: the default one).
    pub fn material_at(&self, index: Option<usize>) -> &Material {
        index
            .and_then(|m| self.materials.get(m))
            .unwrap_or(&material::DEFAULT_MATERIAL)
    }
}

/// Reads a file the scene references, refusing anything but a regular file: `mtllib /dev/zero`
/// or `map_Kd /dev/urandom` would otherwise be read until memory runs out, and a FIFO would
/// block forever.
pub(crate) fn read_referenced_file(path: &Path) -> std::io::Result<Vec<u8>> {
    if !std::fs::metadata(path)?.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    std::fs::read(path)
}

/// Smooth per-vertex normals: area-weighted sum of the face normals around each vertex.
/// Vertices no face touches (or whose faces cancel) get +Z rather than NaN.
pub fn generate_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| i as usize);
        let (Some(pa), Some(pb), Some(pc)) = (positions.get(a), positions.get(b), positions.get(c))
        else {
            continue;
        };
        // Unnormalised cross product: its length is twice the area, so the sum is area-weighted.
        let n = (*pb - *pa).cross(*pc - *pa);
        normals[a] += n;
        normals[b] += n;
        normals[c] += n;
    }
    normals
        .into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Z))
        .collect()
}

/// Reads `path` and parses it with `parse` into the scene of one mesh and no other file (PLY,
/// STL): placed once at the identity, named by the file, with the default material; a parse
/// error becomes `error(path, message)`.
fn load_mesh_file(
    path: &Path,
    parse: fn(&[u8]) -> Result<Primitive, String>,
    error: fn(PathBuf, String) -> LoadError,
) -> Result<Scene, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let prim = parse(&bytes).map_err(|message| error(path.to_path_buf(), message))?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Scene {
        meshes: vec![Mesh {
            name: name.clone(),
            primitives: vec![prim],
        }],
        instances: vec![Instance::new(0, Mat4::IDENTITY, name)],
        ..Scene::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    /// The bounds over placements sharing a linear part are bit for bit those of transforming
    /// every vertex of every placement.
    #[test]
    fn bounds_of_shared_linear_parts_equal_every_vertex_transformed() {
        let mut seed = 7u32;
        let mut rand = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        };
        let mesh = |n: usize, rand: &mut dyn FnMut() -> f32| Mesh {
            name: "m".into(),
            primitives: vec![Primitive {
                positions: (0..n)
                    .map(|_| Vec3::new(rand(), rand(), rand()) * 3.7)
                    .collect(),
                ..Primitive::default()
            }],
        };
        let meshes = vec![mesh(500, &mut rand), mesh(300, &mut rand)];
        let linear = [
            Mat4::IDENTITY,
            Mat4::from_scale_rotation_translation(
                Vec3::new(1.3, 0.7, 2.1),
                Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
                Vec3::ZERO,
            ),
            Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
        ];
        let mut instances = Vec::new();
        for k in 0..60 {
            let t = Vec3::new(rand() * 1e3, rand() * 1e-3, rand() * 17.0);
            let m = Mat4::from_translation(t) * linear[k % 3];
            instances.push(Instance::new(k % 2, m, format!("i{k}")));
        }
        let scene = Scene {
            meshes,
            instances,
            ..Scene::default()
        };
        let mut every = Bounds::empty();
        for inst in &scene.instances {
            for p in &scene.meshes[inst.mesh].primitives[0].positions {
                every.grow(inst.transform.transform_point3(*p));
            }
        }
        let got = scene.bounds();
        assert_eq!(
            got.min.to_array().map(f32::to_bits),
            every.min.to_array().map(f32::to_bits)
        );
        assert_eq!(
            got.max.to_array().map(f32::to_bits),
            every.max.to_array().map(f32::to_bits)
        );
    }
}

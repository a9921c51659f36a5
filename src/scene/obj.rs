//! OBJ + MTL loader: the geometry by the own parallel parser ([`obj_parse`](super::obj_parse)),
//! material libraries by tobj.
//!
//! Faces are triangulated (fans), vertices are re-indexed so positions, normals and texture
//! coordinates share one index, and the faces of each (group, material) pair become one
//! [`Primitive`]. The faces of one object or group name (`o`, `g`) form one mesh placed once
//! at the identity: OBJ has no hierarchy or instancing. MTL's Phong/Whitted fields are kept verbatim;
//! a missing `.mtl` is a warning (the default material is used), a missing `map_Kd` texture is
//! an error.

use std::collections::HashMap;
use std::io::{BufReader, Cursor};
use std::path::{Path, PathBuf};

use glam::{Mat4, Vec2, Vec3};

use super::material::{Material, Texture};
use super::{obj_parse, Instance, LoadError, Mesh, Primitive, Scene, SceneSettings};

/// Loads an `.obj` file with the material libraries and textures it names.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // The files named, in order, each once (a set beside the list: a hostile MTL may name
    // a hundred thousand maps).
    let named = std::cell::RefCell::new((Vec::new(), std::collections::HashSet::new()));
    let mut scene = load_with(path, &bytes, |name| {
        let file = dir.join(name);
        let bytes = super::read_referenced_file(&file);
        let (list, seen) = &mut *named.borrow_mut();
        if seen.insert(file.clone()) {
            list.push(file);
        }
        bytes
    })?;
    scene.sources = named.into_inner().0;
    Ok(scene)
}

/// Loads OBJ text `bytes`; `read` fetches the files it references (material libraries,
/// textures) by their name relative to the OBJ. `path` names the scene in messages. This is
/// how the built-in scene loads from memory.
pub fn load_with(
    path: &Path,
    bytes: &[u8],
    read: impl Fn(&Path) -> std::io::Result<Vec<u8>>,
) -> Result<Scene, LoadError> {
    let obj_error = |message: String| LoadError::Obj {
        path: path.to_path_buf(),
        message,
    };
    let geometry = obj_parse::parse(bytes)
        .map_err(|e| obj_error(format!("line {}: {}", e.line, e.message)))?;
    let mut scene = Scene::default();
    // Each library once: `mtllib a.mtl` repeated ten thousand times would otherwise add all of
    // a.mtl's materials ten thousand times.
    let mut seen = std::collections::HashSet::new();
    let mut mtl_materials = Vec::new();
    for library in &geometry.libraries {
        let mtl = Path::new(library);
        if !seen.insert(same_file_key(mtl)) {
            continue;
        }
        match read(mtl) {
            Ok(data) => {
                let text = colours_for_tobj(&data).map_err(|why| {
                    obj_error(format!("material library {}: {why}", mtl.display()))
                })?;
                let (materials, _) = tobj::load_mtl_buf(&mut BufReader::new(Cursor::new(
                    &text[..],
                )))
                .map_err(|e| obj_error(format!("material library {}: {e}", mtl.display())))?;
                mtl_materials.extend(materials);
            }
            Err(e) => scene.warnings.messages.push(format!(
                "{}: material library {}: {e}; using the default material",
                path.display(),
                mtl.display()
            )),
        }
    }
    let mut textures = TextureCache::default();
    for m in &mtl_materials {
        let mut mat = convert_material(m, path)?;
        if let Some(tex) = &m.diffuse_texture {
            mat.diffuse_texture = Some(textures.load(&read, tex, path, &mut scene.textures)?);
        }
        scene.materials.push(mat);
    }
    // By name; a later library's material of the same name wins, as in tobj.
    let by_name: HashMap<&str, usize> = scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name.as_str(), i))
        .collect();
    let mut unknown = std::collections::HashSet::new();
    for group in &geometry.groups {
        if let Some(name) = group.material.as_deref() {
            if !name.is_empty() && !by_name.contains_key(name) && unknown.insert(name) {
                scene.warnings.messages.push(format!(
                    "{}: usemtl {name}: no material of that name in the material libraries; using the default material",
                    path.display()
                ));
            }
        }
    }
    scene.settings = directives(&geometry.directives, path)?;
    scene.warnings.skipped_non_triangle_primitives += geometry.skipped;
    // One mesh per object/group name (`o`/`g`), in order of first use, each placed once: they
    // are the objects compositors pick in Cryptomatte. Meshes used once are baked into the
    // top-level BVH, so splitting costs nothing in tracing.
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut mesh_of: HashMap<&str, usize> = HashMap::new();
    let mut indexer = Indexer::new(geometry.positions.len());
    for group in &geometry.groups {
        let material = group
            .material
            .as_deref()
            .and_then(|n| by_name.get(n).copied());
        let Some(prim) = indexer.primitive(&geometry, group, material) else {
            continue;
        };
        let next = scene.meshes.len();
        let m = *mesh_of.entry(group.name.as_str()).or_insert(next);
        if m == next {
            let name = if group.name.is_empty() {
                stem.clone()
            } else {
                group.name.clone()
            };
            scene.meshes.push(Mesh {
                name,
                primitives: Vec::new(),
            });
            scene
                .instances
                .push(Instance::new(m, Mat4::IDENTITY, String::new()));
        }
        scene.meshes[m].primitives.push(prim);
    }
    Ok(scene)
}

/// Gives each distinct (position, texture coordinate, normal) of a group one vertex, as the
/// renderer's single-index meshes need. Most files use one index for all three (or only
/// positions): then a table indexed by position does it, stamped per group so it is never
/// cleared; other files go through a hash map.
struct Indexer {
    stamp: Vec<u32>,
    local: Vec<u32>,
    group: u32,
}

impl Indexer {
    fn new(positions: usize) -> Indexer {
        Indexer {
            stamp: vec![0; positions],
            local: vec![0; positions],
            group: 0,
        }
    }

    fn primitive(
        &mut self,
        g: &obj_parse::ObjGeometry,
        group: &obj_parse::Group,
        material: Option<usize>,
    ) -> Option<Primitive> {
        use obj_parse::NONE;
        if group.corners.is_empty() {
            return None;
        }
        // Texture coordinates and normals only where every corner has them.
        let uv = group.corners.iter().all(|c| c.vt != NONE);
        let normal = group.corners.iter().all(|c| c.vn != NONE);
        let key = |c: &obj_parse::Corner| {
            (
                c.v,
                if uv { c.vt } else { NONE },
                if normal { c.vn } else { NONE },
            )
        };
        let aligned = group
            .corners
            .iter()
            .all(|c| (!uv || c.vt == c.v) && (!normal || c.vn == c.v));
        let mut order: Vec<(u32, u32, u32)> = Vec::new();
        let mut indices: Vec<u32> = Vec::with_capacity(group.corners.len());
        if aligned {
            self.group += 1;
            for c in &group.corners {
                let v = c.v as usize;
                if self.stamp[v] != self.group {
                    self.stamp[v] = self.group;
                    self.local[v] = order.len() as u32;
                    order.push(key(c));
                }
                indices.push(self.local[v]);
            }
        } else {
            let mut seen: HashMap<(u32, u32, u32), u32> = HashMap::new();
            for c in &group.corners {
                let k = key(c);
                let next = order.len() as u32;
                let i = *seen.entry(k).or_insert(next);
                if i == next {
                    order.push(k);
                }
                indices.push(i);
            }
        }
        let positions = order.iter().map(|k| g.positions[k.0 as usize]).collect();
        let normals = if normal {
            order.iter().map(|k| g.normals[k.2 as usize]).collect()
        } else {
            Vec::new()
        };
        // OBJ's v axis points up from the image's bottom row; textures are stored top row first.
        let uvs = if uv {
            order
                .iter()
                .map(|k| {
                    let t = g.texcoords[k.1 as usize];
                    Vec2::new(t.x, 1.0 - t.y)
                })
                .collect()
        } else {
            Vec::new()
        };
        Some(Primitive {
            positions,
            normals,
            uvs,
            uvs1: Vec::new(),
            colors: Vec::new(),
            tangents: Vec::new(),
            triangles: indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect::<Vec<_>>()
                .into(),
            material,
            copied_from: Vec::new(),
        })
    }
}

/// MTL text as tobj can take it. tobj reads `Ka`/`Kd`/`Ks`/`Ke` with `take(3)` and unwraps the
/// conversion to an array, so a colour with fewer than three numbers panics it. The MTL format
/// lets `g` and `b` default to `r` (`Kd 0.5` is grey), so one number is expanded to three; none
/// or two are an error naming the line.
fn colours_for_tobj(data: &[u8]) -> Result<std::borrow::Cow<'_, [u8]>, String> {
    // The expanded line of a colour with one number, `None` for lines left as they are.
    let expand = |n: usize, line: &[u8]| -> Result<Option<String>, String> {
        let Ok(text) = std::str::from_utf8(line) else {
            return Ok(None); // tobj refuses it ("read error")
        };
        let mut words = text.split_whitespace();
        let Some(key @ ("Ka" | "Kd" | "Ks" | "Ke")) = words.next() else {
            return Ok(None);
        };
        let values: Vec<&str> = words.take(3).collect();
        if values.len() == 3 || values.iter().any(|v| v.parse::<f32>().is_err()) {
            return Ok(None); // three numbers, or a parse error tobj reports
        }
        match values[..] {
            [r] => Ok(Some(format!("{key} {r} {r} {r}"))),
            _ => Err(format!(
                "line {}: '{}' needs three numbers (or one for all three channels)",
                n + 1,
                text.trim()
            )),
        }
    };
    let lines = || data.split(|&b| b == b'\n').enumerate();
    let mut changed = false;
    for (n, line) in lines() {
        changed |= expand(n, line)?.is_some();
    }
    if !changed {
        return Ok(std::borrow::Cow::Borrowed(data));
    }
    let mut out = Vec::with_capacity(data.len() + 64);
    for (n, line) in lines() {
        match expand(n, line)? {
            Some(new) => out.extend_from_slice(new.as_bytes()),
            None => out.extend_from_slice(line),
        }
        out.push(b'\n');
    }
    Ok(std::borrow::Cow::Owned(out))
}

/// Rendering defaults in comment lines: `# raytree: attenuation a0 a1 a2`, `# raytree:
/// background r g b`, `# raytree: ambient r g b` (other OBJ readers ignore comments).
/// `lines` are the parser's (line number, text after `# raytree:`).
fn directives(lines: &[(usize, String)], path: &Path) -> Result<SceneSettings, LoadError> {
    let mut settings = SceneSettings::default();
    for (n, rest) in lines {
        let mut words = rest.split_whitespace();
        let key = words.next().unwrap_or("");
        let values: Vec<f32> = words.filter_map(|w| w.parse().ok()).collect();
        let bad = |why: &str| {
            LoadError::invalid(
                path,
                format!("line {n}: '# raytree: {}': {why}", rest.trim()),
            )
        };
        let [a, b, c] = values[..] else {
            return Err(bad("expected three numbers"));
        };
        if ![a, b, c].iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(bad("values must be finite and non-negative"));
        }
        match key {
            "attenuation" if a + b + c > 0.0 => settings.attenuation = Some([a, b, c]),
            "attenuation" => return Err(bad("the coefficients must not all be zero")),
            "background" => settings.background = Some(Vec3::new(a, b, c)),
            "ambient" => settings.ambient = Some(Vec3::new(a, b, c)),
            _ => return Err(bad("unknown setting (attenuation, background, ambient)")),
        }
    }
    Ok(settings)
}

fn parse_floats<const N: usize>(text: &str) -> Option<[f32; N]> {
    let mut out = [0.0; N];
    let mut it = text.split_whitespace();
    for slot in out.iter_mut() {
        *slot = it.next()?.parse().ok()?;
    }
    Some(out)
}

fn convert_material(m: &tobj::Material, path: &Path) -> Result<Material, LoadError> {
    let v3 = |a: Option<[f32; 3]>, default: Vec3| a.map(Vec3::from_array).unwrap_or(default);
    let extra = |key: &str| m.unknown_param.get(key).map(String::as_str);
    // `d` is opacity; `Tr` its complement (some exporters write one, some the other).
    let dissolve = match (m.dissolve, extra("Tr")) {
        (Some(d), _) => d,
        (None, Some(tr)) => 1.0 - parse_floats::<1>(tr).map_or(0.0, |[t]| t),
        (None, None) => 1.0,
    };
    // `Tf r g b`, or a single value for all three channels.
    let transmission_filter = match extra("Tf") {
        Some(text) => parse_floats::<3>(text)
            .map(Vec3::from_array)
            .or_else(|| parse_floats::<1>(text).map(|[t]| Vec3::splat(t)))
            .ok_or_else(|| {
                LoadError::invalid(path, format!("material '{}': bad Tf '{text}'", m.name))
            })?,
        None => Vec3::ZERO,
    };
    let illum = m.illumination_model;
    if let Some(i) = illum {
        if i > 10 {
            return Err(LoadError::invalid(
                path,
                format!("material '{}': illum {i} is not a model of 0–10", m.name),
            ));
        }
    }
    Ok(Material {
        name: m.name.clone(),
        ambient: v3(m.ambient, Vec3::ZERO),
        diffuse: v3(m.diffuse, Vec3::splat(0.8)),
        specular: v3(m.specular, Vec3::ZERO),
        shininess: m.shininess.unwrap_or(1.0),
        ior: m.optical_density.unwrap_or(1.0),
        dissolve,
        transmission_filter,
        emission: v3(m.emissive, Vec3::ZERO),
        illum,
        diffuse_texture: None,
        pbr: None,
    })
}

/// A referenced file's name with `.` steps and doubled separators dropped, so that `t.png`,
/// `./t.png` and `.//t.png` are read (and decoded) once.
fn same_file_key(name: &Path) -> PathBuf {
    name.components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .collect()
}

/// Decodes each texture file once, however many materials name it.
#[derive(Default)]
struct TextureCache {
    by_path: HashMap<PathBuf, usize>,
}

impl TextureCache {
    fn load(
        &mut self,
        read: &impl Fn(&Path) -> std::io::Result<Vec<u8>>,
        name: &str,
        scene_path: &Path,
        textures: &mut Vec<Texture>,
    ) -> Result<usize, LoadError> {
        // MTL texture statements may carry options (`-bm 1 file.png`); the file is the last word.
        let file = name.split_whitespace().last().unwrap_or(name);
        let full = PathBuf::from(file);
        if let Some(&i) = self.by_path.get(&same_file_key(&full)) {
            return Ok(i);
        }
        let bytes = read(&full).map_err(|e| LoadError::MissingReference {
            path: scene_path.to_path_buf(),
            referenced: file.to_string(),
            message: e.to_string(),
        })?;
        let rgba = super::image_decode::decode_rgba8(&bytes).map_err(|e| LoadError::Texture {
            path: scene_path.to_path_buf(),
            texture: file.to_string(),
            message: format!("not a decodable PNG/JPEG image: {e}"),
        })?;
        if rgba.width == 0 || rgba.height == 0 {
            return Err(LoadError::Texture {
                path: scene_path.to_path_buf(),
                texture: file.to_string(),
                message: format!(
                    "the image is {}×{} pixels; a texture needs at least one",
                    rgba.width, rgba.height
                ),
            });
        }
        textures.push(Texture {
            name: file.to_string(),
            width: rgba.width,
            height: rgba.height,
            rgba8: rgba.pixels,
        });
        self.by_path
            .insert(same_file_key(&full), textures.len() - 1);
        Ok(textures.len() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn quads_are_triangulated_and_materials_parsed() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "m.mtl",
            "newmtl glass\nKa 0.1 0.1 0.1\nKd 0.2 0.3 0.4\nKs 1 1 1\nNs 50\nNi 1.5\nTr 0.75\nTf 0.9 0.8 0.7\nKe 0 0 0\nillum 7\n",
        );
        let obj = write(
            dir.path(),
            "q.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl glass\nf 1 2 3 4\n",
        );
        let s = load(&obj).unwrap();
        assert_eq!(s.unique_triangle_count(), 2);
        let m = &s.materials[0];
        assert_eq!(m.diffuse, Vec3::new(0.2, 0.3, 0.4));
        assert_eq!(m.shininess, 50.0);
        assert_eq!(m.ior, 1.5);
        assert!((m.dissolve - 0.25).abs() < 1e-6);
        assert_eq!(m.transmission_filter, Vec3::new(0.9, 0.8, 0.7));
        assert_eq!(m.illum, Some(7));
        assert_eq!(s.meshes[0].primitives[0].material, Some(0));
    }

    #[test]
    fn raytree_comment_directives_set_scene_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let obj = write(
            dir.path(),
            "d.obj",
            &format!("# raytree: attenuation 1 0 0.5\n# raytree: background 0.1 0.2 0.3\n{body}"),
        );
        let s = load(&obj).unwrap();
        assert_eq!(s.settings.attenuation, Some([1.0, 0.0, 0.5]));
        assert_eq!(s.settings.background, Some(Vec3::new(0.1, 0.2, 0.3)));
        let bad = write(
            dir.path(),
            "b.obj",
            &format!("# raytree: attenuation 0 0 0\n{body}"),
        );
        assert!(load(&bad).unwrap_err().to_string().contains("line 1"));
        let bad = write(
            dir.path(),
            "c.obj",
            &format!("# raytree: glow 1 1 1\n{body}"),
        );
        assert!(load(&bad).is_err());
    }

    #[test]
    fn a_missing_mtl_is_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let obj = write(
            dir.path(),
            "t.obj",
            "mtllib nowhere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        );
        let s = load(&obj).unwrap();
        assert_eq!(s.unique_triangle_count(), 1);
        assert!(
            s.warnings.messages[0].contains("nowhere.mtl"),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn face_indices_out_of_range_are_errors_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        // Relative texture-coordinate/normal indices before the first one overflowed tobj.
        for (body, needle) in [
            (
                "vt 0 0\nf 1/-5 2/-5 3/-5\n",
                "line 5: texture coordinate index -5 out of range",
            ),
            (
                "vn 0 0 1\nf 1//-9 2//1 3//1\n",
                "line 5: normal index -9 out of range",
            ),
            (
                "vn 0 0 1\nf 1//9223372036854775807 2//1 3//1\n",
                "normal index 9223372036854775807",
            ),
            ("f -4 1 2\n", "line 4: vertex index -4 out of range"),
            ("f 1 2 4\n", "line 4: face index past the end"),
            ("f 1 2 x\n", "'x' is not an integer"),
        ] {
            let obj = write(dir.path(), "i.obj", &format!("{tri}{body}"));
            let e = load(&obj).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("i.obj"), "{body}: {e}");
        }
        // What other readers accept still loads: a face before its vertices (exported at the end), `vt`
        // indices in a file without texture coordinates (ignored), points and lines (skipped).
        for body in [
            "f 1 2 4\nv 1 1 0\n",
            "f 1/7 2/7 3/7\n",
            "f 1/0 2/0 3/0\n",
            "p 99\nl 1 99\nf -3 -2 -1\n",
        ] {
            let obj = write(dir.path(), "ok.obj", &format!("{tri}{body}"));
            let s = load(&obj).unwrap_or_else(|e| panic!("{body}: {e}"));
            assert_eq!(s.unique_triangle_count(), 1, "{body}");
        }
    }

    #[test]
    fn colours_with_one_number_are_grey_and_with_two_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let obj = write(dir.path(), "c.obj", &format!("mtllib c.mtl\n{tri}"));
        write(
            dir.path(),
            "c.mtl",
            "newmtl g\r\nKd 0.5\r\nKs 1 1 1\r\nKa 0.25\n",
        );
        let s = load(&obj).unwrap();
        assert_eq!(s.materials[0].diffuse, Vec3::splat(0.5));
        assert_eq!(s.materials[0].specular, Vec3::ONE);
        assert_eq!(s.materials[0].ambient, Vec3::splat(0.25));
        // tobj unwraps a three-element array: two numbers, or none, panicked it.
        for colour in ["Kd 0.78 0.7878", "Ke", "Ka\t1 2"] {
            write(dir.path(), "c.mtl", &format!("newmtl g\n{colour}\n"));
            let e = load(&obj).unwrap_err().to_string();
            assert!(
                e.contains("material library c.mtl") && e.contains("line 2"),
                "{colour}: {e}"
            );
        }
        // A word where the third number should be is tobj's parse error (no panic either).
        write(dir.path(), "c.mtl", "newmtl g\nKa 1 2 # three?\n");
        let e = load(&obj).unwrap_err().to_string();
        assert!(
            e.contains("material library c.mtl: material parse error"),
            "{e}"
        );
    }

    #[test]
    fn a_missing_texture_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "m.mtl", "newmtl a\nmap_Kd gone.png\n");
        let obj = write(
            dir.path(),
            "t.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        );
        let e = load(&obj).unwrap_err().to_string();
        assert!(e.contains("gone.png") && e.contains("t.obj"), "{e}");
    }
}

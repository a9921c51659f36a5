//! PLY loader (Turk's polygon file format, as the Stanford scan repository, MeshLab, Open3D
//! and 3D scanners write it): ASCII, binary little-endian and binary big-endian; every scalar
//! type (`char` … `double` and their `int8` … `float64` names); the `vertex` element's x, y, z,
//! optional normals (nx, ny, nz), texture coordinates (u, v / s, t / texture_u, texture_v)
//! and colours (red, green, blue, alpha: integers scaled to [0, 1]); the `face` element's
//! `vertex_indices` (or `vertex_index`) lists of any length, fan-triangulated. Other elements
//! and properties are read past. One mesh, placed once at the identity, with the default
//! material.
//!
//! Files are untrusted: every count is checked against the bytes that are left before
//! anything is allocated for it, and a malformed header, a short body or a non-number is an
//! error naming the element and the record.

use std::path::Path;

use glam::{Vec2, Vec3, Vec4};

use super::{load_mesh_file, LoadError, Primitive, Scene};

/// Loads a `.ply` file.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    load_mesh_file(path, parse, |path, message| LoadError::Ply {
        path,
        message,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    Little,
    Big,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// The largest value of an integer type (colours are scaled by it), 1 for floats.
    fn full_scale(self) -> f64 {
        match self {
            Scalar::I8 => 127.0,
            Scalar::U8 => 255.0,
            Scalar::I16 => 32767.0,
            Scalar::U16 => 65535.0,
            Scalar::I32 => 2147483647.0,
            Scalar::U32 => 4294967295.0,
            Scalar::F32 | Scalar::F64 => 1.0,
        }
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar {
        name: String,
        ty: Scalar,
    },
    List {
        name: String,
        count: Scalar,
        item: Scalar,
    },
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// The header: format, elements, and where the body starts.
fn header(bytes: &[u8]) -> Result<(Format, Vec<Element>, usize), String> {
    let end = find(bytes, b"end_header")
        .ok_or("no 'end_header' line (not a PLY file, or a truncated header)")?;
    let mut body = end + b"end_header".len();
    // The header ends at the end of its line (\n or \r\n).
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) == Some(&b'\n') {
        body += 1;
    }
    let text = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not text")?;
    let mut lines = text.lines().map(str::trim);
    if lines.next() != Some("ply") {
        return Err("the file does not start with 'ply'".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.enumerate() {
        let words: Vec<&str> = line.split_whitespace().collect();
        let bad = |why: &str| format!("header line {}: {why}: '{line}'", n + 2);
        match words.as_slice() {
            [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", kind, _version] => {
                format = Some(match *kind {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Little,
                    "binary_big_endian" => Format::Big,
                    _ => return Err(bad("unknown format")),
                });
            }
            ["element", name, count] => elements.push(Element {
                name: (*name).to_string(),
                count: count.parse().map_err(|_| bad("bad element count"))?,
                properties: Vec::new(),
            }),
            ["property", "list", count, item, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad("property before any element"))?;
                e.properties.push(Property::List {
                    name: (*name).to_string(),
                    count: Scalar::parse(count).ok_or_else(|| bad("unknown type"))?,
                    item: Scalar::parse(item).ok_or_else(|| bad("unknown type"))?,
                });
            }
            ["property", ty, name] => {
                let e = elements
                    .last_mut()
                    .ok_or_else(|| bad("property before any element"))?;
                e.properties.push(Property::Scalar {
                    name: (*name).to_string(),
                    ty: Scalar::parse(ty).ok_or_else(|| bad("unknown type"))?,
                });
            }
            _ => return Err(bad("not a header line")),
        }
    }
    let format = format.ok_or("no 'format' line")?;
    Ok((format, elements, body))
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Reads values from the body in the file's format.
struct Body<'a> {
    bytes: &'a [u8],
    at: usize,
    format: Format,
}

impl Body<'_> {
    fn left(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn value(&mut self, ty: Scalar) -> Result<f64, String> {
        if self.format == Format::Ascii {
            return self.word();
        }
        let n = ty.size();
        let b = self
            .bytes
            .get(self.at..self.at + n)
            .ok_or("the file ends inside the body")?;
        self.at += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.format == Format::Big {
            a[..n].reverse();
        }
        Ok(match ty {
            Scalar::I8 => f64::from(a[0] as i8),
            Scalar::U8 => f64::from(a[0]),
            Scalar::I16 => f64::from(i16::from_le_bytes([a[0], a[1]])),
            Scalar::U16 => f64::from(u16::from_le_bytes([a[0], a[1]])),
            Scalar::I32 => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Scalar::U32 => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Scalar::F32 => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Scalar::F64 => f64::from_le_bytes(a),
        })
    }

    /// The next whitespace-separated number of an ASCII body.
    fn word(&mut self) -> Result<f64, String> {
        let b = self.bytes;
        while self.at < b.len() && b[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        let start = self.at;
        while self.at < b.len() && !b[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        if start == self.at {
            return Err("the file ends inside the body".into());
        }
        let text = std::str::from_utf8(&b[start..self.at]).map_err(|_| "a value is not text")?;
        text.parse::<f64>().map_err(|_| {
            format!(
                "'{}' is not a number",
                text.chars().take(40).collect::<String>()
            )
        })
    }

    /// The fewest bytes one value can take in the body (for checking counts up front).
    fn min_value_bytes(&self, ty: Scalar) -> usize {
        match self.format {
            Format::Ascii => 2,
            _ => ty.size(),
        }
    }
}

/// What a vertex property feeds.
#[derive(Clone, Copy)]
enum Slot {
    Position(usize),
    Normal(usize),
    Uv(usize),
    Color(usize, f64),
    Skip,
}

fn vertex_slot(name: &str, ty: Scalar) -> Slot {
    match name {
        "x" => Slot::Position(0),
        "y" => Slot::Position(1),
        "z" => Slot::Position(2),
        "nx" => Slot::Normal(0),
        "ny" => Slot::Normal(1),
        "nz" => Slot::Normal(2),
        "u" | "s" | "texture_u" | "texture_s" => Slot::Uv(0),
        "v" | "t" | "texture_v" | "texture_t" => Slot::Uv(1),
        "red" | "r" => Slot::Color(0, ty.full_scale()),
        "green" | "g" => Slot::Color(1, ty.full_scale()),
        "blue" | "b" => Slot::Color(2, ty.full_scale()),
        "alpha" | "a" => Slot::Color(3, ty.full_scale()),
        _ => Slot::Skip,
    }
}

/// The mesh of a PLY file.
fn parse(bytes: &[u8]) -> Result<Primitive, String> {
    let (format, elements, start) = header(bytes)?;
    let mut body = Body {
        bytes,
        at: start,
        format,
    };
    let mut prim = Primitive::default();
    let mut saw_vertices = false;
    for e in &elements {
        // Each record takes at least this many bytes: a count beyond the file is refused
        // before its arrays are allocated.
        let min_record: usize = e
            .properties
            .iter()
            .map(|p| match p {
                Property::Scalar { ty, .. } => body.min_value_bytes(*ty),
                Property::List { count, .. } => body.min_value_bytes(*count),
            })
            .sum::<usize>()
            .max(1);
        // (An ASCII body's last value needs no separator after it.)
        let room = body.left() + usize::from(format == Format::Ascii);
        if e.count > room / min_record {
            return Err(format!(
                "element '{}' declares {} records, more than the {} bytes left can hold",
                e.name,
                e.count,
                body.left()
            ));
        }
        let record_error =
            |r: usize, why: String| format!("element '{}' record {r}: {why}", e.name);
        match e.name.as_str() {
            "vertex" if !saw_vertices => {
                saw_vertices = true;
                let slots: Vec<Slot> = e
                    .properties
                    .iter()
                    .map(|p| match p {
                        Property::Scalar { name, ty } => vertex_slot(name, *ty),
                        Property::List { .. } => Slot::Skip,
                    })
                    .collect();
                let has = |f: fn(&Slot) -> bool| slots.iter().any(f);
                if !has(|s| matches!(s, Slot::Position(_))) {
                    return Err("the vertex element has no x, y, z".into());
                }
                let normals = has(|s| matches!(s, Slot::Normal(_)));
                let uvs = has(|s| matches!(s, Slot::Uv(_)));
                let colors = has(|s| matches!(s, Slot::Color(..)));
                prim.positions.reserve(e.count);
                for r in 0..e.count {
                    let (mut p, mut n, mut uv) = (Vec3::ZERO, Vec3::ZERO, Vec2::ZERO);
                    let mut c = Vec4::ONE;
                    for (prop, slot) in e.properties.iter().zip(&slots) {
                        match prop {
                            Property::Scalar { ty, .. } => {
                                let v = body.value(*ty).map_err(|w| record_error(r, w))?;
                                match *slot {
                                    Slot::Position(i) => p[i] = v as f32,
                                    Slot::Normal(i) => n[i] = v as f32,
                                    Slot::Uv(i) => uv[i] = v as f32,
                                    Slot::Color(i, scale) => c[i] = (v / scale) as f32,
                                    Slot::Skip => {}
                                }
                            }
                            Property::List { count, item, .. } => {
                                skip_list(&mut body, *count, *item)
                                    .map_err(|w| record_error(r, w))?
                            }
                        }
                    }
                    prim.positions.push(p);
                    if normals {
                        prim.normals.push(n);
                    }
                    if uvs {
                        // PLY's v runs up the image; the scene's (glTF's) down.
                        prim.uvs.push(Vec2::new(uv.x, 1.0 - uv.y));
                    }
                    if colors {
                        prim.colors.push(c);
                    }
                }
            }
            "face" => {
                let triangles = std::sync::Arc::make_mut(&mut prim.triangles);
                triangles.reserve(e.count);
                let mut corners: Vec<u32> = Vec::new();
                for r in 0..e.count {
                    for prop in &e.properties {
                        match prop {
                            Property::List { name, count, item }
                                if name == "vertex_indices" || name == "vertex_index" =>
                            {
                                corners.clear();
                                let n = list_length(&mut body, *count, *item)
                                    .map_err(|w| record_error(r, w))?;
                                for _ in 0..n {
                                    let v = body.value(*item).map_err(|w| record_error(r, w))?;
                                    if !(v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0) {
                                        return Err(record_error(
                                            r,
                                            format!("vertex index {v} is not a vertex"),
                                        ));
                                    }
                                    corners.push(v as u32);
                                }
                                for k in 1..corners.len().saturating_sub(1) {
                                    triangles.push([corners[0], corners[k], corners[k + 1]]);
                                }
                            }
                            Property::List { count, item, .. } => {
                                skip_list(&mut body, *count, *item)
                                    .map_err(|w| record_error(r, w))?
                            }
                            Property::Scalar { ty, .. } => {
                                body.value(*ty).map_err(|w| record_error(r, w))?;
                            }
                        }
                    }
                }
            }
            _ => {
                for r in 0..e.count {
                    for prop in &e.properties {
                        match prop {
                            Property::List { count, item, .. } => {
                                skip_list(&mut body, *count, *item)
                                    .map_err(|w| record_error(r, w))?
                            }
                            Property::Scalar { ty, .. } => {
                                body.value(*ty).map_err(|w| record_error(r, w))?;
                            }
                        }
                    }
                }
            }
        }
    }
    if !saw_vertices {
        return Err("no vertex element".into());
    }
    Ok(prim)
}

/// A list's length, checked against the bytes left.
fn list_length(body: &mut Body<'_>, count: Scalar, item: Scalar) -> Result<usize, String> {
    let n = body.value(count)?;
    if !(n >= 0.0 && n.fract() == 0.0) {
        return Err(format!("list length {n} is not a count"));
    }
    let n = n as usize;
    if n > body.left() / body.min_value_bytes(item).max(1) + 1 {
        return Err(format!("a list of {n} values is longer than the file"));
    }
    Ok(n)
}

fn skip_list(body: &mut Body<'_>, count: Scalar, item: Scalar) -> Result<(), String> {
    let n = list_length(body, count, item)?;
    if body.format == Format::Ascii {
        for _ in 0..n {
            body.word()?;
        }
    } else {
        let bytes = n * item.size();
        if bytes > body.left() {
            return Err("the file ends inside the body".into());
        }
        body.at += bytes;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment a quad\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\nproperty uchar red\n\
        property uchar green\nproperty uchar blue\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n\
        0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 255 255 255\n4 0 1 2 3\n";

    #[test]
    fn an_ascii_quad_is_two_triangles_with_colours() {
        let p = parse(ASCII.as_bytes()).unwrap();
        assert_eq!(p.positions.len(), 4);
        assert_eq!(*p.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(p.colors[1], Vec4::new(0.0, 1.0, 0.0, 1.0));
        assert!(p.normals.is_empty());
    }

    /// The same quad in both binary byte orders, with a skipped property and element.
    #[test]
    fn binary_files_of_either_byte_order_read_alike() {
        for (format, big) in [("binary_little_endian", false), ("binary_big_endian", true)] {
            let mut b = format!(
                "ply\nformat {format} 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
                 property float z\nproperty double confidence\nelement face 1\n\
                 property list uchar uint vertex_index\nelement edge 1\nproperty int vertex1\n\
                 property int vertex2\nend_header\n"
            )
            .into_bytes();
            let f32b = |v: f32| {
                if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                }
            };
            for (x, y) in [(0.0f32, 0.0f32), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                for v in [x, y, 0.0] {
                    b.extend(f32b(v));
                }
                b.extend(if big {
                    0.5f64.to_be_bytes()
                } else {
                    0.5f64.to_le_bytes()
                });
            }
            b.push(4);
            for i in 0..4u32 {
                b.extend(if big {
                    i.to_be_bytes()
                } else {
                    i.to_le_bytes()
                });
            }
            for v in [0i32, 1] {
                b.extend(if big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            let p = parse(&b).unwrap();
            assert_eq!(p.positions[2], Vec3::new(1.0, 1.0, 0.0), "{format}");
            assert_eq!(p.triangles.len(), 2);
        }
    }

    #[test]
    fn malformed_files_are_errors_naming_what_is_wrong() {
        let cases: [(&[u8], &str); 6] = [
            (b"plyx\n", "end_header"),
            (b"ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nend_header\n1\n", "more than"),
            (b"ply\nformat zip 1.0\nend_header\n", "unknown format"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 nan-ish\n", "is not a number"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 -1 2\n", "is not a vertex"),
            (b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00", "more than"),
        ];
        for (bytes, needle) in cases {
            let e = parse(bytes).unwrap_err();
            assert!(e.contains(needle), "{e}");
        }
    }
}

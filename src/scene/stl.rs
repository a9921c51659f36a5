//! STL loader (the stereolithography format CAD tools and 3D printers use): binary (an 80-byte
//! header, a triangle count, 50 bytes a triangle) and ASCII (`solid` … `facet` … `outer loop`
//! … `vertex x y z` … `endsolid`). STL is a triangle soup: vertices at the same position are
//! welded (by their exact bits, in order of first appearance) so that the surface is smooth
//! where the mesh is, its normals generated from the faces as for an OBJ without `vn`; the
//! facet normals are not used. One mesh, placed once at the identity, with the default
//! material.
//!
//! A file is binary when its size is what its triangle count says (an ASCII file may not start
//! with `solid`, and some binary ones do); a count that does not fit the file is an error, as
//! is an ASCII vertex that is not three numbers.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;

use super::{load_mesh_file, LoadError, Primitive, Scene};

/// Loads a `.stl` file.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    load_mesh_file(path, parse, |path, message| LoadError::Stl {
        path,
        message,
    })
}

fn parse(bytes: &[u8]) -> Result<Primitive, String> {
    let declared = bytes
        .get(80..84)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize);
    let binary_size = declared.and_then(|n| n.checked_mul(50)?.checked_add(84));
    let corners = if binary_size == Some(bytes.len()) {
        binary(bytes)
    } else if bytes.trim_ascii_start().starts_with(b"solid") {
        ascii(bytes)?
    } else {
        return Err(match (declared, binary_size) {
            (Some(n), Some(size)) => format!(
                "a binary STL of {n} triangles has {size} bytes, the file {} (and it is not \
                 ASCII STL: no 'solid')",
                bytes.len()
            ),
            _ => format!(
                "{} bytes: too short for a binary STL, and not ASCII STL",
                bytes.len()
            ),
        });
    };
    Ok(weld(&corners))
}

/// The corners of a binary file's triangles.
fn binary(bytes: &[u8]) -> Vec<Vec3> {
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    bytes[84..]
        .chunks_exact(50)
        .flat_map(|t| {
            (0..3).map(move |k| {
                let v = &t[12 + 12 * k..24 + 12 * k];
                Vec3::new(f(&v[0..4]), f(&v[4..8]), f(&v[8..12]))
            })
        })
        .collect()
}

/// The corners of an ASCII file's facets (a loop of more than three vertices is a fan), parsed
/// in parallel: the text is cut into pieces after `endfacet` lines, each parsed alone, the
/// corners joined in file order.
fn ascii(bytes: &[u8]) -> Result<Vec<Vec3>, String> {
    use rayon::prelude::*;
    let text = std::str::from_utf8(bytes).map_err(|_| "an ASCII STL that is not text")?;
    const PIECE: usize = 1 << 20;
    let mut pieces = Vec::new();
    let mut start = 0;
    while start < text.len() {
        let mut end = (start + PIECE).min(text.len());
        if end < text.len() {
            end = text[end..]
                .find("endfacet")
                .and_then(|k| text[end + k..].find('\n').map(|j| end + k + j + 1))
                .unwrap_or(text.len());
        }
        pieces.push(start..end);
        start = end;
    }
    // Line numbers in messages count from the piece's start: add the lines before it.
    let parsed: Vec<Result<Vec<Vec3>, (usize, String)>> = pieces
        .par_iter()
        .map(|r| ascii_piece(&text[r.clone()]))
        .collect();
    let mut corners = Vec::new();
    for (r, p) in pieces.iter().zip(parsed) {
        match p {
            Ok(c) => corners.extend(c),
            Err((line, why)) => {
                let before = text[..r.start].bytes().filter(|&b| b == b'\n').count();
                return Err(format!("line {}: {why}", before + line + 1));
            }
        }
    }
    Ok(corners)
}

/// One piece of an ASCII file: its corners, or the line (within the piece) that is wrong.
fn ascii_piece(text: &str) -> Result<Vec<Vec3>, (usize, String)> {
    let mut corners = Vec::new();
    let mut facet: Vec<Vec3> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vertex") => {
                let mut v = [0.0f32; 3];
                for c in &mut v {
                    *c = words
                        .next()
                        .and_then(|w| w.parse().ok())
                        .ok_or_else(|| (n, "a vertex needs three numbers".to_string()))?;
                }
                facet.push(Vec3::from(v));
            }
            Some("endloop") | Some("endfacet") => {
                for k in 1..facet.len().saturating_sub(1) {
                    corners.extend([facet[0], facet[k], facet[k + 1]]);
                }
                facet.clear();
            }
            _ => {}
        }
    }
    Ok(corners)
}

/// A multiply–rotate hash of a position's bits (std's SipHash was a third of a binary
/// STL's load; positions are not chosen to collide here, and a collision only costs time).
#[derive(Default)]
struct PositionHasher(u64);

impl std::hash::Hasher for PositionHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u32(u32::from(b));
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.0 = (self.0.rotate_left(5) ^ u64::from(v)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u32(v as u32);
    }
}

type Welds = HashMap<[u32; 3], u32, std::hash::BuildHasherDefault<PositionHasher>>;

/// One vertex per distinct position (exact bits), triangles indexing them.
fn weld(corners: &[Vec3]) -> Primitive {
    let mut index = Welds::with_capacity_and_hasher(corners.len() / 4, Default::default());
    let mut prim = Primitive::default();
    let mut ids = Vec::with_capacity(corners.len());
    for &c in corners {
        // +0 and −0 are one position.
        let key = (c + Vec3::ZERO).to_array().map(f32::to_bits);
        let id = *index.entry(key).or_insert_with(|| {
            prim.positions.push(c);
            (prim.positions.len() - 1) as u32
        });
        ids.push(id);
    }
    prim.triangles = ids
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect::<Vec<_>>()
        .into();
    prim
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary_of(triangles: &[[Vec3; 3]]) -> Vec<u8> {
        let mut b = vec![b's'; 80];
        b.extend((triangles.len() as u32).to_le_bytes());
        for t in triangles {
            b.extend([0u8; 12]);
            for v in t {
                for c in v.to_array() {
                    b.extend(c.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    }

    #[test]
    fn binary_and_ascii_quads_weld_to_four_vertices() {
        let (a, b, c, d) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        let bin = parse(&binary_of(&[[a, b, c], [a, c, d]])).unwrap();
        assert_eq!(bin.positions, vec![a, b, c, d]);
        assert_eq!(*bin.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let text = "solid quad\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n\
                    vertex 1 1 0\n  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n\
                    vertex 0 0 0\n vertex 1 1 0\n vertex 0 1 0\n endloop\n endfacet\nendsolid quad\n";
        let asc = parse(text.as_bytes()).unwrap();
        assert_eq!(asc.positions, bin.positions);
        assert_eq!(asc.triangles, bin.triangles);
    }

    #[test]
    fn malformed_files_are_errors() {
        let mut short = binary_of(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
        short.truncate(100);
        assert!(parse(&short)
            .unwrap_err()
            .contains("has 134 bytes, the file 100"));
        let e = parse(b"solid x\n facet\nvertex 1 2\n").unwrap_err();
        assert!(e.contains("line 3: a vertex needs three numbers"), "{e}");
        assert!(parse(b"tiny").unwrap_err().contains("too short"));
    }
}

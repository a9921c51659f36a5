//! OBJ geometry text → vertices and triangles grouped by (group, material), parsed on every
//! core.
//!
//! The text is cut into chunks at line ends. A first pass counts each chunk's lines and `v`,
//! `vt`, `vn` statements, so the second pass, again one task per chunk, knows where each
//! chunk's vertices start and resolves relative (negative) indices on the spot. Faces are fans
//! of their corners; a positive index may name a vertex defined later in the file (some
//! exporters write faces first) and is checked once all are known. Nothing is allocated per
//! vertex or face: numbers are read straight from the bytes into the output arrays.
//!
//! Statements: `v x y z [w]`, `vt u [v [w]]`, `vn x y z`, `f` with `v`, `v/vt`, `v//vn` or
//! `v/vt/vn` corners, `o`/`g` (a new group), `usemtl`, `mtllib`; `l` and `p` (lines and points)
//! and faces of fewer than three corners are counted and skipped; `s`, comments and anything
//! else are ignored. Errors name the line.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// An index that is not there (a corner without `vt` or `vn`).
pub(super) const NONE: u32 = u32::MAX;
/// Bytes per chunk: small enough to balance two to many cores, large enough that the per-chunk
/// work (a task, a few vectors) does not matter.
const CHUNK_BYTES: usize = 1 << 18;

/// One corner of a triangle: 0-based indices into positions, texture coordinates and normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Corner {
    pub v: u32,
    pub vt: u32,
    pub vn: u32,
}

/// Triangles that share a group name and a material name, in file order of first use.
#[derive(Debug, Default)]
pub(super) struct Group {
    pub name: String,
    pub material: Option<String>,
    /// Three corners per triangle.
    pub corners: Vec<Corner>,
}

/// Everything geometric an OBJ file holds.
#[derive(Debug, Default)]
pub(super) struct ObjGeometry {
    pub positions: Vec<Vec3>,
    pub texcoords: Vec<Vec2>,
    pub normals: Vec<Vec3>,
    pub groups: Vec<Group>,
    /// Material library names in order of appearance.
    pub libraries: Vec<String>,
    /// `l` and `p` statements and faces of one or two corners, skipped.
    pub skipped: usize,
    /// Comment lines starting `# raytree:`: (1-based line, the text after the colon).
    pub directives: Vec<(usize, String)>,
}

/// Where parsing stopped: the 1-based line and what is wrong there.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ParseError {
    pub line: usize,
    pub message: String,
}

/// What one chunk's first pass counts.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    lines: usize,
    v: usize,
    vt: usize,
    vn: usize,
}

/// A change of group or material before the chunk's corner at `at`.
#[derive(Debug)]
enum Switch {
    Group(String),
    Material(String),
}

#[derive(Debug, Default)]
struct Chunk {
    positions: Vec<Vec3>,
    texcoords: Vec<Vec2>,
    normals: Vec<Vec3>,
    corners: Vec<Corner>,
    switches: Vec<(usize, Switch)>,
    libraries: Vec<String>,
    skipped: usize,
    directives: Vec<(usize, String)>,
}

/// Parses OBJ text.
pub(super) fn parse(bytes: &[u8]) -> Result<ObjGeometry, ParseError> {
    let chunks = split(bytes);
    let counts: Vec<Counts> = chunks.par_iter().map(|c| count(c)).collect();
    let mut bases = Vec::with_capacity(chunks.len());
    let mut total = Counts::default();
    for c in &counts {
        bases.push(total);
        total.lines += c.lines;
        total.v += c.v;
        total.vt += c.vt;
        total.vn += c.vn;
    }
    let parsed: Vec<Result<Chunk, ParseError>> = chunks
        .par_iter()
        .zip(&bases)
        .map(|(c, base)| parse_chunk(c, base, &total))
        .collect();
    let mut geometry = ObjGeometry {
        positions: Vec::with_capacity(total.v),
        texcoords: Vec::with_capacity(total.vt),
        normals: Vec::with_capacity(total.vn),
        ..ObjGeometry::default()
    };
    let mut chunks = Vec::with_capacity(parsed.len());
    for p in parsed {
        chunks.push(p?);
    }
    let limits = [total.v, total.vt, total.vn];
    if let Err((k, at)) = merge(&mut geometry, chunks, limits) {
        let c = &split(bytes)[k];
        return Err(ParseError {
            line: bases[k].lines + line_of_corner(c, at),
            message: format!(
                "face index past the end: the file has {} vertices, {} texture coordinates, {} normals",
                limits[0], limits[1], limits[2]
            ),
        });
    }
    Ok(geometry)
}

/// The text cut after line ends into pieces of about [`CHUNK_BYTES`].
fn split(bytes: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = bytes;
    while rest.len() > CHUNK_BYTES {
        let cut = rest[CHUNK_BYTES..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(rest.len(), |p| CHUNK_BYTES + p + 1);
        let (head, tail) = rest.split_at(cut);
        out.push(head);
        rest = tail;
    }
    if !rest.is_empty() || out.is_empty() {
        out.push(rest);
    }
    out
}

fn lines(chunk: &[u8]) -> impl Iterator<Item = &[u8]> {
    // A final line without '\n' is a line; the empty piece after a final '\n' is not.
    let end = chunk.len() - usize::from(chunk.last() == Some(&b'\n'));
    chunk[..end].split(|&b| b == b'\n')
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\x0b' | b'\x0c')
}

/// The statement keyword of a line and the rest after it.
fn keyword(line: &[u8]) -> (&[u8], &[u8]) {
    let start = line
        .iter()
        .position(|&b| !is_space(b))
        .unwrap_or(line.len());
    let line = &line[start..];
    let end = line.iter().position(|&b| is_space(b)).unwrap_or(line.len());
    (&line[..end], &line[end..])
}

fn count(chunk: &[u8]) -> Counts {
    let mut c = Counts::default();
    for line in lines(chunk) {
        c.lines += 1;
        match keyword(line).0 {
            b"v" => c.v += 1,
            b"vt" => c.vt += 1,
            b"vn" => c.vn += 1,
            _ => {}
        }
    }
    c
}

/// Whitespace-separated words of `rest`.
fn words(rest: &[u8]) -> impl Iterator<Item = &[u8]> {
    rest.split(|&b| is_space(b)).filter(|w| !w.is_empty())
}

fn number(word: &[u8]) -> Option<f32> {
    std::str::from_utf8(word).ok()?.parse().ok()
}

/// Up to `N` numbers of a `v`/`vt`/`vn` line; at least `need` of them.
fn numbers<const N: usize>(rest: &[u8], need: usize, what: &str) -> Result<[f32; N], String> {
    let mut out = [0.0; N];
    let mut n = 0;
    for w in words(rest).take(N) {
        out[n] = number(w)
            .ok_or_else(|| format!("{what}: '{}' is not a number", String::from_utf8_lossy(w)))?;
        n += 1;
    }
    if n < need {
        return Err(format!("{what} needs {need} numbers, has {n}"));
    }
    Ok(out)
}

/// The text after a keyword, trimmed: a name.
fn name(rest: &[u8]) -> String {
    String::from_utf8_lossy(rest.trim_ascii()).into_owned()
}

/// An OBJ index as 0-based: positive from the first element of the file, negative back from
/// `defined` (the elements defined before this line). Range against the whole file is checked
/// at the merge.
fn index(word: &[u8], defined: usize, what: &str) -> Result<u32, String> {
    let text = std::str::from_utf8(word).ok();
    let value: i64 = text.and_then(|t| t.parse().ok()).ok_or_else(|| {
        format!(
            "{what} index '{}' is not an integer",
            String::from_utf8_lossy(word)
        )
    })?;
    let resolved = if value > 0 {
        value - 1
    } else if value < 0 {
        i64::try_from(defined).unwrap_or(i64::MAX) + value
    } else {
        return Err(format!("{what} index 0 (OBJ counts from 1)"));
    };
    if resolved < 0 {
        return Err(format!(
            "{what} index {value} out of range: reaches before the first one ({defined} defined so far)"
        ));
    }
    u32::try_from(resolved)
        .ok()
        .filter(|&i| i != NONE)
        .ok_or_else(|| format!("{what} index {value} out of range (too large)"))
}

fn parse_chunk(chunk: &[u8], base: &Counts, total: &Counts) -> Result<Chunk, ParseError> {
    let mut out = Chunk::default();
    let mut corners: Vec<Corner> = Vec::with_capacity(8);
    for (k, line) in lines(chunk).enumerate() {
        let fail = |message: String| ParseError {
            line: base.lines + k + 1,
            message,
        };
        let (key, rest) = keyword(line);
        match key {
            b"v" => {
                let [x, y, z] = numbers::<3>(rest, 3, "v").map_err(fail)?;
                out.positions.push(Vec3::new(x, y, z));
            }
            b"vt" => {
                let [u, v] = numbers::<2>(rest, 1, "vt").map_err(fail)?;
                out.texcoords.push(Vec2::new(u, v));
            }
            b"vn" => {
                let [x, y, z] = numbers::<3>(rest, 3, "vn").map_err(fail)?;
                out.normals.push(Vec3::new(x, y, z));
            }
            b"f" => {
                corners.clear();
                let defined = [
                    base.v + out.positions.len(),
                    base.vt + out.texcoords.len(),
                    base.vn + out.normals.len(),
                ];
                let present = [true, total.vt > 0, total.vn > 0];
                for w in words(rest) {
                    corners.push(corner(w, defined, present).map_err(fail)?);
                }
                if corners.len() < 3 {
                    out.skipped += 1;
                    continue;
                }
                for i in 1..corners.len() - 1 {
                    out.corners
                        .extend_from_slice(&[corners[0], corners[i], corners[i + 1]]);
                }
            }
            b"o" | b"g" => out
                .switches
                .push((out.corners.len(), Switch::Group(name(rest)))),
            b"usemtl" => out
                .switches
                .push((out.corners.len(), Switch::Material(name(rest)))),
            b"mtllib" => out
                .libraries
                .extend(words(rest).map(|w| String::from_utf8_lossy(w).into_owned())),
            b"l" | b"p" => out.skipped += 1,
            _ if key.first() == Some(&b'#') => {
                let text = line.trim_ascii_start();
                if let Some(rest) = text.strip_prefix(b"# raytree:") {
                    out.directives.push((
                        base.lines + k + 1,
                        String::from_utf8_lossy(rest).into_owned(),
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

/// `v`, `v/vt`, `v//vn` or `v/vt/vn`. As other readers do, a texture coordinate or normal
/// index is ignored when it is 0 or the file has none of that kind (`present`).
fn corner(word: &[u8], defined: [usize; 3], present: [bool; 3]) -> Result<Corner, String> {
    let mut parts = word.split(|&b| b == b'/');
    let v = index(parts.next().unwrap_or_default(), defined[0], "vertex")?;
    let optional = |part: Option<&[u8]>, k: usize, what: &str| match part {
        Some(p) if !p.is_empty() && present[k] && p != b"0" => index(p, defined[k], what),
        _ => Ok(NONE),
    };
    let vt = optional(parts.next(), 1, "texture coordinate")?;
    let vn = optional(parts.next(), 2, "normal")?;
    if parts.next().is_some() {
        return Err(format!(
            "face corner '{}' has more than three indices",
            String::from_utf8_lossy(word)
        ));
    }
    Ok(Corner { v, vt, vn })
}

/// The 1-based line within `chunk` of the face that made triangle corner `at`.
fn line_of_corner(chunk: &[u8], at: usize) -> usize {
    let mut made = 0;
    for (k, line) in lines(chunk).enumerate() {
        let (key, rest) = keyword(line);
        if key == b"f" {
            made += 3 * words(rest).count().saturating_sub(2);
            if made > at {
                return k + 1;
            }
        }
    }
    1
}

/// Concatenates the chunks, checks every index against the file's counts (an index past them:
/// `Err((chunk, corner))`) and sorts the triangles into groups.
fn merge(
    g: &mut ObjGeometry,
    chunks: Vec<Chunk>,
    limits: [usize; 3],
) -> Result<(), (usize, usize)> {
    let (mut group, mut material) = (String::new(), None::<String>);
    let mut index_of: std::collections::HashMap<(String, Option<String>), usize> =
        std::collections::HashMap::new();
    for (k, chunk) in chunks.into_iter().enumerate() {
        let bad = chunk.corners.iter().position(|c| {
            c.v as usize >= limits[0]
                || (c.vt != NONE && c.vt as usize >= limits[1])
                || (c.vn != NONE && c.vn as usize >= limits[2])
        });
        if let Some(at) = bad {
            return Err((k, at));
        }
        g.positions.extend_from_slice(&chunk.positions);
        g.texcoords.extend_from_slice(&chunk.texcoords);
        g.normals.extend_from_slice(&chunk.normals);
        g.libraries.extend(chunk.libraries);
        g.directives.extend(chunk.directives);
        g.skipped += chunk.skipped;
        let mut from = 0;
        let mut switches = chunk.switches.into_iter().peekable();
        loop {
            let to = switches.peek().map_or(chunk.corners.len(), |(at, _)| *at);
            if to > from {
                let key = (group.clone(), material.clone());
                let next = g.groups.len();
                let i = *index_of.entry(key).or_insert(next);
                if i == next {
                    g.groups.push(Group {
                        name: group.clone(),
                        material: material.clone(),
                        corners: Vec::new(),
                    });
                }
                g.groups[i]
                    .corners
                    .extend_from_slice(&chunk.corners[from..to]);
            }
            from = to;
            match switches.next() {
                Some((_, Switch::Group(n))) => group = n,
                Some((_, Switch::Material(m))) => material = Some(m),
                None => break,
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(v: u32, vt: u32, vn: u32) -> Corner {
        Corner { v, vt, vn }
    }

    #[test]
    fn statements_and_corner_forms() {
        let g = parse(
            b"# comment\nmtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0 1\r\nv 1 1 0\nv 0 1 0\nvt 0.5\nvt 0 1 0\n\
              vn 0 0 1\ng quad\nusemtl red\nf 1/1/1 2/2/1 3/1/1 4/2/1\ns off\nf -4//-1 -3//1 -2//1\nl 1 2\nf 1 2\n",
        )
        .unwrap();
        assert_eq!(g.positions.len(), 4);
        assert_eq!(g.positions[1], Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(g.texcoords, [Vec2::new(0.5, 0.0), Vec2::new(0.0, 1.0)]);
        assert_eq!(g.normals, [Vec3::Z]);
        assert_eq!(g.libraries, ["a.mtl", "b.mtl"]);
        assert_eq!(g.skipped, 2, "the line and the two-corner face");
        assert_eq!(g.groups.len(), 1);
        let q = &g.groups[0];
        assert_eq!(
            (q.name.as_str(), q.material.as_deref()),
            ("quad", Some("red"))
        );
        assert_eq!(
            q.corners,
            [
                c(0, 0, 0),
                c(1, 1, 0),
                c(2, 0, 0),
                c(0, 0, 0),
                c(2, 0, 0),
                c(3, 1, 0),
                c(0, NONE, 0),
                c(1, NONE, 0),
                c(2, NONE, 0),
            ]
        );
    }

    /// Groups and materials switch mid-file; faces of the same pair join one group; a face
    /// may come before the vertices it names.
    #[test]
    fn groups_by_name_and_material_and_forward_references() {
        let g = parse(b"f 1 2 3\no a\nusemtl m\nf 1 2 3\no b\nf 1 2 3\no a\nf 3 2 1\nv 0 0 0\nv 1 0 0\nv 0 1 0\n")
            .unwrap();
        let names: Vec<(&str, Option<&str>, usize)> = g
            .groups
            .iter()
            .map(|g| (g.name.as_str(), g.material.as_deref(), g.corners.len()))
            .collect();
        assert_eq!(
            names,
            [("", None, 3), ("a", Some("m"), 6), ("b", Some("m"), 3)]
        );
    }

    /// Bad input is an error naming the line, never a panic: index 0, an index before the
    /// first vertex, past the last, too large, not a number, too few coordinates.
    #[test]
    fn bad_statements_name_their_line() {
        for (text, line, words) in [
            ("v 0 0 0\nf 0 1 1\n", 2, "index 0"),
            ("v 0 0 0\nvt 0 0\nf 1/-2 1/1 1/1\n", 3, "before the first"),
            ("v 0 0 0\nf -2 1 1\n", 2, "before the first"),
            (
                "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\nf 1 2 4\n",
                5,
                "the file has 3 vertices, 0 texture",
            ),
            (
                "v 0 0 0\nvt 0 0\nf 1/2 1/1 1/1\n",
                3,
                "past the end: the file has 1 vertices, 1 texture",
            ),
            ("v 0 0 0\nf 1 1 99999999999999999999\n", 2, "not an integer"),
            ("v 0 0 0\nf 1 1 4294967296\n", 2, "too large"),
            ("v 0 0 0\nf 1 1 x\n", 2, "not an integer"),
            ("v 0 0\n", 1, "needs 3 numbers"),
            ("\n\nvn 1 z 0\n", 3, "not a number"),
            ("v 0 0 0\nf 1/1/1/1 1 1\n", 2, "more than three"),
        ] {
            let e = parse(text.as_bytes()).unwrap_err();
            assert_eq!(e.line, line, "{text:?}: {e:?}");
            assert!(e.message.contains(words), "{text:?}: {e:?}");
        }
        assert!(parse(b"").unwrap().groups.is_empty());
        // Texture coordinate and normal indices of kinds the file lacks, or 0, are ignored.
        let g = parse(b"v 0 0 0\nf 1/7/-9 1/0/3 1//1\n# raytree: ambient 1 1 1\n").unwrap();
        assert_eq!(g.groups[0].corners[0], c(0, NONE, NONE));
        assert_eq!(g.directives, [(3, " ambient 1 1 1".to_string())]);
        assert!(parse(b"\xff\xfe garbage\n").unwrap().groups.is_empty());
    }

    /// Split into many chunks, the text parses to exactly what one chunk gives, relative
    /// indices included.
    #[test]
    fn chunks_agree_with_one_pass() {
        let mut text = String::new();
        for i in 0..40_000 {
            text.push_str(&format!("v {i} {} 0\nvn 0 0 1\n", i % 7));
            if i >= 2 {
                text.push_str("f -3//-1 -2//-2 -1//-3\n");
            }
            if i % 5000 == 0 {
                text.push_str(&format!("g part{}\n", i / 10000));
            }
        }
        assert!(text.len() > 4 * CHUNK_BYTES);
        let many = parse(text.as_bytes()).unwrap();
        let one = {
            let mut g = ObjGeometry::default();
            let all = count(text.as_bytes());
            let c = parse_chunk(text.as_bytes(), &Counts::default(), &all).unwrap();
            let limits = [c.positions.len(), c.texcoords.len(), c.normals.len()];
            merge(&mut g, vec![c], limits).unwrap();
            g
        };
        assert_eq!(many.positions, one.positions);
        assert_eq!(many.normals, one.normals);
        assert_eq!(many.groups.len(), one.groups.len());
        for (a, b) in many.groups.iter().zip(&one.groups) {
            assert_eq!((&a.name, &a.corners), (&b.name, &b.corners));
        }
        // part0 … part3; the unnamed group before `g part0` has no faces.
        assert_eq!(many.groups.len(), 4);
    }
}

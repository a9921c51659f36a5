//! Hostile input through the built binary: the corpus in `tests/corpus/` (written by
//! `tests/corpus/generate.py`) and cases built here at run time (directories, devices, files too
//! large to commit). Every malformed scene must give exit code 3, one `error: ` message naming
//! the file and the problem, no panic, no output file, quickly and in bounded memory. The
//! `warn-*` files are the documented exceptions: what is unusable (zero-area triangles, an
//! undeclared material) is skipped with a warning and the render goes ahead.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

/// Each corpus scene file and what its message must contain besides the file name.
const CASES: &[(&str, &[&str])] = &[
    // 0-byte files.
    ("empty.obj", &["no triangles"]),
    ("empty.gltf", &["empty (0 bytes)"]),
    ("empty.glb", &["empty (0 bytes)"]),
    // Truncated files.
    ("truncated.gltf", &["malformed glTF", "EOF while parsing"]),
    ("truncated-header.glb", &["GLB", "truncated header"]),
    ("truncated-json.glb", &["GLB", "the file has 40"]),
    (
        "truncated-bin.glb",
        &["GLB", "header says 528 bytes, the file has 520"],
    ),
    ("overlong.glb", &["GLB", "header says 1073741824 bytes"]),
    // Offsets, strides, indices, accessors.
    (
        "accessor-offset.gltf",
        &["accessor 0", "offset 4000", "do not fit"],
    ),
    (
        "view-offset.gltf",
        &["buffer view 0", "lies outside buffer 0"],
    ),
    (
        "stride-small.gltf",
        &["byteStride 4 is smaller than the element"],
    ),
    ("stride-overrun.gltf", &["stride 252", "do not fit"]),
    (
        "index-out-of-range.gltf",
        &["index [0, 1, 7] out of range", "vertex count 3"],
    ),
    ("accessor-missing.gltf", &["accessor 9 out of range"]),
    // 2^31 counts over tiny buffers.
    (
        "count-2e31-positions.gltf",
        &["2147483648 elements", "do not fit"],
    ),
    (
        "count-2e31-indices.gltf",
        &["2147483648 elements", "do not fit"],
    ),
    ("count-2e31-no-view.gltf", &["bufferView", "Missing data"]),
    (
        "count-2e31-sparse.gltf",
        &["sparse indices", "2147483648 elements"],
    ),
    (
        "buffer-length-2e31.gltf",
        &["44 bytes, but its byteLength is 2147483648"],
    ),
    (
        "viewless-2e24.gltf",
        &["16777216 elements without a buffer view", "budget"],
    ),
    // Buffer URIs.
    (
        "uri-parent.gltf",
        &["'../../etc/passwd'", "leaves the scene's folder"],
    ),
    ("uri-absolute.gltf", &["'/etc/passwd'", "absolute path"]),
    (
        "uri-file-scheme.gltf",
        &["'file:///etc/passwd'", "scheme 'file:' is not allowed"],
    ),
    ("uri-missing.gltf", &["referenced file missing.bin"]),
    // Non-finite positions.
    ("nan-position.gltf", &["vertex 1 has a non-finite position"]),
    ("nan-position.glb", &["vertex 1 has a non-finite position"]),
    ("inf-position.gltf", &["vertex 2 has a non-finite position"]),
    ("nan-position.obj", &["vertex 1 has a non-finite position"]),
    ("inf-position.obj", &["vertex 2 has a non-finite position"]),
    (
        "overflow-position.obj",
        &["vertex 1 has a non-finite position"],
    ),
    // Non-finite material, light and camera parameters.
    (
        "inf-material.gltf",
        &[
            "material 'hot'",
            "baseColorFactor [inf, 1.0, 1.0, 1.0] is not finite",
        ],
    ),
    (
        "inf-light.gltf",
        &["light 'sun'", "intensity [inf] is not finite"],
    ),
    (
        "inf-camera.gltf",
        &["camera 'eye'", "projection [inf, 1.0] is not finite"],
    ),
    (
        "nan-colour.obj",
        &["material 'm'", "Kd [NaN, NaN, NaN] is not finite"],
    ),
    // Only zero-area triangles: nothing left.
    ("zero-area.gltf", &["no triangles"]),
    ("zero-area.obj", &["no triangles"]),
    // Images that are not images, or whose headers lie.
    (
        "not-an-image.gltf",
        &["texture not-an-image.png", "not a decodable"],
    ),
    (
        "not-an-image.obj",
        &["texture not-an-image.png", "not a decodable"],
    ),
    (
        "zero-size-image.gltf",
        &["texture zero-size.png", "dimensions"],
    ),
    (
        "zero-size-image.obj",
        &["texture zero-size.png", "dimensions"],
    ),
    (
        "huge-size-image.gltf",
        &["texture huge-size.png", "Memory limit exceeded"],
    ),
    (
        "huge-size-image.obj",
        &["texture huge-size.png", "Memory limit exceeded"],
    ),
    // OBJ indices.
    (
        "negative-index.obj",
        &["line 4", "vertex index -5 out of range"],
    ),
    (
        "huge-index.obj",
        &["line 4", "vertex index 99999999999 out of range"],
    ),
    (
        "index-past-isize.obj",
        &["line 4", "'99999999999999999999' is not an integer"],
    ),
    (
        "zero-index.obj",
        &["line 4", "vertex index 0 (OBJ counts from 1)"],
    ),
    (
        "negative-texcoord-index.obj",
        &["line 5", "texture coordinate index -5"],
    ),
    ("negative-normal-index.obj", &["line 5", "normal index -9"]),
    (
        "huge-normal-index.obj",
        &["line 5", "normal index 7000000000000000000"],
    ),
    // MTL.
    (
        "bad-mtl.obj",
        &["material library bad-mtl.mtl", "parse error"],
    ),
    (
        "colour-two-numbers.obj",
        &["colour-two-numbers.mtl: line 2", "'Kd 0.78 0.7878'"],
    ),
    (
        "colour-missing.obj",
        &["colour-missing.mtl: line 2", "'Ks' needs three numbers"],
    ),
];

/// Corpus scenes that render with a warning (the documented skip-and-warn rules).
const WARNINGS: &[(&str, &str)] = &[
    ("warn-zero-area.obj", "dropped 2 zero-area triangle(s)"),
    ("warn-zero-area.gltf", "dropped 1 zero-area triangle(s)"),
    (
        "warn-colour-one-number.obj",
        "usemtl undeclared: no material",
    ),
];

/// A case that takes longer than this is hanging (or quadratic): they are all refused, or
/// done, in well under a second (0.01 s each measured). Not a speed target — speed is for
/// benchmarks — but a guard generous enough for a slow, loaded two-core machine running a
/// debug binary.
const HANG_GUARD: Duration = Duration::from_secs(60);

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

fn is_scene(name: &str) -> bool {
    [".obj", ".gltf", ".glb"].iter().any(|e| name.ends_with(e))
}

/// `raytree render SCENE -o OUT --width 16 --height 16 [--quiet]`; returns the output, the
/// time it took and whether OUT exists afterwards.
fn render(scene: &Path, out_dir: &Path, quiet: bool) -> (Output, Duration, bool) {
    let out = out_dir.join("out.exr");
    let mut args = vec![
        "render".to_string(),
        scene.to_string_lossy().into_owned(),
        "-o".into(),
        out.to_string_lossy().into_owned(),
        "--width".into(),
        "16".into(),
        "--height".into(),
        "16".into(),
    ];
    if quiet {
        args.push("--quiet".into());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let start = Instant::now();
    let o = common::raytree(&args);
    let took = start.elapsed();
    let written = out.exists();
    let _ = std::fs::remove_file(&out);
    (o, took, written)
}

/// The checks every refused scene passes; `needles` must all be in the message.
fn assert_refused(scene: &Path, o: &Output, took: Duration, written: bool, needles: &[&str]) {
    let err = common::stderr(o);
    let name = scene.file_name().unwrap().to_string_lossy();
    assert_eq!(o.status.code(), Some(3), "{name}: exit code; stderr: {err}");
    assert!(err.starts_with("error: "), "{name}: {err}");
    assert_eq!(err.lines().count(), 1, "{name}: one line expected: {err}");
    assert!(
        err.contains(&*name),
        "{name}: message does not name the file: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{name}: message lacks '{n}': {err}");
    }
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert!(!written, "{name}: an output file was written");
    assert!(took < HANG_GUARD, "{name}: took {took:?}");
}

#[test]
fn every_corpus_case_is_refused_with_a_message_naming_the_file_and_the_problem() {
    let out = tempfile::tempdir().unwrap();
    for (file, needles) in CASES {
        let scene = corpus().join(file);
        assert!(
            scene.is_file(),
            "{file} is missing: run tests/corpus/generate.py"
        );
        let (o, took, written) = render(&scene, out.path(), true);
        assert_refused(&scene, &o, took, written, needles);
    }
}

#[test]
fn warn_cases_render_with_the_warning() {
    let out = tempfile::tempdir().unwrap();
    for (file, warning) in WARNINGS {
        let scene = corpus().join(file);
        let (o, took, written) = render(&scene, out.path(), false);
        let err = common::stderr(&o);
        assert!(o.status.success(), "{file}: {err}");
        assert!(err.contains(warning), "{file}: lacks '{warning}': {err}");
        assert!(written, "{file}: no output");
        assert!(took < HANG_GUARD, "{file}: took {took:?}");
    }
}

#[test]
fn every_scene_file_in_the_corpus_has_a_case() {
    let listed: Vec<&str> = CASES
        .iter()
        .map(|c| c.0)
        .chain(WARNINGS.iter().map(|c| c.0))
        .collect();
    for entry in std::fs::read_dir(corpus()).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if is_scene(&name) {
            assert!(listed.contains(&name.as_str()), "{name} has no case");
        }
    }
}

/// The committed corpus is what the generator writes (so that it can be regenerated and
/// extended). Skipped, with a note, where there is no `python3`.
#[test]
fn the_generator_reproduces_the_committed_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let run = Command::new("python3")
        .arg(corpus().join("generate.py"))
        .arg(dir.path())
        .output();
    let run = match run {
        // 127: a `python3` shim without an interpreter behind it (pyenv, for one).
        Ok(r) if r.status.code() != Some(127) => r,
        _ => {
            eprintln!("python3 not found: generator check skipped");
            return;
        }
    };
    assert!(run.status.success(), "{}", common::stderr(&run));
    let mut generated = 0;
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name();
        let committed = std::fs::read(corpus().join(&name))
            .unwrap_or_else(|_| panic!("{name:?} is generated but not committed"));
        assert!(
            std::fs::read(entry.path()).unwrap() == committed,
            "{name:?} differs from what generate.py writes"
        );
        generated += 1;
    }
    let committed = std::fs::read_dir(corpus())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().is_file())
        .count()
        - 1; // generate.py itself
    assert_eq!(
        generated, committed,
        "files in tests/corpus/ that generate.py does not write"
    );
}

#[test]
fn a_directory_given_as_scene_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for name in ["scene.obj", "scene.gltf", "scene.glb", "no-extension"] {
        let d = tmp.path().join(name);
        std::fs::create_dir(&d).unwrap();
        let (o, took, written) = render(&d, tmp.path(), true);
        assert_refused(&d, &o, took, written, &["is a directory"]);
    }
}

/// Runs the binary with `args` and its address space limited to `mb` MiB (POSIX `ulimit -v`).
/// Address space grows with the machine's core count (a stack and a glibc malloc arena per
/// thread), so the run is held to two threads whatever the machine: `MALLOC_ARENA_MAX=2` and
/// Embree's `threads=2` (after the configuration CI sets in `RAYTREE_EMBREE_CONFIG`); a
/// render also takes `--threads 2`.
#[cfg(target_os = "linux")]
fn limited(mb: u64, args: &[&std::ffi::OsStr]) -> Output {
    let config = match std::env::var("RAYTREE_EMBREE_CONFIG") {
        Ok(c) if !c.trim().is_empty() => format!("{c},threads=2"),
        _ => "threads=2".to_string(),
    };
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {} && exec \"$0\" \"$@\"", mb * 1024))
        .arg(env!("CARGO_BIN_EXE_raytree"))
        .args(args)
        .env("MALLOC_ARENA_MAX", "2")
        .env("RAYTREE_EMBREE_CONFIG", config)
        .output()
        .expect("sh runs")
}

/// `raytree render` of `scene` at 16×16 on two threads within `mb` MiB of address space
/// ([`limited`]): an allocation sized from a count in the file would fail and abort (exit
/// code 134, not 3).
#[cfg(target_os = "linux")]
fn render_limited(scene: &Path, out_dir: &Path, mb: u64) -> (Output, Duration, bool) {
    let out = out_dir.join("out.exr");
    let start = Instant::now();
    let o = limited(
        mb,
        &[
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
            "--width".as_ref(),
            "16".as_ref(),
            "--height".as_ref(),
            "16".as_ref(),
            "--threads".as_ref(),
            "2".as_ref(),
            "--quiet".as_ref(),
        ],
    );
    let took = start.elapsed();
    let written = out.exists();
    let _ = std::fs::remove_file(&out);
    (o, took, written)
}

/// Counts of 2^31 (and 2^24 zeros) over buffers of a few bytes are refused quickly within a
/// 512 MiB address space, i.e. before anything of their size is allocated.
#[cfg(target_os = "linux")]
#[test]
fn huge_counts_are_refused_quickly_in_bounded_memory() {
    let out = tempfile::tempdir().unwrap();
    for file in [
        "count-2e31-positions.gltf",
        "count-2e31-indices.gltf",
        "count-2e31-no-view.gltf",
        "count-2e31-sparse.gltf",
        "buffer-length-2e31.gltf",
        "viewless-2e24.gltf",
        "huge-size-image.gltf",
        "huge-size-image.obj",
        "huge-index.obj",
        "huge-normal-index.obj",
    ] {
        let needles = CASES.iter().find(|c| c.0 == file).unwrap().1;
        let scene = corpus().join(file);
        let (o, took, written) = render_limited(&scene, out.path(), 512);
        assert_refused(&scene, &o, took, written, needles);
    }
}

/// A 1 KB file may not make the loader allocate gigabytes by reusing what it has: many
/// primitives reading one accessor (the decoding budget), or a long node name copied into
/// every instance of a node reached through many parents (names are cut to 200 characters).
#[cfg(target_os = "linux")]
#[test]
fn reuse_of_accessors_and_names_is_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let vertices = 4096; // 48 KiB of positions
    let mut bin = Vec::new();
    for i in 0..vertices {
        let bump = if i % 3 == 1 { 1.0 } else { 0.0 };
        for c in [(i % 64) as f32, (i / 64) as f32, bump] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let b64 = {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD.encode(&bin)
    };
    let doc = |primitives: usize, nodes: Value, scene_nodes: Value| {
        json!({
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": scene_nodes}],
            "nodes": nodes,
            "meshes": [{"primitives": vec![json!({"attributes": {"POSITION": 0}}); primitives]}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": vertices, "type": "VEC3",
                           "min": [0, 0, 0], "max": [63, 63, 1]}],
            "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
            "buffers": [{"byteLength": bin.len(),
                         "uri": format!("data:application/octet-stream;base64,{b64}")}]
        })
    };
    // 2000 primitives × 48 KiB = 94 MiB from a 66 KB file: over the budget (16 × 48 KiB + 1 MiB).
    let shared = tmp.path().join("shared-accessor.gltf");
    std::fs::write(
        &shared,
        doc(2000, json!([{"mesh": 0}]), json!([0])).to_string(),
    )
    .unwrap();
    let (o, took, written) = render_limited(&shared, tmp.path(), 512);
    assert_refused(
        &shared,
        &o,
        took,
        written,
        &["budget", "read too many times"],
    );
    // A morphed mesh placed by 2000 nodes: each placement's posed copy (4096 vertices) comes
    // out of the same budget, so 2000 of them are refused rather than allocated.
    let morphed = tmp.path().join("morphed-many-times.gltf");
    let mut d = doc(1, json!([]), json!([]));
    d["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 0}]);
    d["meshes"][0]["weights"] = json!([0.5]);
    d["nodes"] = Value::Array(vec![json!({"mesh": 0}); 2000]);
    d["scenes"][0]["nodes"] = json!((0..2000).collect::<Vec<_>>());
    std::fs::write(&morphed, d.to_string()).unwrap();
    let (o, took, written) = render_limited(&morphed, tmp.path(), 512);
    assert_refused(&morphed, &o, took, written, &["posed copy", "budget"]);
    // 10 primitives sharing it are fine (a mesh split by material does that).
    let fine = tmp.path().join("shared-ten-times.gltf");
    std::fs::write(&fine, doc(10, json!([{"mesh": 0}]), json!([0])).to_string()).unwrap();
    let (o, _, _) = render_limited(&fine, tmp.path(), 2048);
    assert!(o.status.success(), "{}", common::stderr(&o));

    // A node with a 1 MB name under 1000 parents: 1000 instances, each with a copy of the name
    // (1 GB) unless names are cut.
    let mut nodes: Vec<Value> = (0..1000)
        .map(|i| json!({"children": [1000], "translation": [0, 0, i]}))
        .collect();
    nodes.push(json!({"mesh": 0, "name": "n".repeat(1 << 20)}));
    let named = tmp.path().join("long-name-dag.gltf");
    std::fs::write(
        &named,
        doc(1, Value::Array(nodes), json!((0..1000).collect::<Vec<_>>())).to_string(),
    )
    .unwrap();
    let start = Instant::now();
    let o = limited(1024, &["info".as_ref(), named.as_os_str()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(start.elapsed() < HANG_GUARD);
}

/// A referenced device or FIFO is not read (`mtllib /dev/zero` would be read until memory runs
/// out): a material library that is not a regular file is a warning like a missing one, a
/// texture or buffer an error.
#[cfg(target_os = "linux")]
#[test]
fn references_to_devices_are_refused_without_reading_them() {
    let tmp = tempfile::tempdir().unwrap();
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let lib = tmp.path().join("zero-lib.obj");
    std::fs::write(&lib, format!("mtllib /dev/zero\n{tri}")).unwrap();
    let (o, took, written) = render(&lib, tmp.path(), false);
    let err = common::stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("material library /dev/zero: not a regular file"),
        "{err}"
    );
    assert!(written && took < HANG_GUARD);

    std::fs::write(tmp.path().join("zero.mtl"), "newmtl z\nmap_Kd /dev/zero\n").unwrap();
    let tex = tmp.path().join("zero-texture.obj");
    std::fs::write(&tex, format!("mtllib zero.mtl\nusemtl z\n{tri}")).unwrap();
    let (o, took, written) = render(&tex, tmp.path(), true);
    assert_refused(
        &tex,
        &o,
        took,
        written,
        &["/dev/zero", "not a regular file"],
    );

    // Inside the scene's folder, so the URI rules allow it: a symbolic link to a device.
    std::os::unix::fs::symlink("/dev/zero", tmp.path().join("zero.bin")).unwrap();
    let gltf = tmp.path().join("zero-buffer.gltf");
    let mut d: Value =
        serde_json::from_slice(&std::fs::read(corpus().join("uri-missing.gltf")).unwrap()).unwrap();
    d["buffers"][0]["uri"] = json!("zero.bin");
    std::fs::write(&gltf, d.to_string()).unwrap();
    let (o, took, written) = render(&gltf, tmp.path(), true);
    assert_refused(
        &gltf,
        &o,
        took,
        written,
        &["zero.bin", "not a regular file"],
    );
}

/// The glTF validator reports one error per element; a file with thousands of them still gets
/// a message of one short line (the first five and a count), not megabytes.
#[test]
fn thousands_of_validation_errors_give_a_short_message() {
    let tmp = tempfile::tempdir().unwrap();
    let mut d: Value =
        serde_json::from_slice(&std::fs::read(corpus().join("uri-missing.gltf")).unwrap()).unwrap();
    d["accessors"][0].as_object_mut().unwrap().remove("min");
    d["meshes"][0]["primitives"] = Value::Array(vec![json!({"attributes": {"POSITION": 0}}); 5000]);
    let scene = tmp.path().join("many-errors.gltf");
    std::fs::write(&scene, d.to_string()).unwrap();
    let (o, took, written) = render(&scene, tmp.path(), true);
    assert_refused(
        &scene,
        &o,
        took,
        written,
        &["invalid glTF", "min: Missing data", "and 4995 more errors"],
    );
    assert!(common::stderr(&o).len() < 2000, "{}", common::stderr(&o));
}

/// Images that share their bytes are decoded once: a thousand images naming one small PNG of
/// 2048 × 2048 pixels would otherwise decode 16 GiB.
#[cfg(target_os = "linux")]
#[test]
fn images_sharing_one_file_are_decoded_once() {
    let tmp = tempfile::tempdir().unwrap();
    let mut png = Vec::new();
    image::RgbaImage::new(2048, 2048)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    assert!(png.len() < 100_000, "{} bytes", png.len());
    std::fs::write(tmp.path().join("big.png"), &png).unwrap();
    let n = 1000;
    let mut d: Value =
        serde_json::from_slice(&std::fs::read(corpus().join("uri-missing.gltf")).unwrap()).unwrap();
    let data = serde_json::from_slice::<Value>(
        &std::fs::read(corpus().join("nan-position.gltf")).unwrap(),
    )
    .unwrap()["buffers"][0]["uri"]
        .clone();
    d["buffers"][0]["uri"] = data; // any 44 bytes will do: the positions do not matter here
    d["images"] = Value::Array((0..n).map(|_| json!({"uri": "big.png"})).collect());
    d["textures"] = Value::Array((0..n).map(|i| json!({"source": i})).collect());
    d["materials"] = Value::Array(
        (0..n)
            .map(|i| json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": i}}}))
            .collect(),
    );
    let scene = tmp.path().join("shared-image.gltf");
    std::fs::write(&scene, d.to_string()).unwrap();
    let o = limited(1024, &["info".as_ref(), scene.as_os_str()]);
    // The NaN position is refused after the textures are decoded: reaching that error (rather
    // than an allocation failure) means the decoding stayed within the limit.
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("non-finite position"), "{err}");
}

/// A material library named many times is read once (else each `mtllib` line adds all of its
/// materials again), and many different undeclared `usemtl` names are reported in linear time.
#[cfg(target_os = "linux")]
#[test]
fn repeated_material_libraries_and_names_stay_cheap() {
    let tmp = tempfile::tempdir().unwrap();
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let lib: String = (0..1000)
        .map(|i| format!("newmtl m{i}\nKd 1 1 1\n"))
        .collect();
    std::fs::write(tmp.path().join("lib.mtl"), lib).unwrap();
    let spellings = ["lib.mtl", "./lib.mtl", ".//lib.mtl"];
    let lines: String = (0..30_000)
        .map(|i| format!("mtllib {}\n", spellings[i % 3]))
        .collect();
    let repeated = tmp.path().join("repeated-mtllib.obj");
    std::fs::write(&repeated, format!("{tri}{lines}usemtl m5\nf 1 2 3\n")).unwrap();
    let start = Instant::now();
    let o = limited(
        1024,
        &["info".as_ref(), "--json".as_ref(), repeated.as_os_str()],
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let info: Value = serde_json::from_slice(&o.stdout).unwrap();
    let materials = &info["materials"];
    let count = materials
        .as_array()
        .map(Vec::len)
        .or_else(|| materials.as_u64().map(|n| n as usize));
    assert_eq!(count, Some(1000), "{materials}");
    assert!(start.elapsed() < HANG_GUARD);

    let names: String = (0..100_000)
        .map(|i| format!("usemtl undeclared{i}\nf 1 2 3\n"))
        .collect();
    let many = tmp.path().join("many-usemtl.obj");
    std::fs::write(&many, format!("{tri}{names}")).unwrap();
    let start = Instant::now();
    let o = common::raytree(&["info", many.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(start.elapsed() < HANG_GUARD, "{:?}", start.elapsed());
}

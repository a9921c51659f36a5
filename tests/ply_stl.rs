//! PLY and STL meshes: the Stanford bunny's OBJ converted by an independent script
//! (tests/independent/obj_to_ply_stl.py, Python's standard library) to binary PLY of both byte
//! orders, ASCII PLY, binary and ASCII STL loads as the same mesh and renders pixel-identical
//! to the OBJ; malformed files are errors naming the file.

mod common;

use std::path::Path;
use std::process::Command;

use raytree::scene::Scene;

const BUNNY: &str = "obj/stanford-bunny/stanford-bunny.obj";

/// The rendered image's channels (the EXR header, which names the file, left out).
fn pixels(path: &Path) -> Vec<Vec<f32>> {
    let image = exr::prelude::read_all_flat_layers_from_file(path).unwrap();
    image.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| c.sample_data.values_as_f32().collect())
        .collect()
}

fn render(scene: &Path, out: &Path) {
    let o = common::raytree(&[
        "render",
        scene.to_str().unwrap(),
        "--width",
        "96",
        "--height",
        "72",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "{}: {}",
        scene.display(),
        common::stderr(&o)
    );
}

#[test]
fn ply_and_stl_conversions_of_the_bunny_render_as_its_obj() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("bunny");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/obj_to_ply_stl.py");
    let run = Command::new("python3")
        .arg(&script)
        .arg(common::scene_path(BUNNY))
        .arg(&stem)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let obj = Scene::load(&common::scene_path(BUNNY)).unwrap();
    let want = &obj.meshes[0].primitives[0];
    let reference = dir.path().join("obj.exr");
    render(&common::scene_path(BUNNY), &reference);
    for ext in ["le.ply", "be.ply", "ascii.ply", "stl", "ascii.stl"] {
        let file = dir.path().join(format!("bunny.{ext}"));
        let scene = Scene::load(&file).unwrap_or_else(|e| panic!("{ext}: {e}"));
        let got = &scene.meshes[0].primitives[0];
        assert_eq!(got.triangles.len(), want.triangles.len(), "{ext}");
        // The same corners triangle by triangle (STL welds its own vertex order).
        for (a, b) in got.triangles.iter().zip(want.triangles.iter()) {
            let pa = a.map(|i| got.positions[i as usize]);
            let pb = b.map(|i| want.positions[i as usize]);
            assert_eq!(pa, pb, "{ext}");
        }
        let out = dir.path().join(format!("{ext}.exr"));
        render(&file, &out);
        assert!(
            pixels(&out) == pixels(&reference),
            "{ext}: pixels differ from the OBJ's"
        );
    }
}

#[test]
fn malformed_ply_and_stl_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes, needle) in [
        ("short.ply", &b"ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\nproperty float y\nproperty float z\nend_header\n"[..], "malformed PLY: element 'vertex' declares 1000 records"),
        ("noheader.ply", &b"ply\nformat ascii 1.0\n"[..], "malformed PLY: no 'end_header'"),
        ("cut.stl", &[0u8; 90][..], "malformed STL"),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let e = Scene::load(&path).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains(name), "{e}");
        let out = dir.path().join("out.exr");
        let o = common::raytree(&["render", path.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(3), "{}", common::stderr(&o));
        assert!(!out.exists());
    }
}

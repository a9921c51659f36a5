//! Every bad-input case through the binary: exit code, a message naming the file and the
//! problem, and no output file left behind.

mod common;

use std::path::{Path, PathBuf};

const TRIANGLE: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new() -> Case {
        Case {
            dir: tempfile::tempdir().unwrap(),
        }
    }

    fn file(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    fn out(&self) -> PathBuf {
        self.dir.path().join("out.exr")
    }

    /// Renders `scene` (small) with `extra` flags; returns (exit code, stderr).
    fn render(&self, scene: &Path, extra: &[&str]) -> (i32, String) {
        let out = self.out();
        let mut args = vec![
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--width",
            "16",
            "--height",
            "16",
            "--quiet",
        ];
        args.extend_from_slice(extra);
        let o = common::raytree(&args);
        (o.status.code().unwrap_or(-1), common::stderr(&o))
    }

    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// The render failed with `code`, named `needle` in its message, and wrote nothing.
    fn assert_fails(&self, scene: &Path, extra: &[&str], code: i32, needles: &[&str]) {
        let before = self.files();
        let (c, err) = self.render(scene, extra);
        assert_eq!(c, code, "exit code for {scene:?} {extra:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
        for n in needles {
            assert!(err.contains(n), "message lacks '{n}': {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(self.files(), before, "files written");
    }
}

#[test]
fn truncated_and_malformed_obj() {
    let c = Case::new();
    let p = c.file("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    c.assert_fails(&p, &[], 3, &["bad.obj", "index"]);
    let p = c.file("words.obj", "v zero 0 0\nf 1 2 3\n");
    c.assert_fails(&p, &[], 3, &["words.obj"]);
}

#[test]
fn non_finite_positions_are_rejected() {
    let c = Case::new();
    for (name, v) in [("nan.obj", "nan"), ("inf.obj", "inf")] {
        let p = c.file(name, format!("v {v} 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
        c.assert_fails(&p, &[], 3, &[name, "non-finite"]);
    }
}

#[test]
fn an_empty_scene_is_an_error() {
    let c = Case::new();
    let p = c.file("empty.obj", "# nothing here\n");
    c.assert_fails(&p, &[], 3, &["empty.obj", "no triangles"]);
    let p = c.file("zero.obj", "");
    c.assert_fails(&p, &[], 3, &["zero.obj"]);
    // Only degenerate triangles: nothing left either.
    let p = c.file("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
    c.assert_fails(&p, &[], 3, &["flat.obj", "no triangles"]);
}

#[test]
fn zero_area_triangles_are_skipped_with_a_warning() {
    let c = Case::new();
    // One good triangle, one with a repeated vertex, one with collinear vertices.
    let p = c.file(
        "some.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\nf 1 2 4\n",
    );
    let (code, err) = c.render(&p, &[]);
    assert_eq!(code, 0, "{err}");
    // --quiet silences warnings too; without it they show.
    let out = c.out();
    let o = common::raytree(&[
        "render",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "8",
        "--height",
        "8",
    ]);
    let err = common::stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("dropped 2 zero-area triangle(s)"), "{err}");
}

#[test]
fn a_missing_mtl_is_a_warning_and_a_missing_texture_an_error() {
    let c = Case::new();
    let p = c.file("nomtl.obj", format!("mtllib gone.mtl\n{TRIANGLE}"));
    let out = c.out();
    let o = common::raytree(&[
        "render",
        p.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "8",
        "--height",
        "8",
    ]);
    assert!(o.status.success());
    common::assert_stderr_contains(&o, "gone.mtl");
    std::fs::remove_file(&out).unwrap();

    c.file("tex.mtl", "newmtl t\nmap_Kd missing.png\n");
    let p = c.file("tex.obj", format!("mtllib tex.mtl\nusemtl t\n{TRIANGLE}"));
    c.assert_fails(&p, &[], 3, &["tex.obj", "missing.png"]);
    c.file("notimage.png", "this is not a PNG");
    c.file("bad.mtl", "newmtl t\nmap_Kd notimage.png\n");
    let p = c.file(
        "badtex.obj",
        format!("mtllib bad.mtl\nusemtl t\n{TRIANGLE}"),
    );
    c.assert_fails(&p, &[], 3, &["badtex.obj", "notimage.png"]);
}

#[test]
fn missing_files_directories_and_unknown_formats() {
    let c = Case::new();
    c.assert_fails(
        &c.dir.path().join("nowhere.obj"),
        &[],
        3,
        &["nowhere.obj", "cannot read"],
    );
    let d = c.dir.path().join("adir.obj");
    std::fs::create_dir(&d).unwrap();
    c.assert_fails(&d, &[], 3, &["adir.obj", "directory"]);
    let p = c.file("scene.fbx", "Kaydara FBX Binary");
    c.assert_fails(&p, &[], 3, &["scene.fbx", "unknown scene format"]);
    let p = c.file("scene.ply", "ply\n");
    c.assert_fails(&p, &[], 3, &["scene.ply", "malformed PLY"]);
}

#[test]
fn truncated_and_malformed_gltf() {
    let c = Case::new();
    let p = c.file(
        "cut.gltf",
        r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attr"#,
    );
    c.assert_fails(&p, &[], 3, &["cut.gltf"]);
    let glb = std::fs::read(common::scene_path("gltf/Box/glTF-Binary/Box.glb")).unwrap();
    let p = c.file("cut.glb", &glb[..glb.len() / 2]);
    c.assert_fails(&p, &[], 3, &["cut.glb"]);
    // The .gltf without its .bin.
    let text = std::fs::read(common::scene_path("gltf/Box/glTF/Box.gltf")).unwrap();
    let p = c.file("nobin.gltf", text);
    c.assert_fails(&p, &[], 3, &["nobin.gltf", "Box0.bin"]);
}

#[test]
fn unwritable_outputs_fail_before_rendering() {
    let c = Case::new();
    let scene = c.file("ok.obj", TRIANGLE);
    let missing_dir = c.dir.path().join("no/such/dir/out.exr");
    let o = common::raytree(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        missing_dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", common::stderr(&o));
    common::assert_stderr_contains(&o, "no/such/dir");
    let o = common::raytree(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        c.dir.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", common::stderr(&o));
    let bad_preview = c.dir.path().join("nope/p.png");
    c.assert_fails(
        &scene,
        &["--preview", bad_preview.to_str().unwrap()],
        4,
        &["nope"],
    );
}

#[test]
fn absurd_sizes_and_options_are_usage_errors() {
    let c = Case::new();
    let scene = c.file("ok.obj", TRIANGLE);
    let out = c.out();
    for args in [
        vec!["--width", "0"],
        vec!["--width", "1000000"],
        vec!["--height", "-5"],
        vec!["--width", "65536", "--height", "65536"],
        vec!["--look-from", "1,2"],
        vec!["--look-from", "1,2,nan"],
        vec!["--threads", "100000"],
        vec!["--filter-width", "0"],
        vec!["--filter-width", "1e9"],
        vec!["--filter", "gaussian"],
    ] {
        let mut all = vec![
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(&args);
        let o = common::raytree(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", common::stderr(&o));
        assert!(!out.exists(), "{args:?}");
    }
}

#[test]
fn bad_camera_options_name_the_problem() {
    let c = Case::new();
    let scene = c.file("ok.obj", TRIANGLE);
    c.assert_fails(
        &scene,
        &["--look-from", "1,1,1", "--look-at", "1,1,1"],
        3,
        &["same point"],
    );
    c.assert_fails(&scene, &["--camera", "7"], 3, &["no camera '7'"]);
    c.assert_fails(&scene, &["--fov", "200"], 3, &["--fov"]);
    c.assert_fails(
        &scene,
        &[
            "--look-from",
            "0,5,0",
            "--look-at",
            "0,0,0",
            "--up",
            "0,1,0",
        ],
        3,
        &["parallel"],
    );
}

#[test]
fn animation_options_name_the_problem() {
    let c = Case::new();
    let interpolation = common::scene_path("gltf/InterpolationTest/glTF/InterpolationTest.gltf");
    c.assert_fails(
        &interpolation,
        &["--time", "1", "--animation", "nope"],
        2,
        &["--animation nope", "no such animation", "Step Scale"],
    );
    c.assert_fails(
        &interpolation,
        &["--animation", "9"],
        2,
        &["no such animation"],
    );
    c.assert_fails(&interpolation, &["--time", "inf"], 2, &["--time"]);
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    c.assert_fails(&bunny, &["--time", "1"], 2, &["no animations"]);
}

//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::{Mat4, Vec3};
use raytree::scene::{Instance, Mesh, Primitive, Scene};

/// A file under the repository's `scenes/`.
pub fn scene_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(rel)
}

/// Runs the built `raytree` binary with `args`.
pub fn raytree(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raytree"))
        .args(args)
        .output()
        .expect("the raytree binary runs")
}

/// stderr of a run as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A one-primitive mesh.
pub fn mesh(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh {
        name: "test".into(),
        primitives: vec![Primitive {
            positions,
            triangles,
            ..Default::default()
        }],
    }
}

/// The unit quad [0,1]² at z = 0, as triangles (0,1,2) and (0,2,3), facing +Z.
pub fn unit_quad() -> Mesh {
    mesh(
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

/// A scene of `meshes`, each placed by the given transforms; validated like a loaded one.
pub fn scene_of(meshes: Vec<Mesh>, placements: &[(usize, Mat4)]) -> Scene {
    let mut s = Scene {
        meshes,
        instances: placements
            .iter()
            .map(|(m, t)| Instance {
                mesh: *m,
                transform: *t,
                name: String::new(),
            })
            .collect(),
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, Path::new("test")).expect("valid test scene");
    s
}

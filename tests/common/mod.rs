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

/// Asserts that `o`'s stderr contains `needle`, showing the stderr when it does not.
pub fn assert_stderr_contains(o: &Output, needle: &str) {
    let err = stderr(o);
    assert!(err.contains(needle), "{needle:?} not in: {err}");
}

/// A one-primitive mesh.
pub fn mesh(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh {
        name: "test".into(),
        primitives: vec![Primitive {
            positions,
            triangles: triangles.into(),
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
            .map(|(m, t)| Instance::new(*m, *t, String::new()))
            .collect(),
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, Path::new("test")).expect("valid test scene");
    s
}

/// A quad from four corners in counter-clockwise order seen from its front.
pub fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> Mesh {
    mesh(vec![a, b, c, d], vec![[0, 1, 2], [0, 2, 3]])
}

/// The horizontal square y = `y`, |x|, |z| ≤ `half`, facing +Y.
pub fn floor(y: f32, half: f32) -> Mesh {
    quad(
        Vec3::new(-half, y, half),
        Vec3::new(half, y, half),
        Vec3::new(half, y, -half),
        Vec3::new(-half, y, -half),
    )
}

/// A closed axis-aligned box with outward-facing triangles and flat faces (each face has its
/// own four vertices, so generated normals are the face normals, not averaged at corners).
pub fn cuboid(min: Vec3, max: Vec3) -> Mesh {
    let p = |i: usize| {
        Vec3::new(
            if i & 1 != 0 { max.x } else { min.x },
            if i & 2 != 0 { max.y } else { min.y },
            if i & 4 != 0 { max.z } else { min.z },
        )
    };
    // Faces as corner indices, counter-clockwise seen from outside.
    let faces = [
        [0, 4, 6, 2], // −x
        [1, 3, 7, 5], // +x
        [0, 1, 5, 4], // −y
        [2, 6, 7, 3], // +y
        [0, 2, 3, 1], // −z
        [4, 5, 7, 6], // +z
    ];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for f in faces {
        let b = positions.len() as u32;
        positions.extend(f.iter().map(|&i| p(i)));
        triangles.push([b, b + 1, b + 2]);
        triangles.push([b, b + 2, b + 3]);
    }
    mesh(positions, triangles)
}

/// A scene of meshes placed once each at the identity, mesh i with material i.
pub fn material_scene(parts: Vec<(Mesh, raytree::scene::Material)>) -> Scene {
    let mut meshes = Vec::new();
    let mut materials = Vec::new();
    for (i, (mut m, mat)) in parts.into_iter().enumerate() {
        for p in &mut m.primitives {
            p.material = Some(i);
        }
        meshes.push(m);
        materials.push(mat);
    }
    let instances = (0..meshes.len())
        .map(|i| Instance::new(i, Mat4::IDENTITY, String::new()))
        .collect();
    let mut s = Scene {
        meshes,
        instances,
        materials,
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, Path::new("test")).expect("valid test scene");
    s
}

/// An MTL-style material.
pub fn mtl(illum: u8, ka: f32, kd: Vec3, ks: f32, ns: f32) -> raytree::scene::Material {
    raytree::scene::Material {
        name: format!("illum{illum}"),
        ambient: Vec3::splat(ka),
        diffuse: kd,
        specular: Vec3::splat(ks),
        shininess: ns,
        illum: Some(illum),
        ..Default::default()
    }
}

/// An Embree device with the configuration in `RAYTREE_EMBREE_CONFIG` (Embree's defaults when
/// unset): CI runs the suite once per kernel family by setting it, and the built binary the
/// tests drive reads the same variable.
pub fn device() -> std::sync::Arc<raytree::accel::embree::Device> {
    std::sync::Arc::new(
        raytree::accel::embree::Device::from_env().expect("Embree device (RAYTREE_EMBREE_CONFIG)"),
    )
}

/// How many representable f32 values lie between `a` and `b` (0: the same value; both signs
/// of zero are one value). Infinite for a NaN.
pub fn ulps(a: f32, b: f32) -> u64 {
    if a.is_nan() || b.is_nan() {
        return u64::MAX;
    }
    // Map the floats onto a line of integers that is monotonic across zero.
    let key = |x: f32| {
        let bits = x.to_bits() as i64;
        if bits < 0x8000_0000 {
            bits
        } else {
            0x8000_0000 - bits
        }
    };
    key(a).abs_diff(key(b))
}

/// The tolerance for values Embree computes (hit distances and barycentrics): Embree's
/// kernels differ by CPU (SSE2, SSE4.2, AVX, AVX2, AVX-512) and divide by the triangle's
/// determinant through a reciprocal approximation refined by a Newton step (`rcp`), good to
/// ~1 ULP, with a rounding of its own in the product; and robust mode uses other formulas.
/// Measured: 1 ULP apart between the AVX2 and AVX-512 kernels; 4 ULPs leaves room for the
/// kernels not measured.
pub const EMBREE_ULPS: u64 = 4;

/// Asserts that `got` is within [`EMBREE_ULPS`] of `want`.
#[track_caller]
pub fn assert_embree_close(got: f32, want: f32, what: &str) {
    assert!(
        ulps(got, want) <= EMBREE_ULPS,
        "{what}: {got} vs {want} ({} ULPs apart, at most {EMBREE_ULPS})",
        ulps(got, want)
    );
}

/// The scene built into Embree with default options.
pub fn accel(scene: &Scene) -> raytree::accel::embree::EmbreeScene {
    raytree::accel::embree::EmbreeScene::build(
        device(),
        scene,
        raytree::accel::BuildOptions::default(),
    )
    .expect("BVH build")
}

/// Render settings of a `width`×`height` image on two threads with the tree settings `trace`.
pub fn settings(
    width: u32,
    height: u32,
    trace: raytree::render::TraceSettings,
) -> raytree::render::RenderSettings {
    raytree::render::RenderSettings {
        width,
        height,
        threads: 2,
        trace,
        ..Default::default()
    }
}

/// A point light at `p` with intensity `il` and attenuation `attenuation`.
pub fn point_light(
    p: Vec3,
    il: Vec3,
    attenuation: raytree::render::Attenuation,
) -> raytree::render::RenderLight {
    raytree::render::RenderLight {
        name: "test point".into(),
        source: raytree::render::lights::LightSource::CommandLine,
        position: Some(p),
        direction: Vec3::NEG_Z,
        intensity: il,
        attenuation,
        range: None,
        cone: None,
    }
}

/// An MTL glass (illum 6: reflects Ks = `kr`, refracts Tf = `kt` with η = `eta`), no local terms.
pub fn glass(eta: f32, kr: f32, kt: f32) -> raytree::scene::Material {
    raytree::scene::Material {
        name: "glass".into(),
        ambient: Vec3::ZERO,
        diffuse: Vec3::ZERO,
        specular: Vec3::splat(kr),
        shininess: 100.0,
        ior: eta,
        transmission_filter: Vec3::splat(kt),
        illum: Some(6),
        ..Default::default()
    }
}

/// Whether `python3` can import `module` (e.g. Blender's `bpy` from PyPI).
#[allow(dead_code)]
pub fn python_has(module: &str) -> bool {
    Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs the Blender check `script` (tests/blender/) with `args` under `python3`; panics with
/// its stderr if it fails.
#[allow(dead_code)]
pub fn run_blender_script(script: &str, args: &[&std::ffi::OsStr]) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/blender")
        .join(script);
    let run = Command::new("python3")
        .arg(path)
        .args(args)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// The built-in scene as the render tests view it at `width × height`: its framing camera,
/// its lights with f(d) = 1/(1 + 0.004 d²), a sky-blue background.
pub fn builtin_view(
    width: u32,
    height: u32,
) -> (
    Scene,
    raytree::render::RenderCamera,
    Vec<raytree::render::RenderLight>,
    raytree::render::TraceSettings,
) {
    use raytree::render::{Attenuation, RenderCamera, TraceSettings};
    let scene = raytree::scene::builtin::default_scene().unwrap();
    let cam = RenderCamera::resolve(
        &scene.cameras,
        &scene.bounds(),
        width as f32 / height as f32,
        &Default::default(),
    )
    .unwrap();
    let lights = raytree::render::lights::build_lights(
        &scene.lights,
        &[],
        Some(Attenuation::new(1.0, 0.0, 0.004).unwrap()),
        Attenuation::NONE,
        &cam,
        &scene.bounds(),
        true,
    );
    let trace = TraceSettings {
        background: Vec3::new(0.18, 0.38, 0.78),
        ..Default::default()
    };
    (scene, cam, lights, trace)
}

/// Every placed vertex of `scene` in world space (each instance's mesh by its transform).
#[allow(dead_code)]
pub fn world_vertices(scene: &Scene) -> Vec<Vec3> {
    scene
        .instances
        .iter()
        .flat_map(|inst| {
            scene.meshes[inst.mesh]
                .primitives
                .iter()
                .flat_map(|p| p.positions.iter())
                .map(move |&q| inst.transform.transform_point3(q))
        })
        .collect()
}

/// A UV sphere of radius 1 at the origin with smooth normals (its vertices' directions), of
/// material 0.
pub fn smooth_sphere(rings: u32, segments: u32) -> Mesh {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..=segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            positions.push(Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ));
        }
    }
    let mut triangles = Vec::new();
    let w = segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (
                i * w + j,
                i * w + j + 1,
                (i + 1) * w + j,
                (i + 1) * w + j + 1,
            );
            triangles.push([a, b, c]);
            triangles.push([b, d, c]);
        }
    }
    Mesh {
        name: "sphere".into(),
        primitives: vec![Primitive {
            normals: positions.clone(),
            positions,
            triangles: triangles.into(),
            material: Some(0),
            ..Default::default()
        }],
    }
}

/// The pixels of the `size`×`size` `film` whose every sample hit object 1: their colour and
/// unit shading normal.
pub fn whole_object_pixels(film: &raytree::film::Film, size: u32) -> Vec<(Vec3, Vec3)> {
    let mut out = Vec::new();
    for y in 0..size {
        for x in 0..size {
            let p = film.pixel(x, y);
            if p.object_id == 1 && p.alpha >= 1.0 {
                out.push((
                    Vec3::from_array(p.color),
                    Vec3::from_array(p.normal).normalize(),
                ));
            }
        }
    }
    out
}

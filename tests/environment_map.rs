//! Environment maps: rays that leave the scene take the map's radiance in their direction, in
//! the orientation Blender shows for the same map (checked against Blender itself where its
//! Python module is installed), camera rays unless a background colour is given, and bad
//! files and options are refused.

mod common;

use std::path::Path;

use common::{accel, settings};
use glam::{Mat4, Vec3};
use raytree::render::{render, CameraProjection, RenderCamera, TraceSettings};
use raytree::scene::environment::Environment;
use raytree::scene::Scene;

const W: usize = 64;
const H: usize = 32;

/// The colour of the map's eighth (quadrant of longitude, half of latitude): pure colours, so
/// the comparison does not depend on anyone's colour management.
fn region(quadrant: usize, upper: bool) -> [f32; 3] {
    const UPPER: [[f32; 3]; 4] = [[1., 0., 0.], [0., 1., 0.], [0., 0., 1.], [1., 1., 1.]];
    const LOWER: [[f32; 3]; 4] = [[0., 1., 1.], [1., 0., 1.], [1., 1., 0.], [0., 0., 0.]];
    if upper {
        UPPER[quadrant]
    } else {
        LOWER[quadrant]
    }
}

/// Writes the test map: column quadrant q (from the left) and upper/lower half.
fn write_map(path: &Path) {
    exr::prelude::write_rgb_file(path, W, H, |x, y| {
        let c = region(x * 4 / W, y < H / 2);
        (c[0], c[1], c[2])
    })
    .unwrap();
}

/// Directions at the centre of each region: longitude atan2(z, x) = 2π(s − ½) for s = ⅛, ⅜,
/// ⅝, ⅞ (quadrants 0…3), 30° above or below the horizon.
fn directions() -> Vec<(usize, bool, Vec3)> {
    let mut out = Vec::new();
    for q in 0..4 {
        let s = (2 * q + 1) as f32 / 8.0;
        let phi = std::f32::consts::TAU * (s - 0.5);
        for upper in [true, false] {
            let y = if upper { 0.5 } else { -0.5 };
            out.push((q, upper, Vec3::new(phi.cos() * 0.866, y, phi.sin() * 0.866)));
        }
    }
    out
}

/// A scene whose only triangle is far behind every camera used here, with `env`.
fn empty_scene(env: Option<Environment>) -> Scene {
    let mut s = common::scene_of(
        vec![common::quad(
            Vec3::new(1e3, 1e3, 1e3),
            Vec3::new(1e3 + 1.0, 1e3, 1e3),
            Vec3::new(1e3 + 1.0, 1e3 + 1.0, 1e3),
            Vec3::new(1e3, 1e3 + 1.0, 1e3),
        )],
        &[(0, Mat4::IDENTITY)],
    );
    s.environment = env;
    s
}

/// The colour a 0.5° camera at the origin sees along `dir`.
fn seen(scene: &Scene, dir: Vec3, trace: TraceSettings) -> Vec3 {
    let cam = RenderCamera::look_at(
        Vec3::ZERO,
        dir,
        if dir.cross(Vec3::Y).length() > 1e-3 {
            Vec3::Y
        } else {
            Vec3::X
        },
        CameraProjection::Perspective {
            tan_half_fov: 0.25f32.to_radians().tan(),
        },
    )
    .unwrap();
    let (film, _) = render(scene, &accel(scene), &cam, &[], &settings(2, 2, trace)).unwrap();
    Vec3::from_array(film.pixel(0, 0).color)
}

#[test]
fn rays_that_leave_the_scene_see_the_map_where_blender_shows_it() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.exr");
    write_map(&map);
    let env = Environment::load(&map).unwrap();
    assert_eq!((env.width, env.height), (W as u32, H as u32));
    let scene = empty_scene(Some(env));
    let trace = TraceSettings::default();
    // The convention (README "Environment maps"): column s = ½ + atan2(z, x)/2π, row
    // t = acos(y)/π from the top: +X at the centre, −Z at the left quarter, +Z at the right.
    for (q, upper, d) in directions() {
        let got = seen(&scene, d, trace);
        let want = Vec3::from_array(region(q, upper));
        assert!(
            (got - want).abs().max_element() < 1e-4,
            "{d}: {got} vs {want}"
        );
    }
    // What Blender shows, where its Python module (PyPI `bpy`) is installed.
    if !common::python_has("bpy") {
        eprintln!("Blender's Python module (pip install bpy) is not installed: Blender comparison skipped");
        return;
    }
    let out = dir.path().join("blender.json");
    let args: Vec<String> = directions()
        .iter()
        .map(|(_, _, d)| format!("{},{},{}", d.x, d.y, d.z))
        .collect();
    let mut script_args: Vec<&std::ffi::OsStr> = vec![map.as_os_str(), out.as_os_str()];
    script_args.extend(args.iter().map(std::ffi::OsStr::new));
    common::run_blender_script("environment.py", &script_args);
    let blender: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for ((q, upper, d), key) in directions().iter().zip(&args) {
        let c = &blender[key];
        let got = [0, 1, 2].map(|i| c[i].as_f64().unwrap() > 0.5);
        let want = region(*q, *upper).map(|v| v > 0.5);
        assert_eq!(got, want, "{d}: Blender shows {c}");
    }
    eprintln!("Blender shows every one of the 8 directions as raytree does");
}

#[test]
fn camera_misses_show_the_map_unless_a_background_is_given_and_rotation_turns_it() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.exr");
    write_map(&map);
    let env = Environment::load(&map).unwrap();
    let (q, upper, d) = directions()[0];
    let want = Vec3::from_array(region(q, upper));
    // A background colour for camera rays replaces the map for them.
    let scene = empty_scene(Some(env.clone()));
    let trace = TraceSettings {
        background: Vec3::splat(0.25),
        camera_sees_environment: false,
        ..Default::default()
    };
    assert_eq!(seen(&scene, d, trace), Vec3::splat(0.25));
    // A quarter turn about +Y (right-handed) brings quadrant 1's look (longitude −45°) to where
    // quadrant 0 (−135°) was seen: what faced +X faces −Z.
    let turned = empty_scene(Some(Environment {
        rotation: std::f32::consts::FRAC_PI_2,
        intensity: 2.0,
        ..env
    }));
    let got = seen(&turned, d, TraceSettings::default());
    let rotated = Vec3::from_array(region(1, upper)) * 2.0;
    assert!(
        (got - rotated).abs().max_element() < 1e-4,
        "{got} vs {rotated} (not {want})"
    );
}

#[test]
fn a_mirror_reflects_the_map_even_when_the_camera_sees_a_background() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.exr");
    write_map(&map);
    // A mirror (kr = 1) facing +Z, seen from below and to the right: the reflection goes up,
    // towards +Z and a little −X, into the middle of a region of the map.
    let mut scene = common::material_scene(vec![(
        common::quad(
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ),
        common::mtl(3, 0.0, Vec3::ZERO, 1.0, 10.0),
    )]);
    scene.environment = Some(Environment::load(&map).unwrap());
    let cam = RenderCamera::look_at(
        Vec3::new(0.3, -0.6, 1.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.01 },
    )
    .unwrap();
    let trace = TraceSettings {
        background: Vec3::splat(0.25),
        camera_sees_environment: false,
        cutoff: 0.0,
        // The map is what the mirror shows, not a light.
        environment_lights: 0,
        ..Default::default()
    };
    let (film, _) = render(&scene, &accel(&scene), &cam, &[], &settings(2, 2, trace)).unwrap();
    let c = Vec3::from_array(film.pixel(0, 0).color);
    // The reflected direction: (−0.3, 0.6, 1)/|…| mirrored in z → towards +Z, up, and a little
    // −X: longitude atan2(z, x) ≈ 107° → s ≈ 0.80, quadrant 3, upper half: white.
    assert!((c - Vec3::ONE).abs().max_element() < 1e-4, "{c}");
}

#[test]
fn bad_environment_files_and_options_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let text = dir.path().join("notes.hdr");
    std::fs::write(&text, "not an image").unwrap();
    let out = dir.path().join("out.exr");
    for (env, code, needle) in [
        (dir.path().join("missing.hdr"), 3, "missing.hdr"),
        (text.clone(), 3, "notes.hdr"),
        (dir.path().join("map.png"), 3, "map.png"),
    ] {
        let o = common::raytree(&[
            "render",
            bunny.to_str().unwrap(),
            "--environment",
            env.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--width",
            "8",
            "--height",
            "8",
        ]);
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{env:?}: {err}");
        assert!(err.contains(needle), "{err}");
        assert!(!out.exists());
    }
    for bad in [
        ["--environment-intensity", "-1"],
        ["--environment-rotate", "nan"],
    ] {
        let o = common::raytree(&["render", bunny.to_str().unwrap(), bad[0], bad[1]]);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", common::stderr(&o));
    }
}

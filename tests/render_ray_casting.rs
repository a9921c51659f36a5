//! Ray casting through the library and the binary: exact depth of a plane, the bunny's
//! coverage against an independent rasterisation, EXR channels read back, packets = singles.

mod common;

use glam::{Mat4, Vec2, Vec3};
use raytree::accel::embree::EmbreeScene;
use raytree::accel::BuildOptions;
use raytree::render::{render, CameraOverrides, CameraProjection, RenderCamera, RenderSettings};
use raytree::scene::Scene;

fn settings(width: u32, height: u32) -> RenderSettings {
    RenderSettings {
        width,
        height,
        threads: 2,
        ..Default::default()
    }
}

fn accel(scene: &Scene) -> EmbreeScene {
    EmbreeScene::build(common::device(), scene, BuildOptions::default()).unwrap()
}

#[test]
fn depth_of_a_plane_at_a_known_distance_is_exact() {
    // A 200×200 quad at z = −3 facing the camera at the origin, which looks down −Z: every
    // pixel's depth along the viewing axis is 3, whatever the ray's angle.
    let quad = common::mesh(
        vec![
            Vec3::new(-100.0, -100.0, -3.0),
            Vec3::new(100.0, -100.0, -3.0),
            Vec3::new(100.0, 100.0, -3.0),
            Vec3::new(-100.0, 100.0, -3.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let scene = common::scene_of(vec![quad], &[(0, Mat4::IDENTITY)]);
    let cam = RenderCamera::look_at(
        Vec3::ZERO,
        Vec3::NEG_Z,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: (30f32).to_radians().tan(),
        },
    )
    .unwrap();
    let (film, stats) = render(&scene, &accel(&scene), &cam, &[], &settings(33, 17)).unwrap();
    assert_eq!(stats.rays.primary, 33 * 17);
    for (i, z) in film.depth().iter().enumerate() {
        assert!(
            (z - 3.0).abs() <= 3.0 * 4.0 * f32::EPSILON,
            "pixel {i}: Z = {z}"
        );
    }
    assert!(film.alpha().iter().all(|&a| a == 1.0));
    // The normal faces the camera: +Z.
    assert!(film.normal().iter().all(|n| *n == [0.0, 0.0, 1.0]));
}

/// Counts the pixel centres covered by the bunny's projected triangles: a rasteriser written
/// here from the camera conventions (no ray tracing involved).
fn rasterised_coverage(scene: &Scene, cam: &RenderCamera, w: u32, h: u32) -> usize {
    let CameraProjection::Perspective { tan_half_fov } = cam.projection else {
        panic!("perspective expected")
    };
    let aspect = w as f32 / h as f32;
    let project = |p: Vec3| -> Vec2 {
        let d = p - cam.eye;
        let z = d.dot(cam.forward);
        assert!(z > 0.0, "the bunny is in front of the camera");
        let xs = d.dot(cam.right) / (z * tan_half_fov * aspect);
        let ys = d.dot(cam.up) / (z * tan_half_fov);
        Vec2::new((xs + 1.0) * 0.5 * w as f32, (1.0 - ys) * 0.5 * h as f32)
    };
    let mut covered = vec![false; (w * h) as usize];
    let edge = |a: Vec2, b: Vec2, p: Vec2| (b - a).perp_dot(p - a);
    for inst in &scene.instances {
        for prim in &scene.meshes[inst.mesh].primitives {
            for t in prim.triangles.iter() {
                let [a, b, c] =
                    t.map(|i| project(inst.transform.transform_point3(prim.positions[i as usize])));
                let lo = a.min(b).min(c).floor().max(Vec2::ZERO);
                let hi = a.max(b).max(c).ceil().min(Vec2::new(w as f32, h as f32));
                for y in lo.y as u32..hi.y as u32 {
                    for x in lo.x as u32..hi.x as u32 {
                        let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                        let (e0, e1, e2) = (edge(a, b, p), edge(b, c, p), edge(c, a, p));
                        let inside = (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0)
                            || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
                        if inside {
                            covered[(y * w + x) as usize] = true;
                        }
                    }
                }
            }
        }
    }
    covered.iter().filter(|&&c| c).count()
}

#[test]
fn bunny_coverage_matches_an_independent_rasterisation() {
    let scene = Scene::load(&common::scene_path("obj/stanford-bunny/stanford-bunny.obj")).unwrap();
    let (w, h) = (320, 240);
    let cam = RenderCamera::resolve(
        &scene.cameras,
        &scene.bounds(),
        w as f32 / h as f32,
        &CameraOverrides::default(),
    )
    .unwrap();
    let (film, _) = render(&scene, &accel(&scene), &cam, &[], &settings(w, h)).unwrap();
    let traced = film.alpha().iter().filter(|&&a| a > 0.0).count();
    let expected = rasterised_coverage(&scene, &cam, w, h);
    // The two differ only where a pixel centre lies within float rounding of a silhouette
    // edge (the rasteriser and Embree round differently there): a handful of pixels.
    let diff = traced.abs_diff(expected);
    assert!(
        expected > 10_000,
        "the bunny fills a good part of the frame: {expected}"
    );
    assert!(
        diff <= expected / 1000 + 2,
        "traced {traced}, rasterised {expected}"
    );
}

#[test]
fn packets_and_single_rays_give_the_same_image() {
    let scene = Scene::load(&common::scene_path("obj/cornell-box/CornellBox-Sphere.obj")).unwrap();
    let a = accel(&scene);
    let cam =
        RenderCamera::resolve(&scene.cameras, &scene.bounds(), 1.5, &Default::default()).unwrap();
    let mut s = settings(61, 41);
    let (packets, _) = render(&scene, &a, &cam, &[], &s).unwrap();
    s.packets = false;
    s.threads = 1;
    let (single, _) = render(&scene, &a, &cam, &[], &s).unwrap();
    // Embree's packet and single-ray kernels are different code: the same surfaces (ids
    // exact), distances within Embree's rounding; colours here depend on the surface only.
    assert_eq!(packets.object_id(), single.object_id());
    assert_eq!(packets.color(), single.color());
    for (i, (p, q)) in packets.depth().iter().zip(&single.depth()).enumerate() {
        if p.is_finite() || q.is_finite() {
            common::assert_embree_close(*p, *q, &format!("depth of pixel {i}"));
        }
    }
}

#[test]
fn exr_from_the_binary_reads_back_with_the_documented_channels() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bunny.exr");
    let png = dir.path().join("bunny.png");
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let o = common::raytree(&[
        "render",
        bunny.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
        "--width",
        "96",
        "--height",
        "64",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let image = exr::prelude::read_all_flat_layers_from_file(&out).unwrap();
    assert_eq!(image.layer_data.len(), 1);
    let layer = &image.layer_data[0];
    assert_eq!((layer.size.0, layer.size.1), (96, 64));
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    assert_eq!(
        names,
        ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z", "albedo.B", "albedo.G", "albedo.R",]
    );
    // The default layers' types: colour and Z f32, normals and albedo f16.
    for c in &layer.channel_data.list {
        let half = c.name.to_string().starts_with('N') || c.name.to_string().starts_with("albedo");
        assert_eq!(
            matches!(c.sample_data, exr::prelude::FlatSamples::F16(_)),
            half,
            "{}",
            c.name
        );
    }
    assert_eq!(layer.encoding.compression, exr::prelude::Compression::ZIP16);
    let preview = image::open(&png).unwrap();
    assert_eq!((preview.width(), preview.height()), (96, 64));
    // Nothing else was left in the folder (no temporary files).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn the_default_scene_renders_with_no_arguments_but_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("render.exr");
    let o = common::raytree(&[
        "render",
        "-o",
        out.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "36",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    common::assert_stderr_contains(&o, "built-in");
    let image = exr::prelude::read_all_flat_layers_from_file(&out).unwrap();
    assert_eq!(image.layer_data[0].size.0, 64);
}

/// `render --json` prints each stage's time, the ray counts and the file written (its size
/// as on disk), on stdout, parseable.
#[test]
fn render_json_reports_stage_times_rays_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.exr");
    let o = common::raytree(&[
        "render",
        "-o",
        out.to_str().unwrap(),
        "--width",
        "48",
        "--height",
        "32",
        "--json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    let s = &v["seconds"];
    let mut sum = 0.0;
    for stage in ["load", "bvh", "render", "write"] {
        let t = s[stage]
            .as_f64()
            .unwrap_or_else(|| panic!("seconds.{stage}: {v}"));
        assert!(t >= 0.0, "{stage}");
        sum += t;
    }
    assert!(s["total"].as_f64().unwrap() >= sum * 0.999, "{v}");
    // The tracing is part of the render phase, which also counts the film's allocation.
    let trace = s["trace"].as_f64().expect("seconds.trace");
    assert!(trace > 0.0 && trace <= s["render"].as_f64().unwrap(), "{v}");
    assert_eq!(v["rays"]["primary"], 48 * 32);
    assert!(
        v["rays"]["reflection"].as_u64().unwrap() > 0,
        "the built-in scene has mirrors"
    );
    assert_eq!(
        v["output"]["bytes"].as_u64().unwrap(),
        std::fs::metadata(&out).unwrap().len()
    );
    assert!(v["preview"].is_null());
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(48), Some(32))
    );
}

//! Hard cases where ray tracers typically break, each with a measured criterion: acne and
//! self-hits at any scale, light leaks, grazing angles, the critical angle, and clean output.

mod common;

use common::{accel, cuboid, floor, glass, material_scene, mtl, settings};
use glam::{Mat4, Vec3};
use raytree::accel::embree::EmbreeScene;
use raytree::accel::BuildOptions;
use raytree::render::whitted::RayKind;
use raytree::render::{
    explain, render, Attenuation, CameraOverrides, CameraProjection, RenderCamera, RenderLight,
    TraceSettings,
};
use raytree::scene::Scene;

/// A white point light of intensity 1 without attenuation.
fn white_light(p: Vec3) -> RenderLight {
    common::point_light(p, Vec3::ONE, Attenuation::NONE)
}

/// Places every instance of `scene` scaled by `s` and translated by `o`.
fn transformed(mut scene: Scene, s: f32, o: Vec3) -> Scene {
    let m = Mat4::from_translation(o) * Mat4::from_scale(Vec3::splat(s));
    for i in &mut scene.instances {
        i.transform = m * i.transform;
    }
    scene
}

const SCALES: [(f32, f32); 7] = [
    (1e-4, 0.0),
    (1e-4, 1.0),
    (1.0, 0.0),
    (1.0, 1e3),
    (1e3, 1e5),
    (1e6, 0.0),
    (1e6, 1e7),
];

#[test]
fn a_lit_plane_has_no_acne_at_any_scale_or_distance() {
    let kd = 0.6;
    for (size, offset) in SCALES {
        let o = Vec3::new(offset, offset * 0.5, -offset);
        let scene = transformed(
            material_scene(vec![(
                floor(0.0, 1.0),
                mtl(1, 0.0, Vec3::splat(kd), 0.0, 1.0),
            )]),
            size,
            o,
        );
        let light = o + Vec3::new(0.3, 2.0, 0.2) * size;
        let cam = RenderCamera::look_at(
            o + Vec3::new(0.0, 1.5, 1.5) * size,
            o,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 0.4 },
        )
        .unwrap();
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            ..Default::default()
        };
        let (w, h) = (40, 40);
        let (film, stats) = render(
            &scene,
            &accel(&scene),
            &cam,
            &[white_light(light)],
            &settings(w, h, trace),
        )
        .unwrap();
        let mut shadowed = 0;
        for (i, a) in film.alpha().iter().enumerate() {
            if *a == 1.0 && film.color()[i][0] <= 0.0 {
                shadowed += 1;
            }
        }
        let hits = film.alpha().iter().filter(|a| **a == 1.0).count();
        assert!(
            hits > 1000,
            "size {size} offset {offset}: the plane fills the view ({hits})"
        );
        assert_eq!(shadowed, 0, "size {size} offset {offset}: acne pixels");
        assert_eq!(stats.rays.shadow as usize, hits);
    }
}

#[test]
fn mirror_rays_never_rehit_their_own_surface_at_any_scale() {
    let bg = Vec3::new(0.2, 0.5, 0.9);
    for (size, offset) in SCALES {
        let o = Vec3::new(-offset, offset, offset * 0.3);
        let scene = transformed(
            material_scene(vec![(floor(0.0, 1.0), mtl(3, 0.0, Vec3::ZERO, 1.0, 10.0))]),
            size,
            o,
        );
        let cam = RenderCamera::look_at(
            o + Vec3::new(0.2, 0.8, 1.6) * size,
            o,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 0.4 },
        )
        .unwrap();
        let trace = TraceSettings {
            background: bg,
            cutoff: 0.0,
            ..Default::default()
        };
        let (film, stats) =
            render(&scene, &accel(&scene), &cam, &[], &settings(40, 40, trace)).unwrap();
        // Every reflection ray leaves the scene: the mirror shows exactly kr × background.
        for (i, c) in film.color().iter().enumerate() {
            if film.alpha()[i] == 1.0 {
                assert_eq!(
                    Vec3::from_array(*c),
                    bg,
                    "size {size} offset {offset} pixel {i}"
                );
            }
        }
        let hits = film.alpha().iter().filter(|a| **a == 1.0).count() as u64;
        assert_eq!(
            stats.rays.reflection, hits,
            "one reflection per mirror pixel, no re-hits"
        );
    }
}

#[test]
fn the_bunny_renders_the_same_at_every_scale() {
    let base = Scene::load(&common::scene_path("obj/stanford-bunny/stanford-bunny.obj")).unwrap();
    let render_at = |s: f32, o: Vec3| {
        let scene = transformed(base.clone(), s, o);
        let bounds = scene.bounds();
        let cam = RenderCamera::resolve(&[], &bounds, 1.0, &CameraOverrides::default()).unwrap();
        // The default rig and attenuation follow the scene's size.
        let lights = raytree::render::lights::build_lights(
            &[],
            &[],
            None,
            Attenuation::scene_default(&bounds),
            &cam,
            &bounds,
            true,
        );
        let trace = TraceSettings {
            edge_attenuation: Attenuation::scene_default(&bounds),
            ..Default::default()
        };
        render(
            &scene,
            &accel(&scene),
            &cam,
            &lights,
            &settings(64, 64, trace),
        )
        .unwrap()
        .0
    };
    let reference = render_at(1.0, Vec3::ZERO);
    // Far from the origin the scale grows with the distance, so that the vertices keep their
    // precision (a 1.5-unit bunny at 10⁵ would be quantised to 1/128 units).
    for (s, o) in [
        (1e-4, Vec3::ZERO),
        (1e3, Vec3::ZERO),
        (1e3, Vec3::splat(1e5)),
        (1e5, Vec3::splat(1e7)),
    ] {
        let f = render_at(s, o);
        let differing = reference
            .color()
            .iter()
            .zip(&f.color())
            .filter(|(a, b)| {
                (Vec3::from_array(**a) - Vec3::from_array(**b))
                    .abs()
                    .max_element()
                    > 1e-3
            })
            .count();
        // Only pixels at silhouettes may change: far from the origin the vertices themselves
        // are rounded to 1/128 of a unit (5·10⁻⁵ of a 150-unit bunny at 10⁵). Measured with
        // the error-bound offset: 0 pixels at 10⁻⁴ and 10³ at the origin, 9 of 4096 at 10³
        // from 10⁵ and at 10⁵ from 10⁷ (42 and 48 with the 256-ULP offset, whose 2 units at
        // 10⁵ moved contact shadows). Bound: 0.5 %.
        assert!(
            differing <= 64 * 64 / 200,
            "scale {s}, offset {o}: {differing} pixels differ"
        );
        eprintln!("scale {s}, offset {o}: {differing} of 4096 pixels differ by > 1e-3");
    }
}

/// A lit plane with a glass block standing on it (1 % of its height above the plane: exactly
/// coincident faces z-fight at any scale), rendered at unit size at the origin and scaled by
/// `s` and moved by `o` with camera and light: the share of pixels off by more than 2·10⁻³.
fn glass_block_pixels_off(s: f32, o: Vec3, offset: raytree::render::RayOffset) -> f64 {
    let render_at = |s: f32, o: Vec3| {
        let scene = transformed(
            material_scene(vec![
                (floor(0.0, 1.0), mtl(2, 0.2, Vec3::splat(0.7), 0.3, 20.0)),
                (
                    cuboid(Vec3::new(-0.3, 0.01, -0.25), Vec3::new(0.3, 0.51, 0.25)),
                    glass(1.5, 0.1, 0.9),
                ),
            ]),
            s,
            o,
        );
        let cam = RenderCamera::look_at(
            o + Vec3::new(0.3, 1.2, 1.8) * s,
            o + Vec3::new(0.0, 0.2, 0.0) * s,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 0.5 },
        )
        .unwrap();
        let light = white_light(o + Vec3::new(0.9, 1.6, 0.5) * s);
        let trace = TraceSettings {
            background: Vec3::new(0.2, 0.3, 0.5),
            ray_offset: offset,
            ..Default::default()
        };
        let (film, _) = render(
            &scene,
            &accel(&scene),
            &cam,
            &[light],
            &settings(160, 120, trace),
        )
        .unwrap();
        film.color()
    };
    let (unit, moved) = (render_at(1.0, Vec3::ZERO), render_at(s, o));
    let off = unit
        .iter()
        .zip(&moved)
        .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| (x - y).abs() > 2e-3))
        .count();
    off as f64 / unit.len() as f64
}

#[test]
fn a_glass_block_on_a_plane_renders_the_same_far_from_the_origin() {
    use raytree::render::RayOffset;
    // Where o/s = 10³, float32 positions are still good to ~10⁻⁴ of the object, far below a
    // pixel: what moves is the spawn offset. Measured (160×120, SSE2 … AVX2 kernels): the
    // error-bound offset 0.026 % of pixels at s = 10², o = 10⁵ and 0.036 % at s = 10⁴, o = 10⁷
    // (0.005 % at o/s = 10², 0 at s = 10⁻⁴); the 256-ULP offset 4.3 % and 4.7 %, whose
    // shadow rays start 2 % of the block's size above the plane there.
    for (s, o) in [
        (1e-4, 0.0),
        (1e-2, 10.0),
        (1.0, 1e3),
        (1e2, 1e5),
        (1e3, 1e5),
        (1e4, 1e7),
    ] {
        let o = Vec3::new(o, 0.5 * o, -o);
        let off = glass_block_pixels_off(s, o, RayOffset::ErrorBound);
        eprintln!(
            "glass block at s = {s:e}, o = {o}: {:.3} % of pixels off",
            off * 100.0
        );
        assert!(
            off <= 0.002,
            "s = {s}, o = {o}: {:.3} % of pixels off",
            off * 100.0
        );
    }
    // The 256-ULP offset does not get there (which is why it is not the default).
    let ulps = glass_block_pixels_off(1e2, Vec3::new(1e5, 5e4, -1e5), RayOffset::Ulps);
    eprintln!(
        "glass block, 256-ULP offset, s = 1e2, o = 1e5: {:.3} %",
        ulps * 100.0
    );
    assert!(ulps > 0.01, "{ulps}");
}

#[test]
fn a_closed_box_leaks_no_light_at_any_scale() {
    let ka = 0.3;
    let ia = Vec3::splat(0.1);
    for (size, offset) in SCALES {
        let o = Vec3::splat(offset);
        // Outward-facing box seen from inside: its walls still block the light outside.
        let scene = transformed(
            material_scene(vec![(
                cuboid(Vec3::splat(-1.0), Vec3::splat(1.0)),
                mtl(1, ka, Vec3::splat(0.8), 0.0, 1.0),
            )]),
            size,
            o,
        );
        let cam = RenderCamera::look_at(
            o + Vec3::new(0.1, 0.2, 0.5) * size,
            o + Vec3::new(-0.3, -0.5, -1.0) * size,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 1.2 },
        )
        .unwrap();
        let lights = [
            white_light(o + Vec3::new(0.5, 3.0, 0.4) * size),
            white_light(o + Vec3::new(-1.5, 0.1, 0.0) * size),
        ];
        let trace = TraceSettings {
            ambient: ia,
            ..Default::default()
        };
        let (film, _) = render(
            &scene,
            &accel(&scene),
            &cam,
            &lights,
            &settings(48, 48, trace),
        )
        .unwrap();
        let lit = film
            .color()
            .iter()
            .filter(|c| (Vec3::from_array(**c) - ka * ia).abs().max_element() > 1e-6)
            .count();
        assert!(
            film.alpha().iter().all(|a| *a == 1.0),
            "the camera is inside"
        );
        assert_eq!(
            lit, 0,
            "size {size} offset {offset}: lit pixels inside the box"
        );
    }
}

#[test]
fn grazing_rays_make_no_nan_no_hits_behind_the_eye_and_no_energy() {
    let bg = Vec3::new(0.4, 0.6, 0.8);
    for (name, mat) in [
        ("mirror", mtl(3, 0.0, Vec3::ZERO, 1.0, 10.0)),
        ("glass", glass(1.5, 0.3, 0.7)),
    ] {
        let scene = material_scene(vec![(
            cuboid(
                Vec3::new(-100.0, -1.0, -100.0),
                Vec3::new(100.0, 0.0, 100.0),
            ),
            mat,
        )]);
        let a = accel(&scene);
        for deg in [1e-3f32, 1e-2, 0.1, 1.0] {
            // Camera just above the top face, looking down at `deg` degrees below the horizon.
            let t = deg.to_radians();
            let dir = Vec3::new(0.0, -t.sin(), -t.cos());
            let eye = Vec3::new(0.0, 1e-3, 0.0);
            let cam = RenderCamera::look_at(
                eye,
                eye + dir,
                Vec3::Y,
                CameraProjection::Perspective { tan_half_fov: 1e-4 },
            )
            .unwrap();
            let trace = TraceSettings {
                background: bg,
                cutoff: 0.0,
                ..Default::default()
            };
            let s = settings(4, 4, trace);
            let (film, _) = render(&scene, &a, &cam, &[], &s).unwrap();
            for c in film.color() {
                let c = Vec3::from_array(c);
                assert!(c.is_finite(), "{name} {deg}°: {c}");
                assert!(
                    c.max_element() <= bg.max_element() * (1.0 + 1e-5),
                    "{name} {deg}°: energy {c}"
                );
            }
            let (nodes, _, _) = explain(&scene, &a, &cam, &[], &s, 1, 1).unwrap();
            let root = &nodes[0];
            if let Some(h) = &root.hit {
                assert!(
                    h.distance > 0.0 && (h.position - eye).dot(dir) > 0.0,
                    "{name} {deg}°: hit behind the eye"
                );
            }
            assert!(nodes.iter().all(|n| n.total.is_finite()));
        }
    }
}

#[test]
fn total_internal_reflection_switches_exactly_at_the_critical_angle() {
    for eta in [1.2f32, 1.5, 2.4, 4.0] {
        let scene = material_scene(vec![(
            cuboid(Vec3::new(-1e4, -1e4, -1.0), Vec3::new(1e4, 1e4, 1.0)),
            glass(eta, 0.0, 1.0),
        )]);
        let a = accel(&scene);
        let critical = (1.0 / eta as f64).asin();
        for (delta, tir) in [
            (-1e-6f64, false),
            (1e-6, true),
            (-1e-3, false),
            (1e-3, true),
        ] {
            let theta = critical + delta;
            let dir = Vec3::new(theta.sin() as f32, 0.0, theta.cos() as f32);
            let cam = RenderCamera::look_at(
                Vec3::ZERO,
                dir,
                Vec3::Y,
                CameraProjection::Perspective { tan_half_fov: 0.5 },
            )
            .unwrap();
            let trace = TraceSettings {
                max_depth: 1,
                cutoff: 0.0,
                ..Default::default()
            };
            let (nodes, _, _) =
                explain(&scene, &a, &cam, &[], &settings(1, 1, trace), 0, 0).unwrap();
            let kinds: Vec<RayKind> = nodes.iter().skip(1).map(|n| n.kind).collect();
            let expected = if tir {
                RayKind::Reflection
            } else {
                RayKind::Refraction
            };
            assert_eq!(kinds, [expected], "η {eta}, θc {delta:+e} rad");
            assert!(nodes
                .iter()
                .all(|n| n.total.is_finite() && n.direction.is_finite()));
        }
    }
}

#[test]
fn every_shipped_scene_renders_without_nan_inf_or_negative_values() {
    // The built-in scene and every scene file under scenes/.
    let mut scenes = vec![raytree::scene::builtin::default_scene().unwrap()];
    let mut stack = vec![common::scene_path("")];
    let mut files = Vec::new();
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            match p.extension().and_then(|e| e.to_str()) {
                _ if p.is_dir() => stack.push(p),
                Some("obj" | "gltf" | "glb") => files.push(p),
                _ => {}
            }
        }
    }
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    for f in &files {
        scenes.push(Scene::load(f).unwrap_or_else(|e| panic!("{e}")));
    }
    for scene in scenes {
        let bounds = scene.bounds();
        let cam = RenderCamera::resolve(&scene.cameras, &bounds, 1.5, &CameraOverrides::default())
            .unwrap();
        let lights = raytree::render::lights::build_lights(
            &scene.lights,
            &[],
            None,
            Attenuation::scene_default(&bounds),
            &cam,
            &bounds,
            true,
        );
        let trace = TraceSettings {
            fresnel: true,
            ..Default::default()
        };
        let mut s = settings(36, 24, trace);
        s.spp = 2;
        let a = accel(&scene);
        let (one, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
        for c in one.color().iter().chain(&one.albedo()) {
            assert!(c.iter().all(|v| v.is_finite() && *v >= 0.0), "{c:?}");
        }
        s.threads = 1;
        let (two, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
        assert_eq!(one.color(), two.color(), "--threads 1 and 2 differ");
    }
}

#[test]
fn nested_dielectrics_use_the_eta_ratio_of_each_interface() {
    // A glass slab (η 1.5) inside a water slab (η 1.33): n sin θ is the same in every layer.
    let (water, glass_eta) = (1.33f32, 1.5f32);
    let scene = material_scene(vec![
        (
            cuboid(Vec3::new(-1e3, -1e3, -3.0), Vec3::new(1e3, 1e3, 0.0)),
            glass(water, 0.0, 1.0),
        ),
        (
            cuboid(Vec3::new(-1e3, -1e3, -2.0), Vec3::new(1e3, 1e3, -1.0)),
            glass(glass_eta, 0.0, 1.0),
        ),
    ]);
    let a = accel(&scene);
    for deg in [15.0f32, 40.0, 70.0] {
        let t = deg.to_radians();
        let u = Vec3::new(t.sin(), 0.0, -t.cos());
        let eye = Vec3::new(0.0, 0.0, 1.0);
        let cam = RenderCamera::look_at(
            eye,
            eye + u,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 0.5 },
        )
        .unwrap();
        let trace = TraceSettings {
            cutoff: 0.0,
            ..Default::default()
        };
        let (nodes, _, _) = explain(&scene, &a, &cam, &[], &settings(1, 1, trace), 0, 0).unwrap();
        let kinds: Vec<RayKind> = nodes.iter().map(|n| n.kind).collect();
        assert_eq!(kinds[1..], [RayKind::Refraction; 4], "{deg}°: {kinds:?}");
        let sin = |i: usize| nodes[i].direction.normalize().x;
        let s0 = t.sin();
        for (i, eta) in [(1, water), (2, glass_eta), (3, water), (4, 1.0)] {
            assert!(
                (sin(i) * eta - s0).abs() < 1e-5,
                "{deg}°, layer {i}: n sin θ = {} vs {s0}",
                sin(i) * eta
            );
        }
    }
}

#[test]
fn a_thin_glass_sheet_seen_edge_on_stays_finite() {
    let scene = material_scene(vec![(
        cuboid(Vec3::new(-1.0, -1.0, -1e-4), Vec3::new(1.0, 1.0, 1e-4)),
        glass(1.5, 0.1, 0.9),
    )]);
    let a = accel(&scene);
    // Looking along the sheet's plane, straight at its 2·10⁻⁴ thick edge.
    let cam = RenderCamera::look_at(
        Vec3::new(3.0, 0.0, 0.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 1e-4 },
    )
    .unwrap();
    let bg = Vec3::splat(0.5);
    let trace = TraceSettings {
        background: bg,
        cutoff: 0.0,
        max_depth: 10,
        ..Default::default()
    };
    let (film, _) = render(
        &scene,
        &a,
        &cam,
        &[white_light(Vec3::new(0.0, 3.0, 0.5))],
        &settings(16, 16, trace),
    )
    .unwrap();
    for c in film.color() {
        assert!(
            c.iter()
                .all(|v| v.is_finite() && *v >= 0.0 && *v <= 0.5 + 1e-5),
            "{c:?}"
        );
    }
}

/// A UV sphere of radius 1 with shared vertices (a closed, watertight mesh).
fn uv_sphere(seg_u: u32, seg_v: u32) -> raytree::scene::Mesh {
    let mut p = vec![Vec3::Y, Vec3::NEG_Y];
    for j in 1..seg_v {
        let th = std::f32::consts::PI * j as f32 / seg_v as f32;
        for i in 0..seg_u {
            let ph = std::f32::consts::TAU * i as f32 / seg_u as f32;
            p.push(Vec3::new(
                th.sin() * ph.cos(),
                th.cos(),
                th.sin() * ph.sin(),
            ));
        }
    }
    let ring = |j: u32, i: u32| 2 + (j - 1) * seg_u + i % seg_u;
    let mut t = Vec::new();
    for i in 0..seg_u {
        t.push([0, ring(1, i + 1), ring(1, i)]);
        t.push([1, ring(seg_v - 1, i), ring(seg_v - 1, i + 1)]);
        for j in 1..seg_v - 1 {
            t.push([ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)]);
            t.push([ring(j, i), ring(j + 1, i + 1), ring(j + 1, i)]);
        }
    }
    common::mesh(p, t)
}

#[test]
fn rays_at_shared_edges_and_vertices_never_pass_through_with_robust_on() {
    use raytree::accel::{Accelerator, BuildQuality, Ray};
    let mesh = uv_sphere(24, 12);
    let prim = mesh.primitives[0].clone();
    let scene = common::scene_of(
        vec![mesh],
        &[(0, Mat4::from_translation(Vec3::new(0.3, -0.2, 0.1)))],
    );
    let centre = Vec3::new(0.3, -0.2, 0.1);
    // Targets: every edge's midpoint and every vertex, hit from outside along directions
    // tilted around the radial one.
    let mut targets: Vec<Vec3> = prim.positions.iter().map(|v| *v + centre).collect();
    for t in prim.triangles.iter() {
        for k in 0..3 {
            let (a, b) = (
                prim.positions[t[k] as usize],
                prim.positions[t[(k + 1) % 3] as usize],
            );
            targets.push((a + b) * 0.5 + centre);
        }
    }
    let mut rays = Vec::new();
    for (n, q) in targets.iter().enumerate() {
        for k in 0..4 {
            let radial = (*q - centre).normalize();
            let tilt = Vec3::new(
                ((n * 7 + k * 3) % 11) as f32 - 5.0,
                ((n * 5 + k) % 7) as f32 - 3.0,
                (k as f32) - 1.5,
            ) * 0.05;
            let from = *q + (radial + tilt).normalize() * 3.0;
            rays.push(Ray {
                origin: from,
                dir: (*q - from).normalize(),
                tmin: 0.0,
                tmax: f32::INFINITY,
            });
        }
    }
    let mut misses = [0usize; 2];
    for (i, robust) in [false, true].into_iter().enumerate() {
        let a = EmbreeScene::build(
            common::device(),
            &scene,
            BuildOptions {
                quality: BuildQuality::Medium,
                robust,
                ..BuildOptions::default()
            },
        )
        .unwrap();
        misses[i] = rays.iter().filter(|r| a.intersect(r).is_none()).count();
    }
    eprintln!(
        "{} rays at shared edges and vertices: {} pass through with --robust off, {} with it on",
        rays.len(),
        misses[0],
        misses[1]
    );
    assert_eq!(misses[1], 0, "robust mode is watertight");
}

#[test]
fn degenerate_geometry_and_bad_normals_are_repaired_and_render_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    // A quad with duplicate vertices, a needle triangle, a zero-area triangle, a NaN normal, a
    // zero normal, and a normal facing away from the geometric normal.
    let obj = "\
v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 1 1 0\nv 0 -0.5 0\nv 0.000001 0.9 0\nv 0 0.95 0\n\
vn nan 0 0\nvn 0 0 0\nvn 0 0 -1\nvn 0 0 1\n\
f 1//4 2//1 3//2\nf 1//4 5//3 4//4\nf 6//4 7//4 8//4\nf 2//4 2//4 3//4\n";
    let path = dir.path().join("degenerate.obj");
    std::fs::write(&path, obj).unwrap();
    let scene = Scene::load(&path).unwrap();
    assert_eq!(
        scene.warnings.degenerate_triangles, 1,
        "{:?}",
        scene.warnings
    );
    assert!(scene.warnings.repaired_normals >= 2, "{:?}", scene.warnings);
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 0.0, 3.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.5 },
    )
    .unwrap();
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        ..Default::default()
    };
    let lights = [white_light(Vec3::new(0.0, 0.0, 2.0))];
    let a = accel(&scene);
    let (film, _) = render(&scene, &a, &cam, &lights, &settings(24, 24, trace)).unwrap();
    for (i, c) in film.color().iter().enumerate() {
        assert!(c.iter().all(|v| v.is_finite()), "pixel {i}: {c:?}");
        if film.alpha()[i] == 1.0 {
            // Lit from the front: never black, whatever the file's normals said.
            assert!(c[0] > 0.0, "pixel {i} is black");
        }
    }
}

#[test]
fn coincident_faces_give_a_deterministic_image() {
    let red = mtl(1, 0.0, Vec3::new(1.0, 0.0, 0.0), 0.0, 1.0);
    let blue = mtl(1, 0.0, Vec3::new(0.0, 0.0, 1.0), 0.0, 1.0);
    let scene = material_scene(vec![(floor(0.0, 1.0), red), (floor(0.0, 1.0), blue)]);
    let a = accel(&scene);
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 2.0, 1.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.5 },
    )
    .unwrap();
    let lights = [white_light(Vec3::new(0.0, 3.0, 0.0))];
    let mut s = settings(32, 32, TraceSettings::default());
    let (first, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
    s.threads = 1;
    let (second, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
    let again = accel(&scene);
    let (third, _) = render(&scene, &again, &cam, &lights, &s).unwrap();
    // The same options give the same image, whatever the threads or a rebuild of the BVH.
    assert_eq!(first.color(), second.color());
    assert_eq!(first.color(), third.color());
    // Embree's 8-wide packet traversal and its single-ray traversal may pick different faces
    // of an exactly coincident pair (each deterministically): report how many.
    s.packets = false;
    let (single, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
    let (single_again, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
    assert_eq!(single.color(), single_again.color());
    let differ = first
        .color()
        .iter()
        .zip(&single.color())
        .filter(|(p, q)| p != q)
        .count();
    eprintln!("coincident faces: {differ} of 1024 pixels differ between packets and single rays");
}

//! Hard cases where ray tracers typically break, each with a measured criterion: acne and
//! self-hits at any scale, light leaks, grazing angles, the critical angle, and clean output.

mod common;

use std::sync::Arc;

use common::{cuboid, floor, material_scene, mtl};
use glam::{Mat4, Vec3};
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::BuildOptions;
use raytree::render::lights::LightSource;
use raytree::render::whitted::RayKind;
use raytree::render::{
    explain, render, Attenuation, CameraOverrides, CameraProjection, RenderCamera, RenderLight,
    RenderSettings, TraceSettings,
};
use raytree::scene::{Material, Scene};

fn accel(scene: &Scene) -> EmbreeScene {
    EmbreeScene::build(
        Arc::new(Device::new().unwrap()),
        scene,
        BuildOptions::default(),
    )
    .unwrap()
}

fn settings(width: u32, height: u32, trace: TraceSettings) -> RenderSettings {
    RenderSettings {
        width,
        height,
        threads: 2,
        trace,
        ..Default::default()
    }
}

fn point_light(p: Vec3) -> RenderLight {
    RenderLight {
        name: "light".into(),
        source: LightSource::CommandLine,
        position: Some(p),
        direction: Vec3::NEG_Z,
        intensity: Vec3::ONE,
        attenuation: Attenuation::NONE,
        range: None,
        cone: None,
    }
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
            &[point_light(light)],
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
            .zip(f.color())
            .filter(|(a, b)| {
                (Vec3::from_array(**a) - Vec3::from_array(**b))
                    .abs()
                    .max_element()
                    > 1e-3
            })
            .count();
        // Only pixels at silhouettes and shadow edges may change: far from the origin the
        // spawned rays' offset of 256 ULPs is larger in world units (at 10⁵ it is 2 units, 1.3 %
        // of a 150-unit bunny), so contact shadows move slightly. Measured: 0 pixels at 10⁻⁴ and
        // 10³ at the origin, 42 of 4096 at 10³ from 10⁵, 48 at 10⁵ from 10⁷. Bound: 2 %.
        assert!(
            differing <= 64 * 64 / 50,
            "scale {s}, offset {o}: {differing} pixels differ"
        );
        eprintln!("scale {s}, offset {o}: {differing} of 4096 pixels differ by > 1e-3");
    }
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
            point_light(o + Vec3::new(0.5, 3.0, 0.4) * size),
            point_light(o + Vec3::new(-1.5, 0.1, 0.0) * size),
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

fn glass(eta: f32, kr: f32, kt: f32) -> Material {
    Material {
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
                let c = Vec3::from_array(*c);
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
    let mut scenes = vec![raytree::scene::builtin::default_scene().unwrap()];
    for rel in [
        "obj/stanford-bunny/stanford-bunny.obj",
        "obj/cornell-box/CornellBox-Sphere.obj",
        "obj/cornell-box/CornellBox-Glossy.obj",
        "obj/utah-teapot/teapot.obj",
        "glass-bunny/glass-bunny.glb",
        "gltf/SimpleInstancing/glTF/SimpleInstancing.gltf",
        "gltf/Cameras/glTF/Cameras.gltf",
        "gltf/OrientationTest/glTF/OrientationTest.gltf",
    ] {
        scenes.push(Scene::load(&common::scene_path(rel)).unwrap());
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
        for c in one.color().iter().chain(one.albedo()) {
            assert!(c.iter().all(|v| v.is_finite() && *v >= 0.0), "{c:?}");
        }
        s.threads = 1;
        let (two, _) = render(&scene, &a, &cam, &lights, &s).unwrap();
        assert_eq!(one.color(), two.color(), "--threads 1 and 2 differ");
    }
}

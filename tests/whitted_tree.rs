//! The Whitted ray tree checked against independent computations of the course notes'
//! formulas: each test computes the expected values here, analytically, from the scene's
//! definition, and compares them with the renderer's pixels (or with `explain`'s nodes).

mod common;

use common::{accel, cuboid, floor, glass, material_scene, mtl, point_light, quad, settings};
use glam::{Mat4, Vec3};
use raytree::render::lights::LightSource;
use raytree::render::whitted::RayKind;
use raytree::render::{
    explain, render, Attenuation, CameraProjection, RenderCamera, RenderLight, ShadowMode,
    TraceSettings,
};
use raytree::scene::{Material, Scene};

fn directional(dir: Vec3, il: Vec3) -> RenderLight {
    RenderLight {
        name: "test sun".into(),
        source: LightSource::CommandLine,
        position: None,
        direction: dir.normalize(),
        intensity: il,
        attenuation: Attenuation::NONE,
        range: None,
        cone: None,
    }
}

fn perspective(eye: Vec3, target: Vec3, fov_degrees: f32) -> RenderCamera {
    RenderCamera::look_at(
        eye,
        target,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: (fov_degrees.to_radians() * 0.5).tan(),
        },
    )
    .unwrap()
}

fn pixel(film: &raytree::film::Film, x: u32, y: u32) -> Vec3 {
    Vec3::from_array(film.pixel(x, y).color)
}

fn assert_close(a: Vec3, b: Vec3, tol: f32, what: &str) {
    assert!(
        (a - b).abs().max_element() <= tol,
        "{what}: rendered {a}, expected {b}"
    );
}

#[test]
fn a_plane_lit_by_one_point_light_matches_the_phong_formula() {
    let (ka, kd, ks, ns) = (0.2, Vec3::new(0.6, 0.5, 0.4), 0.3, 20.0);
    let scene = material_scene(vec![(floor(0.0, 10.0), mtl(2, ka, kd, ks, ns))]);
    let light_pos = Vec3::new(1.0, 4.0, 1.0);
    let il = Vec3::new(1.0, 0.9, 0.8);
    let att = Attenuation::new(1.0, 0.1, 0.02).unwrap();
    let ia = Vec3::splat(0.1);
    let cam = perspective(Vec3::new(0.0, 3.0, 6.0), Vec3::ZERO, 50.0);
    let trace = TraceSettings {
        ambient: ia,
        edge_attenuation: att,
        ..Default::default()
    };
    let (w, h) = (48, 32);
    let lights = [point_light(light_pos, il, att)];
    let (film, stats) = render(
        &scene,
        &accel(&scene),
        &cam,
        &lights,
        &settings(w, h, trace),
    )
    .unwrap();
    let mut checked = 0;
    for y in 0..h {
        for x in 0..w {
            let ray = cam.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
            let t = -ray.origin.y / ray.dir.y;
            let p = ray.origin + ray.dir * t;
            let expected = if t > 0.0 && p.x.abs() < 9.99 && p.z.abs() < 9.99 {
                checked += 1;
                let n = Vec3::Y;
                let to_l = light_pos - p;
                let d = to_l.length();
                let l = to_l / d;
                let f = 1.0 / (1.0 + 0.1 * d + 0.02 * d * d);
                let v = -ray.dir;
                let r = 2.0 * n.dot(l) * n - l;
                let spec = ks * v.dot(r).max(0.0).powf(ns);
                Vec3::splat(ka) * ia + f * il * (kd * n.dot(l).max(0.0) + Vec3::splat(spec))
            } else if t > 0.0 && p.x.abs() < 10.01 && p.z.abs() < 10.01 {
                continue; // the plane's edge: either side is right
            } else {
                Vec3::ZERO
            };
            assert_close(
                pixel(&film, x, y),
                expected,
                1e-4,
                &format!("pixel {x},{y}"),
            );
        }
    }
    assert!(checked > 500, "{checked}");
    // An opaque, non-reflective scene: no secondary rays at all, one shadow ray per hit.
    assert_eq!(stats.rays.reflection + stats.rays.refraction, 0);
    assert_eq!(stats.rays.shadow, checked as u64);
}

/// Whether the segment from `p` along `dir` (unbounded) crosses the horizontal rectangle at
/// height `y` spanning `x0..x1` (all z).
fn crosses(p: Vec3, dir: Vec3, y: f32, x0: f32, x1: f32) -> bool {
    if dir.y <= 0.0 {
        return false;
    }
    let t = (y - p.y) / dir.y;
    let x = p.x + t * dir.x;
    t > 0.0 && x > x0 && x < x1
}

#[test]
fn shadow_within_shadow_gives_the_four_values_of_the_formula() {
    let kd = Vec3::splat(0.7);
    let ka = 0.1;
    let m = mtl(1, ka, kd, 0.0, 1.0);
    // Two occluding strips above the floor: A at height 2 (x −3..−1), B at height 1 (x 1.5..2.5).
    let strip = |y: f32, x0: f32, x1: f32| {
        quad(
            Vec3::new(x0, y, 20.0),
            Vec3::new(x1, y, 20.0),
            Vec3::new(x1, y, -20.0),
            Vec3::new(x0, y, -20.0),
        )
    };
    let scene = material_scene(vec![
        (floor(0.0, 20.0), m.clone()),
        (strip(2.0, -3.0, -1.0), m.clone()),
        (strip(1.0, 1.5, 2.5), m),
    ]);
    // Two suns shining down at 45° from opposite sides, red and green so the regions differ.
    let d1 = Vec3::new(-1.0, -1.0, 0.0).normalize();
    let d2 = Vec3::new(1.0, -1.0, 0.0).normalize();
    let (i1, i2) = (Vec3::new(1.0, 0.2, 0.0), Vec3::new(0.0, 0.8, 0.3));
    let lights = [directional(d1, i1), directional(d2, i2)];
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 10.0, 0.0),
        Vec3::ZERO,
        Vec3::NEG_Z,
        CameraProjection::Orthographic { half_height: 5.0 },
    )
    .unwrap();
    let ia = Vec3::splat(0.2);
    let trace = TraceSettings {
        ambient: ia,
        ..Default::default()
    };
    // Aspect 3: the view spans x from −15 to 15.
    let (w, h) = (96, 32);
    let (film, _) = render(
        &scene,
        &accel(&scene),
        &cam,
        &lights,
        &settings(w, h, trace),
    )
    .unwrap();
    let mut seen = [0usize; 4];
    for y in 0..h {
        for x in 0..w {
            let ray = cam.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
            let p = Vec3::new(ray.origin.x, 0.0, ray.origin.z);
            let under = |x0: f32, x1: f32| p.x > x0 - 1e-3 && p.x < x1 + 1e-3;
            if under(-3.0, -1.0) || under(1.5, 2.5) {
                continue; // the camera sees a strip here, not the floor
            }
            let near_edge = [-5.0f32, -3.0, -1.0, 0.5, 1.0, 1.5, 2.5, 3.5]
                .iter()
                .any(|e| (p.x - e).abs() < 0.05);
            if near_edge {
                continue;
            }
            let blocked = |d: Vec3| {
                let to = -d;
                crosses(p, to, 2.0, -3.0, -1.0) || crosses(p, to, 1.0, 1.5, 2.5)
            };
            let (lit1, lit2) = (!blocked(d1), !blocked(d2));
            seen[lit1 as usize * 2 + lit2 as usize] += 1;
            let nl1 = Vec3::Y.dot(-d1);
            let nl2 = Vec3::Y.dot(-d2);
            let expected = ka * ia
                + if lit1 { i1 * kd * nl1 } else { Vec3::ZERO }
                + if lit2 { i2 * kd * nl2 } else { Vec3::ZERO };
            assert_close(pixel(&film, x, y), expected, 1e-5, &format!("x = {}", p.x));
        }
    }
    assert!(
        seen.iter().all(|&n| n > 20),
        "pixels per region (neither, 2, 1, both): {seen:?}"
    );
}

#[test]
fn a_mirror_returns_the_background_times_kr_and_an_emitter_times_kr_f_d() {
    // A mirror facing +Z, the camera in front of it, an emitter behind the camera covering
    // x > 0.2: the reflection of the left part is the background, of the right part the emitter.
    let mirror = mtl(3, 0.0, Vec3::ZERO, 1.0, 10.0);
    let mut emitter = mtl(2, 0.0, Vec3::ZERO, 0.0, 1.0);
    let e = Vec3::new(2.0, 1.5, 0.5);
    emitter.emission = e;
    let scene = material_scene(vec![
        (
            quad(
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(1.0, -1.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(-1.0, 1.0, 0.0),
            ),
            mirror,
        ),
        (
            // Facing −Z, towards the mirror.
            quad(
                Vec3::new(0.2, -5.0, 5.0),
                Vec3::new(0.2, 5.0, 5.0),
                Vec3::new(5.0, 5.0, 5.0),
                Vec3::new(5.0, -5.0, 5.0),
            ),
            emitter,
        ),
    ]);
    let bg = Vec3::new(0.1, 0.3, 0.6);
    let att = Attenuation::new(1.0, 0.2, 0.0).unwrap();
    let trace = TraceSettings {
        background: bg,
        edge_attenuation: att,
        cutoff: 0.0,
        ..Default::default()
    };
    let cam = perspective(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 30.0);
    let (w, h) = (40, 40);
    let (film, stats) = render(&scene, &accel(&scene), &cam, &[], &settings(w, h, trace)).unwrap();
    let (mut saw_bg, mut saw_emitter) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let ray = cam.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
            let t = -ray.origin.z / ray.dir.z;
            let p = ray.origin + ray.dir * t;
            if p.x.abs() > 0.99 || p.y.abs() > 0.99 {
                continue;
            }
            let r = ray.dir - 2.0 * ray.dir.dot(Vec3::Z) * Vec3::Z;
            let te = (5.0 - p.z) / r.z;
            let q = p + r * te;
            let expected = if q.x > 0.21 {
                saw_emitter += 1;
                e * att.at(te)
            } else if q.x < 0.19 {
                saw_bg += 1;
                bg
            } else {
                continue;
            };
            assert_close(
                pixel(&film, x, y),
                expected,
                1e-5,
                &format!("pixel {x},{y}"),
            );
        }
    }
    assert!(saw_bg > 50 && saw_emitter > 50, "{saw_bg} {saw_emitter}");
    assert_eq!(stats.rays.refraction, 0);
    assert_eq!(stats.rays.shadow, 0);
}

#[test]
fn a_slab_of_index_one_and_full_transmission_changes_nothing() {
    let back = (
        quad(
            Vec3::new(-10.0, -10.0, -2.0),
            Vec3::new(10.0, -10.0, -2.0),
            Vec3::new(10.0, 10.0, -2.0),
            Vec3::new(-10.0, 10.0, -2.0),
        ),
        mtl(1, 1.0, Vec3::new(0.3, 0.6, 0.2), 0.0, 1.0),
    );
    let slab = (
        cuboid(Vec3::new(-0.5, -0.5, -1.0), Vec3::new(0.5, 0.5, -0.5)),
        glass(1.0, 0.0, 1.0),
    );
    let with = material_scene(vec![back.clone(), slab]);
    let without = material_scene(vec![back]);
    let trace = TraceSettings {
        ambient: Vec3::new(0.9, 0.7, 1.0),
        edge_attenuation: Attenuation::NONE,
        cutoff: 0.0,
        ..Default::default()
    };
    let cam = perspective(Vec3::new(0.3, 0.2, 3.0), Vec3::new(0.0, 0.0, -1.0), 40.0);
    let s = settings(32, 32, trace);
    let (a, sa) = render(&with, &accel(&with), &cam, &[], &s).unwrap();
    let (b, _) = render(&without, &accel(&without), &cam, &[], &s).unwrap();
    assert!(
        sa.rays.refraction > 100,
        "the slab is in view: {:?}",
        sa.rays
    );
    for (i, (p, q)) in a.color().iter().zip(&b.color()).enumerate() {
        assert_close(
            Vec3::from_array(*p),
            Vec3::from_array(*q),
            1e-6,
            &format!("pixel {i}"),
        );
    }
}

/// A 1×1 image whose single camera ray is exactly `dir` from `eye`.
fn single_ray_camera(eye: Vec3, dir: Vec3) -> RenderCamera {
    let up = if dir.cross(Vec3::Y).length() > 1e-3 {
        Vec3::Y
    } else {
        Vec3::X
    };
    RenderCamera::look_at(
        eye,
        eye + dir,
        up,
        CameraProjection::Perspective { tan_half_fov: 0.5 },
    )
    .unwrap()
}

#[test]
fn a_glass_slab_shifts_a_ray_by_the_lateral_offset_of_snells_law() {
    let h = 0.5;
    for eta in [1.0f32, 1.33, 1.5, 2.4, 4.0] {
        let scene = material_scene(vec![(
            cuboid(Vec3::new(-50.0, -50.0, -h), Vec3::new(50.0, 50.0, 0.0)),
            glass(eta, 0.0, 1.0),
        )]);
        let a = accel(&scene);
        for theta_deg in [10.0f32, 30.0, 60.0, 80.0] {
            let theta = theta_deg.to_radians();
            let u = Vec3::new(theta.sin(), 0.0, -theta.cos());
            let cam = single_ray_camera(Vec3::new(0.0, 0.0, 2.0), u);
            let trace = TraceSettings {
                cutoff: 0.0,
                edge_attenuation: Attenuation::NONE,
                ..Default::default()
            };
            let (nodes, _, _) =
                explain(&scene, &a, &cam, &[], &settings(1, 1, trace), 0, 0).unwrap();
            let kinds: Vec<RayKind> = nodes.iter().map(|n| n.kind).collect();
            assert_eq!(
                kinds,
                [RayKind::Primary, RayKind::Refraction, RayKind::Refraction],
                "θ = {theta_deg}°"
            );
            let p1 = nodes[0].hit.as_ref().unwrap().position;
            let p2 = nodes[1].hit.as_ref().unwrap().position;
            let theta_t = (theta.sin() / eta).asin();
            let expected = h * (theta - theta_t).sin() / theta_t.cos();
            // η = 1: no bend, no offset (the absolute tolerance below covers it).
            let offset = (p2 - p1).cross(u).length();
            // Each spawned ray starts off its surface by its offset (the error bound: for these
            // 100-unit triangles dominated by Embree's plane test, ~10⁻⁴), which shifts it
            // sideways by at most that much per interface: part of what is measured, so part of
            // the bound.
            let spawn_shift =
                nodes[0].hit.as_ref().unwrap().offset + nodes[1].hit.as_ref().unwrap().offset;
            assert!(
                (offset - expected).abs() < 1e-4 * expected.max(1.0) + spawn_shift,
                "η = {eta}, θ = {theta_deg}°: offset {offset}, Snell {expected}"
            );
            // The ray leaves parallel to how it came in.
            assert!((nodes[2].direction - u).length() < 1e-5, "θ = {theta_deg}°");
        }
    }
}

#[test]
fn a_mirrored_glass_block_refracts_like_its_unmirrored_twin() {
    // A transform with a negative determinant reverses the winding of the world-space vertices
    // but not which side is the front (glTF: normals transform by the inverse transpose).
    // Mirrored in x, a block symmetric in x is the same block: entering and leaving, and so
    // every refraction, must be the same; a flipped geometric normal would swap ηi and ηr.
    let block = || {
        material_scene(vec![
            (floor(-0.6, 3.0), mtl(1, 0.0, Vec3::splat(0.8), 0.0, 1.0)),
            (
                cuboid(Vec3::new(-0.5, -0.4, -0.5), Vec3::new(0.5, 0.4, 0.5)),
                glass(1.5, 0.0, 1.0),
            ),
        ])
    };
    let plain = block();
    let mut mirrored = block();
    mirrored.instances[1].transform = Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let cam = perspective(Vec3::new(0.7, 1.5, 2.2), Vec3::new(0.0, -0.3, 0.0), 45.0);
    let lights = [point_light(
        Vec3::new(1.0, 3.0, 1.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    let s = settings(48, 36, TraceSettings::default());
    let (a, sa) = render(&plain, &accel(&plain), &cam, &lights, &s).unwrap();
    let (b, sb) = render(&mirrored, &accel(&mirrored), &cam, &lights, &s).unwrap();
    assert!(sa.rays.refraction > 500, "{:?}", sa.rays);
    assert_eq!(sa.rays.refraction, sb.rays.refraction);
    for (i, (p, q)) in a.color().iter().zip(&b.color()).enumerate() {
        assert_close(
            Vec3::from_array(*p),
            Vec3::from_array(*q),
            1e-4,
            &format!("pixel {i}"),
        );
    }
}

#[test]
fn inside_glass_beyond_the_critical_angle_the_ray_reflects_totally_without_nan() {
    let eta = 1.5;
    let (kr, kt) = (0.1, 0.9);
    let scene = material_scene(vec![(
        // Wide enough that the totally reflected ray never reaches a side wall.
        cuboid(Vec3::new(-1e4, -1e4, -1.0), Vec3::new(1e4, 1e4, 1.0)),
        glass(eta, kr, kt),
    )]);
    let a = accel(&scene);
    let critical = (1.0f32 / eta).asin().to_degrees();
    for theta_deg in [critical + 0.5, 60.0, 89.0] {
        let theta = theta_deg.to_radians();
        // From inside the slab, up towards its top face at θ from the normal.
        let cam = single_ray_camera(Vec3::ZERO, Vec3::new(theta.sin(), 0.0, theta.cos()));
        let trace = TraceSettings {
            cutoff: 0.0,
            max_depth: 4,
            ..Default::default()
        };
        let (nodes, counts, _) =
            explain(&scene, &a, &cam, &[], &settings(1, 1, trace), 0, 0).unwrap();
        assert!(
            !nodes[0].hit.as_ref().unwrap().entering,
            "the ray starts inside"
        );
        let children: Vec<_> = nodes.iter().filter(|n| n.parent == Some(0)).collect();
        assert_eq!(children.len(), 1, "θ = {theta_deg}°: only a reflection");
        assert_eq!(children[0].kind, RayKind::Reflection);
        // Its share is kr + kt: the transmitted part went to the reflection.
        assert_close(
            children[0].edge_coefficient,
            Vec3::splat(kr + kt),
            1e-6,
            "TIR coefficient",
        );
        assert_eq!(counts.refraction, 0, "θ = {theta_deg}°");
        for n in &nodes {
            assert!(n.total.is_finite() && n.direction.is_finite(), "{n:?}");
        }
    }
}

#[test]
fn max_depth_bounds_every_tree_and_the_counters_match_the_nodes() {
    // A glass cube (kr = kt = ½) inside a closed mirror box: rays never escape, every node
    // branches until TIR or the maximum depth.
    let scene = material_scene(vec![
        (
            cuboid(Vec3::splat(-0.5), Vec3::splat(0.5)),
            glass(1.5, 0.5, 0.5),
        ),
        (
            // Inward-facing: the outward box seen from inside.
            cuboid(Vec3::splat(-3.0), Vec3::splat(3.0)),
            mtl(3, 0.0, Vec3::ZERO, 1.0, 10.0),
        ),
    ]);
    let a = accel(&scene);
    let cam = perspective(Vec3::new(1.0, 0.7, 2.5), Vec3::ZERO, 60.0);
    for d in 0..=5u32 {
        let trace = TraceSettings {
            max_depth: d,
            cutoff: 0.0,
            ..Default::default()
        };
        let (w, h) = (6, 5);
        let s = settings(w, h, trace);
        let (_, stats) = render(&scene, &a, &cam, &[], &s).unwrap();
        let bound = (1u64 << (d + 1)) - 1;
        let mut sum = raytree::render::RayCounts::default();
        for y in 0..h {
            for x in 0..w {
                let (nodes, counts, _) = explain(&scene, &a, &cam, &[], &s, x, y).unwrap();
                assert!(
                    nodes.len() as u64 <= bound,
                    "depth {d}: {} nodes",
                    nodes.len()
                );
                assert!(nodes.iter().all(|n| n.depth <= d));
                assert_eq!(
                    nodes.len() as u64,
                    counts.primary + counts.reflection + counts.refraction
                );
                sum.add(&counts);
            }
        }
        assert_eq!(
            sum, stats.rays,
            "depth {d}: explain's counts add up to the render's"
        );
        assert!(
            stats.rays.primary + stats.rays.reflection + stats.rays.refraction
                <= bound * (w * h) as u64
        );
        if d >= 2 {
            assert!(stats.rays.refraction > 0 && stats.rays.reflection > 0);
        }
    }
}

#[test]
fn the_plan_traces_only_the_rays_a_scene_needs() {
    let cam = perspective(Vec3::new(0.0, 3.0, 6.0), Vec3::ZERO, 50.0);
    let lights = [point_light(
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    let s = settings(24, 16, TraceSettings::default());
    let diffuse = material_scene(vec![(
        floor(0.0, 10.0),
        mtl(2, 0.1, Vec3::splat(0.5), 0.2, 10.0),
    )]);
    let (_, st) = render(&diffuse, &accel(&diffuse), &cam, &lights, &s).unwrap();
    assert_eq!((st.rays.reflection, st.rays.refraction), (0, 0));
    assert!(st.rays.shadow > 0);
    assert!(!st.plan.reflection && !st.plan.refraction && st.plan.shadows);
    // No light: no shadow ray.
    let (_, st) = render(&diffuse, &accel(&diffuse), &cam, &[], &s).unwrap();
    assert_eq!(st.rays.shadow, 0);
    assert!(!st.plan.shadows);
    // A mirror but nothing transmits: reflections, no refraction.
    let mirror = material_scene(vec![
        (floor(0.0, 10.0), mtl(3, 0.1, Vec3::splat(0.5), 0.5, 10.0)),
        (
            cuboid(Vec3::splat(-0.5), Vec3::splat(0.5)),
            mtl(2, 0.1, Vec3::ONE, 0.0, 1.0),
        ),
    ]);
    let (_, st) = render(&mirror, &accel(&mirror), &cam, &lights, &s).unwrap();
    assert!(st.rays.reflection > 0);
    assert_eq!(st.rays.refraction, 0);
    assert!(!st.plan.transmittance_walk);
    // Semi-transparent casters with --shadows transmit walk; opaque mode does not.
    let glassy = material_scene(vec![
        (floor(0.0, 10.0), mtl(2, 0.1, Vec3::splat(0.5), 0.0, 1.0)),
        (
            cuboid(Vec3::new(-0.5, 1.0, -0.5), Vec3::new(0.5, 2.0, 0.5)),
            glass(1.5, 0.1, 0.8),
        ),
    ]);
    let transmit = settings(
        24,
        16,
        TraceSettings {
            shadows: ShadowMode::Transmit,
            ..Default::default()
        },
    );
    let (opaque_film, st) = render(&glassy, &accel(&glassy), &cam, &lights, &s).unwrap();
    assert!(!st.plan.transmittance_walk && st.rays.refraction > 0);
    let (transmit_film, st) = render(&glassy, &accel(&glassy), &cam, &lights, &transmit).unwrap();
    assert!(st.plan.transmittance_walk);
    // The transmitted shadow is brighter than the opaque one (kt² = 0.64 of the light gets
    // through both faces), and nothing else changes.
    let sum = |f: &raytree::film::Film| f.color().iter().map(|c| c[0] as f64).sum::<f64>();
    assert!(sum(&transmit_film) > sum(&opaque_film) + 0.1);
}

#[test]
fn explain_equals_the_rendered_pixel() {
    // Bit for bit, and for every pixel: `explain` sends Embree the render's own packet (the
    // same lanes active), so even where Embree's packet kernels round a lane differently from
    // a lone ray, the pixel's tree is the render's. An odd size puts partial packets at the
    // right and bottom edges.
    let (w, h) = (63, 35);
    let (scene, cam, lights, trace) = common::builtin_view(w, h);
    let a = accel(&scene);
    let s = settings(w, h, trace);
    let (film, stats) = render(&scene, &a, &cam, &lights, &s).unwrap();
    let mut deep = 0;
    let mut rays = raytree::render::RayCounts::default();
    for y in 0..h {
        for x in 0..w {
            let (nodes, counts, _) = explain(&scene, &a, &cam, &lights, &s, x, y).unwrap();
            let root = nodes[0].total;
            assert_eq!(root.to_array(), film.pixel(x, y).color, "pixel {x},{y}");
            let shares: Vec3 = nodes.iter().map(|n| n.contribution).sum();
            assert_close(shares, root, 1e-5, "Σ shares = root");
            deep += usize::from(nodes.len() > 3);
            rays.add(&counts);
        }
    }
    assert!(deep > 30, "some pixels see the spheres ({deep})");
    // Each explained pixel counts its own rays only: together they are the render's.
    assert_eq!(rays, stats.rays);
}

#[test]
fn threads_do_not_change_a_single_bit() {
    let scene = raytree::scene::builtin::default_scene().unwrap();
    let a = accel(&scene);
    let cam =
        RenderCamera::resolve(&scene.cameras, &scene.bounds(), 1.5, &Default::default()).unwrap();
    let lights = [point_light(
        Vec3::new(-5.0, 9.0, 7.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    // 45×512 at one sample: the film is split into bands of 8 rows on one thread and of 4 on
    // two, so this also shows the bands do not change the packets.
    for (spp, height) in [(4, 30), (1, 512)] {
        let mut s = settings(45, height, TraceSettings::default());
        s.spp = spp;
        s.threads = 1;
        let (one, one_stats) = render(&scene, &a, &cam, &lights, &s).unwrap();
        s.threads = 2;
        let (two, two_stats) = render(&scene, &a, &cam, &lights, &s).unwrap();
        assert!(
            one == two,
            "spp {spp}: every buffer of the film is the same"
        );
        assert_eq!(one_stats.rays, two_stats.rays);
    }
}

#[test]
fn shadow_packets_trace_the_same_rays_as_single_shadow_rays() {
    // Camera rays and the camera hits' shadow rays go in 8-wide packets by default; without
    // packets every ray is a single query. The trees, and so the ray counts, must be the same,
    // and the pixels equal up to the last bits Embree's packet and single-ray kernels may
    // round differently. Those are different kernels: a ray that grazes an edge within their
    // rounding may hit with one and miss with the other, so a few rays in 10⁴ may differ (none
    // did on the SSE2 … AVX2 kernels measured; a flipped shadow ray changes its pixel a lot).
    let scene = raytree::scene::builtin::default_scene().unwrap();
    let a = accel(&scene);
    let cam =
        RenderCamera::resolve(&scene.cameras, &scene.bounds(), 1.5, &Default::default()).unwrap();
    let lights = [
        point_light(Vec3::new(-5.0, 9.0, 7.0), Vec3::ONE, Attenuation::NONE),
        point_light(
            Vec3::new(4.0, 6.0, -3.0),
            Vec3::splat(0.5),
            Attenuation::NONE,
        ),
    ];
    let mut s = settings(160, 90, TraceSettings::default());
    let (packets, with) = render(&scene, &a, &cam, &lights, &s).unwrap();
    s.packets = false;
    let (singles, without) = render(&scene, &a, &cam, &lights, &s).unwrap();
    assert!(with.rays.shadow > 10_000, "{:?}", with.rays);
    let near = |a: u64, b: u64| a.abs_diff(b) <= a / 10_000 + 1;
    assert!(
        near(with.rays.primary, without.rays.primary)
            && near(with.rays.reflection, without.rays.reflection)
            && near(with.rays.refraction, without.rays.refraction)
            && near(with.rays.shadow, without.rays.shadow),
        "{:?} vs {:?}",
        with.rays,
        without.rays
    );
    let differ = packets
        .color()
        .iter()
        .zip(&singles.color())
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(a, b)| (a - b).abs() > 1e-5))
        .count();
    assert!(
        differ <= 160 * 90 / 10_000 + 1,
        "{differ} pixels differ by more than 1e-5"
    );
}

#[test]
fn map_kd_multiplies_kd_by_the_srgb_decoded_texture() {
    // A 1×1 texture of sRGB (200, 100, 50): the textured quad must equal an untextured one whose
    // Kd is multiplied by the decoded colour, computed here from the sRGB formula.
    let dir = tempfile::tempdir().unwrap();
    image::RgbaImage::from_pixel(1, 1, image::Rgba([200, 100, 50, 255]))
        .save(dir.path().join("t.png"))
        .unwrap();
    let quad_obj =
        "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n";
    let faces = "f 1/1/1 2/2/1 3/3/1 4/4/1\n";
    std::fs::write(
        dir.path().join("t.mtl"),
        "newmtl t\nKa 0 0 0\nKd 0.8 0.9 1\nKs 0 0 0\nillum 1\nmap_Kd t.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("t.obj"),
        format!("mtllib t.mtl\n{quad_obj}usemtl t\n{faces}"),
    )
    .unwrap();
    let srgb = |c: f32| {
        let c = c / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let tex = Vec3::new(srgb(200.0), srgb(100.0), srgb(50.0));
    let kd = Vec3::new(0.8, 0.9, 1.0) * tex;
    std::fs::write(
        dir.path().join("p.mtl"),
        format!(
            "newmtl p\nKa 0 0 0\nKd {} {} {}\nKs 0 0 0\nillum 1\n",
            kd.x, kd.y, kd.z
        ),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("p.obj"),
        format!("mtllib p.mtl\n{quad_obj}usemtl p\n{faces}"),
    )
    .unwrap();
    let textured = Scene::load(&dir.path().join("t.obj")).unwrap();
    let plain = Scene::load(&dir.path().join("p.obj")).unwrap();
    let cam = perspective(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 30.0);
    let lights = [point_light(
        Vec3::new(0.5, 0.5, 2.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    let s = settings(16, 16, TraceSettings::default());
    let (a, st) = render(&textured, &accel(&textured), &cam, &lights, &s).unwrap();
    let (b, _) = render(&plain, &accel(&plain), &cam, &lights, &s).unwrap();
    assert!(st.plan.textures);
    for (i, (p, q)) in a.color().iter().zip(&b.color()).enumerate() {
        assert_close(
            Vec3::from_array(*p),
            Vec3::from_array(*q),
            1e-5,
            &format!("pixel {i}"),
        );
    }
    assert_close(
        Vec3::from_array(a.pixel(8, 8).albedo),
        kd,
        1e-6,
        "albedo AOV",
    );
}

#[test]
fn alpha_mask_cut_outs_let_rays_through() {
    use raytree::scene::{AlphaMode, PbrMaterial};
    let cut = Material {
        name: "cut".into(),
        pbr: Some(PbrMaterial {
            base_color: glam::Vec4::new(1.0, 0.0, 0.0, 0.2),
            alpha_mode: AlphaMode::Mask,
            alpha_cutoff: 0.5,
            metallic: 0.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    let wall = quad(
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    );
    let scene = material_scene(vec![(wall, cut)]);
    let bg = Vec3::new(0.3, 0.2, 0.1);
    let trace = TraceSettings {
        background: bg,
        ..Default::default()
    };
    let cam = perspective(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 20.0);
    let lights = [point_light(
        Vec3::new(0.0, 0.0, 2.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    let (film, st) = render(
        &scene,
        &accel(&scene),
        &cam,
        &lights,
        &settings(8, 8, trace),
    )
    .unwrap();
    assert!(st.plan.alpha_mask);
    assert!(
        film.color().iter().all(|c| Vec3::from_array(*c) == bg),
        "the wall is all hole"
    );
    assert!(film.alpha().iter().all(|a| *a == 0.0));
}

#[test]
fn camera_rays_that_miss_take_the_background_and_nothing_else() {
    // A camera looking away from the built-in scene: every pixel is a miss. At one sample with
    // a black background the renderer skips whole packets; coloured backgrounds and several
    // samples go through the trees. All must give the background colour and an empty pixel.
    let scene = raytree::scene::builtin::default_scene().unwrap();
    let a = accel(&scene);
    let bounds = scene.bounds();
    let away = raytree::render::CameraOverrides {
        look_from: Some(bounds.max + Vec3::splat(1.0)),
        look_at: Some(bounds.max + Vec3::splat(2.0)),
        ..Default::default()
    };
    let cam = RenderCamera::resolve(&scene.cameras, &bounds, 1.5, &away).unwrap();
    let lights = [point_light(
        Vec3::new(-5.0, 9.0, 7.0),
        Vec3::ONE,
        Attenuation::NONE,
    )];
    for background in [Vec3::ZERO, Vec3::new(0.2, 0.4, 0.8)] {
        for spp in [1, 4] {
            let trace = TraceSettings {
                background,
                ..Default::default()
            };
            let mut s = settings(30, 20, trace);
            s.spp = spp;
            let (film, stats) = render(&scene, &a, &cam, &lights, &s).unwrap();
            assert_eq!(stats.rays.primary, 30 * 20 * u64::from(spp));
            assert_eq!(stats.rays.total(), stats.rays.primary, "nothing was hit");
            for y in 0..20 {
                for x in 0..30 {
                    let p = film.pixel(x, y);
                    assert_eq!(
                        p,
                        raytree::film::PixelSample {
                            color: background.to_array(),
                            ..raytree::film::PixelSample::EMPTY
                        },
                        "{background} spp {spp} pixel {x},{y}"
                    );
                }
            }
        }
    }
}

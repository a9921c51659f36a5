//! Emitting glTF surfaces light what is around them: a white Lambert floor under an emitting
//! square shows the square's radiance times the form factor between them (computed here in
//! closed form), a textured emitter lights by its texture, `--emitter-samples 0` turns it
//! off, and crops keep the full frame's bits.

mod common;

use common::{accel, settings};
use glam::{Mat4, Vec3};
use raytree::render::{render, CameraProjection, RenderCamera, TraceSettings};
use raytree::scene::{Instance, Material, PbrMaterial, Scene};

fn material(name: &str, base: Vec3, emissive: Vec3) -> Material {
    Material {
        name: name.into(),
        pbr: Some(PbrMaterial {
            base_color: base.extend(1.0),
            metallic: 0.0,
            roughness: 1.0,
            specular_factor: 0.0,
            emissive,
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// A white Lambert floor at y = 0 and, at height `h`, a 2×2 square emitting `le` (both
/// sides), no lights and no environment: the emitter is the only light.
fn scene(h: f32, le: Vec3) -> Scene {
    let mut floor = common::floor(0.0, 20.0);
    floor.primitives[0].material = Some(0);
    let mut lamp = common::floor(h, 1.0);
    lamp.primitives[0].material = Some(1);
    let mut s = Scene {
        meshes: vec![floor, lamp],
        instances: (0..2)
            .map(|i| Instance::new(i, Mat4::IDENTITY, String::new()))
            .collect(),
        materials: vec![
            material("floor", Vec3::ONE, Vec3::ZERO),
            material("lamp", Vec3::ZERO, le),
        ],
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, std::path::Path::new("test")).unwrap();
    s
}

/// A narrow camera between the floor and the emitter, looking straight down.
fn camera() -> RenderCamera {
    RenderCamera::look_at(
        Vec3::new(0.0, 0.3, 0.0001),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.05 },
    )
    .unwrap()
}

/// The form factor from a point to an `a`×`b` rectangle parallel to it at distance `c`, the
/// point below one of its corners (Howell's catalogue, C-11).
fn corner_form_factor(a: f32, b: f32, c: f32) -> f32 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / std::f32::consts::TAU
}

fn mean_color(film: &raytree::film::Film, w: u32, h: u32) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for y in 0..h {
        for x in 0..w {
            sum += Vec3::from_array(film.pixel(x, y).color);
        }
    }
    sum / (w * h) as f32
}

/// A white Lambert surface below the centre of an emitting square of radiance L_e shows
/// L_e·F (E = π L_e F, L = E/π), F the form factor, within 2 %.
#[test]
fn an_emitting_square_lights_a_lambert_floor_by_its_form_factor() {
    for (h, le) in [(1.0f32, Vec3::new(1.0, 0.5, 0.25)), (3.0, Vec3::splat(8.0))] {
        let scene = scene(h, le);
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            ..Default::default()
        };
        let mut s = settings(24, 24, trace);
        s.spp = 16;
        let (film, stats) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
        assert_eq!(stats.plan.emitter_triangles, 2);
        assert!(stats.rays.shadow > 0);
        let f = 4.0 * corner_form_factor(1.0, 1.0, h);
        let expected = le * f;
        let got = mean_color(&film, 24, 24);
        let err = (got / expected - Vec3::ONE).abs().max_element();
        assert!(
            err < 0.02,
            "height {h}: {got} against L_e·F = {expected} (F = {f})"
        );
    }
}

/// `--emitter-samples 0`: the emitter is seen but lights nothing.
#[test]
fn emitter_samples_zero_turns_emitter_lighting_off() {
    let scene = scene(1.0, Vec3::ONE);
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        emitter_samples: 0,
        ..Default::default()
    };
    let (film, stats) = render(
        &scene,
        &accel(&scene),
        &camera(),
        &[],
        &settings(8, 8, trace),
    )
    .unwrap();
    assert_eq!(stats.plan.emitter_samples, 0);
    assert_eq!(stats.rays.shadow, 0);
    assert_eq!(mean_color(&film, 8, 8), Vec3::ZERO);
}

/// A crop lit by an emitter holds the full frame's very pixels.
#[test]
fn crops_lit_by_emitters_are_the_full_frames_pixels() {
    let scene = scene(1.0, Vec3::splat(2.0));
    let a = accel(&scene);
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 0.8, 2.5),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.6 },
    )
    .unwrap();
    let mut s = settings(40, 30, TraceSettings::default());
    s.spp = 3;
    let (full, _) = render(&scene, &a, &cam, &[], &s).unwrap();
    s.crop = Some(raytree::film::Window::parse("5,3,31,27").unwrap());
    s.threads = 1;
    let (crop, _) = render(&scene, &a, &cam, &[], &s).unwrap();
    let mut lit = 0;
    for y in 3..27 {
        for x in 5..31 {
            let (f, c) = (full.pixel(x, y), crop.pixel(x - 5, y - 3));
            assert_eq!(f.color, c.color, "pixel {x},{y}");
            lit += usize::from(f.color[0] > 0.0);
        }
    }
    assert!(lit > 100, "{lit} lit pixels");
}

/// Per-pixel spread (standard deviation over the mean, red channel) and mean of a film.
fn spread(film: &raytree::film::Film, w: u32, h: u32) -> (f32, f32) {
    let m = mean_color(film, w, h).x;
    let mut var = 0.0;
    for y in 0..h {
        for x in 0..w {
            let d = film.pixel(x, y).color[0] - m;
            var += d * d;
        }
    }
    ((var / (w * h) as f32).sqrt() / m, m)
}

/// A rough metal floor reflecting a small emitter: its reflection child and the emitter's
/// points share the specular lobe by the power heuristic. The mean is what the child alone
/// converges to (nothing counted twice or lost), and the noise is far below the child's
/// alone.
#[test]
fn a_rough_metal_reflects_an_emitter_by_both_strategies_at_once() {
    let mut scene = scene(3.0, Vec3::splat(4.0));
    if let Some(pbr) = scene.materials[0].pbr.as_mut() {
        pbr.metallic = 1.0;
        pbr.roughness = 0.5;
    }
    let render_with = |points: u32| {
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            emitter_samples: points,
            ..Default::default()
        };
        let mut s = settings(24, 24, trace);
        s.spp = 16;
        let (film, _) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
        spread(&film, 24, 24)
    };
    let (child_noise, child_mean) = render_with(0);
    let (mis_noise, mis_mean) = render_with(2);
    eprintln!("child alone: mean {child_mean} spread {child_noise}; MIS: mean {mis_mean} spread {mis_noise}");
    assert!(
        child_mean > 0.05,
        "the floor reflects the emitter: {child_mean}"
    );
    assert!(
        (mis_mean / child_mean - 1.0).abs() < 0.03,
        "MIS mean {mis_mean} against the child's alone {child_mean}"
    );
    assert!(
        mis_noise < 0.5 * child_noise,
        "MIS spread {mis_noise} against the child's alone {child_noise}"
    );
}

/// A coarse smooth sphere (8 × 16 facets, white Lambert) lit only by a small emitting square
/// far off (0.4 × 0.4 at distance 200, facing it): every pixel shows what a point source of
/// the square's power would give the smooth surface, L_e·A·cos θ_e·(N·L)/(π r²) of its
/// shading normal (the point taken as its normal on the unit sphere), also past the shadow
/// terminator, where the square is above the shading normal but below the flat triangle
/// (those points' shadow rays start from the hit lifted onto the smooth surface; they were
/// dropped: 0 there). Within 3 % (measured: 1.3 %) where N·L ≥ 0.05.
#[test]
fn an_emitter_lights_a_coarse_smooth_sphere_across_the_shadow_terminator() {
    let to_lamp = Vec3::new(1.0, 0.3, 0.2).normalize();
    let (d, side, le) = (200.0f32, 0.4f32, 5.0e4f32);
    // The square (common::floor faces +Y) turned to face the sphere, at distance d.
    let mut lamp = common::floor(0.0, side / 2.0);
    lamp.primitives[0].material = Some(1);
    let turn = Mat4::from_quat(glam::Quat::from_rotation_arc(Vec3::Y, -to_lamp));
    let place = Mat4::from_translation(to_lamp * d) * turn;
    let mut s = Scene {
        meshes: vec![common::smooth_sphere(8, 16), lamp],
        instances: vec![
            Instance::new(0, Mat4::IDENTITY, String::new()),
            Instance::new(1, place, String::new()),
        ],
        materials: vec![
            material("sphere", Vec3::ONE, Vec3::ZERO),
            material("lamp", Vec3::ZERO, Vec3::splat(le)),
        ],
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, std::path::Path::new("test")).unwrap();
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: 15f32.to_radians().tan(),
        },
    )
    .unwrap();
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        ..Default::default()
    };
    let size = 64;
    let (film, _) = render(&s, &accel(&s), &cam, &[], &settings(size, size, trace)).unwrap();
    let (mut near, mut worst) = (0, 1.0f32);
    for (color, n) in common::whole_object_pixels(&film, size) {
        // The point itself is about n (the unit sphere): the square seen from it, at r.
        let to = to_lamp * d - n;
        let (r, l) = (to.length(), to.normalize());
        let n_dot_l = n.dot(l);
        if n_dot_l < 0.05 {
            continue;
        }
        let want = le * side * side * l.dot(to_lamp) / (r * r) * n_dot_l / std::f32::consts::PI;
        let ratio = color.x / want;
        if (ratio - 1.0).abs() > (worst - 1.0).abs() {
            worst = ratio;
        }
        near += usize::from(n_dot_l < 0.2);
    }
    assert!(near > 30, "{near} pixels near the terminator");
    assert!(
        (worst - 1.0).abs() < 0.03,
        "a pixel at {worst} of its smooth value"
    );
}

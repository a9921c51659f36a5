//! The obvhs backend against Embree on real scenes: the same primary rays must find the same
//! surfaces (hit or miss, distance, scene ids) and the same renders must give the same pixels.
//!
//! Both backends intersect with Möller–Trumbore arithmetic in the same form (Embree's), but
//! not bit for bit the same operations: Embree may fuse multiply-adds, traces instanced meshes
//! in object space (obvhs flattens them to world space) and visits triangles in another order,
//! so results can differ by float rounding. That shows as (1) a ray through a shared edge or
//! vertex taking the neighbouring triangle at the same distance — a near-tie, (2) a ray grazing
//! a silhouette within rounding hitting in one and missing in the other, and (3) a deep branch
//! of a ray tree that follows such a ray diverging. The tolerances below are set from those
//! causes, with margins over the numbers measured when this test was written (in comments).

mod common;

use std::sync::Arc;

use glam::Vec3;
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::obvhs::ObvhsScene;
use raytree::accel::{Accelerator, BuildOptions, Hit, Ray};
use raytree::film::Film;
use raytree::render::lights::build_lights;
use raytree::render::whitted::DEFAULT_AMBIENT;
use raytree::render::{
    render, Attenuation, CameraOverrides, RenderCamera, RenderLight, RenderSettings,
    TraceSettings,
};
use raytree::scene::Scene;

const BUNNY: &str = "obj/stanford-bunny/stanford-bunny.obj";
const CORNELL_GLASS: &str = "obj/cornell-box/CornellBox-Sphere.obj";
const INSTANCING: &str = "gltf/SimpleInstancing/glTF/SimpleInstancing.gltf";

struct Backends {
    scene: Scene,
    embree: EmbreeScene,
    obvhs: ObvhsScene,
}

fn build(rel: &str) -> Backends {
    let scene = Scene::load(&common::scene_path(rel)).unwrap();
    let options = BuildOptions::default();
    let embree = EmbreeScene::build(Arc::new(Device::new().unwrap()), &scene, options).unwrap();
    let obvhs = ObvhsScene::build(&scene, options).unwrap();
    Backends {
        scene,
        embree,
        obvhs,
    }
}

fn camera(scene: &Scene, w: u32, h: u32) -> RenderCamera {
    RenderCamera::resolve(
        &scene.cameras,
        &scene.bounds(),
        w as f32 / h as f32,
        &CameraOverrides::default(),
    )
    .unwrap()
}

/// The lights and tree settings `raytree render SCENE` uses by default (as `cli::frame`).
fn default_lighting(scene: &Scene, cam: &RenderCamera) -> (Vec<RenderLight>, TraceSettings) {
    let bounds = scene.bounds();
    let chosen = scene
        .settings
        .attenuation
        .map(|[a0, a1, a2]| Attenuation::new(a0, a1, a2).unwrap());
    let fallback = Attenuation::scene_default(&bounds);
    let lights = build_lights(&scene.lights, &[], chosen, fallback, cam, &bounds, true);
    let trace = TraceSettings {
        ambient: scene
            .settings
            .ambient
            .unwrap_or(Vec3::splat(DEFAULT_AMBIENT)),
        background: scene.settings.background.unwrap_or(Vec3::ZERO),
        edge_attenuation: chosen.unwrap_or(fallback),
        ..TraceSettings::default()
    };
    (lights, trace)
}

/// How the two backends' answers to the same rays differ.
#[derive(Debug, Default)]
struct Agreement {
    rays: usize,
    /// Rays both hit.
    both_hit: usize,
    /// One hit, the other missed.
    hit_miss: usize,
    /// `occluded` disagreeing with the other backend's `occluded` (on the same rays).
    occlusion: usize,
    /// Both hit but named another (instance, primitive, triangle).
    other_triangle: usize,
    /// ... of which the distances differ too (not a near-tie at a shared edge).
    other_triangle_far: usize,
    /// Largest |t_embree − t_obvhs| / t_embree over rays both hit.
    max_rel_t: f32,
    /// Largest |Δu|, |Δv| over rays that hit the same triangle.
    max_uv: f32,
}

fn ids(h: &Hit) -> (u32, u32, u32) {
    (h.instance, h.primitive, h.triangle)
}

/// Casts `w`×`h` primary rays (pixel centres) through both backends.
fn compare_primary(b: &Backends, w: u32, h: u32) -> Agreement {
    let cam = camera(&b.scene, w, h);
    let mut a = Agreement::default();
    for y in 0..h {
        for x in 0..w {
            let ray: Ray = cam.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
            a.rays += 1;
            let (he, ho) = (b.embree.intersect(&ray), b.obvhs.intersect(&ray));
            if b.embree.occluded(&ray) != b.obvhs.occluded(&ray) {
                a.occlusion += 1;
            }
            match (he, ho) {
                (None, None) => {}
                (Some(_), None) | (None, Some(_)) => a.hit_miss += 1,
                (Some(e), Some(o)) => {
                    a.both_hit += 1;
                    let rel = (e.t - o.t).abs() / e.t;
                    a.max_rel_t = a.max_rel_t.max(rel);
                    if ids(&e) != ids(&o) {
                        a.other_triangle += 1;
                        if rel > 1e-4 {
                            a.other_triangle_far += 1;
                        }
                    } else {
                        a.max_uv = a.max_uv.max((e.u - o.u).abs()).max((e.v - o.v).abs());
                    }
                }
            }
        }
    }
    a
}

/// How two renders' colours differ.
#[derive(Debug)]
struct PixelDiff {
    pixels: usize,
    /// Mean over pixels and channels of |Δ|.
    mean_abs: f64,
    /// Pixels whose largest channel difference exceeds 1e-3.
    over_1e3: usize,
    max_abs: f32,
    /// Pixels covered in one render and not the other.
    alpha: usize,
}

fn compare_films(a: &Film, b: &Film) -> PixelDiff {
    let mut d = PixelDiff {
        pixels: a.pixel_count(),
        mean_abs: 0.0,
        over_1e3: 0,
        max_abs: 0.0,
        alpha: 0,
    };
    let mut sum = 0.0f64;
    for (ca, cb) in a.color().iter().zip(b.color()) {
        let m = (0..3).map(|i| (ca[i] - cb[i]).abs()).fold(0.0f32, f32::max);
        sum += (0..3).map(|i| (ca[i] - cb[i]).abs() as f64).sum::<f64>();
        d.max_abs = d.max_abs.max(m);
        if m > 1e-3 {
            d.over_1e3 += 1;
        }
    }
    d.mean_abs = sum / (3 * d.pixels) as f64;
    d.alpha = a
        .alpha()
        .iter()
        .zip(b.alpha())
        .filter(|(x, y)| x != y)
        .count();
    d
}

fn render_both(b: &Backends, w: u32, h: u32) -> PixelDiff {
    let cam = camera(&b.scene, w, h);
    let (lights, trace) = default_lighting(&b.scene, &cam);
    let settings = RenderSettings {
        width: w,
        height: h,
        threads: 2,
        trace,
        ..Default::default()
    };
    let (fe, se) = render(&b.scene, &b.embree, &cam, &lights, &settings).unwrap();
    let (fo, so) = render(&b.scene, &b.obvhs, &cam, &lights, &settings).unwrap();
    assert_eq!(se.rays.primary, so.rays.primary);
    compare_films(&fe, &fo)
}

/// The primary-ray assertions shared by the three scenes.
fn assert_primary_agreement(name: &str, a: &Agreement, min_hits: usize) {
    eprintln!("{name}: {a:?}");
    assert!(a.both_hit >= min_hits, "{name}: the scene fills the frame: {a:?}");
    // Hit/miss disagreements: rays grazing a silhouette (or crossing a crack between two
    // triangles of a non-watertight test) within float rounding; below 1e-5 of rays.
    assert!(
        (a.hit_miss as f64) < 1e-5 * a.rays as f64,
        "{name}: hit/miss disagreement {a:?}"
    );
    assert!(
        (a.occlusion as f64) < 1e-5 * a.rays as f64,
        "{name}: occlusion disagreement {a:?}"
    );
    // Distances: the same surface point up to rounding of t ≈ 10⁻⁷ relative (f32 epsilon is
    // 1.2e-7); 1e-5 allows the object-space versus world-space difference of instances.
    assert!(a.max_rel_t < 1e-5, "{name}: distance {a:?}");
    // Another triangle only at near-ties (same t: shared edges and vertices), and rarely.
    assert_eq!(a.other_triangle_far, 0, "{name}: {a:?}");
    assert!(
        (a.other_triangle as f64) < 1e-3 * a.both_hit as f64,
        "{name}: other triangle {a:?}"
    );
    // Barycentrics of the same triangle: equal up to rounding.
    assert!(a.max_uv < 1e-4, "{name}: barycentrics {a:?}");
}

/// The render assertions: colours near-equal. Tolerance: the mean |Δ| over every pixel and
/// channel below 1e-4, and at most 0.5% of pixels differing by more than 1e-3 in some channel,
/// because a near-tie that picks the other triangle at a shared edge (a different interpolated
/// normal, or a refracted ray that takes another path through a glass sphere's facets) makes a
/// whole branch of the ray tree differ for that pixel; elsewhere pixels agree to rounding.
fn assert_pixels_agree(name: &str, d: &PixelDiff) {
    eprintln!("{name}: {d:?}");
    assert!(d.alpha <= d.pixels / 1000 + 1, "{name}: coverage {d:?}");
    assert!(d.mean_abs < 1e-4, "{name}: mean |Δ| {d:?}");
    assert!(d.over_1e3 * 200 <= d.pixels, "{name}: pixels over 1e-3 {d:?}");
}

#[test]
fn bunny_primary_rays_and_render_agree() {
    let b = build(BUNNY);
    // 500×400 = 200k primary rays.
    let a = compare_primary(&b, 500, 400);
    assert_primary_agreement("bunny", &a, 20_000);
    assert_pixels_agree("bunny", &render_both(&b, 160, 120));
}

#[test]
fn cornell_box_with_glass_agrees() {
    let b = build(CORNELL_GLASS);
    let a = compare_primary(&b, 500, 400);
    assert_primary_agreement("cornell", &a, 100_000);
    assert_pixels_agree("cornell", &render_both(&b, 160, 120));
}

#[test]
fn instanced_meshes_flattened_by_obvhs_agree_with_embree_instances() {
    let b = build(INSTANCING);
    // The Embree side really is instanced here (a mesh placed several times).
    assert!(b.scene.instance_counts().iter().any(|&n| n > 1));
    let a = compare_primary(&b, 500, 400);
    assert_primary_agreement("instancing", &a, 10_000);
    assert_pixels_agree("instancing", &render_both(&b, 160, 120));
}

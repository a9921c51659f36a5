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

use glam::Vec3;
use raytree::accel::embree::EmbreeScene;
use raytree::accel::obvhs::{ObvhsPreset, ObvhsScene};
use raytree::accel::{Accelerator, BuildOptions, Hit, Ray};
use raytree::film::Film;
use raytree::render::lights::build_lights;
use raytree::render::whitted::DEFAULT_AMBIENT;
use raytree::render::{
    render, Attenuation, CameraOverrides, RenderCamera, RenderLight, RenderSettings, TraceSettings,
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
    let embree = EmbreeScene::build(common::device(), &scene, options).unwrap();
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
    /// Largest error of u, v against a float64 intersection of the same triangle: Embree's,
    /// obvhs's.
    uv_err: (f64, f64),
    /// Largest relative error of t against float64: Embree's, obvhs's.
    t_err: (f64, f64),
}

/// t, u, v of `ray` against the hit's triangle, in float64 from the stored float32 data
/// (world-space vertices from the f32 transform, as both backends' inputs).
fn reference(scene: &Scene, ray: &Ray, h: &Hit) -> (f64, f64, f64) {
    let inst = &scene.instances[h.instance as usize];
    let prim = &scene.meshes[inst.mesh].primitives[h.primitive as usize];
    let m = inst.transform.as_dmat4();
    let [a, b, c] = prim.triangles[h.triangle as usize]
        .map(|i| m.transform_point3(prim.positions[i as usize].as_dvec3()));
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    // Cramer's rule on o + t d = a + u (b − a) + v (c − a).
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    let s = o - a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    (t, u, v)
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
                        let (t, u, v) = reference(&b.scene, &ray, &e);
                        let uv = |h: &Hit| (h.u as f64 - u).abs().max((h.v as f64 - v).abs());
                        let te = |h: &Hit| (h.t as f64 - t).abs() / t;
                        a.uv_err = (a.uv_err.0.max(uv(&e)), a.uv_err.1.max(uv(&o)));
                        a.t_err = (a.t_err.0.max(te(&e)), a.t_err.1.max(te(&o)));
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
        .zip(&b.alpha())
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

/// The primary-ray assertions shared by the three scenes. Measured when written (200k rays
/// each; bunny / cornell / instancing): 0 / 0 / 0 hit-miss and occlusion disagreements, 0 / 1 /
/// 0 rays naming another triangle (all near-ties), max relative Δt 3.4e-6 / 3.9e-6 / 3.5e-6,
/// max |Δu|,|Δv| 2.4e-4 / 7.7e-5 / 1.4e-4, and the error against float64 of u, v 7.8e-4 /
/// 1.8e-4 / 4.3e-5 for Embree and 7.8e-4 / 1.9e-4 / 9.4e-5 for obvhs.
fn assert_primary_agreement(name: &str, a: &Agreement, min_hits: usize) {
    eprintln!("{name}: {a:?}");
    assert!(
        a.both_hit >= min_hits,
        "{name}: the scene fills the frame: {a:?}"
    );
    // Hit/miss disagreements: rays grazing a silhouette (or crossing a crack between two
    // triangles, neither test being watertight) within float rounding; below 1e-5 of rays,
    // plus two: which way such a ray goes depends on the rounding of Embree's kernel, which
    // differs by CPU (0 on the SSE2 … AVX2 kernels measured).
    let allowed = 1e-5 * a.rays as f64 + 2.0;
    assert!(
        (a.hit_miss as f64) <= allowed,
        "{name}: hit/miss disagreement {a:?}"
    );
    assert!(
        (a.occlusion as f64) <= allowed,
        "{name}: occlusion disagreement {a:?}"
    );
    // Distances: the same surface point up to the rounding of Möller's t = (Ng·c)/(Ng·d),
    // which loses a few bits to cancellation for small triangles seen from afar (and instances
    // are intersected in object space by Embree, in world space by obvhs).
    assert!(a.max_rel_t < 1e-5, "{name}: distance {a:?}");
    // Another triangle only at near-ties (same t: shared edges and vertices), and rarely.
    assert_eq!(a.other_triangle_far, 0, "{name}: {a:?}");
    assert!(
        (a.other_triangle as f64) < 1e-3 * a.both_hit as f64,
        "{name}: other triangle {a:?}"
    );
    // Barycentrics of the same triangle. Möller's u = (c × d)·e2 / (Ng·d) has an absolute
    // error of about |c|·|e2|·ε / |Ng·d|, which for the bunny's sub-millimetre triangles seen
    // from half a metre reaches 1e-3 in either backend (see uv_err), so: the two agree within
    // 1e-3, and obvhs's error against float64 is no worse than twice Embree's.
    assert!(a.max_uv < 1e-3, "{name}: barycentrics {a:?}");
    assert!(
        a.uv_err.1 <= 2.0 * a.uv_err.0 + 1e-5,
        "{name}: obvhs barycentrics less accurate than Embree's {a:?}"
    );
    assert!(
        a.t_err.1 <= 2.0 * a.t_err.0 + 1e-5,
        "{name}: obvhs distances less accurate than Embree's {a:?}"
    );
}

/// The render assertions: colours near-equal. Tolerance: the mean |Δ| over every pixel and
/// channel below 1e-4, and at most 0.5% of pixels differing by more than 1e-3 in some channel,
/// because a near-tie that picks the other triangle at a shared edge (another interpolated
/// normal, or a refracted ray taking another path through the glass sphere's facets) makes a
/// whole branch of the ray tree differ for that pixel, while elsewhere pixels agree to
/// rounding. Measured when written (160×120, bunny / cornell / instancing): mean |Δ| 1.2e-8 /
/// 2.2e-9 / 3.4e-9, largest |Δ| 4.0e-6 / 1.8e-5 / 8.8e-7, no pixel over 1e-3, same coverage.
fn assert_pixels_agree(name: &str, d: &PixelDiff) {
    eprintln!("{name}: {d:?}");
    assert!(d.alpha <= d.pixels / 1000 + 1, "{name}: coverage {d:?}");
    assert!(d.mean_abs < 1e-4, "{name}: mean |Δ| {d:?}");
    assert!(
        d.over_1e3 * 200 <= d.pixels,
        "{name}: pixels over 1e-3 {d:?}"
    );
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
    assert_primary_agreement("cornell", &a, 50_000);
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

#[test]
fn every_obvhs_preset_finds_the_same_surfaces() {
    let mut b = build(CORNELL_GLASS);
    for preset in ObvhsPreset::ALL {
        b.obvhs = ObvhsScene::build_with_preset(&b.scene, preset).unwrap();
        let a = compare_primary(&b, 200, 150);
        assert_primary_agreement(preset.name(), &a, 5_000);
    }
}

#[test]
fn the_binary_traces_with_either_backend_and_says_which() {
    use exr::prelude::{AttributeValue, Text};
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::scene_path(BUNNY);
    let bunny = bunny.to_str().unwrap();
    for (backend, prefix) in [("embree", "embree "), ("obvhs", "obvhs 0.4")] {
        let out = dir.path().join(format!("{backend}.exr"));
        let args = [
            "render",
            bunny,
            "-o",
            out.to_str().unwrap(),
            "--width",
            "48",
            "--height",
            "32",
            "--quiet",
            "--backend",
            backend,
        ];
        let o = common::raytree(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let image = exr::prelude::read_all_flat_layers_from_file(&out).unwrap();
        let attrs = &image.layer_data[0].attributes;
        let text = |name: &str| match attrs.other.get(&Text::from(name)) {
            Some(AttributeValue::Text(t)) => {
                Some(String::from_utf8_lossy(t.as_slice()).into_owned())
            }
            None => None,
            Some(v) => panic!("{name}: {v:?}"),
        };
        let named = text("raytreeBackend").expect("raytreeBackend");
        assert!(named.starts_with(prefix), "{backend}: {named}");
        // The Embree version attribute is written when Embree traced the image.
        assert_eq!(text("raytreeEmbree").is_some(), backend == "embree");

        let o = common::raytree(&["info", bunny, "--json", "--backend", backend]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(v["backend"].as_str().unwrap().starts_with(prefix), "{v}");
        // The linked Embree is reported whichever backend built the BVH.
        assert!(v["embree_version"].as_str().is_some());
        assert_eq!(v["bvh_top_level_geometries"], 1);
    }
    let o = common::raytree(&["info", bunny, "--backend", "optix"]);
    assert_eq!(o.status.code(), Some(2));
}

//! Embree through the safe wrapper: hits on a known quad (within Embree's rounding, which
//! differs by kernel family), packets agreeing with single rays, occlusion, instancing ids,
//! the device configuration, and Embree's errors surfacing as Rust errors.
//!
//! The suite runs under the kernels `RAYTREE_EMBREE_CONFIG` selects (CI: once per family the
//! CPU runs). Values Embree computes are compared with exact answers within
//! [`common::EMBREE_ULPS`]; ids, hit/miss and comparisons of two answers of the same kernel in
//! the same process are exact.

mod common;

use common::assert_embree_close;
use glam::{Mat4, Vec3};
use raytree::accel::embree::{Device, EmbreeConfig, EmbreeScene, Isa};
use raytree::accel::{Accelerator, BuildOptions, BuildQuality, Hit, Ray};

fn build(scene: &raytree::scene::Scene) -> EmbreeScene {
    EmbreeScene::build(common::device(), scene, BuildOptions::default()).unwrap()
}

/// Asserts a hit's distance and barycentrics against the exact answer, within Embree's
/// rounding.
#[track_caller]
fn assert_hit(h: &Hit, t: f32, u: f32, v: f32, what: &str) {
    assert_embree_close(h.t, t, &format!("{what}: t"));
    assert_embree_close(h.u, u, &format!("{what}: u"));
    assert_embree_close(h.v, v, &format!("{what}: v"));
}

fn down(x: f32, y: f32, z: f32) -> Ray {
    Ray {
        origin: Vec3::new(x, y, z),
        dir: Vec3::NEG_Z,
        tmin: 0.0,
        tmax: f32::INFINITY,
    }
}

#[test]
fn a_ray_at_a_known_quad_returns_t_u_v_within_rounding_and_its_ids() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    // Point (0.75, 0.25) lies in triangle 0 = (0,0,0) (1,0,0) (1,1,0):
    // p = v0 + u (v1 − v0) + v (v2 − v0) gives u = 0.5, v = 0.25; all exact in binary, and
    // Embree's kernels land within a few ULPs of them (AVX2: t = 4.9999995, u = 0.49999997,
    // v = 0.24999999, one ULP below each; AVX-512: exact).
    let h = accel.intersect(&down(0.75, 0.25, 5.0)).expect("hit");
    assert_hit(&h, 5.0, 0.5, 0.25, "triangle 0");
    assert_eq!(h.triangle, 0);
    // (0.25, 0.75) lies in triangle 1 = (0,0,0) (1,1,0) (0,1,0): u = 0.25, v = 0.5.
    let h = accel.intersect(&down(0.25, 0.75, 2.0)).expect("hit");
    assert_hit(&h, 2.0, 0.25, 0.5, "triangle 1");
    assert_eq!(h.triangle, 1);
    assert_eq!((h.instance, h.primitive), (0, 0));
    // Outside the quad, behind the origin, beyond tmax: misses.
    assert!(accel.intersect(&down(1.5, 0.5, 5.0)).is_none());
    let mut short = down(0.5, 0.5, 5.0);
    short.tmax = 4.999;
    assert!(accel.intersect(&short).is_none());
    assert!(!accel.occluded(&short));
    short.tmax = 5.001;
    assert!(accel.occluded(&short));
}

#[test]
fn packets_agree_with_single_rays_lane_by_lane() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    let rays: [Ray; 8] = std::array::from_fn(|i| down(-0.1 + 0.17 * i as f32, 0.3, 1.0 + i as f32));
    for active in [0xFFu8, 0b1010_0101, 0] {
        let mut hits = [None; 8];
        accel.intersect8(&rays, active, &mut hits);
        let occluded = accel.occluded8(&rays, active);
        for (i, ray) in rays.iter().enumerate() {
            let on = active & (1 << i) != 0;
            let single = if on { accel.intersect(ray) } else { None };
            // Packet and single-ray kernels are different code: the same hit, within rounding.
            match (hits[i], single) {
                (Some(p), Some(s)) => {
                    assert_eq!(
                        (p.instance, p.primitive, p.triangle),
                        (s.instance, s.primitive, s.triangle),
                        "lane {i}"
                    );
                    assert_hit(&p, s.t, s.u, s.v, &format!("lane {i} active {active:#b}"));
                }
                (p, s) => assert_eq!(p, s, "lane {i} active {active:#b}"),
            }
            assert_eq!(
                occluded & (1 << i) != 0,
                on && accel.occluded(ray),
                "lane {i}"
            );
        }
    }
}

/// Rays fanning out from one point (a hit's shadow rays towards the sky) go to Embree's
/// incoherent packet traversal; lane by lane it answers as single rays do, on every mask.
#[test]
fn a_scattered_packet_agrees_with_single_rays_lane_by_lane() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    let origin = Vec3::new(0.5, 0.5, 1.0);
    let rays: [Ray; 8] = std::array::from_fn(|i| {
        let a = i as f32 * std::f32::consts::TAU / 8.0;
        // Half of them steep enough to reach the quad below, half towards the horizon.
        let down = if i % 2 == 0 { -1.0 } else { -0.1 };
        Ray {
            origin,
            dir: Vec3::new(a.cos() * 0.4, a.sin() * 0.4, down).normalize(),
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    });
    let packed = raytree::accel::Rays8::from_rays(&rays);
    let mut seen = 0u8;
    for active in [0xFFu8, 0b0110_1001, 0b1000_0000, 0] {
        let occluded = accel.occluded8_scattered(&packed, active);
        assert_eq!(
            occluded,
            accel.occluded8_soa(&packed, active),
            "{active:#b}"
        );
        for (i, ray) in rays.iter().enumerate() {
            let on = active & (1 << i) != 0;
            assert_eq!(
                occluded & (1 << i) != 0,
                on && accel.occluded(ray),
                "lane {i} active {active:#b}"
            );
        }
        seen |= occluded;
    }
    assert!(
        seen != 0 && seen != 0xFF,
        "some lanes blocked, some not: {seen:#b}"
    );
}

#[test]
fn instances_map_back_to_their_placements() {
    // One quad mesh placed three times along x: the instanced (child scene) path.
    let placements: Vec<(usize, Mat4)> = (0..3)
        .map(|i| {
            (
                0,
                Mat4::from_translation(Vec3::new(2.0 * i as f32, 0.0, -(i as f32))),
            )
        })
        .collect();
    let scene = common::scene_of(vec![common::unit_quad()], &placements);
    let accel = build(&scene);
    assert_eq!(accel.top_level_geometries(), 3);
    for i in 0..3 {
        let h = accel
            .intersect(&down(2.0 * i as f32 + 0.75, 0.25, 5.0))
            .expect("hit");
        assert_eq!(h.instance, i);
        assert_eq!((h.primitive, h.triangle), (0, 0));
        assert_hit(&h, 5.0 + i as f32, 0.5, 0.25, &format!("instance {i}"));
    }
}

#[test]
fn every_build_quality_robust_and_compact_mode_find_the_same_hit() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    for quality in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
        for (robust, compact) in [(false, false), (true, false), (false, true), (true, true)] {
            let options = BuildOptions {
                quality,
                robust,
                compact,
            };
            let accel = EmbreeScene::build(common::device(), &scene, options).unwrap();
            let h = accel.intersect(&down(0.75, 0.25, 5.0)).unwrap();
            assert_hit(&h, 5.0, 0.5, 0.25, &format!("{options:?}"));
            assert_eq!((h.instance, h.primitive, h.triangle), (0, 0, 0));
        }
    }
}

#[test]
fn queries_from_many_threads_agree() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    // The same kernel answers every thread: each thread's hits equal the main thread's bit
    // for bit, and all are within Embree's rounding of the exact distance.
    let rays: Vec<Ray> = (0..4)
        .flat_map(|k| (0..1000).map(move |i| down((i as f32 + 0.5) / 1000.0, 0.5, 1.0 + k as f32)))
        .collect();
    raytree::accel::embree::enable_flush_to_zero();
    let here: Vec<Hit> = rays.iter().map(|r| accel.intersect(r).unwrap()).collect();
    for (r, h) in rays.iter().zip(&here) {
        assert_embree_close(h.t, r.origin.z, "t");
    }
    std::thread::scope(|s| {
        for k in 0..4 {
            let (accel, rays, here) = (&accel, &rays, &here);
            s.spawn(move || {
                raytree::accel::embree::enable_flush_to_zero();
                for i in k * 1000..(k + 1) * 1000 {
                    assert_eq!(accel.intersect(&rays[i]), Some(here[i]), "ray {i}");
                }
            });
        }
    });
}

/// The kernels `RAYTREE_EMBREE_CONFIG` asks for are the ones Embree runs: a forced `isa=`
/// is what [`Device::kernels`] reports, and Embree's own native packet width (4 for SSE, 8 for
/// AVX and AVX2, 16 for AVX-512) agrees with it. (CI also reads Embree's verbose report,
/// which tells AVX from AVX2.)
#[test]
fn the_configured_kernels_are_the_ones_embree_runs() {
    let config = EmbreeConfig::from_env().unwrap();
    let device = Device::with_config(&config).unwrap();
    let kernels = device.kernels();
    eprintln!(
        "Embree {}: config \"{}\", {kernels} kernels, native packets {} wide, CPU up to {}",
        device.version(),
        config.text(),
        device.native_width(),
        Isa::of_cpu()
    );
    assert!(kernels <= Isa::of_cpu());
    assert_eq!(device.native_width(), kernels.native_width());
    if let Some(isa) = config.forced_isa() {
        assert_eq!(kernels, isa, "isa= in {ENV}", ENV = "RAYTREE_EMBREE_CONFIG");
    }
}

#[test]
fn a_configuration_embree_refuses_is_an_error_with_its_reason() {
    // Embree refuses a malformed value itself.
    let e = Device::with_config(&EmbreeConfig::parse("threads=abc").unwrap()).unwrap_err();
    assert!(e.to_string().contains("threads=abc"), "{e}");
    // An ISA name Embree does not know never reaches it (Embree would run SSE2 silently).
    let e = EmbreeConfig::parse("isa=avx512skx").unwrap_err();
    assert!(
        e.to_string().contains("no instruction set Embree knows"),
        "{e}"
    );
    // An ISA beyond the CPU is Embree's "unsupported CPU".
    if Isa::of_cpu() < Isa::Avx512 {
        let e = Device::with_config(&EmbreeConfig::parse("isa=avx512").unwrap()).unwrap_err();
        assert!(e.to_string().contains("unsupported CPU"), "{e}");
    }
    // Every family up to the CPU's is accepted (a library built without some family runs
    // the next narrower one; Debian's and the PyPI wheel's have all five).
    for isa in Isa::ALL.into_iter().filter(|i| *i <= Isa::of_cpu()) {
        let config = EmbreeConfig::parse(&format!("isa={isa}")).unwrap();
        let d = Device::with_config(&config).unwrap();
        assert!(d.kernels() <= isa, "{isa}");
        assert_eq!(d.native_width(), d.kernels().native_width(), "{isa}");
    }
}

/// `--bvh compact` changes how Embree stores its leaves, not what rays find: over the bunny,
/// every ray of a grid through its bounds hits or misses alike in both layouts, the same
/// triangle at the same distance (but for rays through shared edges, which either triangle may
/// answer at equal distance).
#[test]
fn the_compact_layout_finds_what_the_default_one_finds() {
    let scene =
        raytree::scene::Scene::load(&common::scene_path("obj/stanford-bunny/stanford-bunny.obj"))
            .unwrap();
    let fast = build(&scene);
    let options = BuildOptions {
        compact: true,
        ..BuildOptions::default()
    };
    let compact = EmbreeScene::build(common::device(), &scene, options).unwrap();
    let b = scene.bounds();
    let (n, mut hits, mut other_triangle) = (96, 0, 0);
    for j in 0..n {
        for i in 0..n {
            let f = |k: usize| (k as f32 + 0.5) / n as f32;
            let x = b.min.x + (b.max.x - b.min.x) * f(i);
            let y = b.min.y + (b.max.y - b.min.y) * f(j);
            let ray = Ray {
                origin: Vec3::new(x, y, b.max.z + 1.0),
                dir: Vec3::NEG_Z,
                tmin: 0.0,
                tmax: f32::INFINITY,
            };
            match (fast.intersect(&ray), compact.intersect(&ray)) {
                (None, None) => {}
                (Some(a), Some(c)) => {
                    hits += 1;
                    assert!(
                        (a.t - c.t).abs() <= 1e-5 * a.t,
                        "({i}, {j}): {} vs {}",
                        a.t,
                        c.t
                    );
                    other_triangle += usize::from(a.triangle != c.triangle);
                }
                (a, c) => panic!("({i}, {j}): {a:?} vs {c:?}"),
            }
        }
    }
    assert!(hits > n * n / 3, "{hits} hits");
    assert!(other_triangle * 1000 <= hits, "{other_triangle} of {hits}");
}

#[test]
fn the_bvh_reads_the_scenes_index_buffer_in_place_and_a_later_edit_of_the_scene_leaves_it_alone() {
    // Placed once (baked) and twice (instanced): both layouts share the indices.
    for placements in [
        vec![(0, Mat4::IDENTITY)],
        vec![
            (0, Mat4::IDENTITY),
            (0, Mat4::from_translation(Vec3::X * 3.0)),
        ],
    ] {
        let mut scene = common::scene_of(vec![common::unit_quad()], &placements);
        let triangles = &scene.meshes[0].primitives[0].triangles;
        assert_eq!(std::sync::Arc::strong_count(triangles), 1);
        let accel = build(&scene);
        // One more owner, not one more copy: the Embree scene holds the scene's own buffer.
        assert_eq!(
            std::sync::Arc::strong_count(&scene.meshes[0].primitives[0].triangles),
            2
        );
        // Editing the scene afterwards copies on write: the built BVH keeps what it was built
        // from (triangle 1 still hit where it was), and the scene gets its own edited copy.
        let edited = std::sync::Arc::make_mut(&mut scene.meshes[0].primitives[0].triangles);
        edited.truncate(1);
        let h = accel.intersect(&down(0.25, 0.75, 2.0)).expect("hit");
        assert_eq!(h.triangle, 1);
        assert_eq!(scene.meshes[0].primitives[0].triangles.len(), 1);
        drop(accel);
    }
}

//! Embree through the safe wrapper: exact hits on a known quad, packets agreeing with single
//! rays, occlusion, instancing ids, and Embree's errors surfacing as Rust errors.

mod common;

use std::sync::Arc;

use glam::{Mat4, Vec3};
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::{Accelerator, BuildOptions, BuildQuality, Ray};

fn build(scene: &raytree::scene::Scene) -> EmbreeScene {
    EmbreeScene::build(
        Arc::new(Device::new().unwrap()),
        scene,
        BuildOptions::default(),
    )
    .unwrap()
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
fn a_ray_at_a_known_quad_returns_exact_t_u_v_and_prim_id() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    // Point (0.75, 0.25) lies in triangle 0 = (0,0,0) (1,0,0) (1,1,0):
    // p = v0 + u (v1 − v0) + v (v2 − v0) gives u = 0.5, v = 0.25; all exact in binary.
    let h = accel.intersect(&down(0.75, 0.25, 5.0)).expect("hit");
    assert_eq!((h.t, h.u, h.v, h.triangle), (5.0, 0.5, 0.25, 0));
    // (0.25, 0.75) lies in triangle 1 = (0,0,0) (1,1,0) (0,1,0): u = 0.25, v = 0.5.
    let h = accel.intersect(&down(0.25, 0.75, 2.0)).expect("hit");
    assert_eq!((h.t, h.u, h.v, h.triangle), (2.0, 0.25, 0.5, 1));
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
            assert_eq!(hits[i], single, "lane {i} active {active:#b}");
            assert_eq!(
                occluded & (1 << i) != 0,
                on && accel.occluded(ray),
                "lane {i}"
            );
        }
    }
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
        assert_eq!(h.t, 5.0 + i as f32);
        assert_eq!((h.u, h.v), (0.5, 0.25));
    }
}

#[test]
fn every_build_quality_and_robust_mode_find_the_same_hit() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    for quality in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
        for robust in [false, true] {
            let accel = EmbreeScene::build(
                Arc::new(Device::new().unwrap()),
                &scene,
                BuildOptions { quality, robust },
            )
            .unwrap();
            let h = accel.intersect(&down(0.75, 0.25, 5.0)).unwrap();
            assert_eq!(
                (h.t, h.u, h.v),
                (5.0, 0.5, 0.25),
                "{quality:?} robust={robust}"
            );
        }
    }
}

#[test]
fn queries_from_many_threads_agree() {
    let scene = common::scene_of(vec![common::unit_quad()], &[(0, Mat4::IDENTITY)]);
    let accel = build(&scene);
    std::thread::scope(|s| {
        for k in 0..4 {
            let accel = &accel;
            s.spawn(move || {
                raytree::accel::embree::enable_flush_to_zero();
                for i in 0..1000 {
                    let x = (i as f32 + 0.5) / 1000.0;
                    let h = accel.intersect(&down(x, 0.5, 1.0 + k as f32)).unwrap();
                    assert_eq!(h.t, 1.0 + k as f32);
                }
            });
        }
    });
}

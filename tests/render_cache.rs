//! Renders of one scene sharing a `RenderCache` (the Python package's views, a sequence's
//! frames): the same bits as renders without one, with the texture pyramids and the map's
//! light directions built once; another scene through the same cache is not given them.

mod common;

use std::sync::atomic::AtomicBool;

use common::{accel, settings};
use glam::Vec3;
use raytree::film::Film;
use raytree::render::{
    render, render_cached, CameraProjection, RenderCache, RenderCamera, TraceSettings,
};
use raytree::scene::environment::Environment;
use raytree::scene::Scene;

/// BoxTextured (a 256² texture, minified at this size: its pyramid is read) lit by the
/// studio map.
fn textured_box() -> Scene {
    let mut scene = Scene::load(&common::scene_path(
        "gltf/BoxTextured/glTF/BoxTextured.gltf",
    ))
    .expect("BoxTextured loads");
    let map = common::scene_path("environments/studio_small_03_1k/studio_small_03_1k.hdr");
    scene.environment = Some(Environment::load(&map).expect("the studio map loads"));
    scene
}

fn camera(eye: Vec3) -> RenderCamera {
    RenderCamera::look_at(
        eye,
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: 20f32.to_radians().tan(),
        },
    )
    .expect("a camera")
}

fn bits(film: &Film) -> Vec<u32> {
    film.pixels()
        .iter()
        .flat_map(|p| p.color.map(f32::to_bits))
        .collect()
}

#[test]
fn views_through_one_cache_render_the_same_bits_and_build_once() {
    let scene = textured_box();
    let bvh = accel(&scene);
    let s = settings(48, 36, TraceSettings::default());
    let cancel = AtomicBool::new(false);
    let cache = RenderCache::new();
    let eyes = [Vec3::new(2.0, 1.5, 3.0), Vec3::new(-3.0, 1.0, 2.0)];
    let mut held = Vec::new();
    for eye in eyes {
        let cam = camera(eye);
        let (alone, _) = render(&scene, &bvh, &cam, &[], &s).expect("render");
        let (shared, _) =
            render_cached(&scene, &bvh, &cam, &[], &s, &cancel, &cache).expect("cached render");
        assert_eq!(bits(&alone), bits(&shared), "view from {eye}");
        assert!(
            bits(&shared).iter().any(|&b| f32::from_bits(b) > 0.0),
            "a black picture proves nothing"
        );
        held.push(cache.held());
    }
    // The pyramid of the box's one texture and one set of directions, built by the first
    // view and kept by the second.
    assert_eq!(held, vec![(1, 1), (1, 1)]);
}

#[test]
fn another_scene_through_the_same_cache_builds_its_own() {
    let first = textured_box();
    let mut second = textured_box();
    // The same file loaded twice: equal contents, other allocations; and another rotation.
    second.environment.as_mut().expect("a map").rotation = 1.0;
    let s = settings(32, 24, TraceSettings::default());
    let cancel = AtomicBool::new(false);
    let cache = RenderCache::new();
    let cam = camera(Vec3::new(2.0, 1.5, 3.0));
    let (bvh1, bvh2) = (accel(&first), accel(&second));
    render_cached(&first, &bvh1, &cam, &[], &s, &cancel, &cache).expect("first");
    let (shared, _) =
        render_cached(&second, &bvh2, &cam, &[], &s, &cancel, &cache).expect("second");
    let (alone, _) = render(&second, &bvh2, &cam, &[], &s).expect("alone");
    assert_eq!(bits(&alone), bits(&shared));
}

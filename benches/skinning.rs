//! Criterion benchmark of a skinned animation's per-frame cost against the frame's render
//! (issue #22's target: posing and the BVH ≤ 10 % of a 1080p frame at defaults, 1 spp), on a
//! crowd made at run time: RiggedFigure's skinned mesh and skin placed 400 times side by side
//! (each copy its own skinned mesh, 102 400 triangles in all, walking in step):
//! - `crowd/pose`: every copy skinned at the next time of the clip (`Scene::pose_clips`);
//! - `crowd/bvh`: the Embree BVH built for the posed crowd (a deformed frame rebuilds it);
//! - `crowd/render`: the 1920×1080 frame, 1 spp, default settings, two threads.
//!
//! Run: `cargo bench --bench skinning` (about a minute); compare within one run, as ratios.

mod common;

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3;
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::BuildOptions;
use raytree::render::render;
use raytree::scene::deform::Deformation;
use raytree::scene::Scene;

const FIGURE: &str = "scenes/gltf/RiggedFigure/glTF/RiggedFigure.gltf";
const COPIES: usize = 400;

/// RiggedFigure and `COPIES − 1` more of its skinned mesh, each at rest 1.5 units from the
/// last on a 20-wide grid.
fn crowd() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(FIGURE);
    let mut scene = Scene::load(&path).expect("RiggedFigure loads");
    let first: Deformation = scene.deformations[0].clone();
    let rest = scene.meshes[first.rest_mesh].clone();
    let posed = scene.meshes[first.posed_mesh].clone();
    let instance = scene.instances[first.instance].clone();
    for k in 1..COPIES {
        let offset = Vec3::new((k % 20) as f32 * 1.5, 0.0, (k / 20) as f32 * 1.5);
        let mut moved = rest.clone();
        for p in moved
            .primitives
            .iter_mut()
            .flat_map(|p| p.positions.iter_mut())
        {
            *p += offset;
        }
        scene.meshes.push(moved);
        scene.meshes.push(posed.clone());
        let mut inst = instance.clone();
        inst.mesh = scene.meshes.len() - 1;
        scene.instances.push(inst);
        scene.deformations.push(Deformation {
            rest_mesh: scene.meshes.len() - 2,
            posed_mesh: scene.meshes.len() - 1,
            instance: scene.instances.len() - 1,
            ..first.clone()
        });
    }
    scene.pose_clips(&[0], 0.5);
    scene
}

fn skinning(c: &mut Criterion) {
    let mut scene = crowd();
    let triangles = scene.rendered_triangle_count();
    let (camera, lights, settings) = common::frame(&scene, 1920, 1080, 2);
    let device = std::sync::Arc::new(Device::from_env().expect("Embree device"));
    let embree =
        EmbreeScene::build(device.clone(), &scene, BuildOptions::default()).expect("Embree BVH");
    let pool = raytree::render::thread_pool(2).expect("thread pool");
    eprintln!("crowd: {triangles} skinned triangles");
    let mut g = c.benchmark_group("crowd");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    let mut t = 0.0f32;
    g.bench_function("pose", |b| {
        b.iter(|| {
            t = (t + 0.04) % 1.25;
            pool.install(|| scene.pose_clips(&[0], t))
        })
    });
    g.bench_function("bvh", |b| {
        b.iter_with_large_drop(|| {
            EmbreeScene::build(device.clone(), &scene, BuildOptions::default()).expect("BVH")
        })
    });
    g.bench_function("render", |b| {
        b.iter_with_large_drop(|| {
            pool.install(|| render(&scene, &embree, &camera, &lights, &settings))
                .expect("render")
                .0
        })
    });
    g.finish();
}

criterion_group!(benches, skinning);
criterion_main!(benches);

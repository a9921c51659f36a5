//! Criterion benchmarks on the Stanford bunny: Embree BVH build and the full Whitted render
//! (default light rig: primary and shadow rays; camera rays single or in 8-wide packets), at
//! 640×360 on two threads.
//! Run: `cargo bench --bench trace`.

use std::path::Path;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::{BuildOptions, BuildQuality};
use raytree::render::{render, RenderCamera, RenderSettings};
use raytree::scene::Scene;

fn bunny() -> Scene {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/obj/stanford-bunny/stanford-bunny.obj");
    Scene::load(&path).expect("the bunny loads")
}

fn build(c: &mut Criterion) {
    let scene = bunny();
    let device = Arc::new(Device::new().expect("Embree device"));
    let mut g = c.benchmark_group("bunny_build");
    for quality in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
        g.bench_function(format!("{quality:?}"), |b| {
            b.iter(|| {
                EmbreeScene::build(
                    device.clone(),
                    &scene,
                    BuildOptions {
                        quality,
                        robust: false,
                    },
                )
                .expect("build")
            })
        });
    }
    g.finish();
}

fn primary(c: &mut Criterion) {
    let scene = bunny();
    let accel = EmbreeScene::build(
        Arc::new(Device::new().expect("Embree device")),
        &scene,
        BuildOptions::default(),
    )
    .expect("build");
    let (w, h) = (640, 360);
    let camera = RenderCamera::resolve(
        &scene.cameras,
        &scene.bounds(),
        w as f32 / h as f32,
        &Default::default(),
    )
    .expect("camera");
    let bounds = scene.bounds();
    let lights = raytree::render::lights::build_lights(
        &[],
        &[],
        None,
        raytree::render::Attenuation::scene_default(&bounds),
        &camera,
        &bounds,
        true,
    );
    let mut g = c.benchmark_group("bunny_render_640x360");
    g.sample_size(20);
    for packets in [true, false] {
        let settings = RenderSettings {
            width: w,
            height: h,
            threads: 2,
            packets,
            ..Default::default()
        };
        let name = if packets { "packets8" } else { "single" };
        g.bench_function(name, |b| {
            b.iter(|| render(&scene, &accel, &camera, &lights, &settings).expect("render"))
        });
    }
    g.finish();
}

criterion_group!(benches, build, primary);
criterion_main!(benches);

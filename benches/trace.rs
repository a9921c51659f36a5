//! Criterion benchmarks on the Stanford bunny (69,451 triangles), dragon (100,000) and
//! armadillo (345,944), for both backends:
//! - `MESH/build`: BVH build at medium quality (Embree `medium`, obvhs `medium_build`);
//! - `MESH/rays`: each ray kind on the fixed ray sets of a 480×270 frame
//!   ([`raytree::bench::RaySets`]: camera rays single and in 4×2 packets (Embree only; obvhs
//!   has no packet traversal), cosine bounces from the primary hits, shadow rays to the default
//!   light rig), traced on two threads; throughput is in rays;
//! - `MESH/render_480x270`: the full Whitted render with default settings on two threads;
//! - `glass-bunny/render_480x270_depth8`: a tree-heavy render (a refracting, reflecting bunny,
//!   `--max-depth 8`), where the nodes below the camera hits dominate, with Embree.
//!
//! Run: `cargo bench --bench trace` (about two minutes), or a subset, e.g.
//! `cargo bench --bench trace -- dragon/rays`. `raytree bench SCENE` measures the same at any
//! size, with medians and the Embree/obvhs ratios in one table.

mod common;

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::obvhs::ObvhsScene;
use raytree::accel::{Accelerator, BuildOptions};
use raytree::bench::{QueryKind, RaySets};
use raytree::render::{render, RenderCamera, RenderLight, RenderSettings};
use raytree::scene::Scene;

const MESHES: [(&str, &str); 3] = [
    ("bunny", "scenes/obj/stanford-bunny/stanford-bunny.obj"),
    ("dragon", "scenes/obj/stanford-dragon-100k/dragon.obj"),
    ("armadillo", "scenes/obj/stanford-armadillo/armadillo.obj"),
];
const WIDTH: u32 = 480;
const HEIGHT: u32 = 270;
const THREADS: usize = 2;

/// A loaded mesh with its frame, both BVHs and the ray sets.
struct Fixture {
    scene: Scene,
    camera: RenderCamera,
    lights: Vec<RenderLight>,
    settings: RenderSettings,
    device: Arc<Device>,
    embree: EmbreeScene,
    obvhs: ObvhsScene,
    sets: RaySets,
}

fn load(rel: &str) -> (Scene, RenderCamera, Vec<RenderLight>, RenderSettings) {
    common::load(rel, WIDTH, HEIGHT, THREADS)
}

fn fixture(rel: &str, pool: &rayon::ThreadPool) -> Fixture {
    let (scene, camera, lights, settings) = load(rel);
    let device = Arc::new(Device::from_env().expect("Embree device (RAYTREE_EMBREE_CONFIG)"));
    let embree =
        EmbreeScene::build(device.clone(), &scene, BuildOptions::default()).expect("Embree BVH");
    let obvhs = ObvhsScene::build(&scene, BuildOptions::default()).expect("obvhs BVH");
    let sets = pool.install(|| RaySets::generate(&scene, &embree, &camera, &lights, WIDTH, HEIGHT));
    Fixture {
        scene,
        camera,
        lights,
        settings,
        device,
        embree,
        obvhs,
        sets,
    }
}

fn short<M: criterion::measurement::Measurement>(g: &mut BenchmarkGroup<'_, M>) {
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
}

fn rays<A: Accelerator>(
    g: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    backend: &str,
    accel: &A,
    f: &Fixture,
    pool: &rayon::ThreadPool,
    kinds: &[QueryKind],
) {
    for &kind in kinds {
        g.throughput(Throughput::Elements(f.sets.rays(kind)));
        g.bench_function(format!("{backend}/{}", kind.id()), |b| {
            b.iter(|| pool.install(|| raytree::bench::trace(accel, &f.sets, kind)))
        });
    }
}

fn benches(c: &mut Criterion) {
    let pool = raytree::render::thread_pool(THREADS).expect("thread pool");
    for (name, rel) in MESHES {
        let f = fixture(rel, &pool);

        let mut g = c.benchmark_group(format!("{name}/build"));
        short(&mut g);
        g.bench_function("embree_medium", |b| {
            b.iter_with_large_drop(|| {
                EmbreeScene::build(f.device.clone(), &f.scene, BuildOptions::default())
                    .expect("build")
            })
        });
        g.bench_function("obvhs_medium_build", |b| {
            b.iter_with_large_drop(|| {
                ObvhsScene::build(&f.scene, BuildOptions::default()).expect("build")
            })
        });
        g.finish();

        let mut g = c.benchmark_group(format!("{name}/rays"));
        short(&mut g);
        rays(&mut g, "embree", &f.embree, &f, &pool, &QueryKind::ALL[..4]);
        rays(
            &mut g,
            "obvhs",
            &f.obvhs,
            &f,
            &pool,
            &[
                QueryKind::PrimarySingle,
                QueryKind::Incoherent,
                QueryKind::ShadowSingle,
            ],
        );
        g.finish();

        let mut g = c.benchmark_group(format!("{name}/render_{WIDTH}x{HEIGHT}"));
        short(&mut g);
        g.bench_function("embree", |b| {
            b.iter(|| {
                render(&f.scene, &f.embree, &f.camera, &f.lights, &f.settings).expect("render")
            })
        });
        g.bench_function("obvhs", |b| {
            b.iter(|| {
                render(&f.scene, &f.obvhs, &f.camera, &f.lights, &f.settings).expect("render")
            })
        });
        g.finish();
    }
}

/// The glass bunny at depth 8: most of its rays are reflection, refraction and their shadow
/// rays, so this is the bench that sees the cost of the tree's deeper nodes.
fn glass(c: &mut Criterion) {
    let (scene, camera, lights, mut settings) = load("scenes/glass-bunny/glass-bunny.glb");
    settings.trace.max_depth = 8;
    let device = Arc::new(Device::from_env().expect("Embree device (RAYTREE_EMBREE_CONFIG)"));
    let embree = EmbreeScene::build(device, &scene, BuildOptions::default()).expect("Embree BVH");
    let mut g = c.benchmark_group(format!("glass-bunny/render_{WIDTH}x{HEIGHT}_depth8"));
    short(&mut g);
    g.bench_function("embree", |b| {
        b.iter(|| render(&scene, &embree, &camera, &lights, &settings).expect("render"))
    });
    g.finish();
}

criterion_group!(trace, benches, glass);
criterion_main!(trace);

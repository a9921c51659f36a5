//! Criterion benchmarks of the output stage against the render it follows, on the Stanford
//! bunny at 1920×1080, 1 spp, two threads (issue #14's target: writing the EXR with the default
//! AOVs costs no more than rendering it):
//! - `bunny_1080p/render`: the Whitted render with default settings;
//! - `bunny_1080p/write_*`: the EXR written to a file (ZIP; film → file on disk, fsync
//!   included): `defaults` (beauty f32, Z f32, N and albedo f16), `half` (`--half`),
//!   `float_aovs` (`--float-aovs`), `none` (`--aov none`), `crypto` (defaults + Cryptomatte),
//!   `multipart` (defaults, `--multipart`);
//! - `load/MESH`: parsing the bunny's, dragon's and armadillo's OBJ text into a scene
//!   (throughput in bytes of the file).
//!
//! Run: `cargo bench --bench output` (about a minute); compare within one run, as ratios.

mod common;

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raytree::accel::embree::{Device, EmbreeScene};
use raytree::accel::BuildOptions;
use raytree::film::{write_exr, Aovs, ExrMetadata, ExrOptions};
use raytree::render::render;
use raytree::scene::Scene;

const BUNNY: &str = "scenes/obj/stanford-bunny/stanford-bunny.obj";
const MESHES: [(&str, &str); 3] = [
    ("bunny", BUNNY),
    ("dragon", "scenes/obj/stanford-dragon-100k/dragon.obj"),
    ("armadillo", "scenes/obj/stanford-armadillo/armadillo.obj"),
];

fn path(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn output(c: &mut Criterion) {
    let (width, height) = (1920, 1080);
    let (scene, camera, lights, settings) = common::load(BUNNY, width, height, 2);
    let device = std::sync::Arc::new(Device::from_env().expect("Embree device"));
    let embree = EmbreeScene::build(device, &scene, BuildOptions::default()).expect("Embree BVH");
    let pool = raytree::render::thread_pool(2).expect("thread pool");
    let render_once = || {
        pool.install(|| render(&scene, &embree, &camera, &lights, &settings))
            .expect("render")
            .0
    };
    let film = render_once();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let file = dir.path().join("bench.exr");

    let mut g = c.benchmark_group("bunny_1080p");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    g.bench_function("render", |b| b.iter_with_large_drop(render_once));
    let crypto = Aovs {
        crypto: true,
        ..Aovs::DEFAULT
    };
    let variants = [
        ("write_defaults", ExrOptions::default()),
        (
            "write_half",
            ExrOptions {
                half: true,
                ..ExrOptions::default()
            },
        ),
        (
            "write_float_aovs",
            ExrOptions {
                float_aovs: true,
                ..ExrOptions::default()
            },
        ),
        (
            "write_none",
            ExrOptions {
                aovs: Aovs::NONE,
                ..ExrOptions::default()
            },
        ),
        (
            "write_crypto",
            ExrOptions {
                aovs: crypto,
                ..ExrOptions::default()
            },
        ),
        (
            "write_multipart",
            ExrOptions {
                multipart: true,
                ..ExrOptions::default()
            },
        ),
    ];
    for (name, options) in variants {
        g.bench_function(name, |b| {
            b.iter(|| {
                pool.install(|| write_exr(&film, &file, &options, &ExrMetadata::default()))
                    .expect("write")
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("load");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, rel) in MESHES {
        let p = path(rel);
        let bytes = std::fs::metadata(&p).expect("the mesh is there").len();
        g.throughput(Throughput::Bytes(bytes));
        g.bench_function(name, |b| {
            b.iter_with_large_drop(|| Scene::load(&p).expect("loads"))
        });
    }
    g.finish();
}

criterion_group!(benches, output);
criterion_main!(benches);

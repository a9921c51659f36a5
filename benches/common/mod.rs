//! What the benches share: a scene loaded with the frame the CLI would render of it.

use std::path::Path;

use raytree::render::lights::build_lights;
use raytree::render::{Attenuation, RenderCamera, RenderLight, RenderSettings};
use raytree::scene::Scene;

#[allow(dead_code)]
/// `rel` (from the crate's root) loaded, with the frame the CLI would render of it at
/// `width`×`height` on `threads` threads: its camera, its lights or the default rig, the
/// default settings.
pub fn load(
    rel: &str,
    width: u32,
    height: u32,
    threads: usize,
) -> (Scene, RenderCamera, Vec<RenderLight>, RenderSettings) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let scene = Scene::load(&path).expect("the scene loads");
    let (camera, lights, settings) = frame(&scene, width, height, threads);
    (scene, camera, lights, settings)
}

/// The frame the CLI would render of `scene` at `width`×`height` on `threads` threads.
#[allow(dead_code)]
pub fn frame(
    scene: &Scene,
    width: u32,
    height: u32,
    threads: usize,
) -> (RenderCamera, Vec<RenderLight>, RenderSettings) {
    let bounds = scene.bounds();
    let camera = RenderCamera::resolve(
        &scene.cameras,
        &bounds,
        width as f32 / height as f32,
        &Default::default(),
    )
    .expect("camera");
    let attenuation = Attenuation::scene_default(&bounds);
    let lights = build_lights(
        &scene.lights,
        &[],
        None,
        attenuation,
        &camera,
        &bounds,
        true,
    );
    let mut settings = RenderSettings {
        width,
        height,
        threads,
        ..Default::default()
    };
    settings.trace.edge_attenuation = attenuation;
    (camera, lights, settings)
}

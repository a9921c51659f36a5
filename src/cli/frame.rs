//! From the command line's frame options and a loaded scene to what the renderer takes:
//! camera, lights and settings. `render` and `explain` share it, so `explain` sees exactly the
//! tree `render` computes.

use glam::Vec3;

use super::args::FrameArgs;
use super::{CliError, Loaded};
use crate::render::lights::build_lights;
use crate::render::whitted::DEFAULT_AMBIENT;
use crate::render::{Attenuation, RenderCamera, RenderLight, RenderSettings, TraceSettings};

/// Camera, lights and settings of a frame.
pub(crate) struct Frame {
    pub camera: RenderCamera,
    pub lights: Vec<RenderLight>,
    pub settings: RenderSettings,
}

/// Resolves the frame `a` describes for the loaded scene.
pub(crate) fn frame(a: &FrameArgs, loaded: &Loaded, progress: bool) -> Result<Frame, CliError> {
    frame_orbited(a, loaded, progress, None)
}

/// [`frame`] with the camera carried `orbit` degrees around the scene's up axis (`--up`, else
/// +Y) through the centre of its framing bounds, before the light rig is placed (so the default
/// lights turn with the camera, as the light of a real turntable stays with its camera while
/// the object turns; the scene's own lights and environment stay put).
pub(crate) fn frame_orbited(
    a: &FrameArgs,
    loaded: &Loaded,
    progress: bool,
    orbit: Option<f32>,
) -> Result<Frame, CliError> {
    let scene = &loaded.scene;
    // Fitted to the rest pose or to an animation's whole sweep, so that its frames share one
    // camera and rig and its motion stays in view.
    let bounds = loaded.framing_bounds;
    let mut camera = RenderCamera::resolve(
        &scene.cameras,
        &bounds,
        a.width as f32 / a.height as f32,
        &a.camera.overrides(),
    )?;
    if let Some(degrees) = orbit {
        let axis = a.camera.up.unwrap_or(Vec3::Y);
        camera = camera.orbited(bounds.center(), axis, degrees);
    }
    let declared = match scene.settings.attenuation {
        Some([a0, a1, a2]) => Some(
            Attenuation::new(a0, a1, a2)
                .map_err(|e| CliError::Usage(format!("{}: scene attenuation: {e}", loaded.name)))?,
        ),
        None => None,
    };
    let t = &a.tree;
    let chosen = t.attenuation.or(declared);
    let fallback = Attenuation::scene_default(&bounds);
    // The environment lights the scene when it is given and draws directions: then the
    // default rig (for scenes with no light at all) stays off, as in Blender.
    let environment_lights = scene.environment.is_some() && t.environment_lights > 0;
    let file_lights: &[crate::scene::Light] = if t.no_file_lights { &[] } else { &scene.lights };
    let mut lights = build_lights(
        file_lights,
        &t.light,
        chosen,
        fallback,
        &camera,
        &bounds,
        !t.no_default_lights && !environment_lights,
    );
    // The file's photometric intensities in the render's units.
    let units = t.light_units.scale();
    for l in lights
        .iter_mut()
        .filter(|l| l.source == crate::render::lights::LightSource::File)
    {
        l.intensity *= units;
    }
    // The rig's intensities are the Phong formula's (a white diffuse surface facing the key
    // light shows its f(d)); the glTF BRDF's diffuse lobe is base/π, so for glTF materials the
    // rig is π times as strong and a glTF file looks as bright as before.
    let brdf = t.shading == crate::render::Shading::Gltf
        && scene
            .materials
            .iter()
            .any(|m| m.pbr.as_ref().is_some_and(|p| !p.unlit));
    if brdf {
        for l in lights
            .iter_mut()
            .filter(|l| l.source == crate::render::lights::LightSource::DefaultRig)
        {
            l.intensity *= std::f32::consts::PI;
        }
    }
    let trace = TraceSettings {
        max_depth: t
            .max_depth
            .unwrap_or_else(|| crate::render::whitted::default_max_depth(scene, t.shading)),
        cutoff: t.cutoff,
        fresnel: t.fresnel,
        shadows: t.shadows,
        ambient: t
            .ambient
            .or(scene.settings.ambient)
            .unwrap_or(Vec3::splat(DEFAULT_AMBIENT)),
        camera_sees_environment: t.background.is_none(),
        background: t
            .background
            .or(scene.settings.background)
            .unwrap_or(Vec3::ZERO),
        edge_attenuation: chosen.unwrap_or(fallback),
        ray_offset: a.tree.ray_offset,
        shading: t.shading,
        environment_lights: t.environment_lights,
        emitter_samples: t.emitter_samples,
        texture_filter: t.texture_filter,
    };
    Ok(Frame {
        camera,
        lights,
        settings: RenderSettings {
            width: a.width,
            height: a.height,
            spp: a.spp,
            filter: a.filter,
            filter_width: a.filter_width,
            threads: a.threads as usize,
            packets: !a.no_packets,
            progress,
            trace,
            coverage: false,
            crop: None,
        },
    })
}

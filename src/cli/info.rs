//! `raytree info`.

use std::io::Write;

use serde::Serialize;

use super::args::{InfoArgs, SceneArgs};
use super::{load_and_build, CliError};
use crate::accel::embree::{Device, Isa};
use crate::render::{EffectsPlan, TraceSettings};
use crate::scene::{Bounds, LightKind, Projection, Scene, Warnings};

/// Everything `info` reports; serialised as is for `--json`.
#[derive(Debug, Serialize)]
pub(super) struct Report {
    scene: String,
    triangles: usize,
    unique_triangles: usize,
    meshes: usize,
    primitives: usize,
    instances: usize,
    materials: Vec<MaterialInfo>,
    textures: usize,
    lights: Vec<LightInfo>,
    cameras: Vec<CameraInfo>,
    /// The file's animations (glTF), with their length.
    animations: Vec<AnimationInfo>,
    /// The placements skins and morph targets deform.
    deformed: Vec<DeformedInfo>,
    /// The material variants `--variant` selects (glTF `KHR_materials_variants`).
    variants: Vec<String>,
    bounds: Option<Bounds>,
    load_seconds: f64,
    /// What each codec decoded while loading (bytes and seconds).
    decoded: Vec<crate::scene::decoded::Decoded>,
    /// Each glTF extension the file uses, with what raytree does with it.
    extensions: Vec<ExtensionInfo>,
    bvh_build_seconds: f64,
    bvh_top_level_geometries: usize,
    /// The backend that built the BVH and its version: `embree 3.13.5`, `obvhs 0.4`.
    backend: String,
    /// The Embree library linked into the binary (reported whichever backend built the BVH).
    embree_version: String,
    embree_api: u32,
    embree_native_packets8: bool,
    /// The device configuration string handed to `rtcNewDevice` (empty: Embree's defaults).
    embree_config: String,
    /// The kernel family Embree runs (`sse2`, `sse4.2`, `avx`, `avx2`, `avx512`): the
    /// configuration's choice on this CPU, checked against Embree's native packet width.
    embree_kernels: Isa,
    /// The widest packet Embree traces natively (4, 8 or 16), as Embree reports it.
    embree_native_packet_width: u32,
    /// The widest kernel family this CPU runs.
    cpu_isa: Isa,
    /// The environment map given with `--environment`.
    environment: Option<EnvironmentInfo>,
    warnings: Warnings,
    /// The effects plan of a default render (default rig when the file has no lights).
    plan: EffectsPlan,
    plan_lights: &'static str,
}

#[derive(Debug, Serialize)]
struct ExtensionInfo {
    name: String,
    status: &'static str,
}

#[derive(Debug, Serialize)]
struct EnvironmentInfo {
    file: String,
    width: u32,
    height: u32,
    rotate_degrees: f32,
    intensity: f32,
}

#[derive(Debug, Serialize)]
struct MaterialInfo {
    name: String,
    kind: &'static str,
    base_color: [f32; 3],
    /// The texture slots it uses.
    textures: Vec<&'static str>,
    /// The glTF extensions it uses.
    extensions: Vec<String>,
    /// What the file gives that raytree ignores, with why.
    ignored: Vec<String>,
}

#[derive(Debug, Serialize)]
struct LightInfo {
    name: String,
    kind: &'static str,
    color: [f32; 3],
    intensity: f32,
}

#[derive(Debug, Serialize)]
struct CameraInfo {
    index: usize,
    name: String,
    projection: Projection,
    position: [f32; 3],
    forward: [f32; 3],
}

#[derive(Debug, Serialize)]
struct DeformedInfo {
    /// The instance's name.
    name: String,
    /// Joints of its skin (0: none) and its morph targets.
    joints: usize,
    morph_targets: usize,
    vertices: usize,
}

#[derive(Debug, Serialize)]
struct AnimationInfo {
    name: String,
    /// Node transform channels, and morph weight channels.
    channels: usize,
    weight_channels: usize,
    /// The time of the last keyframe.
    seconds: f32,
}

fn report(
    scene: &Scene,
    name: String,
    load: f64,
    build: f64,
    geoms: usize,
    backend: String,
    dev: &Device,
) -> Report {
    let bounds = scene.bounds();
    // The plan of `raytree render SCENE` with default options: the file's lights, or when it
    // has none the environment alone (when given), else the default rig (two lights).
    let lit_by_environment = scene.environment.is_some();
    let lights = if !scene.lights.is_empty() {
        scene.lights.len()
    } else if lit_by_environment {
        0
    } else {
        2
    };
    let plan = EffectsPlan::derive_for_scene(scene, lights, &TraceSettings::default());
    Report {
        scene: name,
        triangles: scene.rendered_triangle_count(),
        unique_triangles: scene.unique_triangle_count(),
        meshes: scene.meshes.len(),
        primitives: scene.meshes.iter().map(|m| m.primitives.len()).sum(),
        instances: scene.instances.len(),
        materials: scene
            .materials
            .iter()
            .map(|m| MaterialInfo {
                name: m.name.clone(),
                kind: if m.pbr.is_some() {
                    "gltf-pbr"
                } else {
                    "mtl-phong"
                },
                base_color: m.base_color().to_array(),
                textures: m.texture_slots(),
                extensions: m
                    .pbr
                    .as_ref()
                    .map(|p| p.extensions.clone())
                    .unwrap_or_default(),
                ignored: m
                    .pbr
                    .as_ref()
                    .map(|p| p.ignored.clone())
                    .unwrap_or_default(),
            })
            .collect(),
        textures: scene.textures.len(),
        lights: scene
            .lights
            .iter()
            .map(|l| LightInfo {
                name: l.name.clone(),
                kind: match l.kind {
                    LightKind::Point { .. } => "point",
                    LightKind::Directional { .. } => "directional",
                    LightKind::Spot { .. } => "spot",
                },
                color: l.color.to_array(),
                intensity: l.intensity,
            })
            .collect(),
        cameras: scene
            .cameras
            .iter()
            .enumerate()
            .map(|(index, c)| CameraInfo {
                index,
                name: c.name.clone(),
                projection: c.projection,
                position: c.position().to_array(),
                forward: c.forward().to_array(),
            })
            .collect(),
        animations: scene
            .animations
            .iter()
            .map(|a| AnimationInfo {
                name: a.name.clone(),
                channels: a.channels.len(),
                weight_channels: a.weights.len(),
                seconds: a.duration(),
            })
            .collect(),
        variants: scene.variants.names.clone(),
        deformed: scene
            .deformations
            .iter()
            .map(|d| DeformedInfo {
                name: scene
                    .instances
                    .get(d.instance)
                    .map(|i| i.name.clone())
                    .unwrap_or_default(),
                joints: d.skin.as_ref().map_or(0, |s| s.joints.len()),
                morph_targets: d.weights.len(),
                vertices: scene
                    .meshes
                    .get(d.posed_mesh)
                    .map_or(0, |m| m.primitives.iter().map(|p| p.positions.len()).sum()),
            })
            .collect(),
        bounds: (!bounds.is_empty()).then_some(bounds),
        load_seconds: load,
        decoded: scene.decoded.clone(),
        extensions: scene
            .extensions
            .iter()
            .map(|e| ExtensionInfo {
                name: e.clone(),
                status: crate::scene::gltf::extension_status(e),
            })
            .collect(),
        bvh_build_seconds: build,
        bvh_top_level_geometries: geoms,
        backend,
        embree_version: dev.version(),
        embree_api: Device::api_major(),
        embree_native_packets8: dev.native_packets8(),
        embree_config: dev.config().text().to_string(),
        embree_kernels: dev.kernels(),
        embree_native_packet_width: dev.native_width(),
        cpu_isa: Isa::of_cpu(),
        environment: scene.environment.as_ref().map(|e| EnvironmentInfo {
            file: e.name.clone(),
            width: e.width,
            height: e.height,
            rotate_degrees: e.rotation.to_degrees(),
            intensity: e.intensity,
        }),
        warnings: scene.warnings.clone(),
        plan,
        plan_lights: if !scene.lights.is_empty() {
            "the file's"
        } else if lit_by_environment {
            "the environment's"
        } else {
            "default rig"
        },
    }
}

pub(super) fn run(a: &InfoArgs) -> Result<(), CliError> {
    let l = load_and_build(&a.scene, a.json)?;
    let r = report_of(&l, &a.scene)?;
    super::print_report(a.json, &r, write_text)
}

/// What `info` says of `l`, loaded with the options `a`.
pub(super) fn report_of(l: &super::Loaded, a: &SceneArgs) -> Result<Report, CliError> {
    // `info` reports the linked Embree library whichever backend built the BVH: with obvhs a
    // device is created only to read its version and packet support.
    let own_device;
    let dev = match l.accel.embree_device() {
        Some(d) => d,
        None => {
            own_device = a.embree.device()?;
            &own_device
        }
    };
    Ok(report(
        &l.scene,
        l.name.clone(),
        l.load_seconds,
        l.build_seconds,
        l.accel.top_level_geometries(),
        l.accel.backend_text(),
        dev,
    ))
}

fn write_text(out: &mut impl Write, r: &Report) -> std::io::Result<()> {
    writeln!(out, "scene        {}", r.scene)?;
    writeln!(
        out,
        "triangles    {} rendered, {} unique",
        r.triangles, r.unique_triangles
    )?;
    writeln!(
        out,
        "meshes       {} ({} primitives), {} instances",
        r.meshes, r.primitives, r.instances
    )?;
    writeln!(out, "materials    {}", r.materials.len())?;
    for m in &r.materials {
        let [cr, cg, cb] = m.base_color;
        writeln!(
            out,
            "  {:<24} {:<9} base colour {cr:.3} {cg:.3} {cb:.3}",
            m.name, m.kind
        )?;
        if !m.textures.is_empty() {
            writeln!(out, "    textures: {}", m.textures.join(", "))?;
        }
        if !m.extensions.is_empty() {
            writeln!(out, "    extensions: {}", m.extensions.join(", "))?;
        }
        for i in &m.ignored {
            writeln!(out, "    ignored: {i}")?;
        }
    }
    writeln!(out, "textures     {}", r.textures)?;
    if let Some(e) = &r.environment {
        writeln!(
            out,
            "environment  {} ({}×{}, rotated {}°, intensity {})",
            e.file, e.width, e.height, e.rotate_degrees, e.intensity
        )?;
    }
    writeln!(out, "lights       {}", r.lights.len())?;
    for l in &r.lights {
        writeln!(
            out,
            "  {:<24} {:<11} intensity {}",
            l.name, l.kind, l.intensity
        )?;
    }
    if !r.animations.is_empty() {
        writeln!(
            out,
            "animations   {} (render --time, --frame or --frames poses them)",
            r.animations.len()
        )?;
        for a in &r.animations {
            let weights = match a.weight_channels {
                0 => String::new(),
                n => format!(" + {n} morph weight channels"),
            };
            writeln!(
                out,
                "  {:<24} {} channels{weights}, {:.3} s",
                a.name, a.channels, a.seconds
            )?;
        }
    }
    if !r.variants.is_empty() {
        writeln!(
            out,
            "variants     {} (render --variant NAME|INDEX): {}",
            r.variants.len(),
            r.variants.join(", ")
        )?;
    }
    if !r.deformed.is_empty() {
        writeln!(
            out,
            "deformed     {} (skins and morph targets, posed at rest or at --time)",
            r.deformed.len()
        )?;
        for d in &r.deformed {
            writeln!(
                out,
                "  {:<24} {} joints, {} morph targets, {} vertices",
                d.name, d.joints, d.morph_targets, d.vertices
            )?;
        }
    }
    writeln!(out, "cameras      {}", r.cameras.len())?;
    for c in &r.cameras {
        let proj = match c.projection {
            Projection::Perspective { yfov, .. } => {
                format!("perspective, yfov {:.2}°", yfov.to_degrees())
            }
            Projection::Orthographic { xmag, ymag } => {
                format!("orthographic, xmag {xmag} ymag {ymag}")
            }
        };
        writeln!(out, "  {}: '{}' {proj}", c.index, c.name)?;
    }
    match &r.bounds {
        Some(b) => writeln!(
            out,
            "bounds       ({:.4}, {:.4}, {:.4}) – ({:.4}, {:.4}, {:.4})",
            b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
        )?,
        None => writeln!(out, "bounds       empty")?,
    }
    if !r.extensions.is_empty() {
        writeln!(out, "extensions   {}", r.extensions.len())?;
        for e in &r.extensions {
            writeln!(out, "  {:<36} {}", e.name, e.status)?;
        }
    }
    writeln!(out, "load         {:.3} s", r.load_seconds)?;
    for d in &r.decoded {
        writeln!(
            out,
            "  {:<10} {} stream{}, {:.2} MB → {:.2} MB in {:.1} ms ({:.0} MB/s of input)",
            d.codec,
            d.streams,
            if d.streams == 1 { "" } else { "s" },
            d.input_bytes as f64 / 1e6,
            d.output_bytes as f64 / 1e6,
            d.seconds * 1e3,
            d.input_mb_per_s()
        )?;
    }
    writeln!(
        out,
        "BVH build    {:.3} s ({} top-level geometries)",
        r.bvh_build_seconds, r.bvh_top_level_geometries
    )?;
    writeln!(out, "backend      {}", r.backend)?;
    writeln!(
        out,
        "Embree       {} (API {}), {} kernels, native packets {} wide; config \"{}\" (CPU runs up to {})",
        r.embree_version,
        r.embree_api,
        r.embree_kernels,
        r.embree_native_packet_width,
        r.embree_config,
        r.cpu_isa
    )?;
    let p = &r.plan;
    let on = |b: bool| if b { "yes" } else { "no" };
    if p.lights == 0 && p.environment_lights > 0 {
        writeln!(out, "plan         (default render, lit by the environment)")?;
    } else {
        writeln!(
            out,
            "plan         (default render, {} lights: {})",
            r.plan_lights, p.lights
        )?;
    }
    writeln!(
        out,
        "  reflection rays {}  refraction rays {}  shadow rays {}  transmittance walk {}  textures {}  alpha cut-outs {}  emitters {}",
        on(p.reflection),
        on(p.refraction),
        on(p.shadows),
        on(p.transmittance_walk),
        on(p.textures),
        on(p.alpha_mask),
        on(p.emission)
    )?;
    for (what, list) in [
        ("reflective", &p.reflective_materials),
        ("transmissive", &p.transmissive_materials),
        ("emissive", &p.emissive_materials),
    ] {
        if !list.is_empty() {
            writeln!(out, "  {what}: {}", list.join(", "))?;
        }
    }
    if !p.texture_slots.is_empty() {
        writeln!(out, "  texture slots: {}", p.texture_slots.join(", "))?;
    }
    writeln!(
        out,
        "  lobes: {}  environment lights: {}  emitter lights: {}",
        p.lobes.join(", "),
        if p.environment_lights > 0 {
            format!("{} directions a hit", p.environment_lights)
        } else {
            "none".to_string()
        },
        if p.emitter_samples > 0 {
            format!(
                "{} points a hit on {} emitting triangles",
                p.emitter_samples, p.emitter_triangles
            )
        } else if p.emitters_over_budget > 0 {
            format!(
                "none ({} placed triangles emit, more than the {} the emitter lights hold)",
                p.emitters_over_budget,
                crate::render::lights::emitters::MAX_EMITTER_TRIANGLES
            )
        } else {
            "none".to_string()
        }
    )?;
    if !r.warnings.is_empty() {
        writeln!(out, "warnings     {:?}", r.warnings)?;
    }
    Ok(())
}

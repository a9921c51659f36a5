//! The glTF BRDF (`--shading gltf`) and the environment as a light, checked against physics:
//! furnace tests (a uniform white sky: what does not absorb reflects 1), a small bright disc
//! (E·cos θ/π on a Lambert plane), no energy gain over metallic × roughness, and the bits of
//! a crop equal to the full frame's with environment lighting.

mod common;

use common::{accel, settings};
use glam::{Mat4, Vec2, Vec3, Vec4};
use raytree::render::{render, CameraProjection, RenderCamera, ShadowMode, TraceSettings};
use raytree::scene::environment::Environment;
use raytree::scene::{Instance, Material, Mesh, PbrMaterial, Primitive, Scene};

use common::smooth_sphere as sphere;

fn gltf_material(base: Vec3, metallic: f32, roughness: f32, specular: f32) -> Material {
    Material {
        name: "pbr".into(),
        pbr: Some(PbrMaterial {
            base_color: base.extend(1.0),
            metallic,
            roughness,
            specular_factor: specular,
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// An equirectangular map of `w`×`h` texels given by `f(direction)`.
fn map(w: u32, h: u32, f: impl Fn(Vec3) -> Vec3) -> Environment {
    let texels = (0..w * h)
        .map(|i| {
            let s = ((i % w) as f32 + 0.5) / w as f32;
            let t = ((i / w) as f32 + 0.5) / h as f32;
            let phi = (s - 0.5) * std::f32::consts::TAU;
            let theta = t * std::f32::consts::PI;
            f(Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ))
        })
        .collect();
    Environment {
        name: "test map".into(),
        width: w,
        height: h,
        texels,
        rotation: 0.0,
        intensity: 1.0,
    }
}

fn scene_with(meshes: Vec<Mesh>, material: Material, env: Environment) -> Scene {
    let instances = (0..meshes.len())
        .map(|i| Instance::new(i, Mat4::IDENTITY, String::new()))
        .collect();
    let mut s = Scene {
        meshes,
        instances,
        materials: vec![material],
        environment: Some(env),
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, std::path::Path::new("test")).unwrap();
    s
}

/// The camera at +Z looking at the origin with the unit sphere filling most of the frame.
fn camera() -> RenderCamera {
    RenderCamera::look_at(
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: (15f32).to_radians().tan(),
        },
    )
    .unwrap()
}

/// A narrow camera straight above the origin, looking down at a floor.
fn top_down_camera() -> RenderCamera {
    RenderCamera::look_at(
        Vec3::new(0.0, 3.0, 0.01),
        Vec3::ZERO,
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.1 },
    )
    .unwrap()
}

/// The colours of the pixels whose camera ray hit the sphere (object id 1).
fn sphere_pixels(film: &raytree::film::Film, size: u32) -> Vec<Vec3> {
    let mut out = Vec::new();
    for y in 0..size {
        for x in 0..size {
            let p = film.pixel(x, y);
            // Whole pixels only: the sphere's outline blends with the sky.
            let inside = {
                let (cx, cy) = (
                    x as f32 + 0.5 - size as f32 / 2.0,
                    y as f32 + 0.5 - size as f32 / 2.0,
                );
                (cx * cx + cy * cy).sqrt() < size as f32 * 0.45
            };
            if p.object_id == 1 && inside {
                out.push(Vec3::from_array(p.color));
            }
        }
    }
    out
}

fn furnace(material: Material, size: u32, spp: u32, lights: u32) -> Vec<Vec3> {
    let scene = scene_with(vec![sphere(48, 96)], material, map(64, 32, |_| Vec3::ONE));
    let trace = TraceSettings {
        environment_lights: lights,
        ..Default::default()
    };
    let mut s = settings(size, size, trace);
    s.spp = spp;
    let (film, _) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
    let px = sphere_pixels(&film, size);
    assert!(
        px.len() as u32 > size * size / 3,
        "{} sphere pixels",
        px.len()
    );
    px
}

fn mean(px: &[Vec3]) -> Vec3 {
    px.iter().copied().sum::<Vec3>() / px.len() as f32
}

/// A white sphere without specular (metallic 0, roughness 1, specularFactor 0) in a uniform
/// white sky is as bright as the sky: 1 within 1 % on average and 3 % on every pixel.
#[test]
fn a_white_lambert_sphere_in_a_white_furnace_renders_one() {
    let px = furnace(gltf_material(Vec3::ONE, 0.0, 1.0, 0.0), 40, 16, 32);
    let m = mean(&px);
    assert!((m - Vec3::ONE).abs().max_element() < 0.01, "mean {m}");
    let worst = px
        .iter()
        .map(|c| (*c - Vec3::ONE).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 0.03, "worst pixel off by {worst}");
}

/// A smooth metal of base colour 1 mirrors the white sky: 1 within 1 %.
#[test]
fn a_smooth_white_metal_in_a_white_furnace_renders_one() {
    let px = furnace(gltf_material(Vec3::ONE, 1.0, 0.0, 1.0), 40, 4, 8);
    let m = mean(&px);
    assert!((m - Vec3::ONE).abs().max_element() < 0.01, "mean {m}");
}

/// On a 5×5 grid over metallic × roughness no white sphere gains energy (mean ≤ 1.01, every
/// pixel ≤ 1.03) and none loses any (mean ≥ 0.98, every pixel ≥ 0.97, its grazing edge
/// included): multiple-scattering compensation per part keeps rough metals and half-metals
/// white, and the specular layer takes from the diffuse beneath only what it reflects. 512 samples a pixel keep the noise of the lobe-sampled reflections under the 3 %
/// the pixels may be off by.
#[test]
fn no_white_sphere_over_metallic_and_roughness_gains_energy() {
    const PIXEL_BOUND: f32 = 1.03;
    for mi in 0..5 {
        for ri in 0..5 {
            let (metallic, roughness) = (mi as f32 / 4.0, ri as f32 / 4.0);
            let px = furnace(
                gltf_material(Vec3::ONE, metallic, roughness, 1.0),
                16,
                512,
                8,
            );
            let m = mean(&px).max_element();
            let top = px.iter().map(|c| c.max_element()).fold(0.0f32, f32::max);
            let low = px.iter().map(|c| c.min_element()).fold(f32::MAX, f32::min);
            assert!(
                m <= 1.01 && top <= PIXEL_BOUND && m >= 0.98 && low >= 0.97,
                "metallic {metallic} roughness {roughness}: mean {m}, brightest {top}, \
                 darkest {low}"
            );
        }
    }
}

/// A white sheen (`KHR_materials_sheen`, colour 1) over a white Lambert sphere in the white
/// furnace gains no energy (the base beneath is scaled by 1 − E, the sheen's albedo) and
/// loses little: the mean stays within [0.85, 1.01] at every sheen roughness; a sheen of
/// colour 0 leaves the Lambert sphere as it was.
#[test]
fn a_white_sheen_over_a_white_lambert_sphere_gains_no_energy() {
    for roughness in [0.1f32, 0.5, 1.0] {
        let mut m = gltf_material(Vec3::ONE, 0.0, 1.0, 0.0);
        if let Some(p) = m.pbr.as_mut() {
            p.sheen = Some(raytree::scene::material::Sheen {
                color: Vec3::ONE,
                color_texture: None,
                roughness,
                roughness_texture: None,
            });
        }
        let px = furnace(m, 24, 16, 32);
        let mean = mean(&px).max_element();
        eprintln!("white sheen of roughness {roughness} over white Lambert: mean {mean:.4}");
        assert!(
            (0.85..=1.01).contains(&mean),
            "sheen roughness {roughness}: mean {mean}"
        );
    }
    let mut m = gltf_material(Vec3::ONE, 0.0, 1.0, 0.0);
    if let Some(p) = m.pbr.as_mut() {
        p.sheen = Some(raytree::scene::material::Sheen {
            color: Vec3::ZERO,
            color_texture: None,
            roughness: 0.5,
            roughness_texture: None,
        });
    }
    let with = furnace(m, 24, 16, 32);
    let without = furnace(gltf_material(Vec3::ONE, 0.0, 1.0, 0.0), 24, 16, 32);
    assert_eq!(with, without);
}

/// The sky black but for a small bright disc at polar angle θ from the zenith: a white Lambert
/// plane facing up shows E·cos θ/π with E the disc's irradiance at normal incidence, within 2 %.
#[test]
fn a_small_bright_disc_lights_a_lambert_plane_by_e_cos_theta_over_pi() {
    let (got, want) = disc_on_plane(
        Vec3::new(0.6, 0.8, 0.0), // cos θ = 0.8
        gltf_material(Vec3::ONE, 0.0, 1.0, 0.0),
    );
    assert!(
        (got / want - 1.0).abs() < 0.02,
        "plane {got}, E cos θ/π {want}"
    );
}

/// The same disc *behind* a thin sheet whose diffuse lobe all goes through
/// (`KHR_materials_diffuse_transmission` factor 1, white): seen from the front, the sheet
/// shows E·|cos θ|/π, the light reaching it from behind.
#[test]
fn a_bright_disc_behind_a_diffusely_transmitting_sheet_shows_through_it() {
    let mut m = gltf_material(Vec3::ONE, 0.0, 1.0, 0.0);
    if let Some(p) = m.pbr.as_mut() {
        p.diffuse_transmission = Some(raytree::scene::material::DiffuseTransmission {
            factor: 1.0,
            texture: None,
            color: Vec3::ONE,
            color_texture: None,
        });
        p.double_sided = true;
    }
    let (got, want) = disc_on_plane(Vec3::new(0.6, -0.8, 0.0), m);
    assert!(
        (got / want - 1.0).abs() < 0.02,
        "sheet {got}, E |cos θ|/π {want}"
    );
    // Without the extension the same sheet is black from the front.
    let (dark, _) = disc_on_plane(
        Vec3::new(0.6, -0.8, 0.0),
        gltf_material(Vec3::ONE, 0.0, 1.0, 0.0),
    );
    assert!(
        dark < 1e-3 * want,
        "an opaque sheet lit from behind: {dark}"
    );
}

/// A point light below a diffusely transmitting sheet (no attenuation, straight below the
/// centre): the sheet's centre seen from above shows I·c_dt/π (|N·L| = 1), with its shadow
/// ray traced from the far side; an opaque sheet shows nothing of it.
/// The pixel straight above a 2×2 sheet of material `m` (no environment, no ambient) lit only
/// by a point light of intensity 2 (no attenuation) half a unit below its centre.
fn sheet_over_point_light(m: Material) -> Vec3 {
    let mut plane = common::floor(0.0, 1.0);
    plane.primitives[0].material = Some(0);
    plane.primitives[0].uvs = vec![Vec2::ZERO; 4];
    let mut scene = scene_with(vec![plane], m, map(4, 2, |_| Vec3::ZERO));
    scene.environment = None;
    let light = common::point_light(
        Vec3::new(0.0, -0.5, 0.0),
        Vec3::splat(2.0),
        raytree::render::Attenuation::NONE,
    );
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        ..Default::default()
    };
    let s = settings(9, 9, trace);
    let (film, _) = render(&scene, &accel(&scene), &top_down_camera(), &[light], &s).unwrap();
    let c = film.pixel(4, 4).color;
    Vec3::new(c[0], c[1], c[2])
}

#[test]
fn a_point_light_behind_a_thin_sheet_lights_it_through() {
    let sheet = |dt: f32| {
        let mut m = gltf_material(Vec3::ONE, 0.0, 1.0, 0.0);
        if let Some(p) = m.pbr.as_mut() {
            p.diffuse_transmission = Some(raytree::scene::material::DiffuseTransmission {
                factor: dt,
                texture: None,
                color: Vec3::new(1.0, 0.5, 0.25),
                color_texture: None,
            });
            p.double_sided = true;
        }
        sheet_over_point_light(m)
    };
    let want = Vec3::new(1.0, 0.5, 0.25) * 2.0 / std::f32::consts::PI;
    let got = sheet(1.0);
    assert!(
        (got - want).abs().max_element() < 0.02 * want.x,
        "{got} vs {want}"
    );
    assert_eq!(sheet(0.0), Vec3::ZERO);
}

/// A point light behind a rough thin glass sheet (transmission, no volume) glows through it
/// by the thin-walled BTDF: straight below the light, seen head-on, T·D(1)·Vis(1, 1) =
/// T / (4π α_t²) of the light's irradiance, α_t = roughness²·clamp(2η − 2, 0, 1); through a
/// smooth sheet it is a point no camera ray sees (nothing).
#[test]
fn a_point_light_glows_through_rough_thin_glass() {
    let sheet = |roughness: f32| {
        let mut m = gltf_material(Vec3::new(1.0, 0.8, 0.5), 0.0, roughness, 0.0);
        if let Some(p) = m.pbr.as_mut() {
            p.transmission = 1.0;
            p.double_sided = true;
        }
        sheet_over_point_light(m)
    };
    let alpha_t = 0.5f32 * 0.5;
    let want = Vec3::new(1.0, 0.8, 0.5) * 2.0 / (4.0 * std::f32::consts::PI * alpha_t * alpha_t);
    let got = sheet(0.5);
    assert!(
        (got - want).abs().max_element() < 0.02 * want.x,
        "{got} vs {want}"
    );
    assert_eq!(sheet(0.0), Vec3::ZERO);
}

/// A point light below two rough thin glass sheets reaches the camera through both, each
/// wall scattering it once: the lower wall's node lights it (the upper wall's refraction
/// child meets it), and the upper wall's own shadow ray to the light stops at the lower wall
/// instead of counting the same light a second time through it. So two sheets show less than
/// one (each transmits at most T), and still some of it.
#[test]
fn a_point_light_through_two_rough_thin_sheets_is_counted_once() {
    let glass = || {
        let mut m = gltf_material(Vec3::ONE, 0.0, 0.5, 0.0);
        if let Some(p) = m.pbr.as_mut() {
            p.transmission = 1.0;
            p.double_sided = true;
        }
        m
    };
    let render_sheets = |heights: &[f32]| {
        let planes = heights
            .iter()
            .map(|&y| {
                let mut plane = common::floor(y, 1.0);
                plane.primitives[0].material = Some(0);
                plane.primitives[0].uvs = vec![Vec2::ZERO; 4];
                plane
            })
            .collect();
        let mut scene = scene_with(planes, glass(), map(4, 2, |_| Vec3::ZERO));
        scene.environment = None;
        let light = common::point_light(
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::splat(2.0),
            raytree::render::Attenuation::NONE,
        );
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            shadows: raytree::render::ShadowMode::Transmit,
            ..Default::default()
        };
        let mut s = settings(9, 9, trace);
        s.spp = 64;
        let (film, _) = render(&scene, &accel(&scene), &top_down_camera(), &[light], &s).unwrap();
        let c = film.pixel(4, 4).color;
        Vec3::new(c[0], c[1], c[2])
    };
    let one = render_sheets(&[0.0]);
    let two = render_sheets(&[0.0, -0.5]);
    assert!(one.x > 0.0, "one sheet glows: {one}");
    assert!(two.x < 1.02 * one.x, "two sheets {two} against one {one}");
    assert!(
        two.x > 0.05 * one.x,
        "two sheets {two} let some through (one: {one})"
    );
}

/// A smooth glass sphere (transmission 1, a volume) in front of a sky that is white on one
/// side and black on the other: without `KHR_materials_dispersion` every pixel is grey
/// (R = G = B); with it the refracted edge splits into colours, the blue bent more than the
/// red, and the image's mean stays the same within 2 % (the bands share the light).
#[test]
fn a_dispersive_glass_sphere_splits_the_refracted_edge_into_colours() {
    let glass = |dispersion: f32| {
        let mut m = gltf_material(Vec3::ONE, 0.0, 0.0, 1.0);
        if let Some(p) = m.pbr.as_mut() {
            p.transmission = 1.0;
            p.thickness = 1.0;
            p.dispersion = dispersion;
        }
        let env = map(256, 128, |d| if d.x > 0.0 { Vec3::ONE } else { Vec3::ZERO });
        let scene = scene_with(vec![sphere(48, 96)], m, env);
        let trace = TraceSettings {
            environment_lights: 0,
            ..Default::default()
        };
        let s = settings(48, 48, trace);
        let (film, stats) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
        let px: Vec<Vec3> = (0..48 * 48)
            .map(|i| Vec3::from_array(film.pixel(i % 48, i / 48).color))
            .collect();
        (px, stats.rays.refraction)
    };
    let (plain, plain_rays) = glass(0.0);
    let (split, split_rays) = glass(5.0);
    let spread = |px: &[Vec3]| {
        px.iter()
            .map(|c| c.max_element() - c.min_element())
            .fold(0.0f32, f32::max)
    };
    assert!(
        spread(&plain) < 1e-5,
        "without dispersion: {}",
        spread(&plain)
    );
    assert!(spread(&split) > 0.05, "with dispersion: {}", spread(&split));
    let (a, b) = (mean(&plain).element_sum(), mean(&split).element_sum());
    assert!((a / b - 1.0).abs() < 0.02, "means {a} and {b}");
    // Only the dispersive material's refractions split: three bands from the first hit on.
    assert!(split_rays > 2 * plain_rays, "{split_rays} vs {plain_rays}");
}

/// A plane at y = 0 seen from above, lit only by a map black but for a small bright disc
/// around unit direction `centre`: the mean of its pixels, and E·|cos θ|/π by quadrature of
/// the same lookup the renderer uses over the disc's hemisphere.
fn disc_on_plane(centre: Vec3, material: Material) -> (f32, f32) {
    let radius = 4f32.to_radians();
    let env = map(1024, 512, |d| {
        if d.dot(centre) > radius.cos() {
            Vec3::splat(50.0)
        } else {
            Vec3::ZERO
        }
    });
    let side = centre.y.signum();
    let mut e_cos = 0.0f64;
    let (nt, np) = (2048, 4096);
    for i in 0..nt {
        let theta = (i as f64 + 0.5) / nt as f64 * std::f64::consts::FRAC_PI_2;
        for j in 0..np {
            let phi = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
            let d = Vec3::new(
                (theta.sin() * phi.cos()) as f32,
                side * theta.cos() as f32,
                (theta.sin() * phi.sin()) as f32,
            );
            if d.dot(centre) < (radius * 1.5).cos() {
                continue;
            }
            let l = f64::from(raytree::render::environment::radiance(&env, d).x);
            e_cos += l
                * f64::from(d.y.abs())
                * theta.sin()
                * (std::f64::consts::FRAC_PI_2 / nt as f64)
                * (std::f64::consts::TAU / np as f64);
        }
    }
    let want = (e_cos / std::f64::consts::PI) as f32;
    let mut plane = common::floor(0.0, 1.0);
    plane.primitives[0].material = Some(0);
    plane.primitives[0].uvs = vec![Vec2::ZERO; 4];
    let scene = scene_with(vec![plane], material, env);
    let cam = top_down_camera();
    let trace = TraceSettings {
        environment_lights: 16,
        ..Default::default()
    };
    let mut s = settings(16, 16, trace);
    s.spp = 16;
    let (film, _) = render(&scene, &accel(&scene), &cam, &[], &s).unwrap();
    let px: Vec<f32> = (0..16 * 16)
        .map(|i| film.pixel(i % 16, i / 16).color[0])
        .collect();
    (px.iter().sum::<f32>() / px.len() as f32, want)
}

/// A crop rendered alone is the full render's pixels bit for bit with environment lighting
/// (the directions drawn depend on the pixel, not on the window or the threads).
#[test]
fn crops_lit_by_the_environment_are_the_full_frames_pixels() {
    let env = map(128, 64, |d| {
        Vec3::new(0.2, 0.4, 1.0) * (d.y + 1.0) + Vec3::splat(if d.x > 0.9 { 30.0 } else { 0.0 })
    });
    let mut floor = common::floor(-1.0, 3.0);
    floor.primitives[0].material = Some(0);
    let scene = scene_with(
        vec![sphere(24, 48), floor],
        gltf_material(Vec3::new(0.8, 0.5, 0.3), 0.5, 0.4, 1.0),
        env,
    );
    let a = accel(&scene);
    let mut s = settings(48, 36, TraceSettings::default());
    s.spp = 3;
    let (full, _) = render(&scene, &a, &camera(), &[], &s).unwrap();
    let window = raytree::film::Window::parse("5,3,31,29").unwrap();
    s.crop = Some(window);
    s.threads = 1;
    let (crop, _) = render(&scene, &a, &camera(), &[], &s).unwrap();
    let mut lit = 0;
    for y in 3..29 {
        for x in 5..31 {
            let (f, c) = (full.pixel(x, y), crop.pixel(x - 5, y - 3));
            assert_eq!(f.color, c.color, "pixel {x},{y}");
            lit += usize::from(f.color[0] > 0.0);
        }
    }
    assert!(lit > 100);
}

/// An MTL (Phong) surface is lit by the map too: a white diffuse quad (illum 1) under a uniform
/// sky of radiance 0.5 shows kd·0.5 (each direction one light of the seed's formula).
#[test]
fn a_phong_surface_is_lit_by_the_map() {
    let mut floor = common::floor(0.0, 1.0);
    floor.primitives[0].material = Some(0);
    let mtl = common::mtl(1, 1.0, Vec3::splat(0.8), 0.0, 1.0);
    let scene = scene_with(vec![floor], mtl, map(64, 32, |_| Vec3::splat(0.5)));
    let cam = top_down_camera();
    let trace = TraceSettings {
        environment_lights: 16,
        ..Default::default()
    };
    let mut s = settings(8, 8, trace);
    s.spp = 16;
    let (film, _) = render(&scene, &accel(&scene), &cam, &[], &s).unwrap();
    let c = film.pixel(4, 4).color;
    // Only the upper hemisphere lights it; the ambient term is off.
    assert!((c[0] - 0.4).abs() < 0.4 * 0.03, "{c:?}");
    let _ = Vec4::ZERO;
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", common::stderr(out));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Through the binary: a file with its own lights keeps them beside the environment, drops them
/// with --no-file-lights (the environment alone then lights it: no default rig), and the plan
/// lists the lobes and the environment's directions; `explain` shows the sky's term and each
/// light's D, Vis, F; `--environment-lights 0` and `--shading phong` turn each off.
#[test]
fn the_command_line_lights_a_file_by_its_lights_and_the_environment() {
    let lamp = common::scene_path("gltf/LightsPunctualLamp/glTF/LightsPunctualLamp.gltf");
    let env = common::scene_path("environments/studio_small_03_1k/studio_small_03_1k.hdr");
    let (lamp, env) = (lamp.to_str().unwrap(), env.to_str().unwrap());
    let explain = |extra: &[&str]| {
        let mut args = vec![
            "explain",
            lamp,
            "--environment",
            env,
            "--width",
            "64",
            "--height",
            "64",
            "--pixel",
            "32,50",
            "--json",
        ];
        args.extend_from_slice(extra);
        json_of(&common::raytree(&args))
    };
    let with_lights = explain(&[]);
    let nodes = with_lights["nodes"].as_array().unwrap();
    let root = &nodes[0];
    assert_eq!(root["terminal"], "surface", "{root}");
    assert!(root["sky"]["samples"].as_u64().unwrap() == 8, "{root}");
    assert!(root["lobes"].is_object());
    let lights = root["lights"].as_array().unwrap();
    assert_eq!(lights.len(), 5, "the lamp's five point lights");
    assert!(lights.iter().any(|l| l["brdf"].is_object()), "{lights:?}");
    // The lamp's bulb and shade emit: they light the node too.
    assert_eq!(root["emitters"]["samples"], 2, "{root}");

    // Candela in scene-linear units: 683 cd are one unit (`--light-units standard`, the
    // default, as Blender imports them), or the intensity as it is (`unitless`).
    let unitless = explain(&["--light-units", "unitless"]);
    let raw = unitless["nodes"][0]["lights"].as_array().unwrap();
    let mut compared = 0;
    for (l, r) in lights.iter().zip(raw) {
        for axis in 0..3 {
            let (a, b) = (
                l["contribution"][axis].as_f64().unwrap(),
                r["contribution"][axis].as_f64().unwrap(),
            );
            if b > 0.0 {
                assert!((a * 683.0 / b - 1.0).abs() < 1e-4, "{a} vs {b}");
                compared += 1;
            }
        }
    }
    assert!(compared > 0, "{lights:?}");

    let alone = explain(&["--no-file-lights"]);
    let root = &alone["nodes"][0];
    assert_eq!(
        root["lights"].as_array().unwrap().len(),
        0,
        "no rig: {root}"
    );
    assert!(root["sky"].is_object());

    let unlit_by_sky = explain(&["--no-file-lights", "--environment-lights", "0"]);
    let root = &unlit_by_sky["nodes"][0];
    assert!(root["sky"].is_null(), "{root}");
    assert_eq!(
        root["lights"].as_array().unwrap().len(),
        2,
        "the default rig: {root}"
    );

    let phong = explain(&["--shading", "phong"]);
    let root = &phong["nodes"][0];
    assert!(root["lobes"].is_null(), "{root}");
    assert!(root["lights"][0]["brdf"].is_null());

    let info = json_of(&common::raytree(&[
        "info",
        lamp,
        "--environment",
        env,
        "--json",
    ]));
    let lobes: Vec<&str> = info["plan"]["lobes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        lobes.contains(&"ggx") && lobes.contains(&"lambert"),
        "{lobes:?}"
    );
    assert_eq!(info["plan"]["environment_lights"], 8);
    assert_eq!(info["plan"]["emitter_samples"], 2);
    assert!(info["plan"]["emitter_triangles"].as_u64().unwrap() > 100);
}

/// An orthographic view straight down at a white metal plane (roughness 0.3, tangents along
/// +X) lit by a point light above its centre, stretched by `KHR_materials_anisotropy`
/// (strength 0.6, `anisotropyRotation` r): returns each pixel's red value and the world point
/// (x, z) it sees.
fn anisotropic_highlight(rotation: f32, size: u32) -> Vec<(f32, Vec2)> {
    let mut m = gltf_material(Vec3::ONE, 1.0, 0.3, 1.0);
    if let Some(p) = m.pbr.as_mut() {
        p.anisotropy = Some(raytree::scene::material::Anisotropy {
            strength: 0.6,
            rotation,
            texture: None,
        });
    }
    let mut plane = common::floor(0.0, 2.0);
    plane.primitives[0].material = Some(0);
    plane.primitives[0].normals = vec![Vec3::Y; 4];
    plane.primitives[0].uvs = vec![Vec2::ZERO; 4];
    plane.primitives[0].tangents = vec![Vec4::new(1.0, 0.0, 0.0, 1.0); 4];
    let mut scene = scene_with(vec![plane], m, map(4, 2, |_| Vec3::ZERO));
    scene.environment = None;
    let light = common::point_light(
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::ONE,
        raytree::render::Attenuation::NONE,
    );
    let cam = RenderCamera::look_at(
        Vec3::new(0.0, 5.0, 0.0),
        Vec3::ZERO,
        Vec3::NEG_Z,
        CameraProjection::Orthographic { half_height: 1.5 },
    )
    .unwrap();
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        max_depth: 0,
        ..Default::default()
    };
    let s = settings(size, size, trace);
    let (film, _) = render(&scene, &accel(&scene), &cam, &[light], &s).unwrap();
    (0..size * size)
        .map(|i| {
            let (x, y) = (i % size, i / size);
            let ray = cam.ray(x as f32 + 0.5, y as f32 + 0.5, size, size);
            let p = ray.origin + ray.dir * (-ray.origin.y / ray.dir.y);
            (film.pixel(x, y).color[0], Vec2::new(p.x, p.z))
        })
        .collect()
}

/// f·(N·L) of the extension's anisotropic GGX for a white metal (F = 1) seen straight down
/// (V = N = +Y) at world point (x, z) lit from (0, 1, 0), T = (cos r, 0, −sin r): the
/// specification's D and Vis written out here, independently of the renderer's lobe.
fn anisotropic_reference(p: Vec2, rotation: f32) -> f32 {
    let (alpha, s) = (0.3f32 * 0.3, 0.6f32);
    let (at, ab) = (alpha + (1.0 - alpha) * s * s, alpha);
    let n = Vec3::Y;
    let t = Vec3::new(rotation.cos(), 0.0, -rotation.sin());
    let b = n.cross(t);
    let v = n;
    let l = (Vec3::new(0.0, 1.0, 0.0) - Vec3::new(p.x, 0.0, p.y)).normalize();
    let h = (l + v).normalize();
    let d = {
        let q = (t.dot(h) / at).powi(2) + (b.dot(h) / ab).powi(2) + n.dot(h).powi(2);
        1.0 / (std::f32::consts::PI * at * ab * q * q)
    };
    let lam = |w: Vec3| (Vec3::new(at * t.dot(w), ab * b.dot(w), n.dot(w))).length();
    let vis = 0.5 / (n.dot(l) * lam(v) + n.dot(v) * lam(l));
    d * vis * n.dot(l)
}

/// `KHR_materials_anisotropy`: the highlight of a point light on a flat metal is stretched along
/// the tangent turned by `anisotropyRotation` — its principal axis (intensity-weighted second
/// moments of the world points it covers) lies along the rotated tangent within 2°, it is
/// over twice as long as it is wide — and its profile matches the specification's formula
/// evaluated in this test (ratios to the centre, which cancel the energy compensation).
#[test]
fn the_anisotropic_highlight_stretches_along_the_rotated_tangent() {
    let size = 160;
    for degrees in [0.0f32, 30.0, -50.0] {
        let r = degrees.to_radians();
        let px = anisotropic_highlight(r, size);
        let peak = px.iter().map(|(v, _)| *v).fold(0.0, f32::max);
        assert!(peak > 0.1, "{degrees}°: no highlight ({peak})");
        // Second moments of the highlight (the pixels over a tenth of its peak).
        let (mut w, mut mxx, mut mzz, mut mxz) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (v, p) in &px {
            if *v > 0.1 * peak {
                let v = f64::from(*v);
                w += v;
                mxx += v * f64::from(p.x * p.x);
                mzz += v * f64::from(p.y * p.y);
                mxz += v * f64::from(p.x * p.y);
            }
        }
        let (mxx, mzz, mxz) = (mxx / w, mzz / w, mxz / w);
        let axis = 0.5 * (2.0 * mxz).atan2(mxx - mzz);
        // T = (cos r, 0, −sin r): its angle in the (x, z) plane is −r.
        let off = ((axis + f64::from(r)).to_degrees() + 90.0).rem_euclid(180.0) - 90.0;
        assert!(
            off.abs() < 2.0,
            "{degrees}°: axis {:.2}°",
            axis.to_degrees()
        );
        let mean = 0.5 * (mxx + mzz);
        let spread = (0.25 * (mxx - mzz).powi(2) + mxz * mxz).sqrt();
        let ratio = ((mean + spread) / (mean - spread)).sqrt();
        assert!(ratio > 2.0, "{degrees}°: length/width {ratio:.2}");
        // The profile along T and along B against the formula, relative to the centre.
        let centre = px
            .iter()
            .min_by(|a, b| a.1.length().total_cmp(&b.1.length()))
            .unwrap();
        let (t, b) = (Vec2::new(r.cos(), -r.sin()), Vec2::new(r.sin(), r.cos()));
        for (dir, reach) in [(t, 0.5f32), (b, 0.12)] {
            for k in [0.5f32, 1.0] {
                let at = dir * reach * k;
                let (v, p) = px
                    .iter()
                    .min_by(|a, b| (a.1 - at).length().total_cmp(&(b.1 - at).length()))
                    .unwrap();
                let want = anisotropic_reference(*p, r) / anisotropic_reference(centre.1, r);
                let got = v / centre.0;
                assert!(
                    (got - want).abs() < 0.03 * want.max(0.1),
                    "{degrees}° at {p}: {got:.4} of the centre, the formula {want:.4}"
                );
            }
        }
    }
}

/// Every combination of sheen, clear coat, thin film and anisotropy over a white base, metal
/// and dielectric, in the white furnace: no sphere gains energy (mean ≤ 1.01, every pixel
/// ≤ 1.03).
#[test]
fn no_combination_of_layers_on_a_white_base_gains_energy() {
    use raytree::scene::material::{Anisotropy, Clearcoat, Iridescence, Sheen};
    for metallic in [0.0f32, 1.0] {
        for layers in 0u32..16 {
            let mut m = gltf_material(Vec3::ONE, metallic, 0.4, 1.0);
            if let Some(p) = m.pbr.as_mut() {
                if layers & 1 != 0 {
                    p.sheen = Some(Sheen {
                        color: Vec3::ONE,
                        color_texture: None,
                        roughness: 0.5,
                        roughness_texture: None,
                    });
                }
                if layers & 2 != 0 {
                    p.clearcoat = Some(Clearcoat {
                        factor: 1.0,
                        texture: None,
                        roughness: 0.2,
                        roughness_texture: None,
                        normal_texture: None,
                        normal_scale: 1.0,
                    });
                }
                if layers & 4 != 0 {
                    p.iridescence = Some(Iridescence {
                        factor: 1.0,
                        texture: None,
                        ior: 1.3,
                        thickness_min: 100.0,
                        thickness_max: 400.0,
                        thickness_texture: None,
                    });
                }
                if layers & 8 != 0 {
                    p.anisotropy = Some(Anisotropy {
                        strength: 0.8,
                        rotation: 0.5,
                        texture: None,
                    });
                }
            }
            let px = furnace(m, 16, 256, 8);
            let mean = mean(&px).max_element();
            let top = px.iter().map(|c| c.max_element()).fold(0.0f32, f32::max);
            assert!(
                mean <= 1.01 && top <= 1.03,
                "metallic {metallic}, layers {layers:04b} (anisotropy, film, coat, sheen): \
                 mean {mean}, brightest {top}"
            );
        }
    }
}

/// A white Lambert floor under a clear glTF glass sheet (transmission 1, thin, smooth), lit
/// by a uniform white sky above the horizon, seen from above through the sheet: by default
/// (`--shadows auto`) the sky's shadow rays pass the glass (its kt, 1) and the floor shows
/// the sky through it (about 1: the sheet's reflection of the sky plus what it transmits);
/// `--shadows opaque` blocks them (the floor is dark), and so does the seed's Phong shading
/// of the same material (`--shading phong` keeps the notes' opaque shadows under `auto`).
#[test]
fn the_skys_shadow_rays_pass_gltf_glass_by_default() {
    let glass = Material {
        name: "glass".into(),
        pbr: Some(PbrMaterial {
            base_color: Vec4::ONE,
            metallic: 0.0,
            roughness: 0.0,
            transmission: 1.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut floor = common::floor(0.0, 4.0);
    floor.primitives[0].material = Some(0);
    floor.primitives[0].uvs = vec![Vec2::ZERO; 4];
    let mut sheet = common::floor(0.5, 4.0);
    sheet.primitives[0].material = Some(1);
    sheet.primitives[0].uvs = vec![Vec2::ZERO; 4];
    let mut scene = Scene {
        meshes: vec![floor, sheet],
        instances: (0..2)
            .map(|i| Instance::new(i, Mat4::IDENTITY, String::new()))
            .collect(),
        materials: vec![gltf_material(Vec3::ONE, 0.0, 1.0, 0.0), glass],
        environment: Some(map(
            64,
            32,
            |d| {
                if d.y > 0.0 {
                    Vec3::ONE
                } else {
                    Vec3::ZERO
                }
            },
        )),
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut scene, std::path::Path::new("test")).unwrap();
    let floor_seen = |shadows: ShadowMode, shading: raytree::render::Shading| {
        let trace = TraceSettings {
            environment_lights: 16,
            shadows,
            shading,
            ..Default::default()
        };
        let mut s = settings(8, 8, trace);
        s.spp = 4;
        let (film, _) = render(&scene, &accel(&scene), &top_down_camera(), &[], &s).unwrap();
        (0..64)
            .map(|i| film.pixel(i % 8, i / 8).color[0])
            .sum::<f32>()
            / 64.0
    };
    let gltf = raytree::render::Shading::Gltf;
    let auto = floor_seen(ShadowMode::Auto, gltf);
    let transmit = floor_seen(ShadowMode::Transmit, gltf);
    let opaque = floor_seen(ShadowMode::Opaque, gltf);
    let phong = floor_seen(ShadowMode::Auto, raytree::render::Shading::Phong);
    assert_eq!(auto, transmit, "auto is transmit for glTF glass");
    assert!(auto > 0.85 && auto < 1.05, "through the glass: {auto}");
    assert!(opaque < 0.2, "opaque shadows: {opaque}");
    assert!(phong < 0.2, "Phong glass under auto: {phong}");
}

/// Total internal reflection inside tinted glTF glass reflects the share that could not leave
/// untinted: nothing crossed the surface, so the base colour (which tints transmitted light)
/// takes nothing from it. A ray enters a glass cube's top face at 80° from its normal, bends to
/// 41.8° and meets the side face at 48° from its normal, past the critical angle (41.8°).
#[test]
fn total_internal_reflection_in_tinted_glass_is_not_tinted() {
    let glass = Material {
        name: "tinted glass".into(),
        pbr: Some(PbrMaterial {
            base_color: Vec4::new(1.0, 0.5, 0.25, 1.0),
            metallic: 0.0,
            roughness: 0.0,
            transmission: 1.0,
            ior: 1.5,
            thickness: 1.0,
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut cube = common::cuboid(Vec3::splat(-1.0), Vec3::splat(1.0));
    cube.primitives[0].material = Some(0);
    let n = cube.primitives[0].positions.len();
    cube.primitives[0].uvs = vec![Vec2::ZERO; n];
    let mut scene = Scene {
        meshes: vec![cube],
        instances: vec![Instance::new(0, Mat4::IDENTITY, String::new())],
        materials: vec![glass],
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut scene, std::path::Path::new("test")).unwrap();
    let camera = RenderCamera::look_at(
        Vec3::new(-3.0, 1.0 + 3.0 * 10f32.to_radians().tan(), 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::Y,
        CameraProjection::Perspective { tan_half_fov: 0.05 },
    )
    .unwrap();
    let s = settings(9, 9, TraceSettings::default());
    let (nodes, _, _) =
        raytree::render::explain(&scene, &accel(&scene), &camera, &[], &s, 4, 4).unwrap();
    let inside = nodes
        .iter()
        .find(|n| n.kind == raytree::render::whitted::RayKind::Refraction && n.depth == 1)
        .expect("the refracted ray");
    let tir = nodes
        .iter()
        .filter(|n| {
            n.parent == Some(inside.id) && n.kind == raytree::render::whitted::RayKind::Reflection
        })
        .max_by(|a, b| a.edge_coefficient.x.total_cmp(&b.edge_coefficient.x))
        .expect("the totally reflected ray");
    let k = tir.edge_coefficient;
    assert!(k.x > 0.5, "{k}");
    assert!(
        (k.x - k.y).abs() < 1e-6 && (k.x - k.z).abs() < 1e-6,
        "tinted: {k}"
    );
}

/// A ray down −Z from `origin`.
fn down(origin: Vec3) -> raytree::accel::Ray {
    raytree::accel::Ray {
        origin,
        dir: Vec3::NEG_Z,
        tmin: 0.0,
        tmax: f32::INFINITY,
    }
}

/// `mesh` (a unit sphere) scaled to `radius` by its instance, white.
fn sphere_of_radius(mesh: Mesh, radius: f32) -> Scene {
    let mut scene = scene_with(
        vec![mesh],
        gltf_material(Vec3::ONE, 0.0, 1.0, 0.0),
        map(8, 4, |_| Vec3::ONE),
    );
    scene.instances[0].transform = Mat4::from_scale(Vec3::splat(radius));
    scene
}

/// A flat quad at z = 0 facing +Z and a hit on it from above.
fn flat_quad_hit() -> (Scene, raytree::accel::Hit) {
    use raytree::accel::Accelerator;
    let flat = common::scene_of(
        vec![common::quad(
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        )],
        &[(0, Mat4::IDENTITY)],
    );
    let hit = accel(&flat)
        .intersect(&down(Vec3::new(0.1, 0.2, 3.0)))
        .expect("the ray hits the quad");
    (flat, hit)
}

/// The shading normals' curvature across a hit triangle: 1/r on a sphere of radius r seen
/// from outside (the instance's scale included), −1/r from inside, 0 on a flat quad.
#[test]
fn curvature_is_one_over_the_radius_and_signed_by_the_side() {
    use raytree::accel::Accelerator;
    use raytree::render::surface::PreparedScene;
    for radius in [1.0f32, 2.5] {
        let scene = sphere_of_radius(sphere(48, 96), radius);
        let bvh = accel(&scene);
        let prepared = PreparedScene::new(&scene);
        let hit = bvh
            .intersect(&down(Vec3::new(0.3, 0.2, 10.0)))
            .expect("the ray hits the sphere");
        let outside = prepared.curvature(&hit, Vec3::Z);
        assert!(
            (outside * radius - 1.0).abs() < 0.02,
            "r {radius}: {outside}"
        );
        let inside = prepared.curvature(&hit, Vec3::NEG_Z);
        assert!((inside * radius + 1.0).abs() < 0.02, "r {radius}: {inside}");
    }
    let (flat, hit) = flat_quad_hit();
    assert_eq!(PreparedScene::new(&flat).curvature(&hit, Vec3::Z), 0.0);
}

/// A mirror sphere's pixels reflect far more of the sky than a texel: with the ray cones, a
/// pixel at one sample shows the sky's average over what it reflects. The map is 1-texel
/// stripes of 0 and 2 (mean 1), so a point sample reads anything from 0 to 2; each pixel
/// inside the sphere is within 10 % of 1, as Cycles' many samples per pixel would give.
#[test]
fn a_mirror_sphere_reflects_the_sky_averaged_over_each_pixels_footprint() {
    let (w, h) = (1024u32, 512u32);
    let mut env = map(w, h, |_| Vec3::ZERO);
    for (i, t) in env.texels.iter_mut().enumerate() {
        *t = Vec3::splat(if i % 2 == 0 { 0.0 } else { 2.0 });
    }
    let scene = scene_with(
        vec![sphere(64, 128)],
        gltf_material(Vec3::ONE, 1.0, 0.0, 1.0),
        env,
    );
    let size = 40;
    let s = settings(size, size, TraceSettings::default());
    let (film, _) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
    let px = sphere_pixels(&film, size);
    assert!(px.len() as u32 > size * size / 3, "{} pixels", px.len());
    let worst = px
        .iter()
        .map(|p| {
            (p.max_element() - 1.0)
                .abs()
                .max((p.min_element() - 1.0).abs())
        })
        .fold(0.0f32, f32::max);
    assert!(worst < 0.1, "a pixel is {worst} off the sky's mean");
}

/// A floor seen from afar: each pixel covers about five texels of an emissive texture of
/// 1-texel stripes (sRGB 0 and 255). With the ray cones every pixel at one sample shows the
/// stripes' mean in linear light (the emission is what the camera sees: no noise from any
/// light), as a supersampled pixel would; a point sample would read anything from 0 to 1.
/// Magnified, the lookup is the bilinear one.
#[test]
fn a_distant_textured_floor_reads_its_texture_averaged_over_each_pixels_footprint() {
    use raytree::scene::material::{Texture, TextureRef};
    let n = 512u32;
    let mut rgba8 = Vec::with_capacity((n * n * 4) as usize);
    for _y in 0..n {
        for x in 0..n {
            let v = if x % 2 == 0 { 0 } else { 255 };
            rgba8.extend_from_slice(&[v, v, v, 255]);
        }
    }
    let floor = Mesh {
        name: "floor".into(),
        primitives: vec![Primitive {
            positions: vec![
                Vec3::new(-1.0, 0.0, -1.0),
                Vec3::new(-1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, -1.0),
            ],
            uvs: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(0.0, 1.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]].into(),
            material: Some(0),
            ..Default::default()
        }],
    };
    let material = Material {
        name: "stripes".into(),
        pbr: Some(PbrMaterial {
            base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
            emissive: Vec3::ONE,
            emissive_texture: Some(TextureRef::new(0)),
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut scene = Scene {
        meshes: vec![floor],
        instances: vec![Instance::new(0, Mat4::IDENTITY, String::new())],
        materials: vec![material],
        textures: vec![Texture {
            name: "stripes".into(),
            width: n,
            height: n,
            rgba8,
        }],
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut scene, std::path::Path::new("test")).unwrap();
    let accel = accel(&scene);
    let floor_pixels = |size: u32, tan_half_fov: f32| -> Vec<f32> {
        let camera = RenderCamera::look_at(
            Vec3::new(0.0, 3.0, 0.01),
            Vec3::ZERO,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov },
        )
        .unwrap();
        let s = settings(size, size, TraceSettings::default());
        let (film, _) = render(&scene, &accel, &camera, &[], &s).unwrap();
        (0..size * size)
            .map(|i| film.pixel(i % size, i / size))
            .filter(|p| p.object_id == 1)
            .map(|p| p.color[0])
            .collect()
    };
    // 0.6 units across 32 pixels: 4.8 texels a pixel.
    let far = floor_pixels(32, 0.1);
    assert_eq!(far.len(), 32 * 32);
    let mean = raytree::render::texture::decode_srgb8(188);
    let worst = far.iter().map(|v| (v - mean).abs()).fold(0.0f32, f32::max);
    assert!(
        worst < 0.05 * mean,
        "a pixel is {worst} off the stripes' mean {mean}"
    );
    // 0.006 units across 64 pixels: a texel spans ~10 pixels, so the stripes show.
    let near = floor_pixels(64, 0.001);
    let (lo, hi) = near
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    assert!(lo < 0.05 && hi > 0.95, "magnified stripes span {lo}..{hi}");
}

/// A thin-walled glass sheet (transmission 1, no volume, no specular) in front of a small
/// bright disc of sky: smooth, it shows the disc sharp (nothing a few disc radii off it); rough,
/// it blurs the disc (the specification's thin-walled BTDF: the specular lobe mirrored through
/// the sheet), so those pixels see its light and the disc's centre dims.
#[test]
fn a_rough_thin_glass_sheet_blurs_what_lies_behind_it() {
    let disc = |d: Vec3| {
        if d.dot(Vec3::NEG_Z) > 3f32.to_radians().cos() {
            Vec3::splat(100.0)
        } else {
            Vec3::ZERO
        }
    };
    let sheet = Mesh {
        name: "sheet".into(),
        primitives: vec![Primitive {
            positions: vec![
                Vec3::new(-2.0, -2.0, 0.0),
                Vec3::new(2.0, -2.0, 0.0),
                Vec3::new(2.0, 2.0, 0.0),
                Vec3::new(-2.0, 2.0, 0.0),
            ],
            normals: vec![Vec3::Z; 4],
            triangles: vec![[0, 1, 2], [0, 2, 3]].into(),
            material: Some(0),
            ..Default::default()
        }],
    };
    let size = 40u32;
    let render_with = |roughness: f32| {
        let mut m = gltf_material(Vec3::ONE, 0.0, roughness, 0.0);
        if let Some(p) = m.pbr.as_mut() {
            p.transmission = 1.0;
            p.double_sided = true;
        }
        let scene = scene_with(vec![sheet.clone()], m, map(512, 256, disc));
        let mut s = settings(size, size, TraceSettings::default());
        s.spp = 16;
        let (film, _) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
        let at = |x: u32, y: u32| Vec3::from_array(film.pixel(x, y).color).max_element();
        // The centre, and the ring of pixels 6–9° off the disc's centre (it is 3° wide;
        // a pixel is 0.75°).
        let centre = at(size / 2, size / 2);
        let mut ring = 0.0;
        let mut count = 0;
        for y in 0..size {
            for x in 0..size {
                let r = ((x as f32 + 0.5 - size as f32 / 2.0).powi(2)
                    + (y as f32 + 0.5 - size as f32 / 2.0).powi(2))
                .sqrt();
                if (8.0..12.0).contains(&r) {
                    ring += at(x, y);
                    count += 1;
                }
            }
        }
        (centre, ring / count as f32)
    };
    let (sharp_centre, sharp_ring) = render_with(0.0);
    let (rough_centre, rough_ring) = render_with(0.6);
    assert!(
        sharp_centre > 50.0,
        "the disc through smooth glass: {sharp_centre}"
    );
    assert!(
        sharp_ring < 1e-3,
        "smooth glass shows nothing beside the disc: {sharp_ring}"
    );
    assert!(
        rough_ring > 0.1,
        "rough glass spreads the disc's light: {rough_ring}"
    );
    assert!(
        rough_centre < 0.5 * sharp_centre,
        "rough glass dims the disc's centre: {rough_centre} of {sharp_centre}"
    );
}

/// A bright spot of the map seen through a rough thin glass sheet: the sheet's refraction
/// child and the map's directions share the thin-walled lobe by the power heuristic, so the
/// mean is what the child alone converges to and the noise (the child hitting or missing
/// the spot) is about halved (the rest: the facets that mirror past the horizon go straight
/// through, a direction only the child takes).
#[test]
fn a_bright_spot_of_the_map_glows_through_rough_thin_glass_without_fireflies() {
    let mut m = gltf_material(Vec3::new(1.0, 0.8, 0.5), 0.0, 0.5, 0.0);
    if let Some(p) = m.pbr.as_mut() {
        p.transmission = 1.0;
        p.double_sided = true;
    }
    let mut plane = common::floor(0.0, 1.0);
    plane.primitives[0].material = Some(0);
    plane.primitives[0].uvs = vec![Vec2::ZERO; 4];
    // Black but for a spot of radiance 50 about 23° across straight below the sheet.
    let spot = map(128, 64, |d| {
        Vec3::splat(if d.y < -0.98 { 50.0 } else { 0.0 })
    });
    let scene = scene_with(vec![plane], m, spot);
    let render_with = |directions: u32| {
        let trace = TraceSettings {
            ambient: Vec3::ZERO,
            environment_lights: directions,
            ..Default::default()
        };
        let mut s = settings(24, 24, trace);
        s.spp = 16;
        let (film, _) = render(&scene, &accel(&scene), &top_down_camera(), &[], &s).unwrap();
        let px: Vec<f32> = (0..24 * 24)
            .map(|i| film.pixel(i % 24, i / 24).color[0])
            .collect();
        let mean = px.iter().sum::<f32>() / px.len() as f32;
        let var = px.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / px.len() as f32;
        (mean, var.sqrt() / mean)
    };
    let (child_mean, child_noise) = render_with(0);
    let (mis_mean, mis_noise) = render_with(8);
    eprintln!("child alone: {child_mean} ± {child_noise}; with the map's directions: {mis_mean} ± {mis_noise}");
    assert!(child_mean > 0.1, "the spot glows through: {child_mean}");
    assert!(
        (mis_mean / child_mean - 1.0).abs() < 0.05,
        "{mis_mean} against the child's alone {child_mean}"
    );
    assert!(
        mis_noise < 0.6 * child_noise,
        "spread {mis_noise} against the child's alone {child_noise}"
    );
}

/// A coarse sphere (8 rings × 16 segments) with smooth normals, white Lambert, lit by a sun
/// alone (from about +X, turned off the columns of vertices so the terminator crosses
/// facets): at every pixel the smooth-surface value E·(N·L)/π of its shading normal,
/// also past the shadow terminator, where the sun is above the shading normal but below the
/// flat triangle (there the shadow rays start from the hit lifted onto the smooth surface;
/// they used to be dropped, a faceted black band along the terminator). Nothing gains: no
/// pixel above its smooth value by more than 1 %; nothing is lost where N·L ≥ 0.05 (the
/// last sliver before the terminator may still be shadowed by the neighbouring facets).
#[test]
fn a_coarse_smooth_sphere_falls_off_smoothly_across_the_shadow_terminator() {
    let mut scene = scene_with(
        vec![sphere(8, 16)],
        gltf_material(Vec3::ONE, 0.0, 1.0, 0.0),
        map(4, 2, |_| Vec3::ZERO),
    );
    scene.environment = None;
    let e = 3.0;
    let to_sun = Vec3::new(1.0, 0.3, 0.2).normalize();
    let sun = raytree::render::RenderLight {
        name: "sun".into(),
        source: raytree::render::lights::LightSource::CommandLine,
        position: None,
        direction: -to_sun,
        intensity: Vec3::splat(e),
        attenuation: raytree::render::Attenuation::NONE,
        range: None,
        cone: None,
    };
    let trace = TraceSettings {
        ambient: Vec3::ZERO,
        ..Default::default()
    };
    let size = 96;
    let (film, _) = render(
        &scene,
        &accel(&scene),
        &camera(),
        &[sun],
        &settings(size, size, trace),
    )
    .unwrap();
    let (mut past, mut worst_low, mut worst_high) = (0, f32::MAX, 0.0f32);
    for (color, n) in common::whole_object_pixels(&film, size) {
        let n_dot_l = n.dot(to_sun);
        let want = e * n_dot_l.max(0.0) / std::f32::consts::PI;
        let got = color.x;
        worst_high = worst_high.max(got - want * 1.01);
        if n_dot_l >= 0.05 {
            worst_low = worst_low.min(got / want);
        }
        // Near the terminator (N·L below the smallest facet's tilt).
        past += usize::from(n_dot_l > 0.0 && n_dot_l < 0.2);
    }
    assert!(past > 50, "{past} pixels near the terminator");
    assert!(
        worst_high <= 0.0,
        "a pixel above its smooth value by {worst_high}"
    );
    assert!(
        worst_low >= 0.97,
        "a pixel at {worst_low} of its smooth value"
    );
}

/// The same coarse sphere in the white furnace: the sky's directions past the terminator
/// light it too, so it renders one as the finely tessellated sphere does: within 0.3 % on
/// average (0.9998; without the lift 0.994, the directions below its facets lost).
#[test]
fn a_coarse_smooth_sphere_in_a_white_furnace_renders_one() {
    let scene = scene_with(
        vec![sphere(8, 16)],
        gltf_material(Vec3::ONE, 0.0, 1.0, 0.0),
        map(64, 32, |_| Vec3::ONE),
    );
    let trace = TraceSettings {
        environment_lights: 32,
        ..Default::default()
    };
    let mut s = settings(40, 40, trace);
    s.spp = 16;
    let (film, _) = render(&scene, &accel(&scene), &camera(), &[], &s).unwrap();
    let px = sphere_pixels(&film, 40);
    let m = mean(&px);
    assert!((m - Vec3::ONE).abs().max_element() < 0.003, "mean {m}");
}

/// The shadow terminator's lifted point: on a coarse sphere of radius r (the instance's
/// scale included) it lies above the flat triangle (farther from the centre than the hit)
/// and below its corners' tangent planes (which stand off the sphere by at most r·(1/cos β −
/// 1), β the angle of an edge: under 8 % of r for 8 × 16 facets), on the side it is asked
/// for; a flat quad lifts nothing.
#[test]
fn the_terminator_point_lies_between_the_facet_and_the_smooth_surface() {
    use raytree::accel::Accelerator;
    use raytree::render::surface::PreparedScene;
    for radius in [1.0f32, 2.5] {
        let scene = sphere_of_radius(sphere(8, 16), radius);
        let bvh = accel(&scene);
        let prepared = PreparedScene::new(&scene);
        for (x, y) in [(0.1f32, 0.05f32), (0.33, 0.21), (-0.2, 0.4)] {
            let origin = Vec3::new(x * radius, y * radius, 10.0 * radius);
            let hit = bvh
                .intersect(&down(origin))
                .expect("the ray hits the sphere");
            let p = origin + Vec3::NEG_Z * hit.t;
            let lifted = prepared
                .terminator_point(&hit, Vec3::Z)
                .expect("a convex smooth patch lifts");
            let (from, to) = (p.length(), lifted.length());
            assert!(
                to > from && to < radius * 1.08,
                "r {radius} at ({x}, {y}): the hit at {from}, lifted to {to}"
            );
            // Asked for the inside, the patch is concave: nothing to lift.
            assert_eq!(prepared.terminator_point(&hit, Vec3::NEG_Z), None);
        }
    }
    let (flat, hit) = flat_quad_hit();
    assert_eq!(
        PreparedScene::new(&flat).terminator_point(&hit, Vec3::Z),
        None
    );
}

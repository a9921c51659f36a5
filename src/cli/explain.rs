//! `raytree explain`: one pixel's ray tree, node by node.

use std::io::Write;

use glam::Vec3;
use serde::Serialize;

use super::args::ExplainArgs;
use super::frame::frame;
use super::{load_and_build, CliError};
use crate::render::{
    explain_sample, EffectsPlan, NodeRecord, RayCounts, RenderLight, TraceSettings,
};

#[derive(Serialize)]
struct Report<'a> {
    scene: &'a str,
    pixel: [u32; 2],
    width: u32,
    height: u32,
    settings: &'a TraceSettings,
    lights: &'a [RenderLight],
    plan: &'a EffectsPlan,
    rays: &'a RayCounts,
    /// The root's total: the pixel's value at `--spp 1`.
    pixel_value: Vec3,
    /// Σ node shares; equals `pixel_value` up to rounding.
    sum_of_shares: Vec3,
    nodes: &'a [NodeRecord],
}

pub(super) fn run(a: &ExplainArgs) -> Result<(), CliError> {
    let loaded = load_and_build(&a.frame.scene, a.json)?;
    with_report(a, &loaded, |report| {
        super::print_report(a.json, report, write_text)
    })
}

/// `explain --json`'s report of pixel `a.pixel` of `loaded`, as JSON.
pub(super) fn report_json(
    a: &ExplainArgs,
    loaded: &super::Loaded,
) -> Result<serde_json::Value, CliError> {
    with_report(a, loaded, |report| super::session::as_printed(report))
}

/// Traces the pixel's tree and hands its report to `then`.
fn with_report<T>(
    a: &ExplainArgs,
    loaded: &super::Loaded,
    then: impl FnOnce(&Report<'_>) -> Result<T, CliError>,
) -> Result<T, CliError> {
    let f = &a.frame;
    let fr = frame(f, loaded, false)?;
    let (x, y) = a.pixel;
    let (nodes, rays, plan) = with_accel!(&loaded.accel, |accel| explain_sample(
        &loaded.scene,
        accel,
        &fr.camera,
        &fr.lights,
        &fr.settings,
        (x, y),
        a.sample,
    ))?;
    let pixel_value = nodes.first().map_or(Vec3::ZERO, |n| n.total);
    let sum_of_shares = nodes.iter().map(|n| n.contribution).sum();
    let report = Report {
        scene: &loaded.name,
        pixel: [x, y],
        width: f.width,
        height: f.height,
        settings: &fr.settings.trace,
        lights: &fr.lights,
        plan: &plan,
        rays: &rays,
        pixel_value,
        sum_of_shares,
        nodes: &nodes,
    };
    then(&report)
}

fn v(c: Vec3) -> String {
    format!("({:.5}, {:.5}, {:.5})", c.x, c.y, c.z)
}

fn write_text(out: &mut impl Write, r: &Report<'_>) -> std::io::Result<()> {
    let s = r.settings;
    writeln!(
        out,
        "pixel {},{} of {}×{} — {}",
        r.pixel[0], r.pixel[1], r.width, r.height, r.scene
    )?;
    writeln!(
        out,
        "max depth {}, cutoff {}, fresnel {}, shadows {:?}, Ia {}, background {}, edge f(d) = 1/({} + {} d + {} d²)",
        s.max_depth,
        s.cutoff,
        if s.fresnel { "on" } else { "off" },
        s.shadows,
        v(s.ambient),
        v(s.background),
        s.edge_attenuation.a0,
        s.edge_attenuation.a1,
        s.edge_attenuation.a2
    )?;
    writeln!(
        out,
        "shading {:?} (glTF materials), environment lights {}",
        s.shading,
        if r.plan.environment_lights > 0 {
            format!(
                "{} directions a hit (below the root: that many times the node's share, at least 1)",
                r.plan.environment_lights
            )
        } else {
            "off".to_string()
        }
    )?;
    if r.plan.emitter_samples > 0 {
        writeln!(
            out,
            "emitter lights: {} points a hit on {} emitting triangles (below the root: that many times the node's share, at least 1)",
            r.plan.emitter_samples, r.plan.emitter_triangles
        )?;
    }
    for (i, l) in r.lights.iter().enumerate() {
        let at = match l.position {
            Some(p) => format!("point at {}", v(p)),
            None => format!("directional along {}", v(l.direction)),
        };
        writeln!(
            out,
            "light {i}: '{}' {at}, Il {} ({:?})",
            l.name,
            v(l.intensity),
            l.source
        )?;
    }
    for n in r.nodes {
        let indent = "  ".repeat(n.depth as usize);
        let edge = if n.parent.is_some() {
            // Inside an absorbing volume the edge also loses e^(−σd) (Beer–Lambert).
            let absorbed = if n.medium_transmittance == glam::Vec3::ONE {
                String::new()
            } else {
                format!(" × medium {}", v(n.medium_transmittance))
            };
            format!(
                ", edge k {} × f(d) {:.5}{absorbed}",
                v(n.edge_coefficient),
                n.edge_attenuation
            )
        } else {
            String::new()
        };
        match &n.hit {
            None => writeln!(
                out,
                "{indent}#{} {:?} depth {} → background {}{edge}",
                n.id,
                n.kind,
                n.depth,
                v(n.local)
            )?,
            Some(h) => writeln!(
                out,
                "{indent}#{} {:?} depth {} → {} of mesh '{}' material '{}' at d = {:.6}{} (offset bound {:.2e}){edge}",
                n.id,
                n.kind,
                n.depth,
                n.terminal,
                h.mesh,
                h.material,
                h.distance,
                if h.entering { "" } else { " (from inside)" },
                h.offset,
            )?,
        }
        if n.terminal == "surface" {
            writeln!(out, "{indent}    ambient ka·Ia {}", v(n.ambient))?;
            if n.emission != Vec3::ZERO {
                writeln!(out, "{indent}    emission e {}", v(n.emission))?;
            }
            for t in &n.lights {
                if !t.shadow_ray {
                    writeln!(
                        out,
                        "{indent}    light {}: faces away (N·L {:.5})",
                        t.light, t.n_dot_l
                    )?;
                    continue;
                }
                let terms = match &t.brdf {
                    Some(b) => format!(
                        "glTF BRDF (D {:.5}, Vis {:.5}, F {}): diffuse f·(N·L) {} + specular f·(N·L) {}{}",
                        b.d,
                        b.vis,
                        v(b.f),
                        v(t.diffuse),
                        v(t.specular),
                        if b.sheen == Vec3::ZERO {
                            String::new()
                        } else {
                            format!(" + sheen f·(N·L) {}", v(b.sheen))
                        }
                    ),
                    None => format!("kd(N·L) {} + ks(V·R)^ns {}", v(t.diffuse), v(t.specular)),
                };
                writeln!(
                    out,
                    "{indent}    light {}: N·L {:.5}, d {:.5}, f(d) {:.6}, shadow {} → {terms} → {}",
                    t.light,
                    t.n_dot_l,
                    t.distance,
                    t.attenuation,
                    if t.visibility == Vec3::ONE {
                        "clear".to_string()
                    } else if t.visibility == Vec3::ZERO {
                        "blocked".to_string()
                    } else {
                        format!("transmits {}", v(t.visibility))
                    },
                    v(t.contribution)
                )?;
            }
            if let Some(sky) = &n.sky {
                writeln!(
                    out,
                    "{indent}    environment: {} directions, {} above the surface (shadow rays) → diffuse (and sheen) {} + specular {} → {}",
                    sky.samples,
                    sky.shadow_rays,
                    v(sky.diffuse),
                    v(sky.specular),
                    v(sky.contribution)
                )?;
            }
            if let Some(e) = &n.emitters {
                writeln!(
                    out,
                    "{indent}    emitters: {} points, {} the surface faces (shadow rays) → diffuse (and sheen) {} + specular {} → {}",
                    e.samples,
                    e.shadow_rays,
                    v(e.diffuse),
                    v(e.specular),
                    v(e.contribution)
                )?;
            }
            if let Some(l) = &n.lobes {
                writeln!(
                    out,
                    "{indent}    glTF lobes: base {}, metallic {:.3}, roughness {:.3} (α {:.4}), F0 {}, specular weight {:.3}, transmission {:.3}{}",
                    v(l.base),
                    l.metallic,
                    l.roughness,
                    l.alpha,
                    v(l.f0),
                    l.specular_weight,
                    l.transmission,
                    [
                        (l.coat > 0.0)
                            .then(|| format!(", coat {:.3} roughness {:.3}", l.coat, l.coat_roughness)),
                        (l.specular_normal != Vec3::ZERO).then(|| {
                            format!(
                                ", specular normal {} (the bent normal's mirror direction kept above the surface)",
                                v(l.specular_normal)
                            )
                        }),
                        (l.anisotropy > 0.0).then(|| {
                            format!(
                                ", anisotropy {:.3} (α_t {:.4}, α_b {:.4}, along {})",
                                l.anisotropy,
                                l.alpha_t,
                                l.alpha,
                                v(l.anisotropy_t)
                            )
                        }),
                        (l.sheen_color != Vec3::ZERO).then(|| {
                            format!(", sheen {} roughness {:.3}", v(l.sheen_color), l.sheen_roughness)
                        }),
                        (l.iridescence > 0.0).then(|| {
                            format!(
                                ", thin film {:.3} (index {:.3}, {:.1} nm)",
                                l.iridescence, l.iridescence_ior, l.iridescence_thickness
                            )
                        }),
                        (l.diffuse_transmission > 0.0).then(|| {
                            format!(
                                ", diffuse transmission {:.3} colour {}",
                                l.diffuse_transmission,
                                v(l.diffuse_transmission_color)
                            )
                        }),
                    ]
                    .into_iter()
                    .flatten()
                    .collect::<String>()
                )?;
            }
        }
        if n.emission_weight != 1.0 {
            writeln!(
                out,
                "{indent}    (a lobe-sampled direction: keeps {:.4} of the emission, the parent's points on the emitters the rest)",
                n.emission_weight
            )?;
        }
        if n.miss_weight != 1.0 && n.hit.is_none() {
            writeln!(
                out,
                "{indent}    (a lobe-sampled direction: keeps {:.4} of the map's radiance, the environment's samples the rest)",
                n.miss_weight
            )?;
        }
        writeln!(
            out,
            "{indent}    local {}, total {}, weight {}, share of the pixel {}",
            v(n.local),
            v(n.total),
            v(n.weight),
            v(n.contribution)
        )?;
    }
    writeln!(out, "pixel = root total = {}", v(r.pixel_value))?;
    writeln!(out, "      = Σ shares   = {}", v(r.sum_of_shares))?;
    writeln!(
        out,
        "rays: {} primary, {} reflection, {} refraction, {} shadow",
        r.rays.primary, r.rays.reflection, r.rays.refraction, r.rays.shadow
    )?;
    Ok(())
}

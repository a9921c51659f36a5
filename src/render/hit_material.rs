//! The material at a hit: its coefficients with the textures sampled there (DESIGN §8).
//!
//! glTF: base = baseColorFactor × baseColorTexture (sRGB); metallic = metallicFactor × MR.B,
//! roughness = roughnessFactor × MR.G (linear); transmission = factor × transmissionTexture.R;
//! ao = 1 + strength·(occlusionTexture.R − 1), scaling only the ambient term; emission =
//! emissiveFactor × emissiveTexture × strength; then the mapping of [`map_pbr`], per hit. MTL:
//! `map_Kd` multiplies Kd and Ka. A material without textures costs nothing here: its
//! coefficients were computed once ([`Phong::coefficients`]).

use glam::{Vec3, Vec4};

use super::bsdf::GltfLobes;
use super::phong::{map_pbr, Coefficients, PbrSample, Phong};
use super::surface::SurfaceHit;
use super::texture_mips::Texels;
use crate::scene::material::{TextureRef, TextureTransform};
use crate::scene::Material;

/// The shading normal at hit `s` bent by the material's normal texture (tangent space, RGB =
/// (x, y, z)·½ + ½, x and y times the texture's `scale`), in the frame of the interpolated
/// tangent T, bitangent B = w·(N × T) and normal N of the hit's front side. `None` when the
/// material has no normal texture or the mesh no tangents. The result never faces away from
/// the geometric front side: a bent normal past the surface's horizon is brought back just
/// above it, so it cannot face a light the surface itself does not.
pub fn mapped_normal(textures: &Texels<'_>, s: &SurfaceHit<'_>) -> Option<Vec3> {
    let pbr = s.material.pbr.as_ref()?;
    let r = pbr.normal_texture.as_ref()?;
    bent_normal(textures, s, r, pbr.normal_scale)
}

/// The hit's interpolated tangent frame (T along +u, B = w·(N × T)) about its shading normal,
/// or `None` where the mesh has no tangents.
fn tangent_frame(s: &SurfaceHit<'_>) -> Option<(Vec3, Vec3)> {
    if s.tangent == Vec4::ZERO {
        return None;
    }
    let n = s.shading_normal;
    // Gram–Schmidt: the interpolated tangent made perpendicular to the interpolated normal.
    let t = (s.tangent.truncate() - n * n.dot(s.tangent.truncate())).try_normalize()?;
    Some((t, n.cross(t) * s.tangent.w))
}

/// The tangent frame a texture `r` is looked up in (its `KHR_texture_transform` turns it).
fn texture_frame(s: &SurfaceHit<'_>, r: &TextureRef) -> Option<(Vec3, Vec3)> {
    let (t, b) = tangent_frame(s)?;
    Some(match &r.transform {
        Some(x) => transformed_frame(x, t, b),
        None => (t, b),
    })
}

/// The shading normal of `s` bent by the tangent-space normal texture `r` of scale `scale`.
fn bent_normal(
    textures: &Texels<'_>,
    s: &SurfaceHit<'_>,
    r: &TextureRef,
    scale: f32,
) -> Option<Vec3> {
    let n = s.shading_normal;
    let (t, b) = texture_frame(s, r)?;
    let texel = textures.data(r, s.uv_for(r))?;
    let local = Vec3::new(
        (2.0 * texel.x - 1.0) * scale,
        (2.0 * texel.y - 1.0) * scale,
        2.0 * texel.z - 1.0,
    );
    let mut bent = (t * local.x + b * local.y + n * local.z).try_normalize()?;
    let ng = s.geometric_normal;
    let up = bent.dot(ng);
    if up < HORIZON {
        bent = (bent + ng * (HORIZON - up)).try_normalize()?;
    }
    Some(bent)
}

/// The tangent frame of a normal texture looked up through `KHR_texture_transform` `x`, from
/// the frame (`t` along +u, `b` up the image, i.e. along −v) of the untransformed coordinates
/// the tangents are made for (the file's `TANGENT`s, and MikkTSpace's, which are generated on
/// the untransformed set so that both agree). With uv' = R·S·uv the texture's axes are
/// ∂P/∂u' = t·cos/sᵤ − b·sin/s_v and −∂P/∂v' = t·sin/sᵤ + b·cos/s_v (t and b taken as
/// ∂P/∂u and −∂P/∂v of equal length: the frame is orthonormalised anyway). A degenerate
/// transform (a zero scale) keeps the frame.
fn transformed_frame(x: &TextureTransform, t: Vec3, b: Vec3) -> (Vec3, Vec3) {
    if x.rotation == 0.0 && x.scale.x > 0.0 && x.scale.y > 0.0 {
        return (t, b);
    }
    let (sin, cos) = x.rotation.sin_cos();
    let (su, sv) = (x.scale.x, x.scale.y);
    let tu = (t * (cos / su) - b * (sin / sv)).try_normalize();
    let bv = (t * (sin / su) + b * (cos / sv)).try_normalize();
    match (tu, bv) {
        (Some(tu), Some(bv)) => (tu, bv),
        _ => (t, b),
    }
}

/// The glTF lobes' own frames at hit `s` (`interpolated` its shading normal before the base's
/// normal map bent it), for a material whose [`Phong::layered_frames`] says it needs them:
/// - the coat's normal: its `clearcoatNormalTexture`'s, else the interpolated normal (the
///   base's normal map does not bend the coat), on the side of `ns`;
/// - the anisotropy direction: (1, 0), or the `anisotropyTexture`'s RG·2 − 1, turned by
///   `anisotropyRotation` in the tangent frame, the strength times the texture's B, in the
///   plane of the (bent, facing) shading normal `ns`. A mesh without tangents (no UVs to
///   make them from) takes an arbitrary but fixed frame about the normal.
pub fn layer_frames(
    textures: &Texels<'_>,
    s: &SurfaceHit<'_>,
    interpolated: Vec3,
    ns: Vec3,
    mut lobes: GltfLobes,
) -> GltfLobes {
    let Some(pbr) = s.material.pbr.as_ref() else {
        return lobes;
    };
    let mut unbent = *s;
    unbent.shading_normal = interpolated;
    let s = &unbent;
    let side = |n: Vec3| if n.dot(ns) < 0.0 { -n } else { n };
    if let Some(coat) = pbr.clearcoat.filter(|_| lobes.coat > 0.0) {
        let own = coat
            .normal_texture
            .and_then(|r| bent_normal(textures, s, &r, coat.normal_scale));
        let n = own.unwrap_or(s.shading_normal);
        if own.is_some() || pbr.normal_texture.is_some() {
            lobes.coat_normal = side(n);
        }
    }
    if let Some(a) = pbr.anisotropy.filter(|a| a.strength > 0.0) {
        let (direction, strength, frame) = match &a.texture {
            Some(r) => {
                let texel = textures
                    .data(r, s.uv_for(r))
                    .unwrap_or(Vec4::new(1.0, 0.5, 1.0, 1.0));
                (
                    (2.0 * texel.x - 1.0, 2.0 * texel.y - 1.0),
                    a.strength * texel.z,
                    texture_frame(s, r),
                )
            }
            None => ((1.0, 0.0), a.strength, tangent_frame(s)),
        };
        let (t, b) = frame.unwrap_or_else(|| super::bsdf::ggx::frame(s.shading_normal));
        lobes = match super::bsdf::anisotropy::frame(ns, t, b, direction, a.rotation) {
            Some((t, _)) => lobes.oriented(ns, t, strength),
            None => lobes,
        };
    }
    lobes
}

/// How far above the geometric surface's horizon a bent normal is kept (cosine).
const HORIZON: f32 = 1e-3;

/// The coefficients at hit `s` on the material `s.material` (coefficients `s.phong`).
#[inline]
pub fn coefficients(textures: &Texels<'_>, s: &SurfaceHit<'_>) -> Coefficients {
    if !s.phong.textured && s.color.is_none() {
        return s.phong.coefficients();
    }
    evaluate(textures, s)
}

/// What the surface `s` emits (radiance): emissiveFactor × emissiveStrength × emissiveTexture
/// for a lit glTF material, as [`evaluate`] gives it, without the rest of the material (an
/// emitter's light sample needs only this). Zero for other materials.
#[inline]
pub fn emission(textures: &Texels<'_>, s: &SurfaceHit<'_>) -> Vec3 {
    let (Some(pbr), Some(f)) = (&s.material.pbr, &s.phong.pbr) else {
        return Vec3::ZERO;
    };
    if f.unlit {
        return Vec3::ZERO;
    }
    let t = pbr
        .emissive_texture
        .as_ref()
        .and_then(|r| textures.color(r, s.uv_for(r)))
        .map_or(Vec3::ONE, |c| c.truncate());
    (f.emission * t).max(Vec3::ZERO)
}

/// [`coefficients`] of a textured material (each slot looked up with its own UV set). Out of
/// line: most hits are on materials without textures.
#[inline(never)]
pub fn evaluate(textures: &Texels<'_>, s: &SurfaceHit<'_>) -> Coefficients {
    let (m, p): (&Material, &Phong) = (s.material, s.phong);
    let color = |t: &Option<TextureRef>| {
        t.as_ref()
            .and_then(|r| textures.color(r, s.uv_for(r)))
            .unwrap_or(Vec4::ONE)
    };
    let data = |t: &Option<TextureRef>| {
        t.as_ref()
            .and_then(|r| textures.data(r, s.uv_for(r)))
            .unwrap_or(Vec4::ONE)
    };
    // COLOR_0 multiplies the base colour (glTF), and MTL's Kd and Ka likewise.
    let vertex = s.color.map_or(Vec4::ONE, Vec4::from_array);
    match (&m.pbr, &p.pbr) {
        (Some(pbr), Some(f)) => {
            let base = f.base * color(&pbr.base_color_texture) * vertex;
            let occlusion = pbr.occlusion_texture.as_ref().map_or(1.0, |r| {
                textures
                    .data(r, s.uv_for(r))
                    .map_or(1.0, |o| 1.0 + f.occlusion_strength * (o.x - 1.0))
            });
            let (metallic, roughness, f0, specular_f0) = match &pbr.specular_glossiness {
                // Specular colour sRGB in RGB, glossiness linear in A (`color` decodes RGB
                // only).
                Some(sg) => {
                    let t = color(&sg.texture);
                    let specular = f.f0 * t.truncate();
                    (0.0, 1.0 - sg.glossiness * t.w, specular, specular)
                }
                None => {
                    let mr = data(&pbr.metallic_roughness_texture);
                    // KHR_materials_specular's colour texture tints the dielectric's F0.
                    let tint = color(&pbr.specular_color_texture).truncate();
                    (
                        f.metallic * mr.z,
                        f.roughness * mr.y,
                        f.f0,
                        (f.specular_f0 * tint).min(Vec3::ONE),
                    )
                }
            };
            // …and its A channel scales the specular weight.
            let specular_weight = match &pbr.specular_glossiness {
                Some(_) => f.specular_weight,
                None => f.specular_weight * data(&pbr.specular_texture).w,
            };
            let (clearcoat, clearcoat_roughness) = match &pbr.clearcoat {
                Some(c) => (
                    f.clearcoat * data(&c.texture).x,
                    f.clearcoat_roughness * data(&c.roughness_texture).y,
                ),
                None => (0.0, 0.0),
            };
            let (sheen_color, sheen_roughness) = match &pbr.sheen {
                Some(sh) => (
                    f.sheen_color * color(&sh.color_texture).truncate(),
                    f.sheen_roughness * data(&sh.roughness_texture).w,
                ),
                None => (Vec3::ZERO, 0.0),
            };
            // The film's thickness: mix(min, max, G) with the texture, the maximum without.
            let (iridescence, iridescence_thickness) = match &pbr.iridescence {
                Some(ir) => {
                    let (lo, hi) = f.iridescence_thickness;
                    let thickness = match &ir.thickness_texture {
                        Some(t) => textures
                            .data(t, s.uv_for(t))
                            .map_or(hi, |g| lo + (hi - lo) * g.y),
                        None => hi,
                    };
                    (f.iridescence * data(&ir.texture).x, thickness)
                }
                None => (0.0, 0.0),
            };
            let (diffuse_transmission, diffuse_transmission_color) = match &pbr.diffuse_transmission
            {
                Some(d) => (
                    f.diffuse_transmission * data(&d.texture).w,
                    f.diffuse_transmission_color * color(&d.color_texture).truncate(),
                ),
                None => (0.0, Vec3::ONE),
            };
            map_pbr(
                f,
                &PbrSample {
                    base: base.truncate(),
                    alpha: base.w,
                    metallic,
                    roughness,
                    transmission: f.transmission * data(&pbr.transmission_texture).x,
                    ao: occlusion,
                    emission: f.emission * color(&pbr.emissive_texture).truncate(),
                    f0,
                    clearcoat,
                    clearcoat_roughness,
                    specular_f0,
                    specular_weight,
                    sheen_color,
                    sheen_roughness,
                    iridescence,
                    iridescence_thickness,
                    diffuse_transmission,
                    diffuse_transmission_color,
                },
            )
        }
        _ => {
            // MTL: map_Kd multiplies the diffuse and ambient colours.
            let t: Vec3 = m
                .base_color_texture()
                .and_then(|r| textures.color(&r, s.uv_for(&r)))
                .map_or(Vec3::ONE, |c| c.truncate())
                * vertex.truncate();
            let mut c = p.coefficients();
            c.kd *= t;
            c.ka *= t;
            c
        }
    }
}

//! The material at a hit: its coefficients with the textures sampled there (DESIGN §8).
//!
//! glTF: base = baseColorFactor × baseColorTexture (sRGB); metallic = metallicFactor × MR.B,
//! roughness = roughnessFactor × MR.G (linear); transmission = factor × transmissionTexture.R;
//! ao = 1 + strength·(occlusionTexture.R − 1), scaling only the ambient term; emission =
//! emissiveFactor × emissiveTexture × strength; then the mapping of [`map_pbr`], per hit. MTL:
//! `map_Kd` multiplies Kd and Ka. A material without textures costs nothing here: its
//! coefficients were computed once ([`Phong::coefficients`]).

use glam::{Vec2, Vec3, Vec4};

use super::phong::{map_pbr, Coefficients, PbrSample, Phong};
use super::surface::SurfaceHit;
use super::texture::{lookup, lookup_data};
use crate::scene::material::TextureRef;
use crate::scene::{Material, Texture};

/// The coefficients at hit `s` on the material `s.material` (coefficients `s.phong`).
#[inline]
pub fn coefficients(textures: &[Texture], s: &SurfaceHit<'_>) -> Coefficients {
    let p = s.phong;
    if !p.textured {
        return p.coefficients();
    }
    evaluate(textures, s.material, p, s.uv)
}

/// [`coefficients`] of a textured material at texture coordinates `uv`. Out of line: most
/// hits are on materials without textures.
#[inline(never)]
pub fn evaluate(textures: &[Texture], m: &Material, p: &Phong, uv: Vec2) -> Coefficients {
    let color = |t: &Option<TextureRef>| {
        t.as_ref()
            .and_then(|r| lookup(textures, r, uv))
            .unwrap_or(Vec4::ONE)
    };
    let data = |t: &Option<TextureRef>| {
        t.as_ref()
            .and_then(|r| lookup_data(textures, r, uv))
            .unwrap_or(Vec4::ONE)
    };
    match (&m.pbr, &p.pbr) {
        (Some(pbr), Some(f)) => {
            let base = f.base * color(&pbr.base_color_texture);
            let mr = data(&pbr.metallic_roughness_texture);
            let occlusion = pbr.occlusion_texture.as_ref().map_or(1.0, |r| {
                lookup_data(textures, r, uv)
                    .map_or(1.0, |o| 1.0 + f.occlusion_strength * (o.x - 1.0))
            });
            map_pbr(
                f,
                &PbrSample {
                    base: base.truncate(),
                    alpha: base.w,
                    metallic: f.metallic * mr.z,
                    roughness: f.roughness * mr.y,
                    transmission: f.transmission * data(&pbr.transmission_texture).x,
                    ao: occlusion,
                    emission: f.emission * color(&pbr.emissive_texture).truncate(),
                },
            )
        }
        _ => {
            // MTL: map_Kd multiplies the diffuse and ambient colours.
            let t: Vec3 = m
                .base_color_texture()
                .and_then(|r| lookup(textures, &r, uv))
                .map_or(Vec3::ONE, |c| c.truncate());
            let mut c = p.coefficients();
            c.kd *= t;
            c.ka *= t;
            c
        }
    }
}

//! Texture values at a surface hit, for the integrator: base colour, alpha, emission. Each
//! lookup applies the texture reference's `KHR_texture_transform` and wrap modes
//! ([`super::texture`]); without a texture it is the constant 1.

use glam::Vec3;

use super::surface::SurfaceHit;
use super::texture::{base_alpha, lookup};
use crate::scene::Scene;

/// The base-colour texture's linear RGB at the hit (1 without a texture).
#[inline]
pub fn base_color(scene: &Scene, s: &SurfaceHit<'_>) -> Vec3 {
    s.material
        .base_color_texture()
        .and_then(|t| lookup(&scene.textures, &t, s.uv))
        .map_or(Vec3::ONE, |c| c.truncate())
}

/// The material's alpha at the hit: base-colour alpha × texture alpha.
#[inline]
pub fn alpha(scene: &Scene, s: &SurfaceHit<'_>) -> f32 {
    base_alpha(s.material, &scene.textures, s.uv)
}

/// The emissive texture's linear RGB at the hit (1 without a texture).
#[inline]
pub fn emission_scale(scene: &Scene, s: &SurfaceHit<'_>) -> Vec3 {
    s.material
        .pbr
        .as_ref()
        .and_then(|p| p.emissive_texture.as_ref())
        .and_then(|t| lookup(&scene.textures, t, s.uv))
        .map_or(Vec3::ONE, |c| c.truncate())
}

//! Texture values at a surface hit, for the integrator (base colour, alpha, emission).
//! Without textures every lookup is the constant 1.

use glam::Vec3;

use super::surface::SurfaceHit;
use crate::scene::Scene;

/// The base-colour texture's linear RGB at the hit (1 without a texture).
pub fn base_color(_scene: &Scene, _s: &SurfaceHit<'_>) -> Vec3 {
    Vec3::ONE
}

/// The material's alpha at the hit: base-colour alpha × texture alpha.
pub fn alpha(_scene: &Scene, s: &SurfaceHit<'_>) -> f32 {
    s.material.pbr.as_ref().map_or(1.0, |p| p.base_color.w)
}

/// The emissive texture's linear RGB at the hit (1 without a texture).
pub fn emission_scale(_scene: &Scene, _s: &SurfaceHit<'_>) -> Vec3 {
    Vec3::ONE
}

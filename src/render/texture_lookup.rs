//! The alpha at a surface hit, for alpha-mask cut-outs. The lookup applies the texture
//! reference's `KHR_texture_transform` and wrap modes ([`super::texture`]); the other texture
//! slots are read by [`super::hit_material`].

use super::surface::SurfaceHit;
use super::texture::base_alpha;
use crate::scene::Scene;

/// The material's alpha at the hit: base-colour alpha × texture alpha × vertex-colour alpha.
#[inline]
pub fn alpha(scene: &Scene, s: &SurfaceHit<'_>) -> f32 {
    let uv = s
        .material
        .base_color_texture()
        .map_or(s.uv, |r| s.uv_for(&r));
    let vertex = s.color.map_or(1.0, |c| c[3]);
    base_alpha(s.material, &scene.textures, uv) * vertex
}

//! The clear coat lobe (`KHR_materials_clearcoat`): a second GGX lobe on top of the material,
//! f_coat = clearcoat · F_c · D(α_c) · Vis(α_c), with F_c = F(0.04, 1, V·H) (a dielectric of
//! ior 1.5) and α_c = clearcoatRoughness²; what lies beneath is scaled by 1 − clearcoat·F_c.
//! (The coat shades with the surface's shading normal; its own normal texture is not read.)

use super::ggx::schlick;
use glam::Vec3;

/// F0 of the coat: ((1.5 − 1)/(1.5 + 1))².
pub const F0: f32 = 0.04;

/// F_c(V·H).
#[inline]
pub fn fresnel(v_dot_h: f32) -> f32 {
    schlick(Vec3::splat(F0), 1.0, v_dot_h).x
}

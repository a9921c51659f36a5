//! The diffuse lobe of the glTF BRDF: Lambert, f = c_diff / π (glTF 2.0 specification,
//! Appendix B, `diffuse_brdf`), so a white surface under a uniform sky of radiance L reflects
//! exactly L.

use std::f32::consts::FRAC_1_PI;

use glam::Vec3;

/// f_diffuse = colour / π.
#[inline]
pub fn lambert(color: Vec3) -> Vec3 {
    color * FRAC_1_PI
}

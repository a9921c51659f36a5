//! The clear coat lobe (`KHR_materials_clearcoat`): a second GGX lobe on top of the material,
//! f_coat = clearcoat · F_c · D(α_c) · Vis(α_c), with F_c = F(0.04, 1, V·H) (a dielectric of
//! ior 1.5) and α_c = clearcoatRoughness²; what lies beneath is scaled by 1 − clearcoat·F_c.
//! The coat has a normal of its own: its `clearcoatNormalTexture`'s, or without one the
//! interpolated normal (the base's normal map does not bend the coat); its D, Vis and F_c(N·V)
//! are taken about that normal.

use super::ggx::schlick;
use glam::Vec3;

/// F0 of the coat: ((1.5 − 1)/(1.5 + 1))².
pub const F0: f32 = 0.04;

/// The cosines about the coat's own normal, where it differs from the base's.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CoatCosines {
    pub n_dot_l: f32,
    pub n_dot_v: f32,
    pub n_dot_h: f32,
}

impl CoatCosines {
    /// The cosines of unit `v` and `l` and their half vector about the coat's normal `n`.
    #[inline]
    pub fn of(n: Vec3, v: Vec3, l: Vec3) -> CoatCosines {
        let h = (l + v).normalize_or(n);
        CoatCosines {
            n_dot_l: n.dot(l),
            n_dot_v: n.dot(v).max(1e-4),
            n_dot_h: n.dot(h).clamp(0.0, 1.0),
        }
    }
}

/// F_c(V·H).
#[inline]
pub fn fresnel(v_dot_h: f32) -> f32 {
    schlick(Vec3::splat(F0), 1.0, v_dot_h).x
}

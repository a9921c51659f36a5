//! From a file's material to the coefficients of the course notes' model: ka, kd, ks, ns for
//! the local intensity, kr and kt for the reflection and refraction children, η, emission.
//!
//! MTL (OBJ) maps almost verbatim, the `illum` model deciding what is on:
//!
//! | illum | local terms | kr | kt |
//! |---|---|---|---|
//! | 0 | colour only: I = Kd (no lights, no ambient) | 0 | 0 |
//! | 1 | ka Ia + diffuse (no specular) | 0 | 0 |
//! | 2, 10, none | full Phong | 0 | 0 |
//! | 3, 8 | full Phong | Ks | 0 |
//! | 5 | full Phong | Ks (Fresnel with `--fresnel`) | 0 |
//! | 4, 9 | full Phong | Ks | transmission, straight through (thin glass) |
//! | 6, 7 | full Phong | Ks (7: Fresnel with `--fresnel`) | transmission, refracted with η = Ni |
//!
//! where transmission = Tf when Tf is given and non-zero, else 1 − d (d from `d`, or `1 − Tr`).
//! Other illum models with d < 1 transmit 1 − d straight through (dissolve).
//!
//! glTF metallic-roughness maps as:
//! kd = base·(1−metallic)·(1−transmission); F0 = ((η−1)/(η+1))²·specularFactor·specularColor;
//! ks = mix(F0, base, metallic); ns = 2/α² − 2 with α = roughness² (clamped to 1–10⁴);
//! kr = ks·(1−roughness)²; kt = base·transmission·(1−metallic), refracted with η = ior when the
//! material has a volume (`thicknessFactor` > 0), straight through when thin-walled;
//! `BLEND` adds 1 − alpha straight through and scales the surface terms by alpha;
//! ka = base·(1−transmission); emission = emissive·emissiveStrength.

use glam::Vec3;

use crate::scene::{AlphaMode, Material};

/// The shading coefficients of one material.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Phong {
    /// Ambient reflectance.
    pub ka: Vec3,
    /// Diffuse reflectance (multiplied by the base-colour texture where there is one).
    pub kd: Vec3,
    /// Specular reflectance of the highlight.
    pub ks: Vec3,
    /// Phong exponent.
    pub ns: f32,
    /// Mirror reflection coefficient.
    pub kr: Vec3,
    /// Transmission coefficient.
    pub kt: Vec3,
    /// Index of refraction η of the inside.
    pub eta: f32,
    /// Whether transmitted rays bend (η) or go straight through (thin glass, dissolve).
    pub refracts: bool,
    /// Emitted intensity: a surface with emission is a light source, a terminal node.
    pub emission: Vec3,
    /// Whether lights shade it (false for MTL illum 0: colour only).
    pub lit: bool,
    /// Whether the specular highlight is on (false for MTL illum 1).
    pub highlight: bool,
    /// The material asks for Fresnel-weighted reflection (MTL illum 5, 7; glTF).
    pub wants_fresnel: bool,
    /// `Some(cutoff)` for glTF `MASK` materials: alpha below it is a hole.
    pub alpha_cutoff: Option<f32>,
    /// Whether a texture modulates kd.
    pub textured: bool,
}

/// Whether some component of `v` is above zero: `v.max_element() > 0.0` without `f32::max`'s
/// ordering of NaNs (several instructions a component, on every hit's path).
#[inline]
pub(crate) fn any_positive(v: Vec3) -> bool {
    v.x > 0.0 || v.y > 0.0 || v.z > 0.0
}

impl Phong {
    /// Whether it spawns reflection rays.
    pub fn reflects(&self) -> bool {
        any_positive(self.kr)
    }

    /// Whether it spawns refraction (transmission) rays.
    pub fn transmits(&self) -> bool {
        any_positive(self.kt)
    }

    /// Whether it is a light source.
    pub fn emits(&self) -> bool {
        any_positive(self.emission)
    }

    /// Whether its local term has a highlight, ks (V·R)^ns: the model has one and ks is not
    /// zero.
    #[inline]
    pub fn shines(&self) -> bool {
        self.highlight && any_positive(self.ks)
    }
}

/// The coefficients of `m`.
pub fn from_material(m: &Material) -> Phong {
    match &m.pbr {
        Some(_) => from_gltf(m),
        None => from_mtl(m),
    }
}

fn from_mtl(m: &Material) -> Phong {
    let illum = m.illum.unwrap_or(2);
    let reflects = matches!(illum, 3..=9);
    let (transmits_by_model, refracts) = match illum {
        4 | 9 => (true, false),
        6 | 7 => (true, true),
        _ => (false, false),
    };
    let opacity = m.dissolve.clamp(0.0, 1.0);
    let kt = if transmits_by_model {
        if m.transmission_filter.max_element() > 0.0 {
            m.transmission_filter.clamp(Vec3::ZERO, Vec3::ONE)
        } else {
            Vec3::splat(1.0 - opacity)
        }
    } else {
        Vec3::splat(1.0 - opacity)
    };
    Phong {
        ka: m.ambient,
        kd: m.diffuse,
        ks: m.specular,
        ns: m.shininess.max(0.0),
        kr: if reflects { m.specular } else { Vec3::ZERO },
        kt,
        eta: if m.ior > 0.0 && m.ior.is_finite() {
            m.ior
        } else {
            1.0
        },
        refracts: refracts && kt.max_element() > 0.0,
        emission: m.emission.max(Vec3::ZERO),
        lit: illum != 0,
        highlight: illum != 0 && illum != 1,
        wants_fresnel: matches!(illum, 5 | 7),
        alpha_cutoff: None,
        textured: m.diffuse_texture.is_some(),
    }
}

fn from_gltf(m: &Material) -> Phong {
    let Some(p) = &m.pbr else {
        return from_mtl(m);
    };
    let base = p.base_color.truncate().clamp(Vec3::ZERO, Vec3::ONE);
    let metallic = p.metallic.clamp(0.0, 1.0);
    let roughness = p.roughness.clamp(0.0, 1.0);
    let transmission = p.transmission.clamp(0.0, 1.0);
    let eta = if p.ior >= 1.0 && p.ior.is_finite() {
        p.ior
    } else {
        1.5
    };
    let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2) * p.specular_factor.max(0.0) * p.specular_color;
    let ks = f0.lerp(base, metallic);
    let alpha = roughness * roughness;
    let ns = if alpha > 0.0 {
        (2.0 / (alpha * alpha) - 2.0).clamp(1.0, 10_000.0)
    } else {
        10_000.0
    };
    let mut kd = base * (1.0 - metallic) * (1.0 - transmission);
    let mut kr = ks * (1.0 - roughness).powi(2);
    let mut kt = base * transmission * (1.0 - metallic);
    let mut ks_out = ks;
    let refracts = p.thickness > 0.0;
    let a = p.base_color.w.clamp(0.0, 1.0);
    if p.alpha_mode == AlphaMode::Blend && a < 1.0 {
        kd *= a;
        kr *= a;
        ks_out *= a;
        kt = kt * a + Vec3::splat(1.0 - a);
    }
    Phong {
        ka: base * (1.0 - transmission),
        kd,
        ks: ks_out,
        ns,
        kr,
        kt,
        eta,
        refracts: refracts && !(p.alpha_mode == AlphaMode::Blend && a < 1.0 && transmission == 0.0),
        emission: (p.emissive * p.emissive_strength.max(0.0)).max(Vec3::ZERO),
        lit: true,
        highlight: true,
        wants_fresnel: true,
        alpha_cutoff: (p.alpha_mode == AlphaMode::Mask).then_some(p.alpha_cutoff),
        textured: p.base_color_texture.is_some(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::PbrMaterial;

    #[test]
    fn any_positive_is_max_element_above_zero() {
        let values = [
            0.0,
            -0.0,
            1e-30,
            -1.0,
            2.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for &x in &values {
            for &y in &values {
                for &z in &values {
                    let v = Vec3::new(x, y, z);
                    assert_eq!(any_positive(v), v.max_element() > 0.0, "{v}");
                }
            }
        }
    }

    fn mtl(illum: u8) -> Material {
        Material {
            illum: Some(illum),
            specular: Vec3::splat(0.9),
            ior: 1.5,
            transmission_filter: Vec3::splat(0.8),
            ..Default::default()
        }
    }

    #[test]
    fn mtl_illum_models() {
        assert!(!from_mtl(&mtl(2)).reflects());
        assert!(from_mtl(&mtl(3)).reflects());
        let glass = from_mtl(&mtl(7));
        assert!(glass.reflects() && glass.transmits() && glass.refracts && glass.wants_fresnel);
        assert_eq!(glass.kt, Vec3::splat(0.8));
        let thin = from_mtl(&mtl(4));
        assert!(thin.transmits() && !thin.refracts);
        assert!(!from_mtl(&mtl(0)).lit);
        assert!(!from_mtl(&mtl(1)).highlight);
        // Tf without a transmitting model does nothing.
        assert!(!from_mtl(&mtl(2)).transmits());
    }

    #[test]
    fn gltf_mapping() {
        let m = Material {
            pbr: Some(PbrMaterial {
                base_color: glam::Vec4::new(0.5, 0.5, 0.5, 1.0),
                metallic: 1.0,
                roughness: 0.0,
                ..Default::default()
            }),
            ..Default::default()
        };
        let p = from_material(&m);
        assert_eq!(p.kd, Vec3::ZERO);
        assert_eq!(p.kr, Vec3::splat(0.5));
        let mut glass = m.clone();
        if let Some(pb) = glass.pbr.as_mut() {
            pb.metallic = 0.0;
            pb.transmission = 1.0;
            pb.thickness = 1.0;
            pb.base_color = glam::Vec4::ONE;
        }
        let g = from_material(&glass);
        assert_eq!(g.kt, Vec3::ONE);
        assert!(g.refracts);
        assert!((g.kr.x - 0.04).abs() < 1e-6);
    }
}

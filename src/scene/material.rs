//! Materials and textures as the files give them.
//!
//! A [`Material`] keeps the Phong/Whitted coefficients of the course notes (which MTL stores almost
//! verbatim) and, for glTF, the original metallic-roughness parameters with their KHR extensions,
//! so that the renderer's mapping from PBR to Phong is done (and documented) in one place.

use glam::{Vec3, Vec4};

/// How a glTF material's alpha is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum AlphaMode {
    /// Alpha ignored.
    #[default]
    Opaque,
    /// Cut-out: alpha below the cutoff is a hole.
    Mask,
    /// Blended.
    Blend,
}

/// glTF metallic-roughness parameters, with the KHR extensions the renderer maps to Phong.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PbrMaterial {
    /// `baseColorFactor`, linear RGBA.
    pub base_color: Vec4,
    /// Index into [`super::Scene::textures`] of `baseColorTexture`.
    pub base_color_texture: Option<usize>,
    /// `metallicFactor`.
    pub metallic: f32,
    /// `roughnessFactor`.
    pub roughness: f32,
    /// `emissiveFactor`, linear RGB.
    pub emissive: Vec3,
    /// Index of `emissiveTexture`.
    pub emissive_texture: Option<usize>,
    /// `KHR_materials_emissive_strength`.
    pub emissive_strength: f32,
    /// `KHR_materials_transmission` `transmissionFactor` (0 without the extension).
    pub transmission: f32,
    /// `KHR_materials_ior` (1.5 without the extension).
    pub ior: f32,
    /// `KHR_materials_volume` `thicknessFactor` (0 = thin-walled).
    pub thickness: f32,
    /// `KHR_materials_volume` `attenuationDistance` (`None` = infinite).
    pub attenuation_distance: Option<f32>,
    /// `KHR_materials_volume` `attenuationColor`.
    pub attenuation_color: Vec3,
    /// `KHR_materials_specular` `specularFactor` (1 without the extension).
    pub specular_factor: f32,
    /// `KHR_materials_specular` `specularColorFactor` (white without the extension).
    pub specular_color: Vec3,
    /// Alpha mode.
    pub alpha_mode: AlphaMode,
    /// `alphaCutoff` for [`AlphaMode::Mask`].
    pub alpha_cutoff: f32,
    /// `doubleSided`.
    pub double_sided: bool,
}

impl Default for PbrMaterial {
    fn default() -> Self {
        PbrMaterial {
            base_color: Vec4::ONE,
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            emissive: Vec3::ZERO,
            emissive_texture: None,
            emissive_strength: 1.0,
            transmission: 0.0,
            ior: 1.5,
            thickness: 0.0,
            attenuation_distance: None,
            attenuation_color: Vec3::ONE,
            specular_factor: 1.0,
            specular_color: Vec3::ONE,
            alpha_mode: AlphaMode::Opaque,
            alpha_cutoff: 0.5,
            double_sided: false,
        }
    }
}

/// A surface material. The Phong fields follow MTL's names and meaning.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Material {
    /// Name in the file.
    pub name: String,
    /// `Ka`: ambient reflectance.
    pub ambient: Vec3,
    /// `Kd`: diffuse reflectance.
    pub diffuse: Vec3,
    /// `Ks`: specular reflectance.
    pub specular: Vec3,
    /// `Ns`: Phong exponent.
    pub shininess: f32,
    /// `Ni`: index of refraction η.
    pub ior: f32,
    /// `d` (or `1 − Tr`): opacity, 1 = opaque.
    pub dissolve: f32,
    /// `Tf`: transmission filter.
    pub transmission_filter: Vec3,
    /// `Ke`: emitted radiance (linear RGB).
    pub emission: Vec3,
    /// `illum`: the MTL illumination model (0–10), when given.
    pub illum: Option<u8>,
    /// `map_Kd`: index into [`super::Scene::textures`].
    pub diffuse_texture: Option<usize>,
    /// For glTF materials: the original PBR parameters.
    pub pbr: Option<PbrMaterial>,
}

impl Material {
    /// The colour a surface shows under white light, before textures: PBR base colour or `Kd`.
    pub fn base_color(&self) -> Vec3 {
        match &self.pbr {
            Some(p) => p.base_color.truncate(),
            None => self.diffuse,
        }
    }

    /// The base-colour texture, PBR or `map_Kd`.
    pub fn base_color_texture(&self) -> Option<usize> {
        match &self.pbr {
            Some(p) => p.base_color_texture,
            None => self.diffuse_texture,
        }
    }
}

/// The material of primitives that name none: a light grey diffuse surface.
pub static DEFAULT_MATERIAL: Material = Material {
    name: String::new(),
    ambient: Vec3::splat(0.0),
    diffuse: Vec3::splat(0.8),
    specular: Vec3::splat(0.0),
    shininess: 1.0,
    ior: 1.0,
    dissolve: 1.0,
    transmission_filter: Vec3::splat(0.0),
    emission: Vec3::splat(0.0),
    illum: None,
    diffuse_texture: None,
    pbr: None,
};

impl Default for Material {
    fn default() -> Self {
        DEFAULT_MATERIAL.clone()
    }
}

/// A decoded texture: 8-bit RGBA as stored in the file (sRGB-encoded colour for base colour and
/// emissive textures).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Where it came from (file name or `image #i`).
    pub name: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGBA8, top row first, `width * height * 4` bytes.
    pub rgba8: Vec<u8>,
}

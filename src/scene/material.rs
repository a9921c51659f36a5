//! Materials and textures as the files give them.
//!
//! A [`Material`] keeps the Phong/Whitted coefficients of the course notes (which MTL stores almost
//! verbatim) and, for glTF, the original metallic-roughness parameters with their KHR extensions,
//! so that the renderer's mapping from PBR to Phong is done (and documented) in one place.

use glam::{Vec2, Vec3, Vec4};

/// How texture coordinates outside [0, 1] map onto the image along one axis (glTF sampler
/// `wrapS`/`wrapT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Wrap {
    /// The image tiles: u and u + 1 show the same texel (glTF's default, and OBJ's).
    #[default]
    Repeat,
    /// The image tiles, every other copy mirrored: u and 2 − u show the same texel.
    MirroredRepeat,
    /// Coordinates are clamped: outside [0, 1] the edge texels continue.
    ClampToEdge,
}

/// `KHR_texture_transform`: an affine map of texture coordinates, applied before the lookup.
///
/// `uv' = T · R · S · uv`: scale first, then rotate by `rotation` radians about the origin, then
/// offset. The rotation matrix is the one the extension's specification writes out,
/// `[[cos r, sin r], [−sin r, cos r]]` read row by row, i.e. `u' = cos r · u + sin r · v`,
/// `v' = −sin r · u + cos r · v`: counter-clockwise as seen on the image, whose v axis points
/// down (the specification's example — offset (0, 1), rotation π/2, scale ½ selects the lower
/// left quadrant — and the Khronos sample viewer agree on this reading).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TextureTransform {
    /// `offset`, in UV units (default (0, 0)).
    pub offset: Vec2,
    /// `rotation`, radians (default 0).
    pub rotation: f32,
    /// `scale` (default (1, 1)).
    pub scale: Vec2,
}

impl Default for TextureTransform {
    fn default() -> Self {
        TextureTransform {
            offset: Vec2::ZERO,
            rotation: 0.0,
            scale: Vec2::ONE,
        }
    }
}

impl TextureTransform {
    /// The transformed coordinates `T · R · S · uv`.
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let (sin, cos) = self.rotation.sin_cos();
        let s = uv * self.scale;
        Vec2::new(cos * s.x + sin * s.y, -sin * s.x + cos * s.y) + self.offset
    }
}

/// A material's use of a texture: glTF `textureInfo` with its sampler's wrap modes and
/// `KHR_texture_transform`.
///
/// The wrap modes live here rather than on [`Texture`] because one glTF image may be used by
/// textures with different samplers; the image is still decoded once.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TextureRef {
    /// Index into [`super::Scene::textures`].
    pub texture: usize,
    /// The UV set to look up with (`TEXCOORD_n`): the extension's `texCoord` override where
    /// given, else the `textureInfo`'s. The loaders read sets 0 and 1 (and warn of others,
    /// which look up set 0).
    pub tex_coord: u32,
    /// `KHR_texture_transform`, when the file gives it.
    pub transform: Option<TextureTransform>,
    /// Sampler `wrapS` (along u).
    pub wrap_s: Wrap,
    /// Sampler `wrapT` (along v).
    pub wrap_t: Wrap,
}

impl TextureRef {
    /// Texture `texture` with UV set 0, no transform and repeating in both directions.
    pub fn new(texture: usize) -> TextureRef {
        TextureRef {
            texture,
            tex_coord: 0,
            transform: None,
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
        }
    }

    /// The coordinates to sample the texture at for a surface point with coordinates `uv`
    /// (of set [`TextureRef::tex_coord`]): `uv` transformed, if there is a transform.
    pub fn transform_uv(&self, uv: Vec2) -> Vec2 {
        match &self.transform {
            Some(t) => t.apply(uv),
            None => uv,
        }
    }
}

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
    /// `baseColorTexture`: which texture, UV set, transform and wrap modes.
    pub base_color_texture: Option<TextureRef>,
    /// `metallicFactor`.
    pub metallic: f32,
    /// `roughnessFactor`.
    pub roughness: f32,
    /// `metallicRoughnessTexture` (linear data: G = roughness, B = metallic, multiplying the
    /// factors).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// `normalTexture` (linear data: a tangent-space normal, RGB = (x, y, z)·½ + ½).
    pub normal_texture: Option<TextureRef>,
    /// The normal texture's `scale`: x and y of the sampled normal are multiplied by it.
    pub normal_scale: f32,
    /// `occlusionTexture` (linear data: R), scaling the ambient term only.
    pub occlusion_texture: Option<TextureRef>,
    /// The occlusion texture's `strength`: ao = 1 + strength·(R − 1).
    pub occlusion_strength: f32,
    /// `emissiveFactor`, linear RGB.
    pub emissive: Vec3,
    /// `emissiveTexture`.
    pub emissive_texture: Option<TextureRef>,
    /// `KHR_materials_emissive_strength`.
    pub emissive_strength: f32,
    /// `KHR_materials_transmission` `transmissionFactor` (0 without the extension).
    pub transmission: f32,
    /// `KHR_materials_transmission` `transmissionTexture` (linear data: R, multiplying the
    /// factor).
    pub transmission_texture: Option<TextureRef>,
    /// `KHR_materials_ior` (1.5 without the extension).
    pub ior: f32,
    /// `KHR_materials_volume` `thicknessFactor` (0 = thin-walled).
    pub thickness: f32,
    /// `KHR_materials_volume` `thicknessTexture` (linear data: G). Read and listed; raytree
    /// measures the distance each ray travels inside instead (the baked thickness stands in
    /// for that distance where a renderer cannot trace it).
    pub thickness_texture: Option<TextureRef>,
    /// `KHR_materials_volume` `attenuationDistance` (`None` = infinite).
    pub attenuation_distance: Option<f32>,
    /// `KHR_materials_volume` `attenuationColor`.
    pub attenuation_color: Vec3,
    /// `KHR_materials_specular` `specularFactor` (1 without the extension).
    pub specular_factor: f32,
    /// `KHR_materials_specular` `specularColorFactor` (white without the extension).
    pub specular_color: Vec3,
    /// `KHR_materials_specular` `specularTexture` (linear data: A, multiplying the factor).
    pub specular_texture: Option<TextureRef>,
    /// `KHR_materials_specular` `specularColorTexture` (sRGB colour: RGB, multiplying the
    /// colour factor).
    pub specular_color_texture: Option<TextureRef>,
    /// `KHR_materials_clearcoat`: a clear coat on top (`clearcoatFactor` × `clearcoatTexture`
    /// R, linear), with its own roughness (`clearcoatRoughnessFactor` ×
    /// `clearcoatRoughnessTexture` G).
    pub clearcoat: Option<Clearcoat>,
    /// `KHR_materials_sheen`: a sheen layer over the base (`sheenColorFactor` ×
    /// `sheenColorTexture` RGB, sRGB; `sheenRoughnessFactor` × `sheenRoughnessTexture` A).
    pub sheen: Option<Sheen>,
    /// `KHR_materials_iridescence`: a thin film over the base.
    pub iridescence: Option<Iridescence>,
    /// `KHR_materials_diffuse_transmission`: diffuse light through a thin sheet.
    pub diffuse_transmission: Option<DiffuseTransmission>,
    /// `KHR_materials_anisotropy`: the specular lobe stretched along a direction.
    pub anisotropy: Option<Anisotropy>,
    /// `KHR_materials_dispersion` `dispersion` = 20 / Abbe number (0: none): the refractive
    /// index varies with the wavelength.
    pub dispersion: f32,
    /// `KHR_materials_unlit`: the base colour only, no lighting (MTL illum 0).
    pub unlit: bool,
    /// `KHR_materials_pbrSpecularGlossiness`: the older workflow, used instead of
    /// metallic-roughness where a file gives it (its diffuse colour and texture are then
    /// [`PbrMaterial::base_color`] and [`PbrMaterial::base_color_texture`]).
    pub specular_glossiness: Option<SpecularGlossiness>,
    /// Alpha mode.
    pub alpha_mode: AlphaMode,
    /// `alphaCutoff` for [`AlphaMode::Mask`].
    pub alpha_cutoff: f32,
    /// `doubleSided`.
    pub double_sided: bool,
    /// The material's extensions that raytree uses (`KHR_materials_transmission`, …).
    pub extensions: Vec<String>,
    /// What the file gives for this material that raytree does not use (a texture slot or an
    /// extension), with why: `info` lists them.
    pub ignored: Vec<String>,
}

impl Default for PbrMaterial {
    fn default() -> Self {
        PbrMaterial {
            base_color: Vec4::ONE,
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            occlusion_texture: None,
            occlusion_strength: 1.0,
            emissive: Vec3::ZERO,
            emissive_texture: None,
            emissive_strength: 1.0,
            transmission: 0.0,
            transmission_texture: None,
            ior: 1.5,
            thickness: 0.0,
            thickness_texture: None,
            attenuation_distance: None,
            attenuation_color: Vec3::ONE,
            specular_factor: 1.0,
            specular_color: Vec3::ONE,
            specular_texture: None,
            specular_color_texture: None,
            clearcoat: None,
            sheen: None,
            iridescence: None,
            diffuse_transmission: None,
            anisotropy: None,
            dispersion: 0.0,
            unlit: false,
            specular_glossiness: None,
            alpha_mode: AlphaMode::Opaque,
            alpha_cutoff: 0.5,
            double_sided: false,
            extensions: Vec::new(),
            ignored: Vec::new(),
        }
    }
}

/// `KHR_materials_clearcoat` parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Clearcoat {
    /// `clearcoatFactor`: how much of the coat there is (0–1).
    pub factor: f32,
    /// `clearcoatTexture` (linear data: R, multiplying the factor).
    pub texture: Option<TextureRef>,
    /// `clearcoatRoughnessFactor`.
    pub roughness: f32,
    /// `clearcoatRoughnessTexture` (linear data: G, multiplying the roughness).
    pub roughness_texture: Option<TextureRef>,
    /// `clearcoatNormalTexture` (linear data: a tangent-space normal, as `normalTexture`) and
    /// its `scale`. Without it the coat shades with the interpolated normal, not the base's
    /// normal map (the extension says so).
    pub normal_texture: Option<TextureRef>,
    pub normal_scale: f32,
}

impl PbrMaterial {
    /// The UV set the tangents follow where a material needs a tangent frame (that of its
    /// normal texture, the coat's, or the anisotropy's direction texture), or `None` where it
    /// needs none. An anisotropic material without a direction texture follows TEXCOORD_0.
    pub fn tangent_uv_set(&self) -> Option<u32> {
        let anisotropic = self.anisotropy.is_some_and(|a| a.strength > 0.0);
        self.normal_texture
            .or(self.clearcoat.and_then(|c| c.normal_texture))
            .or(self.anisotropy.and_then(|a| a.texture))
            .map(|r| r.tex_coord)
            .or(anisotropic.then_some(0))
    }
}

/// `KHR_materials_sheen` parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sheen {
    /// `sheenColorFactor`, linear RGB (0 without a sheen).
    pub color: Vec3,
    /// `sheenColorTexture` (sRGB colour: RGB, multiplying the factor).
    pub color_texture: Option<TextureRef>,
    /// `sheenRoughnessFactor` (perceptual; α = roughness²).
    pub roughness: f32,
    /// `sheenRoughnessTexture` (linear data: A, multiplying the factor).
    pub roughness_texture: Option<TextureRef>,
}

/// `KHR_materials_iridescence` parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Iridescence {
    /// `iridescenceFactor` (0–1) × `iridescenceTexture` R (linear).
    pub factor: f32,
    pub texture: Option<TextureRef>,
    /// `iridescenceIor`: the film's index (default 1.3).
    pub ior: f32,
    /// `iridescenceThicknessMinimum` and `…Maximum`, nanometres (defaults 100 and 400): the
    /// thickness is mix(min, max, `iridescenceThicknessTexture` G), or the maximum without
    /// the texture.
    pub thickness_min: f32,
    pub thickness_max: f32,
    pub thickness_texture: Option<TextureRef>,
}

/// `KHR_materials_diffuse_transmission` parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DiffuseTransmission {
    /// `diffuseTransmissionFactor` (0–1) × `diffuseTransmissionTexture` A (linear): the share
    /// of the diffuse lobe that goes through instead.
    pub factor: f32,
    pub texture: Option<TextureRef>,
    /// `diffuseTransmissionColorFactor` (white by default) × `diffuseTransmissionColorTexture`
    /// RGB (sRGB).
    pub color: Vec3,
    pub color_texture: Option<TextureRef>,
}

/// `KHR_materials_anisotropy` parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Anisotropy {
    /// `anisotropyStrength` (0–1) × `anisotropyTexture` B (linear).
    pub strength: f32,
    /// `anisotropyRotation`: radians, counter-clockwise in the tangent frame.
    pub rotation: f32,
    /// `anisotropyTexture` (linear data: RG the direction in the tangent frame as ·½ + ½, B
    /// the strength).
    pub texture: Option<TextureRef>,
}

/// `KHR_materials_pbrSpecularGlossiness` parameters besides the diffuse colour.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpecularGlossiness {
    /// `specularFactor`, linear RGB: the specular reflectance (F0).
    pub specular: Vec3,
    /// `glossinessFactor`: 1 − roughness.
    pub glossiness: f32,
    /// `specularGlossinessTexture`: sRGB specular colour in RGB, linear glossiness in A, each
    /// multiplying its factor.
    pub texture: Option<TextureRef>,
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
    /// `map_Kd`: index into [`super::Scene::textures`]. For glTF materials it repeats the
    /// base-colour texture's index only; use [`Material::base_color_texture`], which also gives
    /// its UV transform and wrap modes.
    pub diffuse_texture: Option<usize>,
    /// For glTF materials: the original PBR parameters.
    pub pbr: Option<PbrMaterial>,
}

impl Material {
    /// The texture slots the material uses: glTF's names (`baseColorTexture`, …), or
    /// `map_Kd`.
    pub fn texture_slots(&self) -> Vec<&'static str> {
        match &self.pbr {
            Some(p) => [
                (
                    if p.specular_glossiness.is_some() {
                        "diffuseTexture"
                    } else {
                        "baseColorTexture"
                    },
                    p.base_color_texture.is_some(),
                ),
                (
                    "metallicRoughnessTexture",
                    p.metallic_roughness_texture.is_some(),
                ),
                ("emissiveTexture", p.emissive_texture.is_some()),
                ("normalTexture", p.normal_texture.is_some()),
                ("occlusionTexture", p.occlusion_texture.is_some()),
                ("transmissionTexture", p.transmission_texture.is_some()),
                ("thicknessTexture", p.thickness_texture.is_some()),
                ("specularTexture", p.specular_texture.is_some()),
                ("specularColorTexture", p.specular_color_texture.is_some()),
                (
                    "clearcoatTexture",
                    p.clearcoat.is_some_and(|c| c.texture.is_some()),
                ),
                (
                    "clearcoatRoughnessTexture",
                    p.clearcoat.is_some_and(|c| c.roughness_texture.is_some()),
                ),
                (
                    "clearcoatNormalTexture",
                    p.clearcoat.is_some_and(|c| c.normal_texture.is_some()),
                ),
                (
                    "specularGlossinessTexture",
                    p.specular_glossiness.is_some_and(|c| c.texture.is_some()),
                ),
                (
                    "iridescenceTexture",
                    p.iridescence.is_some_and(|i| i.texture.is_some()),
                ),
                (
                    "iridescenceThicknessTexture",
                    p.iridescence.is_some_and(|i| i.thickness_texture.is_some()),
                ),
                (
                    "diffuseTransmissionTexture",
                    p.diffuse_transmission.is_some_and(|d| d.texture.is_some()),
                ),
                (
                    "diffuseTransmissionColorTexture",
                    p.diffuse_transmission
                        .is_some_and(|d| d.color_texture.is_some()),
                ),
                (
                    "anisotropyTexture",
                    p.anisotropy.is_some_and(|a| a.texture.is_some()),
                ),
                (
                    "sheenColorTexture",
                    p.sheen.is_some_and(|s| s.color_texture.is_some()),
                ),
                (
                    "sheenRoughnessTexture",
                    p.sheen.is_some_and(|s| s.roughness_texture.is_some()),
                ),
            ]
            .into_iter()
            .filter(|(_, on)| *on)
            .map(|(slot, _)| slot)
            .collect(),
            None => self.diffuse_texture.map(|_| "map_Kd").into_iter().collect(),
        }
    }

    /// The colour a surface shows under white light, before textures: PBR base colour or `Kd`.
    pub fn base_color(&self) -> Vec3 {
        match &self.pbr {
            Some(p) => p.base_color.truncate(),
            None => self.diffuse,
        }
    }

    /// The base-colour texture: PBR `baseColorTexture`, or `map_Kd` (UV set 0, no transform,
    /// repeating, as MTL has no sampler state the loader reads).
    pub fn base_color_texture(&self) -> Option<TextureRef> {
        match &self.pbr {
            Some(p) => p.base_color_texture,
            None => self.diffuse_texture.map(TextureRef::new),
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
/// emissive textures). The loaders never produce one of zero width or height. How it is sampled
/// (wrap modes, UV transform) is in the [`TextureRef`]s that use it; `render::texture` samples
/// it.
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

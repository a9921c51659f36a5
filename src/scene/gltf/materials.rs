//! glTF materials → [`Material`] (PBR parameters kept, Phong fields filled for display), and the
//! base-colour and emissive textures they use, decoded to RGBA8.
//!
//! Each texture slot becomes a [`TextureRef`]: the decoded image, the sampler's wrap modes, the
//! UV set and the `KHR_texture_transform` (kept, not applied: `render::texture` applies it at
//! lookup). Images are decoded once however many textures, samplers or materials use them.

use std::collections::HashMap;

use glam::{Vec2, Vec3, Vec4};

use super::{images, Context};
use crate::scene::decoded::{record, Decoded};
use crate::scene::material::{
    Anisotropy, Clearcoat, DiffuseTransmission, Iridescence, Sheen, SpecularGlossiness, TextureRef,
    TextureTransform, Wrap,
};
use crate::scene::{AlphaMode, LoadError, Material, PbrMaterial, Texture, Warnings};

/// Converts every material in document order (glTF material `i` is `Material` `i`), giving each
/// image its slots use a place in `textures`, in order of first use. The places hold no pixels
/// yet: [`fill_textures`] puts in the images the returned list names.
pub(super) fn materials(
    cx: &Context<'_>,
    textures: &mut Vec<Texture>,
    warnings: &mut Warnings,
) -> Result<(Vec<Material>, Vec<PendingImage>), LoadError> {
    let mut loader = TextureLoader {
        cx,
        textures,
        pending: Vec::new(),
        by_image: HashMap::new(),
        by_source: HashMap::new(),
    };
    let materials = cx
        .document
        .materials()
        .map(|m| convert(&mut loader, &m, warnings))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((materials, loader.pending))
}

/// A place in the scene's textures and the glTF image whose pixels go there.
pub(super) struct PendingImage {
    texture: usize,
    image: usize,
}

/// Puts the pixels of each pending image into its place in `textures` — from `prefetched`
/// ([`images::prefetch`]), else decoded now — and logs each decode in `decoded`. The first image
/// (in order of first use) that does not decode is the error.
pub(super) fn fill_textures(
    cx: &Context<'_>,
    pending: Vec<PendingImage>,
    mut prefetched: HashMap<usize, images::Fetched>,
    textures: &mut [Texture],
    decoded: &mut Vec<Decoded>,
) -> Result<(), LoadError> {
    for PendingImage { texture, image } in pending {
        let fetched = match prefetched.remove(&image) {
            Some(done) => done,
            None => images::decode(cx.path, cx.document, cx.buffers, image),
        };
        let (pixels, log) = fetched?;
        record(
            decoded,
            log.codec,
            log.input_bytes,
            pixels.rgba8.len(),
            log.seconds,
        );
        if let Some(place) = textures.get_mut(texture) {
            *place = pixels;
        }
    }
    Ok(())
}

fn convert(
    loader: &mut TextureLoader<'_, '_>,
    m: &gltf::Material<'_>,
    warnings: &mut Warnings,
) -> Result<Material, LoadError> {
    let name = m.name().map_or_else(
        || format!("material {}", m.index().unwrap_or(0)),
        str::to_string,
    );
    let mr = m.pbr_metallic_roughness();
    let cx = loader.cx;
    let mut slot = |slot: &str, info: Option<Slot<'_>>| {
        info.map(|i| loader.texture(&name, slot, &i, warnings))
            .transpose()
    };
    let sg = m.pbr_specular_glossiness();
    let base_color_texture = match &sg {
        Some(sg) => slot("diffuseTexture", sg.diffuse_texture().map(Slot::of))?,
        None => slot("baseColorTexture", mr.base_color_texture().map(Slot::of))?,
    };
    let specular_glossiness = match &sg {
        Some(sg) => Some(SpecularGlossiness {
            specular: Vec3::from(sg.specular_factor()),
            glossiness: sg.glossiness_factor(),
            texture: slot(
                "specularGlossinessTexture",
                sg.specular_glossiness_texture().map(Slot::of),
            )?,
        }),
        None => None,
    };
    let thickness_texture = slot(
        "thicknessTexture",
        m.volume().and_then(|v| v.thickness_texture()).map(Slot::of),
    )?;
    let clearcoat = match m.extension_value("KHR_materials_clearcoat") {
        Some(json) => Some(Clearcoat {
            factor: json_number(json, "clearcoatFactor", 0.0),
            texture: slot(
                "clearcoatTexture",
                Slot::of_json(cx, json.get("clearcoatTexture")),
            )?,
            roughness: json_number(json, "clearcoatRoughnessFactor", 0.0),
            roughness_texture: slot(
                "clearcoatRoughnessTexture",
                Slot::of_json(cx, json.get("clearcoatRoughnessTexture")),
            )?,
            normal_texture: slot(
                "clearcoatNormalTexture",
                Slot::of_json(cx, json.get("clearcoatNormalTexture")),
            )?,
            normal_scale: json
                .get("clearcoatNormalTexture")
                .map_or(1.0, |t| json_number(t, "scale", 1.0)),
        }),
        None => None,
    };
    let sheen = match m.extension_value("KHR_materials_sheen") {
        Some(json) => Some(Sheen {
            color: json_vec3(json, "sheenColorFactor", Vec3::ZERO),
            color_texture: slot(
                "sheenColorTexture",
                Slot::of_json(cx, json.get("sheenColorTexture")),
            )?,
            roughness: json_number(json, "sheenRoughnessFactor", 0.0),
            roughness_texture: slot(
                "sheenRoughnessTexture",
                Slot::of_json(cx, json.get("sheenRoughnessTexture")),
            )?,
        }),
        None => None,
    };
    let diffuse_transmission = match m.extension_value("KHR_materials_diffuse_transmission") {
        Some(json) => Some(DiffuseTransmission {
            factor: json_number(json, "diffuseTransmissionFactor", 0.0),
            texture: slot(
                "diffuseTransmissionTexture",
                Slot::of_json(cx, json.get("diffuseTransmissionTexture")),
            )?,
            color: json_vec3(json, "diffuseTransmissionColorFactor", Vec3::ONE),
            color_texture: slot(
                "diffuseTransmissionColorTexture",
                Slot::of_json(cx, json.get("diffuseTransmissionColorTexture")),
            )?,
        }),
        None => None,
    };
    let anisotropy = match m.extension_value("KHR_materials_anisotropy") {
        Some(json) => Some(Anisotropy {
            strength: json_number(json, "anisotropyStrength", 0.0),
            rotation: json_number(json, "anisotropyRotation", 0.0),
            texture: slot(
                "anisotropyTexture",
                Slot::of_json(cx, json.get("anisotropyTexture")),
            )?,
        }),
        None => None,
    };
    let iridescence = match m.extension_value("KHR_materials_iridescence") {
        Some(json) => Some(Iridescence {
            factor: json_number(json, "iridescenceFactor", 0.0),
            texture: slot(
                "iridescenceTexture",
                Slot::of_json(cx, json.get("iridescenceTexture")),
            )?,
            ior: json_number(json, "iridescenceIor", 1.3),
            thickness_min: json_number(json, "iridescenceThicknessMinimum", 100.0),
            thickness_max: json_number(json, "iridescenceThicknessMaximum", 400.0),
            thickness_texture: slot(
                "iridescenceThicknessTexture",
                Slot::of_json(cx, json.get("iridescenceThicknessTexture")),
            )?,
        }),
        None => None,
    };
    let metallic_roughness_texture = slot(
        "metallicRoughnessTexture",
        mr.metallic_roughness_texture().map(Slot::of),
    )?;
    let emissive_texture = slot("emissiveTexture", m.emissive_texture().map(Slot::of))?;
    let normal = m.normal_texture();
    let normal_texture = slot(
        "normalTexture",
        normal.as_ref().map(|t| {
            Slot::with_json_transform(
                t.texture(),
                t.tex_coord(),
                t.extension_value("KHR_texture_transform"),
            )
        }),
    )?;
    let occlusion = m.occlusion_texture();
    let occlusion_texture = slot(
        "occlusionTexture",
        occlusion.as_ref().map(|o| {
            Slot::with_json_transform(
                o.texture(),
                o.tex_coord(),
                o.extension_value("KHR_texture_transform"),
            )
        }),
    )?;
    let transmission_texture = slot(
        "transmissionTexture",
        m.transmission()
            .and_then(|t| t.transmission_texture())
            .map(Slot::of),
    )?;
    let volume = m.volume();
    let specular = m.specular();
    let specular_texture = slot(
        "specularTexture",
        specular
            .as_ref()
            .and_then(|s| s.specular_texture())
            .map(Slot::of),
    )?;
    let specular_color_texture = slot(
        "specularColorTexture",
        specular
            .as_ref()
            .and_then(|s| s.specular_color_texture())
            .map(Slot::of),
    )?;
    let pbr = PbrMaterial {
        base_color: Vec4::from(
            sg.as_ref()
                .map_or(mr.base_color_factor(), |sg| sg.diffuse_factor()),
        ),
        base_color_texture,
        metallic: mr.metallic_factor(),
        roughness: mr.roughness_factor(),
        metallic_roughness_texture,
        normal_texture,
        normal_scale: normal.as_ref().map_or(1.0, |t| t.scale()),
        occlusion_texture,
        occlusion_strength: occlusion.as_ref().map_or(1.0, |o| o.strength()),
        emissive: Vec3::from(m.emissive_factor()),
        emissive_texture,
        emissive_strength: m.emissive_strength().unwrap_or(1.0),
        transmission: m.transmission().map_or(0.0, |t| t.transmission_factor()),
        transmission_texture,
        ior: m.ior().unwrap_or(1.5),
        thickness: volume.as_ref().map_or(0.0, |v| v.thickness_factor()),
        thickness_texture,
        // The extension's default distance is +infinity, i.e. no attenuation.
        attenuation_distance: volume
            .as_ref()
            .map(|v| v.attenuation_distance())
            .filter(|d| d.is_finite()),
        attenuation_color: volume
            .as_ref()
            .map_or(Vec3::ONE, |v| Vec3::from(v.attenuation_color())),
        specular_factor: specular.as_ref().map_or(1.0, |s| s.specular_factor()),
        specular_color: specular
            .as_ref()
            .map_or(Vec3::ONE, |s| Vec3::from(s.specular_color_factor())),
        specular_texture,
        specular_color_texture,
        alpha_mode: match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask,
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        },
        clearcoat,
        sheen,
        iridescence,
        diffuse_transmission,
        anisotropy,
        dispersion: m
            .extension_value("KHR_materials_dispersion")
            .map_or(0.0, |d| json_number(d, "dispersion", 0.0)),
        unlit: m.unlit(),
        specular_glossiness,
        alpha_cutoff: m.alpha_cutoff().unwrap_or(0.5),
        double_sided: m.double_sided(),
        extensions: Vec::new(),
        ignored: Vec::new(),
    };
    let mut pbr = pbr;
    let json = m
        .index()
        .and_then(|i| loader.cx.document.as_json().materials.get(i));
    if let Some(exts) = json.and_then(|j| j.extensions.as_ref()) {
        let names = serde_json::to_value(exts)
            .ok()
            .and_then(|v| v.as_object().map(|o| o.keys().cloned().collect::<Vec<_>>()))
            .unwrap_or_default();
        for name in names {
            if USED_EXTENSIONS.contains(&name.as_str()) {
                pbr.extensions.push(name);
            } else {
                pbr.ignored.push(format!("{name} (not supported)"));
            }
        }
    }
    if pbr.thickness_texture.is_some() {
        pbr.ignored.push(
            "thicknessTexture (a ray tracer measures the distance inside along each ray; the \
             baked thickness is for rasterisers)"
                .into(),
        );
    }

    Ok(phong_from_pbr(name, pbr))
}

/// The material extensions the loader reads and the renderer uses.
const USED_EXTENSIONS: &[&str] = &[
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_specular",
    "KHR_materials_pbrSpecularGlossiness",
    "KHR_materials_sheen",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_volume",
];

/// A three-number member of an extension's JSON (a colour factor), or its default when absent,
/// not three numbers, or not finite.
fn json_vec3(json: &serde_json::Value, key: &str, default: Vec3) -> Vec3 {
    let Some(a) = json.get(key).and_then(serde_json::Value::as_array) else {
        return default;
    };
    let c: Vec<f32> = a
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .map(|x| x as f32)
        .collect();
    match c.as_slice() {
        [x, y, z] if x.is_finite() && y.is_finite() && z.is_finite() => Vec3::new(*x, *y, *z),
        _ => default,
    }
}

/// A number member of an extension's JSON, or its default when absent or not a number.
fn json_number(json: &serde_json::Value, key: &str, default: f32) -> f32 {
    json.get(key)
        .and_then(serde_json::Value::as_f64)
        .map_or(default, |v| v as f32)
}

/// Fills the Phong/MTL fields from the PBR parameters with a display mapping; the renderer does
/// the proper one. Metals have no diffuse part and a coloured specular one; dielectrics reflect
/// about 4 % (F0 at η = 1.5), scaled by `KHR_materials_specular`; the exponent follows the
/// Beckmann–Phong correspondence `n = 2/α² − 2` with `α = roughness²`.
pub(super) fn phong_from_pbr(name: String, pbr: PbrMaterial) -> Material {
    let base = pbr.base_color.truncate();
    let metallic = pbr.metallic.clamp(0.0, 1.0);
    let dielectric_f0 = 0.04 * pbr.specular_factor * pbr.specular_color;
    let alpha = pbr.roughness.clamp(0.0, 1.0).powi(2);
    let shininess = if alpha > 0.0 {
        (2.0 / (alpha * alpha) - 2.0).clamp(1.0, 10_000.0)
    } else {
        10_000.0
    };
    Material {
        name,
        ambient: Vec3::ZERO,
        diffuse: base * (1.0 - metallic),
        specular: dielectric_f0.lerp(base, metallic),
        shininess,
        ior: pbr.ior,
        // In OPAQUE mode glTF ignores alpha, so the surface is fully opaque whatever it says.
        dissolve: match pbr.alpha_mode {
            AlphaMode::Opaque => 1.0,
            AlphaMode::Mask | AlphaMode::Blend => pbr.base_color.w,
        },
        transmission_filter: base * pbr.transmission,
        emission: pbr.emissive * pbr.emissive_strength,
        illum: None,
        diffuse_texture: pbr.base_color_texture.map(|t| t.texture),
        pbr: Some(pbr),
    }
}

/// A material's texture slot as the file gives it: the texture, its UV set and its
/// `KHR_texture_transform` (`textureInfo`, or the occlusion/normal texture's own struct).
struct Slot<'a> {
    texture: gltf::Texture<'a>,
    tex_coord: u32,
    transform: Option<RawTransform>,
}

impl<'a> Slot<'a> {
    /// A normal or occlusion texture's slot, whose `KHR_texture_transform` the gltf crate
    /// leaves as JSON.
    fn with_json_transform(
        texture: gltf::Texture<'a>,
        tex_coord: u32,
        transform: Option<&serde_json::Value>,
    ) -> Slot<'a> {
        Slot {
            texture,
            tex_coord,
            transform: transform.map(RawTransform::of_json),
        }
    }

    /// A `textureInfo` of an extension the gltf crate does not parse (clearcoat), from its
    /// JSON: `None` when absent or naming no texture of the document.
    fn of_json(cx: &Context<'a>, json: Option<&serde_json::Value>) -> Option<Slot<'a>> {
        let json = json?;
        let index = usize::try_from(json.get("index")?.as_u64()?).ok()?;
        let texture = cx.document.textures().nth(index)?;
        let tex_coord = json
            .get("texCoord")
            .and_then(serde_json::Value::as_u64)
            .and_then(|t| u32::try_from(t).ok())
            .unwrap_or(0);
        let transform = json
            .get("extensions")
            .and_then(|e| e.get("KHR_texture_transform"));
        Some(Slot::with_json_transform(texture, tex_coord, transform))
    }

    fn of(info: gltf::texture::Info<'a>) -> Slot<'a> {
        Slot {
            texture: info.texture(),
            tex_coord: info.tex_coord(),
            transform: info.texture_transform().map(|t| RawTransform {
                offset: t.offset(),
                rotation: t.rotation(),
                scale: t.scale(),
                tex_coord: t.tex_coord(),
            }),
        }
    }
}

/// `KHR_texture_transform` as the file gives it (the gltf crate parses it for `textureInfo`s;
/// for occlusion and normal textures it is read from the extension's JSON, with the
/// extension's defaults for missing or malformed members).
struct RawTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

impl RawTransform {
    fn of_json(v: &serde_json::Value) -> RawTransform {
        let pair = |key: &str, default: [f32; 2]| {
            v.get(key)
                .and_then(|a| a.as_array())
                .filter(|a| a.len() == 2)
                .and_then(|a| Some([a[0].as_f64()? as f32, a[1].as_f64()? as f32]))
                .unwrap_or(default)
        };
        RawTransform {
            offset: pair("offset", [0.0, 0.0]),
            rotation: v.get("rotation").and_then(|r| r.as_f64()).unwrap_or(0.0) as f32,
            scale: pair("scale", [1.0, 1.0]),
            tex_coord: v
                .get("texCoord")
                .and_then(|t| t.as_u64())
                .and_then(|t| u32::try_from(t).ok()),
        }
    }
}

/// Gives each image one place in the scene's textures, however many textures and materials use
/// it.
struct TextureLoader<'c, 't> {
    cx: &'c Context<'c>,
    textures: &'t mut Vec<Texture>,
    /// The places given out, with the images whose pixels go there.
    pending: Vec<PendingImage>,
    /// glTF image index → index into `textures`.
    by_image: HashMap<usize, usize>,
    /// Where an image's bytes are (`view N` or the URI) → index into `textures`: images sharing
    /// their bytes are decoded once (else a thousand images naming one small PNG of 10⁸ pixels
    /// would each decode it).
    by_source: HashMap<String, usize>,
}

impl TextureLoader<'_, '_> {
    /// The [`TextureRef`] of one material slot, giving its image a place on first use.
    fn texture(
        &mut self,
        material: &str,
        slot: &str,
        info: &Slot<'_>,
        warnings: &mut Warnings,
    ) -> Result<TextureRef, LoadError> {
        let transform = info
            .transform
            .as_ref()
            .map(|t| texture_transform(self.cx, material, slot, t))
            .transpose()?;
        // The extension's `texCoord`, where given, overrides the textureInfo's.
        let tex_coord = info
            .transform
            .as_ref()
            .and_then(|t| t.tex_coord)
            .unwrap_or(info.tex_coord);
        if tex_coord > 1 {
            warnings.messages.push(format!(
                "material '{material}' {slot} uses TEXCOORD_{tex_coord}; only TEXCOORD_0 and \
                 TEXCOORD_1 are loaded (TEXCOORD_0 used)"
            ));
        }
        let texture = &info.texture;
        let sampler = texture.sampler();
        let image = images::image_of(self.cx.document, texture);
        let source = images::source_key(self.cx.document, image);
        let known = self
            .by_image
            .get(&image)
            .or_else(|| source.as_ref().and_then(|s| self.by_source.get(s)));
        let index = match known {
            Some(&t) => t,
            None => {
                self.textures.push(Texture {
                    name: String::new(),
                    width: 0,
                    height: 0,
                    rgba8: Vec::new(),
                });
                let t = self.textures.len() - 1;
                self.pending.push(PendingImage { texture: t, image });
                if let Some(s) = source {
                    self.by_source.insert(s, t);
                }
                t
            }
        };
        self.by_image.insert(image, index);
        Ok(TextureRef {
            texture: index,
            tex_coord,
            transform,
            wrap_s: wrap(sampler.wrap_s()),
            wrap_t: wrap(sampler.wrap_t()),
        })
    }
}

fn wrap(mode: gltf::texture::WrappingMode) -> Wrap {
    match mode {
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
    }
}

/// `KHR_texture_transform` of a slot; non-finite values (a number too large for `f32`) are
/// refused rather than turned into NaN coordinates.
fn texture_transform(
    cx: &Context<'_>,
    material: &str,
    slot: &str,
    t: &RawTransform,
) -> Result<TextureTransform, LoadError> {
    let transform = TextureTransform {
        offset: Vec2::from(t.offset),
        rotation: t.rotation,
        scale: Vec2::from(t.scale),
    };
    if transform.offset.is_finite() && transform.rotation.is_finite() && transform.scale.is_finite()
    {
        Ok(transform)
    } else {
        Err(LoadError::invalid(
            cx.path,
            format!(
                "material '{material}' {slot} KHR_texture_transform: offset {:?}, rotation {}, \
                 scale {:?} are not all finite",
                t.offset, t.rotation, t.scale
            ),
        ))
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    fn approx(a: Vec3, b: Vec3) -> bool {
        (a - b).abs().max_element() < 1e-6
    }

    #[test]
    fn dielectric_keeps_its_colour_as_diffuse_and_reflects_four_percent() {
        let pbr = PbrMaterial {
            base_color: Vec4::new(0.8, 0.2, 0.1, 0.5),
            metallic: 0.0,
            roughness: 1.0,
            ..Default::default()
        };
        let m = phong_from_pbr("d".into(), pbr);
        assert!(approx(m.diffuse, Vec3::new(0.8, 0.2, 0.1)));
        assert!(approx(m.specular, Vec3::splat(0.04)));
        assert_eq!(m.shininess, 1.0); // 2/1 - 2 = 0, clamped up
        assert_eq!(m.dissolve, 1.0); // opaque ignores alpha
        assert_eq!(m.ior, 1.5);
    }

    #[test]
    fn metal_has_no_diffuse_and_a_coloured_specular() {
        let pbr = PbrMaterial {
            base_color: Vec4::new(1.0, 0.8, 0.3, 1.0),
            metallic: 1.0,
            roughness: 0.5,
            alpha_mode: AlphaMode::Blend,
            ..Default::default()
        };
        let m = phong_from_pbr("m".into(), pbr);
        assert!(approx(m.diffuse, Vec3::ZERO));
        assert!(approx(m.specular, Vec3::new(1.0, 0.8, 0.3)));
        assert!((m.shininess - 30.0).abs() < 1e-3); // 2/0.5^4 - 2
        assert_eq!(m.dissolve, 1.0);
    }

    #[test]
    fn mirror_smooth_surface_and_emission_strength() {
        let pbr = PbrMaterial {
            roughness: 0.0,
            emissive: Vec3::new(1.0, 0.5, 0.0),
            emissive_strength: 4.0,
            specular_factor: 0.5,
            specular_color: Vec3::new(1.0, 0.0, 1.0),
            metallic: 0.0,
            base_color: Vec4::new(1.0, 1.0, 1.0, 0.25),
            alpha_mode: AlphaMode::Mask,
            ..Default::default()
        };
        let m = phong_from_pbr("e".into(), pbr);
        assert_eq!(m.shininess, 10_000.0);
        assert!(approx(m.emission, Vec3::new(4.0, 2.0, 0.0)));
        assert!(approx(m.specular, Vec3::new(0.02, 0.0, 0.02)));
        assert_eq!(m.dissolve, 0.25);
    }
}

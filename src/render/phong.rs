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
//! ka = base·(1−transmission) (specular-glossiness: c_diff + specular); emission = emissive·emissiveStrength.

use glam::{Vec3, Vec4};

use super::bsdf::GltfLobes;
use crate::scene::{AlphaMode, Material};

/// The shading coefficients of one material, at its factors (textures at 1). A material with
/// per-texel inputs (`textured`) is evaluated at each hit ([`super::hit_material`]); these are
/// then the values without textures, and the `may_*` flags say what some texel could make of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Phong {
    /// ka, kd, ks, ns, kr, kt and the emission e (added to the node's local intensity; a
    /// surface that does nothing but emit is a light source, a terminal node).
    pub c: Coefficients,
    /// Index of refraction η of the inside.
    pub eta: f32,
    /// Whether transmitted rays bend (η) or go straight through (thin glass, dissolve).
    pub refracts: bool,
    /// Whether lights shade it (false for MTL illum 0: colour only).
    pub lit: bool,
    /// Whether the specular highlight is on (false for MTL illum 1).
    pub highlight: bool,
    /// The material asks for Fresnel-weighted reflection (MTL illum 5, 7; glTF).
    pub wants_fresnel: bool,
    /// `Some(cutoff)` for glTF `MASK` materials: alpha below it is a hole.
    pub alpha_cutoff: Option<f32>,
    /// Whether textures vary the coefficients or the normal (evaluated per hit).
    pub textured: bool,
    /// Whether a normal texture bends the shading normal.
    pub normal_mapped: bool,
    /// Whether the glTF lobes need frames of their own at each hit: the anisotropy direction,
    /// or a coat normal that differs from the shading normal.
    pub layered_frames: bool,
    /// Whether some texel of the material can reflect, transmit or emit (the plan's view: a
    /// metallic texture can make a fully metallic factor a transmitting dielectric).
    pub may_reflect: bool,
    pub may_transmit: bool,
    pub may_emit: bool,
    /// Absorption coefficient σ per unit length inside a refracting volume
    /// (`KHR_materials_volume` attenuation; zero for none): see [`absorption`].
    pub absorption: Vec3,
    /// For glTF materials: the factors the per-hit mapping starts from.
    #[serde(skip)]
    pub pbr: Option<PbrFactors>,
}

/// A glTF material's factors, for the metallic-roughness → Phong mapping at a hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PbrFactors {
    /// `baseColorFactor`, clamped to [0, 1].
    pub base: Vec4,
    pub metallic: f32,
    pub roughness: f32,
    pub transmission: f32,
    /// F0 of the dielectric: ((η−1)/(η+1))² · specularFactor · specularColor.
    pub f0: Vec3,
    /// emissiveFactor × emissiveStrength.
    pub emission: Vec3,
    /// `alphaMode` `BLEND`: alpha below 1 lets 1 − alpha through.
    pub blend: bool,
    /// The occlusion texture's strength.
    pub occlusion_strength: f32,
    /// `KHR_materials_unlit`: the colour only (kd = base, nothing else).
    pub unlit: bool,
    /// `KHR_materials_pbrSpecularGlossiness`: `f0` is the specular colour, roughness is
    /// 1 − glossiness, and the diffuse colour keeps 1 − max(specular) of itself.
    pub specular_glossiness: bool,
    /// `KHR_materials_clearcoat` factor and roughness (0, 0 without a coat).
    pub clearcoat: f32,
    pub clearcoat_roughness: f32,
    /// The glTF BRDF's dielectric F0 = min(((η−1)/(η+1))² · specularColor, 1) (the specular
    /// colour for specular-glossiness), and its specular weight w = specularFactor (1 for
    /// specular-glossiness).
    pub specular_f0: Vec3,
    pub specular_weight: f32,
    /// `KHR_materials_sheen` colour and roughness (zero without a sheen).
    pub sheen_color: Vec3,
    pub sheen_roughness: f32,
    /// `KHR_materials_iridescence` factor (0 without a film), the film's index and its
    /// thickness range in nanometres.
    pub iridescence: f32,
    pub iridescence_ior: f32,
    pub iridescence_thickness: (f32, f32),
    /// `KHR_materials_diffuse_transmission` factor (0 without) and colour.
    pub diffuse_transmission: f32,
    pub diffuse_transmission_color: Vec3,
    /// `KHR_materials_dispersion` (20 / Abbe number; 0: the index is the same for every
    /// wavelength).
    pub dispersion: f32,
}

/// F0 of the clear coat: a dielectric of η 1.5, ((1.5 − 1)/(1.5 + 1))², as the extension
/// specifies.
pub const CLEARCOAT_F0: f32 = 0.04;

/// A node's coefficients at one hit: the material's, with its textures sampled there. Its
/// Phong terms read as its own fields (`c.kd`: [`Deref`](std::ops::Deref) to [`PhongTerms`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Coefficients {
    /// ka…kt and the emission.
    #[serde(flatten)]
    pub terms: PhongTerms,
    /// The glTF BRDF's lobes at this hit (glTF materials that are lit; `None` for MTL and
    /// unlit materials), which `--shading gltf` shades with instead of ka…kt.
    pub lobes: Option<GltfLobes>,
}

impl Coefficients {
    /// Whether the hit is the notes' light source: it emits and has nothing else to do
    /// (kd = ks = kr = kt = 0), a terminal node with the source's intensity.
    #[inline]
    pub fn light_only(&self) -> bool {
        self.terms.light_only()
    }
}

impl std::ops::Deref for Coefficients {
    type Target = PhongTerms;
    fn deref(&self) -> &PhongTerms {
        &self.terms
    }
}

impl std::ops::DerefMut for Coefficients {
    fn deref_mut(&mut self) -> &mut PhongTerms {
        &mut self.terms
    }
}

/// What a ray-tree node keeps of its [`Coefficients`]: the Phong terms, without the glTF
/// lobes (the node holds those apart, oriented and seen from its ray). A quarter of the size:
/// copying whole coefficients into every node had cost four `memcpy` calls a hit (callgrind).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PhongTerms {
    /// Ambient reflectance, with ambient occlusion applied.
    pub ka: Vec3,
    pub kd: Vec3,
    pub ks: Vec3,
    pub ns: f32,
    pub kr: Vec3,
    pub kt: Vec3,
    pub emission: Vec3,
}

impl PhongTerms {
    /// [`Coefficients::light_only`].
    #[inline]
    pub fn light_only(&self) -> bool {
        any_positive(self.emission)
            && !any_positive(self.kd)
            && !any_positive(self.ks)
            && !any_positive(self.kr)
            && !any_positive(self.kt)
    }
}

/// The inputs of the metallic-roughness mapping at one point: each the factor times its
/// texture there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PbrSample {
    pub base: Vec3,
    pub alpha: f32,
    pub metallic: f32,
    pub roughness: f32,
    pub transmission: f32,
    /// Ambient occlusion, 1 + strength·(occlusion − 1).
    pub ao: f32,
    pub emission: Vec3,
    /// F0 of the dielectric part: [`PbrFactors::f0`], or for specular-glossiness the
    /// specular colour at this point.
    pub f0: Vec3,
    /// The clear coat's amount and roughness here.
    pub clearcoat: f32,
    pub clearcoat_roughness: f32,
    /// The BRDF's dielectric F0 and specular weight here ([`PbrFactors::specular_f0`]).
    pub specular_f0: Vec3,
    pub specular_weight: f32,
    /// The sheen's colour and roughness here.
    pub sheen_color: Vec3,
    pub sheen_roughness: f32,
    /// The thin film's amount and thickness (nm) here.
    pub iridescence: f32,
    pub iridescence_thickness: f32,
    /// The diffuse transmission's share and colour here.
    pub diffuse_transmission: f32,
    pub diffuse_transmission_color: Vec3,
}

/// The metallic-roughness → Phong mapping (README "Materials") of the sample `s` of a
/// material with factors `f`: the one place it is written, used for a material's factors and
/// at every textured hit.
#[inline]
pub fn map_pbr(f: &PbrFactors, s: &PbrSample) -> Coefficients {
    let PbrSample {
        base,
        alpha,
        metallic,
        roughness,
        transmission,
        ao,
        emission,
        f0,
        clearcoat,
        clearcoat_roughness,
        specular_f0,
        specular_weight,
        sheen_color,
        sheen_roughness,
        iridescence,
        iridescence_thickness,
        diffuse_transmission,
        diffuse_transmission_color,
    } = *s;
    let base = base.clamp(Vec3::ZERO, Vec3::ONE);
    let a = alpha.clamp(0.0, 1.0);
    if f.unlit {
        // Colour only: I = kd (MTL illum 0); alpha still blends.
        let mut c = Coefficients {
            terms: PhongTerms {
                kd: base,
                ..Default::default()
            },
            ..Default::default()
        };
        if f.blend && a < 1.0 {
            c.kd *= a;
            c.kt = Vec3::splat(1.0 - a);
        }
        return c;
    }
    let (metallic, roughness) = (metallic.clamp(0.0, 1.0), roughness.clamp(0.0, 1.0));
    let transmission = transmission.clamp(0.0, 1.0);
    let f0 = f0.clamp(Vec3::ZERO, Vec3::ONE);
    let ks = f0.lerp(base, metallic);
    // Specular-glossiness: what the specular layer reflects the diffuse one does not get
    // (the extension's reference: c_diff = diffuse · (1 − max(specular))).
    // The ambient term reflects light from everywhere, specular layer included: for
    // metallic-roughness that is the base colour (a metal's F0 is its base colour, a
    // dielectric's 4 % is left out), for specular-glossiness c_diff + specular, which gives
    // the same for the same surface (a metal: 0 + F0 = base).
    let (diffuse, ambient) = if f.specular_glossiness {
        let c_diff = base * (1.0 - f0.max_element());
        (c_diff, (c_diff + f0).min(Vec3::ONE))
    } else {
        (base, base)
    };
    let mut c = Coefficients {
        terms: PhongTerms {
            ka: ambient * (1.0 - transmission) * ao.clamp(0.0, 1.0),
            kd: diffuse * (1.0 - metallic) * (1.0 - transmission),
            ks,
            ns: phong_exponent(roughness),
            kr: ks * (1.0 - roughness).powi(2),
            kt: base * transmission * (1.0 - metallic),
            emission: emission.max(Vec3::ZERO),
        },
        lobes: None,
    };
    let coat = clearcoat.clamp(0.0, 1.0);
    let coat_roughness = clearcoat_roughness.clamp(0.0, 1.0);
    c.lobes = Some(GltfLobes {
        base,
        diffuse_color: base,
        metallic,
        roughness,
        alpha: roughness * roughness,
        f0: specular_f0.clamp(Vec3::ZERO, Vec3::ONE),
        specular_weight: specular_weight.clamp(0.0, 1.0),
        transmission,
        opacity: if f.blend { a } else { 1.0 },
        coat,
        coat_roughness,
        coat_alpha: coat_roughness * coat_roughness,
        sheen_color: sheen_color.clamp(Vec3::ZERO, Vec3::ONE),
        sheen_roughness: sheen_roughness.clamp(0.0, 1.0),
        // A film of no thickness is no film.
        iridescence: if iridescence_thickness > 0.0 {
            iridescence.clamp(0.0, 1.0)
        } else {
            0.0
        },
        iridescence_ior: f.iridescence_ior,
        iridescence_thickness: iridescence_thickness.max(0.0),
        film_dielectric: Vec3::ZERO,
        film_metal: Vec3::ZERO,
        diffuse_transmission: diffuse_transmission.clamp(0.0, 1.0),
        diffuse_transmission_color: diffuse_transmission_color.clamp(Vec3::ZERO, Vec3::ONE),
        // The hit orients these (render::hit_material::layer_frames).
        coat_normal: Vec3::ZERO,
        specular_normal: Vec3::ZERO,
        anisotropy: 0.0,
        alpha_t: 0.0,
        anisotropy_t: Vec3::ZERO,
        anisotropy_b: Vec3::ZERO,
        view: None,
    });
    if coat > 0.0 {
        // A clear coat on top reflects coat·F0 (η 1.5) with its own roughness; what lies
        // beneath gets the rest. Phong has one highlight: the coat's where it is the sharper.
        let reflected = coat * CLEARCOAT_F0;
        let below = 1.0 - reflected;
        c.ka *= below;
        c.kd *= below;
        c.kt *= below;
        c.kr = c.kr * below + Vec3::splat(reflected * (1.0 - coat_roughness).powi(2));
        c.ks = c.ks * below + Vec3::splat(reflected);
        c.ns = c.ns.max(phong_exponent(coat_roughness));
    }
    if f.blend && a < 1.0 {
        c.kd *= a;
        c.kr *= a;
        c.ks *= a;
        c.kt = c.kt * a + Vec3::splat(1.0 - a);
    }
    c
}

/// The Phong exponent of a glTF roughness: the Beckmann–Phong correspondence n = 2/α² − 2
/// with α = roughness², clamped to 1–10⁴.
#[inline]
fn phong_exponent(roughness: f32) -> f32 {
    let alpha2 = roughness * roughness;
    if alpha2 > 0.0 {
        (2.0 / (alpha2 * alpha2) - 2.0).clamp(1.0, 10_000.0)
    } else {
        10_000.0
    }
}

/// Whether some component of `v` is above zero: `v.max_element() > 0.0` without `f32::max`'s
/// ordering of NaNs (several instructions a component, on every hit's path).
#[inline]
pub(crate) fn any_positive(v: Vec3) -> bool {
    v.x > 0.0 || v.y > 0.0 || v.z > 0.0
}

impl Phong {
    /// Whether some hit on it spawns reflection rays.
    pub fn reflects(&self) -> bool {
        self.may_reflect
    }

    /// Whether some hit on it spawns refraction (transmission) rays.
    pub fn transmits(&self) -> bool {
        self.may_transmit
    }

    /// Whether some hit on it emits.
    pub fn emits(&self) -> bool {
        self.may_emit
    }

    /// The coefficients of a hit where no texture varies them.
    #[inline]
    pub fn coefficients(&self) -> Coefficients {
        self.c
    }

    /// [`Phong::coefficients`] without the copy.
    #[inline]
    pub fn coefficients_ref(&self) -> &Coefficients {
        &self.c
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
        c: Coefficients {
            terms: PhongTerms {
                ka: m.ambient,
                kd: m.diffuse,
                ks: m.specular,
                ns: m.shininess.max(0.0),
                kr: if reflects { m.specular } else { Vec3::ZERO },
                kt,
                emission: m.emission.max(Vec3::ZERO),
            },
            lobes: None,
        },
        eta: if m.ior > 0.0 && m.ior.is_finite() {
            m.ior
        } else {
            1.0
        },
        refracts: refracts && kt.max_element() > 0.0,
        lit: illum != 0,
        highlight: illum != 0 && illum != 1,
        wants_fresnel: matches!(illum, 5 | 7),
        alpha_cutoff: None,
        textured: m.diffuse_texture.is_some(),
        normal_mapped: false,
        layered_frames: false,
        may_reflect: reflects && any_positive(m.specular),
        may_transmit: any_positive(kt),
        may_emit: any_positive(m.emission),
        absorption: Vec3::ZERO,
        pbr: None,
    }
}

fn from_gltf(m: &Material) -> Phong {
    let Some(p) = &m.pbr else {
        return from_mtl(m);
    };
    let eta = if p.ior >= 1.0 && p.ior.is_finite() {
        p.ior
    } else {
        1.5
    };
    let sg = p.specular_glossiness.as_ref();
    let coat = p.clearcoat.as_ref();
    let f = PbrFactors {
        base: p.base_color.clamp(Vec4::ZERO, Vec4::ONE),
        metallic: if sg.is_some() {
            0.0
        } else {
            p.metallic.clamp(0.0, 1.0)
        },
        roughness: sg
            .map_or(p.roughness, |sg| 1.0 - sg.glossiness)
            .clamp(0.0, 1.0),
        transmission: p.transmission.clamp(0.0, 1.0),
        f0: match sg {
            Some(sg) => sg.specular.clamp(Vec3::ZERO, Vec3::ONE),
            None => {
                ((eta - 1.0) / (eta + 1.0)).powi(2) * p.specular_factor.max(0.0) * p.specular_color
            }
        },
        emission: (p.emissive * p.emissive_strength.max(0.0)).max(Vec3::ZERO),
        blend: p.alpha_mode == AlphaMode::Blend,
        occlusion_strength: p.occlusion_strength.clamp(0.0, 1.0),
        unlit: p.unlit,
        specular_glossiness: sg.is_some(),
        clearcoat: coat.map_or(0.0, |c| c.factor.clamp(0.0, 1.0)),
        clearcoat_roughness: coat.map_or(0.0, |c| c.roughness.clamp(0.0, 1.0)),
        specular_f0: match sg {
            Some(sg) => sg.specular.clamp(Vec3::ZERO, Vec3::ONE),
            None => (((eta - 1.0) / (eta + 1.0)).powi(2) * p.specular_color.max(Vec3::ZERO))
                .min(Vec3::ONE),
        },
        specular_weight: if sg.is_some() {
            1.0
        } else {
            p.specular_factor.clamp(0.0, 1.0)
        },
        sheen_color: p
            .sheen
            .map_or(Vec3::ZERO, |s| s.color.clamp(Vec3::ZERO, Vec3::ONE)),
        sheen_roughness: p.sheen.map_or(0.0, |s| s.roughness.clamp(0.0, 1.0)),
        diffuse_transmission: p
            .diffuse_transmission
            .map_or(0.0, |d| d.factor.clamp(0.0, 1.0)),
        diffuse_transmission_color: p
            .diffuse_transmission
            .map_or(Vec3::ONE, |d| d.color.clamp(Vec3::ZERO, Vec3::ONE)),
        dispersion: if p.dispersion.is_finite() {
            p.dispersion.clamp(0.0, 20.0)
        } else {
            0.0
        },
        iridescence: p.iridescence.map_or(0.0, |i| i.factor.clamp(0.0, 1.0)),
        // The film's index: a film of index 1 (or an absurd one) is no film.
        iridescence_ior: p.iridescence.map_or(1.3, |i| {
            if i.ior.is_finite() {
                i.ior.clamp(1.0, 4.0)
            } else {
                1.3
            }
        }),
        iridescence_thickness: p.iridescence.map_or((0.0, 0.0), |i| {
            let finite = |x: f32, d: f32| if x.is_finite() { x.clamp(0.0, 1e5) } else { d };
            (
                finite(i.thickness_min, 100.0),
                finite(i.thickness_max, 400.0),
            )
        }),
    };
    let base = f.base.truncate();
    let c = map_pbr(&f, &f.sample());
    // What some texel could make of it: textures multiply the factors by values in [0, 1], so
    // metallic and roughness reach down to 0 where their texture is present, and the base
    // colour, transmission and emission never exceed their factors.
    let mr = p.metallic_roughness_texture.is_some();
    let (metallic_lo, roughness_lo) = if mr {
        (0.0, 0.0)
    } else {
        (f.metallic, f.roughness)
    };
    let ks_hi =
        f.f0.lerp(base, metallic_lo)
            .max(f.f0.lerp(base, f.metallic));
    // Glossiness textures reach down to 0 gloss only: roughness stays at least 1 − factor.
    let roughness_lo = if sg.is_some_and(|sg| sg.texture.is_some()) {
        f.roughness
    } else {
        roughness_lo
    };
    let coat_reflects = f.clearcoat > 0.0
        && (f.clearcoat_roughness < 1.0 || coat.is_some_and(|c| c.roughness_texture.is_some()));
    // Any BLEND material may let light through somewhere: besides its factor and texture, a
    // mesh's COLOR_0 alpha (which a material cannot know of) scales its alpha.
    let alpha_varies = f.blend;
    let a = f.base.w;
    let textured = p.base_color_texture.is_some()
        || mr
        || p.emissive_texture.is_some()
        || p.occlusion_texture.is_some()
        || p.transmission_texture.is_some()
        || p.specular_texture.is_some()
        || p.specular_color_texture.is_some()
        || p.normal_texture.is_some()
        || sg.is_some_and(|sg| sg.texture.is_some())
        || coat.is_some_and(|c| c.texture.is_some() || c.roughness_texture.is_some())
        || p.sheen
            .is_some_and(|s| s.color_texture.is_some() || s.roughness_texture.is_some())
        || p.iridescence
            .is_some_and(|i| i.texture.is_some() || i.thickness_texture.is_some())
        || p.diffuse_transmission
            .is_some_and(|d| d.texture.is_some() || d.color_texture.is_some());
    let refracts = p.thickness > 0.0 && !(f.blend && a < 1.0 && f.transmission == 0.0);
    let unlit = p.unlit;
    Phong {
        c,
        eta,
        refracts: refracts && !unlit,
        lit: !unlit,
        highlight: !unlit,
        wants_fresnel: !unlit,
        alpha_cutoff: (p.alpha_mode == AlphaMode::Mask).then_some(p.alpha_cutoff),
        textured: textured && !(unlit && p.base_color_texture.is_none()),
        normal_mapped: p.normal_texture.is_some() && !unlit,
        layered_frames: !unlit
            && (p.anisotropy.is_some_and(|a| a.strength > 0.0)
                || coat.is_some_and(|c| {
                    c.factor > 0.0 && (c.normal_texture.is_some() || p.normal_texture.is_some())
                })),
        may_reflect: !unlit
            && ((any_positive(ks_hi) && roughness_lo < 1.0) || coat_reflects)
            && !(f.blend && a <= 0.0),
        may_transmit: (!unlit && any_positive(base * f.transmission * (1.0 - metallic_lo)))
            || alpha_varies,
        may_emit: !unlit && any_positive(c.emission),
        absorption: if refracts && !unlit {
            absorption(p.attenuation_color, p.attenuation_distance)
        } else {
            Vec3::ZERO
        },
        pbr: Some(f),
    }
}

/// `KHR_materials_volume`'s absorption coefficient σ = −ln(attenuationColor) /
/// attenuationDistance per channel, so that light crossing d inside keeps
/// attenuationColor^(d / attenuationDistance) = e^(−σd) (Beer–Lambert). Zero without a finite
/// distance; a channel of colour 0 absorbs everything at once (σ = ∞).
pub fn absorption(color: Vec3, distance: Option<f32>) -> Vec3 {
    match distance {
        Some(d) if d > 0.0 && d.is_finite() => {
            let c = color.clamp(Vec3::ZERO, Vec3::ONE);
            Vec3::new(-c.x.ln(), -c.y.ln(), -c.z.ln()) / d
        }
        _ => Vec3::ZERO,
    }
}

impl PbrFactors {
    /// The mapping's inputs where every texture is 1: the factors themselves.
    pub fn sample(&self) -> PbrSample {
        PbrSample {
            base: self.base.truncate(),
            alpha: self.base.w,
            metallic: self.metallic,
            roughness: self.roughness,
            transmission: self.transmission,
            ao: 1.0,
            emission: self.emission,
            f0: self.f0,
            clearcoat: self.clearcoat,
            clearcoat_roughness: self.clearcoat_roughness,
            specular_f0: self.specular_f0,
            specular_weight: self.specular_weight,
            sheen_color: self.sheen_color,
            sheen_roughness: self.sheen_roughness,
            iridescence: self.iridescence,
            iridescence_thickness: self.iridescence_thickness.1,
            diffuse_transmission: self.diffuse_transmission,
            diffuse_transmission_color: self.diffuse_transmission_color,
        }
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
        assert_eq!(glass.c.kt, Vec3::splat(0.8));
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
        assert_eq!(p.c.kd, Vec3::ZERO);
        assert_eq!(p.c.kr, Vec3::splat(0.5));
        let mut glass = m.clone();
        if let Some(pb) = glass.pbr.as_mut() {
            pb.metallic = 0.0;
            pb.transmission = 1.0;
            pb.thickness = 1.0;
            pb.base_color = glam::Vec4::ONE;
        }
        let g = from_material(&glass);
        assert_eq!(g.c.kt, Vec3::ONE);
        assert!(g.refracts);
        assert!((g.c.kr.x - 0.04).abs() < 1e-6);
    }
}

//! "Simulate only the effects a scene calls for": after loading, the scene and the render's
//! settings give a plan, and the integrator follows it: no refraction rays when nothing
//! transmits, no reflection rays when nothing reflects (or refracts: total internal reflection
//! turns into reflection), no shadow rays without lights, any-hit occlusion for opaque casters
//! and a transmittance walk only where semi-transparent casters or cut-outs need one, no
//! texture work without textures.

use super::phong::Phong;

/// How semi-transparent surfaces shade shadow rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
pub enum ShadowMode {
    /// Transmitting surfaces shaded by the glTF BRDF let kt of the light through, as light
    /// reaches what lies behind glass in Blender; every other surface (the seed's Phong
    /// materials: MTL, the built-in scenes, `--shading phong`) blocks it, as in the course
    /// notes.
    #[default]
    Auto,
    /// Every surface blocks light, as in the course notes.
    Opaque,
    /// Transmitting surfaces let kt of the light through (multiplied along the shadow ray).
    Transmit,
}

impl ShadowMode {
    /// Whether a shadow ray passes through a transmitting surface, which the glTF BRDF
    /// shades (`gltf`) or not.
    #[inline]
    pub fn passes(self, gltf: bool) -> bool {
        match self {
            ShadowMode::Auto => gltf,
            ShadowMode::Opaque => false,
            ShadowMode::Transmit => true,
        }
    }
}

/// What shades glTF materials (`--shading`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Shading {
    /// The glTF BRDF (Lambert diffuse, GGX specular, Schlick Fresnel; the specification's
    /// Appendix B) for glTF materials; MTL and the built-in scenes keep the seed's Phong.
    #[default]
    Gltf,
    /// The seed's Phong formula for every material (glTF mapped onto ka, kd, ks, ns, kr, kt).
    Phong,
}

/// How surfaces read their colour textures (`--texture-filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TextureFilter {
    /// Over the footprint of the ray that hit (its ray cone), from mip levels: a distant
    /// textured surface shows each pixel's average, not one point of it.
    #[default]
    Footprint,
    /// The texture's bilinear value at the hit point, whatever the distance.
    Bilinear,
}

/// Which effects a render simulates, and the facts that decided it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct EffectsPlan {
    /// Reflection rays are traced (some used material reflects, or refracts: TIR).
    pub reflection: bool,
    /// Refraction rays are traced (some used material transmits).
    pub refraction: bool,
    /// Some surface is a light source (emission).
    pub emission: bool,
    /// Rays that leave the scene take an environment map's radiance.
    pub environment: bool,
    /// Shadow rays are traced (there are lights).
    pub shadows: bool,
    /// Shadow rays walk through surfaces (closest-hit loop) instead of one any-hit query:
    /// semi-transparent casters with `--shadows transmit`, or alpha cut-outs.
    pub transmittance_walk: bool,
    /// Textures are sampled (per hit, on the materials that have them).
    pub textures: bool,
    /// The texture slots the used materials sample (`baseColorTexture`, `map_Kd`, …).
    pub texture_slots: Vec<&'static str>,
    /// Some mesh has vertex colours (`COLOR_0`), which multiply base colours per hit.
    pub vertex_colors: bool,
    /// Some material has alpha-mask cut-outs.
    pub alpha_mask: bool,
    /// Number of lights.
    pub lights: usize,
    /// Directions drawn from the environment per hit to light it (0: it lights nothing,
    /// rays that leave the scene still see it).
    pub environment_lights: u32,
    /// Points drawn on the emitting surfaces per hit to light it (0: emission lights
    /// nothing), and how many triangles emit.
    pub emitter_samples: u32,
    pub emitter_triangles: usize,
    /// How many placed triangles emit where more than the emitter lights' budget do (they
    /// then light nothing; 0 otherwise).
    pub emitters_over_budget: usize,
    /// The lobes the used materials shade with: `phong`, or the glTF BRDF's `lambert`,
    /// `ggx`, `clearcoat`, `transmission`.
    pub lobes: Vec<&'static str>,
    /// Names of the used materials that reflect, transmit, emit.
    pub reflective_materials: Vec<String>,
    pub transmissive_materials: Vec<String>,
    pub emissive_materials: Vec<String>,
}

impl EffectsPlan {
    /// The plan for the used materials `(name, coefficients)` and `lights` lights. Whether
    /// shadows need the transmittance walk depends on what shades each material and on the
    /// environment's lights: the prepared scene's plan ([`crate::render`]) decides it.
    pub fn derive<'a>(
        used: impl IntoIterator<Item = (&'a str, &'a Phong)>,
        lights: usize,
        max_depth: u32,
    ) -> EffectsPlan {
        let mut reflective = Vec::new();
        let mut transmissive = Vec::new();
        let mut emissive = Vec::new();
        let (mut textures, mut alpha_mask) = (false, false);
        for (name, p) in used {
            if p.reflects() {
                reflective.push(name.to_string());
            }
            if p.transmits() {
                transmissive.push(name.to_string());
            }
            if p.emits() {
                emissive.push(name.to_string());
            }
            textures |= p.textured;
            alpha_mask |= p.alpha_cutoff.is_some();
        }
        let deep = max_depth > 0;
        EffectsPlan {
            reflection: deep && (!reflective.is_empty() || !transmissive.is_empty()),
            refraction: deep && !transmissive.is_empty(),
            emission: !emissive.is_empty(),
            environment: false,
            shadows: lights > 0,
            transmittance_walk: false,
            textures,
            texture_slots: Vec::new(),
            vertex_colors: false,
            alpha_mask,
            lights,
            environment_lights: 0,
            emitter_samples: 0,
            emitter_triangles: 0,
            emitters_over_budget: 0,
            lobes: Vec::new(),
            reflective_materials: reflective,
            transmissive_materials: transmissive,
            emissive_materials: emissive,
        }
    }
}

//! The material at a hit as a set of lobes, for glTF materials under `--shading gltf`: the
//! glTF BRDF of the specification's Appendix B,
//!
//! f = mix(dielectric_brdf, metal_brdf, metallic), with
//! - metal_brdf = F_metal · D · Vis, F_metal = F(base, 1, V·H) ([`ggx`]),
//! - dielectric_brdf = (1 − w·max(F_d(N·V))) · mix(c_diff/π, btdf, transmission) plus
//!   w · F_d · D · Vis, with F_d = F(F0, 1, V·H), F0 = min(((ior − 1)/(ior + 1))² ·
//!   specularColor, 1) and the specular weight w = specularFactor × specularTexture.A
//!   (`KHR_materials_specular`: w = 0 leaves pure Lambert), c_diff/π the [`lambert`] lobe,
//! - a clear coat on top (`KHR_materials_clearcoat`): coat · F_c · D_c · Vis_c with
//!   F_c = F(0.04, 1, V·H) and its own roughness, the material beneath scaled by
//!   1 − coat · F_c(N·V) ([`clearcoat`]),
//! - diffuse transmission (`KHR_materials_diffuse_transmission`): the diffuse lobe becomes
//!   mix(c_diff/π, c_dt/π seen from behind, dt) ([`lambert`], for lights with N·L < 0),
//! - anisotropy (`KHR_materials_anisotropy`): the base specular lobe's D and Vis stretched
//!   along the rotated tangent, α_t = mix(α, 1, s²) ([`anisotropy`]),
//! - a sheen between the coat and the base (`KHR_materials_sheen`): sheenColor · D_charlie ·
//!   V_sheen, the base beneath scaled by 1 − max(sheenColor) · E(…) ([`sheen`]).
//!
//! Where this departs from the specification's text: the specification weighs what lies
//! beneath a specular layer by that layer's Fresnel at V·H of the light's half vector, which
//! at grazing views reflects more than it receives (a white dielectric of roughness 0.3 seen at
//! N·V = 0.3 reflects 1.12 of a uniform sky). Here the layer beneath keeps 1 − F(N·V)·E(μ):
//! the albedo scaling the KHR layering extensions use, the layer's directional albedo taken
//! as its Fresnel at the view direction times what its microfacets let out
//! ([`ggx::directional_albedo`], compensated), so no material gains energy (the furnace
//! tests) and a rough dielectric is not darkened by a reflection it does not make.
//!
//! The tree uses it three ways: [`GltfLobes::eval`] for a light's direction (punctual lights
//! and the environment's samples), [`GltfLobes::sample_reflection`] for the reflection child
//! (the specular lobes' share, lobe-sampled; a mirror when smooth), and
//! [`GltfLobes::transmitted`] for the refraction child's weight.

mod albedo_tables;
pub mod anisotropy;
pub mod clearcoat;
pub mod ggx;
pub mod iridescence;
pub mod lambert;
pub mod sheen;
pub mod specular_normal;
pub mod thin_transmission;

use glam::Vec3;

use ggx::{distribution, reflection_pdf, schlick, visibility, MIN_ALPHA};

/// Below this roughness a lobe is a mirror: its reflection child goes along the mirror
/// direction, weighted by F(N·V), and lights (points, the environment's samples) do not
/// evaluate it (their chance to land in it is nil, and D's peak is out of f32's reach).
pub const MIRROR_ROUGHNESS: f32 = 0.02;

/// A glTF material's lobes at one hit (its textures sampled there).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct GltfLobes {
    /// The base colour, in [0, 1].
    pub base: Vec3,
    /// The diffuse colour c_diff of the dielectric part: the base colour, or for
    /// specular-glossiness the diffuse colour.
    pub diffuse_color: Vec3,
    pub metallic: f32,
    /// roughness, and α = roughness² (at least [`MIN_ALPHA`]).
    pub roughness: f32,
    pub alpha: f32,
    /// F0 of the dielectric part (ior and specular colour), at most 1.
    pub f0: Vec3,
    /// The dielectric's specular weight w.
    pub specular_weight: f32,
    /// `KHR_materials_transmission`: the share of the dielectric's diffuse lobe that is
    /// transmitted instead.
    pub transmission: f32,
    /// `BLEND` alpha: the lobes are scaled by it, 1 − opacity goes straight through.
    pub opacity: f32,
    /// Clear coat amount and its roughness, α (0 without a coat).
    pub coat: f32,
    pub coat_roughness: f32,
    pub coat_alpha: f32,
    /// The coat's own normal (unit, facing the view's side), where it differs from the
    /// shading normal; zero where it is the same ([`clearcoat`]).
    pub coat_normal: Vec3,
    /// The normal the specular lobes (base and coat) shade and sample with where it differs
    /// from the shading normal the diffuse lobe keeps ([`specular_normal`]); zero where it
    /// is the same.
    pub specular_normal: Vec3,
    /// `KHR_materials_sheen` colour (zero without a sheen) and roughness.
    pub sheen_color: Vec3,
    pub sheen_roughness: f32,
    /// `KHR_materials_iridescence`: the film's amount (0 without one), index and thickness
    /// in nanometres.
    pub iridescence: f32,
    pub iridescence_ior: f32,
    pub iridescence_thickness: f32,
    /// The film's reflectance over the dielectric's F0 and over the metal's base colour at
    /// the hit's N·V ([`GltfLobes::seen_from`]; the glTF sample viewer's approximation, the
    /// film's colour taken at N·V rather than at each V·H).
    pub film_dielectric: Vec3,
    pub film_metal: Vec3,
    /// `KHR_materials_diffuse_transmission`: the share of the diffuse lobe that goes through
    /// the (thin) surface instead, lighting it from behind, and its colour.
    pub diffuse_transmission: f32,
    pub diffuse_transmission_color: Vec3,
    /// `KHR_materials_anisotropy`: the strength s (0 without), the roughness α_t along the
    /// anisotropy direction (`alpha` is then α_b), and the world-space frame (T, B) of that
    /// direction at the hit ([`GltfLobes::oriented`]).
    pub anisotropy: f32,
    pub alpha_t: f32,
    pub anisotropy_t: Vec3,
    pub anisotropy_b: Vec3,
    /// The terms that depend on the view only, worked out once a hit by
    /// [`GltfLobes::seen_from`] rather than once per light (`None` until then).
    #[serde(skip)]
    pub view: Option<ViewTerms>,
}

/// A hit's view-only terms: N·V they hold for, what the dielectric's specular layer leaves
/// beneath it there, and the base lobe's multiple-scattering compensation there (of its
/// dielectric and its metal part).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewTerms {
    n_dot_v: f32,
    rest: f32,
    compensation: Compensation,
}

/// The multiple-scattering compensation of the base lobe's two parts, each by its own F0:
/// the dielectric's (F0 from the IOR and specular colour) and the metal's (F0 = base colour).
/// One compensation from their mixed F0 would take from the metal part what it gave the
/// dielectric one: a white half-metal of roughness 1 lost 14 % of a white furnace.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Compensation {
    dielectric: Vec3,
    metal: Vec3,
}

/// The BRDF for one light direction, each term times N·L already.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Eval {
    /// The diffuse lobe's f·(N·L).
    pub diffuse: Vec3,
    /// The specular lobes' f·(N·L) (base specular and coat).
    pub specular: Vec3,
    /// The sheen lobe's f·(N·L) (`KHR_materials_sheen`).
    pub sheen: Vec3,
    /// D, Vis and F of the base specular lobe (for `explain`).
    pub d: f32,
    pub vis: f32,
    pub f: Vec3,
}

/// Which cosines an evaluation needs.
#[derive(Debug, Clone, Copy)]
pub struct Cosines {
    pub n_dot_l: f32,
    pub n_dot_v: f32,
    pub n_dot_h: f32,
    pub v_dot_h: f32,
    /// N·L about the shading normal the diffuse lobe keeps (the others are about the
    /// specular normal, [`GltfLobes::specular_normal`]; the same where there is none).
    pub diffuse_n_dot_l: f32,
    /// H, V and L on the anisotropy frame (zero for isotropic lobes).
    pub p: anisotropy::Projections,
    /// The cosines about the coat's own normal, where it has one.
    pub coat: Option<clearcoat::CoatCosines>,
}

impl Cosines {
    /// N·L, N·V and N·H about the coat's normal.
    #[inline]
    pub fn about_coat(&self) -> clearcoat::CoatCosines {
        self.coat.unwrap_or(clearcoat::CoatCosines {
            n_dot_l: self.n_dot_l,
            n_dot_v: self.n_dot_v,
            n_dot_h: self.n_dot_h,
        })
    }
}

impl Cosines {
    /// The cosines of directions `l` and `v` (unit, both away from the surface) about `n`.
    #[inline]
    pub fn of(n: Vec3, v: Vec3, l: Vec3) -> Cosines {
        let h = (l + v).normalize_or(n);
        let n_dot_l = n.dot(l);
        Cosines {
            n_dot_l,
            diffuse_n_dot_l: n_dot_l,
            n_dot_v: n.dot(v).max(1e-4),
            n_dot_h: n.dot(h).clamp(0.0, 1.0),
            v_dot_h: v.dot(h).clamp(0.0, 1.0),
            p: anisotropy::Projections::default(),
            coat: None,
        }
    }
}

/// Veach's power heuristic (β = 2): the weight of a direction drawn by the strategy whose
/// density (times its sample count) is `a`, against the other's `b`.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 && (a2 + b2).is_finite() {
        a2 / (a2 + b2)
    } else if a > b {
        1.0
    } else {
        0.0
    }
}

/// A sampled reflection direction and what the child's intensity is worth along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflection {
    pub dir: Vec3,
    /// f·(N·L)/p: the child's coefficient.
    pub weight: Vec3,
    /// p, per solid angle (∞ for a mirror).
    pub pdf: f32,
}

impl GltfLobes {
    /// The cosines of `l` and `v` about `n`, with their projections on the anisotropy frame
    /// where the base lobe is anisotropic.
    #[inline]
    pub fn cosines(&self, n: Vec3, v: Vec3, l: Vec3) -> Cosines {
        let mut c = if self.specular_normal == Vec3::ZERO {
            Cosines::of(n, v, l)
        } else {
            let mut c = Cosines::of(self.specular_normal, v, l);
            c.diffuse_n_dot_l = n.dot(l);
            c
        };
        if self.is_anisotropic() {
            c.p = anisotropy::Projections::of(self.anisotropy_t, self.anisotropy_b, v, l);
        }
        if self.has_coat_normal() {
            c.coat = Some(clearcoat::CoatCosines::of(self.coat_normal, v, l));
        }
        c
    }

    /// Whether the coat has a normal of its own.
    #[inline]
    fn has_coat_normal(&self) -> bool {
        self.coat > 0.0 && self.coat_normal != Vec3::ZERO
    }

    /// The coat's normal: its own, or the shading normal `n`.
    #[inline]
    fn coat_normal_or(&self, n: Vec3) -> Vec3 {
        if self.has_coat_normal() {
            self.coat_normal
        } else {
            n
        }
    }

    /// The normal the specular lobes use: [`Self::specular_normal`], or the shading normal
    /// `n` where there is none.
    #[inline]
    pub fn specular_normal_or(&self, n: Vec3) -> Vec3 {
        if self.specular_normal == Vec3::ZERO {
            n
        } else {
            self.specular_normal
        }
    }

    /// The lobes at a hit seen from unit `v` with geometric normal `ng` and shading normal
    /// `ns` (both on `v`'s side): the specular lobes get [`specular_normal`]'s corrected
    /// normal where `ns`'s mirror direction would go below the surface. Stretched
    /// (anisotropic) lobes keep their frame about `ns`.
    #[inline]
    pub fn with_valid_specular_normal(mut self, ng: Vec3, v: Vec3, ns: Vec3) -> GltfLobes {
        self.specular_normal = Vec3::ZERO;
        if !self.is_anisotropic() {
            let n = specular_normal::valid_specular_normal(ng, v, ns);
            if n != ns {
                self.specular_normal = n;
            }
        }
        self
    }

    /// Whether the base specular lobe is stretched (`KHR_materials_anisotropy`).
    #[inline]
    pub fn is_anisotropic(&self) -> bool {
        self.anisotropy > 0.0
    }

    /// The lobes with their anisotropy frame at a hit: strength `strength`, direction T (unit,
    /// in the tangent plane of the shading normal `n`), B = N × T. α_t and α_b follow from
    /// the roughness ([`anisotropy::roughnesses`]); a strength of 0 leaves the lobes isotropic.
    #[inline]
    pub fn oriented(mut self, n: Vec3, t: Vec3, strength: f32) -> GltfLobes {
        self.view = None;
        let s = strength.clamp(0.0, 1.0);
        if s <= 0.0 || !t.is_finite() {
            self.anisotropy = 0.0;
            return self;
        }
        let (at, ab) = anisotropy::roughnesses(self.roughness * self.roughness, s);
        self.anisotropy = s;
        self.alpha_t = at;
        self.alpha = ab;
        self.anisotropy_t = t;
        self.anisotropy_b = n.cross(t);
        self
    }

    /// The isotropic roughness standing in for a stretched lobe's in its albedo tables: that of
    /// α = √(α_t α_b).
    #[inline]
    fn albedo_roughness(&self) -> f32 {
        if self.is_anisotropic() {
            (self.alpha_t * self.alpha).sqrt().sqrt()
        } else {
            self.roughness
        }
    }

    /// D and Vis of the base specular lobe.
    #[inline]
    fn base_terms(&self, c: &Cosines) -> (f32, f32) {
        if self.is_anisotropic() {
            let (at, ab) = (self.alpha_t, self.alpha);
            (
                anisotropy::distribution(c.n_dot_h, &c.p, at, ab),
                anisotropy::visibility(c.n_dot_l, c.n_dot_v, &c.p, at, ab),
            )
        } else {
            let a2 = self.alpha * self.alpha;
            (
                distribution(c.n_dot_h, a2),
                visibility(c.n_dot_l, c.n_dot_v, a2),
            )
        }
    }

    /// The density of the base lobe's visible-normal sampling for `c`.
    #[inline]
    fn base_pdf(&self, c: &Cosines) -> f32 {
        if self.is_anisotropic() {
            anisotropy::reflection_pdf(c.n_dot_v, c.n_dot_h, &c.p, self.alpha_t, self.alpha)
        } else {
            reflection_pdf(c.n_dot_v, c.n_dot_h, self.alpha * self.alpha)
        }
    }

    /// The Fresnel-weighted specular colour of the base layer at V·H: (1 − m)·w·F_d + m·F_metal.
    #[inline]
    pub fn specular_fresnel(&self, v_dot_h: f32) -> Vec3 {
        let (fd, fm) = self.fresnel_parts(v_dot_h);
        fd + fm
    }

    /// The base layer's Fresnel at V·H in its two weighted parts: the dielectric's
    /// (1 − m)·w·F_d and the metal's m·F_metal.
    #[inline]
    fn fresnel_parts(&self, v_dot_h: f32) -> (Vec3, Vec3) {
        let fd = self.dielectric_fresnel(v_dot_h);
        let fm = self.film(schlick(self.base, 1.0, v_dot_h), self.film_metal);
        (
            fd * ((1.0 - self.metallic) * self.specular_weight),
            fm * self.metallic,
        )
    }

    /// The dielectric's Fresnel at cos θ, F(F0, 1, cos θ), under the film where there is one.
    #[inline]
    fn dielectric_fresnel(&self, cos: f32) -> Vec3 {
        self.film(schlick(self.f0, 1.0, cos), self.film_dielectric)
    }

    /// `f` under the thin film: mix(f, R_film, iridescence), R_film the film's reflectance
    /// over `film` (the dielectric's or the metal's, [`GltfLobes::seen_from`]).
    #[inline]
    fn film(&self, f: Vec3, film: Vec3) -> Vec3 {
        if self.iridescence <= 0.0 {
            return f;
        }
        f.lerp(film, self.iridescence)
    }

    /// The lobes as seen from a view at `n_dot_v`: the thin film's reflectance
    /// ([`iridescence::fresnel`]) over the dielectric and the metal, and the view's
    /// [`ViewTerms`], worked out once.
    #[inline]
    pub fn seen_from(mut self, n_dot_v: f32) -> GltfLobes {
        if self.iridescence > 0.0 {
            let film = |f0: Vec3| {
                iridescence::fresnel(
                    1.0,
                    self.iridescence_ior,
                    n_dot_v.clamp(0.0, 1.0),
                    self.iridescence_thickness,
                    f0,
                )
            };
            // Only the parts the material has.
            if self.metallic < 1.0 {
                self.film_dielectric = film(self.f0);
            }
            if self.metallic > 0.0 {
                self.film_metal = film(self.base);
            }
        }
        // Keyed by N·V as the lights' cosines have it ([`Cosines::of`]); a caller whose N·V
        // differs gets the terms worked out afresh.
        let key = n_dot_v.max(1e-4);
        self.view = None;
        self.view = Some(ViewTerms {
            n_dot_v: key,
            rest: self.dielectric_rest(key),
            compensation: self.compensation(key),
        });
        self
    }

    /// What the dielectric's specular layer leaves to what lies beneath it (diffuse and
    /// transmission) seen at N·V: 1 − w·E_F(μ)·(1 + F0 (1/E(μ) − 1)), the layer's albedo
    /// with its Fresnel inside the integral ([`ggx::fresnel_albedo`]) and compensated for
    /// multiple scattering as its lobe is, so that a white dielectric reflects and passes on
    /// all the light at every angle. (F(N·V)·E(μ) in its place takes too much at grazing
    /// angles: a rough dielectric seen edge-on lost a third of a white furnace.)
    #[inline]
    fn dielectric_rest(&self, n_dot_v: f32) -> f32 {
        if let Some(view) = self.view.filter(|t| t.n_dot_v == n_dot_v) {
            return view.rest;
        }
        let albedo = if self.base_is_mirror() {
            self.dielectric_fresnel(n_dot_v).max_element()
        } else {
            let r = self.albedo_roughness();
            let e = ggx::directional_albedo(n_dot_v, r);
            let f0 = self.f0.max_element();
            let schlick = ggx::fresnel_albedo(f0, n_dot_v, r);
            // The thin film's reflectance is worked out once, at N·V.
            let layer = if self.iridescence > 0.0 {
                schlick + (self.film_dielectric.max_element() * e - schlick) * self.iridescence
            } else {
                schlick
            };
            layer * (1.0 + f0 * (1.0 / e.max(0.05) - 1.0))
        };
        1.0 - self.specular_weight * albedo.min(1.0)
    }

    /// The coat's Fresnel at V·H, times its amount.
    #[inline]
    fn coat_fresnel(&self, v_dot_h: f32) -> f32 {
        if self.coat > 0.0 {
            self.coat * clearcoat::fresnel(v_dot_h)
        } else {
            0.0
        }
    }

    /// The base specular lobe's multiple-scattering compensation at N·V, per part
    /// ([`ggx::energy_compensation`] with each part's F0 at normal incidence).
    #[inline]
    fn compensation(&self, n_dot_v: f32) -> Compensation {
        if let Some(view) = self.view.filter(|t| t.n_dot_v == n_dot_v) {
            return view.compensation;
        }
        let r = self.albedo_roughness();
        Compensation {
            dielectric: ggx::energy_compensation(self.f0, n_dot_v, r),
            metal: ggx::energy_compensation(self.base, n_dot_v, r),
        }
    }

    /// The base lobe's Fresnel at V·H ([`GltfLobes::specular_fresnel`]) and the same with
    /// each part's multiple-scattering compensation: (1 − m)·w·F_d·c_d + m·F_metal·c_m.
    #[inline]
    fn compensated_fresnel(&self, v_dot_h: f32, c: Compensation) -> (Vec3, Vec3) {
        let (fd, fm) = self.fresnel_parts(v_dot_h);
        (fd + fm, fd * c.dielectric + fm * c.metal)
    }

    /// Whether there is a sheen.
    #[inline]
    fn has_sheen(&self) -> bool {
        self.sheen_color.max_element() > 0.0
    }

    /// What the sheen leaves to the base seen at N·V and lit from N·L (1 without a sheen).
    #[inline]
    fn sheen_scaling(&self, n_dot_v: f32, n_dot_l: f32) -> f32 {
        if self.has_sheen() {
            sheen::scaling(self.sheen_color, self.sheen_roughness, n_dot_v, n_dot_l)
        } else {
            1.0
        }
    }

    /// Whether the base specular lobe is a mirror.
    #[inline]
    pub fn base_is_mirror(&self) -> bool {
        self.roughness < MIRROR_ROUGHNESS && !self.is_anisotropic()
    }

    /// Whether the coat is a mirror.
    #[inline]
    fn coat_is_mirror(&self) -> bool {
        self.coat_roughness < MIRROR_ROUGHNESS
    }

    /// f·(N·L) for a light along unit `l` seen from `v` about `n`, each lobe apart. Mirror
    /// lobes give nothing here (the reflection child carries them).
    #[inline]
    pub fn eval(&self, c: &Cosines) -> Eval {
        if c.n_dot_l <= 0.0 && c.diffuse_n_dot_l <= 0.0 {
            return self.through(c);
        }
        let cc = c.about_coat();
        let under_coat = (1.0 - self.coat_fresnel(cc.n_dot_v)) * self.opacity;
        // Where the specular normal differs, a light can be above one normal only.
        let mut out = if c.diffuse_n_dot_l < 0.0 {
            self.through(c)
        } else {
            Eval::default()
        };
        if self.has_sheen() && c.n_dot_l > 0.0 {
            out.sheen = self.sheen_color
                * (sheen::white(c.n_dot_l, c.n_dot_v, c.n_dot_h, self.sheen_roughness)
                    * under_coat);
        }
        let l_above = if c.n_dot_l > 0.0 {
            c.n_dot_l
        } else {
            c.diffuse_n_dot_l
        };
        let beneath = under_coat * self.sheen_scaling(c.n_dot_v, l_above);
        out.diffuse = lambert::lambert(self.diffuse_color)
            * ((1.0 - self.metallic)
                * (1.0 - self.transmission)
                * (1.0 - self.diffuse_transmission)
                * self.dielectric_rest(c.n_dot_v))
            * c.diffuse_n_dot_l.max(0.0)
            * beneath;
        if !self.base_is_mirror() && c.n_dot_l > 0.0 {
            (out.d, out.vis) = self.base_terms(c);
            let f;
            (out.f, f) = self.compensated_fresnel(c.v_dot_h, self.compensation(c.n_dot_v));
            out.specular = f * (out.d * out.vis * c.n_dot_l * beneath);
        }
        if self.coat > 0.0 && !self.coat_is_mirror() && cc.n_dot_l > 0.0 {
            let a2 = self.coat_alpha * self.coat_alpha;
            let coat = self.coat_fresnel(c.v_dot_h)
                * distribution(cc.n_dot_h, a2)
                * visibility(cc.n_dot_l, cc.n_dot_v, a2)
                * cc.n_dot_l
                * self.opacity;
            out.specular += Vec3::splat(coat);
        }
        out
    }

    /// Whether light from behind the surface goes through it (diffuse transmission).
    #[inline]
    pub fn lit_from_behind(&self) -> bool {
        self.diffuse_transmission > 0.0 && self.opacity > 0.0
    }

    /// f·|N·L| for a light behind the surface (N·L < 0): the diffuse transmission's
    /// c_dt/π · dt, under what the layers above (specular, sheen, coat) leave at N·V.
    #[inline]
    fn through(&self, c: &Cosines) -> Eval {
        if !(self.lit_from_behind() && c.diffuse_n_dot_l < 0.0) {
            return Eval::default();
        }
        let layers = (1.0 - self.coat_fresnel(c.about_coat().n_dot_v))
            * self.opacity
            * self.sheen_scaling(c.n_dot_v, c.n_dot_v)
            * self.dielectric_rest(c.n_dot_v);
        Eval {
            diffuse: lambert::lambert(self.diffuse_transmission_color)
                * ((1.0 - self.metallic)
                    * (1.0 - self.transmission)
                    * self.diffuse_transmission
                    * layers
                    * -c.diffuse_n_dot_l),
            ..Eval::default()
        }
    }

    /// The probability the reflection child samples the coat rather than the base lobe.
    #[inline]
    fn coat_probability(&self, n_dot_v: f32) -> f32 {
        if self.coat <= 0.0 {
            return 0.0;
        }
        let coat = self.coat_fresnel(n_dot_v);
        let base = self.specular_fresnel(n_dot_v).max_element() * (1.0 - coat);
        if coat + base <= 0.0 {
            0.5
        } else {
            (coat / (coat + base)).clamp(0.1, 0.9)
        }
    }

    /// The density (per solid angle) with which [`Self::sample_reflection`] picks `l`, for
    /// weighing it against the environment's samples; 0 for mirror lobes.
    #[inline]
    pub fn reflection_pdf(&self, c: &Cosines) -> f32 {
        let pc = self.coat_probability(c.n_dot_v);
        let mut p = 0.0;
        if !self.base_is_mirror() {
            p += (1.0 - pc) * self.base_pdf(c);
        }
        if pc > 0.0 && !self.coat_is_mirror() {
            let a2 = self.coat_alpha * self.coat_alpha;
            let cc = c.about_coat();
            p += pc * reflection_pdf(cc.n_dot_v, cc.n_dot_h, a2);
        }
        p
    }

    /// The reflection child: a direction of the specular lobes seen from unit `v` about the
    /// shading normal `n`, from the uniform numbers `u` (and `pick` choosing between the coat
    /// and the base), and the child's coefficient f·(N·L)/p — F·G₂/G₁ for one rough lobe, F(N·V)
    /// along the mirror direction for a smooth one. `None` below the horizon.
    pub fn sample_reflection(
        &self,
        n: Vec3,
        v: Vec3,
        u: (f32, f32),
        pick: f32,
    ) -> Option<Reflection> {
        let n = self.specular_normal_or(n);
        let n_dot_v = n.dot(v).max(1e-4);
        let pc = self.coat_probability(n_dot_v);
        let coat = pick < pc;
        let (mirror, alpha) = if coat {
            (self.coat_is_mirror(), self.coat_alpha)
        } else {
            (self.base_is_mirror(), self.alpha)
        };
        let nc = self.coat_normal_or(n);
        let coat_n_dot_v = nc.dot(v).max(1e-4);
        if mirror {
            // A delta lobe: its own Fresnel at N·V, over the chance it was picked.
            let dir = if coat {
                2.0 * coat_n_dot_v * nc - v
            } else {
                2.0 * n_dot_v * n - v
            };
            if coat && dir.dot(n) <= 0.0 {
                return None;
            }
            let coat_f = self.coat_fresnel(coat_n_dot_v);
            let w = if coat {
                Vec3::splat(coat_f) / pc
            } else {
                self.specular_fresnel(n_dot_v)
                    * ((1.0 - coat_f) * self.sheen_scaling(n_dot_v, n_dot_v))
                    / (1.0 - pc)
            };
            return Some(Reflection {
                dir,
                weight: w * self.opacity,
                pdf: f32::INFINITY,
            });
        }
        // The lobe's own frame: the coat's about its normal, the base's along its anisotropy.
        let (t, b, ax, nf, nf_dot_v) = if coat {
            let (t, b) = ggx::frame(nc);
            (t, b, alpha, nc, coat_n_dot_v)
        } else if self.is_anisotropic() {
            (
                self.anisotropy_t,
                self.anisotropy_b,
                self.alpha_t,
                n,
                n_dot_v,
            )
        } else {
            let (t, b) = ggx::frame(n);
            (t, b, alpha, n, n_dot_v)
        };
        let vl = Vec3::new(v.dot(t), v.dot(b), nf_dot_v);
        let hl = anisotropy::sample_visible_normal(
            vl,
            ax.max(MIN_ALPHA),
            alpha.max(MIN_ALPHA),
            u.0,
            u.1,
        );
        let h = t * hl.x + b * hl.y + nf * hl.z;
        let dir = 2.0 * v.dot(h) * h - v;
        let c = self.cosines(n, v, dir);
        if c.n_dot_l <= 0.0 {
            return None;
        }
        let pdf = self.reflection_pdf(&c);
        if pdf.is_nan() || pdf <= 0.0 {
            return None;
        }
        let mut f = self.eval(&c).specular;
        // A mirror lobe beside the sampled one has no density here and adds nothing.
        if pc <= 0.0 || pc >= 1.0 {
            f = f.max(Vec3::ZERO);
        }
        Some(Reflection {
            dir,
            weight: f / pdf,
            pdf,
        })
    }

    /// The weight of the refraction child seen at N·V: the transmitted share of the
    /// dielectric, (1 − m) · transmission · (1 − w·max(F_d)) · base, under the coat.
    #[inline]
    pub fn transmitted(&self, n_dot_v: f32) -> Vec3 {
        self.base * self.transmitted_share(n_dot_v)
    }

    /// [`GltfLobes::transmitted`] without the base colour's tint: what a ray that cannot
    /// leave (total internal reflection) reflects instead, untinted, since no light crossed
    /// the surface.
    #[inline]
    pub fn transmitted_share(&self, n_dot_v: f32) -> f32 {
        let coat_f = self.coat_fresnel(n_dot_v);
        (1.0 - self.metallic)
            * self.transmission
            * self.dielectric_rest(n_dot_v)
            * (1.0 - coat_f)
            * self.sheen_scaling(n_dot_v, n_dot_v)
            * self.opacity
    }

    /// Whether a light can shade the hit at all (a diffuse lobe, or a specular lobe that is
    /// not a mirror): otherwise no shadow ray is worth tracing.
    #[inline]
    pub fn lit_by_lights(&self) -> bool {
        let diffuse = self.diffuse_albedo().max_element() > 0.0;
        let specular = !self.base_is_mirror()
            && (self.specular_weight > 0.0 || self.metallic > 0.0)
            && self.opacity > 0.0;
        let coat = self.coat > 0.0 && !self.coat_is_mirror();
        diffuse || specular || coat || (self.has_sheen() && self.opacity > 0.0)
    }

    /// The diffuse albedo the environment's diffuse share is weighted by in `explain`.
    #[inline]
    pub fn diffuse_albedo(&self) -> Vec3 {
        self.diffuse_color * ((1.0 - self.metallic) * (1.0 - self.transmission) * self.opacity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The albedo tables the renderer reads are the ones their formulas give, bit for bit.
    /// `RAYTREE_WRITE_ALBEDO_TABLES=1 cargo test --release --lib albedo_tables` rewrites
    /// `albedo_tables.rs` after a formula changes.
    #[test]
    fn the_embedded_albedo_tables_are_what_their_formulas_give() {
        let (ggx_table, schlick_table) = ggx::compute_albedo_tables();
        let sheen_table = sheen::compute_albedo_table();
        if std::env::var_os("RAYTREE_WRITE_ALBEDO_TABLES").is_some() {
            let rows = |t: &[f32]| {
                t.chunks(8)
                    .map(|c| {
                        let v: Vec<String> = c.iter().map(|x| format!("{x:?}")).collect();
                        format!("    {},\n", v.join(", "))
                    })
                    .collect::<String>()
            };
            let text = format!(
                "//! The directional-albedo tables of the GGX and sheen lobes, generated from\n\
                 //! `ggx::compute_albedo_tables` and `sheen::compute_albedo_table` by\n\
                 //! `RAYTREE_WRITE_ALBEDO_TABLES=1 cargo test --release --lib albedo_tables`\n\
                 //! (a test checks they match bit for bit). Embedded so that no render waits\n\
                 //! for them.\n\n\
                 // Generated numbers, some near named constants by chance.\n\
                 #![allow(clippy::approx_constant)]\n\n\
                 /// E(μ, roughness) of the GGX lobe: [`super::ggx::directional_albedo`].\n\
                 #[rustfmt::skip]\n\
                 pub(super) static GGX: [f32; {}] = [\n{}];\n\n\
                 /// E₅(μ, roughness) of the GGX lobe: [`super::ggx::fresnel_albedo`].\n\
                 #[rustfmt::skip]\n\
                 pub(super) static GGX_SCHLICK: [f32; {}] = [\n{}];\n\n\
                 /// E(μ, roughness) of a white sheen: [`super::sheen::albedo`].\n\
                 #[rustfmt::skip]\n\
                 pub(super) static SHEEN: [f32; {}] = [\n{}];\n",
                ggx_table.len(),
                rows(&ggx_table),
                schlick_table.len(),
                rows(&schlick_table),
                sheen_table.len(),
                rows(&sheen_table)
            );
            let path = concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/src/render/bsdf/albedo_tables.rs"
            );
            std::fs::write(path, text).unwrap();
            return;
        }
        let same = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        assert!(
            same(&ggx_table, &albedo_tables::GGX),
            "GGX table out of date"
        );
        assert!(
            same(&schlick_table, &albedo_tables::GGX_SCHLICK),
            "GGX Schlick table out of date"
        );
        assert!(
            same(&sheen_table, &albedo_tables::SHEEN),
            "sheen table out of date"
        );
    }

    fn white_lambert() -> GltfLobes {
        GltfLobes {
            base: Vec3::ONE,
            diffuse_color: Vec3::ONE,
            roughness: 1.0,
            alpha: 1.0,
            f0: Vec3::splat(0.04),
            specular_weight: 0.0,
            opacity: 1.0,
            ..GltfLobes::default()
        }
    }

    /// What `m` seen at N·V = `nv` reflects of a uniform white sky (every lobe, the largest
    /// channel), by an n × n quadrature over the hemisphere.
    fn albedo_by_quadrature(m: &GltfLobes, nv: f32, n: usize) -> f64 {
        let v = Vec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
        ggx::hemisphere_quadrature(n, n, |l| {
            let e = m.eval(&Cosines::of(Vec3::Z, v, l));
            (e.diffuse + e.specular + e.sheen).max_element()
        })
    }

    /// The furnace by quadrature: a white material with no specular reflects exactly the
    /// uniform sky; with specular it never reflects more than it receives.
    #[test]
    fn albedo_is_one_without_specular_and_at_most_one_with_it() {
        let albedo = |m: &GltfLobes, nv: f32| albedo_by_quadrature(m, nv, 300);
        let m = white_lambert();
        for nv in [0.2, 0.6, 1.0] {
            let a = albedo(&m, nv);
            assert!((a - 1.0).abs() < 0.005, "N·V {nv}: {a}");
        }
        for (metallic, roughness) in [(0.0, 0.3), (0.0, 1.0), (1.0, 0.3), (1.0, 1.0), (0.5, 0.6)] {
            let m = GltfLobes {
                metallic,
                roughness,
                alpha: roughness * roughness,
                specular_weight: 1.0,
                ..white_lambert()
            };
            for nv in [0.3, 0.9] {
                let a = albedo(&m, nv);
                assert!(
                    a <= 1.01 && a > 0.5,
                    "m {metallic} r {roughness} N·V {nv}: {a}"
                );
            }
        }
    }

    /// A white rough dielectric loses no light at any angle: what its specular layer
    /// reflects (Fresnel inside the integral) is what it takes from the diffuse beneath.
    /// Taking F(N·V)·E(μ) instead took too much at grazing angles (a white dielectric of
    /// roughness 1 seen at N·V = 0.1 reflected 0.55 of a white furnace).
    #[test]
    fn a_white_dielectric_reflects_all_the_light_at_every_angle() {
        let albedo = |m: &GltfLobes, nv: f32| albedo_by_quadrature(m, nv, 400);
        // Rough enough for the quadrature to resolve the lobe at grazing angles.
        for roughness in [0.5, 0.75, 1.0] {
            let m = GltfLobes {
                roughness,
                alpha: roughness * roughness,
                specular_weight: 1.0,
                ..white_lambert()
            };
            for nv in [0.05, 0.1, 0.3, 0.6, 0.95] {
                let a = albedo(&m, nv);
                assert!((a - 1.0).abs() < 0.02, "r {roughness} N·V {nv}: {a}");
            }
        }
    }

    /// The Fresnel-weighted albedo of the lobe from its two tables is the integral of
    /// F(V·H)·D·Vis·(N·L) by quadrature over the hemisphere.
    #[test]
    fn the_fresnel_albedo_is_the_integral_of_the_fresnel_weighted_lobe() {
        // Rough enough for a 600² quadrature to resolve the lobe at N·V = 0.1.
        for roughness in [0.5f32, 0.75, 1.0] {
            let a2 = (roughness * roughness).powi(2);
            for f0 in [0.04f32, 0.5] {
                for nv in [0.1f32, 0.5, 0.9] {
                    let v = Vec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
                    let want = ggx::hemisphere_quadrature(600, 600, |l| {
                        let h = (v + l).normalize();
                        let f = schlick(Vec3::splat(f0), 1.0, v.dot(h)).x;
                        f * distribution(h.z, a2) * visibility(l.z, nv, a2) * l.z
                    });
                    let got = ggx::fresnel_albedo(f0, nv, roughness);
                    assert!(
                        (f64::from(got) - want).abs() < 0.005,
                        "r {roughness} F0 {f0} N·V {nv}: {got} against {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_smooth_lobe_reflects_along_the_mirror_direction_by_its_fresnel() {
        let m = GltfLobes {
            metallic: 1.0,
            roughness: 0.0,
            alpha: 0.0,
            base: Vec3::new(0.9, 0.6, 0.3),
            ..white_lambert()
        };
        let v = Vec3::new(0.6, 0.0, 0.8);
        let r = m.sample_reflection(Vec3::Z, v, (0.3, 0.7), 0.5).unwrap();
        assert!((r.dir - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-5);
        assert!((r.weight - schlick(m.base, 1.0, 0.8)).length() < 1e-5);
        // A smooth lobe gives point lights nothing (the child carries it).
        let e = m.eval(&Cosines::of(Vec3::Z, v, Vec3::new(-0.6, 0.0, 0.8)));
        assert_eq!(e.specular, Vec3::ZERO);
    }

    /// A thin film changes a metal's Fresnel to mix(F, R_film(N·V), iridescence), and a
    /// film of no amount leaves it as it was.
    #[test]
    fn a_film_mixes_its_reflectance_into_the_fresnel() {
        let metal = GltfLobes {
            metallic: 1.0,
            base: Vec3::new(0.9, 0.7, 0.4),
            iridescence: 0.75,
            iridescence_ior: 1.3,
            iridescence_thickness: 450.0,
            ..white_lambert()
        };
        let seen = metal.seen_from(0.8);
        let film = iridescence::fresnel(1.0, 1.3, 0.8, 450.0, metal.base);
        let want = schlick(metal.base, 1.0, 0.6).lerp(film, 0.75);
        assert!((seen.specular_fresnel(0.6) - want).abs().max_element() < 1e-6);
        let bare = GltfLobes {
            iridescence: 0.0,
            ..metal
        }
        .seen_from(0.8);
        assert_eq!(bare.specular_fresnel(0.6), schlick(metal.base, 1.0, 0.6));
    }

    /// A coat with a normal of its own reflects about that normal: its highlight for a view
    /// along N moves to the mirror direction about the coat's normal, and the base's lobe
    /// (a Lambert here) does not move with it.
    #[test]
    fn a_coat_reflects_about_its_own_normal() {
        let tilt = Vec3::new(0.2, 0.0, 1.0).normalize();
        let m = GltfLobes {
            coat: 1.0,
            coat_roughness: 0.2,
            coat_alpha: 0.04,
            coat_normal: tilt,
            ..white_lambert()
        };
        let v = Vec3::Z;
        let mirror = 2.0 * v.dot(tilt) * tilt - v;
        let coat_at = |l: Vec3| {
            let c = m.cosines(Vec3::Z, v, l);
            m.eval(&c).specular.x
        };
        assert!(
            coat_at(mirror) > 5.0 * coat_at(Vec3::Z),
            "{} {}",
            coat_at(mirror),
            coat_at(Vec3::Z)
        );
        let flat = GltfLobes {
            coat_normal: Vec3::ZERO,
            ..m
        };
        let e = flat.eval(&flat.cosines(Vec3::Z, v, Vec3::Z));
        assert!(e.specular.x > coat_at(Vec3::Z));
        // Sampled reflections of the coat spread about its normal.
        let mut mean = Vec3::ZERO;
        for k in 0..64 {
            let u = ((k % 8) as f32 / 8.0 + 0.0625, (k / 8) as f32 / 8.0 + 0.0625);
            if let Some(r) = m.sample_reflection(Vec3::Z, v, u, 0.0) {
                mean += r.dir;
            }
        }
        assert!(mean.normalize().dot(mirror) > 0.99, "{}", mean.normalize());
    }

    /// A normal map's bevel tilted away from a grazing view: without the correction the
    /// mirror child of a smooth metal would leave through the surface (and be dropped). With
    /// it the child stays above the surface and a rough lobe's highlight is found there, while
    /// the diffuse lobe still shades with the bent normal.
    #[test]
    fn a_bent_normal_tilted_from_the_view_still_reflects_above_the_surface() {
        let ng = Vec3::Z;
        let v = Vec3::new(0.9, 0.0, 0.3).normalize();
        let ns = Vec3::new(-0.6, 0.0, 0.8).normalize();
        assert!((2.0 * ns.dot(v) * ns - v).dot(ng) < 0.0);
        let metal = GltfLobes {
            metallic: 1.0,
            roughness: 0.0,
            alpha: 0.0,
            ..white_lambert()
        };
        let fixed = metal.with_valid_specular_normal(ng, v, ns);
        assert_ne!(fixed.specular_normal, Vec3::ZERO);
        let r = fixed
            .sample_reflection(ns, v, (0.5, 0.5), 0.5)
            .expect("a mirror child");
        assert!(r.dir.dot(ng) > 0.0, "{}", r.dir);
        assert!(r.dir.dot(ng) < 0.02, "just above the horizon: {}", r.dir);
        // The uncorrected lobe's mirror goes below the surface.
        let bare = metal
            .sample_reflection(ns, v, (0.5, 0.5), 0.5)
            .expect("a child");
        assert!(bare.dir.dot(ng) < 0.0);
        // The diffuse lobe keeps the bent normal: a light along it is lit fully, one along
        // the corrected normal at their cosine.
        let plastic = GltfLobes {
            specular_weight: 1.0,
            roughness: 0.5,
            alpha: 0.25,
            ..white_lambert()
        }
        .with_valid_specular_normal(ng, v, ns);
        let n = plastic.specular_normal;
        let along_bent = plastic.cosines(ns, v, ns);
        assert!((along_bent.diffuse_n_dot_l - 1.0).abs() < 1e-6);
        assert!((along_bent.n_dot_l - n.dot(ns)).abs() < 1e-6);
        // A light above the bent normal but below the corrected one still lights the
        // diffuse lobe.
        let l = (ns - n * 1.05 * n.dot(ns)).normalize();
        let c = plastic.cosines(ns, v, l);
        if c.diffuse_n_dot_l > 0.0 && c.n_dot_l <= 0.0 {
            let e = plastic.eval(&c);
            assert!(e.diffuse.x > 0.0 && e.specular == Vec3::ZERO);
        }
        // Stretched lobes keep their frame.
        let brushed = GltfLobes {
            anisotropy: 0.5,
            ..metal
        };
        assert_eq!(
            brushed
                .with_valid_specular_normal(ng, v, ns)
                .specular_normal,
            Vec3::ZERO
        );
    }

    /// With the transmission the diffuse lobe gives way to the refracted child.
    #[test]
    fn transmission_moves_the_diffuse_share_to_the_refracted_child() {
        let glass = GltfLobes {
            transmission: 1.0,
            specular_weight: 1.0,
            roughness: 0.0,
            alpha: 0.0,
            ..white_lambert()
        };
        let e = glass.eval(&Cosines::of(Vec3::Z, Vec3::Z, Vec3::Z));
        assert_eq!(e.diffuse, Vec3::ZERO);
        let t = glass.transmitted(1.0);
        assert!((t.x - 0.96).abs() < 1e-5, "{t}");
    }
}

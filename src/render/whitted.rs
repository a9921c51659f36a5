//! The Whitted ray tree of the course notes, evaluated bottom-up.
//!
//! Each node is a surface hit. Its intensity is the local Phong term
//! I = ka Ia + Σi f(di) Ili [kd (N·Li) + ks (V·Ri)^ns], with a shadow ray per light (Ili = 0, or
//! the transmittance with `--shadows transmit`, when something lies between the point and light
//! i), plus what comes up the edges from its two children: the reflection ray along
//! R = u − 2(u·N)N, scaled by kr, and the refraction ray along
//! T = (ηi/ηr) u − (cos θr − (ηi/ηr) cos θi) N, scaled by kt; each child's intensity is
//! attenuated by f(d) of the edge's length d. A ray that hits nothing takes the background
//! (f = 1), a ray that hits a light source (an emissive surface) takes its emission; both end
//! the branch, as does the maximum depth, and a branch whose weight (the product of the k·f
//! along the path) falls below the cutoff. The pixel is the root's intensity.
//!
//! The same code evaluates every pixel of a render and the one pixel `explain` prints: an
//! [`Observer`] receives each node, and the renderer's observer does nothing (compiled out).
//! Trees start eight at a time ([`Integrator::sample_packet`]): the roots of a camera packet
//! are shaded first so their shadow rays can go to the accelerator as one packet per light;
//! everything below a root is traced ray by ray.

use glam::Vec3;

use super::bsdf::{Eval, GltfLobes};
use super::environment_mips::EnvironmentMips;
use super::hit_material;
use super::lights::emitters::EmitterLights;
use super::lights::environment::EnvironmentLights;
use super::lights::{Attenuation, LightSample, RenderLight};
use super::optics::{
    offset_by_error_bound, offset_ray_origin, reflect, refract, schlick, schlick_r0,
};
use super::phong::{any_positive, PhongTerms};
use super::plan::{EffectsPlan, Shading as ShadingModel, ShadowMode, TextureFilter};
use super::ray_cone::RayCone;
use super::sequence::SampleSeed;
use super::surface::{PreparedScene, SurfaceHit};
use super::texture_mips::{Texels, TextureMips};
use crate::accel::{lanes, Accelerator, Hit, LaneMask, Ray, Rays8};

mod emitters;
mod gltf_children;
mod local;
mod mis;
mod sky;
mod terminator;
pub use emitters::EmitterTerm;
use local::Local;
pub use sky::SkyTerm;

/// Settings of the ray tree.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceSettings {
    /// Deepest level of the tree: 0 is ray casting with local shading only.
    pub max_depth: u32,
    /// Children whose weight (product of the kr/kt·f(d) from the root) would fall below this
    /// are not traced; 0 traces every branch to `max_depth`.
    pub cutoff: f32,
    /// Schlick-Fresnel weights instead of the constant kr, kt of the notes.
    pub fresnel: bool,
    /// How semi-transparent surfaces shade shadow rays.
    pub shadows: ShadowMode,
    /// Ambient intensity Ia.
    pub ambient: Vec3,
    /// Intensity of rays that leave the scene (where the scene has no environment map, and for
    /// camera rays when `camera_sees_environment` is off).
    pub background: Vec3,
    /// Whether camera rays that miss show the scene's environment map (off when a background
    /// colour is given for them: `--background`); rays below the root always see it.
    pub camera_sees_environment: bool,
    /// f(d) along the tree's edges.
    pub edge_attenuation: Attenuation,
    /// How far spawned rays (shadow, reflection, refraction, past cut-outs) start from their
    /// surface.
    pub ray_offset: RayOffset,
    /// What shades glTF materials: the glTF BRDF or the seed's Phong.
    pub shading: ShadingModel,
    /// Directions drawn from the scene's environment map per hit to light it, each with its
    /// shadow ray (K at the tree's root, K times the node's weight below it, at least 1); 0: the
    /// map lights nothing.
    pub environment_lights: u32,
    /// Points drawn on the emitting surfaces of glTF materials per hit to light it, each with
    /// its shadow ray (counted as `environment_lights` is); 0: emission lights nothing (it is
    /// still seen).
    pub emitter_samples: u32,
    /// How colour textures are read: over the ray's footprint or bilinearly at the hit.
    pub texture_filter: TextureFilter,
}

/// How spawned rays start off their surface, always along the geometric normal on the side
/// they leave into.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RayOffset {
    /// By a bound on the hit point's rounding error and on Embree's plane test
    /// ([`SurfaceHit::offset`]): a few ULPs of the coordinates for well-shaped triangles at any
    /// scale and distance from the origin; more for triangles much larger than their points'
    /// coordinates, for slivers and for instanced meshes.
    #[default]
    ErrorBound,
    /// By 256 integer ULPs of each coordinate (Wächter & Binder, *Ray Tracing Gems* ch. 6),
    /// with a fixed step near zero scaled by the coordinates' magnitude: safe, but ~50× the
    /// error bound, which far from the origin moves contact shadows.
    Ulps,
    /// p + ε·n with a fixed ε in world units: the naive offset, for `study` to show the acne
    /// (ε too small) and leaks (too large) it gives.
    Fixed(f32),
}

impl RayOffset {
    /// The name `--ray-offset` takes: `error-bound`, `ulps`, or the number ε.
    pub fn name(&self) -> String {
        match self {
            RayOffset::ErrorBound => "error-bound".into(),
            RayOffset::Ulps => "ulps".into(),
            RayOffset::Fixed(e) if *e == 0.0 => "0".into(),
            RayOffset::Fixed(e) => format!("{e:e}"),
        }
    }
}

impl Default for TraceSettings {
    fn default() -> Self {
        TraceSettings {
            max_depth: DEFAULT_MAX_DEPTH,
            cutoff: DEFAULT_CUTOFF,
            fresnel: false,
            shadows: ShadowMode::Auto,
            ambient: Vec3::splat(DEFAULT_AMBIENT),
            background: Vec3::ZERO,
            camera_sees_environment: true,
            edge_attenuation: Attenuation::NONE,
            ray_offset: RayOffset::ErrorBound,
            shading: ShadingModel::Gltf,
            environment_lights: DEFAULT_ENVIRONMENT_LIGHTS,
            emitter_samples: DEFAULT_EMITTER_SAMPLES,
            texture_filter: TextureFilter::Footprint,
        }
    }
}

/// Default number of directions an environment map lights a hit with.
pub const DEFAULT_ENVIRONMENT_LIGHTS: u32 = 8;

/// Default number of points the emitting surfaces light a hit with.
pub const DEFAULT_EMITTER_SAMPLES: u32 = 2;

/// Default depth of the ray tree: the course notes'.
pub const DEFAULT_MAX_DEPTH: u32 = 5;

/// Default depth of the ray tree of a scene whose glTF materials transmit light (under the
/// glTF BRDF): a ray into a thick glass base, a total internal reflection or two inside it
/// and out again takes more than [`DEFAULT_MAX_DEPTH`] edges, and such paths render black at
/// 5 (GlassVaseFlowers against Cycles at 8 bounces: 28 of its pixels under 10 % of Cycles'
/// luminance at depth 5, none at 8).
pub const DEFAULT_GLASS_MAX_DEPTH: u32 = 8;

/// The depth of the tree unless one is asked for: [`DEFAULT_GLASS_MAX_DEPTH`] where a glTF
/// material of `scene` transmits (`KHR_materials_transmission`) and the glTF BRDF shades it,
/// [`DEFAULT_MAX_DEPTH`] elsewhere (MTL, the built-in scenes, `--shading phong`).
pub fn default_max_depth(scene: &crate::scene::Scene, shading: ShadingModel) -> u32 {
    let glass = shading == ShadingModel::Gltf
        && scene.materials.iter().any(|m| {
            m.pbr
                .as_ref()
                .is_some_and(|p| !p.unlit && p.transmission > 0.0)
        });
    if glass {
        DEFAULT_GLASS_MAX_DEPTH
    } else {
        DEFAULT_MAX_DEPTH
    }
}

/// Default contribution cutoff: branches that can change the pixel by less than 1/1000 of
/// their intensity are pruned.
pub const DEFAULT_CUTOFF: f32 = 1e-3;

/// Default ambient intensity Ia (grey, linear).
pub const DEFAULT_AMBIENT: f32 = 0.05;

/// Longest run of alpha cut-out holes a ray passes through before the hit counts.
const MAX_CUTOUT_SKIPS: u32 = 64;

/// The kind of a ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RayKind {
    /// From the eye through the pixel.
    Primary,
    /// Mirror direction.
    Reflection,
    /// Refracted (transmitted) direction.
    Refraction,
    /// Towards a light.
    Shadow,
}

/// Rays traced, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RayCounts {
    pub primary: u64,
    pub reflection: u64,
    pub refraction: u64,
    pub shadow: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.primary + self.reflection + self.refraction + self.shadow
    }

    /// Adds `other`.
    pub fn add(&mut self, other: &RayCounts) {
        self.primary += other.primary;
        self.reflection += other.reflection;
        self.refraction += other.refraction;
        self.shadow += other.shadow;
    }

    fn bump(&mut self, kind: RayKind) {
        match kind {
            RayKind::Primary => self.primary += 1,
            RayKind::Reflection => self.reflection += 1,
            RayKind::Refraction => self.refraction += 1,
            RayKind::Shadow => self.shadow += 1,
        }
    }
}

/// What one light gave a node.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LightTerm {
    /// The light's index in the render's lights.
    pub light: usize,
    /// Distance to the light (infinite for directional lights).
    pub distance: f32,
    /// f(d) (with range window and spot cone); 1 for lights at infinity.
    pub attenuation: f32,
    /// N·L.
    pub n_dot_l: f32,
    /// The shadow ray's result: 1 unoccluded, 0 occluded, between for transmitted light.
    pub visibility: Vec3,
    /// Whether a shadow ray was traced (not for lights behind the surface).
    pub shadow_ray: bool,
    /// kd (N·L).
    pub diffuse: Vec3,
    /// ks (V·R)^ns.
    pub specular: Vec3,
    /// f(d) Il visibility [kd (N·L) + ks (V·R)^ns] (glTF BRDF: f(d) Il visibility f (N·L)).
    pub contribution: Vec3,
    /// Under the glTF BRDF: its terms for this light (D, Vis, F; `diffuse` and `specular`
    /// above are then f·(N·L) of each lobe).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub brdf: Option<Eval>,
}

/// How a node ended or what it hit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NodeHit {
    /// Distance from the ray's origin.
    pub distance: f32,
    /// Instance index (object id − 1).
    pub instance: u32,
    /// Mesh name.
    pub mesh: String,
    /// Material name (empty: the default material).
    pub material: String,
    /// World-space point.
    pub position: Vec3,
    /// Shading normal facing the ray.
    pub normal: Vec3,
    /// Whether the ray entered the surface (hit its front side).
    pub entering: bool,
    /// How far rays spawned here start off the surface with the default error-bound offset
    /// (world units; [`SurfaceHit::offset`]).
    pub offset: f32,
}

/// One node of a pixel's ray tree, as `explain` prints it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NodeRecord {
    /// Index in the tree's node list; the root is 0.
    pub id: usize,
    /// The parent node.
    pub parent: Option<usize>,
    /// Depth: 0 for the primary ray.
    pub depth: u32,
    /// Kind of the ray that made this node.
    pub kind: RayKind,
    /// The ray.
    pub origin: Vec3,
    pub direction: Vec3,
    /// What it hit; `None`: it left the scene (background).
    pub hit: Option<NodeHit>,
    /// `background`, `light source`, or `surface`.
    pub terminal: &'static str,
    /// ka Ia (ambient occlusion applied).
    pub ambient: Vec3,
    /// What the surface emits: a term of the local intensity (or, for a surface that does
    /// nothing else, the light source's intensity).
    pub emission: Vec3,
    /// Per light.
    pub lights: Vec<LightTerm>,
    /// The environment's light (`None` where it lights nothing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sky: Option<SkyTerm>,
    /// The emitting surfaces' light (`None` where they light nothing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emitters: Option<EmitterTerm>,
    /// The glTF BRDF's lobes at the hit, when it shades the node.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lobes: Option<GltfLobes>,
    /// For a lobe-sampled reflection ray that leaves the scene: the share of the map's
    /// radiance it keeps (multiple importance sampling against the environment's samples).
    pub miss_weight: f32,
    /// For a lobe-sampled ray that hits an emitting surface: the share of its emission it
    /// keeps (multiple importance sampling against the parent's points on the emitters).
    pub emission_weight: f32,
    /// The node's own intensity: local Phong, or the background / emission of a terminal.
    pub local: Vec3,
    /// The coefficient of its edge (kr or kt after Fresnel, TIR), 1 for the root.
    pub edge_coefficient: Vec3,
    /// f(d) of its edge (1 for the root and for misses).
    pub edge_attenuation: f32,
    /// What the medium its edge crosses keeps of the light along it: e^(−σd) per channel
    /// inside an absorbing volume (`KHR_materials_volume`), 1 elsewhere.
    pub medium_transmittance: Vec3,
    /// Product of edge coefficients and attenuations from the root: what one unit of this
    /// node's intensity is worth in the pixel.
    pub weight: Vec3,
    /// The node's total: local plus what its children send up.
    pub total: Vec3,
    /// weight × local: this node's share of the pixel (the shares sum to the pixel).
    pub contribution: Vec3,
}

/// The dielectrics a ray is inside, innermost last: entering a refracting surface pushes its
/// η, leaving pops it, so the η ratio at every interface of nested media (a glass sphere in
/// water) is right. A ray from the camera starts in air (η = 1). Small and `Copy`: each branch of
/// the tree carries its own.
#[derive(Debug, Clone, Copy, Default)]
pub struct Media {
    /// (material id, η) per enclosing medium (its absorption is the material's).
    stack: [(u32, f32); MAX_NESTED_MEDIA],
    len: usize,
    /// The wavelength band the ray carries since a dispersive refraction split it (1 red, 2
    /// green, 3 blue: [`crate::render::optics::BAND_WAVELENGTHS`]); 0: all of them.
    band: u8,
}

/// Nesting depth of dielectrics that is tracked; deeper media are treated as the innermost.
pub const MAX_NESTED_MEDIA: usize = 6;

impl Media {
    /// η of the medium the ray is in (1 outside everything).
    #[inline]
    pub fn eta(&self) -> f32 {
        if self.len == 0 {
            1.0
        } else {
            self.stack[self.len - 1].1
        }
    }

    /// The material whose medium the ray is in (`None` outside everything).
    #[inline]
    pub fn innermost(&self) -> Option<u32> {
        (self.len > 0).then(|| self.stack[self.len - 1].0)
    }

    /// The media after entering material `id` of index `eta`.
    #[inline]
    pub fn entered(mut self, id: u32, eta: f32) -> Media {
        if self.len < MAX_NESTED_MEDIA {
            self.stack[self.len] = (id, eta);
            self.len += 1;
        }
        self
    }

    /// The media of a ray that carries wavelength band `band` (1–3) from here on.
    #[inline]
    pub fn with_band(mut self, band: u8) -> Media {
        self.band = band;
        self
    }

    /// The band the ray carries (0: every wavelength).
    #[inline]
    pub fn band(&self) -> u8 {
        self.band
    }

    /// η of surface `s`'s material for this ray: its own, or at the ray's band where the
    /// material disperses.
    #[inline]
    fn eta_of(&self, s: &SurfaceHit<'_>) -> f32 {
        let p = s.phong;
        match (self.band, p.pbr.map_or(0.0, |f| f.dispersion)) {
            (b @ 1..=3, d) if d > 0.0 => crate::render::optics::dispersed_eta(
                p.eta,
                d,
                crate::render::optics::BAND_WAVELENGTHS[usize::from(b - 1)],
            ),
            _ => p.eta,
        }
    }

    /// ηi and ηr across the interface of surface `s`, and the media beyond it: entering goes
    /// from the enclosing medium into the material's η, leaving from η into the medium around
    /// this one; a surface that does not refract (thin glass, dissolve) changes nothing.
    #[inline]
    pub(crate) fn across(self, s: &SurfaceHit<'_>, entering: bool) -> (f32, f32, Media) {
        let p = s.phong;
        let id = s.material_index.map_or(u32::MAX, |m| m as u32);
        if !p.refracts {
            (self.eta(), self.eta(), self)
        } else if entering {
            let eta = self.eta_of(s);
            (self.eta(), eta, self.entered(id, eta))
        } else {
            let eta = self.eta_of(s);
            let outer = self.left(id);
            (eta, outer.eta(), outer)
        }
    }

    /// The media after leaving material `id`: its innermost entry is removed. A ray that
    /// leaves a medium it never entered (it started inside) loses nothing.
    #[inline]
    pub fn left(mut self, id: u32) -> Media {
        if let Some(i) = (0..self.len).rev().find(|&i| self.stack[i].0 == id) {
            self.stack.copy_within(i + 1..self.len, i);
            self.len -= 1;
        }
        self
    }
}

/// e^(−σ·d) per channel: what light keeps of itself crossing d of a medium absorbing σ per unit
/// length (`KHR_materials_volume`: attenuationColor^(d / attenuationDistance)). An infinite σ
/// (a colour channel of 0) keeps nothing, even over d = 0.
#[inline]
pub(crate) fn beer_lambert(sigma: Vec3, distance: f32) -> Vec3 {
    let d = distance.max(0.0);
    let keep = |s: f32| if s.is_finite() { (-s * d).exp() } else { 0.0 };
    Vec3::new(keep(sigma.x), keep(sigma.y), keep(sigma.z))
}

/// The origin of a ray spawned from surface `s` into the side `n` (its geometric normal, or
/// the opposite) points to: the default offset, by the bound on the hit point's error.
#[inline]
pub(crate) fn spawn(s: &SurfaceHit<'_>, n: Vec3) -> Vec3 {
    offset_by_error_bound(s.position, n, s.offset)
}

/// The origin of a ray spawned at `p` (reached by a ray from `from`) into the side `n` points
/// to, by Wächter & Binder's integer ULPs ([`RayOffset::Ulps`]). The rounding error of `p`
/// grows with the magnitudes of the coordinates that computed it, the hit point's and the
/// incoming ray's origin, so they set the offset's scale.
#[inline]
pub(crate) fn spawn_ulps(p: Vec3, n: Vec3, from: Vec3) -> Vec3 {
    // The largest magnitude by plain comparisons: `f32::max` also orders NaNs, at several
    // instructions each (callgrind). With a NaN coordinate (no real hit has one) the scale is
    // still a number, at least the floor.
    let larger = |a: f32, b: f32| if a > b { a } else { b };
    let (m, f) = (p.abs(), from.abs());
    let scale = [m.y, m.z, f.x, f.y, f.z].into_iter().fold(m.x, larger);
    offset_ray_origin(p, n, larger(scale, f32::MIN_POSITIVE))
}

/// Which side of `s` a ray along `dir` hit (true: the front), the geometric normal on the side
/// it came from, and the shading normal turned to that side (the geometric normal where the
/// shading normal is unusable).
#[inline]
pub(crate) fn facing_normals(dir: Vec3, s: &SurfaceHit<'_>) -> (bool, Vec3, Vec3) {
    let entering = dir.dot(s.geometric_normal) < 0.0;
    let ng = if entering {
        s.geometric_normal
    } else {
        -s.geometric_normal
    };
    let mut ns = if s.shading_normal.dot(ng) < 0.0 {
        -s.shading_normal
    } else {
        s.shading_normal
    };
    if !ns.is_finite() || ns == Vec3::ZERO {
        ns = ng;
    }
    (entering, ng, ns)
}

/// The mirror direction of unit `u` about the shading normal `ns`, or about the geometric
/// normal `ng` where the shading normal's would go below the surface.
#[inline]
pub(crate) fn mirror(u: Vec3, ns: Vec3, ng: Vec3) -> Vec3 {
    let dir = reflect(u, ns);
    if dir.dot(ng) <= 0.0 {
        reflect(u, ng)
    } else {
        dir
    }
}

/// The shadow ray from `origin` towards the light of sample `ls`, stopping short of the light
/// so its own position is never an occluder.
#[inline]
pub(crate) fn shadow_ray(origin: Vec3, ls: &LightSample) -> Ray {
    Ray {
        origin,
        dir: ls.to_light,
        tmin: 0.0,
        tmax: shadow_tmax(ls.distance),
    }
}

/// Where a shadow ray towards a light at `distance` stops: just short of it (infinity for a
/// light at infinity).
#[inline]
pub(crate) fn shadow_tmax(distance: f32) -> f32 {
    if distance.is_finite() {
        distance * (1.0 - 1e-4)
    } else {
        f32::INFINITY
    }
}

/// Receives the nodes of a tree. The renderer's [`NoObserver`] is compiled out.
pub trait Observer {
    /// Whether records are built at all.
    const ENABLED: bool;
    /// Stores a record, returning its id.
    fn push(&mut self, record: NodeRecord) -> usize;
    /// The record with `id`, to fill in its total after the children.
    fn get_mut(&mut self, id: usize) -> Option<&mut NodeRecord>;
    /// The next id `push` will return.
    fn next_id(&self) -> usize;
    /// The lanes of a camera packet whose trees are evaluated, recorded and counted. `explain`
    /// traces the render's whole packet (so Embree answers exactly the render's queries: its
    /// packet kernels may round a lane differently when other lanes are active) and follows one
    /// lane; the render follows all of them.
    #[inline(always)]
    fn lanes(&self) -> LaneMask {
        0xFF
    }
}

/// Records nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    const ENABLED: bool = false;
    fn push(&mut self, _: NodeRecord) -> usize {
        0
    }
    fn get_mut(&mut self, _: usize) -> Option<&mut NodeRecord> {
        None
    }
    fn next_id(&self) -> usize {
        0
    }
}

/// Records every node of one lane's tree, for `explain`.
#[derive(Debug)]
pub struct TreeRecorder {
    /// The nodes in the order they were visited (depth first, reflection before refraction).
    pub nodes: Vec<NodeRecord>,
    /// The lane of the camera packet whose tree is recorded, as a mask.
    lane: LaneMask,
}

impl TreeRecorder {
    /// A recorder of lane `lane`'s tree; lanes are 0…7 (a packet is 4×2 pixels).
    pub fn of_lane(lane: usize) -> TreeRecorder {
        assert!(lane < 8, "a packet has 8 lanes, not {}", lane + 1);
        TreeRecorder {
            nodes: Vec::new(),
            lane: 1 << lane,
        }
    }
}

impl Observer for TreeRecorder {
    const ENABLED: bool = true;
    fn push(&mut self, mut record: NodeRecord) -> usize {
        record.id = self.nodes.len();
        self.nodes.push(record);
        self.nodes.len() - 1
    }
    fn get_mut(&mut self, id: usize) -> Option<&mut NodeRecord> {
        self.nodes.get_mut(id)
    }
    fn next_id(&self) -> usize {
        self.nodes.len()
    }
    fn lanes(&self) -> LaneMask {
        self.lane
    }
}

/// The result of a camera sample's tree.
#[derive(Debug, Clone, Copy)]
pub struct SampleResult {
    /// The pixel intensity: the root's.
    pub intensity: Vec3,
    /// The primary hit: (instance, material index or None, albedo, shading normal, distance).
    pub primary: Option<PrimaryHit>,
    /// Deepest level reached.
    pub tree_depth: u32,
}

/// What the camera ray hit, for the AOVs.
#[derive(Debug, Clone, Copy)]
pub struct PrimaryHit {
    pub instance: u32,
    pub material: Option<usize>,
    pub albedo: Vec3,
    pub normal: Vec3,
    pub distance: f32,
}

/// Evaluates ray trees over one built scene.
pub struct Integrator<'a, A> {
    pub prepared: &'a PreparedScene<'a>,
    pub accel: &'a A,
    pub lights: &'a [RenderLight],
    pub settings: &'a TraceSettings,
    pub plan: &'a EffectsPlan,
    /// The environment as a light (`None`: there is none, or it lights nothing).
    pub sky: Option<&'a EnvironmentLights>,
    /// The emitting surfaces as lights (`None`: nothing emits, or they light nothing).
    pub emitters: Option<&'a EmitterLights>,
    /// The environment map's coarser levels, which rays leaving the scene read over their
    /// cone's footprint (`None` without an environment: cones are not followed).
    pub env_mips: Option<&'a EnvironmentMips>,
    /// The textures' mip pyramids, which surfaces read over the cone's footprint (`None`
    /// where no surface is textured).
    pub texture_mips: Option<&'a TextureMips>,
    /// A camera sample's ray cone.
    pub camera_cone: RayCone,
}

/// A child edge of a node: its ray's kind, coefficient (kr or kt), the parent's weight and id,
/// and the media the child ray travels in.
#[derive(Clone, Copy)]
struct Child {
    kind: RayKind,
    k: Vec3,
    weight: Vec3,
    parent: usize,
    media: Media,
    /// How its direction was drawn: what the environment and the emitters it finds are
    /// worth.
    draw: LobeDraw,
    /// The child ray's footprint.
    cone: RayCone,
}

/// How a child ray's direction was drawn, for multiple importance sampling of what it finds
/// against the parent's light samples.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LobeDraw {
    /// What the environment's radiance is worth if the ray leaves the scene (1, or the
    /// power-heuristic weight of a lobe-sampled direction against the map's samples).
    miss_weight: f32,
    /// The density per solid angle with which the parent's specular lobes drew the direction
    /// (0: not drawn from a lobe, so the emission it finds counts whole).
    pdf: f32,
    /// The points the parent drew on the emitting surfaces (K of its emitter term; 0: none,
    /// so the emission it finds counts whole).
    emitter_points: u32,
}

impl LobeDraw {
    /// A direction no light sampling competes with: a mirror's, a refraction's, the camera's.
    const WHOLE: LobeDraw = LobeDraw {
        miss_weight: 1.0,
        pdf: 0.0,
        emitter_points: 0,
    };
}

/// What a child sends up its edge.
struct Up {
    value: Vec3,
    depth: u32,
}

/// A surface hit and the frame its node shades in, computed once per node.
#[derive(Clone, Copy)]
struct Shading<'s> {
    hit: Hit,
    surface: SurfaceHit<'s>,
    /// Whether the ray hit the surface's front side.
    entering: bool,
    /// The geometric normal on the side the ray came from.
    ng: Vec3,
    /// The shading normal, turned to `ng`'s side.
    ns: Vec3,
    /// The material's Phong terms at this hit (its textures sampled).
    c: PhongTerms,
    /// The glTF BRDF's lobes, where they shade this hit (`--shading gltf`, a lit glTF
    /// material).
    lobes: Option<GltfLobes>,
    /// α_t of the thin-walled BTDF where the lobes are a rough thin wall
    /// ([`gltf_children::frosted_alpha`]).
    frosted: Option<f32>,
    /// Whether the local term needs shadow rays: shadows are on and the surface is lit, not
    /// a light source, and has a diffuse or highlight term (without them every light's term
    /// is zero whatever a shadow ray would say).
    shadow_rays: bool,
    /// The hit point moved just off the surface on the side the ray came from ([`spawn`]):
    /// where its shadow rays and its reflection ray start.
    outside: Vec3,
    /// Where rays to lights behind the surface start (its far side), for surfaces lit from
    /// behind (diffuse transmission); `outside` elsewhere.
    behind: Vec3,
}

impl<A: Accelerator> Integrator<'_, A> {
    /// The trees of up to eight camera rays (the lanes in `active`) whose first hits are
    /// already known (from a packet query), handed to `each` lane by lane. With
    /// `shadow_packets`, the root nodes' shadow rays are traced as one 8-wide packet per light
    /// (they start close together and go to the same light, so they are coherent); the
    /// trees below the roots use single rays.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_packet<O: Observer>(
        &self,
        rays: &[Ray; 8],
        hits: &[Option<Hit>; 8],
        active: LaneMask,
        shadow_packets: bool,
        seeds: &[SampleSeed; 8],
        counts: &mut RayCounts,
        obs: &mut O,
        mut each: impl FnMut(usize, SampleResult),
    ) {
        let mut roots: [Option<Shading<'_>>; 8] = [None; 8];
        // The lanes followed: all of them in a render (a constant there), one in `explain`.
        let follow = obs.lanes();
        counts.primary += u64::from((active & follow).count_ones());
        let mut ignored = RayCounts::default();
        for lane in lanes(active) {
            // Written only for hits: most lanes of most packets miss.
            let Some(h) = hits[lane] else { continue };
            let c = if follow & (1 << lane) != 0 {
                &mut *counts
            } else {
                &mut ignored
            };
            if let Some((h, s)) = self.skip_cutouts(&rays[lane], Some(h), RayKind::Primary, c) {
                roots[lane] = Some(self.shading(&rays[lane], h, s, self.camera_cone));
            }
        }
        let mut locals = self
            .local(rays, &roots, shadow_packets, O::ENABLED, follow, 0, counts)
            .into_iter();
        for lane in 0..8 {
            let local = locals.next().unwrap_or_default();
            if active & follow & (1 << lane) == 0 {
                continue;
            }
            if roots[lane].is_none() && !O::ENABLED {
                // A miss: the background ends the tree at its root, as `node` would say;
                // answered here because calling `node` for it costs ~2 % of a render's
                // instructions (callgrind, bunny at 960×540).
                let background = SampleResult {
                    intensity: self.background(&rays[lane], 0, self.camera_cone),
                    primary: None,
                    tree_depth: 0,
                };
                each(lane, background);
                continue;
            }
            let mut primary = None;
            let up = self.node(
                &rays[lane],
                roots[lane].as_ref(),
                local,
                0,
                RayKind::Primary,
                Vec3::ONE,
                Vec3::ONE,
                None,
                Media::default(),
                &seeds[lane],
                LobeDraw::WHOLE,
                self.camera_cone,
                counts,
                obs,
                Some(&mut primary),
            );
            each(
                lane,
                SampleResult {
                    intensity: up.value,
                    primary,
                    tree_depth: up.depth,
                },
            );
        }
    }

    /// What a ray at `depth` with footprint `cone` that leaves the scene takes: the
    /// environment map's radiance in its direction where the scene has one (for camera rays
    /// unless a background colour is given for them), else the background colour. Below the
    /// camera the map is averaged over the cone's footprint; a camera ray reads it as it is
    /// (its pixel's samples already cover the pixel).
    #[inline]
    fn background(&self, ray: &Ray, depth: u32, cone: RayCone) -> Vec3 {
        match &self.prepared.scene.environment {
            Some(env) if depth > 0 => match self.env_mips {
                Some(mips) => mips.radiance(env, ray.dir, cone.solid_angle()),
                None => super::environment::radiance(env, ray.dir),
            },
            Some(env) if self.settings.camera_sees_environment => {
                super::environment::radiance(env, ray.dir)
            }
            _ => self.settings.background,
        }
    }

    /// What the camera rays of a packet that all left the scene take: [`Self::background`] at
    /// the root, lane by lane, with the eight map lookups' coordinates worked out side by side.
    pub fn camera_misses(&self, rays: &Rays8) -> [Vec3; 8] {
        match &self.prepared.scene.environment {
            Some(env) if self.settings.camera_sees_environment => {
                super::environment::radiance8(env, &rays.dir)
            }
            _ => [self.settings.background; 8],
        }
    }

    /// The footprint of a mirror reflection off the node on `sh`, reached along `ray` with
    /// footprint `cone` (followed only where an environment map is what leaving rays see).
    ///
    /// Only mirror (delta) reflections carry cones: a direction sampled from a rough lobe
    /// shares the map's light with the environment's own samples by the heuristic, which
    /// weighs the radiance at that direction, and a blurred radiance there would count a
    /// lamp's light twice around its edges (a lobe-sampled child with the mirror's cone
    /// measured 5–15 % brighter on MetalRoughSpheres' rough metals); those children read
    /// the map sharp and carry no cone.
    #[inline]
    fn mirrored_cone(&self, ray: &Ray, sh: &Shading<'_>, cone: RayCone) -> RayCone {
        if !self.follows_cones() {
            return RayCone::default();
        }
        let d = sh.hit.t * ray.dir.length();
        cone.reflected(d, self.prepared.curvature(&sh.hit, sh.ng))
    }

    /// The footprint of a refraction through the node on `sh` (see [`Self::mirrored_cone`]).
    #[inline]
    fn refracted_cone(&self, ray: &Ray, sh: &Shading<'_>, cone: RayCone) -> RayCone {
        if !self.follows_cones() {
            return RayCone::default();
        }
        cone.refracted(sh.hit.t * ray.dir.length())
    }

    /// Whether rays carry cones: where an environment map or a texture is read over them.
    #[inline]
    fn follows_cones(&self) -> bool {
        self.env_mips.is_some() || self.texture_mips.is_some()
    }

    /// What the textures of the surface `s`, hit by `ray` (footprint `cone`) at `hit`, are
    /// read from: over the cone's footprint in each UV set (see [`super::texture_mips`]).
    #[inline]
    fn texels(&self, ray: &Ray, hit: &Hit, s: &SurfaceHit<'_>, cone: RayCone) -> Texels<'_> {
        let images = &self.prepared.scene.textures;
        let Some(mips) = self.texture_mips else {
            return Texels::sharp(images);
        };
        let length = ray.dir.length();
        let width = cone.width_at(hit.t * length).abs();
        let cos = (s.geometric_normal.dot(ray.dir) / length).abs().max(1e-3);
        let along = width / cos.sqrt();
        if along.is_nan() || along <= 0.0 || along.is_infinite() {
            return Texels::sharp(images);
        }
        let density = self.prepared.uv_density(hit);
        Texels {
            images,
            mips: Some(mips),
            footprint: density.map(|d| along * d),
        }
    }

    /// The frame a node shades `s` in, the surface `ray` (footprint `cone`) hit.
    #[inline(always)]
    fn shading<'s>(
        &self,
        ray: &Ray,
        hit: Hit,
        mut s: SurfaceHit<'s>,
        cone: RayCone,
    ) -> Shading<'s> {
        let p = s.phong;
        // The interpolated normal, before a normal map bends it: the coat's own frame.
        let interpolated = s.shading_normal;
        let sampled;
        let textured = self.plan.textures && p.textured;
        let textures = if textured {
            self.texels(ray, &hit, &s, cone)
        } else {
            Texels::sharp(&self.prepared.scene.textures)
        };
        let c = if textured || s.color.is_some() {
            let textures = &textures;
            if p.normal_mapped {
                // The normal map bends the shading normal; the geometric one still decides the
                // side, the offsets and whether a light is above the surface.
                if let Some(bent) = hit_material::mapped_normal(textures, &s) {
                    s.shading_normal = bent;
                }
            }
            sampled = hit_material::evaluate(textures, &s);
            &sampled
        } else {
            p.coefficients_ref()
        };
        let (entering, ng, ns) = facing_normals(ray.dir, &s);
        let lobes = match self.settings.shading {
            // The view is known here: what depends on it alone is worked out once a hit,
            // not once per light.
            ShadingModel::Gltf if p.lit => c.lobes.as_ref().map(|&l| {
                let l = if p.layered_frames {
                    hit_material::layer_frames(&textures, &s, interpolated, ns, l)
                } else {
                    l
                };
                // Cycles' bump map correction: a normal map's steep bevel keeps a mirror
                // direction above the surface for the specular lobes.
                let v = -ray.dir.normalize();
                let l = l.with_valid_specular_normal(ng, v, ns);
                l.seen_from(l.specular_normal_or(ns).dot(v))
            }),
            _ => None,
        };
        let frosted = lobes
            .as_ref()
            .and_then(|l| gltf_children::frosted_alpha(p, l));
        let shadow_rays = self.plan.shadows
            && p.lit
            && match &lobes {
                Some(l) => l.lit_by_lights() || frosted.is_some(),
                None => any_positive(c.kd) || (p.highlight && any_positive(c.ks)),
            };
        let outside = self.spawn(&s, ng, ray.origin);
        // Lights behind a thin diffusely transmitting surface, or a rough thin wall, reach it
        // from the far side.
        let behind = if lobes.is_some_and(|l| l.lit_from_behind()) || frosted.is_some() {
            self.spawn(&s, -ng, ray.origin)
        } else {
            outside
        };
        Shading {
            hit,
            surface: s,
            entering,
            ng,
            ns,
            c: c.terms,
            lobes,
            frosted,
            shadow_rays,
            outside,
            behind,
        }
    }

    /// Closest hit of a secondary ray, counted, past any cut-out holes.
    fn trace(
        &self,
        ray: &Ray,
        kind: RayKind,
        counts: &mut RayCounts,
    ) -> Option<(Hit, SurfaceHit<'_>)> {
        counts.bump(kind);
        let hit = self.accel.intersect(ray);
        self.skip_cutouts(ray, hit, kind, counts)
    }

    /// Follows a ray through alpha-mask holes: a hit where alpha < cutoff is not a hit.
    /// Always inlined: without cut-outs in the scene the hit is the surface, built where the
    /// caller keeps it (through a return value, a root's frame was copied: ~3 % more
    /// render-loop instructions, callgrind); the walk past holes is [`Self::skip_holes`].
    #[inline(always)]
    fn skip_cutouts(
        &self,
        ray: &Ray,
        hit: Option<Hit>,
        kind: RayKind,
        counts: &mut RayCounts,
    ) -> Option<(Hit, SurfaceHit<'_>)> {
        if !self.plan.alpha_mask {
            let h = hit?;
            return Some((h, self.prepared.surface(&h)?));
        }
        self.skip_holes(ray, hit, kind, counts)
    }

    /// [`Self::skip_cutouts`] in a scene with alpha masks (kept out of line: most scenes have
    /// none, and the renderer's hot loop stays small).
    #[inline(never)]
    fn skip_holes(
        &self,
        ray: &Ray,
        mut hit: Option<Hit>,
        kind: RayKind,
        counts: &mut RayCounts,
    ) -> Option<(Hit, SurfaceHit<'_>)> {
        let mut current = *ray;
        for skipped in 0..MAX_CUTOUT_SKIPS {
            let h = hit?;
            let s = self.prepared.surface(&h)?;
            if !self.is_hole(&s) {
                if skipped == 0 {
                    return Some((h, s));
                }
                // Past holes, distances stay measured from the original ray's origin.
                let t = (s.position - ray.origin).length() / ray.dir.length();
                return Some((Hit { t, ..h }, s));
            }
            current = self.pass_through(&s, &current, f32::INFINITY);
            counts.bump(kind);
            hit = self.accel.intersect(&current);
        }
        None
    }

    /// `ray` continued past surface `s` (a cut-out hole, or a caster a shadow ray crosses):
    /// the same direction from just beyond the surface, up to `tmax`.
    #[inline]
    fn pass_through(&self, s: &SurfaceHit<'_>, ray: &Ray, tmax: f32) -> Ray {
        // The geometric normal on the side the ray goes on to.
        let n = if ray.dir.dot(s.geometric_normal) < 0.0 {
            -s.geometric_normal
        } else {
            s.geometric_normal
        };
        Ray {
            origin: self.spawn(s, n, ray.origin),
            dir: ray.dir,
            tmin: 0.0,
            tmax,
        }
    }

    /// The origin of a ray spawned from `s` (reached by a ray from `from`) into the side of
    /// `n`, by the settings' [`RayOffset`].
    #[inline]
    fn spawn(&self, s: &SurfaceHit<'_>, n: Vec3, from: Vec3) -> Vec3 {
        match self.settings.ray_offset {
            RayOffset::ErrorBound => spawn(s, n),
            RayOffset::Ulps => spawn_ulps(s.position, n, from),
            RayOffset::Fixed(eps) => s.position + eps * n,
        }
    }

    /// Whether the glTF BRDF shades `s` (its material is a lit glTF one, `--shading gltf`).
    fn gltf_shaded(&self, s: &SurfaceHit<'_>) -> bool {
        let p = s.phong;
        self.settings.shading == ShadingModel::Gltf && p.lit && p.c.lobes.is_some()
    }

    fn is_hole(&self, s: &SurfaceHit<'_>) -> bool {
        match s.phong.alpha_cutoff {
            Some(cutoff) => super::texture_lookup::alpha(self.prepared.scene, s) < cutoff,
            None => false,
        }
    }

    /// Evaluates the node a ray makes and returns what goes up its edge:
    /// coefficient × f(d) × (local + children).
    #[allow(clippy::too_many_arguments)]
    fn node<O: Observer>(
        &self,
        ray: &Ray,
        hit: Option<&Shading<'_>>,
        local: Local,
        depth: u32,
        kind: RayKind,
        coefficient: Vec3,
        parent_weight: Vec3,
        parent: Option<usize>,
        media: Media,
        seed: &SampleSeed,
        draw: LobeDraw,
        cone: RayCone,
        counts: &mut RayCounts,
        obs: &mut O,
        primary: Option<&mut Option<PrimaryHit>>,
    ) -> Up {
        let Some(sh) = hit else {
            // Left the scene: the background (or the environment in its direction, over the
            // ray's footprint), f = 1; a lobe-sampled ray keeps its share of the map's
            // radiance.
            let background = self.background(ray, depth, cone) * draw.miss_weight;
            let value = coefficient * background;
            if O::ENABLED {
                obs.push(self.record(
                    ray,
                    None,
                    depth,
                    kind,
                    parent,
                    coefficient,
                    (1.0, Vec3::ONE),
                    parent_weight,
                    "background",
                    background,
                ));
                if let Some(r) = obs.get_mut(obs.next_id().wrapping_sub(1)) {
                    r.miss_weight = draw.miss_weight;
                }
            }
            return Up { value, depth };
        };
        let (h, s) = (&sh.hit, &sh.surface);
        let (f_edge, absorbed) = if kind == RayKind::Primary {
            (1.0, Vec3::ONE)
        } else {
            let d = h.t * ray.dir.length();
            // DESIGN's f(d) of the edge, and what the medium the edge crosses keeps of the
            // light along it (Beer–Lambert inside an absorbing volume, 1 elsewhere).
            (
                self.settings.edge_attenuation.at(d),
                self.medium_transmittance(&media, d),
            )
        };
        let edge = absorbed * f_edge;
        let weight = parent_weight * coefficient * edge;
        let p = s.phong;
        let (entering, ng, ns, c) = (sh.entering, sh.ng, sh.ns, &sh.c);
        if let Some(out) = primary {
            *out = Some(PrimaryHit {
                instance: h.instance,
                material: s.material_index,
                albedo: c.kd,
                normal: ns,
                distance: h.t,
            });
        }
        let id = obs.next_id();
        // A lobe-sampled ray that finds an emitter shares its emission with the parent's
        // points on the emitters (multiple importance sampling).
        let emission_weight = if any_positive(c.emission) {
            self.emission_weight(ray, sh, draw)
        } else {
            1.0
        };
        if c.light_only() {
            // A light source (it emits and has nothing else to do): a terminal node with the
            // source's intensity.
            let e = c.emission * emission_weight;
            if O::ENABLED {
                let mut r = self.record(
                    ray,
                    Some((h, s, ns, entering)),
                    depth,
                    kind,
                    parent,
                    coefficient,
                    (f_edge, absorbed),
                    parent_weight,
                    "light source",
                    e,
                );
                r.total = e;
                r.emission = e;
                r.emission_weight = emission_weight;
                obs.push(r);
            }
            return Up {
                value: coefficient * edge * e,
                depth,
            };
        }
        if O::ENABLED {
            obs.push(self.record(
                ray,
                Some((h, s, ns, entering)),
                depth,
                kind,
                parent,
                coefficient,
                (f_edge, absorbed),
                parent_weight,
                "surface",
                Vec3::ZERO,
            ));
        }

        // Local intensity (the caller's, so a packet's nodes share their shadow queries).
        let Local {
            ambient,
            emission,
            value: local,
            lights: terms,
        } = local;
        let (emission, local) = if emission_weight < 1.0 {
            (
                emission * emission_weight,
                local - emission * (1.0 - emission_weight),
            )
        } else {
            (emission, local)
        };
        // The environment's light, through its shadow rays; with the glTF BRDF, weighed
        // against the reflection child where that samples the specular lobes.
        let child_specular = sh
            .lobes
            .as_ref()
            .is_some_and(|l| self.child_takes_specular(l, depth));
        // Which lobes the children sample, so the light samples leave them their share.
        let children = mis::Children {
            specular: child_specular,
            emitter_points: sh
                .lobes
                .as_ref()
                .map_or(0, |l| self.emitter_points(sh, l, depth, weight)),
            transmission: sh.frosted.is_some()
                && depth < self.settings.max_depth
                && self.plan.refraction,
        };
        let mut local = local;
        let sky = match self.sky {
            Some(sky) if p.lit => {
                let term = self.sky_term(sky, ray, sh, seed, (depth, weight), children, counts);
                local += term.contribution;
                Some(term)
            }
            _ => None,
        };
        // The emitting surfaces' light, likewise (glTF materials).
        let glow = match (self.emitters, &sh.lobes) {
            (Some(em), Some(l)) if children.emitter_points > 0 => {
                let term = self.emitter_term(
                    em,
                    ray,
                    sh,
                    l,
                    seed,
                    (depth, weight),
                    children,
                    super::lights::emitters::luminance(local),
                    counts,
                );
                local += term.contribution;
                Some(term)
            }
            _ => None,
        };
        if O::ENABLED {
            if let Some(r) = obs.get_mut(id) {
                r.ambient = ambient;
                r.emission = emission;
                r.emission_weight = emission_weight;
                r.lights = terms;
                r.sky = sky;
                r.emitters = glow;
                r.lobes = sh.lobes;
                r.local = local;
                r.contribution = weight * local;
            }
        }

        // Children: reflection and refraction, when the tree may grow.
        let mut total = local;
        let mut deepest = depth;
        if let Some(l) = &sh.lobes {
            if depth < self.settings.max_depth && (self.plan.reflection || self.plan.refraction) {
                let up = self.gltf_children(
                    ray,
                    sh,
                    l,
                    children,
                    (id, weight, depth),
                    cone,
                    media,
                    seed,
                    counts,
                    obs,
                );
                total += up.value;
                deepest = deepest.max(up.depth);
            }
        } else if depth < self.settings.max_depth && (self.plan.reflection || self.plan.refraction)
        {
            let u = ray.dir.normalize();
            let (mut kr, mut kt) = (
                c.kr,
                if self.plan.refraction {
                    c.kt
                } else {
                    Vec3::ZERO
                },
            );
            let (ei, er, inner) = media.across(s, entering);
            let eta_ratio = ei / er;
            let mut refracted = None;
            if any_positive(kt) {
                refracted = refract(u, ns, eta_ratio)
                    .filter(|t| t.dot(ng) < 0.0)
                    .or_else(|| refract(u, ng, eta_ratio));
                if refracted.is_none() {
                    // Total internal reflection: the transmitted share goes to the reflection.
                    kr += kt;
                    kt = Vec3::ZERO;
                }
            }
            if self.settings.fresnel && (any_positive(kr) || any_positive(kt)) {
                let cos_i = (-u.dot(ns)).clamp(0.0, 1.0);
                if any_positive(kt) {
                    // Schlick on the thinner side's angle.
                    let cos = match refracted {
                        Some(t) if ei > er => (-t.dot(ns)).abs(),
                        _ => cos_i,
                    };
                    let f = schlick(cos, ei, er);
                    kr = Vec3::splat(f);
                    kt *= 1.0 - f;
                } else {
                    kr = Vec3::new(
                        schlick_r0(cos_i, kr.x),
                        schlick_r0(cos_i, kr.y),
                        schlick_r0(cos_i, kr.z),
                    );
                }
            }
            if any_positive(kr) && self.pass_cutoff(weight.max_element() * kr.max_element()) {
                let dir = mirror(u, ns, ng);
                let origin = sh.outside;
                let child = Child {
                    kind: RayKind::Reflection,
                    k: kr,
                    weight,
                    parent: id,
                    media,
                    draw: LobeDraw::WHOLE,
                    cone: self.mirrored_cone(ray, sh, cone),
                };
                let up = self.child(origin, dir, depth + 1, child, seed, counts, obs);
                total += up.value;
                deepest = deepest.max(up.depth);
            }
            if let Some(dir) = refracted {
                if self.pass_cutoff(weight.max_element() * kt.max_element()) {
                    let origin = self.spawn(s, -ng, ray.origin);
                    let child = Child {
                        kind: RayKind::Refraction,
                        k: kt,
                        weight,
                        parent: id,
                        media: inner,
                        draw: LobeDraw::WHOLE,
                        cone: self.refracted_cone(ray, sh, cone),
                    };
                    let up = self.child(origin, dir, depth + 1, child, seed, counts, obs);
                    total += up.value;
                    deepest = deepest.max(up.depth);
                }
            }
        }
        if O::ENABLED {
            if let Some(r) = obs.get_mut(id) {
                r.total = total;
            }
        }
        Up {
            value: coefficient * edge * total,
            depth: deepest,
        }
    }

    /// What light keeps of itself crossing `distance` of the medium the ray is in: e^(−σd) per
    /// channel inside an absorbing volume (Beer–Lambert), 1 outside everything and in clear
    /// media.
    #[inline]
    fn medium_transmittance(&self, media: &Media, distance: f32) -> Vec3 {
        let Some(id) = media.innermost() else {
            return Vec3::ONE;
        };
        match self.prepared.phong_table().get(id as usize) {
            Some(p) if any_positive(p.absorption) => beer_lambert(p.absorption, distance),
            _ => Vec3::ONE,
        }
    }

    /// Traces a child ray (reflection or refraction) from `origin` along `dir` and evaluates
    /// its node: what it sends up the edge to its parent.
    #[allow(clippy::too_many_arguments)]
    fn child<O: Observer>(
        &self,
        origin: Vec3,
        dir: Vec3,
        depth: u32,
        c: Child,
        seed: &SampleSeed,
        counts: &mut RayCounts,
        obs: &mut O,
    ) -> Up {
        let ray = Ray {
            origin,
            dir,
            tmin: 0.0,
            tmax: f32::INFINITY,
        };
        let hit = [self
            .trace(&ray, c.kind, counts)
            .map(|(h, s)| self.shading(&ray, h, s, c.cone))];
        let [local] = self.local(&[ray], &hit, false, O::ENABLED, 1, depth, counts);
        self.node(
            &ray,
            hit[0].as_ref(),
            local,
            depth,
            c.kind,
            c.k,
            c.weight,
            Some(c.parent),
            c.media,
            seed,
            c.draw,
            c.cone,
            counts,
            obs,
            None,
        )
    }

    #[inline]
    fn pass_cutoff(&self, weight: f32) -> bool {
        weight >= self.settings.cutoff
    }

    /// The light that reaches along a shadow ray: 1 (clear) or 0 (blocked); with the
    /// transmittance walk, the product of the kt of the transmitting surfaces crossed (unless
    /// `transmits` is false: then they block too; alpha cut-outs' holes still let it pass).
    fn shadow_walk(&self, ray: Ray, transmits: bool, counts: &mut RayCounts) -> Vec3 {
        if !self.plan.transmittance_walk {
            counts.shadow += 1;
            return if self.accel.occluded(&ray) {
                Vec3::ZERO
            } else {
                Vec3::ONE
            };
        }
        let mut t = Vec3::ONE;
        let mut current = ray;
        // Where the shadow ray entered absorbing volumes (material id, point): leaving one
        // loses e^(−σd) of the distance inside, measured from the ray's origin where it
        // started inside.
        let mut entries: [(u32, Vec3); MAX_NESTED_MEDIA] =
            [(u32::MAX, Vec3::ZERO); MAX_NESTED_MEDIA];
        let mut entered = 0;
        for _ in 0..MAX_CUTOUT_SKIPS {
            counts.shadow += 1;
            let Some(h) = self.accel.intersect(&current) else {
                return t;
            };
            let Some(s) = self.prepared.surface(&h) else {
                return t;
            };
            if !self.is_hole(&s) {
                // An opaque caster (or opaque shadows) blocks: no texture work to find out.
                if !(transmits
                    && s.phong.transmits()
                    && self.settings.shadows.passes(self.gltf_shaded(&s)))
                {
                    return Vec3::ZERO;
                }
                let kt =
                    hit_material::coefficients(&Texels::sharp(&self.prepared.scene.textures), &s)
                        .kt;
                if any_positive(kt) {
                    t *= kt;
                    let sigma = s.phong.absorption;
                    if any_positive(sigma) {
                        let id = s.material_index.map_or(u32::MAX, |m| m as u32);
                        if current.dir.dot(s.geometric_normal) < 0.0 {
                            if entered < MAX_NESTED_MEDIA {
                                entries[entered] = (id, s.position);
                                entered += 1;
                            }
                        } else {
                            let from = match entries[..entered].iter().rposition(|e| e.0 == id) {
                                Some(i) => {
                                    let p = entries[i].1;
                                    entries.copy_within(i + 1..entered, i);
                                    entered -= 1;
                                    p
                                }
                                None => ray.origin,
                            };
                            t *= beer_lambert(sigma, (s.position - from).length());
                        }
                    }
                    if t.max_element() <= 0.0 {
                        return Vec3::ZERO;
                    }
                } else {
                    return Vec3::ZERO;
                }
            }
            let travelled = (s.position - current.origin).length();
            current = self.pass_through(&s, &current, (current.tmax - travelled).max(0.0));
        }
        t
    }

    #[allow(clippy::too_many_arguments)]
    fn record(
        &self,
        ray: &Ray,
        hit: Option<(&Hit, &SurfaceHit<'_>, Vec3, bool)>,
        depth: u32,
        kind: RayKind,
        parent: Option<usize>,
        coefficient: Vec3,
        (f_edge, absorbed): (f32, Vec3),
        parent_weight: Vec3,
        terminal: &'static str,
        local: Vec3,
    ) -> NodeRecord {
        let weight = parent_weight * coefficient * f_edge * absorbed;
        NodeRecord {
            id: 0,
            parent,
            depth,
            kind,
            origin: ray.origin,
            direction: ray.dir,
            hit: hit.map(|(h, s, n, entering)| NodeHit {
                distance: h.t,
                instance: h.instance,
                mesh: self
                    .prepared
                    .scene
                    .instances
                    .get(h.instance as usize)
                    .and_then(|i| self.prepared.scene.meshes.get(i.mesh))
                    .map(|m| m.name.clone())
                    .unwrap_or_default(),
                material: s.material.name.clone(),
                position: s.position,
                normal: n,
                entering,
                offset: s.offset,
            }),
            terminal,
            ambient: Vec3::ZERO,
            emission: Vec3::ZERO,
            lights: Vec::new(),
            sky: None,
            emitters: None,
            lobes: None,
            miss_weight: 1.0,
            emission_weight: 1.0,
            local,
            edge_coefficient: coefficient,
            edge_attenuation: f_edge,
            medium_transmittance: absorbed,
            weight,
            total: local,
            contribution: weight * local,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The offset's scale is the largest coordinate magnitude of the point and of the ray's
    /// origin — what `f32::max` gives for finite coordinates, bit for bit — and a NaN
    /// coordinate leaves the others usable.
    #[test]
    fn spawn_scales_by_the_largest_magnitude() {
        let n = Vec3::new(0.0, 0.6, -0.8);
        let mut v = 0x1234_5678u32;
        let mut next = || {
            v = super::super::hash(v);
            (super::super::unit(v) - 0.5) * 10f32.powi((v % 9) as i32 - 4)
        };
        for _ in 0..2000 {
            let p = Vec3::new(next(), next(), next());
            let from = Vec3::new(next(), next(), next());
            let scale = p.abs().max(from.abs()).max_element().max(f32::MIN_POSITIVE);
            assert_eq!(
                spawn_ulps(p, n, from),
                offset_ray_origin(p, n, scale),
                "{p} from {from}"
            );
        }
        assert_eq!(
            spawn_ulps(Vec3::ZERO, n, Vec3::ZERO),
            offset_ray_origin(Vec3::ZERO, n, f32::MIN_POSITIVE)
        );
        let q = spawn_ulps(Vec3::new(f32::NAN, 1.0, 2.0), n, Vec3::ZERO);
        assert!(q.y.is_finite() && q.z.is_finite() && q.z < 2.0, "{q}");
    }
}

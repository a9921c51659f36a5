//! The environment's light at a node: K directions drawn from the map
//! ([`EnvironmentLights`]), each one more light of the node's formula at infinity with its own
//! shadow ray: f·(N·L)·L_env(ω) / (K·p(ω)) of the glTF BRDF for glTF materials, the Phong
//! terms kd (N·L) + ks (V·R)^ns of a light of intensity L_env(ω) / (π·K·p(ω)) for Phong ones
//! (the π makes kd (N·L) Lambert's kd/π: a white diffuse surface under a uniform sky shows the
//! sky's radiance). Where the
//! node's reflection child samples the specular lobes, the lobes' share of each direction is
//! weighed by the power heuristic (K·p(ω))² / ((K·p(ω))² + p_lobe(ω)²) (the child keeps the
//! rest), so nothing is counted twice; likewise a rough thin wall's transmission for
//! directions behind it, against its refraction child ([`super::mis`]). Where the wall sends
//! that child, those directions' shadow rays stop at transmitting surfaces: light through a
//! second wall is the child's, which meets that wall as a node. The occlusion map (baked ambient occlusion) scales only the
//! ambient term it stands in for, not the environment's light: each direction's shadow ray
//! already finds what occludes it (counting the bake too would darken crevices twice, and
//! Cycles, whose glTF import ignores the map, shows them as the rays find them).
//!
//! The K shadow rays of a node start at one point: they go to the accelerator as 8-wide
//! packets.

use glam::Vec3;

use super::mis::Children;
use super::{Integrator, RayCounts, Shading};
use crate::accel::{lanes, Accelerator, LaneMask, Ray, Rays8};
use crate::render::lights::environment::EnvironmentLights;
use crate::render::sequence::{Purpose, SampleSeed};

/// What the environment gave a node.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SkyTerm {
    /// Directions drawn, and how many of them were above the surface (each a shadow ray).
    pub samples: u32,
    pub shadow_rays: u32,
    /// The diffuse and specular shares and their sum, occlusion applied.
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub contribution: Vec3,
}

impl<A: Accelerator> Integrator<'_, A> {
    /// Directions drawn at a node of `depth` whose share of the pixel is `weight`: K at the
    /// root, K × its weight below it (at least 1): a surface seen through clear glass gets as
    /// many as one seen directly, one seen in a 4 % reflection one.
    #[inline]
    pub(super) fn sky_samples(&self, sky: &EnvironmentLights, depth: u32, weight: Vec3) -> u32 {
        super::emitters::scaled_samples(sky.samples, depth, weight)
    }

    /// The environment's light at node `sh` reached along `ray`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn sky_term(
        &self,
        sky: &EnvironmentLights,
        ray: &Ray,
        sh: &Shading<'_>,
        seed: &SampleSeed,
        (depth, weight): (u32, Vec3),
        children: Children,
        counts: &mut RayCounts,
    ) -> SkyTerm {
        if self.prepared.scene.environment.is_none() {
            return SkyTerm::default();
        }
        let k = self.sky_samples(sky, depth, weight);
        let mut out = SkyTerm {
            samples: k,
            ..SkyTerm::default()
        };
        let v = -ray.dir.normalize();
        let c = &sh.c;
        let p = sh.surface.phong;
        let highlight = p.highlight && super::any_positive(c.ks);
        // Per direction: its ray and its two shares before visibility.
        let mut batch = ShadowBatch::new();
        // Directions behind a rough thin wall that sends a refraction child: a transmitting
        // surface on the way blocks them (what comes through a second wall is the child's,
        // which meets that wall as a node).
        let mut through = ShadowBatch::opaque();
        // Directions past the shadow terminator: their lifted origin (found on first need)
        // and what they bring (diffuse, specular, rays).
        let mut lifted: Option<Option<Vec3>> = None;
        let mut terminator = (Vec3::ZERO, Vec3::ZERO, 0u32);
        for s in sky.draws(seed.pool_pick(Purpose::Sky(depth)), k) {
            if s.pdf <= 0.0 {
                continue;
            }
            let n_dot_l = sh.ns.dot(s.dir);
            // Above the diffuse lobe's normal or the specular lobes' (where a bent normal's
            // mirror direction was corrected, the two differ).
            let above = n_dot_l > 0.0
                || sh
                    .lobes
                    .is_some_and(|l| l.specular_normal_or(sh.ns).dot(s.dir) > 0.0);
            let front = above && sh.ng.dot(s.dir) > 0.0;
            // A thin diffusely transmitting surface takes the sky behind it too, and so does
            // a rough thin wall (its thin-walled BTDF).
            let behind = !front && n_dot_l < 0.0 && sh.ng.dot(s.dir) < 0.0;
            let frosted = behind && sh.frosted.is_some();
            let back = frosted || (behind && sh.lobes.is_some_and(|l| l.lit_from_behind()));
            // Above the shading normal, below the flat triangle: seen from the lifted point.
            let past_terminator = above && !front && !back;
            if !(front || back || past_terminator) {
                continue;
            }
            let Some(origin) = self.shadow_origin(sh, (back, past_terminator), &mut lifted) else {
                continue;
            };
            let il = s.radiance_over_pdf / k as f32;
            let (diffuse, specular) = match &sh.lobes {
                Some(l) => {
                    // The sheen is not what the reflection child samples: no heuristic
                    // weight. The occlusion map is not applied: this direction's shadow ray
                    // already finds what occludes it.
                    let children = children.sampling(past_terminator);
                    let (diffuse, specular) =
                        self.lobe_share(sh, l, v, s.dir, (k, s.pdf), children);
                    (il * diffuse, il * specular)
                }
                None => {
                    // The seed's formula with this direction as a light of intensity
                    // L/(π K p): its kd (N·L) is then Lambert's kd/π, so a white MTL surface
                    // under a uniform sky of radiance L shows kd·L, as it does in Blender.
                    let il = il * std::f32::consts::FRAC_1_PI;
                    let spec = if highlight {
                        let r = 2.0 * n_dot_l * sh.ns - s.dir;
                        c.ks * v.dot(r).max(0.0).powf(c.ns)
                    } else {
                        Vec3::ZERO
                    };
                    (il * c.kd * n_dot_l, il * spec)
                }
            };
            if !(diffuse + specular).is_finite() {
                continue;
            }
            if past_terminator {
                let clear = self.terminator_visibility(sh, origin, s.dir, f32::INFINITY, counts);
                (terminator.0, terminator.1) = (
                    terminator.0 + clear * diffuse,
                    terminator.1 + clear * specular,
                );
                terminator.2 += 1;
                continue;
            }
            let into = if frosted && children.transmission {
                &mut through
            } else {
                &mut batch
            };
            into.push(
                self,
                origin,
                s.dir,
                f32::INFINITY,
                (diffuse, specular),
                counts,
            );
        }
        (out.diffuse, out.specular, out.shadow_rays) = batch.finish(self, counts);
        for (d, sp, n) in [through.finish(self, counts), terminator] {
            (out.diffuse, out.specular, out.shadow_rays) =
                (out.diffuse + d, out.specular + sp, out.shadow_rays + n);
        }
        out.contribution = out.diffuse + out.specular;
        out
    }

    /// What reaches along each active lane of `rays` (towards the sky or an emitter): 1 or 0
    /// per lane, or the transmittance walk's colour, per lane (with `opaque`, transmitting
    /// surfaces block; alpha cut-outs' holes still let it pass).
    fn sky_visibility(
        &self,
        rays: &Rays8,
        active: LaneMask,
        opaque: bool,
        counts: &mut RayCounts,
    ) -> [Vec3; 8] {
        let mut out = [Vec3::ZERO; 8];
        if !self.plan.transmittance_walk {
            counts.shadow += u64::from(active.count_ones());
            let occluded = if active.count_ones() > 1 {
                self.accel.occluded8_scattered(rays, active)
            } else {
                let mut m = 0;
                for lane in lanes(active) {
                    if self.accel.occluded(&rays.ray(lane)) {
                        m |= 1 << lane;
                    }
                }
                m
            };
            for lane in lanes(active & !occluded) {
                out[lane] = Vec3::ONE;
            }
            return out;
        }
        for lane in lanes(active) {
            out[lane] = self.shadow_walk(rays.ray(lane), !opaque, counts);
        }
        out
    }
}

/// A node's shadow rays towards the environment or the emitters, gathered into 8-wide packets
/// (they start at one point), each with the two shares (diffuse, specular) it carries if
/// nothing blocks it.
pub(super) struct ShadowBatch {
    rays: Rays8,
    shares: [(Vec3, Vec3); 8],
    filled: usize,
    diffuse: Vec3,
    specular: Vec3,
    shadow_rays: u32,
    /// Whether transmitting surfaces block its rays.
    opaque: bool,
}

impl ShadowBatch {
    /// Rays that pass transmitting surfaces when the plan walks them.
    pub(super) fn new() -> ShadowBatch {
        ShadowBatch {
            rays: Rays8 {
                origin: [[0.0; 8]; 3],
                dir: [[0.0; 8]; 3],
                tmin: [0.0; 8],
                tmax: [f32::INFINITY; 8],
            },
            shares: [(Vec3::ZERO, Vec3::ZERO); 8],
            filled: 0,
            diffuse: Vec3::ZERO,
            specular: Vec3::ZERO,
            shadow_rays: 0,
            opaque: false,
        }
    }

    /// Rays transmitting surfaces block (alpha cut-outs' holes do not).
    pub(super) fn opaque() -> ShadowBatch {
        ShadowBatch {
            opaque: true,
            ..ShadowBatch::new()
        }
    }

    /// One more ray from `origin` along unit `dir` up to `tmax`, carrying `share`; a full
    /// packet is traced at once.
    #[inline]
    pub(super) fn push<A: Accelerator>(
        &mut self,
        this: &Integrator<'_, A>,
        origin: Vec3,
        dir: Vec3,
        tmax: f32,
        share: (Vec3, Vec3),
        counts: &mut RayCounts,
    ) {
        let i = self.filled;
        for axis in 0..3 {
            self.rays.origin[axis][i] = origin[axis];
            self.rays.dir[axis][i] = dir[axis];
        }
        self.rays.tmax[i] = tmax;
        self.shares[i] = share;
        self.filled += 1;
        if self.filled == 8 {
            self.flush(this, counts);
        }
    }

    fn flush<A: Accelerator>(&mut self, this: &Integrator<'_, A>, counts: &mut RayCounts) {
        let n = self.filled;
        if n == 0 {
            return;
        }
        let active: LaneMask = if n >= 8 { 0xFF } else { (1u8 << n) - 1 };
        let clear = this.sky_visibility(&self.rays, active, self.opaque, counts);
        for lane in lanes(active) {
            let t = clear[lane];
            self.diffuse += self.shares[lane].0 * t;
            self.specular += self.shares[lane].1 * t;
        }
        self.shadow_rays += n as u32;
        self.filled = 0;
    }

    /// The rest traced: the diffuse and specular shares that reached, and the rays traced.
    pub(super) fn finish<A: Accelerator>(
        mut self,
        this: &Integrator<'_, A>,
        counts: &mut RayCounts,
    ) -> (Vec3, Vec3, u32) {
        self.flush(this, counts);
        (self.diffuse, self.specular, self.shadow_rays)
    }
}

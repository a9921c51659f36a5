//! The light of emitting surfaces at a node ([`EmitterLights`]): K points drawn on the
//! emitters, each one more light of the node's formula with its own shadow ray:
//! f·(N·L)·L_e(x) / (K·p(ω)), p(ω) = P(T)/A(T)·d²/|cos θ_x| the density per solid angle of
//! the point x on triangle T at distance d.
//!
//! Every lobe takes it: the diffuse lobe and the sheen whole; the specular lobes, and a rough
//! thin wall's transmission for points behind it, shared with the child that samples them by
//! the power heuristic ([`super::mis`]): the child finds the emitters too (the emission of
//! the surface it hits is its local term) and keeps the rest of each direction, so nothing is
//! counted twice and a small emitter in a rough reflection is no speckle. glTF materials
//! only: the seed's Phong materials keep their own lights.
//!
//! The K shadow rays of a node start at one point: they go to the accelerator as 8-wide
//! packets, as the sky's do.

use glam::Vec3;

use super::mis::Children;
use super::sky::ShadowBatch;
use super::{shadow_tmax, Integrator, RayCounts, Shading};
use crate::accel::{Accelerator, Hit, Ray};
use crate::render::bsdf::GltfLobes;
use crate::render::hit_material;
use crate::render::lights::emitters::{luminance, EmitterLights};
use crate::render::sequence::{Purpose, SampleSeed};
use crate::render::texture_mips::Texels;

/// What the emitters gave a node.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct EmitterTerm {
    /// Points drawn, and how many of them the surface faced (each a shadow ray).
    pub samples: u32,
    pub shadow_rays: u32,
    /// The diffuse (and sheen) and specular shares and their sum.
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub contribution: Vec3,
}

/// A point adding less than this share of the node's local term (luminance) is traced with
/// probability proportional to what it adds.
const ROULETTE: f32 = 0.1;

/// The additive recurrence (Roberts' R2 sequence) that spreads a node's K points over the
/// unit square from the camera sample's one stratified point.
const R2: (f32, f32) = (0.754_877_7, 0.569_840_3);

impl<A: Accelerator> Integrator<'_, A> {
    /// The points a node at `depth` of share `weight` on `sh` (lobes `l`) draws on the
    /// emitters: 0 where they do not light it.
    #[inline]
    pub(super) fn emitter_points(
        &self,
        sh: &Shading<'_>,
        l: &GltfLobes,
        depth: u32,
        weight: Vec3,
    ) -> u32 {
        match self.emitters {
            Some(em) if sh.surface.phong.lit && l.lit_by_lights() => {
                scaled_samples(em.samples, depth, weight)
            }
            _ => 0,
        }
    }

    /// The emitters' light at node `sh` (lobes `l`) reached along `ray`, at `depth` with
    /// share `weight` of the pixel (K points at the root, K × the weight below it, at least 1),
    /// whose local term is `reference` (luminance) without them.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn emitter_term(
        &self,
        emitters: &EmitterLights,
        ray: &Ray,
        sh: &Shading<'_>,
        l: &GltfLobes,
        seed: &SampleSeed,
        (depth, weight): (u32, Vec3),
        children: Children,
        reference: f32,
        counts: &mut RayCounts,
    ) -> EmitterTerm {
        let k = scaled_samples(emitters.samples, depth, weight);
        let mut out = EmitterTerm {
            samples: k,
            ..EmitterTerm::default()
        };
        let v = -ray.dir.normalize();
        let images = Texels::sharp(&self.prepared.scene.textures);
        let (a, b) = seed.point(Purpose::Emitter(depth));
        let pick = seed.pick(Purpose::Emitter(depth));
        let mut batch = ShadowBatch::new();
        // Points behind a rough thin wall: blocked by a transmitting surface, as the sky's
        // are.
        let mut through = ShadowBatch::opaque();
        // Points past the shadow terminator: their lifted origin (found on first need) and
        // what they bring (diffuse, specular, rays).
        let mut lifted: Option<Option<Vec3>> = None;
        let mut terminator = (Vec3::ZERO, Vec3::ZERO, 0u32);
        let inv_k = 1.0 / k as f32;
        // The sample's point shifted j steps along R2, kept in [0, 1) by subtraction (no
        // floor: a libm call on baseline x86-64).
        let wrap = |x: f32| if x >= 1.0 { x - 1.0 } else { x };
        let (mut s1, mut s2) = (a, b);
        for j in 0..k {
            if j > 0 {
                (s1, s2) = (wrap(s1 + R2.0), wrap(s2 + R2.1));
            }
            // The triangle from the stratified pick (K strata of it per camera sample).
            let u = (pick + j as f32) * inv_k;
            let Some(drawn) = emitters.draw(u.min(1.0 - f32::EPSILON)) else {
                continue;
            };
            // Uniform on the triangle: barycentrics (1 − √s₁, √s₁(1 − s₂), √s₁ s₂).
            let r = s1.sqrt();
            let e = drawn.emitter;
            let (b1, b2) = (r * (1.0 - s2), r * s2);
            // The point from the triangle's stored corners first: whether the node faces it,
            // and roughly what it would add.
            let [p0, p1, p2] = e.corners;
            let x = p0 * (1.0 - b1 - b2) + p1 * b1 + p2 * b2;
            let to = x - sh.outside;
            let d2 = to.length_squared();
            if !(d2 > 0.0 && d2.is_finite()) {
                continue;
            }
            let dir = to / d2.sqrt();
            let cos_x = e.normal.dot(dir).abs();
            let n_dot_l = sh.ns.dot(dir);
            let above = n_dot_l > 0.0 || l.specular_normal_or(sh.ns).dot(dir) > 0.0;
            let front = above && sh.ng.dot(dir) > 0.0;
            let behind = !front && n_dot_l < 0.0 && sh.ng.dot(dir) < 0.0;
            // Behind the surface: its diffuse transmission, and a rough thin wall's
            // thin-walled BTDF (a bulb glowing through its frosted shade).
            let frosted = behind && sh.frosted.is_some();
            let back = frosted || (behind && l.lit_from_behind());
            // Above the shading normal, below the flat triangle: seen from the lifted point.
            let past_terminator = above && !front && !back;
            if cos_x <= 0.0 || !(front || back || past_terminator) {
                continue;
            }
            // Russian roulette: a point that would add little to what the node already has
            // (its lights and the environment, `reference`; the estimate: the lobes' share
            // of the triangle's mean emission from the stored corners' point) is taken with
            // probability q ∝ that share and weighted 1/q, so the estimate stays unbiased
            // and the faint points of a dim or distant emitter cost neither the surface, the
            // texture nor a shadow ray. The specular lobes are in the estimate: a glossy
            // lobe's share can be far above a Lambert surface's, and rouletting it on a
            // Lambert estimate would make fireflies.
            let guess_pdf = drawn.probability / e.area * d2 / cos_x;
            let guess = self.lobe_share(sh, l, v, dir, (k, guess_pdf), children);
            let estimate = e.mean * luminance(guess.0 + guess.1) * inv_k / guess_pdf;
            let q = if reference > 0.0 {
                (estimate / (ROULETTE * reference)).min(1.0)
            } else {
                1.0
            };
            if q < 1.0 && seed.coin(Purpose::Emitter(depth), j) >= q {
                continue;
            }
            // The point as the surface has it (its emission, its exact place).
            let Some(target) = self.prepared.surface(&Hit {
                t: 0.0,
                u: b1,
                v: b2,
                instance: e.instance,
                primitive: e.primitive,
                triangle: e.triangle,
            }) else {
                continue;
            };
            let le = hit_material::emission(&images, &target);
            if le.max_element() <= 0.0 {
                continue;
            }
            let Some(origin) = self.shadow_origin(sh, (back, past_terminator), &mut lifted) else {
                continue;
            };
            let to = target.position - origin;
            let d2 = to.length_squared();
            let dist = d2.sqrt();
            if !(dist > 0.0 && dist.is_finite()) {
                continue;
            }
            let dir = to / dist;
            let cos_x = target.geometric_normal.dot(dir).abs();
            if cos_x <= 0.0 {
                continue;
            }
            // L_e / (K p(ω)), p(ω) = P(T) / A(T) · d² / |cos θ_x|.
            let pdf = drawn.probability / e.area * d2 / cos_x;
            let il = le * (inv_k / (pdf * q));
            let children = children.sampling(past_terminator);
            let (diffuse, specular) = self.lobe_share(sh, l, v, dir, (k, pdf), children);
            let (diffuse, specular) = (il * diffuse, il * specular);
            if !(diffuse + specular).is_finite() || (diffuse + specular).max_element() <= 0.0 {
                continue;
            }
            if past_terminator {
                let clear = self.terminator_visibility(sh, origin, dir, shadow_tmax(dist), counts);
                (terminator.0, terminator.1) = (
                    terminator.0 + clear * diffuse,
                    terminator.1 + clear * specular,
                );
                terminator.2 += 1;
                continue;
            }
            let share = (diffuse, specular);
            let into = if frosted && children.transmission {
                &mut through
            } else {
                &mut batch
            };
            into.push(self, origin, dir, shadow_tmax(dist), share, counts);
        }
        (out.diffuse, out.specular, out.shadow_rays) = batch.finish(self, counts);
        for (d, sp, n) in [through.finish(self, counts), terminator] {
            (out.diffuse, out.specular, out.shadow_rays) =
                (out.diffuse + d, out.specular + sp, out.shadow_rays + n);
        }
        out.contribution = out.diffuse + out.specular;
        out
    }
}

/// Points (or directions) a node of `depth` whose share of the pixel is `weight` draws of
/// `samples` at the root: `samples` there, that times its weight below (at least 1), so a
/// surface seen through clear glass gets as many as one seen directly.
#[inline]
pub(super) fn scaled_samples(samples: u32, depth: u32, weight: Vec3) -> u32 {
    if depth == 0 {
        samples
    } else {
        let w = weight.max_element().clamp(0.0, 1.0);
        ((samples as f32 * w).ceil() as u32).clamp(1, samples)
    }
}

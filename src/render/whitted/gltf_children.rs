//! The children of a node shaded by the glTF BRDF: the refraction child goes through a
//! microfacet drawn from the lobe's visible normals on a rough surface (so transmission blurs
//! with roughness, one facet per camera sample), through the normal on a smooth one; the
//! reflection child carries the specular lobes' share — along the mirror direction weighted by F(N·V) for a smooth lobe, along a
//! direction sampled from the lobe's visible normals weighted by F·G₂/G₁ for a rough one — and
//! the refraction child the transmitted share (1 − m)·transmission·(1 − w·max F)·base, plus
//! what a `BLEND` material lets through. Total internal reflection turns the transmitted share
//! into a mirror reflection, untinted by the base colour (no light crossed the surface).

use glam::Vec3;

use super::mis::Children;
use super::{Child, Integrator, LobeDraw, Media, Observer, RayCounts, RayKind, Shading, Up};
use crate::accel::{Accelerator, Ray};
use crate::render::bsdf::{power_heuristic, thin_transmission, GltfLobes};
use crate::render::optics::{reflect, refract};
use crate::render::phong::{any_positive, Phong};
use crate::render::ray_cone::RayCone;
use crate::render::sequence::{Purpose, SampleSeed};

/// Below this roughness, or with metal, a coat or transmission, the reflection child samples
/// the specular lobes; a rougher plain opaque dielectric's faint, wide lobe is left to the
/// environment's samples alone (its reflection ray would cost as much as a mirror's and carry
/// ~4 %). A transmitting one keeps its child: inside the medium the environment's shadow
/// rays all end on the object itself, so only the child carries the light its inner surface
/// reflects (total internal reflection beyond the critical angle, most of it).
const ROUGH_DIELECTRIC: f32 = 0.5;

/// The roughness α_t of the thin-walled BTDF of a rough thin transmitting surface (a glTF
/// transmission without a volume, Phong terms `p`, lobes `l`): `None` where it lets light
/// through unblurred (smooth, refracting, or through BLEND alpha's holes).
#[inline]
pub(super) fn frosted_alpha(p: &Phong, l: &GltfLobes) -> Option<f32> {
    let alpha = thin_transmission::roughness(l.alpha, p.eta);
    (!p.refracts && !l.base_is_mirror() && l.opacity >= 1.0 && l.transmission > 0.0 && alpha > 0.0)
        .then_some(alpha)
}

impl<A: Accelerator> Integrator<'_, A> {
    /// Whether a node at `depth` with lobes `l` sends a reflection child for its specular
    /// lobes (otherwise the environment's samples evaluate them whole).
    #[inline]
    pub(super) fn child_takes_specular(&self, l: &GltfLobes, depth: u32) -> bool {
        if depth >= self.settings.max_depth || !self.plan.reflection {
            return false;
        }
        if self.sky.is_none() {
            return true;
        }
        !(l.roughness >= ROUGH_DIELECTRIC
            && l.metallic <= 0.0
            && l.coat <= 0.0
            && l.transmission <= 0.0)
    }

    /// The reflection and refraction children of node `id` (weight `weight`, at `depth`) on
    /// `sh`, which lobes `l` shade: what they send up.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn gltf_children<O: Observer>(
        &self,
        ray: &Ray,
        sh: &Shading<'_>,
        l: &GltfLobes,
        children: Children,
        (id, weight, depth): (usize, Vec3, u32),
        cone: RayCone,
        media: Media,
        seed: &SampleSeed,
        counts: &mut RayCounts,
        obs: &mut O,
    ) -> Up {
        let s = &sh.surface;
        let p = s.phong;
        let (entering, ng, ns) = (sh.entering, sh.ng, sh.ns);
        let u = ray.dir.normalize();
        let v = -u;
        let n_dot_v = ns.dot(v).max(1e-4);
        let mut total = Vec3::ZERO;
        let mut deepest = depth;
        let mut send = |this: &Self,
                        origin: Vec3,
                        dir: Vec3,
                        c: Child,
                        counts: &mut RayCounts,
                        obs: &mut O| {
            let up = this.child(origin, dir, depth + 1, c, seed, counts, obs);
            total += up.value;
            deepest = deepest.max(up.depth);
        };

        // Refraction: the transmitted share, through the interface the media say.
        let (kt, kt_reflected) = if self.plan.refraction {
            let pass = Vec3::splat(1.0 - l.opacity);
            (
                l.transmitted(n_dot_v) + pass,
                Vec3::splat(l.transmitted_share(n_dot_v)) + pass,
            )
        } else {
            (Vec3::ZERO, Vec3::ZERO)
        };
        // A dispersive material splits the refracted child into three bands, each with its
        // own index and one colour channel of the weight (a ray already carrying a band keeps
        // it); every other material sends one child with every channel.
        let disperses =
            p.refracts && p.pbr.is_some_and(|f| f.dispersion > 0.0) && media.band() == 0;
        let bands: &[(u8, Vec3)] = if disperses {
            &[(1, Vec3::X), (2, Vec3::Y), (3, Vec3::Z)]
        } else {
            &[(0, Vec3::ONE)]
        };
        for &(band, mask) in bands {
            let (kt, kt_reflected) = (kt * mask, kt_reflected * mask);
            let media = if band > 0 {
                media.with_band(band)
            } else {
                media
            };
            if !(any_positive(kt) && self.pass_cutoff(weight.max_element() * kt.max_element())) {
                continue;
            }
            let (ei, er, inner) = media.across(s, entering);
            // A rough surface refracts through a microfacet drawn from its visible normals
            // (the transmission blurs with roughness); a smooth one through its normal.
            let facet = if p.refracts && !l.base_is_mirror() {
                Some(self.visible_facet(seed, depth, ns, v, n_dot_v, l.alpha))
            } else {
                None
            };
            // A thin-walled surface (no volume) does not bend what it lets through, but a
            // rough one blurs it: the specification's thin-walled BTDF is the specular lobe
            // mirrored through the surface, of α·clamp(2η − 2, 0, 1) (the Khronos sample
            // viewer's l_mirror and applyIorToRoughness). Light that passes where BLEND alpha
            // is below 1 goes through a hole: it stays sharp.
            let thin_blur = sh
                .frosted
                .map(|thin_alpha| {
                    let h = self.visible_facet(seed, depth, ns, v, n_dot_v, thin_alpha);
                    reflect(reflect(u, h), ns)
                })
                // A facet reflecting below the horizon: straight through instead.
                .filter(|t| t.dot(ns) < 0.0);
            // A direction drawn from the thin-walled lobe shares the sky and the emitters it
            // finds with the node's directions and points, which evaluate the same lobe (and
            // reads the map sharp, as a lobe-sampled reflection does).
            let (draw, child_cone) = match (thin_blur, sh.frosted) {
                (Some(t), Some(thin_alpha)) if t.dot(ng) < 0.0 => {
                    let pdf = thin_transmission::pdf(thin_alpha, ns, v, t);
                    let (miss_weight, cone) = match self.sky {
                        Some(sky) if s.phong.lit && pdf > 0.0 => {
                            let light = self.sky_samples(sky, depth, weight) as f32 * sky.pdf(t);
                            (power_heuristic(pdf, light), RayCone::default())
                        }
                        _ => (1.0, self.refracted_cone(ray, sh, cone)),
                    };
                    let draw = LobeDraw {
                        miss_weight,
                        pdf,
                        emitter_points: children.emitter_points,
                    };
                    (draw, cone)
                }
                _ => (LobeDraw::WHOLE, self.refracted_cone(ray, sh, cone)),
            };
            let refracted = thin_blur
                .or_else(|| facet.and_then(|h| refract(u, h, ei / er)))
                .filter(|t| t.dot(ng) < 0.0)
                .or_else(|| refract(u, ns, ei / er).filter(|t| t.dot(ng) < 0.0))
                .or_else(|| refract(u, ng, ei / er));
            match refracted {
                Some(dir) => {
                    let origin = self.spawn(s, -ng, ray.origin);
                    let c = Child {
                        kind: RayKind::Refraction,
                        k: kt,
                        weight,
                        parent: id,
                        media: inner,
                        draw,
                        cone: child_cone,
                    };
                    send(self, origin, dir, c, counts, obs);
                }
                None => {
                    // Total internal reflection: the transmitted share is mirrored, without
                    // the base colour's tint (nothing crossed the surface).
                    let dir = super::mirror(u, ns, ng);
                    let c = Child {
                        kind: RayKind::Reflection,
                        k: kt_reflected,
                        weight,
                        parent: id,
                        media,
                        draw: LobeDraw::WHOLE,
                        cone: self.mirrored_cone(ray, sh, cone),
                    };
                    send(self, sh.outside, dir, c, counts, obs);
                }
            }
        }

        // Reflection: the specular lobes.
        if children.specular {
            let uv = seed.point(Purpose::Reflection(depth));
            let pick = seed.pick(Purpose::Reflection(depth));
            if let Some(r) = l.sample_reflection(ns, v, uv, pick) {
                let k = r.weight;
                if r.dir.dot(ng) > 0.0
                    && any_positive(k)
                    && k.is_finite()
                    && self.pass_cutoff(weight.max_element() * k.max_element())
                {
                    // A sampled direction that reaches the sky is also one the environment's
                    // samples could draw: the balance heuristic shares it between the two.
                    let (miss_weight, cone) = match self.sky {
                        Some(sky) if r.pdf.is_finite() => {
                            let light =
                                self.sky_samples(sky, depth, weight) as f32 * sky.pdf(r.dir);
                            (power_heuristic(r.pdf, light), RayCone::default())
                        }
                        // A mirror's direction, or a lobe's where nothing else samples the
                        // map: it alone reads the sky there, over its footprint.
                        _ => (1.0, self.mirrored_cone(ray, sh, cone)),
                    };
                    // Likewise an emitter it hits, against the node's points on them.
                    let draw = LobeDraw {
                        miss_weight,
                        pdf: if r.pdf.is_finite() { r.pdf } else { 0.0 },
                        emitter_points: children.emitter_points,
                    };
                    let c = Child {
                        kind: RayKind::Reflection,
                        k,
                        weight,
                        parent: id,
                        media,
                        draw,
                        cone,
                    };
                    send(self, sh.outside, r.dir, c, counts, obs);
                }
            }
        }
        Up {
            value: total,
            depth: deepest,
        }
    }

    /// A microfacet normal drawn from the GGX distribution of visible normals of roughness
    /// `alpha` about `ns`, seen from `v` (the node's refraction numbers).
    #[inline]
    fn visible_facet(
        &self,
        seed: &SampleSeed,
        depth: u32,
        ns: Vec3,
        v: Vec3,
        n_dot_v: f32,
        alpha: f32,
    ) -> Vec3 {
        let uv = seed.point(Purpose::Refraction(depth));
        let (t, b) = crate::render::bsdf::ggx::frame(ns);
        let vl = Vec3::new(v.dot(t), v.dot(b), n_dot_v);
        let hl = crate::render::bsdf::ggx::sample_visible_normal(vl, alpha, uv.0, uv.1);
        t * hl.x + b * hl.y + ns * hl.z
    }
}

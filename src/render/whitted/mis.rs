//! Multiple importance sampling between a node's light samples (the environment's
//! directions, the points on emitting surfaces) and its children, which sample the specular
//! lobes (the reflection child) and a rough thin wall's transmission (the refraction child):
//! each direction either can draw is shared by the power heuristic, p_a² / (p_a² + p_b²),
//! with K·p for the K light samples of a node, so nothing is counted twice and each lobe is
//! lit by whichever strategy finds its light best — a small emitter or a bright lamp of the
//! map by the light samples, a sharp lobe by its child.

use glam::Vec3;

use super::{Integrator, LobeDraw, Shading};
use crate::accel::{Accelerator, Ray};
use crate::render::bsdf::{power_heuristic, thin_transmission, Cosines, GltfLobes};

impl<A: Accelerator> Integrator<'_, A> {
    /// What the emission a lobe-sampled ray (`draw`) finds at `sh` along `ray` is worth: the
    /// power heuristic p_lobe² / (p_lobe² + (K·p_light)²), p_light the density per solid
    /// angle with which the parent's K points on the emitters reach this point of it
    /// (P(T)/A(T)·d²/|cos θ_x|). 1 where the ray was not drawn from a lobe, or the parent drew
    /// no points, or light sampling cannot find this triangle.
    pub(super) fn emission_weight(&self, ray: &Ray, sh: &Shading<'_>, draw: LobeDraw) -> f32 {
        let Some(em) = self.emitters else {
            return 1.0;
        };
        if draw.emitter_points == 0 || !(draw.pdf > 0.0 && draw.pdf.is_finite()) {
            return 1.0;
        }
        let h = &sh.hit;
        let Some(found) = em.find(h.instance, h.primitive, h.triangle) else {
            return 1.0;
        };
        let len = ray.dir.length();
        let dist = h.t * len;
        let cos_x = sh.surface.geometric_normal.dot(ray.dir / len).abs();
        let light = found.probability / found.emitter.area * dist * dist / cos_x;
        if !(light > 0.0 && light.is_finite()) {
            return 1.0;
        }
        power_heuristic(draw.pdf, draw.emitter_points as f32 * light)
    }

    /// f·|N·L| of the lobes at `sh` seen from `v` towards the point in direction `dir`, split
    /// into the diffuse (and sheen) and the specular (and thin-walled transmission) shares,
    /// each lobe a child samples weighed against the point, drawn with density `pdf`, one of
    /// `k` (`children`: which lobes the node's children sample).
    #[inline]
    pub(super) fn lobe_share(
        &self,
        sh: &Shading<'_>,
        l: &GltfLobes,
        v: Vec3,
        dir: Vec3,
        (k, pdf): (u32, f32),
        children: Children,
    ) -> (Vec3, Vec3) {
        let cos = l.cosines(sh.ns, v, dir);
        let f = l.eval(&cos);
        let mut specular =
            f.specular * specular_weight(l, children.specular, k, pdf, &cos, f.specular);
        if let Some(alpha_t) = sh.frosted {
            let t = thin_transmission::eval(l.transmitted(cos.n_dot_v), alpha_t, sh.ns, v, dir);
            if t.max_element() > 0.0 {
                let w = if children.transmission {
                    power_heuristic(
                        k as f32 * pdf,
                        thin_transmission::pdf(alpha_t, sh.ns, v, dir),
                    )
                } else {
                    1.0
                };
                specular += t * w;
            }
        }
        (f.diffuse + f.sheen, specular)
    }
}

/// Which lobes a node's children sample: the specular lobes (a reflection child) and the
/// thin-walled transmission (a refraction child through a rough thin wall); and the points
/// the node draws on the emitters (0: none), which the children's emission weights need.
#[derive(Debug, Clone, Copy)]
pub(super) struct Children {
    pub specular: bool,
    pub transmission: bool,
    pub emitter_points: u32,
}

impl Children {
    /// The children that can sample a direction `past_terminator` (above the shading normal,
    /// below the flat triangle: [`super::terminator`]) or not: the reflection child never goes
    /// below the flat triangle, so such a direction is the light's alone.
    #[inline]
    pub fn sampling(self, past_terminator: bool) -> Children {
        Children {
            specular: self.specular && !past_terminator,
            ..self
        }
    }
}

/// What the specular lobes' share of a point is worth (lobes `l`, whose specular term there,
/// at cosines `cos`, is `specular`; the point drawn with density `pdf` per solid angle, one of
/// `k`): 1 where no reflection child samples them, else the power heuristic
/// (K·p)² / ((K·p)² + p_lobe²) (the child's emission weight is the rest; a mirror lobe's
/// child takes it all).
#[inline]
fn specular_weight(
    l: &GltfLobes,
    child_specular: bool,
    k: u32,
    pdf: f32,
    cos: &Cosines,
    specular: Vec3,
) -> f32 {
    if !child_specular {
        1.0
    } else if specular.max_element() <= 0.0 {
        0.0
    } else {
        power_heuristic(k as f32 * pdf, l.reflection_pdf(cos))
    }
}

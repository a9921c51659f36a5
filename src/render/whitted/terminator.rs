//! Shadow rays past the shadow terminator. A smooth-shaded surface is lit wherever a light is
//! above its shading normal, but near a low-polygon model's silhouette against the light
//! (the terminator) such a light can be below the flat triangle itself: a shadow ray from the
//! hit point would enter the mesh, so those directions were dropped and the light's falloff
//! there ended in a hard, faceted edge (Suzanne's crown against the studio's softbox: a band
//! 3–5 pixels wide at 10–20 % of Cycles' luminance at 320×240). Such a ray starts instead
//! from the hit lifted onto the smooth surface the vertex normals describe
//! ([`crate::render::surface::PreparedScene::terminator_point`]) and passes its own triangle
//! (which it crosses below the lifted point), as Cycles' shadow rays do: what blocks it is any
//! other surface.

use glam::Vec3;

use super::{Integrator, RayCounts, Shading};
use crate::accel::{Accelerator, Ray};

impl<A: Accelerator> Integrator<'_, A> {
    /// Where node `sh`'s shadow rays past the terminator start: its hit lifted onto the smooth
    /// surface, moved off it as the node's other rays are (`None`: nothing to lift, flat
    /// shading or a concave patch, so such directions stay dark).
    pub(super) fn terminator_origin(&self, sh: &Shading<'_>) -> Option<Vec3> {
        let lifted = self.prepared.terminator_point(&sh.hit, sh.ng)?;
        Some(lifted + (sh.outside - sh.surface.position))
    }

    /// Where a shadow ray of node `sh` starts: on its far side (`back`: lit from behind),
    /// from its lifted point (`past_terminator`; found on first need and kept in `lifted`;
    /// `None` where there is nothing to lift), or just outside it.
    #[inline]
    pub(super) fn shadow_origin(
        &self,
        sh: &Shading<'_>,
        (back, past_terminator): (bool, bool),
        lifted: &mut Option<Option<Vec3>>,
    ) -> Option<Vec3> {
        if back {
            Some(sh.behind)
        } else if past_terminator {
            *lifted.get_or_insert_with(|| self.terminator_origin(sh))
        } else {
            Some(sh.outside)
        }
    }

    /// What reaches node `sh` along unit `dir` from `origin` (its [`Self::terminator_origin`])
    /// up to `tmax`: 1 or 0, or the transmittance walk's colour; the node's own triangle does
    /// not block.
    pub(super) fn terminator_visibility(
        &self,
        sh: &Shading<'_>,
        origin: Vec3,
        dir: Vec3,
        tmax: f32,
        counts: &mut RayCounts,
    ) -> Vec3 {
        let ray = Ray {
            origin,
            dir,
            tmin: 0.0,
            tmax,
        };
        counts.shadow += 1;
        let Some(h) = self.accel.intersect(&ray) else {
            return Vec3::ONE;
        };
        let own = (h.instance, h.primitive, h.triangle)
            == (sh.hit.instance, sh.hit.primitive, sh.hit.triangle);
        if !own {
            // Another surface first: it blocks, unless the walk finds it transmits.
            return if self.plan.transmittance_walk {
                self.shadow_walk(ray, true, counts)
            } else {
                Vec3::ZERO
            };
        }
        // Past the crossing of the own triangle, by its distance's rounding error: the
        // nearer the grazing, the more a point's error moves the crossing along the ray.
        let cos = dir.dot(sh.ng).abs().max(1e-3);
        let tmin = h.t * (1.0 + 1e-4) + 4.0 * sh.surface.offset / cos;
        if tmin.is_nan() || tmin >= tmax {
            return Vec3::ONE;
        }
        self.shadow_walk(Ray { tmin, ..ray }, true, counts)
    }
}

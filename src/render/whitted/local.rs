//! The local intensity of the tree's nodes,
//! I = ka Ia + Σi f(di) Ili Vi [kd (N·Li) + ks (V·Ri)^ns], for up to eight nodes at once.
//!
//! Light by light, every node's light sample is taken once and its shadow ray built; the
//! shadow rays of one light then go to the accelerator together (one 8-wide packet for the
//! roots of a camera packet, a single query for a lone node) and the answers weight the Phong
//! terms. Each lane's arithmetic is the same whatever the number of lanes, so a pixel traced
//! alone (`explain`) gets the bits of the same pixel traced in its packet.

use glam::Vec3;

use super::{Integrator, LightTerm, RayCounts, Shading};
use crate::accel::{lanes, Accelerator, LaneMask, Ray};

/// A node's local intensity, and for an observer its parts.
#[derive(Debug, Default)]
pub(super) struct Local {
    /// ka Ia (zero for surfaces lights do not shade).
    pub ambient: Vec3,
    /// The whole local term.
    pub value: Vec3,
    /// Each light's term, in light order; filled only when recording (`explain`).
    pub lights: Vec<LightTerm>,
}

impl<A: Accelerator> Integrator<'_, A> {
    /// The local intensity of each node in `nodes` (`None`: a ray that hit nothing, whose
    /// local term is zero) reached along `rays`. `packets` sends a light's shadow rays from
    /// several nodes as one packet; `record` fills [`Local::lights`].
    pub(super) fn local<const N: usize>(
        &self,
        rays: &[Ray; N],
        nodes: &[Option<Shading<'_>>; N],
        packets: bool,
        record: bool,
        counts: &mut RayCounts,
    ) -> [Local; N] {
        let mut out: [Local; N] = std::array::from_fn(|_| Local::default());
        // The lanes whose light terms need shadow rays.
        let mut lit: LaneMask = 0;
        for (lane, sh) in nodes.iter().enumerate() {
            let Some(sh) = sh else { continue };
            let p = sh.surface.phong;
            if !p.lit {
                // Colour only: I = kd.
                out[lane].value = p.kd * sh.base;
                continue;
            }
            let ambient = p.ka * sh.base * self.settings.ambient;
            out[lane].ambient = ambient;
            out[lane].value = ambient;
            if sh.shadow_rays {
                lit |= 1 << lane;
            }
        }
        if lit == 0 {
            return out;
        }
        for (li, light) in self.lights.iter().enumerate() {
            // Lanes without a shadow ray keep their own ray, which the query ignores.
            let mut shadow = *rays;
            let mut samples = [(0.0f32, 0.0f32, 0.0f32); N];
            let mut traced: LaneMask = 0;
            for lane in lanes(lit) {
                let Some(sh) = &nodes[lane] else { continue };
                let Some((ls, n_dot_l, ray)) = self.light_ray(light, sh) else {
                    continue;
                };
                if let Some(ray) = ray {
                    shadow[lane] = ray;
                    samples[lane] = (ls.distance, ls.attenuation, n_dot_l);
                    traced |= 1 << lane;
                } else if record {
                    // The light is behind the surface: it cannot reach this side.
                    out[lane].lights.push(LightTerm {
                        light: li,
                        distance: ls.distance,
                        attenuation: ls.attenuation,
                        n_dot_l,
                        visibility: Vec3::ZERO,
                        shadow_ray: false,
                        diffuse: Vec3::ZERO,
                        specular: Vec3::ZERO,
                        contribution: Vec3::ZERO,
                    });
                }
            }
            if traced == 0 {
                continue;
            }
            let visibility = self.visibility(&shadow, traced, packets, counts);
            for lane in lanes(traced) {
                let Some(sh) = &nodes[lane] else { continue };
                let p = sh.surface.phong;
                let (distance, attenuation, n_dot_l) = samples[lane];
                let to_light = shadow[lane].dir;
                let diffuse = p.kd * sh.base * n_dot_l;
                let specular = if p.highlight && p.ks.max_element() > 0.0 {
                    // R: the light's direction mirrored about N.
                    let view = -rays[lane].dir.normalize();
                    let r = 2.0 * n_dot_l * sh.ns - to_light;
                    p.ks * view.dot(r).max(0.0).powf(p.ns)
                } else {
                    Vec3::ZERO
                };
                let contribution =
                    attenuation * light.intensity * visibility[lane] * (diffuse + specular);
                out[lane].value += contribution;
                if record {
                    out[lane].lights.push(LightTerm {
                        light: li,
                        distance,
                        attenuation,
                        n_dot_l,
                        visibility: visibility[lane],
                        shadow_ray: true,
                        diffuse,
                        specular,
                        contribution,
                    });
                }
            }
        }
        out
    }

    /// What reaches along each shadow ray of the lanes `traced`: 1 (clear) or 0 (blocked),
    /// or with the transmittance walk the product of the kt crossed. With `packets`, several
    /// rays go as one 8-wide occlusion query.
    fn visibility<const N: usize>(
        &self,
        shadow: &[Ray; N],
        traced: LaneMask,
        packets: bool,
        counts: &mut RayCounts,
    ) -> [Vec3; N] {
        let mut out = [Vec3::ZERO; N];
        if !self.plan.transmittance_walk && packets && traced.count_ones() > 1 {
            if let Ok(rays8) = <&[Ray; 8]>::try_from(&shadow[..]) {
                // A packet of one gains nothing over the single-ray query (callgrind: the
                // same instruction count), which is what a lone node makes.
                counts.shadow += u64::from(traced.count_ones());
                let occluded = self.accel.occluded8(rays8, traced);
                for lane in lanes(traced) {
                    if occluded & (1 << lane) == 0 {
                        out[lane] = Vec3::ONE;
                    }
                }
                return out;
            }
        }
        for lane in lanes(traced) {
            out[lane] = self.shadow(shadow[lane], counts);
        }
        out
    }
}

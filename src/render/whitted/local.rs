//! The local intensity of the tree's nodes,
//! I = ka Ia + Σi f(di) Ili Vi [kd (N·Li) + ks (V·Ri)^ns], for up to eight nodes at once.
//!
//! Light by light, every node's light sample is taken once and its shadow ray built; the
//! shadow rays of one light then go to the accelerator together (one 8-wide packet for the
//! roots of a camera packet, a single query for a lone node) and the answers weight the Phong
//! terms. Each lane's arithmetic is the same whatever the number of lanes, so a pixel traced
//! alone (`explain`) gets the bits of the same pixel traced in its packet.

// Lane loops index several arrays in step: the shape the compiler vectorises.
#![allow(clippy::needless_range_loop)]

use glam::Vec3;

use super::{shadow_tmax, Integrator, LightTerm, RayCounts, Shading};
use crate::accel::{lanes, Accelerator, LaneMask, Ray, Rays8};
use crate::render::bsdf::thin_transmission;
use crate::render::lights::RenderLight;

/// A node's local intensity, and for an observer its parts.
#[derive(Debug, Default)]
pub(super) struct Local {
    /// ka Ia (zero for surfaces lights do not shade).
    pub ambient: Vec3,
    /// What the surface emits (part of `value`).
    pub emission: Vec3,
    /// The whole local term.
    pub value: Vec3,
    /// Each light's term, in light order; filled only when recording (`explain`).
    pub lights: Vec<LightTerm>,
}

/// What the light terms of up to eight nodes need, as arrays (x, y, z of every lane
/// together) so each light's arithmetic runs over the lanes side by side.
struct Lanes<const N: usize> {
    /// The hit points.
    p: [[f32; N]; 3],
    /// Shading and geometric normals on the side the rays came from.
    ns: [[f32; N]; 3],
    ng: [[f32; N]; 3],
    /// Where the shadow rays start.
    origin: [[f32; N]; 3],
    /// V, towards the ray's origin (highlight lanes only).
    view: [[f32; N]; 3],
    /// kd times the texture's base colour, and ks.
    kd: [[f32; N]; 3],
    ks: [[f32; N]; 3],
    /// The Phong exponent ns.
    shininess: [f32; N],
    /// Lanes with a highlight term.
    highlight: LaneMask,
    /// Lanes the glTF BRDF shades (their terms come from their lobes, not kd and ks).
    gltf: LaneMask,
    /// Lanes lit from behind too (diffuse transmission, or a rough thin wall's transmission),
    /// and where their shadow rays to lights behind start.
    thin: LaneMask,
    behind: [[f32; N]; 3],
    /// Of those, the rough thin walls: α_t of their thin-walled BTDF (0 elsewhere).
    frosted: [f32; N],
    /// The rough thin walls that send a refraction child: lights behind them are tested
    /// opaquely (what reaches through a second wall is the child's, which meets that wall as
    /// a node and is lit there).
    frosted_child: LaneMask,
}

/// One light as seen from every lane: unit direction to it, distance, f(d) (with the range
/// and cone factors), and which lanes it reaches at all.
struct LightLanes<const N: usize> {
    to_light: [[f32; N]; 3],
    distance: [f32; N],
    attenuation: [f32; N],
    reaches: LaneMask,
}

impl<A: Accelerator> Integrator<'_, A> {
    /// The local intensity of each node in `nodes` (`None`: a ray that hit nothing, whose
    /// local term is zero) reached along `rays`; at most eight nodes. `packets` sends a
    /// light's shadow rays from several nodes as one packet; `record` fills [`Local::lights`].
    /// Only the rays of the nodes in `counted` are counted (`explain` follows one lane of the
    /// packet it traces). The nodes are at tree depth `depth`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn local<const N: usize>(
        &self,
        rays: &[Ray; N],
        nodes: &[Option<Shading<'_>>; N],
        packets: bool,
        record: bool,
        counted: LaneMask,
        depth: u32,
        counts: &mut RayCounts,
    ) -> [Local; N] {
        const { assert!(N <= 8) };
        let mut out: [Local; N] = std::array::from_fn(|_| Local::default());
        // The lanes whose light terms need shadow rays, and their data side by side.
        let mut lit: LaneMask = 0;
        let mut v = Lanes {
            p: [[0.0; N]; 3],
            ns: [[0.0; N]; 3],
            ng: [[0.0; N]; 3],
            origin: [[0.0; N]; 3],
            view: [[0.0; N]; 3],
            kd: [[0.0; N]; 3],
            ks: [[0.0; N]; 3],
            shininess: [0.0; N],
            highlight: 0,
            gltf: 0,
            thin: 0,
            behind: [[0.0; N]; 3],
            frosted: [0.0; N],
            frosted_child: 0,
        };
        let refraction_child = depth < self.settings.max_depth && self.plan.refraction;
        let mut value = [[0.0f32; N]; 3];
        for (lane, sh) in nodes.iter().enumerate() {
            let Some(sh) = sh else { continue };
            let p = sh.surface.phong;
            let c = &sh.c;
            let kd = c.kd;
            out[lane].emission = c.emission;
            if !p.lit {
                // Colour only: I = kd (and what the surface emits).
                out[lane].value = kd + c.emission;
                continue;
            }
            // Emission is a term of the local intensity: I = e + ka·Ia + Σ … (DESIGN §8). Where
            // the environment lights the surface, the ambient term (which stood in for it) is
            // off.
            let ambient = if self.sky.is_some() {
                Vec3::ZERO
            } else {
                c.ka * self.settings.ambient
            };
            out[lane].ambient = ambient;
            if !sh.shadow_rays {
                out[lane].value = ambient + c.emission;
                continue;
            }
            lit |= 1 << lane;
            // The hit's own ks (textures sampled), not the material's at its factors: a
            // metallic texture can give a highlight where the factors have none.
            let gltf = sh.lobes.is_some();
            v.gltf |= LaneMask::from(gltf) << lane;
            v.frosted[lane] = sh.frosted.unwrap_or(0.0);
            v.frosted_child |= LaneMask::from(sh.frosted.is_some() && refraction_child) << lane;
            let thin = sh.lobes.is_some_and(|l| l.lit_from_behind()) || sh.frosted.is_some();
            v.thin |= LaneMask::from(thin) << lane;
            for axis in 0..3 {
                v.behind[axis][lane] = sh.behind[axis];
            }
            let highlight = !gltf && p.highlight && super::any_positive(c.ks);
            let view = if highlight || gltf {
                v.highlight |= LaneMask::from(highlight) << lane;
                -rays[lane].dir.normalize()
            } else {
                Vec3::ZERO
            };
            for axis in 0..3 {
                value[axis][lane] = ambient[axis] + c.emission[axis];
                v.p[axis][lane] = sh.surface.position[axis];
                v.ns[axis][lane] = sh.ns[axis];
                v.ng[axis][lane] = sh.ng[axis];
                v.origin[axis][lane] = sh.outside[axis];
                v.view[axis][lane] = view[axis];
                v.kd[axis][lane] = kd[axis];
                v.ks[axis][lane] = c.ks[axis];
            }
            v.shininess[lane] = c.ns;
        }
        if lit == 0 {
            return out;
        }
        for (li, light) in self.lights.iter().enumerate() {
            let l = light_lanes(light, &v.p, lit);
            // N·L and Ng·L; the shadow ray goes only where the light is in front of both
            // (otherwise it cannot reach this side).
            let mut n_dot_l = [0.0f32; N];
            let mut ng_dot_l = [0.0f32; N];
            for i in 0..N {
                let (x, y, z) = (l.to_light[0][i], l.to_light[1][i], l.to_light[2][i]);
                n_dot_l[i] = v.ns[0][i] * x + v.ns[1][i] * y + v.ns[2][i] * z;
                ng_dot_l[i] = v.ng[0][i] * x + v.ng[1][i] * y + v.ng[2][i] * z;
            }
            let mut traced: LaneMask = 0;
            let mut behind: LaneMask = 0;
            for i in 0..N {
                let front = !(ng_dot_l[i] <= 0.0 || n_dot_l[i] <= 0.0);
                traced |= LaneMask::from(front) << i;
                // A thin diffusely transmitting surface, or a rough thin wall, is lit from
                // behind as well.
                let back = v.thin & (1 << i) != 0 && ng_dot_l[i] < 0.0 && n_dot_l[i] < 0.0;
                behind |= LaneMask::from(back) << i;
            }
            behind &= l.reaches;
            traced = (traced & l.reaches) | behind;
            // glTF lanes where the light is above the shading normal but below the flat
            // triangle (past the shadow terminator): their shadow rays start from the lifted
            // point ([`super::terminator`]). The seed's Phong lanes keep its rule.
            let mut past: LaneMask = 0;
            for i in 0..N {
                let p = ng_dot_l[i] <= 0.0 && n_dot_l[i] > 0.0;
                past |= LaneMask::from(p) << i;
            }
            past &= l.reaches & v.gltf & !traced;
            // A lane the light reaches but no shadow ray goes to (what `explain` records).
            let unlit = |lane: usize| LightTerm {
                light: li,
                distance: l.distance[lane],
                attenuation: l.attenuation[lane],
                n_dot_l: n_dot_l[lane],
                visibility: Vec3::ZERO,
                shadow_ray: false,
                diffuse: Vec3::ZERO,
                specular: Vec3::ZERO,
                contribution: Vec3::ZERO,
                brdf: None,
            };
            if traced | past == 0 {
                if record {
                    for lane in lanes(l.reaches) {
                        out[lane].lights.push(unlit(lane));
                    }
                }
                continue;
            }
            let mut visibility = if traced == 0 {
                [[0.0f32; N]; 3]
            } else if behind == 0 {
                self.visibility(&v.origin, &l, (traced, 0), packets, counted, counts)
            } else {
                let mut origin = v.origin;
                for lane in lanes(behind) {
                    for axis in 0..3 {
                        origin[axis][lane] = v.behind[axis][lane];
                    }
                }
                let opaque = behind & v.frosted_child;
                self.visibility(&origin, &l, (traced, opaque), packets, counted, counts)
            };
            if past != 0 {
                let mut ignored = RayCounts::default();
                for lane in lanes(past) {
                    let Some(sh) = nodes[lane].as_ref() else {
                        continue;
                    };
                    let Some(origin) = self.terminator_origin(sh) else {
                        continue;
                    };
                    let c = if counted & (1 << lane) != 0 {
                        &mut *counts
                    } else {
                        &mut ignored
                    };
                    // The light's direction and distance from the hit itself: the lift is a
                    // fraction of a triangle, the light is far beyond it.
                    let ray = shadow_ray(&v.origin, &l, lane);
                    let t = self.terminator_visibility(sh, origin, ray.dir, ray.tmax, c);
                    for axis in 0..3 {
                        visibility[axis][lane] = t[axis];
                    }
                    traced |= 1 << lane;
                }
            }
            if record {
                for lane in lanes(l.reaches & !traced) {
                    out[lane].lights.push(unlit(lane));
                }
            }
            // R·V for the highlight: R is the light's direction mirrored about N.
            let mut specular = [[0.0f32; N]; 3];
            let highlight = traced & v.highlight;
            if highlight != 0 {
                let mut r_dot_v = [0.0f32; N];
                for i in 0..N {
                    let k = 2.0 * n_dot_l[i];
                    let r = [
                        k * v.ns[0][i] - l.to_light[0][i],
                        k * v.ns[1][i] - l.to_light[1][i],
                        k * v.ns[2][i] - l.to_light[2][i],
                    ];
                    r_dot_v[i] =
                        (v.view[0][i] * r[0] + v.view[1][i] * r[1] + v.view[2][i] * r[2]).max(0.0);
                }
                for i in lanes(highlight) {
                    let power = r_dot_v[i].powf(v.shininess[i]);
                    for axis in 0..3 {
                        specular[axis][i] = v.ks[axis][i] * power;
                    }
                }
            }
            let mut contribution = [[0.0f32; N]; 3];
            for axis in 0..3 {
                let intensity = light.intensity[axis];
                for i in 0..N {
                    let diffuse = v.kd[axis][i] * n_dot_l[i];
                    contribution[axis][i] = l.attenuation[i]
                        * intensity
                        * visibility[axis][i]
                        * (diffuse + specular[axis][i]);
                    if traced & !v.gltf & (1 << i) != 0 {
                        value[axis][i] += contribution[axis][i];
                    }
                }
            }
            // The glTF BRDF's lanes: f·(N·L) of their lobes in place of the Phong terms.
            let mut brdf = [None; N];
            for lane in lanes(traced & v.gltf) {
                let Some(lobes) = nodes[lane].as_ref().and_then(|sh| sh.lobes) else {
                    continue;
                };
                let at = |a: &[[f32; N]; 3]| Vec3::new(a[0][lane], a[1][lane], a[2][lane]);
                let cos = lobes.cosines(at(&v.ns), at(&v.view), at(&l.to_light));
                let mut e = lobes.eval(&cos);
                if behind & (1 << lane) != 0 && v.frosted[lane] > 0.0 {
                    // Through a rough thin wall: its thin-walled BTDF (a ray cannot find a
                    // punctual light, so the refraction child never does).
                    e.specular += thin_transmission::eval(
                        lobes.transmitted(cos.n_dot_v),
                        v.frosted[lane],
                        at(&v.ns),
                        at(&v.view),
                        at(&l.to_light),
                    );
                }
                let vis = at(&visibility);
                let term = light.intensity
                    * vis
                    * (e.diffuse + e.specular + e.sheen)
                    * l.attenuation[lane];
                for axis in 0..3 {
                    contribution[axis][lane] = term[axis];
                    value[axis][lane] += term[axis];
                }
                brdf[lane] = Some(e);
            }
            if record {
                for lane in lanes(traced) {
                    let at = |a: &[[f32; N]; 3]| Vec3::new(a[0][lane], a[1][lane], a[2][lane]);
                    out[lane].lights.push(LightTerm {
                        light: li,
                        distance: l.distance[lane],
                        attenuation: l.attenuation[lane],
                        n_dot_l: n_dot_l[lane],
                        visibility: at(&visibility),
                        shadow_ray: true,
                        diffuse: brdf[lane].map_or(at(&v.kd) * n_dot_l[lane], |e| e.diffuse),
                        specular: brdf[lane].map_or(at(&specular), |e| e.specular),
                        contribution: at(&contribution),
                        brdf: brdf[lane],
                    });
                }
            }
        }
        for lane in lanes(lit) {
            out[lane].value = Vec3::new(value[0][lane], value[1][lane], value[2][lane]);
        }
        out
    }

    /// What reaches along the shadow ray of each lane in `traced` (from `origin` towards
    /// light `l`): 1 (clear) or 0 (blocked), or with the transmittance walk the product of the
    /// kt crossed, as r, g, b arrays. With `packets`, several rays go as one 8-wide occlusion
    /// query.
    fn visibility<const N: usize>(
        &self,
        origin: &[[f32; N]; 3],
        l: &LightLanes<N>,
        (traced, opaque): (LaneMask, LaneMask),
        packets: bool,
        counted: LaneMask,
        counts: &mut RayCounts,
    ) -> [[f32; N]; 3] {
        let mut out = [[0.0f32; N]; 3];
        if !self.plan.transmittance_walk && packets && traced.count_ones() > 1 {
            // (A packet of one gains nothing over the single-ray query, callgrind: the same
            // instruction count; a lone node makes the single query.)
            counts.shadow += u64::from((traced & counted).count_ones());
            let occluded = self.accel.occluded8_soa(&shadow_packet(origin, l), traced);
            for lane in lanes(traced & !occluded) {
                for axis in out.iter_mut() {
                    axis[lane] = 1.0;
                }
            }
            return out;
        }
        let mut ignored = RayCounts::default();
        for lane in lanes(traced) {
            let c = if counted & (1 << lane) != 0 {
                &mut *counts
            } else {
                &mut ignored
            };
            let ray = shadow_ray(origin, l, lane);
            let t = self.shadow_walk(ray, opaque & (1 << lane) == 0, c);
            for axis in 0..3 {
                out[axis][lane] = t[axis];
            }
        }
        out
    }
}

/// Light `light` from the points `p` of the lanes `lit`: what [`RenderLight::sample`] says
/// for each, with the arithmetic of plain point and directional lights over all lanes at once.
#[inline]
fn light_lanes<const N: usize>(
    light: &RenderLight,
    p: &[[f32; N]; 3],
    lit: LaneMask,
) -> LightLanes<N> {
    let mut l = LightLanes {
        to_light: [[0.0; N]; 3],
        distance: [0.0; N],
        attenuation: [0.0; N],
        reaches: 0,
    };
    match (light.position, light.range, light.cone) {
        (Some(pos), None, None) => {
            // RenderLight::sample's formulas, operation for operation (the same bits).
            for i in 0..N {
                let v = [pos.x - p[0][i], pos.y - p[1][i], pos.z - p[2][i]];
                let d = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                for axis in 0..3 {
                    l.to_light[axis][i] = v[axis] / d;
                }
                l.distance[i] = d;
                l.attenuation[i] = light.attenuation.at(d);
            }
            for i in 0..N {
                let reaches =
                    !(l.distance[i].is_nan() || l.distance[i] <= 0.0) && l.attenuation[i] > 0.0;
                l.reaches |= LaneMask::from(reaches) << i;
            }
            l.reaches &= lit;
        }
        _ => {
            for lane in lanes(lit) {
                let point = Vec3::new(p[0][lane], p[1][lane], p[2][lane]);
                let Some(s) = light.sample(point) else {
                    continue;
                };
                for axis in 0..3 {
                    l.to_light[axis][lane] = s.to_light[axis];
                }
                l.distance[lane] = s.distance;
                l.attenuation[lane] = s.attenuation;
                l.reaches |= 1 << lane;
            }
        }
    }
    l
}

/// The shadow ray of lane `lane` towards light `l` from `origin`: [`super::shadow_ray`]'s rule
/// (stop short of the light so it never occludes itself).
#[inline]
fn shadow_ray<const N: usize>(origin: &[[f32; N]; 3], l: &LightLanes<N>, lane: usize) -> Ray {
    let at = |a: &[[f32; N]; 3]| Vec3::new(a[0][lane], a[1][lane], a[2][lane]);
    Ray {
        origin: at(origin),
        dir: at(&l.to_light),
        tmin: 0.0,
        tmax: shadow_tmax(l.distance[lane]),
    }
}

/// The shadow rays of every lane as one packet (lanes past `N` are never active).
#[inline]
fn shadow_packet<const N: usize>(origin: &[[f32; N]; 3], l: &LightLanes<N>) -> Rays8 {
    let mut rays = Rays8 {
        origin: [[0.0; 8]; 3],
        dir: [[0.0; 8]; 3],
        tmin: [0.0; 8],
        tmax: [0.0; 8],
    };
    for i in 0..N.min(8) {
        for axis in 0..3 {
            rays.origin[axis][i] = origin[axis][i];
            rays.dir[axis][i] = l.to_light[axis][i];
        }
        rays.tmax[i] = shadow_tmax(l.distance[i]);
    }
    rays
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::lights::{Attenuation, LightSource};

    fn light(position: Option<Vec3>, range: Option<f32>, cone: Option<(f32, f32)>) -> RenderLight {
        RenderLight {
            name: String::new(),
            source: LightSource::CommandLine,
            position,
            direction: Vec3::new(0.3, -1.0, 0.2).normalize(),
            intensity: Vec3::ONE,
            attenuation: Attenuation::new(0.5, 0.1, 0.02).unwrap(),
            range,
            cone,
        }
    }

    /// The lanes' light arithmetic is `RenderLight::sample`, bit for bit, for every kind of
    /// light, and leaves out the lanes it cannot reach and those not asked for.
    #[test]
    fn light_lanes_are_the_light_sample_of_each_lane() {
        let points = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.5, -2.0, 0.25),
            Vec3::new(-3.0, 1.0, 7.0),
            Vec3::new(2.0, 5.0, 1.0), // the point light's own position
            Vec3::new(1e-3, 4.9, 1.0),
            Vec3::new(40.0, -30.0, 20.0),
            Vec3::new(-0.5, 0.5, -0.5),
            Vec3::new(f32::NAN, 0.0, 0.0),
        ];
        let mut p = [[0.0f32; 8]; 3];
        for (i, q) in points.iter().enumerate() {
            for axis in 0..3 {
                p[axis][i] = q[axis];
            }
        }
        let at = Some(Vec3::new(2.0, 5.0, 1.0));
        let lights = [
            light(at, None, None),
            light(at, Some(12.0), None),
            light(at, None, Some((0.7, 0.9))),
            light(None, None, None),
        ];
        for (k, l) in lights.iter().enumerate() {
            let lit: LaneMask = 0b1111_1101;
            let got = light_lanes(l, &p, lit);
            for (i, q) in points.iter().enumerate() {
                let want = l.sample(*q).filter(|_| lit & (1 << i) != 0);
                assert_eq!(
                    got.reaches & (1 << i) != 0,
                    want.is_some(),
                    "light {k} lane {i}"
                );
                let Some(s) = want else { continue };
                let to_light =
                    Vec3::new(got.to_light[0][i], got.to_light[1][i], got.to_light[2][i]);
                assert_eq!(to_light, s.to_light, "light {k} lane {i}");
                assert_eq!(got.distance[i], s.distance, "light {k} lane {i}");
                assert_eq!(got.attenuation[i], s.attenuation, "light {k} lane {i}");
            }
        }
    }

    /// Shadow rays stop short of a light at a distance and run on to infinity for a light
    /// at infinity, as the single-ray rule says, in packets and alone.
    #[test]
    fn shadow_rays_follow_the_single_ray_rule() {
        let origin = [[1.0; 8], [2.0; 8], [3.0; 8]];
        let mut l = LightLanes {
            to_light: [[0.0; 8], [1.0; 8], [0.0; 8]],
            distance: [10.0; 8],
            attenuation: [1.0; 8],
            reaches: 0xff,
        };
        l.distance[3] = f32::INFINITY;
        let rays = shadow_packet(&origin, &l);
        for i in 0..8 {
            assert_eq!(rays.ray(i), shadow_ray(&origin, &l, i));
            let ls = crate::render::lights::LightSample {
                to_light: Vec3::Y,
                distance: l.distance[i],
                attenuation: 1.0,
            };
            assert_eq!(
                rays.ray(i),
                super::super::shadow_ray(Vec3::new(1.0, 2.0, 3.0), &ls)
            );
        }
    }
}

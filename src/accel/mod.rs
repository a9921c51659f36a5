//! Acceleration structures: the stage between the [`Scene`](crate::scene::Scene) and the
//! renderer. They answer two questions about rays, closest hit and occlusion, for single rays
//! and 8-wide packets, and map hits back to the scene's instances, primitives and triangles.
//!
//! The renderer is generic over [`Accelerator`], so a query is a static call (no dynamic
//! dispatch per ray).

pub mod embree;
pub mod obvhs;

use glam::Vec3;

/// A ray segment: points `origin + t·dir` for `t` in `[tmin, tmax]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (need not be unit length; `t` is measured in its units).
    pub dir: Vec3,
    /// Nearest accepted distance.
    pub tmin: f32,
    /// Farthest accepted distance.
    pub tmax: f32,
}

/// Eight rays as a structure of arrays (x, y, z of every lane together): the layout packet
/// traversal consumes, and the one a camera fills eight rays at a time in without shuffling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rays8 {
    /// Origins: x, y and z of the eight lanes.
    pub origin: [[f32; 8]; 3],
    /// Directions, likewise.
    pub dir: [[f32; 8]; 3],
    /// Nearest accepted distances.
    pub tmin: [f32; 8],
    /// Farthest accepted distances.
    pub tmax: [f32; 8],
}

impl Rays8 {
    /// Lane `i` as a [`Ray`].
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        Ray {
            origin: Vec3::new(self.origin[0][i], self.origin[1][i], self.origin[2][i]),
            dir: Vec3::new(self.dir[0][i], self.dir[1][i], self.dir[2][i]),
            tmin: self.tmin[i],
            tmax: self.tmax[i],
        }
    }

    /// The eight lanes as [`Ray`]s.
    #[inline]
    pub fn to_rays(&self) -> [Ray; 8] {
        std::array::from_fn(|i| self.ray(i))
    }

    /// Eight [`Ray`]s as arrays.
    #[inline]
    pub fn from_rays(rays: &[Ray; 8]) -> Rays8 {
        let mut p = Rays8 {
            origin: [[0.0; 8]; 3],
            dir: [[0.0; 8]; 3],
            tmin: [0.0; 8],
            tmax: [0.0; 8],
        };
        for (i, r) in rays.iter().enumerate() {
            for axis in 0..3 {
                p.origin[axis][i] = r.origin[axis];
                p.dir[axis][i] = r.dir[axis];
            }
            p.tmin[i] = r.tmin;
            p.tmax[i] = r.tmax;
        }
        p
    }
}

/// Where a ray first met the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray, in units of `ray.dir`.
    pub t: f32,
    /// Barycentric coordinate of the triangle's second vertex.
    pub u: f32,
    /// Barycentric coordinate of the triangle's third vertex.
    pub v: f32,
    /// Index into [`Scene::instances`](crate::scene::Scene::instances).
    pub instance: u32,
    /// Index into the instance's mesh's primitives.
    pub primitive: u32,
    /// Triangle index within the primitive.
    pub triangle: u32,
}

/// Lanes of an 8-wide packet, bit `i` for lane `i`.
pub type LaneMask = u8;

/// The lanes set in `mask`, lowest first.
#[inline]
pub fn lanes(mask: LaneMask) -> impl Iterator<Item = usize> {
    // Bit by bit (lowest first), so a mask of one lane costs one step, not eight.
    let mut rest = mask;
    std::iter::from_fn(move || {
        if rest == 0 {
            return None;
        }
        let lane = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        Some(lane)
    })
}

/// Closest-hit and occlusion queries over a built scene. Implementations are safe to query
/// from many threads at once.
pub trait Accelerator: Send + Sync {
    /// The nearest hit on the ray in `[tmin, tmax]`, if any.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;

    /// Whether anything lies on the ray in `[tmin, tmax]` (any hit, early out).
    fn occluded(&self, ray: &Ray) -> bool;

    /// Closest hits of up to eight rays; lanes not in `active` are left `None`.
    fn intersect8(&self, rays: &[Ray; 8], active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        for (i, (ray, hit)) in rays.iter().zip(hits.iter_mut()).enumerate() {
            *hit = if active & (1 << i) != 0 {
                self.intersect(ray)
            } else {
                None
            };
        }
    }

    /// [`Accelerator::intersect8`] of rays given as arrays; the default unpacks them.
    fn intersect8_soa(&self, rays: &Rays8, active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        self.intersect8(&rays.to_rays(), active, hits);
    }

    /// Occlusion of up to eight rays: the returned mask has a bit set for each occluded lane.
    fn occluded8(&self, rays: &[Ray; 8], active: LaneMask) -> LaneMask {
        let mut out = 0;
        for (i, ray) in rays.iter().enumerate() {
            if active & (1 << i) != 0 && self.occluded(ray) {
                out |= 1 << i;
            }
        }
        out
    }

    /// [`Accelerator::occluded8`] of rays given as arrays; the default unpacks them.
    fn occluded8_soa(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.occluded8(&rays.to_rays(), active)
    }

    /// [`Accelerator::occluded8_soa`] of rays that share an origin but not a direction (a
    /// hit's shadow rays towards the sky), for backends with a traversal meant for such
    /// packets; the default is `occluded8_soa`.
    fn occluded8_scattered(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.occluded8_soa(rays, active)
    }
}

/// BVH build quality (Embree's low / medium / high).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
pub enum BuildQuality {
    /// Fastest build, slower queries.
    Low,
    /// Embree's default balance.
    #[default]
    Medium,
    /// Spatial splits: slowest build, fastest queries.
    High,
}

/// How to build an acceleration structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BuildOptions {
    /// BVH quality.
    pub quality: BuildQuality,
    /// Embree's robust mode (watertight traversal, slower).
    pub robust: bool,
    /// Embree's compact mode (`RTC_SCENE_FLAG_COMPACT`): leaves that index the vertex
    /// buffers instead of copying the triangles' vertices, for scenes that do not fit
    /// otherwise; slower to trace.
    pub compact: bool,
}

/// Which BVH library answers the queries: [`embree::EmbreeScene`] or
/// [`obvhs::ObvhsScene`]. (The variants' docs are the command line's help.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// Intel Embree, the system's shared library (instances traced as instances).
    #[default]
    Embree,
    /// The pure-Rust compressed wide BVH of the obvhs crate (instances flattened to world
    /// space; no robust mode, no packet traversal).
    Obvhs,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_set_bits_lowest_first() {
        for mask in 0..=LaneMask::MAX {
            let want: Vec<usize> = (0..8).filter(|i| mask & (1 << i) != 0).collect();
            assert_eq!(lanes(mask).collect::<Vec<_>>(), want, "mask {mask:#010b}");
        }
    }
}

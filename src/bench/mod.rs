//! Benchmark helpers shared by `raytree bench` and the Criterion benches in `benches/`: fixed,
//! deterministic ray sets of a frame, traced in parallel through any [`Accelerator`], and
//! facts about the machine (CPU model, peak memory).
//!
//! The ray sets are what a Whitted render of the frame traces first, regenerated outside the
//! renderer so both backends (and the renderer's own replay) see exactly the same rays:
//! - **primary**: one camera ray through each pixel centre, grouped in the renderer's 4×2-pixel
//!   packets, 32×32 tiles row by row and the packets row by row inside a tile (the renderer
//!   sweeps bands of rows in 32-pixel columns: the same packets in a similar order);
//! - **shadow**: from each primary hit towards each light that faces it, spawned as the renderer
//!   spawns them (the same origin offset, `tmax` just short of the light); a packet holds the
//!   lanes of one primary packet towards one light;
//! - **incoherent**: one cosine-distributed bounce per primary hit about the geometric normal
//!   on the side the camera ray came from, seeded by the pixel (deterministic).
//!
//! The primary hits that seed the shadow and incoherent sets come from the accelerator passed
//! to [`RaySets::generate`] (`raytree bench` always uses Embree), so every backend is then
//! measured on the same rays.

pub mod replay;

use rayon::prelude::*;

use crate::accel::{Accelerator, Hit, LaneMask, Ray};
use crate::render::surface::PreparedScene;
use crate::render::{RenderCamera, RenderLight, TILE_SIZE};
use crate::scene::Scene;

/// Up to eight rays traced together; lanes not in `active` hold a copy of an active ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// The rays.
    pub rays: [Ray; 8],
    /// Bit `i` set: lane `i` is a real ray.
    pub active: LaneMask,
}

impl Packet {
    /// The active rays.
    pub fn active_rays(&self) -> impl Iterator<Item = &Ray> + '_ {
        self.rays
            .iter()
            .enumerate()
            .filter(move |(i, _)| self.active & (1 << i) != 0)
            .map(|(_, r)| r)
    }

    /// Builds a packet from up to eight optional lanes; `None` if no lane is set.
    fn from_lanes(lanes: &[Option<Ray>; 8]) -> Option<Packet> {
        let first = lanes.iter().flatten().next().copied()?;
        let mut active = 0;
        let rays = std::array::from_fn(|i| match lanes[i] {
            Some(r) => {
                active |= 1 << i;
                r
            }
            None => first,
        });
        Some(Packet { rays, active })
    }
}

/// The ray sets of one frame (see the [module docs](self)).
#[derive(Debug, Clone, Default)]
pub struct RaySets {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Camera rays in 4×2-pixel packets.
    pub primary: Vec<Packet>,
    /// Number of camera rays (active lanes of `primary`): width × height.
    pub primary_rays: u64,
    /// Camera rays that hit something (in the generating accelerator).
    pub primary_hits: u64,
    /// Shadow rays, a packet per (primary packet, light) with at least one lane.
    pub shadow: Vec<Packet>,
    /// Number of shadow rays (active lanes of `shadow`).
    pub shadow_rays: u64,
    /// One cosine bounce per primary hit.
    pub incoherent: Vec<Ray>,
}

/// Packets per parallel work item (a 32×32 tile's worth of camera rays).
const PACKETS_PER_CHUNK: usize = 128;
/// Single rays per parallel work item.
const RAYS_PER_CHUNK: usize = 1024;

// The renderer's hash, facing normals, spawn and shadow-ray rules, so the bench's ray sets
// are the renderer's.
use crate::render::whitted::{facing_normals, shadow_ray, spawn};
use crate::render::{hash, unit};

impl RaySets {
    /// The ray sets of a `width`×`height` frame of `scene` seen by `camera` and lit by
    /// `lights`, with the primary hits found by `accel`. Runs on the current rayon pool.
    pub fn generate<A: Accelerator>(
        scene: &Scene,
        accel: &A,
        camera: &RenderCamera,
        lights: &[RenderLight],
        width: u32,
        height: u32,
    ) -> RaySets {
        let primary = primary_packets(camera, width, height);
        let primary_rays = primary.iter().map(|p| p.active.count_ones() as u64).sum();
        let prepared = PreparedScene::new(scene);
        let parts: Vec<(u64, Vec<Packet>, Vec<Ray>)> = primary
            .par_chunks(PACKETS_PER_CHUNK)
            .enumerate()
            .map(|(ci, chunk)| {
                let mut hits_n = 0;
                let mut shadow = Vec::new();
                let mut bounces = Vec::new();
                let mut hits = [None; 8];
                for (pi, packet) in chunk.iter().enumerate() {
                    accel.intersect8(&packet.rays, packet.active, &mut hits);
                    let seed_base = ((ci * PACKETS_PER_CHUNK + pi) * 8) as u32;
                    secondary(
                        &prepared,
                        lights,
                        packet,
                        &hits,
                        seed_base,
                        &mut hits_n,
                        &mut shadow,
                        &mut bounces,
                    );
                }
                (hits_n, shadow, bounces)
            })
            .collect();
        let mut sets = RaySets {
            width,
            height,
            primary,
            primary_rays,
            ..Default::default()
        };
        for (h, s, b) in parts {
            sets.primary_hits += h;
            sets.shadow.extend(s);
            sets.incoherent.extend(b);
        }
        sets.shadow_rays = sets
            .shadow
            .iter()
            .map(|p| p.active.count_ones() as u64)
            .sum();
        sets
    }

    /// Rays in the set of `kind`.
    pub fn rays(&self, kind: QueryKind) -> u64 {
        match kind {
            QueryKind::PrimarySingle | QueryKind::PrimaryPacket8 => self.primary_rays,
            QueryKind::Incoherent => self.incoherent.len() as u64,
            QueryKind::ShadowSingle | QueryKind::ShadowPacket8 => self.shadow_rays,
        }
    }

    /// Bytes the sets occupy.
    pub fn bytes(&self) -> usize {
        (self.primary.capacity() + self.shadow.capacity()) * std::mem::size_of::<Packet>()
            + self.incoherent.capacity() * std::mem::size_of::<Ray>()
    }
}

/// Camera rays through pixel centres in the renderer's tile and packet order.
fn primary_packets(camera: &RenderCamera, width: u32, height: u32) -> Vec<Packet> {
    let mut out = Vec::with_capacity((width as usize).div_ceil(4) * (height as usize).div_ceil(2));
    for ty in (0..height).step_by(TILE_SIZE as usize) {
        let y_end = (ty + TILE_SIZE).min(height);
        for tx in (0..width).step_by(TILE_SIZE as usize) {
            let x_end = (tx + TILE_SIZE).min(width);
            for by in (ty..y_end).step_by(2) {
                for bx in (tx..x_end).step_by(4) {
                    let lanes: [Option<Ray>; 8] = std::array::from_fn(|lane| {
                        let (x, y) = (bx + lane as u32 % 4, by + lane as u32 / 4);
                        (x < x_end && y < y_end)
                            .then(|| camera.ray(x as f32 + 0.5, y as f32 + 0.5, width, height))
                    });
                    out.extend(Packet::from_lanes(&lanes));
                }
            }
        }
    }
    out
}

/// Shadow and bounce rays of one primary packet's hits.
#[allow(clippy::too_many_arguments)]
fn secondary(
    prepared: &PreparedScene<'_>,
    lights: &[RenderLight],
    packet: &Packet,
    hits: &[Option<Hit>; 8],
    seed_base: u32,
    hits_n: &mut u64,
    shadow: &mut Vec<Packet>,
    bounces: &mut Vec<Ray>,
) {
    // Per lane: (spawned origin, facing geometric normal, facing shading normal, position).
    let mut surf = [None; 8];
    for lane in 0..8 {
        if packet.active & (1 << lane) == 0 {
            continue;
        }
        let Some(h) = hits[lane] else { continue };
        let Some(s) = prepared.surface(&h) else {
            continue;
        };
        *hits_n += 1;
        let ray = &packet.rays[lane];
        let (_, ng, ns) = facing_normals(ray.dir, &s);
        if ng == glam::Vec3::ZERO {
            continue;
        }
        let origin = spawn(&s, ng);
        surf[lane] = Some((origin, ng, ns, s.position));
        // Cosine-distributed bounce about ng.
        let seed = hash(seed_base.wrapping_add(lane as u32) ^ 0x5bd1_e995);
        let (u1, u2) = (unit(seed), unit(hash(seed)));
        let (t, b) = ng.any_orthonormal_pair();
        let r = u1.sqrt();
        let phi = std::f32::consts::TAU * u2;
        let dir = t * (r * phi.cos()) + b * (r * phi.sin()) + ng * (1.0 - u1).max(0.0).sqrt();
        bounces.push(Ray {
            origin,
            dir: dir.normalize_or(ng),
            tmin: 0.0,
            tmax: f32::INFINITY,
        });
    }
    for light in lights {
        let lanes: [Option<Ray>; 8] = std::array::from_fn(|lane| {
            let (origin, ng, ns, p) = surf[lane]?;
            let ls = light.sample(p)?;
            if ng.dot(ls.to_light) <= 0.0 || ns.dot(ls.to_light) <= 0.0 {
                return None;
            }
            Some(shadow_ray(origin, &ls))
        });
        shadow.extend(Packet::from_lanes(&lanes));
    }
}

/// A query measured on a ray set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QueryKind {
    /// Camera rays one by one ([`Accelerator::intersect`]).
    PrimarySingle,
    /// Camera rays in 4×2-pixel packets ([`Accelerator::intersect8`]).
    PrimaryPacket8,
    /// Cosine bounces from the primary hits ([`Accelerator::intersect`]).
    Incoherent,
    /// Shadow rays one by one ([`Accelerator::occluded`]).
    ShadowSingle,
    /// Shadow rays in packets of one primary packet's lanes per light
    /// ([`Accelerator::occluded8`]).
    ShadowPacket8,
}

impl QueryKind {
    /// Every query, in table order.
    pub const ALL: [QueryKind; 5] = [
        QueryKind::PrimarySingle,
        QueryKind::PrimaryPacket8,
        QueryKind::Incoherent,
        QueryKind::ShadowSingle,
        QueryKind::ShadowPacket8,
    ];

    /// Short identifier, e.g. `primary_packet8`.
    pub fn id(self) -> &'static str {
        match self {
            QueryKind::PrimarySingle => "primary_single",
            QueryKind::PrimaryPacket8 => "primary_packet8",
            QueryKind::Incoherent => "incoherent",
            QueryKind::ShadowSingle => "shadow_single",
            QueryKind::ShadowPacket8 => "shadow_packet8",
        }
    }

    /// The trait method it calls.
    pub fn query(self) -> &'static str {
        match self {
            QueryKind::PrimarySingle | QueryKind::Incoherent => "intersect",
            QueryKind::PrimaryPacket8 => "intersect8",
            QueryKind::ShadowSingle => "occluded",
            QueryKind::ShadowPacket8 => "occluded8",
        }
    }

    /// Whether it traces 8-wide packets.
    pub fn is_packet(self) -> bool {
        matches!(self, QueryKind::PrimaryPacket8 | QueryKind::ShadowPacket8)
    }
}

/// Traces the set of `kind` once, in parallel on the current rayon pool (call it inside
/// [`rayon::ThreadPool::install`]); returns the number of rays that hit (closest-hit queries)
/// or are occluded (shadow queries), which also keeps the work from being optimised away.
pub fn trace<A: Accelerator>(accel: &A, sets: &RaySets, kind: QueryKind) -> u64 {
    match kind {
        QueryKind::PrimarySingle => trace_singles(accel, &sets.primary, false),
        QueryKind::ShadowSingle => trace_singles(accel, &sets.shadow, true),
        QueryKind::PrimaryPacket8 => sets
            .primary
            .par_chunks(PACKETS_PER_CHUNK)
            .map(|chunk| {
                let mut hits = [None; 8];
                let mut n = 0u64;
                for p in chunk {
                    accel.intersect8(&p.rays, p.active, &mut hits);
                    n += hits.iter().filter(|h| h.is_some()).count() as u64;
                }
                n
            })
            .sum(),
        QueryKind::ShadowPacket8 => sets
            .shadow
            .par_chunks(PACKETS_PER_CHUNK)
            .map(|chunk| {
                chunk
                    .iter()
                    .map(|p| accel.occluded8(&p.rays, p.active).count_ones() as u64)
                    .sum::<u64>()
            })
            .sum(),
        QueryKind::Incoherent => sets
            .incoherent
            .par_chunks(RAYS_PER_CHUNK)
            .map(|chunk| {
                chunk
                    .iter()
                    .filter(|r| accel.intersect(r).is_some())
                    .count() as u64
            })
            .sum(),
    }
}

fn trace_singles<A: Accelerator>(accel: &A, packets: &[Packet], occlusion: bool) -> u64 {
    packets
        .par_chunks(PACKETS_PER_CHUNK)
        .map(|chunk| {
            let mut n = 0u64;
            for p in chunk {
                for r in p.active_rays() {
                    let hit = if occlusion {
                        accel.occluded(r)
                    } else {
                        accel.intersect(r).is_some()
                    };
                    n += hit as u64;
                }
            }
            n
        })
        .sum()
}

/// The median of `values` (the mean of the middle two for an even count); NaN when empty.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `f` `repeat` times (at least once) and returns the median of its wall times in
/// seconds and the last result.
pub fn timed<T>(repeat: u32, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::with_capacity(repeat.max(1) as usize);
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let start = std::time::Instant::now();
        let r = f();
        times.push(start.elapsed().as_secs_f64());
        last = Some(r);
    }
    (median(&times), last.expect("ran at least once"))
}

/// The process's peak resident memory (`VmHWM` of `/proc/self/status`), in bytes; `None` where
/// there is no such file.
pub fn peak_memory_bytes() -> Option<u64> {
    status_kb("VmHWM:").map(|kb| kb * 1024)
}

/// The process's resident memory now (`VmRSS`), in bytes; `None` where there is no such file.
pub fn resident_memory_bytes() -> Option<u64> {
    status_kb("VmRSS:").map(|kb| kb * 1024)
}

/// A `kB` field of `/proc/self/status`.
fn status_kb(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line.trim_start_matches(field)
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// Resets the peak resident memory to the current one (Linux: `5` to `/proc/self/clear_refs`),
/// so a later [`peak_memory_bytes`] measures a phase. Whether it worked.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The CPU's model name from `/proc/cpuinfo`.
pub fn cpu_model() -> Option<String> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// Logical CPUs this process may run on.
pub fn logical_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn packets_cover_every_pixel_once_in_tile_order() {
        let camera = RenderCamera::look_at(
            glam::Vec3::new(0.0, 0.0, 5.0),
            glam::Vec3::ZERO,
            glam::Vec3::Y,
            crate::render::CameraProjection::Perspective { tan_half_fov: 0.4 },
        )
        .unwrap();
        let (w, h) = (70, 37);
        let packets = primary_packets(&camera, w, h);
        let n: u32 = packets.iter().map(|p| p.active.count_ones()).sum();
        assert_eq!(n, w * h);
        let mut seen = std::collections::HashSet::new();
        for p in &packets {
            for r in p.active_rays() {
                assert!(seen.insert(r.dir.to_array().map(f32::to_bits)));
            }
        }
        assert_eq!(packets[0].active, 0xFF);
        assert_eq!(packets[0].rays[0], camera.ray(0.5, 0.5, w, h));
        assert_eq!(packets[0].rays[5], camera.ray(1.5, 1.5, w, h));
    }

    #[test]
    fn peak_memory_is_readable_on_linux() {
        if cfg!(target_os = "linux") {
            assert!(peak_memory_bytes().unwrap() > 0);
        }
    }
}

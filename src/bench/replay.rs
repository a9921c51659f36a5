//! The renderer's own queries, recorded and replayed bare: the denominator of the renderer's
//! efficiency.
//!
//! [`Recorder`] wraps an accelerator and keeps every query a render makes through it (kind,
//! lane mask and rays, in the order made); [`Replay::run`] sends the same queries straight to
//! an accelerator on a thread pool, with nothing else around them. The time of the replay is
//! what the render's rays cost the accelerator alone, so `replay time ÷ render time` is the
//! share of the render that is ray queries — the renderer's efficiency.

use std::sync::Mutex;

use rayon::prelude::*;

use crate::accel::embree::enable_flush_to_zero;
use crate::accel::{Accelerator, Hit, LaneMask, Ray, Rays8};
use crate::render::RayCounts;

/// Which query a recorded call was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Call {
    Intersect,
    Occluded,
    Intersect8(LaneMask),
    Occluded8(LaneMask),
    Occluded8Scattered(LaneMask),
}

/// One recorded call: its kind and where its rays are — `Replay::rays[at]` for single rays,
/// `Replay::packets[at]` for closest-hit packets (kept as arrays, as the renderer hands them
/// over), `Replay::occlusion_packets[at]` for occlusion packets (likewise).
#[derive(Debug, Clone, Copy)]
struct Query {
    call: Call,
    at: usize,
}

/// Every query of a recorded render, in order.
#[derive(Debug, Default)]
pub struct Replay {
    queries: Vec<Query>,
    rays: Vec<Ray>,
    packets: Vec<Rays8>,
    occlusion_packets: Vec<Rays8>,
}

/// Calls per unit of parallel work in a replay: a few thousand rays, about what one band of a
/// render traces, so neighbouring (coherent) queries stay on one thread.
const CHUNK: usize = 512;

impl Replay {
    /// Number of recorded calls.
    pub fn calls(&self) -> usize {
        self.queries.len()
    }

    /// Rays in the recorded calls (active lanes of packets).
    pub fn rays(&self) -> u64 {
        self.queries
            .iter()
            .map(|q| match q.call {
                Call::Intersect | Call::Occluded => 1,
                Call::Intersect8(m) | Call::Occluded8(m) | Call::Occluded8Scattered(m) => {
                    u64::from(m.count_ones())
                }
            })
            .sum()
    }

    /// Memory the recording takes.
    pub fn bytes(&self) -> usize {
        self.queries.len() * std::mem::size_of::<Query>()
            + self.rays.len() * std::mem::size_of::<Ray>()
            + self.packets.len() * std::mem::size_of::<Rays8>()
            + self.occlusion_packets.len() * std::mem::size_of::<Rays8>()
    }

    /// Sends every recorded query to `accel` on the current rayon pool, in chunks of
    /// neighbouring calls; returns how many hit or were occluded (so the work is not
    /// optimised away, and as a check that the replay sees what the render saw).
    pub fn run<A: Accelerator>(&self, accel: &A) -> u64 {
        self.queries
            .par_chunks(CHUNK)
            .map(|chunk| {
                enable_flush_to_zero();
                let mut found = 0u64;
                let mut hits: [Option<Hit>; 8] = [None; 8];
                for q in chunk {
                    found += match q.call {
                        Call::Intersect => u64::from(accel.intersect(&self.rays[q.at]).is_some()),
                        Call::Occluded => u64::from(accel.occluded(&self.rays[q.at])),
                        Call::Intersect8(mask) => {
                            accel.intersect8_soa(&self.packets[q.at], mask, &mut hits);
                            hits.iter().flatten().count() as u64
                        }
                        Call::Occluded8(mask) => u64::from(
                            accel
                                .occluded8_soa(&self.occlusion_packets[q.at], mask)
                                .count_ones(),
                        ),
                        Call::Occluded8Scattered(mask) => u64::from(
                            accel
                                .occluded8_scattered(&self.occlusion_packets[q.at], mask)
                                .count_ones(),
                        ),
                    };
                }
                found
            })
            .sum()
    }
}

/// An accelerator that records every query made through it (see the [module docs](self)).
/// Recording locks per query: use it for one untimed render, not for measuring.
pub struct Recorder<'a, A> {
    inner: &'a A,
    replay: Mutex<Replay>,
}

impl<'a, A: Accelerator> Recorder<'a, A> {
    /// Records the queries answered by `inner`.
    pub fn new(inner: &'a A) -> Self {
        Recorder {
            inner,
            replay: Mutex::new(Replay::default()),
        }
    }

    /// The recorded queries.
    pub fn finish(self) -> Replay {
        self.replay
            .into_inner()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Replay> {
        self.replay
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Keeps a call: `store` puts its rays in the recording and says where.
    fn record(&self, call: Call, store: impl FnOnce(&mut Replay) -> usize) {
        let mut r = self.lock();
        let at = store(&mut r);
        r.queries.push(Query { call, at });
    }
}

impl<A: Accelerator> Accelerator for Recorder<'_, A> {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.record(Call::Intersect, |r| push(&mut r.rays, *ray));
        self.inner.intersect(ray)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.record(Call::Occluded, |r| push(&mut r.rays, *ray));
        self.inner.occluded(ray)
    }

    fn intersect8(&self, rays: &[Ray; 8], active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        self.record(Call::Intersect8(active), |r| {
            push(&mut r.packets, Rays8::from_rays(rays))
        });
        self.inner.intersect8(rays, active, hits);
    }

    fn intersect8_soa(&self, rays: &Rays8, active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        self.record(Call::Intersect8(active), |r| push(&mut r.packets, *rays));
        self.inner.intersect8_soa(rays, active, hits);
    }

    fn occluded8(&self, rays: &[Ray; 8], active: LaneMask) -> LaneMask {
        self.record(Call::Occluded8(active), |r| {
            push(&mut r.occlusion_packets, Rays8::from_rays(rays))
        });
        self.inner.occluded8(rays, active)
    }

    fn occluded8_soa(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.record(Call::Occluded8(active), |r| {
            push(&mut r.occlusion_packets, *rays)
        });
        self.inner.occluded8_soa(rays, active)
    }

    fn occluded8_scattered(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.record(Call::Occluded8Scattered(active), |r| {
            push(&mut r.occlusion_packets, *rays)
        });
        self.inner.occluded8_scattered(rays, active)
    }
}

/// Appends `item` to `v`, returning its index.
fn push<T>(v: &mut Vec<T>, item: T) -> usize {
    v.push(item);
    v.len() - 1
}

/// Whether a replay holds exactly the rays a render counted.
pub fn matches(replay: &Replay, counts: &RayCounts) -> bool {
    replay.rays() == counts.total()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Hits everything at t = 1, and counts its calls.
    struct Wall(std::sync::atomic::AtomicUsize);

    impl Accelerator for Wall {
        fn intersect(&self, _: &Ray) -> Option<Hit> {
            self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Some(Hit {
                t: 1.0,
                u: 0.0,
                v: 0.0,
                instance: 0,
                primitive: 0,
                triangle: 0,
            })
        }
        fn occluded(&self, _: &Ray) -> bool {
            self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            true
        }
    }

    #[test]
    fn records_every_call_and_replays_the_same_answers() {
        let wall = Wall(Default::default());
        let ray = Ray {
            origin: Vec3::ZERO,
            dir: Vec3::Z,
            tmin: 0.0,
            tmax: f32::INFINITY,
        };
        let recorder = Recorder::new(&wall);
        let mut hits = [None; 8];
        recorder.intersect8(&[ray; 8], 0b0000_0111, &mut hits);
        assert!(recorder.occluded(&ray));
        assert_eq!(recorder.occluded8(&[ray; 8], 0b1000_0001), 0b1000_0001);
        assert!(recorder.intersect(&ray).is_some());
        let replay = recorder.finish();
        assert_eq!((replay.calls(), replay.rays()), (4, 3 + 1 + 2 + 1));
        assert!(replay.bytes() >= 10 * std::mem::size_of::<Ray>());
        let before = wall.0.load(std::sync::atomic::Ordering::Relaxed);
        assert_eq!(replay.run(&wall), 7);
        assert_eq!(
            wall.0.load(std::sync::atomic::Ordering::Relaxed) - before,
            7
        );
        let counts = RayCounts {
            primary: 3,
            reflection: 1,
            refraction: 0,
            shadow: 3,
        };
        assert!(matches(&replay, &counts));
    }
}

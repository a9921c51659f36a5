//! The uniform numbers the tree draws directions with (the environment's samples, lobe-sampled
//! reflections): a deterministic function of the pixel, the camera sample and what the numbers
//! are for, so every tile, crop, thread count and `explain` sees the same ones.
//!
//! A pixel's points are a Hammersley set ((i + ½)/n, radical inverse of i) over its samples,
//! shifted by a random rotation (Cranley–Patterson) of the pixel and the purpose
//! ([`SampleSeed::point`]); the environment's directions come from a pool drawn once, a
//! block of it per sample ([`SampleSeed::pool_pick`]).

use super::{hash, unit};

/// What a node draws numbers for; the depth keeps a child's draws apart from its parent's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// The environment's light samples at a node of this depth.
    Sky(u32),
    /// The reflection child's direction at a node of this depth.
    Reflection(u32),
    /// The microfacet a rough refraction child crosses at a node of this depth.
    Refraction(u32),
    /// The points drawn on emitting surfaces at a node of this depth.
    Emitter(u32),
}

impl Purpose {
    #[inline]
    fn code(self) -> u32 {
        match self {
            Purpose::Sky(d) => d.wrapping_mul(4),
            Purpose::Reflection(d) => d.wrapping_mul(4) | 1,
            Purpose::Refraction(d) => d.wrapping_mul(4) | 2,
            Purpose::Emitter(d) => d.wrapping_mul(4) | 3,
        }
    }
}

/// The numbers of one camera sample of one pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SampleSeed {
    /// A hash of the pixel's frame coordinates.
    pub pixel: u32,
    /// The camera sample's index and the pixel's sample count.
    pub index: u32,
    pub count: u32,
}

impl SampleSeed {
    /// The seed of camera sample `index` of `count` of pixel (`x`, `y`) of the frame.
    #[inline]
    pub fn new(x: u32, y: u32, index: u32, count: u32) -> SampleSeed {
        SampleSeed {
            pixel: hash(x.wrapping_mul(0x8DA6_B343) ^ hash(y ^ 0x68E3_1DA4)),
            index,
            count: count.max(1),
        }
    }

    /// The point this camera sample draws for `purpose`: point π(index) of an spp-point
    /// Hammersley set rotated per pixel, π a pseudo-random permutation of the samples that
    /// differs between pixels (Kensler's): stratified over the pixel, uncorrelated with the
    /// sample's position in it. (A linear permutation, k ↦ a·k + b mod n, ties the low bits of
    /// the point's index, and so its second coordinate, to the column of the sample's cell in
    /// the pixel: a bias of ~4 % on curved rough metal.)
    #[inline]
    pub fn point(&self, purpose: Purpose) -> (f32, f32) {
        let code = purpose.code().wrapping_add(0x2545_F491);
        let n = self.count.max(1);
        let i = permute(self.index % n, n, hash(self.pixel ^ code));
        let r = hash(self.pixel ^ hash(code));
        let (r1, r2) = (unit(r), unit(hash(r)));
        let a = (i as f32 + 0.5) / n as f32 + r1;
        let b = radical_inverse(i) + r2;
        (wrap_unit(a), wrap_unit(b))
    }

    /// Which block of the environment's pool of directions this camera sample takes for
    /// `purpose` ([`crate::render::lights::environment::EnvironmentLights::draws`]): the
    /// pixel picks a group of consecutive blocks (a hash of the pixel and the purpose), and
    /// its samples take the group's blocks in an order permuted per pixel (Kensler's), so the
    /// directions of all the pixel's samples together form one larger net of the pool's
    /// sequence, and a sample's block is uncorrelated with where in the pixel it lies.
    #[inline]
    pub fn pool_pick(&self, purpose: Purpose) -> PoolPick {
        let code = purpose.code().wrapping_add(0x3C6E_F372);
        let n = self.count.max(1);
        PoolPick {
            group: hash(self.pixel ^ hash(code)),
            slot: permute(self.index % n, n, hash(self.pixel ^ code)),
            slots: n,
        }
    }

    /// One more number for `purpose` (which lobe a reflection samples).
    #[inline]
    pub fn pick(&self, purpose: Purpose) -> f32 {
        let n = self.count;
        let r = hash(self.pixel ^ hash(purpose.code() ^ 0x7F4A_7C15));
        let a = (self.index as f32 + 0.5) / n as f32 + unit(r);
        wrap_unit(a)
    }
}

impl SampleSeed {
    /// A uniform number in [0, 1) for draw `j` of `purpose` of this camera sample, unrelated
    /// to its points (a coin for Russian roulette).
    #[inline]
    pub fn coin(&self, purpose: Purpose, j: u32) -> f32 {
        let k = hash(self.index.wrapping_mul(0x9E37_79B9) ^ j.wrapping_mul(0x85EB_CA6B));
        unit(hash(self.pixel ^ hash(purpose.code() ^ 0x1B87_3593 ^ k)))
    }
}

/// A camera sample's place in the environment's pool: which group of blocks (any 32 bits,
/// uniform) and which of the group's `slots` blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolPick {
    pub group: u32,
    pub slot: u32,
    pub slots: u32,
}

/// x − ⌊x⌋ for x ∈ [0, 2] (the sums of two numbers in [0, 1) the points are made of, which
/// rounding can carry to 2): compares and subtractions, bit for bit what subtracting libm's
/// floor gives (a call on baseline x86-64, which has no rounding instruction).
#[inline]
fn wrap_unit(x: f32) -> f32 {
    let x = if x >= 1.0 { x - 1.0 } else { x };
    if x >= 1.0 {
        x - 1.0
    } else {
        x
    }
}

/// Kensler's hash-based permutation of 0…n−1 ("Correlated Multi-Jittered Sampling", 2013):
/// element `i` of the permutation of `n` elements chosen by `seed`, by cycle-walking a
/// bijection of the next power of two.
#[inline]
fn permute(mut i: u32, n: u32, seed: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    let p = seed;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dcb303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e501cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i.wrapping_add(p)) % n
}

/// The base-2 radical inverse of `i`: its bits mirrored behind the binary point.
#[inline]
fn radical_inverse(i: u32) -> f32 {
    (i.reverse_bits() >> 8) as f32 * (1.0 / 16_777_216.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `wrap_unit` is x − ⌊x⌋ on [0, 2], to the bit.
    #[test]
    fn wrap_unit_is_the_fraction() {
        let mut x = 0.0f32;
        while x <= 2.0 {
            assert_eq!(wrap_unit(x).to_bits(), (x - x.floor()).to_bits(), "{x}");
            x = f32::from_bits(x.to_bits() + 997);
        }
        for x in [1.0f32, 2.0, 1.0 - f32::EPSILON / 2.0, 2.0 - f32::EPSILON] {
            assert_eq!(wrap_unit(x).to_bits(), (x - x.floor()).to_bits(), "{x}");
        }
    }

    /// A pixel's points over its samples are stratified in the first coordinate (one in each
    /// 1/spp strip), and its samples take distinct blocks of the pool.
    #[test]
    fn points_are_stratified() {
        let spp = 8;
        let mut strips = vec![0; spp as usize];
        let mut slots = vec![0; spp as usize];
        for s in 0..spp {
            let seed = SampleSeed::new(17, 5, s, spp);
            let (a, b) = seed.point(Purpose::Reflection(0));
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
            strips[(a * spp as f32) as usize] += 1;
            let pick = seed.pool_pick(Purpose::Sky(0));
            assert_eq!(
                pick.group,
                SampleSeed::new(17, 5, 0, spp)
                    .pool_pick(Purpose::Sky(0))
                    .group
            );
            slots[pick.slot as usize] += 1;
        }
        assert!(strips.iter().all(|&c| c == 1), "{strips:?}");
        assert!(slots.iter().all(|&c| c == 1), "{slots:?}");
    }

    #[test]
    fn kenslers_permutation_permutes() {
        for n in [1u32, 2, 7, 16, 100, 4096] {
            for seed in [0u32, 1, 0xDEAD_BEEF] {
                let mut seen = vec![false; n as usize];
                for i in 0..n {
                    let j = permute(i, n, seed) as usize;
                    assert!(!seen[j], "n {n} seed {seed}: {j} twice");
                    seen[j] = true;
                }
            }
        }
    }

    #[test]
    fn purposes_and_pixels_draw_different_points() {
        let s = SampleSeed::new(3, 4, 0, 1);
        assert_ne!(
            s.point(Purpose::Reflection(0)),
            s.point(Purpose::Reflection(1))
        );
        assert_ne!(
            s.point(Purpose::Refraction(0)),
            s.point(Purpose::Reflection(0))
        );
        assert_ne!(
            s.point(Purpose::Reflection(0)),
            SampleSeed::new(4, 3, 0, 1).point(Purpose::Reflection(0))
        );
        assert_ne!(
            s.pool_pick(Purpose::Sky(0)).group,
            s.pool_pick(Purpose::Sky(1)).group
        );
    }
}

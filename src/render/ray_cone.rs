//! Ray cones (Akenine-Möller et al. 2019, "Texture Level of Detail Strategies for Real-Time
//! Ray Tracing", Ray Tracing Gems ch. 20): the footprint a camera sample's ray carries down
//! the tree, so that a ray leaving the scene reads the environment map averaged over the
//! solid angle it stands for (see [`super::environment_mips`]).
//!
//! A cone is a width w at the ray's origin and a spread angle γ. At distance d its width is
//! w + γ·d. A mirror of curvature κ (signed, positive where it bulges towards the ray) turns
//! the reflected directions by 2κ per unit of width, so the reflected cone starts with the
//! hit's width and spreads by γ + 2κ·(w + γ·d). A refracted cone keeps its spread (the
//! lens effect is left out). A cone leaving the scene covers the solid angle π(γ/2)² of the
//! sky (|γ|: a cone a concave mirror focused spreads again past its focus).

use std::f32::consts::PI;

/// A ray's footprint: its width at the origin and its spread angle (radians, full angle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RayCone {
    pub width: f32,
    pub spread: f32,
}

impl RayCone {
    /// A camera sample's cone: from the eye (width 0), spread over 1/`spp` of a pixel that
    /// subtends `pixel_angle` radians (the samples of a pixel tile it).
    pub fn camera(pixel_angle: f32, spp: u32) -> RayCone {
        RayCone {
            width: 0.0,
            spread: pixel_angle / (spp.max(1) as f32).sqrt(),
        }
    }

    /// The width at distance `d` along the ray.
    #[inline]
    pub fn width_at(self, d: f32) -> f32 {
        self.width + self.spread * d
    }

    /// The cone a mirror of curvature `curvature` reflects where this one hits it at distance
    /// `d`.
    #[inline]
    pub fn reflected(self, d: f32, curvature: f32) -> RayCone {
        let width = self.width_at(d);
        RayCone {
            width,
            spread: self.spread + 2.0 * curvature * width,
        }
    }

    /// The cone refracted where this one hits a surface at distance `d`.
    #[inline]
    pub fn refracted(self, d: f32) -> RayCone {
        RayCone {
            width: self.width_at(d),
            spread: self.spread,
        }
    }

    /// The solid angle of the sky the cone covers, steradians (at most the whole sphere).
    #[inline]
    pub fn solid_angle(self) -> f32 {
        let half = 0.5 * self.spread.abs();
        (PI * half * half).min(4.0 * PI)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A convex mirror sphere of radius r reflects a beam of width w into directions 2w/r
    /// apart; a flat mirror keeps the spread; a concave one focuses.
    #[test]
    fn mirrors_spread_cones_by_twice_their_curvature() {
        let c = RayCone::camera(0.002, 4);
        assert_eq!(c.spread, 0.001);
        let d = 10.0;
        let w = c.width_at(d);
        assert!((w - 0.01).abs() < 1e-7);
        let r = 0.5;
        let convex = c.reflected(d, 1.0 / r);
        assert!((convex.spread - (0.001 + 2.0 * w / r)).abs() < 1e-7);
        assert_eq!(convex.width, w);
        assert_eq!(c.reflected(d, 0.0).spread, c.spread);
        assert!(c.reflected(d, -1.0 / r).spread < 0.0);
        assert_eq!(c.refracted(d).spread, c.spread);
        assert!((convex.solid_angle() - PI * (convex.spread / 2.0).powi(2)).abs() < 1e-9);
        assert_eq!(
            RayCone {
                width: 0.0,
                spread: 100.0
            }
            .solid_angle(),
            4.0 * PI
        );
    }
}

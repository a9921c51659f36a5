//! The radiance an environment map sends along a direction (the background terminal node of
//! rays that leave the scene): the map's orientation convention is in
//! [`crate::scene::environment`]. Bilinear filtering, repeating around the horizon and clamped
//! at the poles.

use std::f32::consts::{PI, TAU};

use glam::Vec3;

use crate::scene::environment::Environment;

/// The radiance `env` sends towards a ray travelling along `dir` (any length; zero gives the
/// map's top-left texel), times its intensity.
#[inline]
pub fn radiance(env: &Environment, dir: Vec3) -> Vec3 {
    let (s, t, _) = map_coordinates(env.rotation, dir.normalize_or(Vec3::Y));
    sample(env, s, t) * env.intensity
}

/// Where the unit direction `d` (world space) lands on a map turned by `rotation` about +Y:
/// the column and row fractions (s, t) ∈ [0, 1]² and sin θ of its polar angle.
#[inline(always)]
pub fn map_coordinates(rotation: f32, d: Vec3) -> (f32, f32, f32) {
    // Undo the map's rotation about +Y: the map turned by r is looked up at R(−r)·d.
    let d = if rotation == 0.0 {
        d
    } else {
        let (sin, cos) = (-rotation).sin_cos();
        Vec3::new(cos * d.x + sin * d.z, d.y, -sin * d.x + cos * d.z)
    };
    let sin_theta = (d.x * d.x + d.z * d.z).sqrt();
    let s = 0.5 + atan2(d.z, d.x) / TAU;
    // θ = acos(y) = atan2(√(x² + z²), y): one arctangent for both angles.
    let t = atan2(sin_theta, d.y) / PI;
    (s, t, sin_theta)
}

/// atan2(y, x) to within 2·10⁻⁷ rad (libm's is a call and a third of a background lookup): the
/// octant reduced to [0, tan π/8] and Cephes' atanf polynomial there. atan2(0, 0) is 0.
///
/// Written with selects rather than branches: the octant of a reflection or shadow direction
/// is random, so branches on it mispredict, and eight lanes of selects vectorise
/// ([`radiance8`]).
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let num = if swap { ax } else { ay };
    let den = if swap { ay } else { ax };
    // NaN where either is NaN (and for 0/0, answered at the end).
    let q = num / den;
    let big = q > 0.414_213_57;
    let t = if big { (q - 1.0) / (q + 1.0) } else { q };
    let offset = if big { FRAC_PI_4 } else { 0.0 };
    let z = t * t;
    let p = (((8.053_744_5e-2 * z - 1.387_768_6e-1) * z + 1.997_771_1e-1) * z - 3.333_295e-1) * z;
    let r = offset + t + t * p;
    let r = if swap { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    let r = if y < 0.0 { -r } else { r };
    if den == 0.0 {
        0.0
    } else {
        r
    }
}

/// [`radiance`] along eight directions at once (one array per axis): the camera rays of a
/// packet that all left the scene. The same values lane by lane; the coordinates are worked
/// out side by side, the texel reads one by one.
#[inline]
pub fn radiance8(env: &Environment, dir: &[[f32; 8]; 3]) -> [Vec3; 8] {
    let (mut s, mut t) = ([0.0f32; 8], [0.0f32; 8]);
    for i in 0..8 {
        let d = Vec3::new(dir[0][i], dir[1][i], dir[2][i]).normalize_or(Vec3::Y);
        (s[i], t[i], _) = map_coordinates(env.rotation, d);
    }
    std::array::from_fn(|i| sample(env, s[i], t[i]) * env.intensity)
}

/// The radiance of `env` at map coordinates (s, t) ∈ [0, 1]² (from the image's left and top
/// edges, the map's own, unrotated), times its intensity: [`radiance`] for a direction whose
/// coordinates are already known.
#[inline]
pub fn radiance_at(env: &Environment, s: f32, t: f32) -> Vec3 {
    sample(env, s, t) * env.intensity
}

/// Bilinear lookup at (s, t) ∈ [0, 1]² from the image's left and top edges.
#[inline]
fn sample(env: &Environment, s: f32, t: f32) -> Vec3 {
    bilinear(env.width as usize, env.height as usize, &env.texels, s, t)
}

/// Bilinear lookup at (s, t) ∈ [0, 1]² of a `w`×`h` lat-long image (row-major, top row
/// first): repeating around the horizon, clamped at the poles; zero for an empty one.
#[inline]
pub(crate) fn bilinear(w: usize, h: usize, texels: &[Vec3], s: f32, t: f32) -> Vec3 {
    if w == 0 || h == 0 || texels.len() < w * h {
        return Vec3::ZERO;
    }
    // One period either side is what s ∈ [0, 1] gives: a conditional add instead of a
    // division (the same value as rem_euclid there).
    let x = s * w as f32 - 0.5;
    let x = if (0.0..w as f32).contains(&x) {
        x
    } else if (-(w as f32)..0.0).contains(&x) {
        x + w as f32
    } else {
        x.rem_euclid(w as f32)
    };
    let y = (t * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    // x, y ≥ 0: truncation is the floor (baseline x86-64 has no rounding instruction, and
    // floorf is a call).
    let (ix, iy) = (x as usize, y as usize);
    let x0 = if ix < w { ix } else { ix % w };
    let x1 = if x0 + 1 < w { x0 + 1 } else { 0 };
    let y0 = iy.min(h - 1);
    let y1 = (y0 + 1).min(h - 1);
    let (fx, fy) = (x - ix as f32, y - iy as f32);
    let at = |x: usize, y: usize| texels[y * w + x];
    let top = at(x0, y0).lerp(at(x1, y0), fx);
    let bottom = at(x0, y1).lerp(at(x1, y1), fx);
    top.lerp(bottom, fy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4×2 map: each texel a different colour (column, row, 1).
    fn map() -> Environment {
        Environment {
            name: "test".into(),
            width: 4,
            height: 2,
            texels: (0..8)
                .map(|i| Vec3::new((i % 4) as f32, (i / 4) as f32, 1.0))
                .collect(),
            rotation: 0.0,
            intensity: 1.0,
        }
    }

    /// The polynomial arctangent agrees with libm's on every octant and at the axes.
    #[test]
    fn atan2_is_libms_to_a_few_ulps() {
        let mut worst = 0.0f32;
        for i in 0..3600 {
            let a = i as f32 / 3600.0 * TAU;
            for r in [1e-30f32, 1e-3, 0.7, 1.0, 3.0, 1e20] {
                let (y, x) = (r * a.sin(), r * a.cos());
                worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 5e-7, "{worst}");
        for (y, x) in [
            (0.0f32, 1.0f32),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (-0.0, 2.0),
        ] {
            assert!((atan2(y, x) - y.atan2(x)).abs() < 1e-7, "{y} {x}");
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert!(atan2(f32::NAN, 1.0).is_nan());
    }

    /// Eight lanes at once give each lane's own lookup, bit for bit, turned or not.
    #[test]
    fn eight_directions_at_once_are_eight_lookups() {
        for rotation in [0.0, 0.7] {
            let env = Environment { rotation, ..map() };
            let angle = |i: usize| i as f32 * 0.9 - 3.0;
            // Lane 7 is zero: it reads the map's top texel, as `radiance` does.
            let lane = |i: usize, f: fn(f32) -> f32| if i < 7 { f(angle(i)) } else { 0.0 };
            let dir = [
                std::array::from_fn(|i| lane(i, |a| a.cos() * 2.0)),
                std::array::from_fn(|i| lane(i, |a| (a * 1.7).sin())),
                std::array::from_fn(|i| lane(i, |a| a.sin() * 0.5)),
            ];
            let all = radiance8(&env, &dir);
            for i in 0..8 {
                let d = Vec3::new(dir[0][i], dir[1][i], dir[2][i]);
                assert_eq!(all[i], radiance(&env, d), "lane {i}");
            }
        }
    }

    #[test]
    fn directions_land_where_blender_shows_them() {
        let env = map();
        // +X is the image's centre (s = ½), between columns 1 and 2; just above the horizon
        // the upper row.
        let up = |d: Vec3| (d + Vec3::Y * 0.5).normalize();
        let c = radiance(&env, up(Vec3::X));
        assert!((c.x - 1.5).abs() < 1e-4, "{c}");
        // +Z is the right quarter (s = ¾: column 2.5 → between 2 and 3), −Z the left quarter.
        assert!((radiance(&env, up(Vec3::Z)).x - 2.5).abs() < 1e-4);
        assert!((radiance(&env, up(Vec3::NEG_Z)).x - 0.5).abs() < 1e-4);
        // Straight up is the top row, straight down the bottom one.
        assert_eq!(radiance(&env, Vec3::Y).y, 0.0);
        assert_eq!(radiance(&env, Vec3::NEG_Y).y, 1.0);
        // A quarter turn brings what faced +X to −Z.
        let turned = Environment {
            rotation: std::f32::consts::FRAC_PI_2,
            ..map()
        };
        let a = radiance(&turned, up(Vec3::NEG_Z));
        assert!((a - radiance(&env, up(Vec3::X))).length() < 1e-4, "{a}");
        // Intensity scales it.
        let bright = Environment {
            intensity: 2.0,
            ..map()
        };
        assert_eq!(radiance(&bright, Vec3::Y), 2.0 * radiance(&env, Vec3::Y));
    }
}

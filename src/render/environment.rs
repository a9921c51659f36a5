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
    let d = dir.normalize_or(Vec3::Y);
    // Undo the map's rotation about +Y: the map turned by r is looked up at R(−r)·d.
    let (sin, cos) = (-env.rotation).sin_cos();
    let d = Vec3::new(cos * d.x + sin * d.z, d.y, -sin * d.x + cos * d.z);
    let s = 0.5 + d.z.atan2(d.x) / TAU;
    let t = d.y.clamp(-1.0, 1.0).acos() / PI;
    sample(env, s, t) * env.intensity
}

/// The radiance of `env` at map coordinates (s, t) ∈ [0, 1]² (from the image's left and top
/// edges, the map's own, unrotated), times its intensity: [`radiance`] for a direction whose
/// coordinates are already known.
#[inline]
pub fn radiance_at(env: &Environment, s: f32, t: f32) -> Vec3 {
    sample(env, s, t) * env.intensity
}

/// Bilinear lookup at (s, t) ∈ [0, 1]² from the image's left and top edges.
fn sample(env: &Environment, s: f32, t: f32) -> Vec3 {
    let (w, h) = (env.width as usize, env.height as usize);
    if w == 0 || h == 0 || env.texels.len() < w * h {
        return Vec3::ZERO;
    }
    let x = (s * w as f32 - 0.5).rem_euclid(w as f32);
    let y = (t * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x.floor() as usize % w, y.floor() as usize);
    let (x1, y1) = ((x0 + 1) % w, (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let at = |x: usize, y: usize| env.texels[y * w + x];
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

//! The normal the specular lobes shade with where a normal map tilts the shading normal away
//! from the view: Cycles' "bump map correction" (its Principled BSDF's glossy, coat and glass
//! closures; diffuse keeps the bent normal).
//!
//! A shading normal N whose mirror direction R = 2(N·V)N − V goes below the geometric surface
//! (Ng·R < τ, τ = min(0.9·Ng·V, 0.01)) is turned towards Ng, in the plane of Ng and N, just
//! far enough that Ng·R = τ: with X the unit part of N orthogonal to Ng, V_x = V·X,
//! V_z = V·Ng, a = V_x² + V_z², b = 2(a + V_z τ), c = (τ + V_z)², the new normal is
//! √(1 − N_z²)·X + N_z·Ng with N_z² = (b ± √(b² − 4ac)) / 4a (+ where V_x < 0, − otherwise).
//! Without it such a hit's mirror child is dropped (it would leave through the surface) and
//! a rough lobe's directions mostly are: the thin bevels of a normal-mapped model render
//! black where Blender shows them catching the light.

use glam::Vec3;

/// The normal the specular lobes use at a hit seen from unit `v` whose geometric normal
/// (unit, on `v`'s side) is `ng` and whose shading normal (unit) is `n`: `n` itself where its
/// mirror direction stays above the surface.
#[inline]
pub fn valid_specular_normal(ng: Vec3, v: Vec3, n: Vec3) -> Vec3 {
    let vz = v.dot(ng);
    // A view from below (or NaN) has no mirror direction to keep.
    if vz.is_nan() || vz <= 0.0 || n == ng {
        return n;
    }
    let r = 2.0 * n.dot(v) * n - v;
    let tau = (0.9 * vz).min(0.01);
    if ng.dot(r) >= tau {
        return n;
    }
    let x = (n - n.dot(ng) * ng).try_normalize().unwrap_or(n);
    let vx = v.dot(x);
    let a = vx * vx + vz * vz;
    let b = 2.0 * (a + vz * tau);
    let c = (tau + vz) * (tau + vz);
    let root = (b * b - 4.0 * a * c).max(0.0).sqrt();
    let nz2 = if vx < 0.0 {
        0.25 * (b + root) / a
    } else {
        0.25 * (b - root) / a
    };
    let nz2 = nz2.clamp(0.0, 1.0);
    let out = x * (1.0 - nz2).sqrt() + ng * nz2.sqrt();
    if out.is_finite() {
        out
    } else {
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reflect(v: Vec3, n: Vec3) -> Vec3 {
        2.0 * n.dot(v) * n - v
    }

    #[test]
    fn a_normal_whose_mirror_stays_above_the_surface_is_kept() {
        let ng = Vec3::Y;
        let v = Vec3::new(0.3, 0.8, 0.1).normalize();
        let n = Vec3::new(0.1, 1.0, -0.2).normalize();
        assert_eq!(valid_specular_normal(ng, v, n), n);
        assert_eq!(valid_specular_normal(ng, v, ng), ng);
    }

    #[test]
    fn a_tilted_normal_is_turned_just_far_enough_for_its_mirror_to_clear_the_surface() {
        let ng = Vec3::Y;
        // A grid of views and normals tilted away from them (a normal map's steep bevel).
        let mut corrected = 0;
        for i in 1..10 {
            let elevation = i as f32 * 0.15;
            let v = Vec3::new(elevation.cos(), elevation.sin(), 0.0);
            for j in 0..12 {
                let tilt = 0.1 + j as f32 * 0.1;
                let n = Vec3::new(-tilt.sin(), tilt.cos(), 0.2 * tilt).normalize();
                let before = reflect(v, n).dot(ng);
                let m = valid_specular_normal(ng, v, n);
                let tau = (0.9 * v.dot(ng)).min(0.01);
                assert!((m.length() - 1.0).abs() < 1e-4, "unit: {m}");
                let after = reflect(v, m).dot(ng);
                if before < tau {
                    corrected += 1;
                    assert!(
                        (after - tau).abs() < 2e-3,
                        "view {v} normal {n}: mirror at {after}, wanted {tau}"
                    );
                    // Turned towards Ng in the plane of Ng and N.
                    assert!(m.dot(ng) > n.dot(ng) - 1e-5);
                    assert!(m.cross(ng).normalize().dot(n.cross(ng).normalize()) > 0.999);
                } else {
                    assert_eq!(m, n);
                }
            }
        }
        assert!(corrected > 20, "only {corrected} corrected");
    }

    #[test]
    fn a_view_from_below_or_a_degenerate_normal_changes_nothing() {
        let ng = Vec3::Y;
        let n = Vec3::new(-0.9, 0.2, 0.0).normalize();
        assert_eq!(valid_specular_normal(ng, -Vec3::Y, n), n);
        let v = Vec3::new(1.0, 0.1, 0.0).normalize();
        let m = valid_specular_normal(ng, v, Vec3::new(-1.0, 1e-3, 0.0).normalize());
        assert!(m.is_finite() && m.dot(ng) > 0.0);
    }
}

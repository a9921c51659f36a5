//! The geometric optics of the ray tree: mirror reflection, Snell refraction with total internal
//! reflection, Schlick's Fresnel approximation, and the offsets of spawned rays: by a bound on
//! the hit point's rounding error (the default), or by Wächter & Binder's integer ULPs.

use glam::Vec3;

/// The wavelengths (nm) of the three bands a dispersive refraction splits into: red, green
/// and blue, near the sRGB primaries' dominant wavelengths.
pub const BAND_WAVELENGTHS: [f32; 3] = [630.0, 532.0, 465.0];

/// The refractive index at wavelength `nm` of a material of index `eta_d` (at the Fraunhofer
/// d line, 587.56 nm) and `KHR_materials_dispersion` `dispersion` = 20 / V_d (its Abbe
/// number): n(λ) = n_d + (n_d − 1)/V_d · (523 655 / λ² − 1.5168), the extension's formula.
#[inline]
pub fn dispersed_eta(eta_d: f32, dispersion: f32, nm: f32) -> f32 {
    if dispersion <= 0.0 {
        return eta_d;
    }
    let abbe = 20.0 / dispersion;
    eta_d + (eta_d - 1.0) / abbe * (523_655.0 / (nm * nm) - 1.5168)
}

/// Mirror direction of incident `u` about unit normal `n`: R = u − 2 (u·N) N.
#[inline]
pub fn reflect(u: Vec3, n: Vec3) -> Vec3 {
    u - 2.0 * u.dot(n) * n
}

/// Refraction of unit incident `u` at a surface with unit normal `n` facing the incident side
/// (u·n ≤ 0), where `eta` = ηi / ηr:
/// T = (ηi/ηr) u − (cos θr − (ηi/ηr) cos θi) N, with cos θi = −u·N and
/// cos θr = √(1 − (ηi/ηr)² (1 − cos² θi)). `None` is total internal reflection (negative
/// radicand). The result is renormalised against rounding.
#[inline]
pub fn refract(u: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = (-u.dot(n)).clamp(0.0, 1.0);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    let radicand = 1.0 - sin2_t;
    if radicand < 0.0 {
        return None;
    }
    let cos_t = radicand.sqrt();
    let t = eta * u - (cos_t - eta * cos_i) * n;
    t.try_normalize()
}

/// Schlick's approximation of the Fresnel reflectance at a dielectric interface:
/// R(θ) = R0 + (1 − R0)(1 − cos θ)⁵ with R0 = ((ηi − ηr)/(ηi + ηr))². `cos_theta` is the cosine on
/// the optically thinner side (the transmitted angle when leaving a denser medium).
#[inline]
pub fn schlick(cos_theta: f32, eta_i: f32, eta_r: f32) -> f32 {
    let r0 = ((eta_i - eta_r) / (eta_i + eta_r)).powi(2);
    schlick_r0(cos_theta, r0)
}

/// Schlick's formula for a given normal-incidence reflectance `r0`, in [r0, 1].
#[inline]
pub fn schlick_r0(cos_theta: f32, r0: f32) -> f32 {
    let m = (1.0 - cos_theta.clamp(0.0, 1.0)).powi(5);
    (r0 + (1.0 - r0) * m).clamp(0.0, 1.0)
}

/// The bound on the relative error of `n` rounded f32 operations, γ(n) = nε / (1 − nε) with the
/// unit roundoff ε = 2⁻²⁴ (Higham; pbrt-v4's `gamma`).
#[inline]
pub const fn gamma(n: u32) -> f32 {
    let e = n as f32 * (f32::EPSILON * 0.5);
    e / (1.0 - e)
}

/// The next f32 above `v` (towards +∞); `v` itself for +∞ and NaN.
#[inline]
pub fn next_float_up(v: f32) -> f32 {
    if v.is_nan() || v == f32::INFINITY {
        return v;
    }
    let bits = if v == 0.0 { 0 } else { v.to_bits() };
    f32::from_bits(if v >= 0.0 { bits + 1 } else { bits - 1 })
}

/// The next f32 below `v` (towards −∞); `v` itself for −∞ and NaN.
#[inline]
pub fn next_float_down(v: f32) -> f32 {
    -next_float_up(-v)
}

/// Moves `p` by `distance` along the unit normal `n` (the geometric normal on the side the new
/// ray leaves into), then one more float away in every coordinate the move changes, so the
/// rounding of the sum never takes back any of it (pbrt-v4's `OffsetRayOrigin`). `distance`
/// is a bound on how far the computed `p` may lie from the surface as the accelerator
/// intersects it ([`SurfaceHit::offset`](super::surface::SurfaceHit::offset)): a ray from the
/// result starts on the right side of the surface.
///
/// The step never ends on a subnormal: the rendering threads (and Embree's) run with
/// denormals-are-zero, which would read it as 0, so a coordinate stepped off 0 goes to the
/// smallest normal float instead.
#[inline]
pub fn offset_by_error_bound(p: Vec3, n: Vec3, distance: f32) -> Vec3 {
    let step = n * distance;
    let moved = p + step;
    // One float further in the direction of `s` (`m` finite: the sum of finite numbers),
    // by the bits: a larger magnitude is the next integer up, a smaller one the next down.
    let away = |m: f32, s: f32| {
        if s == 0.0 {
            return m;
        }
        if m == 0.0 {
            return f32::MIN_POSITIVE.copysign(s);
        }
        let bits = m.to_bits();
        let next = f32::from_bits(if (m > 0.0) == (s > 0.0) {
            bits + 1
        } else {
            bits - 1
        });
        if next.abs() < f32::MIN_POSITIVE {
            f32::MIN_POSITIVE.copysign(s)
        } else {
            next
        }
    };
    Vec3::new(
        away(moved.x, step.x),
        away(moved.y, step.y),
        away(moved.z, step.z),
    )
}

/// Coordinates closer to zero than `ORIGIN × scale` use a fixed offset of `FLOAT_SCALE ×
/// scale` instead of integer ULPs (Wächter & Binder, *Ray Tracing Gems* ch. 6: origin 1/32,
/// float scale 1/65536, int scale 256, for scenes of unit size; `scale` generalises them).
const ORIGIN: f32 = 1.0 / 32.0;
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
const INT_SCALE: f32 = 256.0;

/// Moves `p` off the surface along `n` (the geometric normal on the side the new ray leaves
/// into) by a few hundred ULPs of each coordinate, so a ray from it does not re-hit its own
/// surface at any distance from the origin. `scale` is the magnitude of the coordinates that
/// computed `p` (1 reproduces Wächter & Binder exactly): near zero, where ULPs vanish, the fixed
/// offset is proportional to it, so a scene 10⁻⁴ in size is offset like a unit one.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3, scale: f32) -> Vec3 {
    let of = [
        (INT_SCALE * n.x) as i32,
        (INT_SCALE * n.y) as i32,
        (INT_SCALE * n.z) as i32,
    ];
    let mut out = [0.0f32; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let pc = p[i];
        let step = if pc < 0.0 { -of[i] } else { of[i] };
        let moved = f32::from_bits((pc.to_bits() as i32).wrapping_add(step) as u32);
        *o = if pc.abs() < ORIGIN * scale {
            pc + FLOAT_SCALE * scale * n[i]
        } else {
            moved
        };
    }
    Vec3::from_array(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_dispersed_index_is_n_d_at_the_d_line_and_falls_with_the_wavelength() {
        use super::{dispersed_eta, BAND_WAVELENGTHS};
        assert!((dispersed_eta(1.5, 1.0, 587.56) - 1.5).abs() < 1e-5);
        assert_eq!(dispersed_eta(1.5, 0.0, 450.0), 1.5);
        let [r, g, b] = BAND_WAVELENGTHS.map(|l| dispersed_eta(1.5, 0.5, l));
        assert!(r < g && g < b, "{r} {g} {b}");
        // V_d = 40: n_F − n_C = (n_d − 1)/V_d by the Abbe number's definition.
        let spread = dispersed_eta(1.5, 0.5, 486.13) - dispersed_eta(1.5, 0.5, 656.27);
        assert!((spread - 0.5 / 40.0).abs() < 2e-4, "{spread}");
    }

    use super::*;

    #[test]
    fn reflection_is_an_involution_and_keeps_length() {
        let n = Vec3::new(0.0, 1.0, 0.0);
        let u = Vec3::new(1.0, -1.0, 0.5).normalize();
        let r = reflect(u, n);
        assert!((r.length() - 1.0).abs() < 1e-6);
        assert!((reflect(r, n) - u).length() < 1e-6);
        assert_eq!(r.y, -u.y);
    }

    #[test]
    fn refraction_follows_snell() {
        let n = Vec3::Y;
        let theta_i: f32 = 40f32.to_radians();
        let u = Vec3::new(theta_i.sin(), -theta_i.cos(), 0.0);
        let eta = 1.0 / 1.5;
        let t = refract(u, n, eta).unwrap();
        let sin_t = t.x;
        assert!((sin_t - eta * theta_i.sin()).abs() < 1e-6);
        assert!((t.length() - 1.0).abs() < 1e-6);
        // Index 1: straight through.
        assert!((refract(u, n, 1.0).unwrap() - u).length() < 1e-6);
    }

    #[test]
    fn total_internal_reflection_past_the_critical_angle() {
        let n = Vec3::Y;
        let eta = 1.5f32; // leaving glass into air
        let critical = (1.0 / eta).asin();
        let at = |a: f32| refract(Vec3::new(a.sin(), -a.cos(), 0.0), n, eta);
        assert!(at(critical - 1e-3).is_some());
        assert!(at(critical + 1e-3).is_none());
        assert!(at(std::f32::consts::FRAC_PI_2).is_none());
    }

    #[test]
    fn schlick_limits() {
        assert!((schlick(1.0, 1.0, 1.5) - 0.04).abs() < 1e-6);
        assert!((schlick(0.0, 1.0, 1.5) - 1.0).abs() < 1e-6);
        assert_eq!(schlick(0.5, 1.0, 1.0), schlick_r0(0.5, 0.0));
    }

    #[test]
    fn gamma_and_next_floats() {
        assert_eq!(gamma(1), f32::EPSILON * 0.5 / (1.0 - f32::EPSILON * 0.5));
        assert!(gamma(7) > 7.0 * 5.96e-8 && gamma(7) < 7.0 * 5.97e-8);
        for v in [0.0f32, -0.0, 1.0, -1.0, 1e-30, -3.5e7, f32::MAX] {
            let up = next_float_up(v);
            let down = next_float_down(v);
            assert!(up > v && down < v, "{v}: {down} {up}");
            assert_eq!(next_float_down(up), if v == 0.0 { 0.0 } else { v });
        }
        assert_eq!(next_float_up(f32::MAX), f32::INFINITY);
    }

    #[test]
    fn the_error_bound_offset_never_ends_on_a_subnormal() {
        let q = offset_by_error_bound(Vec3::ZERO, Vec3::new(1.0, -1.0, 0.0).normalize(), 0.0);
        assert_eq!(q, Vec3::ZERO, "no distance, no move");
        let q = offset_by_error_bound(Vec3::ZERO, Vec3::new(0.6, -0.8, 0.0), 1e-45);
        assert_eq!(
            (q.x, q.y, q.z),
            (f32::MIN_POSITIVE, -f32::MIN_POSITIVE, 0.0)
        );
    }

    #[test]
    fn the_error_bound_offset_moves_by_at_least_its_distance() {
        let n = Vec3::new(0.0, 0.6, -0.8);
        for p in [Vec3::ZERO, Vec3::splat(1e5), Vec3::new(-3.0, 1e7, 0.25)] {
            for d in [0.0f32, 1e-9, 1e-3, 2.0] {
                let q = offset_by_error_bound(p, n, d);
                let moved = ((q - p).dot(n) as f64).abs();
                assert!(moved >= d as f64 * 0.999, "{p} {d}: moved {moved}");
                assert!(q.x == p.x, "no move where n has no component");
                assert!(q.y > p.y || d == 0.0 && q.y >= p.y);
                assert!(q.z < p.z || d == 0.0 && q.z <= p.z);
            }
        }
    }

    #[test]
    fn offsets_leave_the_surface_at_every_scale() {
        for scale in [1e-4f32, 1.0, 1e3, 1e7] {
            let p = Vec3::new(scale, -scale * 0.5, scale * 0.25);
            let n = Vec3::new(0.0, 1.0, 0.0);
            let q = offset_ray_origin(p, n, 1.0);
            assert!(q.y > p.y, "scale {scale}");
            assert_eq!((q.x, q.z), (p.x, p.z));
            let q = offset_ray_origin(p, -n, 1.0);
            assert!(q.y < p.y, "scale {scale}");
        }
        // Near the origin a fixed step proportional to the scene's scale is used.
        let q = offset_ray_origin(Vec3::ZERO, Vec3::X, 1.0);
        assert!(q.x > 0.0);
        let tiny = offset_ray_origin(Vec3::splat(1e-5), Vec3::X, 1e-4);
        assert!(tiny.x > 1e-5 && tiny.x - 1e-5 < 1e-8, "{tiny}");
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use proptest::prelude::*;

    fn unit_vec() -> impl Strategy<Value = Vec3> {
        (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)
            .prop_filter_map("non-zero", |(x, y, z)| Vec3::new(x, y, z).try_normalize())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

        #[test]
        fn reflection_is_an_involution(u in unit_vec(), n in unit_vec()) {
            let r = reflect(u, n);
            prop_assert!((r.length() - 1.0).abs() < 1e-5);
            prop_assert!((reflect(r, n) - u).length() < 1e-5);
            // Angle of incidence equals angle of reflection.
            prop_assert!((r.dot(n) + u.dot(n)).abs() < 1e-5);
        }

        #[test]
        fn refraction_obeys_snell_and_tir_happens_exactly_past_one(
            u in unit_vec(), n in unit_vec(), eta in 0.25f32..4.0
        ) {
            // Orient the normal against the incident direction, as the integrator does.
            let n = if u.dot(n) > 0.0 { -n } else { n };
            let cos_i = (-u.dot(n)).clamp(0.0, 1.0);
            let sin_i = (1.0 - cos_i * cos_i).max(0.0).sqrt();
            let sin_t = eta * sin_i;
            match refract(u, n, eta) {
                Some(t) => {
                    prop_assert!(sin_t <= 1.0 + 1e-4, "refracted although sin θt = {sin_t}");
                    prop_assert!(t.is_finite());
                    prop_assert!((t.length() - 1.0).abs() < 1e-5);
                    // Transmitted to the other side, with sin θt = η sin θi.
                    prop_assert!(t.dot(n) <= 1e-6);
                    let got = t.cross(n).length();
                    prop_assert!((got - sin_t).abs() < 2e-3, "sin θt {got} vs η sin θi {sin_t}");
                }
                None => prop_assert!(sin_t >= 1.0 - 1e-4, "TIR although sin θt = {sin_t}"),
            }
        }

        #[test]
        fn fresnel_stays_in_the_unit_interval(cos in -2.0f32..2.0, a in 1.0f32..4.0, b in 1.0f32..4.0, r0 in 0.0f32..1.0) {
            let f = schlick(cos, a, b);
            prop_assert!((0.0..=1.0).contains(&f));
            let g = schlick_r0(cos, r0);
            prop_assert!((0.0..=1.0).contains(&g));
        }

        #[test]
        fn offsets_are_finite_and_leave_along_the_normal(
            p in (-1e7f32..1e7, -1e7f32..1e7, -1e7f32..1e7), n in unit_vec()
        ) {
            let p = Vec3::new(p.0, p.1, p.2);
            let q = offset_ray_origin(p, n, 1.0);
            prop_assert!(q.is_finite());
            prop_assert!((q - p).dot(n) >= 0.0);
        }
    }
}

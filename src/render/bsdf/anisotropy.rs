//! The anisotropic GGX lobe of `KHR_materials_anisotropy`: the base specular lobe's roughness
//! stretched along a direction in the tangent plane. With T the anisotropy direction (the
//! tangent frame's (x, y) = (cos r, sin r)-rotated `anisotropyDirection`, r =
//! `anisotropyRotation`), B = N × T and the strength s:
//!
//! - α_t = mix(α, 1, s²), α_b = max(α, 0.001) (α = roughness²)
//! - D(H) = 1 / (π α_t α_b ((T·H)²/α_t² + (B·H)²/α_b² + (N·H)²)²)
//! - Vis = 0.5 / (N·L |(α_t T·V, α_b B·V, N·V)| + N·V |(α_t T·L, α_b B·L, N·L)|)
//! - G₁(V) = 2 N·V / (N·V + |(α_t T·V, α_b B·V, N·V)|)
//!
//! (the extension's specification, after Kulla & Conty 2017), and the distribution of visible
//! normals sampled with the two roughnesses (Heitz 2018), the density G₁(V) D(H) / (4 N·V)
//! as for the isotropic lobe ([`super::ggx`]). With α_t = α_b these are the isotropic lobe's
//! formulas term for term.

use std::f32::consts::PI;

use glam::Vec3;

/// The smallest α_b the extension allows (its specification clamps it there).
pub const MIN_ALPHA_B: f32 = 1e-3;

/// The projections of H, V and L onto the anisotropy frame (T, B) that the lobe needs
/// beside the cosines about N.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Projections {
    pub t_dot_h: f32,
    pub b_dot_h: f32,
    pub t_dot_v: f32,
    pub b_dot_v: f32,
    pub t_dot_l: f32,
    pub b_dot_l: f32,
}

impl Projections {
    /// The projections of unit `v`, `l` and their half vector onto `t` and `b`.
    #[inline]
    pub fn of(t: Vec3, b: Vec3, v: Vec3, l: Vec3) -> Projections {
        let h = (l + v).normalize_or_zero();
        Projections {
            t_dot_h: t.dot(h),
            b_dot_h: b.dot(h),
            t_dot_v: t.dot(v),
            b_dot_v: b.dot(v),
            t_dot_l: t.dot(l),
            b_dot_l: b.dot(l),
        }
    }
}

/// α_t and α_b of a lobe of α `alpha` stretched by strength `s` (in [0, 1]).
#[inline]
pub fn roughnesses(alpha: f32, s: f32) -> (f32, f32) {
    let ab = alpha.clamp(MIN_ALPHA_B, 1.0);
    (ab + (1.0 - ab) * s * s, ab)
}

/// D(H) of the stretched lobe.
#[inline]
pub fn distribution(n_dot_h: f32, p: &Projections, at: f32, ab: f32) -> f32 {
    let a2 = at * ab;
    let f = Vec3::new(ab * p.t_dot_h, at * p.b_dot_h, a2 * n_dot_h);
    let len2 = f.length_squared();
    if len2 <= 0.0 {
        return 0.0;
    }
    let w2 = a2 / len2;
    a2 * w2 * w2 / PI
}

/// Vis: the height-correlated Smith masking-shadowing over 4 (N·L)(N·V), stretched.
#[inline]
pub fn visibility(n_dot_l: f32, n_dot_v: f32, p: &Projections, at: f32, ab: f32) -> f32 {
    let gv = n_dot_l * Vec3::new(at * p.t_dot_v, ab * p.b_dot_v, n_dot_v).length();
    let gl = n_dot_v * Vec3::new(at * p.t_dot_l, ab * p.b_dot_l, n_dot_l).length();
    let s = gv + gl;
    if s > 0.0 {
        (0.5 / s).min(1.0)
    } else {
        0.0
    }
}

/// G₁(V): Smith's masking of the view, stretched.
#[inline]
pub fn masking(n_dot_v: f32, p: &Projections, at: f32, ab: f32) -> f32 {
    let len = Vec3::new(at * p.t_dot_v, ab * p.b_dot_v, n_dot_v).length();
    2.0 * n_dot_v / (n_dot_v + len)
}

/// The density (per solid angle) of the reflected direction the stretched visible-normal
/// sampling gives: G₁(V) D(H) / (4 N·V).
#[inline]
pub fn reflection_pdf(n_dot_v: f32, n_dot_h: f32, p: &Projections, at: f32, ab: f32) -> f32 {
    if n_dot_v <= 0.0 {
        return 0.0;
    }
    masking(n_dot_v, p, at, ab) * distribution(n_dot_h, p, at, ab) / (4.0 * n_dot_v)
}

/// A microfacet normal sampled from the visible normals seen from `v` (unit, in the frame
/// (T, B, N), v.z > 0) for roughnesses `ax` along x and `ay` along y, from the uniform numbers
/// u1, u2: Heitz 2018 (stretch the view into the hemisphere configuration, sample the
/// projected disc, unstretch).
#[inline]
pub fn sample_visible_normal(v: Vec3, ax: f32, ay: f32, u1: f32, u2: f32) -> Vec3 {
    let vh = Vec3::new(ax * v.x, ay * v.y, v.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    let (s, c) = phi.sin_cos();
    let p1 = r * c;
    let mut p2 = r * s;
    let blend = 0.5 * (1.0 + vh.z);
    p2 = (1.0 - blend) * (1.0 - p1 * p1).max(0.0).sqrt() + blend * p2;
    let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    Vec3::new(ax * nh.x, ay * nh.y, nh.z.max(1e-6)).normalize()
}

/// The anisotropy frame at a hit: the direction (x, y) of the tangent plane (the texture's
/// RG·2 − 1, or (1, 0) without one), turned counter-clockwise by `rotation` and taken in the
/// frame (`t`, `b`) about the shading normal `n`; T made perpendicular to `n`, B = N × T.
/// `None` where the direction vanishes.
pub fn frame(
    n: Vec3,
    t: Vec3,
    b: Vec3,
    direction: (f32, f32),
    rotation: f32,
) -> Option<(Vec3, Vec3)> {
    let (sin, cos) = rotation.sin_cos();
    let (x, y) = direction;
    let (x, y) = (cos * x - sin * y, sin * x + cos * y);
    let along = t * x + b * y;
    let t = (along - n * n.dot(along)).try_normalize()?;
    Some((t, n.cross(t)))
}

#[cfg(test)]
mod tests {
    use super::super::ggx;
    use super::*;

    /// With α_t = α_b the stretched formulas are the isotropic lobe's.
    #[test]
    fn an_unstretched_lobe_is_the_isotropic_one() {
        let alpha = 0.3f32;
        let (t, b) = ggx::frame(Vec3::Z);
        for (v, l) in [
            (Vec3::new(0.3, 0.1, 0.95), Vec3::new(-0.5, 0.2, 0.84)),
            (Vec3::new(0.7, -0.2, 0.68), Vec3::new(-0.1, 0.6, 0.79)),
        ] {
            let (v, l) = (v.normalize(), l.normalize());
            let h = (v + l).normalize();
            let p = Projections::of(t, b, v, l);
            let a2 = alpha * alpha;
            let d = distribution(h.z, &p, alpha, alpha);
            assert!((d - ggx::distribution(h.z, a2)).abs() < 1e-4 * d, "{d}");
            let vis = visibility(l.z, v.z, &p, alpha, alpha);
            assert!((vis - ggx::visibility(l.z, v.z, a2)).abs() < 1e-5);
            let g = masking(v.z, &p, alpha, alpha);
            assert!((g - ggx::masking(v.z, a2)).abs() < 1e-5);
        }
    }

    /// D stays normalised when stretched: ∫ D(H) (N·H) dH = 1.
    #[test]
    fn the_stretched_distribution_projects_to_one() {
        for (at, ab) in [(0.6f32, 0.1f32), (1.0, 0.3), (0.4, 0.2)] {
            let sum = ggx::hemisphere_quadrature(1200, 600, |h| {
                let p = Projections {
                    t_dot_h: h.x,
                    b_dot_h: h.y,
                    ..Projections::default()
                };
                distribution(h.z, &p, at, ab) * h.z
            });
            assert!((sum - 1.0).abs() < 0.01, "α {at}×{ab}: {sum}");
        }
    }

    /// The stretched visible-normal samples have the density `reflection_pdf` says: the mean
    /// of f/p equals the lobe's albedo by quadrature.
    #[test]
    fn stretched_sampling_matches_quadrature() {
        let (at, ab) = (0.7f32, 0.15f32);
        let v = Vec3::new(0.5, 0.3, 0.81).normalize();
        let (n, mut est) = (200u32, 0.0f64);
        for k in 0..n * n {
            let u1 = ((k % n) as f32 + 0.5) / n as f32;
            let u2 = ((k / n) as f32 + 0.5) / n as f32;
            let h = sample_visible_normal(v, at, ab, u1, u2);
            let l = 2.0 * v.dot(h) * h - v;
            if l.z <= 0.0 {
                continue;
            }
            let p = Projections::of(Vec3::X, Vec3::Y, v, l);
            let f = distribution(h.z, &p, at, ab) * visibility(l.z, v.z, &p, at, ab) * l.z;
            est += f64::from(f / reflection_pdf(v.z, h.z, &p, at, ab));
        }
        est /= f64::from(n * n);
        let quad = ggx::hemisphere_quadrature(800, 800, |l| {
            let h = (l + v).normalize();
            let p = Projections::of(Vec3::X, Vec3::Y, v, l);
            distribution(h.z, &p, at, ab) * visibility(l.z, v.z, &p, at, ab) * l.z
        });
        assert!(
            (est - quad).abs() < 0.01 + 0.02 * quad,
            "sampled {est}, quadrature {quad}"
        );
    }

    #[test]
    fn the_frame_turns_the_direction_counter_clockwise() {
        let (t, b) = frame(
            Vec3::Z,
            Vec3::X,
            Vec3::Y,
            (1.0, 0.0),
            std::f32::consts::FRAC_PI_2,
        )
        .unwrap();
        assert!((t - Vec3::Y).length() < 1e-6 && (b + Vec3::X).length() < 1e-6);
        assert!(frame(Vec3::Z, Vec3::X, Vec3::Y, (0.0, 0.0), 0.3).is_none());
    }
}

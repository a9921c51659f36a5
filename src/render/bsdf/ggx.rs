//! The GGX (Trowbridge–Reitz) specular microfacet lobe of the glTF BRDF (glTF 2.0
//! specification, Appendix B), with α = roughness²:
//!
//! - D(H) = α² / (π ((N·H)²(α² − 1) + 1)²)
//! - Vis = 0.5 / (N·L √((N·V)²(1 − α²) + α²) + N·V √((N·L)²(1 − α²) + α²)), the
//!   height-correlated Smith G₂ already divided by 4 (N·L)(N·V)
//! - F(V·H) = F0 + (F90 − F0)(1 − V·H)⁵ (Schlick)
//!
//! and the lobe's importance sampling: the distribution of visible normals (Heitz 2018,
//! "Sampling the GGX Distribution of Visible Normals"), whose reflected direction L has the
//! density p(L) = G₁(V) D(H) / (4 N·V) and whose estimator of ∫ F D Vis (N·L) dL is F·G₂/G₁.
//!
//! A single-scattering lobe loses the light that bounces between microfacets (a white metal of
//! roughness 1 reflects a third of a uniform sky): [`energy_compensation`] scales it back by
//! 1 + F0 (1/E(μ) − 1), E the lobe's directional albedo for F = 1, tabulated once (Fdez-Agüera
//! 2019, as Filament and the Khronos sample viewer apply it; Blender's multiscatter GGX does
//! the same job), so a white rough metal reflects all of it.

use std::f32::consts::PI;

use glam::Vec3;

/// Smallest α used: below it the lobe is a mirror for every purpose, and D's peak would
/// overflow.
pub const MIN_ALPHA: f32 = 1e-4;

/// D(H): the GGX normal distribution at N·H for α² = `alpha2`.
#[inline]
pub fn distribution(n_dot_h: f32, alpha2: f32) -> f32 {
    let d = n_dot_h * n_dot_h * (alpha2 - 1.0) + 1.0;
    alpha2 / (PI * d * d)
}

/// Vis: the height-correlated Smith masking-shadowing over 4 (N·L)(N·V).
#[inline]
pub fn visibility(n_dot_l: f32, n_dot_v: f32, alpha2: f32) -> f32 {
    let gv = n_dot_l * (n_dot_v * n_dot_v * (1.0 - alpha2) + alpha2).sqrt();
    let gl = n_dot_v * (n_dot_l * n_dot_l * (1.0 - alpha2) + alpha2).sqrt();
    let s = gv + gl;
    if s > 0.0 {
        0.5 / s
    } else {
        0.0
    }
}

/// G₁(V): Smith's masking of one direction, 2 N·V / (N·V + √(α² + (1 − α²)(N·V)²)).
#[inline]
pub fn masking(n_dot_v: f32, alpha2: f32) -> f32 {
    2.0 * n_dot_v / (n_dot_v + (alpha2 + (1.0 - alpha2) * n_dot_v * n_dot_v).sqrt())
}

/// G₂(L, V), height-correlated: Vis · 4 (N·L)(N·V).
#[inline]
pub fn shadowing_masking(n_dot_l: f32, n_dot_v: f32, alpha2: f32) -> f32 {
    4.0 * n_dot_l * n_dot_v * visibility(n_dot_l, n_dot_v, alpha2)
}

/// F(V·H) = F0 + (F90 − F0)(1 − V·H)⁵.
#[inline]
pub fn schlick(f0: Vec3, f90: f32, v_dot_h: f32) -> Vec3 {
    let m = (1.0 - v_dot_h).clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (Vec3::splat(f90) - f0) * (m2 * m2 * m)
}

/// A microfacet normal H sampled from the visible normals seen from `v` (unit, in the frame
/// whose z is the shading normal, v.z > 0) for α = `alpha`, from the uniform numbers u1, u2:
/// Heitz 2018 (stretch the view into the hemisphere configuration, sample the projected disc,
/// unstretch).
#[inline]
pub fn sample_visible_normal(v: Vec3, alpha: f32, u1: f32, u2: f32) -> Vec3 {
    super::anisotropy::sample_visible_normal(v, alpha, alpha, u1, u2)
}

/// The density (per solid angle) of the reflected direction the visible-normal sampling
/// gives: G₁(V) D(H) / (4 N·V).
#[inline]
pub fn reflection_pdf(n_dot_v: f32, n_dot_h: f32, alpha2: f32) -> f32 {
    if n_dot_v <= 0.0 {
        return 0.0;
    }
    masking(n_dot_v, alpha2) * distribution(n_dot_h, alpha2) / (4.0 * n_dot_v)
}

/// Resolution of the directional-albedo table over (N·V, roughness).
pub(super) const ALBEDO_SIZE: usize = 32;

/// The lobe's two directional albedos over a 32×32 grid of (μ, roughness) entries, μ =
/// (i + ½)/32 in columns and the roughness j/31 in rows: E(μ) = ∫ D Vis (N·L) dL, the
/// albedo for F = 1, and E₅(μ) = ∫ (1 − V·H)⁵ D Vis (N·L) dL, Schlick's grazing part, so that
/// the albedo of the lobe with Fresnel F0 + (1 − F0)(1 − V·H)⁵ is F0·(E − E₅) + E₅ (the
/// split-sum terms, Karis 2013). Each by the visible-normal estimator G₂/G₁ over 32×32
/// samples per entry. Computed here for the test that checks [`super::albedo_tables::GGX`]
/// and [`super::albedo_tables::GGX_SCHLICK`], which the renderer reads (a million samples
/// at start-up cost ~40 ms of a render, with the other threads waiting).
#[cfg(test)]
pub(super) fn compute_albedo_tables() -> (Vec<f32>, Vec<f32>) {
    let n = ALBEDO_SIZE;
    let mut t = vec![0.0f32; n * n];
    let mut t5 = vec![0.0f32; n * n];
    for j in 0..n {
        let roughness = j as f32 / (n - 1) as f32;
        let alpha = (roughness * roughness).max(MIN_ALPHA);
        let a2 = alpha * alpha;
        for i in 0..n {
            let mu = ((i as f32 + 0.5) / n as f32).max(1e-3);
            let v = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let (m, mut sum, mut sum5) = (32u32, 0.0f64, 0.0f64);
            for k in 0..m * m {
                let u1 = ((k % m) as f32 + 0.5) / m as f32;
                let u2 = ((k / m) as f32 + 0.5) / m as f32;
                let h = sample_visible_normal(v, alpha, u1, u2);
                let l = 2.0 * v.dot(h) * h - v;
                if l.z > 0.0 {
                    let w = f64::from(shadowing_masking(l.z, mu, a2) / masking(mu, a2));
                    sum += w;
                    sum5 += w * f64::from(1.0 - v.dot(h).clamp(0.0, 1.0)).powi(5);
                }
            }
            t[j * n + i] = (sum / f64::from(m * m)) as f32;
            t5[j * n + i] = (sum5 / f64::from(m * m)) as f32;
        }
    }
    (t, t5)
}

/// E(μ, roughness), bilinear in the table.
#[inline]
pub fn directional_albedo(n_dot_v: f32, roughness: f32) -> f32 {
    bilinear(&super::albedo_tables::GGX, n_dot_v, roughness)
}

/// The albedo of the single-scattering lobe with Schlick's Fresnel F0 + (1 − F0)(1 − V·H)⁵
/// seen at N·V: F0·(E − E₅) + E₅ ([`compute_albedo_tables`]). Unlike F(N·V)·E, it keeps the
/// Fresnel inside the integral: a rough lobe seen at a grazing angle reflects through
/// microfacets turned towards the view, whose V·H is far from N·V.
#[inline]
pub fn fresnel_albedo(f0: f32, n_dot_v: f32, roughness: f32) -> f32 {
    let e = directional_albedo(n_dot_v, roughness);
    let e5 = bilinear(&super::albedo_tables::GGX_SCHLICK, n_dot_v, roughness);
    f0 * (e - e5) + e5
}

/// A table over (μ, roughness), bilinear.
#[inline]
fn bilinear(t: &[f32; ALBEDO_SIZE * ALBEDO_SIZE], n_dot_v: f32, roughness: f32) -> f32 {
    let n = ALBEDO_SIZE;
    let x = (n_dot_v.clamp(0.0, 1.0) * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
    let y = (roughness.clamp(0.0, 1.0) * (n - 1) as f32).clamp(0.0, (n - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(n - 1), (y0 + 1).min(n - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |x: usize, y: usize| t[y * n + x];
    let top = at(x0, y0) + (at(x1, y0) - at(x0, y0)) * fx;
    let bottom = at(x0, y1) + (at(x1, y1) - at(x0, y1)) * fx;
    top + (bottom - top) * fy
}

/// The multiple-scattering compensation of a lobe of F0 `f0` seen at N·V:
/// 1 + F0 (1/E(μ) − 1).
#[inline]
pub fn energy_compensation(f0: Vec3, n_dot_v: f32, roughness: f32) -> Vec3 {
    let e = directional_albedo(n_dot_v, roughness).max(0.05);
    Vec3::ONE + f0 * (1.0 / e - 1.0)
}

/// An orthonormal frame (t, b) around unit `n` (Duff et al. 2017, branchless).
#[inline]
pub fn frame(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// ∫ f(L) dL over the upper hemisphere (z up) by the midpoint rule on an nt × np grid of
/// (θ, φ): the tests' independent check of the lobes, and the sheen's albedo table.
#[cfg(test)]
pub(crate) fn hemisphere_quadrature(nt: usize, np: usize, f: impl Fn(Vec3) -> f32) -> f64 {
    use std::f64::consts::{FRAC_PI_2, TAU};
    let mut sum = 0.0f64;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) / nt as f64 * FRAC_PI_2;
        for j in 0..np {
            let phi = (j as f64 + 0.5) / np as f64 * TAU;
            let l = Vec3::new(
                (theta.sin() * phi.cos()) as f32,
                (theta.sin() * phi.sin()) as f32,
                theta.cos() as f32,
            );
            sum += f64::from(f(l)) * theta.sin() * (FRAC_PI_2 / nt as f64) * (TAU / np as f64);
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A low-discrepancy grid of n×n points in [0, 1)².
    fn grid(n: u32) -> impl Iterator<Item = (f32, f32)> {
        (0..n * n).map(move |i| {
            (
                ((i % n) as f32 + 0.5) / n as f32,
                ((i / n) as f32 + 0.5) / n as f32,
            )
        })
    }

    /// D is normalised: ∫ D(H) (N·H) dH = 1 over the hemisphere, for rough and sharp lobes.
    #[test]
    fn the_distribution_projects_to_one() {
        for alpha in [0.05f32, 0.2, 0.5, 1.0] {
            let a2 = alpha * alpha;
            let n = 2000;
            let mut sum = 0.0f64;
            // Integrate over cos θ in (0, 1] with a substitution dense near the peak.
            for i in 0..n {
                let u = (i as f64 + 0.5) / n as f64;
                let c = 1.0 - u * u; // cos θ
                let dc = 2.0 * u / n as f64;
                sum += f64::from(distribution(c as f32, a2)) * c * dc * 2.0 * std::f64::consts::PI;
            }
            assert!((sum - 1.0).abs() < 0.01, "α {alpha}: {sum}");
        }
    }

    /// The visible-normal samples have the density `reflection_pdf` says: the mean of
    /// f/p over the samples is the lobe's albedo computed by brute-force quadrature.
    #[test]
    fn sampled_estimator_matches_quadrature() {
        for (alpha, nv) in [(0.3f32, 0.8f32), (0.6, 0.4), (0.9, 0.95)] {
            let a2 = alpha * alpha;
            let v = Vec3::new((1.0 - nv * nv).sqrt(), 0.0, nv);
            // Estimator: G2/G1 per sample (F = 1).
            let mut est = 0.0f64;
            let mut count = 0;
            let mut above = 0;
            for (u1, u2) in grid(200) {
                let h = sample_visible_normal(v, alpha, u1, u2);
                let l = 2.0 * v.dot(h) * h - v;
                count += 1;
                if l.z <= 0.0 {
                    continue;
                }
                above += 1;
                est += f64::from(shadowing_masking(l.z, nv, a2) / masking(nv, a2));
            }
            est /= f64::from(count);
            // Quadrature of ∫ D Vis (N·L) dL over the hemisphere.
            let quad = hemisphere_quadrature(400, 400, |l| {
                let h = (l + v).normalize();
                distribution(h.z, a2) * visibility(l.z, nv, a2) * l.z
            });
            assert!(
                (est - quad).abs() < 0.01 + 0.02 * quad,
                "α {alpha} N·V {nv}: sampled {est}, quadrature {quad}"
            );
            // And the pdf integrates to the fraction of samples above the horizon.
            let pdf_sum =
                hemisphere_quadrature(400, 400, |l| reflection_pdf(nv, (l + v).normalize().z, a2));
            let fraction = f64::from(above) / f64::from(count);
            assert!(
                (pdf_sum - fraction).abs() < 0.02,
                "α {alpha}: ∫p = {pdf_sum}, fraction above the horizon {fraction}"
            );
        }
    }

    #[test]
    fn frames_are_orthonormal() {
        for n in [
            Vec3::Z,
            Vec3::NEG_Z,
            Vec3::X,
            Vec3::new(0.3, -0.4, 0.866).normalize(),
        ] {
            let (t, b) = frame(n);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        }
    }
}

//! Thin-film iridescence (`KHR_materials_iridescence`): the Fresnel term of a film of index
//! η₂ and thickness d over the base, after Belcour & Barla 2017 ("A Practical Extension to
//! Microfacet Theory for the Modeling of Varying Iridescence"), as the extension's
//! specification gives it:
//!
//! R(θ₁) = R₁₂ + Rₛ + Σ_{m=1,2} 2·Cₘ·S_m(m·OPD, m·φ), with
//! OPD = 2·η₂·d·cos θ₂ (Snell: sin θ₂ = sin θ₁ / η₂), R₁₂ = F(F0(η₂), cos θ₁),
//! R₂₃ = F(F0 of the base inside the film, cos θ₂), T₁₂₁ = 1 − R₁₂,
//! Rₛ = T₁₂₁²·R₂₃ / (1 − R₁₂·R₂₃), Cₘ = (Rₛ − T₁₂₁)·(R₁₂·R₂₃)^(m/2),
//! φ = (π − φ₁₂) + φ₂₃ (a phase of π where a reflection goes from a lower to a higher index),
//!
//! S_m the XYZ colour matching functions in Fourier space (Gaussian fits) evaluated at the
//! optical path difference and taken to linear Rec.709. The material's Fresnel becomes
//! mix(F, R, iridescenceFactor) on its dielectric and metal parts alike.

use glam::Vec3;

/// The Fresnel reflectance of a film of index `film_ior` and `thickness_nm` over a base of
/// reflectance `base_f0` (per channel, at normal incidence from outside the film), lit from
/// a medium of index `outside_ior` at cos θ₁ = `cos_theta1`.
pub fn fresnel(
    outside_ior: f32,
    film_ior: f32,
    cos_theta1: f32,
    thickness_nm: f32,
    base_f0: Vec3,
) -> Vec3 {
    let cos1 = cos_theta1.clamp(0.0, 1.0);
    // A vanishing film is no film: its index goes to the outside's.
    let eta2 = outside_ior + (film_ior - outside_ior) * smoothstep(0.0, 0.03, thickness_nm);
    let sin2_sq = (outside_ior / eta2).powi(2) * (1.0 - cos1 * cos1);
    let cos2_sq = 1.0 - sin2_sq;
    if cos2_sq < 0.0 {
        // Total internal reflection at the film.
        return Vec3::ONE;
    }
    let cos2 = cos2_sq.sqrt();
    // The first interface, outside → film.
    let r0 = ior_to_f0(eta2, outside_ior);
    let r12 = schlick(r0, cos1);
    let t121 = 1.0 - r12;
    let phi12 = if eta2 < outside_ior {
        std::f32::consts::PI
    } else {
        0.0
    };
    let phi21 = std::f32::consts::PI - phi12;
    // The second interface, film → base.
    let base_ior = base_f0
        .clamp(Vec3::ZERO, Vec3::splat(0.9999))
        .to_array()
        .map(|f| {
            let s = f.sqrt();
            (1.0 + s) / (1.0 - s)
        });
    let mut out = [0.0f32; 3];
    let opd = 2.0 * eta2 * thickness_nm * cos2;
    for c in 0..3 {
        let r1 = ior_to_f0(base_ior[c], eta2);
        let r23 = schlick(r1, cos2);
        let phi23 = if base_ior[c] < eta2 {
            std::f32::consts::PI
        } else {
            0.0
        };
        let phi = phi21 + phi23;
        let r123 = (r12 * r23).clamp(1e-5, 0.9999);
        let rs = t121 * t121 * r23 / (1.0 - r123);
        let mut value = r12 + rs;
        let mut cm = rs - t121;
        for m in 1..=2 {
            cm *= r123.sqrt();
            let s = sensitivity(m as f32 * opd, m as f32 * phi);
            value += cm * 2.0 * s[c];
        }
        out[c] = value.max(0.0);
    }
    Vec3::from_array(out)
}

/// ((η_t − η_i)/(η_t + η_i))².
#[inline]
fn ior_to_f0(transmitted: f32, incident: f32) -> f32 {
    ((transmitted - incident) / (transmitted + incident)).powi(2)
}

/// Schlick's F(F0, 1, cos θ).
#[inline]
fn schlick(f0: f32, cos: f32) -> f32 {
    let x = (1.0 - cos).clamp(0.0, 1.0);
    let x2 = x * x;
    f0 + (1.0 - f0) * x2 * x2 * x
}

#[inline]
fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The XYZ colour matching functions' Fourier transform at optical path difference `opd_nm`
/// with phase `shift` (Belcour & Barla's Gaussian fits), in linear Rec.709.
fn sensitivity(opd_nm: f32, shift: f32) -> [f32; 3] {
    // In f32: the phase is ~1e-5, phase²·var and pos·phase of order 1–10, every term far
    // from f32's limits.
    let phase = std::f32::consts::TAU * opd_nm * 1.0e-9;
    let val = [5.4856e-13f32, 4.4201e-13, 5.2481e-13];
    let pos = [1.6810e+06f32, 1.7953e+06, 2.2084e+06];
    let var = [4.3278e+09f32, 9.3046e+09, 6.6121e+09];
    let mut xyz = [0.0f32; 3];
    for i in 0..3 {
        xyz[i] = val[i]
            * (std::f32::consts::TAU * var[i]).sqrt()
            * (pos[i] * phase + shift).cos()
            * (-phase * phase * var[i]).exp();
    }
    xyz[0] += 9.7470e-14
        * (std::f32::consts::TAU * 4.5282e+09f32).sqrt()
        * (2.2399e+06 * phase + shift).cos()
        * (-4.5282e+09 * phase * phase).exp();
    let [x, y, z] = xyz.map(|v| v / 1.0685e-7);
    [
        3.2404542 * x - 1.5371385 * y - 0.4985314 * z,
        -0.969_266 * x + 1.8760108 * y + 0.0415560 * z,
        0.0556434 * x - 0.2040259 * y + 1.0572252 * z,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wyman, Sloan & Shirley's (2013) piecewise-Gaussian fit of the CIE 1931 colour matching
    /// functions: independent of the Fourier-space fits above.
    fn cmf(l: f64) -> [f64; 3] {
        let g = |mu: f64, s1: f64, s2: f64| {
            let s = if l < mu { s1 } else { s2 };
            (-0.5 * ((l - mu) / s).powi(2)).exp()
        };
        [
            1.056 * g(599.8, 37.9, 31.0) + 0.362 * g(442.0, 16.0, 26.7)
                - 0.065 * g(501.1, 20.4, 26.2),
            0.821 * g(568.8, 46.9, 40.5) + 0.286 * g(530.9, 16.3, 31.1),
            1.217 * g(437.0, 11.8, 36.0) + 0.681 * g(459.0, 26.0, 13.8),
        ]
    }

    /// The exact Airy reflectance of a film (index n2, thickness d) between air and a base of
    /// index n3 at normal incidence, integrated over the visible spectrum against the colour
    /// matching functions (equal-energy light) and taken to linear Rec.709.
    fn airy_rgb(n2: f64, n3: f64, d: f64) -> Vec3 {
        let (r12, r23) = ((1.0 - n2) / (1.0 + n2), (n2 - n3) / (n2 + n3));
        let (mut xyz, mut norm) = ([0.0f64; 3], 0.0f64);
        let mut l = 380.0;
        while l <= 780.0 {
            let delta = 4.0 * std::f64::consts::PI * n2 * d / l;
            let c = 2.0 * r12 * r23 * delta.cos();
            let r = (r12 * r12 + r23 * r23 + c) / (1.0 + r12 * r12 * r23 * r23 + c);
            let m = cmf(l);
            for i in 0..3 {
                xyz[i] += r * m[i];
            }
            norm += m[1];
            l += 1.0;
        }
        let [x, y, z] = xyz.map(|v| v / norm);
        Vec3::new(
            (3.2404542 * x - 1.5371385 * y - 0.4985314 * z) as f32,
            (-0.9692660 * x + 1.8760108 * y + 0.0415560 * z) as f32,
            (0.0556434 * x - 0.2040259 * y + 1.0572252 * z) as f32,
        )
    }

    /// At normal incidence (where Schlick's Fresnel is exact) the fitted thin-film term
    /// follows the spectrally integrated Airy reflectance of the same film: its colour swings
    /// with the thickness as the exact one does.
    #[test]
    fn the_film_matches_the_airy_reflectance_at_normal_incidence() {
        let base_f0 = Vec3::splat(0.04); // a dielectric of index 1.5
        for d in [150.0f32, 250.0, 400.0, 550.0, 700.0] {
            let ours = fresnel(1.0, 1.3, 1.0, d, base_f0);
            let exact = airy_rgb(1.3, 1.5, f64::from(d));
            let off = (ours - exact).abs().max_element();
            eprintln!("d {d} nm: fitted {ours:.4}, Airy {exact:.4}");
            assert!(off < 0.01, "d {d} nm: fitted {ours}, Airy {exact}");
        }
    }

    #[test]
    fn values_stay_in_range() {
        let f0 = Vec3::new(0.9, 0.6, 0.3);
        for d in [1.0f32, 100.0, 300.0, 800.0] {
            for cos in [0.05f32, 0.5, 1.0] {
                let f = fresnel(1.0, 1.8, cos, d, f0);
                assert!(f.min_element() >= 0.0 && f.max_element() <= 1.2, "{f}");
            }
        }
    }
}

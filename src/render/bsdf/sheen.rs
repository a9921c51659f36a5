//! The sheen lobe (`KHR_materials_sheen`): the Charlie microfibre distribution of Estevez &
//! Kulla 2017 with the visibility term the extension's specification gives,
//!
//! f_sheen = sheenColor · D(α) · V(α), α = sheenRoughness²,
//! D(α) = (2 + 1/α) · sin(θ_h)^(1/α) / (2π),
//! V(α) = 1 / ((1 + Λ(N·V) + Λ(N·L)) · 4 · N·V · N·L),
//! Λ(μ) = exp(L(μ)) for μ < ½, else exp(2·L(½) − L(1 − μ)), L(x) = a / (1 + b·x^c) + d·x + e,
//!
//! with a…e interpolated by (1 − α)² between the paper's fits for α = 1 and α = 0. What lies
//! beneath the sheen is scaled by the albedo scaling
//! min(1 − max(sheenColor)·E(N·V), 1 − max(sheenColor)·E(N·L)), E(μ) the lobe's directional
//! albedo for a white sheen, tabulated once ([`albedo`]) over μ and the roughness.

use glam::Vec3;

/// The roughness below which the lobe is taken at this value: D's exponent 1/α grows without
/// bound (the sample viewer clamps the same way).
pub const MIN_ROUGHNESS: f32 = 0.07;

/// α = roughness², the roughness clamped to [[`MIN_ROUGHNESS`], 1].
#[inline]
pub fn alpha(roughness: f32) -> f32 {
    let r = roughness.clamp(MIN_ROUGHNESS, 1.0);
    r * r
}

/// D(α) at N·H.
#[inline]
pub fn distribution(n_dot_h: f32, alpha: f32) -> f32 {
    let inv = 1.0 / alpha;
    let sin2 = (1.0 - n_dot_h * n_dot_h).max(0.0);
    (2.0 + inv) * sin2.powf(0.5 * inv) / (2.0 * std::f32::consts::PI)
}

/// The fitted L(x) of the Charlie Λ.
#[inline]
fn fitted(x: f32, alpha: f32) -> f32 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let mix = |at1: f32, at0: f32| at1 + (at0 - at1) * t;
    let a = mix(21.5473, 25.3245);
    let b = mix(3.82987, 3.32435);
    let c = mix(0.19823, 0.16801);
    let d = mix(-1.97760, -1.27393);
    let e = mix(-4.32054, -4.85967);
    a / (1.0 + b * x.max(0.0).powf(c)) + d * x + e
}

/// Λ(μ).
#[inline]
fn lambda(mu: f32, alpha: f32) -> f32 {
    if mu < 0.5 {
        fitted(mu, alpha).exp()
    } else {
        (2.0 * fitted(0.5, alpha) - fitted(1.0 - mu, alpha)).exp()
    }
}

/// V(α) at N·L and N·V (both positive).
#[inline]
pub fn visibility(n_dot_l: f32, n_dot_v: f32, alpha: f32) -> f32 {
    let denom = (1.0 + lambda(n_dot_v, alpha) + lambda(n_dot_l, alpha)) * 4.0 * n_dot_v * n_dot_l;
    if denom > 0.0 {
        (1.0 / denom).min(1e4)
    } else {
        0.0
    }
}

/// D·V·(N·L) of a white sheen: the lobe's f·(N·L) per unit of sheen colour.
#[inline]
pub fn white(n_dot_l: f32, n_dot_v: f32, n_dot_h: f32, roughness: f32) -> f32 {
    if n_dot_l <= 0.0 {
        return 0.0;
    }
    let a = alpha(roughness);
    distribution(n_dot_h, a) * visibility(n_dot_l, n_dot_v, a) * n_dot_l
}

/// Table resolution over μ = N·V (and over the roughness).
pub(super) const TABLE: usize = 16;

/// E(μ, roughness), the directional albedo of a white sheen: ∫ D·V·(N·L) dω over the
/// hemisphere, tabulated on a 16 × 16 grid by quadrature ([`compute_albedo_table`], embedded as
/// [`super::albedo_tables::SHEEN`]) and interpolated bilinearly.
pub fn albedo(mu: f32, roughness: f32) -> f32 {
    let table = &super::albedo_tables::SHEEN;
    let fi = ((roughness.clamp(MIN_ROUGHNESS, 1.0) - MIN_ROUGHNESS) / (1.0 - MIN_ROUGHNESS))
        * (TABLE - 1) as f32;
    let fj = mu.clamp(0.0, 1.0) * (TABLE - 1) as f32;
    let (i0, j0) = ((fi as usize).min(TABLE - 2), (fj as usize).min(TABLE - 2));
    let (ti, tj) = (fi - i0 as f32, fj - j0 as f32);
    let at = |i: usize, j: usize| table[i * TABLE + j];
    let top = at(i0, j0) * (1.0 - tj) + at(i0, j0 + 1) * tj;
    let bottom = at(i0 + 1, j0) * (1.0 - tj) + at(i0 + 1, j0 + 1) * tj;
    top * (1.0 - ti) + bottom * ti
}

/// The table behind [`albedo`], roughness in rows (from [`MIN_ROUGHNESS`] to 1) and μ in
/// columns (j/15, at least 0.02), each entry by a 48 × 48 quadrature.
#[cfg(test)]
pub(super) fn compute_albedo_table() -> Vec<f32> {
    let mut t = vec![0.0; TABLE * TABLE];
    for (i, row) in t.chunks_mut(TABLE).enumerate() {
        let r = MIN_ROUGHNESS + (1.0 - MIN_ROUGHNESS) * i as f32 / (TABLE - 1) as f32;
        for (j, cell) in row.iter_mut().enumerate() {
            let mu = (j as f32 / (TABLE - 1) as f32).max(0.02);
            let v = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            *cell = super::ggx::hemisphere_quadrature(48, 48, |l| {
                let h = (l + v).normalize_or(Vec3::Z);
                white(l.z, mu, h.z.clamp(0.0, 1.0), r)
            })
            .min(1.0) as f32;
        }
    }
    t
}

/// What the sheen leaves to the layer beneath, seen at N·V and lit from N·L (use N·V for
/// both where there is no light direction, as for the reflection and refraction children).
#[inline]
pub fn scaling(color: Vec3, roughness: f32, n_dot_v: f32, n_dot_l: f32) -> f32 {
    let c = color.max_element();
    if c <= 0.0 {
        return 1.0;
    }
    (1.0 - c * albedo(n_dot_v, roughness).max(albedo(n_dot_l, roughness))).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The distribution is normalised: ∫ D(h)·(N·H) dω_h = 1 over the hemisphere.
    #[test]
    fn the_distribution_is_normalised() {
        for r in [0.1f32, 0.3, 0.6, 1.0] {
            let a = alpha(r);
            let total =
                super::super::ggx::hemisphere_quadrature(400, 64, |h| distribution(h.z, a) * h.z);
            assert!((total - 1.0).abs() < 0.01, "roughness {r}: {total}");
        }
    }

    /// A white sheen reflects less than it receives, and the table agrees with a finer
    /// quadrature between its grid points.
    #[test]
    fn the_albedo_is_at_most_one_and_the_table_interpolates_it() {
        for (mu, r) in [(0.9f32, 0.5f32), (0.37, 0.23), (0.1, 0.9), (0.6, 0.07)] {
            let v = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let fine = super::super::ggx::hemisphere_quadrature(200, 200, |l| {
                let h = (l + v).normalize_or(Vec3::Z);
                white(l.z, mu, h.z.clamp(0.0, 1.0), r)
            }) as f32;
            let e = albedo(mu, r);
            assert!(e <= 1.0 && fine <= 1.0, "μ {mu} r {r}: {e} {fine}");
            assert!(
                (e - fine).abs() < 0.03,
                "μ {mu} r {r}: table {e}, quadrature {fine}"
            );
        }
    }

    #[test]
    fn no_sheen_leaves_everything_beneath() {
        assert_eq!(scaling(Vec3::ZERO, 0.5, 0.3, 0.8), 1.0);
        let s = scaling(Vec3::ONE, 0.5, 0.3, 0.8);
        assert!(s > 0.0 && s < 1.0, "{s}");
    }
}

//! The thin-walled transmission lobe lit by a light behind the surface (glTF
//! `KHR_materials_transmission` without `KHR_materials_volume`): the specular lobe of roughness
//! α_t = α·clamp(2η − 2, 0, 1) mirrored through the surface, as the specification's
//! thin-walled BTDF and the Khronos sample viewer's `getPunctualRadianceTransmission` have it:
//!
//! f_t·|N·L| = T(N·V) · D(H; α_t) · Vis(N·L′, N·V; α_t) · N·L′,
//!
//! L′ = L − 2(N·L)N the light's direction mirrored to the viewer's side, H = (V + L′)/|V + L′|,
//! and T(N·V) the transmitted share the refraction child carries (base colour × transmission
//! × (1 − metallic), less what the specular layer and the coat reflect:
//! [`super::GltfLobes::transmitted`]).
//!
//! The refraction child samples this lobe (a facet drawn from the visible normals of α_t, the
//! view reflected about it and mirrored through the surface: density [`pdf`]), so whatever a
//! ray can find — the environment, emitting surfaces — it finds; the punctual lights, which
//! no ray hits, are evaluated through the lobe (a lamp's bulb glowing through its frosted
//! shade), and the environment's directions and the emitters' points behind the wall are too,
//! shared with the child by multiple importance sampling (a bright lamp of the map behind the
//! shade is no firefly). Their shadow rays stop at transmitting surfaces where the wall sends
//! a refraction child: light through a second wall is the child's, which meets that wall as a
//! node and is lit there, so it is counted once.

use glam::Vec3;

use super::ggx;

/// f_t·|N·L| of a thin-walled surface of normal `n` (on the viewer's side) transmitting
/// `transmitted` = T(N·V), of roughness `alpha_t`, for unit view `v` and unit light direction
/// `l` behind the surface (N·L < 0). Zero for a light in front, or past grazing once mirrored.
#[inline]
pub fn eval(transmitted: Vec3, alpha_t: f32, n: Vec3, v: Vec3, l: Vec3) -> Vec3 {
    let Some((n_dot_m, n_dot_h)) = mirrored_half(alpha_t, n, v, l) else {
        return Vec3::ZERO;
    };
    let n_dot_v = n.dot(v).max(1e-4);
    let a2 = alpha_t * alpha_t;
    let d = ggx::distribution(n_dot_h, a2);
    transmitted * (d * ggx::visibility(n_dot_m, n_dot_v, a2) * n_dot_m)
}

/// The density per solid angle with which the refraction child draws unit direction `l`
/// behind a thin wall of normal `n` and roughness `alpha_t` seen from unit `v`: a facet H from
/// the visible normals, V reflected about it and mirrored through the surface, so the
/// reflection's density G₁(N·V)·D(H)/(4 N·V) at L′ (mirroring keeps solid angle). Zero for a
/// direction in front.
#[inline]
pub fn pdf(alpha_t: f32, n: Vec3, v: Vec3, l: Vec3) -> f32 {
    match mirrored_half(alpha_t, n, v, l) {
        Some((_, n_dot_h)) => ggx::reflection_pdf(n.dot(v), n_dot_h, alpha_t * alpha_t),
        None => 0.0,
    }
}

/// For unit `l` behind a wall of normal `n` and roughness `alpha_t` seen from `v`: N·L′ of
/// L′ = L − 2(N·L)N (the direction mirrored to the viewer's side) and N·H of
/// H = (V + L′)/|V + L′|. `None` for a direction in front, or a wall too smooth for a lobe.
#[inline]
fn mirrored_half(alpha_t: f32, n: Vec3, v: Vec3, l: Vec3) -> Option<(f32, f32)> {
    let n_dot_l = n.dot(l);
    if n_dot_l >= 0.0 || alpha_t < ggx::MIN_ALPHA {
        return None;
    }
    let mirrored = l - 2.0 * n_dot_l * n;
    let h = (mirrored + v).normalize_or(n);
    Some((-n_dot_l, n.dot(h).clamp(0.0, 1.0)))
}

/// α_t = α·clamp(2η − 2, 0, 1): the roughness of a thin wall of index `eta` and specular α
/// `alpha` (the sample viewer's `applyIorToRoughness`).
#[inline]
pub fn roughness(alpha: f32, eta: f32) -> f32 {
    alpha * (2.0 * eta - 2.0).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ f(l) dω over the hemisphere below +Z, by the midpoint rule on `nt` × `np` cells in
    /// (cos θ, φ), summed in f64.
    fn behind(nt: u32, np: u32, f: impl Fn(Vec3) -> Vec3) -> Vec3 {
        let mut sum = glam::DVec3::ZERO;
        for i in 0..nt {
            let c = (i as f32 + 0.5) / nt as f32;
            let s = (1.0 - c * c).sqrt();
            for j in 0..np {
                let phi = std::f32::consts::TAU * (j as f32 + 0.5) / np as f32;
                sum += f(Vec3::new(s * phi.cos(), s * phi.sin(), -c)).as_dvec3();
            }
        }
        (sum * (std::f64::consts::TAU / f64::from(nt * np))).as_vec3()
    }

    /// The child's density integrates to the share of its facets that mirror the view behind
    /// the surface; head-on that is P(tan²θ_H < 1) = 1/(1 + α²) of GGX (the rest go straight
    /// through), obliquely at most 1.
    #[test]
    fn the_childs_density_integrates_to_its_facets_share() {
        let n = Vec3::Z;
        for (alpha, view) in [
            (0.3f32, Vec3::Z),
            (0.6, Vec3::Z),
            (0.6, Vec3::new(0.5, 0.0, 0.866)),
        ] {
            let v = view.normalize();
            let integral = behind(1600, 200, |l| Vec3::splat(pdf(alpha, n, v, l))).x;
            if view == Vec3::Z {
                let want = 1.0 / (1.0 + alpha * alpha);
                assert!(
                    (integral / want - 1.0).abs() < 0.005,
                    "α {alpha}: {integral} against {want}"
                );
            } else {
                assert!(integral <= 1.005 && integral > 0.5, "α {alpha}: {integral}");
            }
        }
    }

    /// Over the hemisphere behind the surface the lobe transmits at most T (what the child
    /// carries): nearly all of it for a moderately rough wall seen head-on, less for a rough
    /// one seen obliquely (single scattering: what bounces between facets is lost, and some
    /// mirrored directions fall past the horizon); a light in front gets nothing.
    #[test]
    fn the_lobe_transmits_at_most_what_the_child_carries() {
        let n = Vec3::Z;
        let t = Vec3::new(0.9, 0.6, 0.3);
        for (alpha, view, least) in [
            (0.3f32, Vec3::Z, 0.85),
            (0.6, Vec3::new(0.5, 0.0, 0.866), 0.5),
        ] {
            let v = view.normalize();
            // ∫ f_t |N·L| dω over the lower hemisphere.
            let integral = behind(400, 200, |l| eval(t, alpha, n, v, l));
            let share = integral / t;
            assert!(
                share.max_element() <= 1.001 && share.min_element() > least,
                "α {alpha}: {share}"
            );
        }
        assert_eq!(eval(t, 0.5, n, Vec3::Z, Vec3::Z), Vec3::ZERO);
        assert_eq!(pdf(0.5, n, Vec3::Z, Vec3::Z), 0.0);
        assert_eq!(eval(t, 0.0, n, Vec3::Z, -Vec3::Z), Vec3::ZERO);
    }
}

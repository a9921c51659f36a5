//! Light sources as the ray tree sees them: where each light is, its intensity Il, and its
//! distance attenuation f(d).
//!
//! - A file's point and spot lights (glTF `KHR_lights_punctual`) are in their glTF units:
//!   Il = colour × intensity (candela; the command line converts it to scene-linear units,
//!   [`LightUnits`]) with glTF's inverse-square law, f(d) = 1/d²
//!   (a0 = 0, a1 = 0, a2 = 1), unless the file declares its own attenuation; times glTF's
//!   smooth `range` window; spot lights fade between their inner and outer cone as glTF's
//!   reference does. Directional lights (lux) have f = 1.
//! - Lights from `--light` and the default rig use the scene's declared attenuation, else
//!   [`Attenuation::scene_default`].
//! - `--attenuation A0,A1,A2` replaces the attenuation of every light that is not at infinity.

use glam::Vec3;

use crate::scene::{Bounds, Light, LightKind};

pub mod emitters;
pub mod environment;

use super::camera::RenderCamera;

/// What a file's light intensities (glTF: candela for point and spot lights, lux for
/// directional ones) are in the render's scene-linear units (`--light-units`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightUnits {
    /// Photometric at 683 lm/W: 683 cd (lx) give one unit of radiant intensity (irradiance),
    /// so a file's lights sit beside an environment map's and its emission's radiance as in
    /// Blender (its glTF importer's default "Standard" lighting mode).
    #[default]
    Standard,
    /// The intensity as it is (Blender's "Unitless" mode, the Khronos sample viewer's).
    Unitless,
}

/// Lumens per watt of the photometric conversion (Blender's `PBR_WATTS_TO_LUMENS`).
pub const LUMENS_PER_WATT: f32 = 683.0;

impl LightUnits {
    /// What a file light's intensity is multiplied by.
    pub fn scale(self) -> f32 {
        match self {
            LightUnits::Standard => 1.0 / LUMENS_PER_WATT,
            LightUnits::Unitless => 1.0,
        }
    }
}

/// f(d) = 1 / (a0 + a1 d + a2 d²), the distance attenuation of the course notes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Attenuation {
    /// Constant term.
    pub a0: f32,
    /// Linear term.
    pub a1: f32,
    /// Quadratic term.
    pub a2: f32,
}

impl Attenuation {
    /// No attenuation: f(d) = 1.
    pub const NONE: Attenuation = Attenuation {
        a0: 1.0,
        a1: 0.0,
        a2: 0.0,
    };

    /// Physical inverse-square falloff, glTF's law for punctual lights.
    pub const INVERSE_SQUARE: Attenuation = Attenuation {
        a0: 0.0,
        a1: 0.0,
        a2: 1.0,
    };

    /// The default of scenes that say nothing: a0 = 1, a1 = 0, a2 = 1/D² with D the diagonal
    /// of the scene's bounds, so that f(D) = ½ whatever the scene's scale or units.
    pub fn scene_default(bounds: &Bounds) -> Attenuation {
        let d = bounds.diagonal();
        let a2 = if d.is_finite() && d > 0.0 {
            1.0 / (d * d)
        } else {
            0.0
        };
        Attenuation {
            a0: 1.0,
            a1: 0.0,
            a2,
        }
    }

    /// Checks the coefficients: finite, non-negative, not all zero.
    pub fn new(a0: f32, a1: f32, a2: f32) -> Result<Attenuation, String> {
        let c = [a0, a1, a2];
        if c.iter().any(|v| !v.is_finite() || *v < 0.0) || c.iter().all(|v| *v == 0.0) {
            return Err(format!(
                "attenuation coefficients must be finite, non-negative and not all zero, got {a0},{a1},{a2}"
            ));
        }
        Ok(Attenuation { a0, a1, a2 })
    }

    /// f(d).
    #[inline]
    pub fn at(&self, d: f32) -> f32 {
        let denom = self.a0 + d * (self.a1 + d * self.a2);
        // d = 0 with a0 = 0 would divide by zero; hit points never sit exactly on a light.
        // (A comparison, not f32::max: the same floor, NaN included, in fewer instructions.)
        1.0 / if denom > f32::MIN_POSITIVE {
            denom
        } else {
            f32::MIN_POSITIVE
        }
    }
}

/// Where a light came from; decides its default attenuation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum LightSource {
    /// The scene file (glTF units).
    File,
    /// `--light` on the command line.
    CommandLine,
    /// The default rig (no light anywhere).
    DefaultRig,
}

/// A light ready for shading.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RenderLight {
    /// Name for `explain`.
    pub name: String,
    /// Where it came from.
    pub source: LightSource,
    /// Position (point, spot) or `None` at infinity.
    pub position: Option<Vec3>,
    /// Unit direction the light shines along (directional, spot).
    pub direction: Vec3,
    /// Il, linear RGB.
    pub intensity: Vec3,
    /// f(d) for lights at a position.
    pub attenuation: Attenuation,
    /// glTF `range`.
    pub range: Option<f32>,
    /// Spot cone as (cos outer, cos inner); `None` for point and directional lights.
    pub cone: Option<(f32, f32)>,
}

/// What a light delivers to a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightSample {
    /// Unit direction from the point towards the light.
    pub to_light: Vec3,
    /// Distance to the light (`f32::INFINITY` for a light at infinity).
    pub distance: f32,
    /// f(d) times the range window and spot factor (1 for a light at infinity).
    pub attenuation: f32,
}

impl RenderLight {
    /// Direction, distance and attenuation of this light at `p`; `None` when it cannot reach
    /// `p` at all (outside its range or cone, or at the point itself).
    #[inline]
    pub fn sample(&self, p: Vec3) -> Option<LightSample> {
        let Some(pos) = self.position else {
            return Some(LightSample {
                to_light: -self.direction,
                distance: f32::INFINITY,
                attenuation: 1.0,
            });
        };
        let v = pos - p;
        let d = v.length();
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let to_light = v / d;
        let mut f = self.attenuation.at(d);
        if let Some(range) = self.range {
            // glTF's recommended window: smooth to zero at `range`.
            let r = (d / range).powi(4);
            let w = (1.0 - r).clamp(0.0, 1.0);
            f *= w * w;
        }
        if let Some((cos_outer, cos_inner)) = self.cone {
            let cd = (-to_light).dot(self.direction);
            let scale = 1.0 / (cos_inner - cos_outer).max(1e-4);
            let t = ((cd - cos_outer) * scale).clamp(0.0, 1.0);
            f *= t * t;
        }
        (f > 0.0).then_some(LightSample {
            to_light,
            distance: d,
            attenuation: f,
        })
    }
}

/// The lights of a render: the file's lights and the command line's; when there are none at
/// all (and `default_rig`), the default rig.
///
/// `chosen` is `--attenuation` or else the scene's declared attenuation; `fallback` what
/// command-line and rig lights use without either.
pub fn build_lights(
    file_lights: &[Light],
    extra: &[Light],
    chosen: Option<Attenuation>,
    fallback: Attenuation,
    camera: &RenderCamera,
    bounds: &Bounds,
    default_rig: bool,
) -> Vec<RenderLight> {
    let mut out: Vec<RenderLight> = file_lights
        .iter()
        .map(|l| {
            convert(
                l,
                LightSource::File,
                chosen.unwrap_or(Attenuation::INVERSE_SQUARE),
            )
        })
        .collect();
    let user = chosen.unwrap_or(fallback);
    out.extend(
        extra
            .iter()
            .map(|l| convert(l, LightSource::CommandLine, user)),
    );
    if out.is_empty() && default_rig {
        out = rig(camera, bounds)
            .iter()
            .map(|l| convert(l, LightSource::DefaultRig, user))
            .collect();
    }
    out
}

fn convert(l: &Light, source: LightSource, attenuation: Attenuation) -> RenderLight {
    let intensity = l.color * l.intensity;
    let (position, direction, cone) = match l.kind {
        LightKind::Point { position } => (Some(position), Vec3::NEG_Z, None),
        LightKind::Directional { direction } => (None, direction.normalize_or_zero(), None),
        LightKind::Spot {
            position,
            direction,
            inner_cone,
            outer_cone,
        } => (
            Some(position),
            direction.normalize_or_zero(),
            Some((outer_cone.cos(), inner_cone.cos())),
        ),
    };
    RenderLight {
        name: l.name.clone(),
        source,
        position,
        direction,
        intensity,
        attenuation,
        range: l.range.filter(|r| *r > 0.0),
        cone,
    }
}

/// The default rig, relative to the camera: a key light above and to the right of the eye
/// (white, Il = 1.0) and a fill light to the left (Il = 0.35), both at the distance of the
/// scene's diagonal D from the scene's centre; with the default attenuation f(D) ≈ ½.
pub fn rig(camera: &RenderCamera, bounds: &Bounds) -> Vec<Light> {
    let c = bounds.center();
    let d = bounds.diagonal().max(1e-6);
    let back = -camera.forward;
    let key = c + (back * 0.8 + camera.up * 0.6 + camera.right * 0.5).normalize() * d;
    let fill = c + (back * 0.9 + camera.up * 0.2 - camera.right * 0.7).normalize() * d;
    vec![
        Light {
            name: "rig key".into(),
            kind: LightKind::Point { position: key },
            color: Vec3::ONE,
            intensity: 1.0,
            range: None,
        },
        Light {
            name: "rig fill".into(),
            kind: LightKind::Point { position: fill },
            color: Vec3::ONE,
            intensity: 0.35,
            range: None,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attenuation_floors_its_denominator_like_max() {
        let a = Attenuation::INVERSE_SQUARE;
        for d in [0.0, -0.0, 1e-30, 0.5, 3.0, f32::NAN, f32::INFINITY] {
            let denom = a.a0 + d * (a.a1 + d * a.a2);
            let want = 1.0 / denom.max(f32::MIN_POSITIVE);
            assert_eq!(a.at(d).to_bits(), want.to_bits(), "d = {d}");
        }
    }

    #[test]
    fn attenuation_formula() {
        let a = Attenuation::new(1.0, 0.5, 0.25).unwrap();
        assert_eq!(a.at(2.0), 1.0 / (1.0 + 1.0 + 1.0));
        assert_eq!(Attenuation::NONE.at(123.0), 1.0);
        assert!(Attenuation::new(0.0, 0.0, 0.0).is_err());
        assert!(Attenuation::new(-1.0, 0.0, 0.0).is_err());
    }

    #[test]
    fn point_light_sample() {
        let l = RenderLight {
            name: String::new(),
            source: LightSource::CommandLine,
            position: Some(Vec3::new(0.0, 4.0, 0.0)),
            direction: Vec3::NEG_Z,
            intensity: Vec3::ONE,
            attenuation: Attenuation::INVERSE_SQUARE,
            range: None,
            cone: None,
        };
        let s = l.sample(Vec3::ZERO).unwrap();
        assert_eq!(s.to_light, Vec3::Y);
        assert_eq!(s.distance, 4.0);
        assert_eq!(s.attenuation, 1.0 / 16.0);
        let ranged = RenderLight {
            range: Some(3.0),
            ..l.clone()
        };
        assert!(ranged.sample(Vec3::ZERO).is_none());
    }
}

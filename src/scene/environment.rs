//! Surroundings: an equirectangular (latitude-longitude) map of the radiance reaching the scene
//! from every direction, from a Radiance `.hdr` or an OpenEXR file. It is the ray tree's
//! background terminal node made direction-dependent: a ray that leaves the scene takes the
//! map's radiance in its direction. The renderer also turns it into a light
//! (`render::lights::environment`): directions drawn from it, each with its shadow ray.
//!
//! Orientation, as Blender shows the same map as a world's Environment Texture once a glTF scene
//! is imported (+Y up here is Blender's +Z; Blender's Cycles maps direction b to
//! u = ½ − atan2(b.y, b.x)/2π, v = 1 − acos(b.z)/π with v up the image): a direction d of this
//! Y-up world is seen at column s = ½ + atan2(d.z, d.x)/2π and row t = acos(d.y)/π, counted from
//! the image's left and top edges. The image's centre lies along +X, its left quarter along −Z,
//! its right quarter along +Z, the top row is straight up.

use std::path::Path;

use glam::Vec3;

use super::LoadError;

/// Largest map accepted, in pixels (a 16k × 8k panorama).
pub const MAX_PIXELS: u64 = 16_384 * 8_192;

/// An equirectangular environment map and how it is placed.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// The file it came from.
    pub name: String,
    /// Width and height in pixels.
    pub width: u32,
    pub height: u32,
    /// Linear RGB radiance, row-major, top row first (negative and non-finite values read as 0).
    pub texels: Vec<Vec3>,
    /// Rotation of the map about the up (+Y) axis, radians, right-handed: at a quarter turn
    /// the part of the map that faced +X faces −Z.
    pub rotation: f32,
    /// Scale of the radiance.
    pub intensity: f32,
}

impl Environment {
    /// Reads a `.hdr` (Radiance RGBE) or `.exr` lat-long map, unrotated, at intensity 1.
    pub fn load(path: &Path) -> Result<Environment, LoadError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let bad = |message: String| LoadError::Texture {
            path: path.to_path_buf(),
            texture: "environment".into(),
            message,
        };
        if path.is_dir() {
            return Err(LoadError::NotAFile(path.to_path_buf()));
        }
        let (width, height, texels) = match ext.as_deref() {
            Some("hdr") => {
                let bytes = super::read_referenced_file(path).map_err(|source| LoadError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
                let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Hdr)
                    .map_err(|e| bad(format!("not a readable Radiance HDR image: {e}")))?
                    .to_rgb32f();
                let (w, h) = img.dimensions();
                let texels = img.pixels().map(|p| Vec3::from(p.0)).collect();
                (w, h, texels)
            }
            Some("exr") => read_exr(path).map_err(bad)?,
            _ => {
                return Err(bad(
                    "unknown environment format (expected an equirectangular .hdr or .exr)".into(),
                ))
            }
        };
        if width == 0 || height == 0 {
            return Err(bad(format!("the map is {width}×{height} pixels")));
        }
        if u64::from(width) * u64::from(height) > MAX_PIXELS {
            return Err(bad(format!(
                "the map is {width}×{height} pixels; at most {MAX_PIXELS} are supported"
            )));
        }
        let texels = texels
            .into_iter()
            .map(|c: Vec3| {
                Vec3::from_array(
                    c.to_array()
                        .map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 }),
                )
            })
            .collect();
        Ok(Environment {
            name: path.display().to_string(),
            width,
            height,
            texels,
            rotation: 0.0,
            intensity: 1.0,
        })
    }
}

/// The first RGB(A) layer of an EXR file as linear RGB.
fn read_exr(path: &Path) -> Result<(u32, u32, Vec<Vec3>), String> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            let (w, h) = (resolution.width(), resolution.height());
            // Nothing is allocated for a map larger than the limit (refused below).
            let n = w.saturating_mul(h);
            let texels = if n as u64 <= MAX_PIXELS {
                vec![Vec3::ZERO; n]
            } else {
                Vec::new()
            };
            (w, h, texels)
        },
        |(w, _, texels): &mut (usize, usize, Vec<Vec3>),
         position,
         (r, g, b, _a): (f32, f32, f32, f32)| {
            if let Some(t) = texels.get_mut(position.y() * *w + position.x()) {
                *t = Vec3::new(r, g, b);
            }
        },
    )
    .map_err(|e| format!("not a readable OpenEXR image: {e}"))?;
    let (w, h, texels) = image.layer_data.channel_data.pixels;
    let (w, h) = (
        u32::try_from(w).map_err(|_| format!("{w} pixels wide"))?,
        u32::try_from(h).map_err(|_| format!("{h} pixels high"))?,
    );
    Ok((w, h, texels))
}

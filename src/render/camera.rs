//! The camera rays are generated from: the scene's camera, one that frames the scene, and the
//! command line's overrides.
//!
//! Conventions: right-handed world; the camera looks along `forward` with `up` at the top of the
//! image and `right = forward × up`; pixel (0,0) is the top-left; continuous pixel coordinates
//! run from (0,0) at the image's top-left corner to (width, height) at the bottom-right, so at
//! one sample per pixel the ray of pixel (x, y) passes through (x + 0.5, y + 0.5).

use glam::{Mat4, Vec3};

use crate::accel::{Ray, Rays8};
use crate::scene::{self, Bounds, Projection};

/// Why a camera could not be set up.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// `--camera` named a camera the scene does not have.
    #[error("the scene has no camera '{wanted}' (it has {available})")]
    NoSuchCamera { wanted: String, available: String },
    /// Eye and target coincide, or up is parallel to the view direction, or a value is not finite.
    #[error("invalid camera: {0}")]
    Invalid(String),
}

/// How rays leave the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraProjection {
    /// Pinhole: `tan_half_fov` is tan(vertical field of view / 2).
    Perspective { tan_half_fov: f32 },
    /// Parallel rays; `half_height` is half the view's height in world units.
    Orthographic { half_height: f32 },
}

/// A camera ready to generate rays: an orthonormal frame and a projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderCamera {
    /// Eye position (perspective) or view centre (orthographic).
    pub eye: Vec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit vector to the image's right.
    pub right: Vec3,
    /// Unit vector to the image's top.
    pub up: Vec3,
    /// Projection.
    pub projection: CameraProjection,
}

/// A camera's rays for one image size: [`RenderCamera::raster`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Raster {
    /// The image plane's top-left corner: at unit distance in front of the eye (perspective),
    /// or relative to the view centre (orthographic).
    corner: Vec3,
    /// One pixel to the right.
    dx: Vec3,
    /// One pixel down.
    dy: Vec3,
    eye: Vec3,
    forward: Vec3,
    perspective: bool,
}

impl Raster {
    /// The ray through film position (`px`, `py`), pixels from the top left (pixel centres at
    /// +0.5): from the eye through the image plane (unit direction) for a perspective camera,
    /// along the view direction from the image plane for an orthographic one.
    #[inline]
    pub fn ray(&self, px: f32, py: f32) -> Ray {
        let p = self.corner + self.dx * px + self.dy * py;
        if self.perspective {
            Ray {
                origin: self.eye,
                dir: p.normalize(),
                tmin: 0.0,
                tmax: f32::INFINITY,
            }
        } else {
            Ray {
                origin: self.eye + p,
                dir: self.forward,
                tmin: 0.0,
                tmax: f32::INFINITY,
            }
        }
    }
}

impl Raster {
    /// The rays through film positions (`px[i]`, `py[i]`) of eight lanes, as arrays: the same
    /// rays as [`Raster::ray`] gives lane by lane (same operations in the same order), written
    /// so the compiler can compute the lanes together.
    #[inline]
    pub fn rays8(&self, px: &[f32; 8], py: &[f32; 8]) -> Rays8 {
        let plane = |axis: usize| -> [f32; 8] {
            let (c, dx, dy) = (self.corner[axis], self.dx[axis], self.dy[axis]);
            std::array::from_fn(|i| c + dx * px[i] + dy * py[i])
        };
        let p = [plane(0), plane(1), plane(2)];
        let eye = |axis: usize| [self.eye[axis]; 8];
        if self.perspective {
            let mut dir = p;
            for i in 0..8 {
                // As glam's `normalize`: multiply by the reciprocal of the length.
                let inv = 1.0 / (p[0][i] * p[0][i] + p[1][i] * p[1][i] + p[2][i] * p[2][i]).sqrt();
                for d in dir.iter_mut() {
                    d[i] *= inv;
                }
            }
            Rays8 {
                origin: [eye(0), eye(1), eye(2)],
                dir,
                tmin: [0.0; 8],
                tmax: [f32::INFINITY; 8],
            }
        } else {
            let moved = |axis: usize| std::array::from_fn(|i| self.eye[axis] + p[axis][i]);
            Rays8 {
                origin: [moved(0), moved(1), moved(2)],
                dir: [
                    [self.forward.x; 8],
                    [self.forward.y; 8],
                    [self.forward.z; 8],
                ],
                tmin: [0.0; 8],
                tmax: [f32::INFINITY; 8],
            }
        }
    }
}

/// What the command line can say about the camera. Every field overrides the base camera.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraOverrides {
    /// `--camera NAME|INDEX`: which scene camera to start from.
    pub select: Option<String>,
    /// `--look-from X,Y,Z`.
    pub look_from: Option<Vec3>,
    /// `--look-at X,Y,Z`.
    pub look_at: Option<Vec3>,
    /// `--up X,Y,Z`.
    pub up: Option<Vec3>,
    /// `--fov DEGREES`, vertical; makes the camera a perspective one.
    pub fov_degrees: Option<f32>,
}

/// Vertical field of view of the framing camera when nothing else is given.
pub const DEFAULT_FOV_DEGREES: f32 = 40.0;

impl RenderCamera {
    /// A camera looking from `eye` at `target`.
    pub fn look_at(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        projection: CameraProjection,
    ) -> Result<RenderCamera, CameraError> {
        if !(eye.is_finite() && target.is_finite() && up.is_finite()) {
            return Err(CameraError::Invalid("non-finite eye, target or up".into()));
        }
        let forward = (target - eye).try_normalize().ok_or_else(|| {
            CameraError::Invalid("look-from and look-at are the same point".into())
        })?;
        RenderCamera::from_frame(eye, forward, up, projection)
    }

    /// This camera carried `degrees` around the line through `centre` along `axis`
    /// (right-handed: positive turns counter-clockwise seen from the axis's tip), its view
    /// turning with it: a turntable's frame. A zero turn is this camera exactly.
    pub fn orbited(&self, centre: Vec3, axis: Vec3, degrees: f32) -> RenderCamera {
        let Some(axis) = axis.try_normalize().filter(|_| degrees != 0.0) else {
            return *self;
        };
        let q = glam::Quat::from_axis_angle(axis, degrees.to_radians());
        RenderCamera {
            eye: centre + q * (self.eye - centre),
            forward: (q * self.forward).normalize(),
            right: (q * self.right).normalize(),
            up: (q * self.up).normalize(),
            projection: self.projection,
        }
    }

    fn from_frame(
        eye: Vec3,
        forward: Vec3,
        up: Vec3,
        projection: CameraProjection,
    ) -> Result<RenderCamera, CameraError> {
        let right = forward.cross(up).try_normalize().ok_or_else(|| {
            CameraError::Invalid("the up vector is zero or parallel to the view direction".into())
        })?;
        let up = right.cross(forward);
        Ok(RenderCamera {
            eye,
            forward,
            right,
            up,
            projection,
        })
    }

    /// Resolves the camera: the selected (or first) scene camera, else one that frames
    /// `bounds`, then the overrides. `aspect` is the image's width / height.
    pub fn resolve(
        cameras: &[scene::Camera],
        bounds: &Bounds,
        aspect: f32,
        ov: &CameraOverrides,
    ) -> Result<RenderCamera, CameraError> {
        let chosen = match &ov.select {
            Some(sel) => Some(select(cameras, sel)?),
            None => cameras.first(),
        };
        let fov = ov.fov_degrees.map(|d| d.to_radians());
        if let Some(f) = fov {
            if !(f > 0.0 && f < std::f32::consts::PI) {
                return Err(CameraError::Invalid(format!(
                    "--fov must be between 0 and 180 degrees, got {}",
                    f.to_degrees()
                )));
            }
        }
        let (mut base, target_distance) = match chosen {
            Some(c) => (from_scene_camera(c)?, 1.0),
            None => framing(
                bounds,
                fov.unwrap_or(DEFAULT_FOV_DEGREES.to_radians()),
                aspect,
            )?,
        };
        if let Some(f) = fov {
            base.projection = CameraProjection::Perspective {
                tan_half_fov: (f * 0.5).tan(),
            };
        }
        if ov.look_from.is_none() && ov.look_at.is_none() && ov.up.is_none() {
            return Ok(base);
        }
        let eye = ov.look_from.unwrap_or(base.eye);
        let target = ov
            .look_at
            .unwrap_or(base.eye + base.forward * target_distance);
        if ov.look_from.is_some() || ov.look_at.is_some() {
            // A new view direction keeps the world's up (+Y, glTF's and the framing camera's)
            // unless --up says otherwise: the base frame's own up is perpendicular to *its*
            // view, and kept for another view it would roll the image. Looking straight up or
            // down, the base frame's up is what is left.
            let up = ov.up.unwrap_or(Vec3::Y);
            RenderCamera::look_at(eye, target, up, base.projection).or_else(|e| match ov.up {
                None => RenderCamera::look_at(eye, target, base.up, base.projection),
                Some(_) => Err(e),
            })
        } else {
            let up = ov.up.unwrap_or(base.up);
            RenderCamera::from_frame(eye, base.forward, up, base.projection)
        }
    }

    /// The ray through film position (`px`, `py`) (pixels from the top left; pixel centres
    /// at +0.5) of a `width × height` image; see [`Raster::ray`].
    pub fn ray(&self, px: f32, py: f32, width: u32, height: u32) -> Ray {
        self.raster(width, height).ray(px, py)
    }

    /// The camera's rays for a `width × height` image, with the per-image terms worked out
    /// once (the renderer makes millions of rays from one).
    pub fn raster(&self, width: u32, height: u32) -> Raster {
        let aspect = width as f32 / height as f32;
        // Film x ↦ sx = 2x/width − 1 and y ↦ sy = 1 − 2y/height, so a point of the image plane
        // at unit distance is corner + x·dx + y·dy.
        let (half_width, half_height, plane) = match self.projection {
            CameraProjection::Perspective { tan_half_fov } => {
                (tan_half_fov * aspect, tan_half_fov, self.forward)
            }
            CameraProjection::Orthographic { half_height } => {
                (half_height * aspect, half_height, Vec3::ZERO)
            }
        };
        Raster {
            corner: plane - self.right * half_width + self.up * half_height,
            dx: self.right * (2.0 * half_width / width as f32),
            dy: -self.up * (2.0 * half_height / height as f32),
            eye: self.eye,
            forward: self.forward,
            perspective: matches!(self.projection, CameraProjection::Perspective { .. }),
        }
    }

    /// World-to-camera matrix (camera looks down its −Z, +Y up), as OpenEXR's `worldToCamera`.
    pub fn world_to_camera(&self) -> Mat4 {
        Mat4::look_to_rh(self.eye, self.forward, self.up)
    }

    /// Vertical field of view in degrees (0 for orthographic cameras).
    pub fn fov_degrees(&self) -> f32 {
        match self.projection {
            CameraProjection::Perspective { tan_half_fov } => {
                2.0 * tan_half_fov.atan().to_degrees()
            }
            CameraProjection::Orthographic { .. } => 0.0,
        }
    }
}

fn select<'a>(cameras: &'a [scene::Camera], sel: &str) -> Result<&'a scene::Camera, CameraError> {
    let by_name = cameras.iter().find(|c| c.name == sel);
    let by_index = sel.parse::<usize>().ok().and_then(|i| cameras.get(i));
    by_name
        .or(by_index)
        .ok_or_else(|| CameraError::NoSuchCamera {
            wanted: sel.to_string(),
            available: if cameras.is_empty() {
                "none".into()
            } else {
                cameras
                    .iter()
                    .enumerate()
                    .map(|(i, c)| format!("{i}: '{}'", c.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })
}

fn from_scene_camera(c: &scene::Camera) -> Result<RenderCamera, CameraError> {
    let projection = match c.projection {
        Projection::Perspective { yfov, .. } => {
            if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
                return Err(CameraError::Invalid(format!(
                    "camera '{}' has a field of view of {yfov} radians",
                    c.name
                )));
            }
            CameraProjection::Perspective {
                tan_half_fov: (yfov * 0.5).tan(),
            }
        }
        Projection::Orthographic { ymag, .. } => {
            if !(ymag.is_finite() && ymag > 0.0) {
                return Err(CameraError::Invalid(format!(
                    "camera '{}' has an orthographic ymag of {ymag}",
                    c.name
                )));
            }
            CameraProjection::Orthographic { half_height: ymag }
        }
    };
    let forward = c.forward().try_normalize().ok_or_else(|| {
        CameraError::Invalid(format!("camera '{}' has a degenerate transform", c.name))
    })?;
    RenderCamera::from_frame(c.position(), forward, c.up(), projection)
}

/// A perspective camera in front of the scene (looking down −Z, a little from above and the
/// right) at the distance where the bounding sphere just fits the narrower field of view.
/// Returns the camera and the distance to the scene's centre.
fn framing(bounds: &Bounds, fov_y: f32, aspect: f32) -> Result<(RenderCamera, f32), CameraError> {
    if bounds.is_empty() {
        return Err(CameraError::Invalid("cannot frame an empty scene".into()));
    }
    let center = bounds.center();
    let radius = (bounds.diagonal() * 0.5).max(1e-6);
    let half_y = fov_y * 0.5;
    let half_x = (half_y.tan() * aspect).atan();
    let distance = radius / half_y.min(half_x).sin();
    let dir = Vec3::new(0.35, 0.3, 1.0).normalize();
    let cam = RenderCamera::look_at(
        center + dir * distance,
        center,
        Vec3::Y,
        CameraProjection::Perspective {
            tan_half_fov: half_y.tan(),
        },
    )?;
    Ok((cam, distance))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> RenderCamera {
        RenderCamera::look_at(
            Vec3::ZERO,
            Vec3::NEG_Z,
            Vec3::Y,
            CameraProjection::Perspective { tan_half_fov: 1.0 },
        )
        .unwrap()
    }

    #[test]
    fn centre_pixel_looks_forward_and_top_left_is_up_left() {
        let c = cam();
        let r = c.ray(1.0, 1.0, 2, 2);
        assert!((r.dir - Vec3::NEG_Z).length() < 1e-6);
        let tl = c.ray(0.0, 0.0, 2, 2).dir;
        assert!(tl.x < 0.0 && tl.y > 0.0);
        // 90° vertical fov: the top edge is 45° up.
        let top = c.ray(1.0, 0.0, 2, 2).dir;
        assert!((top.y - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6);
    }

    #[test]
    fn eight_lanes_at_once_are_the_single_rays_to_the_bit() {
        let ortho = RenderCamera {
            projection: CameraProjection::Orthographic { half_height: 2.5 },
            ..cam()
        };
        for c in [cam(), ortho] {
            let raster = c.raster(1917, 1079);
            let px: [f32; 8] = std::array::from_fn(|i| 1800.5 + i as f32 * 13.25);
            let py: [f32; 8] = std::array::from_fn(|i| 0.5 + i as f32 * 101.75);
            let rays = raster.rays8(&px, &py);
            for i in 0..8 {
                assert_eq!(rays.ray(i), raster.ray(px[i], py[i]), "lane {i}");
                assert_eq!(rays.ray(i), c.ray(px[i], py[i], 1917, 1079), "lane {i}");
            }
        }
    }

    #[test]
    fn framing_fits_the_bounds() {
        let mut b = Bounds::empty();
        b.grow(Vec3::splat(-1.0));
        b.grow(Vec3::splat(1.0));
        let c = RenderCamera::resolve(&[], &b, 16.0 / 9.0, &CameraOverrides::default()).unwrap();
        let d = (c.eye - Vec3::ZERO).length();
        let r = 3f32.sqrt();
        assert!((d - r / (DEFAULT_FOV_DEGREES.to_radians() * 0.5).sin()).abs() < 1e-4);
        assert!((c.forward + c.eye.normalize()).length() < 1e-5);
    }

    #[test]
    fn overrides_and_errors() {
        let b = Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        let ov = CameraOverrides {
            look_from: Some(Vec3::new(0.0, 0.0, 5.0)),
            look_at: Some(Vec3::ZERO),
            fov_degrees: Some(60.0),
            ..Default::default()
        };
        let c = RenderCamera::resolve(&[], &b, 1.0, &ov).unwrap();
        assert_eq!(c.eye, Vec3::new(0.0, 0.0, 5.0));
        assert!((c.fov_degrees() - 60.0).abs() < 1e-4);
        let same = CameraOverrides {
            look_from: Some(Vec3::ZERO),
            look_at: Some(Vec3::ZERO),
            ..Default::default()
        };
        assert!(RenderCamera::resolve(&[], &b, 1.0, &same).is_err());
        let missing = CameraOverrides {
            select: Some("x".into()),
            ..Default::default()
        };
        assert!(matches!(
            RenderCamera::resolve(&[], &b, 1.0, &missing),
            Err(CameraError::NoSuchCamera { .. })
        ));
    }

    /// `--look-from`/`--look-at` keep the world's +Y up: the image is not rolled (its
    /// horizontal axis stays level). The framing camera looks down from above, and keeping
    /// its own (tilted) up for another view once rolled the image (found by the independent
    /// AOV check, tests/independent/material_aovs.py).
    #[test]
    fn a_new_view_direction_keeps_the_world_up() {
        let b = Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        };
        for (from, at) in [
            (Vec3::new(3.0, 2.0, 5.0), Vec3::ZERO),
            (Vec3::new(-4.0, 1.0, 0.5), Vec3::new(0.2, 0.3, 0.1)),
        ] {
            let ov = CameraOverrides {
                look_from: Some(from),
                look_at: Some(at),
                ..Default::default()
            };
            let c = RenderCamera::resolve(&[], &b, 1.0, &ov).unwrap();
            assert!(c.right.y.abs() < 1e-6, "rolled: right {}", c.right);
            assert!(c.up.y > 0.0);
        }
        // Straight down: +Y is parallel to the view, the framing camera's up is used.
        let down = CameraOverrides {
            look_from: Some(Vec3::new(0.5, 9.0, 0.5)),
            look_at: Some(Vec3::new(0.5, 0.0, 0.5)),
            ..Default::default()
        };
        assert!(RenderCamera::resolve(&[], &b, 1.0, &down).is_ok());
    }
}

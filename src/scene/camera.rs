//! Cameras as scene files define them.

use glam::{Mat4, Vec3};

/// The projection of a scene camera.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Projection {
    /// Pinhole camera; `yfov` is the vertical field of view in radians.
    Perspective {
        yfov: f32,
        /// Width / height, when the file fixes it.
        aspect_ratio: Option<f32>,
    },
    /// Parallel projection; `xmag`/`ymag` are half the view's width and height.
    Orthographic { xmag: f32, ymag: f32 },
}

/// A camera from a scene file. Looks down its local −Z with +Y up (glTF convention).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Name in the file (may be empty).
    pub name: String,
    /// Projection parameters.
    pub projection: Projection,
    /// Camera-to-world transform of the node holding the camera (scale removed by the user of it).
    pub world_from_camera: Mat4,
}

impl Camera {
    /// Eye position in world space.
    pub fn position(&self) -> Vec3 {
        self.world_from_camera.transform_point3(Vec3::ZERO)
    }

    /// Unit viewing direction in world space.
    pub fn forward(&self) -> Vec3 {
        self.world_from_camera
            .transform_vector3(Vec3::NEG_Z)
            .normalize_or_zero()
    }

    /// Unit up direction in world space.
    pub fn up(&self) -> Vec3 {
        self.world_from_camera
            .transform_vector3(Vec3::Y)
            .normalize_or_zero()
    }
}

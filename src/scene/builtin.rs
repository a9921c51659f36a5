//! The built-in default scene, compiled into the binary so that `raytree render` works with no
//! files at all: a scene in the manner of Whitted's 1980 image (a mirror sphere and a glass
//! sphere over a red and yellow checkered floor), from `scenes/whitted/`.

use std::path::Path;

use glam::{Mat4, Vec3};

use super::{obj, validate, Camera, Light, LightKind, LoadError, Projection, Scene};

const OBJ: &[u8] = include_bytes!("../../scenes/whitted/whitted.obj");
const MTL: &[u8] = include_bytes!("../../scenes/whitted/whitted.mtl");

/// The name the built-in scene goes by in messages and `info`.
pub const NAME: &str = "<built-in>/whitted.obj";

/// Loads the built-in scene.
pub fn default_scene() -> Result<Scene, LoadError> {
    let path = Path::new(NAME);
    let mut scene = obj::load_with(path, OBJ, |name| {
        if name == Path::new("whitted.mtl") {
            Ok(MTL.to_vec())
        } else {
            Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "not part of the built-in scene",
            ))
        }
    })?;
    validate::clean(&mut scene, path)?;
    // OBJ has no cameras; this one frames the spheres the way Whitted's image does.
    let eye = Vec3::new(0.6, 2.3, 7.8);
    let target = Vec3::new(-0.1, 1.0, -0.3);
    scene.cameras.push(Camera {
        name: "whitted".into(),
        projection: Projection::Perspective {
            yfov: 34f32.to_radians(),
            aspect_ratio: None,
        },
        world_from_camera: Mat4::look_at_rh(eye, target, Vec3::Y).inverse(),
    });
    // Whitted's image: two lights and a blue sky.
    for (name, position, intensity) in [
        ("key", Vec3::new(-5.0, 9.0, 7.0), 1.0),
        ("fill", Vec3::new(6.0, 7.0, 3.0), 0.6),
    ] {
        scene.lights.push(Light {
            name: name.into(),
            kind: LightKind::Point { position },
            color: Vec3::ONE,
            intensity,
            range: None,
        });
    }
    scene.settings.background = Some(Vec3::new(0.18, 0.38, 0.78));
    scene.settings.attenuation = Some([1.0, 0.0, 0.004]);
    Ok(scene)
}

#[cfg(test)]
mod tests {
    #[test]
    fn loads_with_its_materials() {
        let s = super::default_scene().unwrap();
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        let names: Vec<_> = s.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["red", "yellow", "mirror", "glass"]);
        // One object per `o`: the checkered floor (two materials) and the two spheres.
        let objects: Vec<_> = s
            .meshes
            .iter()
            .map(|m| (m.name.as_str(), m.primitives.len()))
            .collect();
        assert_eq!(
            objects,
            [("floor", 2), ("mirror_sphere", 1), ("glass_sphere", 1)]
        );
    }
}

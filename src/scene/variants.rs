//! Material variants (glTF `KHR_materials_variants`): named sets of materials a file offers
//! for its primitives (a shoe in three colours, a chair in two fabrics). The file's default
//! materials render unless a variant is selected ([`Scene::select_variant`]).

use super::Scene;

/// The variants of a scene and what each changes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Variants {
    /// Variant names, in file order (a variant is named by its index where the name is empty).
    pub names: Vec<String>,
    /// Per mapping: the instance, the primitive of its mesh, the variant and the material it
    /// selects (an index into [`Scene::materials`]).
    pub mappings: Vec<Mapping>,
}

/// One primitive's material under one variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mapping {
    pub instance: usize,
    pub primitive: usize,
    pub variant: usize,
    pub material: usize,
}

/// Why a variant cannot be selected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VariantError {
    #[error("the scene has no material variants")]
    NoVariants,
    #[error("no such variant (the scene has {count}: {names})")]
    Unknown { count: usize, names: String },
}

impl Variants {
    /// The index of the variant `choice` names: by name, else by index.
    pub fn find(&self, choice: &str) -> Result<usize, VariantError> {
        if self.names.is_empty() {
            return Err(VariantError::NoVariants);
        }
        if let Some(i) = self.names.iter().position(|n| n == choice) {
            return Ok(i);
        }
        match choice.parse::<usize>() {
            Ok(i) if i < self.names.len() => Ok(i),
            _ => Err(VariantError::Unknown {
                count: self.names.len(),
                names: self
                    .names
                    .iter()
                    .take(10)
                    .map(String::as_str)
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }
}

impl Scene {
    /// Shows the variant `choice` (a name or an index): each primitive it maps takes the
    /// material it names; primitives it does not map keep their default material.
    pub fn select_variant(&mut self, choice: &str) -> Result<(), VariantError> {
        let variant = self.variants.find(choice)?;
        for m in &self.variants.mappings {
            if m.variant != variant {
                continue;
            }
            let Some(inst) = self.instances.get_mut(m.instance) else {
                continue;
            };
            let Some(mesh) = self.meshes.get(inst.mesh) else {
                continue;
            };
            let mut materials: Vec<Option<usize>> = match &inst.materials {
                Some(list) => list.to_vec(),
                None => mesh.primitives.iter().map(|p| p.material).collect(),
            };
            if let Some(slot) = materials.get_mut(m.primitive) {
                *slot = Some(m.material);
            }
            inst.materials = Some(materials.into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Instance, Mesh, Primitive};

    #[test]
    fn a_variant_changes_only_the_primitives_it_maps() {
        let mut scene = Scene {
            meshes: vec![Mesh {
                name: "m".into(),
                primitives: vec![
                    Primitive {
                        material: Some(0),
                        ..Primitive::default()
                    },
                    Primitive {
                        material: Some(1),
                        ..Primitive::default()
                    },
                ],
            }],
            instances: vec![Instance::new(0, glam::Mat4::IDENTITY, "i".into())],
            ..Scene::default()
        };
        scene.variants = Variants {
            names: vec!["red".into(), "blue".into()],
            mappings: vec![
                Mapping {
                    instance: 0,
                    primitive: 1,
                    variant: 1,
                    material: 5,
                },
                Mapping {
                    instance: 0,
                    primitive: 0,
                    variant: 0,
                    material: 7,
                },
            ],
        };
        scene.select_variant("blue").unwrap();
        let m = scene.instances[0].materials.clone().unwrap();
        assert_eq!(&m[..], &[Some(0), Some(5)]);
        assert_eq!(scene.variants.find("0"), Ok(0));
        assert!(matches!(
            scene.select_variant("green"),
            Err(VariantError::Unknown { count: 2, .. })
        ));
        assert_eq!(
            Scene::default().select_variant("x"),
            Err(VariantError::NoVariants)
        );
    }
}

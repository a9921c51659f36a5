//! The bounds an animation sweeps through: what a camera fitted to an animated scene must
//! hold in view for every frame, so that the default framing keeps still and keeps the motion
//! in the picture (BoxAnimated's inner box rises three times the height of the box it starts
//! in: framed to the rest pose, it leaves the picture).

use glam::{Mat4, Vec3};

use super::{Bounds, Instance, Mesh, Scene};

/// At most this many times of a clip are sampled: each costs one pass over the moving
/// instances' points.
const MAX_SAMPLES: usize = 256;

/// At most this many point transforms in all. Beyond it (a big animated mesh sampled at many
/// times), each moving placement is stood for by the 8 corners of its mesh's bounds, which
/// frames a turning mesh a little wider; and if even those exceed it (a hostile number of
/// moving placements), fewer times are sampled.
const MAX_POINT_TRANSFORMS: usize = 1 << 24;

/// Times a deformed mesh is posed at for its swept bounds.
const DEFORMED_SAMPLES: usize = 33;

/// Times between two keyframes sampled besides the keyframes themselves: spherical and cubic
/// interpolation can carry a vertex beyond where either key puts it. A sample short of a
/// turning box's widest extent misses by r (1 − cos(θ / 2)) for the angle θ between samples:
/// for BoxAnimated's half turn between two keys, 8 steps miss < 2 % of its radius.
const BETWEEN_KEYS: usize = 7;

impl Scene {
    /// The bounds of the scene at rest and at sampled times of the animations `clips` played
    /// together (see [`sample_times`]: every keyframe time while there are at most
    /// [`MAX_SAMPLES`], and up to [`BETWEEN_KEYS`] times between each pair). The instances the
    /// clips do not move count once; the moving ones vertex by vertex at each time, or, where
    /// that would take more than [`MAX_POINT_TRANSFORMS`], by their meshes' bounds' corners.
    pub fn swept_bounds(&self, clips: &[usize]) -> Bounds {
        let mut bounds = self.bounds();
        if !clips.is_empty() && !self.deformations.is_empty() {
            // Deformed meshes: their posed vertices at each sampled time (fewer times than
            // for rigid motion: each is a posing of the mesh).
            for t in sample_times(self, clips, DEFORMED_SAMPLES) {
                let (world, _) = self.visit_transforms(clips, t);
                let node_world = self.node_worlds(&world);
                for d in &self.deformations {
                    let placed = self.instances.get(d.instance).and_then(|i| {
                        let p = i.placement.as_ref()?;
                        Some(*world.get(p.visit)? * p.local)
                    });
                    let transform = placed.unwrap_or_else(|| {
                        self.instances
                            .get(d.instance)
                            .map_or(Mat4::IDENTITY, |i| i.transform)
                    });
                    for q in self.deformed_positions(d, &node_world, clips, t) {
                        bounds.grow(transform.transform_point3(q));
                    }
                }
            }
        }
        let moving: Vec<&Instance> = self
            .instances
            .iter()
            .zip(self.moving_instances_of(clips))
            .filter_map(|(inst, m)| m.then_some(inst))
            .collect();
        if moving.is_empty() {
            return bounds;
        }
        let vertices = |inst: &Instance| {
            self.meshes.get(inst.mesh).map_or(0, |m| {
                m.primitives
                    .iter()
                    .map(|p| p.positions.len())
                    .sum::<usize>()
            })
        };
        let per_sample: usize = moving.iter().map(|i| vertices(i)).sum();
        let mut times = sample_times(self, clips, MAX_SAMPLES);
        let exact = per_sample.saturating_mul(times.len()) <= MAX_POINT_TRANSFORMS;
        // Corners: one set per moving mesh (not per placement), computed once.
        let mut corners: Vec<Option<[Vec3; 8]>> = Vec::new();
        if !exact {
            corners = vec![None; self.meshes.len()];
            for inst in &moving {
                if let (Some(slot), Some(mesh)) =
                    (corners.get_mut(inst.mesh), self.meshes.get(inst.mesh))
                {
                    if slot.is_none() {
                        *slot = mesh_corners(mesh);
                    }
                }
            }
            let per_sample = moving.len().saturating_mul(8);
            if per_sample.saturating_mul(times.len()) > MAX_POINT_TRANSFORMS {
                times = sample_times(self, clips, MAX_POINT_TRANSFORMS / per_sample.max(1));
            }
        }
        for t in times {
            let (world, _) = self.visit_transforms(clips, t);
            for inst in &moving {
                let (Some(p), Some(mesh)) = (&inst.placement, self.meshes.get(inst.mesh)) else {
                    continue;
                };
                let Some(w) = world.get(p.visit) else {
                    continue;
                };
                let transform = *w * p.local;
                if exact {
                    for q in mesh.primitives.iter().flat_map(|prim| &prim.positions) {
                        bounds.grow(transform.transform_point3(*q));
                    }
                } else if let Some(Some(c)) = corners.get(inst.mesh) {
                    for q in c {
                        bounds.grow(transform.transform_point3(*q));
                    }
                }
            }
        }
        bounds
    }
}

/// The 8 corners of the bounds of a mesh's vertices; `None` for a mesh without any.
fn mesh_corners(mesh: &Mesh) -> Option<[Vec3; 8]> {
    let mut b = Bounds::empty();
    for &p in mesh.primitives.iter().flat_map(|prim| &prim.positions) {
        b.grow(p);
    }
    (!b.is_empty()).then(|| b.corners())
}

/// The times [`Scene::swept_bounds`] poses the scene at, ascending, at most `max` (at least
/// 2): every distinct keyframe time of `clips` (where linear and step motion reach their
/// extremes) and up to [`BETWEEN_KEYS`] evenly spaced times between each pair, as many as
/// `max` leaves room for; with more keys than `max`, `max` of them spread evenly by index,
/// the first and last among them.
fn sample_times(scene: &Scene, clips: &[usize], max: usize) -> Vec<f32> {
    let mut keys: Vec<f32> = clips
        .iter()
        .filter_map(|&i| scene.animations.get(i))
        .flat_map(|a| {
            a.channels
                .iter()
                .flat_map(|c| c.times.iter().copied())
                .chain(a.weights.iter().flat_map(|c| c.times().iter().copied()))
        })
        .filter(|t| t.is_finite())
        .collect();
    keys.sort_by(f32::total_cmp);
    keys.dedup();
    let (n, max) = (keys.len(), max.max(2));
    if n <= 1 {
        return keys;
    }
    if n >= max {
        return (0..max).map(|i| keys[i * (n - 1) / (max - 1)]).collect();
    }
    let between = BETWEEN_KEYS.min((max - n) / (n - 1));
    let mut times = Vec::with_capacity(n + (n - 1) * between);
    for pair in keys.windows(2) {
        for k in 0..=between {
            times.push(pair[0] + (pair[1] - pair[0]) * k as f32 / (between + 1) as f32);
        }
    }
    times.push(keys[n - 1]);
    times
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::animation::{Animation, Channel, Interpolation, Local, Property, Trs};
    use crate::scene::{Instance, Mesh, NodeVisit, Placement, Primitive};
    use glam::{Mat4, Vec4};

    /// A unit triangle at a root node that a LINEAR translation carries from x = 0 to x = 10
    /// and back, and a static one at y = -5.
    fn rising_scene() -> Scene {
        let tri = Primitive {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            triangles: vec![[0, 1, 2]].into(),
            ..Primitive::default()
        };
        let mut scene = Scene::default();
        scene.meshes.push(Mesh {
            primitives: vec![tri],
            ..Mesh::default()
        });
        let rest = Local::Trs(Trs {
            translation: Vec3::ZERO,
            rotation: glam::Quat::IDENTITY,
            scale: Vec3::ONE,
        });
        scene.nodes = vec![rest, rest];
        scene.visits = vec![
            NodeVisit {
                node: 0,
                parent: None,
            },
            NodeVisit {
                node: 1,
                parent: None,
            },
        ];
        let mut moving = Instance::new(0, Mat4::IDENTITY, "moving".into());
        moving.placement = Some(Placement {
            visit: 0,
            local: Mat4::IDENTITY,
        });
        let mut still = Instance::new(0, Mat4::from_translation(-5.0 * Vec3::Y), "still".into());
        still.placement = Some(Placement {
            visit: 1,
            local: Mat4::from_translation(-5.0 * Vec3::Y),
        });
        scene.instances = vec![moving, still];
        scene.animations.push(Animation {
            weights: Vec::new(),
            name: "slide".into(),
            channels: vec![Channel {
                node: 0,
                property: Property::Translation,
                interpolation: Interpolation::Linear,
                times: vec![1.0, 2.0, 3.0],
                values: vec![Vec4::ZERO, Vec4::new(10.0, 0.0, 0.0, 0.0), Vec4::ZERO],
            }],
        });
        scene
    }

    #[test]
    fn the_sweep_holds_every_pose_and_the_rest() {
        let scene = rising_scene();
        let rest = scene.bounds();
        assert_eq!(rest.max.x, 1.0);
        let swept = scene.swept_bounds(&[0]);
        assert_eq!(swept.min, Vec3::new(0.0, -5.0, 0.0));
        assert_eq!(swept.max, Vec3::new(11.0, 1.0, 0.0));
        // Rest bounds without a clip, or with one that moves nothing.
        assert_eq!(scene.swept_bounds(&[]), rest);
        assert_eq!(scene.swept_bounds(&[7]), rest);
    }

    #[test]
    fn a_mesh_too_big_to_sweep_vertex_by_vertex_sweeps_its_corners() {
        // The moving triangle turned a quarter about +Z: its vertices never rise above y = 1,
        // the corner (1, 1, 0) of its bounds reaches y = √2 at 45°. Repeated vertices push
        // it over the budget at its 9 samples, where the corners stand for it.
        let mut scene = rising_scene();
        let half = std::f32::consts::FRAC_1_SQRT_2;
        scene.animations[0].channels[0] = Channel {
            node: 0,
            property: Property::Rotation,
            interpolation: Interpolation::Linear,
            times: vec![0.0, 1.0],
            values: vec![Vec4::W, Vec4::new(0.0, 0.0, half, half)],
        };
        let exact = scene.swept_bounds(&[0]);
        assert!((exact.max.y - 1.0).abs() < 1e-5, "{exact:?}");
        let prim = &mut scene.meshes[0].primitives[0];
        prim.positions = [Vec3::ZERO, Vec3::X, Vec3::Y]
            .into_iter()
            .cycle()
            .take(MAX_POINT_TRANSFORMS / 8)
            .collect();
        let cornered = scene.swept_bounds(&[0]);
        assert!((cornered.max.y - 2f32.sqrt()).abs() < 1e-5, "{cornered:?}");
        assert!(mesh_corners(&Mesh::default()).is_none());
    }

    #[test]
    fn times_are_the_keys_and_as_many_between_them_as_fit() {
        let mut scene = rising_scene();
        assert_eq!(
            sample_times(&scene, &[0], MAX_SAMPLES),
            [
                1.0, 1.125, 1.25, 1.375, 1.5, 1.625, 1.75, 1.875, 2.0, 2.125, 2.25, 2.375, 2.5,
                2.625, 2.75, 2.875, 3.0
            ]
        );
        // Fewer between the keys when the budget is small; the keys always, while they fit.
        assert_eq!(sample_times(&scene, &[0], 5), [1.0, 1.5, 2.0, 2.5, 3.0]);
        assert_eq!(sample_times(&scene, &[0], 4), [1.0, 2.0, 3.0]);
        assert_eq!(sample_times(&scene, &[0], 0), [1.0, 3.0]);
        // Many keys: spread by index, the first and last kept.
        let c = &mut scene.animations[0].channels[0];
        c.times = (0..1000).map(|i| i as f32).collect();
        c.values = vec![Vec4::ZERO; 1000];
        let times = sample_times(&scene, &[0], MAX_SAMPLES);
        assert_eq!(times.len(), MAX_SAMPLES);
        assert_eq!((times[0], times[MAX_SAMPLES - 1]), (0.0, 999.0));
        assert!(times.windows(2).all(|w| w[0] < w[1]));
    }
}

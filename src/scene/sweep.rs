//! The bounds an animation sweeps through: what a camera fitted to an animated scene must
//! hold in view for every frame, so that the default framing keeps still and keeps the motion
//! in the picture (BoxAnimated's inner box rises three times the height of the box it starts
//! in: framed to the rest pose, it leaves the picture).

use glam::Vec3;

use super::{Bounds, Instance, Scene};

/// At most this many times of a clip are sampled (evenly over its keyframes' span beyond it):
/// each costs one pass over the moving instances' vertices.
const MAX_SAMPLES: usize = 256;

/// At most this many vertex transforms in all: beyond it (a big animated mesh sampled at many
/// times), each moving primitive is stood for by the 8 corners of its own bounds, which frames
/// a turning mesh a little wider but costs 8 transforms per sample, not one per vertex.
const MAX_VERTEX_TRANSFORMS: usize = 1 << 24;

/// Times between two keyframes sampled besides the keyframes themselves: spherical and cubic
/// interpolation can carry a vertex beyond where either key puts it. A sample short of a
/// turning box's widest extent misses by r (1 − cos(θ / 2)) for the angle θ between samples:
/// for BoxAnimated's half turn between two keys, 8 steps miss < 2 % of its radius.
const BETWEEN_KEYS: usize = 7;

impl Scene {
    /// The bounds of the scene at rest and at every sampled time of the animations `clips`
    /// played together: the keyframe times and [`BETWEEN_KEYS`] times between each pair (at
    /// most [`MAX_SAMPLES`], else evenly spaced over the keys' span). The instances the clips
    /// do not move count once; the moving ones vertex by vertex at each time, or, where that
    /// would take more than [`MAX_VERTEX_TRANSFORMS`], by their primitives' bounds' corners.
    pub fn swept_bounds(&self, clips: &[usize]) -> Bounds {
        let mut bounds = self.bounds();
        let moving: Vec<&Instance> = self
            .instances
            .iter()
            .zip(self.moving_instances_of(clips))
            .filter_map(|(inst, m)| m.then_some(inst))
            .collect();
        if moving.is_empty() {
            return bounds;
        }
        let times = sample_times(self, clips);
        // Each moving placement's points in its mesh's space: every vertex, or within budget
        // only its primitives' corners.
        let primitives = |inst: &Instance| {
            self.meshes
                .get(inst.mesh)
                .map_or(&[][..], |m| &m.primitives[..])
        };
        let vertices: usize = moving
            .iter()
            .flat_map(|i| primitives(i))
            .map(|p| p.positions.len())
            .sum();
        let corners_only = vertices.saturating_mul(times.len()) > MAX_VERTEX_TRANSFORMS;
        let points: Vec<Vec<Vec3>> = moving
            .iter()
            .map(|inst| {
                primitives(inst)
                    .iter()
                    .flat_map(|prim| {
                        if corners_only {
                            corners(&prim.positions)
                        } else {
                            prim.positions.clone()
                        }
                    })
                    .collect()
            })
            .collect();
        for t in times {
            let (world, _) = self.visit_transforms(clips, t);
            for (inst, points) in moving.iter().zip(&points) {
                let Some(p) = &inst.placement else {
                    continue;
                };
                let Some(w) = world.get(p.visit) else {
                    continue;
                };
                let transform = *w * p.local;
                for q in points {
                    bounds.grow(transform.transform_point3(*q));
                }
            }
        }
        bounds
    }
}

/// The 8 corners of the bounds of `positions` (none for none).
fn corners(positions: &[Vec3]) -> Vec<Vec3> {
    let mut b = Bounds::empty();
    for &p in positions {
        b.grow(p);
    }
    if b.is_empty() {
        return Vec::new();
    }
    (0..8)
        .map(|k| {
            Vec3::new(
                if k & 1 == 0 { b.min.x } else { b.max.x },
                if k & 2 == 0 { b.min.y } else { b.max.y },
                if k & 4 == 0 { b.min.z } else { b.max.z },
            )
        })
        .collect()
}

/// The times [`Scene::swept_bounds`] poses the scene at, ascending.
fn sample_times(scene: &Scene, clips: &[usize]) -> Vec<f32> {
    let mut keys: Vec<f32> = clips
        .iter()
        .filter_map(|&i| scene.animations.get(i))
        .flat_map(|a| a.channels.iter().flat_map(|c| c.times.iter().copied()))
        .filter(|t| t.is_finite())
        .collect();
    keys.sort_by(f32::total_cmp);
    keys.dedup();
    let (Some(&first), Some(&last)) = (keys.first(), keys.last()) else {
        return Vec::new();
    };
    let per_interval = BETWEEN_KEYS + 1;
    if (keys.len() - 1) * per_interval + 1 > MAX_SAMPLES {
        let step = (last - first) / (MAX_SAMPLES - 1) as f32;
        return (0..MAX_SAMPLES).map(|i| first + step * i as f32).collect();
    }
    let mut times = Vec::with_capacity((keys.len() - 1) * per_interval + 1);
    for pair in keys.windows(2) {
        for k in 0..per_interval {
            times.push(pair[0] + (pair[1] - pair[0]) * k as f32 / per_interval as f32);
        }
    }
    times.push(last);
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
            triangles: vec![[0, 1, 2]],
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
        // The moving triangle with enough vertices (repeated) to exceed the budget at 17
        // samples: its corners give the same bounds here, as the triangle only slides.
        let mut scene = rising_scene();
        let prim = &mut scene.meshes[0].primitives[0];
        prim.positions = [Vec3::ZERO, Vec3::X, Vec3::Y]
            .into_iter()
            .cycle()
            .take(MAX_VERTEX_TRANSFORMS / 16)
            .collect();
        let swept = scene.swept_bounds(&[0]);
        assert_eq!(swept.min, Vec3::new(0.0, -5.0, 0.0));
        assert_eq!(swept.max, Vec3::new(11.0, 1.0, 0.0));
        assert_eq!(corners(&[]).len(), 0);
        assert_eq!(corners(&[Vec3::ONE, -Vec3::ONE]).len(), 8);
    }

    #[test]
    fn times_are_the_keys_and_between_them_capped_evenly() {
        let mut scene = rising_scene();
        assert_eq!(
            sample_times(&scene, &[0]),
            [
                1.0, 1.125, 1.25, 1.375, 1.5, 1.625, 1.75, 1.875, 2.0, 2.125, 2.25, 2.375, 2.5,
                2.625, 2.75, 2.875, 3.0
            ]
        );
        let c = &mut scene.animations[0].channels[0];
        c.times = (0..1000).map(|i| i as f32).collect();
        c.values = vec![Vec4::ZERO; 1000];
        let times = sample_times(&scene, &[0]);
        assert_eq!(times.len(), MAX_SAMPLES);
        assert_eq!((times[0], times[MAX_SAMPLES - 1]), (0.0, 999.0));
    }
}

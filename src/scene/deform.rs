//! Skins and morph targets (glTF 2.0 §3.7.2.2 "Morph Targets" and §3.7.3 "Skins"): meshes whose
//! vertices move, posed at a time of an animation.
//!
//! A deformed placement has two meshes: its rest mesh (the file's vertices, never placed) and
//! its posed mesh (what its instance shows), both cleaned and given tangents alike at load.
//! Posing recomputes the posed mesh from the rest one, morph before skin as the specification
//! orders:
//!
//! - morph: p = p₀ + Σₖ wₖ Δpₖ (likewise normals and tangents' xyz), with the weights of the
//!   node (`node.weights`, else `mesh.weights`, else 0) as the posed animation's weight
//!   channels have them;
//! - skin: p' = Σⱼ wⱼ Jⱼ p with the joint matrices Jⱼ = world(joint ⱼ) · inverseBindMatrix ⱼ,
//!   computed once a pose; normals by the inverse transpose of the blended matrix, tangents by
//!   the matrix, both renormalised. A skinned mesh is placed by its joints, not its node: its
//!   instance's transform is the identity and the posed vertices are in world space.
//!
//! Vertices are posed in parallel. A posed vertex that comes out non-finite or a normal that
//! comes out zero keeps its rest value, so a degenerate pose (a joint scaled to 0) renders.

#[cfg(test)]
use glam::Vec4;
use glam::{Mat3, Mat4, Vec3};
use rayon::prelude::*;

use super::{Mesh, Primitive, Scene};

/// One vertex's joint influences: up to 4 per `JOINTS_n`/`WEIGHTS_n` set.
pub type Influences = Vec<(u16, f32)>;

/// A skin: the joints (glTF node indices) and their inverse bind matrices.
#[derive(Debug, Clone, PartialEq)]
pub struct Skin {
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<Mat4>,
}

/// A morph target's displacements of one primitive (empty: the attribute does not move).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MorphTarget {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub tangents: Vec<Vec3>,
}

/// What moves the vertices of one primitive.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PrimitiveDeformation {
    /// Per file vertex: its influences (normalised to sum 1); empty without a skin.
    pub influences: Vec<Influences>,
    /// The primitive's morph targets, each with one displacement per file vertex.
    pub targets: Vec<MorphTarget>,
}

/// A placement whose mesh deforms.
#[derive(Debug, Clone, PartialEq)]
pub struct Deformation {
    /// The rest mesh (in [`super::Scene::meshes`], not placed) and the posed mesh its
    /// instance shows.
    pub rest_mesh: usize,
    pub posed_mesh: usize,
    /// The instance that shows the posed mesh.
    pub instance: usize,
    /// The node the mesh hangs from (glTF index): whose weights morph it, whose world
    /// transform places a mesh without a skin (the instance's own placement does that).
    pub node: usize,
    /// Per primitive of the rest mesh (shared by the placements of one glTF mesh).
    pub primitives: std::sync::Arc<[PrimitiveDeformation]>,
    /// The morph weights at rest (the node's, else the mesh's, else zeros).
    pub weights: Vec<f32>,
    pub skin: Option<Skin>,
}

impl Deformation {
    /// Poses `posed` from `rest`: morphed by `weights`, skinned by `joint_matrices` (one per
    /// joint of the skin, empty without one).
    pub fn pose(&self, rest: &Mesh, posed: &mut Mesh, weights: &[f32], joint_matrices: &[Mat4]) {
        for ((r, p), d) in rest
            .primitives
            .iter()
            .zip(posed.primitives.iter_mut())
            .zip(self.primitives.iter())
        {
            pose_primitive(r, p, d, weights, joint_matrices);
        }
    }
}

/// One primitive: `posed`'s positions, normals and tangents from `rest`'s. Vertices that
/// tangent generation appended (copies of file vertices, [`Primitive::copied_from`]) move with
/// the vertex they copy.
fn pose_primitive(
    rest: &Primitive,
    posed: &mut Primitive,
    d: &PrimitiveDeformation,
    weights: &[f32],
    joints: &[Mat4],
) {
    let n = rest.positions.len();
    if posed.positions.len() != n || posed.normals.len() != rest.normals.len() {
        return;
    }
    let file_vertices = n.saturating_sub(rest.copied_from.len());
    let source = |v: usize| {
        if v < file_vertices {
            v
        } else {
            rest.copied_from
                .get(v - file_vertices)
                .map_or(v, |&c| c as usize)
        }
    };
    // Only the targets whose weight is not 0 are added.
    let active: Vec<(f32, &MorphTarget)> = d
        .targets
        .iter()
        .zip(weights.iter().copied().chain(std::iter::repeat(0.0)))
        .filter(|(_, w)| *w != 0.0 && w.is_finite())
        .map(|(t, w)| (w, t))
        .collect();
    let has_tangents = rest.tangents.len() == n && posed.tangents.len() == n;
    let skinned = !joints.is_empty() && !d.influences.is_empty();
    let vertex = |v: usize| -> (Vec3, Vec3, Option<Vec3>) {
        let s = source(v);
        let mut p = rest.positions[v];
        let mut nrm = rest.normals.get(v).copied().unwrap_or(Vec3::Y);
        let mut tan = has_tangents.then(|| rest.tangents[v].truncate());
        for &(w, t) in &active {
            if let Some(dp) = t.positions.get(s) {
                p += w * *dp;
            }
            if let Some(dn) = t.normals.get(s) {
                nrm += w * *dn;
            }
            if let (Some(tv), Some(dt)) = (tan.as_mut(), t.tangents.get(s)) {
                *tv += w * *dt;
            }
        }
        if skinned {
            if let Some(inf) = d.influences.get(s).filter(|i| !i.is_empty()) {
                let mut m = Mat4::ZERO;
                for &(j, w) in inf {
                    if let Some(jm) = joints.get(j as usize) {
                        m += *jm * w;
                    }
                }
                p = m.transform_point3(p);
                let m3 = Mat3::from_mat4(m);
                let det = m3.determinant();
                // A singular blend (a joint scaled to 0) has no normal: the rest one is kept.
                nrm = if det != 0.0 && det.is_finite() {
                    m3.inverse().transpose() * nrm
                } else {
                    Vec3::NAN
                };
                tan = tan.map(|t| m3 * t);
            }
        }
        (p, nrm, tan)
    };
    let out: Vec<(Vec3, Vec3, Option<Vec3>)> = (0..n).into_par_iter().map(vertex).collect();
    for (v, (p, nrm, tan)) in out.into_iter().enumerate() {
        posed.positions[v] = if p.is_finite() { p } else { rest.positions[v] };
        if let Some(slot) = posed.normals.get_mut(v) {
            *slot = nrm
                .try_normalize()
                .filter(|n| n.is_finite())
                .unwrap_or(rest.normals[v]);
        }
        if let (Some(t), true) = (tan, has_tangents) {
            let w = rest.tangents[v].w;
            posed.tangents[v] = t
                .try_normalize()
                .filter(|t| t.is_finite())
                .map_or(rest.tangents[v], |t| t.extend(w));
        }
    }
}

impl Scene {
    /// Poses every deformation as the animations `clips` have it at `t` seconds, `world`
    /// being the visits' world transforms at that time ([`Scene::visit_transforms`]).
    pub(crate) fn deform(&mut self, world: &[Mat4], clips: &[usize], t: f32) {
        if self.deformations.is_empty() {
            return;
        }
        let deformations = std::mem::take(&mut self.deformations);
        let node_world = self.node_worlds(world);
        for d in &deformations {
            let (weights, joints) = self.pose_inputs(d, &node_world, clips, t);
            if d.rest_mesh == d.posed_mesh || d.posed_mesh >= self.meshes.len() {
                continue;
            }
            let Some(rest) = self.meshes.get_mut(d.rest_mesh).map(std::mem::take) else {
                continue;
            };
            d.pose(&rest, &mut self.meshes[d.posed_mesh], &weights, &joints);
            self.meshes[d.rest_mesh] = rest;
        }
        self.deformations = deformations;
    }

    /// The positions deformation `d`'s posed mesh has at `t` (for swept bounds), without
    /// changing the scene; `node_world` is [`Scene::node_worlds`] of the pose.
    pub(crate) fn deformed_positions(
        &self,
        d: &Deformation,
        node_world: &[Option<Mat4>],
        clips: &[usize],
        t: f32,
    ) -> Vec<Vec3> {
        let (Some(rest), Some(posed)) =
            (self.meshes.get(d.rest_mesh), self.meshes.get(d.posed_mesh))
        else {
            return Vec::new();
        };
        let (weights, joints) = self.pose_inputs(d, node_world, clips, t);
        let mut out = posed.clone();
        d.pose(rest, &mut out, &weights, &joints);
        out.primitives
            .into_iter()
            .flat_map(|p| p.positions)
            .collect()
    }

    /// Each node's world transform (its first visit's), `None` for nodes not visited.
    pub(crate) fn node_worlds(&self, world: &[Mat4]) -> Vec<Option<Mat4>> {
        let mut node_world = vec![None; self.nodes.len()];
        for (v, w) in self.visits.iter().zip(world) {
            if let Some(slot @ None) = node_world.get_mut(v.node) {
                *slot = Some(*w);
            }
        }
        node_world
    }

    /// The morph weights and joint matrices of `d` at `t`.
    fn pose_inputs(
        &self,
        d: &Deformation,
        node_world: &[Option<Mat4>],
        clips: &[usize],
        t: f32,
    ) -> (Vec<f32>, Vec<Mat4>) {
        let mut weights = d.weights.clone();
        for animation in clips.iter().filter_map(|&i| self.animations.get(i)) {
            for channel in animation.weights.iter().filter(|c| c.node == d.node) {
                channel.sample(t, &mut weights);
            }
        }
        let joints = d.skin.as_ref().map_or_else(Vec::new, |skin| {
            skin.joints
                .iter()
                .zip(&skin.inverse_bind)
                .map(|(&j, ibm)| {
                    // A joint outside the scene's node trees: its own transform at rest.
                    let w = node_world.get(j).copied().flatten().unwrap_or_else(|| {
                        self.nodes
                            .get(j)
                            .map_or(Mat4::IDENTITY, super::animation::Local::matrix)
                    });
                    w * *ibm
                })
                .collect()
        });
        (weights, joints)
    }
}

/// Normalises one vertex's influences to sum 1 (zero weights dropped); all-zero stays empty.
pub fn normalise(influences: &mut Influences) {
    influences.retain(|&(_, w)| w > 0.0 && w.is_finite());
    let sum: f32 = influences.iter().map(|&(_, w)| w).sum();
    if sum > 0.0 {
        for (_, w) in influences.iter_mut() {
            *w /= sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t4(v: Vec3) -> Vec4 {
        v.extend(1.0)
    }

    fn triangle() -> Mesh {
        Mesh {
            name: "t".into(),
            primitives: vec![Primitive {
                positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
                normals: vec![Vec3::Z; 3],
                tangents: vec![t4(Vec3::X); 3],
                triangles: vec![[0, 1, 2]].into(),
                ..Primitive::default()
            }],
        }
    }

    /// The deformation of [`triangle`] by `influences` and `targets`.
    fn deformation(influences: Vec<Influences>, targets: Vec<MorphTarget>) -> Deformation {
        Deformation {
            rest_mesh: 0,
            posed_mesh: 1,
            instance: 0,
            node: 0,
            weights: vec![0.0; targets.len()],
            primitives: std::sync::Arc::from(vec![PrimitiveDeformation {
                influences,
                targets,
            }]),
            skin: None,
        }
    }

    #[test]
    fn a_morph_target_moves_by_its_weight() {
        let rest = triangle();
        let mut posed = rest.clone();
        let d = deformation(
            vec![],
            vec![MorphTarget {
                positions: vec![Vec3::Z, Vec3::ZERO, Vec3::ZERO],
                ..MorphTarget::default()
            }],
        );
        d.pose(&rest, &mut posed, &[0.25], &[]);
        assert_eq!(posed.primitives[0].positions[0], Vec3::new(0.0, 0.0, 0.25));
        assert_eq!(posed.primitives[0].positions[1], Vec3::X);
        d.pose(&rest, &mut posed, &[0.0], &[]);
        assert_eq!(posed.primitives[0].positions, rest.primitives[0].positions);
    }

    /// Two joints half and half: the vertex lands midway between where each puts it; a joint
    /// turned a quarter about Z turns the normal and tangent with it.
    #[test]
    fn skinning_blends_the_joint_matrices() {
        let rest = triangle();
        let mut posed = rest.clone();
        let turn = Mat4::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let lift = Mat4::from_translation(Vec3::new(0.0, 0.0, 2.0));
        let d = deformation(
            vec![vec![(0, 0.5), (1, 0.5)], vec![(0, 1.0)], vec![(1, 1.0)]],
            vec![],
        );
        d.pose(&rest, &mut posed, &[], &[turn, lift]);
        let p = &posed.primitives[0];
        assert!((p.positions[0] - Vec3::new(0.0, 0.0, 1.0)).length() < 1e-6);
        assert!((p.positions[1] - Vec3::Y).length() < 1e-6);
        assert!((p.tangents[1].truncate() - Vec3::Y).length() < 1e-6);
        assert!((p.positions[2] - Vec3::new(0.0, 1.0, 2.0)).length() < 1e-6);
        assert!((p.normals[1] - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn a_degenerate_pose_keeps_rest_normals_and_copies_follow_their_vertex() {
        let mut rest = triangle();
        // Tangent generation appended a copy of vertex 1.
        let prim = &mut rest.primitives[0];
        prim.positions.push(Vec3::X);
        prim.normals.push(Vec3::Z);
        prim.tangents.push(t4(Vec3::X));
        prim.copied_from.push(1);
        let mut posed = rest.clone();
        let d = deformation(vec![vec![(0, 1.0)], vec![(1, 1.0)], vec![(0, 1.0)]], vec![]);
        d.pose(
            &rest,
            &mut posed,
            &[],
            &[Mat4::ZERO, Mat4::from_translation(Vec3::Z)],
        );
        let p = &posed.primitives[0];
        assert_eq!(p.normals[0], Vec3::Z);
        assert_eq!(p.positions[3], Vec3::new(1.0, 0.0, 1.0));
        assert_eq!(p.positions[3], p.positions[1]);
    }

    #[test]
    fn influences_normalise_to_one() {
        let mut i = vec![(0, 2.0), (1, 0.0), (2, 2.0)];
        normalise(&mut i);
        assert_eq!(i, vec![(0, 0.5), (2, 0.5)]);
        let mut z = vec![(0, 0.0)];
        normalise(&mut z);
        assert!(z.is_empty());
    }
}

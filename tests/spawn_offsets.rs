//! Spawned rays never re-hit the surface they leave, at any scale and distance from the
//! origin, for meshes baked into world space and for Embree instances, on whatever kernels
//! `RAYTREE_EMBREE_CONFIG` selects — and the error-bound offset that guarantees it is a few
//! ULPs, not hundreds.
//!
//! Each case: triangles of random shape (slivers included) and orientation, rays aimed at
//! random points of them (many within 10⁻⁷…10⁻³ of an edge), and from every hit two rays
//! spawned by [`offset_by_error_bound`] into random directions of either side, grazing ones
//! included (up to 89.99° from the normal). A spawned ray that hits its own triangle is a
//! self-hit: acne on the side the ray came from, a wrong refraction on the other.

mod common;

use glam::{Mat4, Quat, Vec3};
use raytree::accel::embree::EmbreeScene;
use raytree::accel::{Accelerator, BuildOptions, Hit, Ray};
use raytree::render::optics::offset_by_error_bound;
use raytree::render::surface::PreparedScene;
use raytree::scene::{Instance, Mesh, Scene};

/// A small deterministic generator (xorshift32) of numbers in [0, 1).
struct Rng(u32);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 17;
        self.0 ^= self.0 << 5;
        (self.0 >> 8) as f32 / 16_777_216.0
    }

    fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.next(), self.next(), self.next()) * 2.0 - 1.0;
            if let Some(n) = v.try_normalize() {
                if v.length() <= 1.0 {
                    return n;
                }
            }
        }
    }

    /// A barycentric coordinate pair; a third of them within 10⁻⁷…10⁻³ of an edge.
    fn barycentrics(&mut self) -> (f32, f32) {
        let (mut u, mut v) = (self.next(), self.next());
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        if self.next() < 0.33 {
            let tiny = 10f32.powf(-3.0 - 4.0 * self.next());
            match (self.next() * 3.0) as u32 {
                0 => u = tiny,
                1 => v = tiny,
                _ => v = 1.0 - u - tiny,
            }
        }
        (u, v)
    }
}

/// `count` triangles of unit size, random shape and orientation, one per cell of a grid of
/// spacing 4 (so no two overlap), as one mesh; one in five a sliver whose third vertex lies
/// within `sliver` of the middle of its first edge.
fn triangles(rng: &mut Rng, count: usize, sliver: f32) -> Mesh {
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    for i in 0..count {
        let centre = Vec3::new((i % 16) as f32 * 4.0, (i / 16) as f32 * 4.0, 0.0);
        let a = rng.unit();
        // Slivers: one in five has its third vertex close to the first edge.
        let b = rng.unit();
        let c = if rng.next() < 0.2 {
            (a + b) * 0.5 + rng.unit() * sliver
        } else {
            rng.unit()
        };
        let base = positions.len() as u32;
        positions.extend([centre + a, centre + b, centre + c]);
        tris.push([base, base + 1, base + 2]);
    }
    common::mesh(positions, tris)
}

/// Self-hits among the spawned rays of `scene` (the offset scaled by `factor`), and the number
/// of spawned rays; also the largest offset in ULPs of the largest coordinate of the hit
/// triangle's vertices.
fn self_hits(
    scene: &Scene,
    rng: &mut Rng,
    factor: f32,
    rays_per_triangle: usize,
) -> (u32, u32, (f32, f32)) {
    let accel = EmbreeScene::build(common::device(), scene, BuildOptions::default()).unwrap();
    let prepared = PreparedScene::new(scene);
    let (mut bad, mut spawned, mut widths) = (0, 0, Vec::new());
    for (ii, inst) in scene.instances.iter().enumerate() {
        let prim = &scene.meshes[inst.mesh].primitives[0];
        for (ti, t) in prim.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|i| inst.transform.transform_point3(prim.positions[i as usize]));
            let normal = (b - a).cross(c - a).normalize();
            for _ in 0..rays_per_triangle {
                let (u, v) = rng.barycentrics();
                let target = a * (1.0 - u - v) + b * u + c * v;
                // From a random direction at least 10° off the plane, from a distance of
                // about the triangle's size.
                let mut from_dir = rng.unit();
                if from_dir.dot(normal).abs() < 0.17 {
                    from_dir = (from_dir + normal).normalize();
                }
                let size = (b - a).length().max((c - a).length());
                let origin = target + from_dir * size * 2.0;
                let ray = Ray {
                    origin,
                    dir: target - origin,
                    tmin: 0.0,
                    tmax: f32::INFINITY,
                };
                let Some(hit) = accel.intersect(&ray) else {
                    continue;
                };
                if (hit.instance, hit.triangle) != (ii as u32, ti as u32) {
                    continue;
                }
                let s = prepared.surface(&hit).unwrap();
                let ng = if ray.dir.dot(s.geometric_normal) < 0.0 {
                    s.geometric_normal
                } else {
                    -s.geometric_normal
                };
                // The ULP of the largest coordinate of the triangle's vertices: the scale
                // of the numbers the point is computed from.
                let ulp = {
                    let m = a.abs().max(b.abs()).max(c.abs()).max_element();
                    f32::from_bits(m.to_bits() + 1) - m
                };
                widths.push(s.offset / ulp);
                for side in [ng, -ng] {
                    // A direction on `side`'s hemisphere, grazing ones included.
                    let mut dir = rng.unit();
                    if dir.dot(side) < 0.0 {
                        dir = -dir;
                    }
                    if rng.next() < 0.3 {
                        let along = (dir - side * dir.dot(side)).normalize_or_zero();
                        let angle = (89.0 + rng.next() * 0.99f32).to_radians();
                        dir = side * angle.cos() + along * angle.sin();
                    }
                    if dir == Vec3::ZERO || dir.dot(side) <= 0.0 {
                        continue;
                    }
                    let o = offset_by_error_bound(s.position, side, s.offset * factor);
                    let spawned_ray = Ray {
                        origin: o,
                        dir,
                        tmin: 0.0,
                        tmax: f32::INFINITY,
                    };
                    spawned += 1;
                    if let Some(Hit {
                        instance, triangle, ..
                    }) = accel.intersect(&spawned_ray)
                    {
                        if (instance, triangle) == (hit.instance, hit.triangle) {
                            bad += 1;
                        }
                    }
                }
            }
        }
    }
    widths.sort_by(f32::total_cmp);
    let median = widths.get(widths.len() / 2).copied().unwrap_or(0.0);
    (
        bad,
        spawned,
        (median, widths.last().copied().unwrap_or(0.0)),
    )
}

/// The triangles placed by `transforms`: one instance (baked into world space), or several
/// (Embree instances, intersected in object space).
fn scene(mesh: Mesh, transforms: &[Mat4]) -> Scene {
    let mut s = Scene {
        meshes: vec![mesh],
        instances: transforms
            .iter()
            .map(|t| Instance::new(0, *t, String::new()))
            .collect(),
        ..Default::default()
    };
    raytree::scene::validate::clean(&mut s, std::path::Path::new("test")).unwrap();
    s
}

/// `count` triangles of size `size` (their vertices on a sphere of that radius) through points
/// within 1 of the origin: triangles much larger than the coordinates of their hit points.
fn large_triangles(rng: &mut Rng, count: usize, size: f32) -> Mesh {
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    for _ in 0..count {
        let centre = rng.unit() * rng.next();
        let base = positions.len() as u32;
        let (a, b) = (rng.unit(), rng.unit());
        let c = if rng.next() < 0.2 {
            (a + b) * 0.5 + rng.unit() * 0.01
        } else {
            rng.unit()
        };
        positions.extend([centre + a * size, centre + b * size, centre + c * size]);
        tris.push([base, base + 1, base + 2]);
    }
    common::mesh(positions, tris)
}

#[test]
fn spawned_rays_from_extreme_slivers_never_rehit_them() {
    // Third vertices 10⁻⁵ from the middle of the first edge, in every orientation: Embree's
    // cross product for the plane cancels, and the bound grows with it.
    let mut rng = Rng(0x0BAD_F00D);
    let sc = scene(triangles(&mut rng, 64, 1e-5), &[Mat4::IDENTITY]);
    let (bad, spawned, (median, widest)) = self_hits(&sc, &mut rng, 1.0, 256);
    let (quarter, ..) = self_hits(&sc, &mut Rng(7), 0.25, 256);
    eprintln!(
        "slivers: {bad} self-hits of {spawned} spawned rays (offset {median:.1} ULPs of the \
         vertices' largest coordinate, at most {widest:.0}; with 1/4 of it {quarter})"
    );
    assert!(spawned > 20_000);
    assert_eq!(bad, 0);
}

#[test]
fn spawned_rays_from_large_triangles_never_rehit_them() {
    let mut rng = Rng(0x1234_5678);
    for size in [10.0f32, 100.0, 1e4] {
        let sc = scene(large_triangles(&mut rng, 64, size), &[Mat4::IDENTITY]);
        let (bad, spawned, (median, widest)) = self_hits(&sc, &mut rng, 1.0, 64);
        let (quarter, ..) = self_hits(&sc, &mut Rng(7), 0.25, 64);
        let (sixteenth, ..) = self_hits(&sc, &mut Rng(7), 1.0 / 16.0, 64);
        eprintln!(
            "size {size:e} near the origin: {bad} self-hits of {spawned} spawned rays (offset {median:.1} ULPs of the vertices' largest coordinate, at most {widest:.0}; with 1/4 of it {quarter}, 1/16 {sixteenth})"
        );
        assert_eq!(bad, 0);
    }
}

#[test]
fn spawned_rays_never_rehit_their_triangle_at_any_scale_or_distance() {
    let mut rng = Rng(0x9E37_79B9);
    let mut report = Vec::new();
    for (s, o) in [
        (1e-4f32, 0.0f32),
        (1.0, 0.0),
        (1.0, 1e3),
        (1e2, 1e5),
        (1e4, 1e7),
        (1e-3, 1e2),
        (1e6, 0.0),
    ] {
        let mesh = triangles(&mut rng, 64, 0.01);
        let place = |k: f32| {
            Mat4::from_scale_rotation_translation(
                Vec3::splat(s),
                Quat::from_axis_angle(rng_axis(k), 0.7 * k + 0.3),
                Vec3::new(o, -0.5 * o, 0.25 * o) + Vec3::splat(k * 100.0 * s),
            )
        };
        for (kind, transforms) in [
            ("baked", vec![place(1.0)]),
            ("instanced", vec![place(1.0), place(2.0)]),
        ] {
            let sc = scene(mesh.clone(), &transforms);
            let (bad, spawned, (median, widest)) = self_hits(&sc, &mut rng, 1.0, 64);
            assert!(spawned > 5000, "{kind} s {s} o {o}: only {spawned} rays");
            // How much of the bound is needed: the self-hits with a quarter and a sixteenth
            // of it (printed, to show the margin on this machine's kernels).
            let (quarter, ..) = self_hits(&sc, &mut Rng(7), 0.25, 24);
            let (sixteenth, ..) = self_hits(&sc, &mut Rng(7), 1.0 / 16.0, 24);
            report.push(format!(
                "{kind:9} s {s:e} o {o:e}: {bad} self-hits of {spawned} spawned rays \
                 (offset {median:.1} ULPs of the vertices' largest coordinate, at most {widest:.0}; with 1/4 of it {quarter}, 1/16 {sixteenth})"
            ));
            assert_eq!(bad, 0, "{}", report.last().unwrap());
            // A few ULPs for meshes placed once, tens for instances (Embree's transform of
            // the ray into object space): measured 3–9 and 19–49.
            let most = if kind == "baked" { 12.0 } else { 64.0 };
            assert!(median <= most, "{}", report.last().unwrap());
        }
    }
    for line in &report {
        eprintln!("{line}");
    }
}

fn rng_axis(k: f32) -> Vec3 {
    Vec3::new(1.0, k, 0.5 * k).normalize()
}

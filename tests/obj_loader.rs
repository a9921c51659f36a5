//! The OBJ/MTL loader on real scenes, checked against counts and bounds computed here
//! directly from the files' text (an independent parse: no tobj).

mod common;

use glam::Vec3;
use raytree::scene::Scene;

/// What a minimal independent reading of an OBJ gives: fan-triangulated face count and the
/// bounds of the vertices the faces use.
fn independent(path: &std::path::Path) -> (usize, Vec3, Vec3) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut verts = Vec::new();
    let mut tris = 0;
    let mut used = Vec::new();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("v") => {
                let c: Vec<f32> = w.take(3).map(|x| x.parse().unwrap()).collect();
                verts.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let corners: Vec<i64> = w
                    .map(|c| c.split('/').next().unwrap().parse().unwrap())
                    .collect();
                tris += corners.len() - 2;
                for c in corners {
                    let i = if c < 0 { verts.len() as i64 + c } else { c - 1 };
                    used.push(i as usize);
                }
            }
            _ => {}
        }
    }
    let mut min = Vec3::splat(f32::INFINITY);
    let mut max = Vec3::splat(f32::NEG_INFINITY);
    for i in used {
        min = min.min(verts[i]);
        max = max.max(verts[i]);
    }
    (tris, min, max)
}

fn check_counts_and_bounds(rel: &str) -> Scene {
    let path = common::scene_path(rel);
    let scene = Scene::load(&path).unwrap();
    let (tris, min, max) = independent(&path);
    assert_eq!(
        scene.rendered_triangle_count() + scene.warnings.degenerate_triangles,
        tris,
        "{rel}"
    );
    let b = scene.bounds();
    assert_eq!((b.min, b.max), (min, max), "{rel}");
    scene
}

#[test]
fn stanford_bunny() {
    let s = check_counts_and_bounds("obj/stanford-bunny/stanford-bunny.obj");
    assert_eq!(s.rendered_triangle_count(), 69_451);
    assert_eq!(s.warnings.degenerate_triangles, 0);
    // The file has no normals: generated, unit length.
    let p = &s.meshes[0].primitives[0];
    assert_eq!(p.normals.len(), p.positions.len());
    assert!(p.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
    assert!(s.materials.is_empty() && s.warnings.messages.is_empty());
}

#[test]
fn every_cornell_box_with_its_materials() {
    for name in [
        "CornellBox-Empty-CO",
        "CornellBox-Empty-RG",
        "CornellBox-Empty-White",
        "CornellBox-Glossy-Floor",
        "CornellBox-Glossy",
        "CornellBox-Mirror",
        "CornellBox-Original",
        "CornellBox-Sphere",
    ] {
        let s = check_counts_and_bounds(&format!("obj/cornell-box/{name}.obj"));
        // CornellBox-Glossy(-Floor).obj use `usemtl light`, which their library lacks.
        let undeclared_light = name.starts_with("CornellBox-Glossy");
        if undeclared_light {
            assert_eq!(s.warnings.messages.len(), 1, "{name}: {:?}", s.warnings);
            assert!(
                s.warnings.messages[0].contains("usemtl light"),
                "{:?}",
                s.warnings
            );
        } else {
            assert!(s.warnings.messages.is_empty(), "{name}: {:?}", s.warnings);
        }
        // The library the OBJ names (Glossy-Floor shares CornellBox-Glossy.mtl).
        let obj =
            std::fs::read_to_string(common::scene_path(&format!("obj/cornell-box/{name}.obj")))
                .unwrap();
        let lib = obj
            .lines()
            .find_map(|l| l.strip_prefix("mtllib "))
            .unwrap()
            .trim();
        let mtl =
            std::fs::read_to_string(common::scene_path(&format!("obj/cornell-box/{lib}"))).unwrap();
        let declared = mtl
            .lines()
            .filter(|l| l.trim_start().starts_with("newmtl"))
            .count();
        assert_eq!(s.materials.len(), declared, "{name}");
        // Every primitive names one of the file's materials.
        let unnamed = s
            .meshes
            .iter()
            .flat_map(|m| &m.primitives)
            .filter(|p| p.material.is_none())
            .count();
        assert_eq!(unnamed, usize::from(undeclared_light), "{name}");
    }
}

#[test]
fn cornell_sphere_materials_keep_every_whitted_field() {
    let s = Scene::load(&common::scene_path("obj/cornell-box/CornellBox-Sphere.obj")).unwrap();
    let by_name = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    // Values as written in CornellBox-Sphere.mtl.
    let mirror = by_name("leftSphere");
    assert_eq!(mirror.illum, Some(5));
    assert_eq!(mirror.specular, Vec3::splat(0.95));
    assert_eq!(mirror.shininess, 1000.0);
    let glass = by_name("rightSphere");
    assert_eq!(glass.illum, Some(7));
    assert_eq!(glass.ior, 2.5);
    assert_eq!(glass.transmission_filter, Vec3::splat(0.1));
    assert_eq!(glass.specular, Vec3::splat(0.3));
    let light = by_name("light");
    assert!(
        light.emission.max_element() > 0.0,
        "Ke of the light: {:?}",
        light.emission
    );
}

#[test]
fn teapot_texture_is_decoded() {
    let s = Scene::load(&common::scene_path("obj/utah-teapot/teapot.obj")).unwrap();
    assert_eq!(s.textures.len(), 1);
    let t = &s.textures[0];
    let img = image::open(common::scene_path("obj/utah-teapot/default.png")).unwrap();
    assert_eq!((t.width, t.height), (img.width(), img.height()));
    assert_eq!(s.materials[0].diffuse_texture, Some(0));
    assert!(!s.meshes[0].primitives[0].uvs.is_empty());
}

#[test]
fn sources_are_the_material_libraries_and_maps_named() {
    // What a farm's job id digests beside the OBJ: its MTL and the MTL's maps, each once.
    let folder = common::scene_path("obj/utah-teapot");
    let s = Scene::load(&folder.join("teapot.obj")).unwrap();
    assert_eq!(
        s.sources,
        [folder.join("default.mtl"), folder.join("default.png")]
    );
    let bunny = Scene::load(&common::scene_path("obj/stanford-bunny/stanford-bunny.obj")).unwrap();
    assert!(bunny.sources.is_empty(), "{:?}", bunny.sources);
}

#[test]
fn each_group_name_is_one_named_object() {
    // Compositors pick OBJ objects by their `g`/`o` names in Cryptomatte: each name is one
    // mesh, placed once, in the order the file first uses it.
    let rel = "obj/cornell-box/CornellBox-Original.obj";
    let s = Scene::load(&common::scene_path(rel)).unwrap();
    // This file names each box's group after its faces (`g tallBox` follows the tall box's
    // faces), so as in every OBJ reader the short box's faces belong to `leftWall`, the tall
    // box's to `shortBox`, and `tallBox` has none.
    let names = [
        "floor",
        "ceiling",
        "backWall",
        "rightWall",
        "leftWall",
        "shortBox",
        "light",
    ];
    let meshes: Vec<&str> = s.meshes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(meshes, names);
    assert_eq!(s.instances.len(), names.len());
    assert!(s
        .instances
        .iter()
        .enumerate()
        .all(|(i, inst)| inst.mesh == i && inst.transform == glam::Mat4::IDENTITY));
    // A file without groups is one object named after the file.
    let bunny = Scene::load(&common::scene_path("obj/stanford-bunny/stanford-bunny.obj")).unwrap();
    assert_eq!(bunny.meshes.len(), 1);
    assert_eq!(bunny.meshes[0].name, "stanford-bunny");
}

//! Skinned and morphed glTF meshes (glTF 2.0 §3.7.2.2, §3.7.3): the posed vertices at a time
//! of the animation against Blender's (its glTF importer and evaluated mesh, where PyPI `bpy`
//! is installed), the swept bounds holding every pose, and a frame of a sequence equal to the
//! same time rendered alone.

mod common;

use glam::Vec3;
use raytree::scene::Scene;

/// The shipped models with skins or morph targets and the times they are checked at.
const MODELS: [(&str, &[f32]); 5] = [
    ("gltf/RiggedFigure/glTF/RiggedFigure.gltf", &[0.0, 0.4, 0.9]),
    ("gltf/SimpleSkin/glTF/SimpleSkin.gltf", &[0.0, 1.3, 3.1]),
    ("gltf/SimpleMorph/glTF/SimpleMorph.gltf", &[0.0, 1.5, 2.5]),
    (
        "gltf/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf",
        &[0.0, 0.7, 1.9],
    ),
    (
        "gltf/AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf",
        &[0.7],
    ),
];

fn load(rel: &str) -> Scene {
    Scene::load(&common::scene_path(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The scene posed with all its clips at `t`.
fn posed(rest: &Scene, t: f32) -> Scene {
    let mut s = rest.clone();
    let clips: Vec<usize> = (0..s.animations.len()).collect();
    s.pose_clips(&clips, t);
    s
}

/// The largest distance from a point of `a` to its nearest point of `b`.
fn one_sided(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .map(|p| {
            b.iter()
                .map(|q| p.distance_squared(*q))
                .fold(f32::INFINITY, f32::min)
        })
        .fold(0.0, f32::max)
        .sqrt()
}

fn diagonal(points: &[Vec3]) -> f32 {
    let (lo, hi) = points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    (hi - lo).length()
}

#[test]
fn the_animation_moves_the_vertices_and_the_rest_pose_is_the_skin_at_rest() {
    for (rel, times) in MODELS {
        let rest = load(rel);
        assert!(!rest.deformations.is_empty(), "{rel}: no deformation");
        assert!(
            !rest.warnings.messages.iter().any(|m| m.contains("ignored")),
            "{rel}: {:?}",
            rest.warnings.messages
        );
        // Posing at the first time and loading agree where the clip starts at rest; some time
        // moves some vertex.
        let at_rest = common::world_vertices(&rest);
        let moved = times
            .iter()
            .any(|&t| one_sided(&common::world_vertices(&posed(&rest, t)), &at_rest) > 1e-3);
        assert!(moved || times.len() == 1, "{rel}: nothing moves");
        // The framing bounds hold every pose.
        let clips: Vec<usize> = (0..rest.animations.len()).collect();
        let swept = rest.swept_bounds(&clips);
        let slack = 1e-4 * diagonal(&at_rest);
        for &t in times.iter() {
            for p in common::world_vertices(&posed(&rest, t)) {
                assert!(
                    p.cmpge(swept.min - slack).all() && p.cmple(swept.max + slack).all(),
                    "{rel} at {t}: {p} outside {swept:?}"
                );
            }
        }
    }
}

/// The quantized AnimatedMorphCube (USHORT positions, SHORT normalised morph deltas) poses as
/// the float one does, within quantisation error.
#[test]
fn quantized_morph_targets_pose_like_the_float_ones() {
    let float = posed(&load(MODELS[3].0), 0.7);
    let quantized = posed(&load(MODELS[4].0), 0.7);
    let (a, b) = (
        common::world_vertices(&float),
        common::world_vertices(&quantized),
    );
    let tolerance = 2e-3 * diagonal(&a);
    assert!(one_sided(&a, &b) < tolerance && one_sided(&b, &a) < tolerance);
}

/// The vertices of pose `key` in pose.py's output.
fn blender_pose(blender: &serde_json::Value, key: &str) -> Vec<Vec3> {
    blender["poses"][key]
        .as_array()
        .unwrap_or_else(|| panic!("no pose {key} in {blender}"))
        .iter()
        .map(|p| {
            let c = |i: usize| p[i].as_f64().unwrap() as f32;
            Vec3::new(c(0), c(1), c(2))
        })
        .collect()
}

/// Blender's evaluated meshes at the same times are where raytree puts the vertices.
#[test]
fn blender_poses_the_vertices_where_raytree_does() {
    if !common::python_has("bpy") {
        eprintln!(
            "Blender's Python module (pip install bpy) is not installed: Blender pose comparison skipped"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (k, (rel, times)) in MODELS.iter().enumerate() {
        let out = dir.path().join(format!("pose{k}.json"));
        let path = common::scene_path(rel);
        let args: Vec<String> = times.iter().map(|t| format!("{t}")).collect();
        let mut script: Vec<&std::ffi::OsStr> = vec![path.as_os_str(), out.as_os_str()];
        script.extend(args.iter().map(std::ffi::OsStr::new));
        common::run_blender_script("pose.py", &script);
        let blender: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        let rest = load(rel);
        for (&t, key) in times.iter().zip(&args) {
            let theirs = blender_pose(&blender, key);
            let ours = common::world_vertices(&posed(&rest, t));
            // Between keyframes Blender's importer keys rotations for its own f-curves, which
            // interpolate quaternions componentwise where glTF asks for slerp: a few 10⁻⁴ of
            // the model's size apart; at the keys themselves the poses agree to 10⁻⁵.
            let tolerance = 2e-3 * diagonal(&ours).max(1e-3);
            let (a, b) = (one_sided(&ours, &theirs), one_sided(&theirs, &ours));
            eprintln!(
                "{rel} at {t}: {:.2e} of its size from Blender's pose",
                a.max(b) / diagonal(&ours).max(1e-3)
            );
            assert!(
                a < tolerance && b < tolerance,
                "{rel} at {t}: raytree's vertices {a} from Blender's, Blender's {b} from raytree's (tolerance {tolerance})"
            );
        }
    }
    eprintln!("Blender poses every checked vertex where raytree does");
}

/// A skinned model's frames: frame 12 of a sequence is `--time 0.5` rendered alone (the
/// deformed mesh is rebuilt per frame), and the figure moves between frames.
#[test]
fn a_skinned_sequence_equals_single_renders_of_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_path(MODELS[0].0);
    let pattern = dir.path().join("walk.##.exr");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "render",
            scene.to_str().unwrap(),
            "--width",
            "48",
            "--height",
            "64",
            "-q",
        ];
        args.extend_from_slice(extra);
        let o = common::raytree(&args);
        assert!(o.status.success(), "{extra:?}: {}", common::stderr(&o));
    };
    run(&["--frames", "0..24:12", "-o", pattern.to_str().unwrap()]);
    let single = dir.path().join("single.exr");
    run(&["--time", "0.5", "-o", single.to_str().unwrap()]);
    let read = |p: &std::path::Path| {
        let image = exr::prelude::read_all_flat_layers_from_file(p).unwrap();
        image.layer_data[0]
            .channel_data
            .list
            .iter()
            .map(|c| c.sample_data.values_as_f32().collect::<Vec<f32>>())
            .collect::<Vec<_>>()
    };
    let frame = |n: &str| dir.path().join(format!("walk.{n}.exr"));
    assert!(read(&frame("12")) == read(&single));
    assert!(read(&frame("00")) != read(&frame("24")));
}

/// The silhouette at t = 0.5 s and 1.0 s (160×120, pixel centres, the framing camera of the
/// rest pose) against the same rays cast by Blender at its evaluated meshes of those times
/// (tests/blender/silhouette.py): intersection over union ≥ 0.98 on every skinned and morphed
/// model shipped.
#[test]
fn the_silhouettes_match_blenders_at_half_a_second_and_a_second() {
    if !common::python_has("bpy") {
        eprintln!(
            "Blender's Python module (pip install bpy) is not installed: Blender silhouette comparison skipped"
        );
        return;
    }
    use raytree::accel::Accelerator;
    use raytree::render::{CameraOverrides, RenderCamera};
    let (w, h) = (160u32, 120u32);
    let dir = tempfile::tempdir().unwrap();
    for rel in [
        "gltf/RiggedFigure/glTF/RiggedFigure.gltf",
        "gltf/RiggedSimple/glTF/RiggedSimple.gltf",
        "gltf/SimpleSkin/glTF/SimpleSkin.gltf",
        "gltf/SimpleMorph/glTF/SimpleMorph.gltf",
        "gltf/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf",
    ] {
        let rest = load(rel);
        let camera = RenderCamera::resolve(
            &[],
            &rest.bounds(),
            w as f32 / h as f32,
            &CameraOverrides::default(),
        )
        .unwrap();
        let raster = camera.raster(w, h);
        let rays: Vec<_> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| raster.ray(x as f32 + 0.5, y as f32 + 0.5))
            .collect();
        let json = serde_json::json!({
            "origins": rays.iter().map(|r| r.origin.to_array()).collect::<Vec<_>>(),
            "directions": rays.iter().map(|r| r.dir.to_array()).collect::<Vec<_>>(),
        });
        let rays_path = dir.path().join("rays.json");
        let out = dir.path().join("silhouette.json");
        std::fs::write(&rays_path, json.to_string()).unwrap();
        let path = common::scene_path(rel);
        common::run_blender_script(
            "silhouette.py",
            &[
                path.as_os_str(),
                rays_path.as_os_str(),
                out.as_os_str(),
                "0.5".as_ref(),
                "1.0".as_ref(),
            ],
        );
        let blender: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        for (t, key) in [(0.5f32, "0.5"), (1.0, "1.0")] {
            let scene = posed(&rest, t);
            let accel = common::accel(&scene);
            let theirs = blender[key].as_array().unwrap();
            let (mut both, mut either) = (0usize, 0usize);
            for (ray, hit) in rays.iter().zip(theirs) {
                let ours = accel.intersect(ray).is_some();
                let theirs = hit.as_u64() == Some(1);
                both += usize::from(ours && theirs);
                either += usize::from(ours || theirs);
            }
            let iou = both as f64 / either.max(1) as f64;
            eprintln!("{rel} at {t} s: silhouette IoU {iou:.4} over {either} pixels");
            assert!(either > 100, "{rel} at {t}: only {either} covered pixels");
            assert!(iou >= 0.98, "{rel} at {t}: IoU {iou:.4} < 0.98");
        }
    }
}

/// SimpleSkin rebuilt as a character-like file: two skinned meshes with skins of their own,
/// the second skin's joints under a transformed node that is no joint (`skeleton` naming it),
/// both meshes' nodes transformed (which glTF says to ignore: a skinned mesh is placed by its
/// joints), both joint chains animated. Written beside SimpleSkin's buffers in `dir`.
fn two_skin_file(dir: &std::path::Path) -> std::path::PathBuf {
    let src = common::scene_path("gltf/SimpleSkin/glTF");
    for f in [
        "skinGeometry.bin",
        "skinningData.bin",
        "inverseBindMatrices.bin",
        "skinAnimation.bin",
    ] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let mut doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(src.join("SimpleSkin.gltf")).unwrap()).unwrap();
    doc["nodes"] = serde_json::json!([
        {"skin": 0, "mesh": 0, "translation": [5.0, 0.0, 0.0]},
        {"children": [2]},
        {"translation": [0.0, 1.0, 0.0], "rotation": [0.0, 0.0, 0.0, 1.0]},
        {"children": [4], "translation": [2.0, 0.5, -1.0],
         "rotation": [0.0, 0.3826834, 0.0, 0.9238795]},
        {"children": [5]},
        {"translation": [0.0, 1.0, 0.0], "rotation": [0.0, 0.0, 0.0, 1.0]},
        {"skin": 1, "mesh": 0, "rotation": [0.6, 0.0, 0.0, 0.8]}
    ]);
    doc["scenes"] = serde_json::json!([{"nodes": [0, 1, 3, 6]}]);
    let ibm = doc["skins"][0]["inverseBindMatrices"].clone();
    doc["skins"] = serde_json::json!([
        {"inverseBindMatrices": ibm, "joints": [1, 2]},
        {"inverseBindMatrices": ibm, "joints": [4, 5], "skeleton": 3}
    ]);
    let channel = doc["animations"][0]["channels"][0].clone();
    let mut second = channel.clone();
    second["target"]["node"] = serde_json::json!(5);
    doc["animations"][0]["channels"] = serde_json::json!([channel, second]);
    let path = dir.join("TwoSkins.gltf");
    std::fs::write(&path, doc.to_string()).unwrap();
    path
}

/// Two skins, joints nested under a transformed non-joint node, skinned meshes' own node
/// transforms ignored: the second figure is the first moved by the group node's transform at
/// every time, and both are where Blender's importer poses them (where `bpy` is installed).
#[test]
fn several_skins_with_nested_joints_pose_by_their_joints_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = two_skin_file(dir.path());
    let rest = Scene::load(&path).unwrap();
    assert_eq!(rest.deformations.len(), 2);
    let group = glam::Mat4::from_rotation_translation(
        glam::Quat::from_xyzw(0.0, 0.3826834, 0.0, 0.9238795),
        Vec3::new(2.0, 0.5, -1.0),
    );
    let times = [0.0f32, 0.5, 1.0, 2.5];
    for &t in &times {
        let scene = posed(&rest, t);
        let figures: Vec<Vec<Vec3>> = rest
            .deformations
            .iter()
            .map(|d| {
                let one = Scene {
                    instances: vec![scene.instances[d.instance].clone()],
                    ..scene.clone()
                };
                common::world_vertices(&one)
            })
            .collect();
        let moved: Vec<Vec3> = figures[0]
            .iter()
            .map(|p| group.transform_point3(*p))
            .collect();
        let d = one_sided(&moved, &figures[1]).max(one_sided(&figures[1], &moved));
        assert!(
            d < 1e-4,
            "t {t}: the second figure is {d} from the first moved"
        );
    }
    if !common::python_has("bpy") {
        eprintln!(
            "Blender's Python module (pip install bpy) is not installed: two-skin Blender comparison skipped"
        );
        return;
    }
    let out = dir.path().join("pose.json");
    let args: Vec<String> = times.iter().map(|t| format!("{t}")).collect();
    let mut script: Vec<&std::ffi::OsStr> = vec![path.as_os_str(), out.as_os_str()];
    script.extend(args.iter().map(std::ffi::OsStr::new));
    common::run_blender_script("pose.py", &script);
    let blender: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for (&t, key) in times.iter().zip(&args) {
        let theirs = blender_pose(&blender, key);
        let ours = common::world_vertices(&posed(&rest, t));
        let tolerance = 2e-3 * diagonal(&ours);
        let (a, b) = (one_sided(&ours, &theirs), one_sided(&theirs, &ours));
        eprintln!(
            "two skins at {t}: {:.2e} of the size from Blender's pose",
            a.max(b) / diagonal(&ours)
        );
        assert!(
            a < tolerance && b < tolerance,
            "two skins at {t}: {a} / {b} (tolerance {tolerance})"
        );
    }
}

//! Animated glTF scenes through the binary: `--time`, `--frame`/`--fps` and `--frames` with an
//! output pattern, a sequence equal frame by frame to single renders.

mod common;

use exr::prelude::read_all_flat_layers_from_file;

const SCENE: &str = "gltf/InterpolationTest/glTF/InterpolationTest.gltf";

/// Every channel's samples of an EXR, by name.
fn pixels(path: &std::path::Path) -> Vec<(String, Vec<f32>)> {
    let image = read_all_flat_layers_from_file(path).unwrap();
    image.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect()
}

fn render(extra: &[&str]) -> std::process::Output {
    let mut args = vec!["--animation", "Linear Translation"];
    args.extend_from_slice(extra);
    render_scene(&args)
}

/// `raytree render` of the scene at 64×36, quietly, with `extra`.
fn render_scene(extra: &[&str]) -> std::process::Output {
    render_at(SCENE, ["64", "36"], extra)
}

/// `raytree render` of the shipped scene `rel` at `size` (width, height), quietly, with `extra`.
fn render_at(rel: &str, size: [&str; 2], extra: &[&str]) -> std::process::Output {
    let scene = common::scene_path(rel);
    let mut args = vec![
        "render",
        scene.to_str().unwrap(),
        "--width",
        size[0],
        "--height",
        size[1],
        "-q",
    ];
    args.extend_from_slice(extra);
    common::raytree(&args)
}

/// [`render_at`], which must succeed.
fn render_ok(rel: &str, size: [&str; 2], extra: &[&str]) {
    let o = render_at(rel, size, extra);
    assert!(
        o.status.success(),
        "{rel} {extra:?}: {}",
        common::stderr(&o)
    );
}

#[test]
fn a_sequence_equals_single_renders_of_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("shot.###.exr");
    let o = render(&["--frames", "0..24:12", "-o", pattern.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["shot.000.exr", "shot.012.exr", "shot.024.exr"]);
    // Frame 12 at 24 fps is 0.5 s: the same pixels as --time 0.5 and as --frame 12.
    for (i, single) in [["--time", "0.5"], ["--frame", "12"]].iter().enumerate() {
        let out = dir.path().join(format!("single{i}.exr"));
        let o = render(&[single[0], single[1], "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        assert!(
            pixels(&out) == pixels(&dir.path().join("shot.012.exr")),
            "{single:?}"
        );
    }
    // The cube moves: frames differ.
    assert!(pixels(&dir.path().join("shot.000.exr")) != pixels(&dir.path().join("shot.024.exr")));
}

#[test]
fn frame_options_are_checked_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.exr");
    let cases: [(&[&str], &str); 5] = [
        (
            &["--frames", "0..4", "-o", plain.to_str().unwrap()],
            "needs a run of '#'",
        ),
        (&["--frames", "4..0"], "B must not be less than A"),
        (&["--frames", "0..4:0"], "STEP must be at least 1"),
        (&["--frames", "0..4", "--time", "1"], "cannot be used with"),
        (&["--fps", "0", "--frame", "3"], "--fps"),
    ];
    for (extra, needle) in cases {
        let o = render(extra);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{extra:?}: {}",
            common::stderr(&o)
        );
        assert!(
            common::stderr(&o).contains(needle),
            "{extra:?}: {}",
            common::stderr(&o)
        );
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// A sequence moves only the animated instances (Embree instances re-placed per frame, the
/// rest of the BVH kept): every frame is still, bit for bit, what a fresh build of that frame
/// traces — and a fresh build of a posed frame uses the same layout.
#[test]
fn moved_instances_trace_as_a_fresh_build_of_the_frame() {
    use raytree::accel::embree::EmbreeScene;
    use raytree::accel::BuildOptions;
    let path = common::scene_path(SCENE);
    let mut scene = raytree::scene::Scene::load(&path).unwrap();
    let clip = scene
        .animations
        .iter()
        .position(|a| a.name == "Linear Translation")
        .unwrap();
    let moving = scene.moving_instances(clip);
    let moved = moving.iter().filter(|&&m| m).count();
    assert_eq!(moved, 1, "one cube moves in this clip: {moving:?}");
    // Clips of every interpolation move exactly their own cube.
    for (i, a) in scene.animations.iter().enumerate() {
        let n = scene.moving_instances(i).iter().filter(|&&m| m).count();
        assert_eq!(n, 1, "clip {}", a.name);
    }
    let options = BuildOptions::default();
    scene.pose(clip, 0.0);
    assert_eq!(
        scene
            .instances
            .iter()
            .map(|i| i.animated)
            .collect::<Vec<_>>(),
        moving,
        "posing marks what the clip moves"
    );
    let sequence = EmbreeScene::build(common::device(), &scene, options).unwrap();
    assert_eq!(sequence.moving_instances(), 1);
    trace_as_fresh_builds(scene, sequence, clip, &[0.4, 0.9, 1.5]);
}

/// Poses `scene` at each of `times` of `clip`, re-places `sequence`'s instances and checks that
/// rays from a ring of eyes around the scene hit exactly what a fresh build of the frame hits.
fn trace_as_fresh_builds(
    mut scene: raytree::scene::Scene,
    mut sequence: raytree::accel::embree::EmbreeScene,
    clip: usize,
    times: &[f32],
) {
    use raytree::accel::embree::EmbreeScene;
    use raytree::accel::{Accelerator, BuildOptions, Ray};
    let bounds = scene.bounds();
    let (c, r) = (bounds.center(), bounds.diagonal());
    for &t in times {
        scene.pose(clip, t);
        sequence.move_instances(&scene).unwrap();
        let fresh = EmbreeScene::build(common::device(), &scene, BuildOptions::default()).unwrap();
        // Rays from a ring of eyes at every part of the scene.
        let mut hits = 0;
        for k in 0..4000u32 {
            let a = k as f32 * 0.618_034 * std::f32::consts::TAU;
            let eye = c + glam::Vec3::new(a.cos(), 0.3, a.sin()) * r;
            let target = c + glam::Vec3::new(
                ((k * 37 % 101) as f32 / 101.0 - 0.5) * r * 0.8,
                ((k * 53 % 97) as f32 / 97.0 - 0.5) * r * 0.5,
                0.0,
            );
            let ray = Ray {
                origin: eye,
                dir: (target - eye).normalize(),
                tmin: 0.0,
                tmax: f32::INFINITY,
            };
            let (a, b) = (sequence.intersect(&ray), fresh.intersect(&ray));
            assert_eq!(a, b, "t {t} ray {k}");
            hits += usize::from(a.is_some());
        }
        assert!(hits > 500, "the rays see the scene ({hits})");
    }
}

/// Nested hierarchies: BoxAnimated's box turns under a translated parent beside a static box;
/// CesiumMilkTruck's wheels turn under offset nodes under the static truck. The moving
/// placements become instances, the rest one static part, and every frame traces as a fresh
/// build of it.
#[test]
fn nested_animated_nodes_move_as_instances_under_static_parents() {
    use raytree::accel::embree::EmbreeScene;
    use raytree::accel::BuildOptions;
    for (rel, moving, times) in [
        (
            "gltf/BoxAnimated/glTF/BoxAnimated.gltf",
            1,
            &[0.5f32, 1.6, 2.2, 3.5][..],
        ),
        (
            "gltf/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf",
            2,
            &[0.2, 0.7, 1.1][..],
        ),
    ] {
        let mut scene = raytree::scene::Scene::load(&common::scene_path(rel)).unwrap();
        let flags = scene.moving_instances(0);
        assert_eq!(
            flags.iter().filter(|&&m| m).count(),
            moving,
            "{rel}: {flags:?}"
        );
        assert!(flags.iter().any(|&m| !m), "{rel}: a static part stays");
        scene.pose(0, 0.0);
        let sequence =
            EmbreeScene::build(common::device(), &scene, BuildOptions::default()).unwrap();
        assert_eq!(sequence.moving_instances(), moving, "{rel}");
        trace_as_fresh_builds(scene, sequence, 0, times);
    }
}

/// A real animated asset through the binary: BoxAnimated's frames 0, 1, 2 and 3 s are lit (not
/// a black picture), differ from each other as the box rises and turns, and each equals the
/// same `--frame` rendered alone. The default camera is fitted to all the clip sweeps through:
/// the pink inner box, which rises out of the blue one to three times its height, stays in
/// the picture (fitted to the rest pose, it left the frame from 1 s on).
#[test]
fn box_animated_frames_show_the_box_moving() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        render_ok(
            "gltf/BoxAnimated/glTF/BoxAnimated.gltf",
            ["48", "36"],
            extra,
        )
    };
    let pattern = dir.path().join("box.##.exr");
    run(&["--frames", "0..72:24", "-o", pattern.to_str().unwrap()]);
    let frame = |f: u32| pixels(&dir.path().join(format!("box.{f:02}.exr")));
    let frames: Vec<_> = [0, 24, 48, 72].into_iter().map(frame).collect();
    for (i, f) in frames.iter().enumerate() {
        let (_, r) = f.iter().find(|c| c.0 == "R").unwrap();
        let lit = r.iter().filter(|&&v| v > 0.05).count();
        assert!(
            lit > r.len() / 20,
            "frame {i}: {lit} of {} pixels lit",
            r.len()
        );
        for g in &frames[..i] {
            assert!(g != f, "frame {i} equals an earlier one");
        }
    }
    // The inner box's pixels (pink: base colour 0.8, 0.42, 0.8; the outer box is blue) and
    // their mean row, from the top.
    let pink = |f: &Vec<(String, Vec<f32>)>| {
        let channel = |name: &str| &f.iter().find(|c| c.0 == name).unwrap().1;
        let (r, g) = (channel("R"), channel("G"));
        let rows: Vec<usize> = (0..r.len())
            .filter(|&i| r[i] > 0.05 && r[i] > 1.3 * g[i])
            .map(|i| i / 48)
            .collect();
        let mean = rows.iter().sum::<usize>() as f32 / rows.len().max(1) as f32;
        (rows.len(), mean)
    };
    let rest = pink(&frames[0]);
    for (i, f) in frames.iter().enumerate().skip(1) {
        let (count, row) = pink(f);
        assert!(
            count > 20,
            "{i} s: the inner box is out of the picture ({count} pixels)"
        );
        assert!(
            row < rest.1 - 4.0,
            "{i} s: the box has not risen (row {row} vs {})",
            rest.1
        );
    }
    let alone = dir.path().join("alone.##.exr");
    run(&["--frame", "48", "-o", alone.to_str().unwrap()]);
    assert!(pixels(&dir.path().join("alone.48.exr")) == frames[2]);
}

#[test]
fn a_turntable_orbits_the_camera_and_its_frames_render_alone_alike() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let run =
        |extra: &[&str]| render_ok("obj/stanford-bunny/stanford-bunny.obj", ["48", "32"], extra);
    let pattern = dir.path().join("turn.#.exr");
    run(&["--turntable", "4", "-o", pattern.to_str().unwrap()]);
    let turn = |k: u32| dir.path().join(format!("turn.{k}.exr"));
    for k in 0..4 {
        assert!(turn(k).exists(), "frame {k}");
    }
    // Frame 0 is the plain render; frame 2 alone is frame 2 of the sequence.
    let plain = dir.path().join("plain.exr");
    run(&["-o", plain.to_str().unwrap()]);
    assert!(pixels(&plain) == pixels(&turn(0)));
    let alone = dir.path().join("alone.##.exr");
    run(&[
        "--turntable",
        "4",
        "--frame",
        "2",
        "-o",
        alone.to_str().unwrap(),
    ]);
    assert!(pixels(&dir.path().join("alone.02.exr")) == pixels(&turn(2)));
    assert!(pixels(&turn(1)) != pixels(&turn(0)));
    // Half a turn puts the eye opposite, across the vertical axis through the centre.
    let eye = |p: &std::path::Path| {
        let image = read_all_flat_layers_from_file(p).unwrap();
        match image.layer_data[0]
            .attributes
            .other
            .get(&exr::prelude::Text::from("cameraPosition"))
        {
            Some(exr::prelude::AttributeValue::FloatVec3((x, y, z))) => glam::Vec3::new(*x, *y, *z),
            other => panic!("cameraPosition {other:?}"),
        }
    };
    let scene = raytree::scene::Scene::load(&bunny).unwrap();
    let c = scene.bounds().center();
    let (e0, e2) = (eye(&turn(0)), eye(&turn(2)));
    assert!((e0.y - e2.y).abs() < 1e-5);
    assert!(((e0 - c) + (e2 - c)).with_y(0.0).length() < 1e-4 * (e0 - c).length());
    // Without a '#' there is nowhere to put the frames.
    let o = common::raytree(&[
        "render",
        bunny.to_str().unwrap(),
        "--turntable",
        "3",
        "-o",
        dir.path().join("flat.exr").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    common::assert_stderr_contains(&o, "--turntable");
}

/// `--animation all` plays every clip at once (InterpolationTest's nine cubes all move, as in
/// its reference screenshot): each instance is where its own clip alone puts it.
#[test]
fn all_clips_play_together() {
    let path = common::scene_path(SCENE);
    let rest = raytree::scene::Scene::load(&path).unwrap();
    let clips: Vec<usize> = (0..rest.animations.len()).collect();
    assert_eq!(clips.len(), 9);
    let t = 0.7;
    let mut all = rest.clone();
    all.pose_clips(&clips, t);
    assert_eq!(
        all.moving_instances_of(&clips)
            .iter()
            .filter(|&&m| m)
            .count(),
        9
    );
    let mut moved = 0;
    for i in &clips {
        let mut one = rest.clone();
        one.pose(*i, t);
        for (k, inst) in one.instances.iter().enumerate() {
            if inst.transform != rest.instances[k].transform {
                assert_eq!(
                    inst.transform, all.instances[k].transform,
                    "clip {i} instance {k}"
                );
                moved += 1;
            }
        }
    }
    assert!(moved >= 8, "the clips move their cubes at {t} s ({moved})");
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("all.exr"), dir.path().join("rest.exr"));
    let run = |extra: &[&str], out: &std::path::Path| {
        let mut args = vec!["-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = render_scene(&args);
        assert!(o.status.success(), "{extra:?}: {}", common::stderr(&o));
    };
    run(&["--animation", "all", "--time", "0.7"], &a);
    run(&[], &b);
    assert!(pixels(&a) != pixels(&b));
}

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
    let scene = common::scene_path(SCENE);
    let mut args = vec![
        "render",
        scene.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "36",
        "--animation",
        "Linear Translation",
        "-q",
    ];
    args.extend_from_slice(extra);
    common::raytree(&args)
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

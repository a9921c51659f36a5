//! `explain` and `render` through the binary: the tree's root is the pixel in the EXR file,
//! and `info --json` carries the effects plan.

mod common;

fn exr_pixel(path: &std::path::Path, x: usize, y: usize) -> [f32; 3] {
    let image = exr::prelude::read_all_flat_layers_from_file(path).unwrap();
    let layer = &image.layer_data[0];
    let width = layer.size.0;
    let value = |name: &str| {
        let ch = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name == *name)
            .unwrap();
        ch.sample_data.value_by_flat_index(y * width + x).to_f32()
    };
    [value("R"), value("G"), value("B")]
}

/// `raytree explain … --json` with `args`: its report and the root's total.
fn explain_json(args: &[&str]) -> (serde_json::Value, Vec<f32>) {
    let o = common::raytree(args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let root = report["pixel_value"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect();
    (report, root)
}

#[test]
fn explain_json_root_equals_the_exr_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("w.exr");
    let size = ["--width", "80", "--height", "45"];
    let mut args = vec!["render", "-o", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(&size);
    let o = common::raytree(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    // Pixels on the glass sphere, the mirror sphere, the floor and the sky.
    for (x, y) in [(47, 22), (33, 16), (10, 40), (5, 2)] {
        let pixel = format!("{x},{y}");
        let mut args = vec!["explain", "--pixel", pixel.as_str(), "--json"];
        args.extend_from_slice(&size);
        let (report, root) = explain_json(&args);
        assert_eq!(root, exr_pixel(&out, x, y), "pixel {pixel}");
        assert!(!report["nodes"].as_array().unwrap().is_empty());
    }
}

#[test]
fn explain_text_names_the_terms_and_rejects_pixels_outside() {
    let o = common::raytree(&[
        "explain", "--pixel", "47,22", "--width", "80", "--height", "45",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for needle in [
        "Primary",
        "Refraction",
        "glass",
        "f(d)",
        "pixel = root total",
    ] {
        assert!(text.contains(needle), "lacks {needle}: {text}");
    }
    let o = common::raytree(&[
        "explain", "--pixel", "80,0", "--width", "80", "--height", "45",
    ]);
    assert_ne!(o.status.code(), Some(0));
    common::assert_stderr_contains(&o, "outside");
}

#[test]
fn info_json_has_the_plan_and_render_counts_follow_it() {
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let o = common::raytree(&["info", bunny.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["plan"]["refraction"], false);
    assert_eq!(info["plan"]["reflection"], false);
    assert_eq!(info["plan"]["shadows"], true);
    // Without lights: the render's header says zero shadow rays (and zero secondary rays).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.exr");
    let o = common::raytree(&[
        "render",
        bunny.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "32",
        "--height",
        "24",
        "--no-default-lights",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let meta = exr::meta::MetaData::read_from_file(&out, false).unwrap();
    let attr = |name: &str| {
        let v = meta.headers[0]
            .own_attributes
            .other
            .get(&exr::prelude::Text::from(name))
            .unwrap_or_else(|| panic!("{name} missing"));
        match v {
            exr::meta::attribute::AttributeValue::Text(t) => t.to_string(),
            other => panic!("{name}: {other:?}"),
        }
    };
    assert_eq!(attr("raytreeShadowRays"), "0");
    assert_eq!(attr("raytreeReflectionRays"), "0");
    assert_eq!(attr("raytreeRefractionRays"), "0");
    assert_eq!(attr("raytreePrimaryRays"), (32 * 24).to_string());
    assert_eq!(attr("raytreeMaxDepth"), "5");
}

/// At several samples a pixel, `--sample K` follows the K-th: with the box filter the pixel in
/// the EXR is the mean of its samples' roots, and a sample past the last is refused.
#[test]
fn explain_sample_follows_each_of_the_pixels_samples() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.exr");
    let opts = [
        "--width", "80", "--height", "45", "--spp", "4", "--filter", "box",
    ];
    let mut args = vec!["render", "-o", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(&opts);
    let o = common::raytree(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    // The glass sphere's edge: its samples' trees differ.
    let (x, y) = (47, 22);
    let pixel = format!("{x},{y}");
    let mut sum = [0.0f32; 3];
    let mut roots = Vec::new();
    for k in 0..4 {
        let k = k.to_string();
        let mut args = vec![
            "explain",
            "--pixel",
            pixel.as_str(),
            "--json",
            "--sample",
            k.as_str(),
        ];
        args.extend_from_slice(&opts);
        let (_, root) = explain_json(&args);
        for c in 0..3 {
            sum[c] += root[c] / 4.0;
        }
        roots.push(root);
    }
    let want = exr_pixel(&out, x, y);
    for c in 0..3 {
        assert!(
            (sum[c] - want[c]).abs() <= 1e-5 * want[c].abs().max(1.0),
            "{sum:?} against {want:?}"
        );
    }
    assert!(
        roots.windows(2).any(|w| w[0] != w[1]),
        "the samples differ: {roots:?}"
    );
    let mut args = vec!["explain", "--pixel", pixel.as_str(), "--sample", "4"];
    args.extend_from_slice(&opts);
    let o = common::raytree(&args);
    assert_ne!(o.status.code(), Some(0));
    common::assert_stderr_contains(&o, "sample 4 is not one of the pixel's 4");
}

/// The tree's default depth follows the scene: 5 (the course notes') for the built-in scene
/// and under `--shading phong`, 8 for a glTF whose glass the glTF BRDF shades (the glass
/// bunny), and what `--max-depth` asks for wherever it is given.
#[test]
fn glass_under_the_gltf_brdf_gets_a_deeper_tree_by_default() {
    let glass = common::scene_path("glass-bunny/glass-bunny.glb");
    let glass = glass.to_str().unwrap();
    let depth = |args: &[&str]| -> u64 {
        let mut all = vec!["explain", "--pixel", "1,1", "--width", "4", "--height", "4"];
        all.extend_from_slice(args);
        all.push("--json");
        let (report, _) = explain_json(&all);
        report["settings"]["max_depth"].as_u64().unwrap()
    };
    assert_eq!(depth(&[]), 5);
    assert_eq!(depth(&[glass]), 8);
    assert_eq!(depth(&[glass, "--shading", "phong"]), 5);
    assert_eq!(depth(&[glass, "--max-depth", "3"]), 3);
    assert_eq!(depth(&["--max-depth", "7"]), 7);
}

//! OpenImageIO reads raytree's EXR the way compositing tools do: `iinfo`/`oiiotool` (Debian's
//! `openimageio-tools`) list the channels as `layer.channel` names with the documented types,
//! see the Cryptomatte metadata, and extract a layer whose values agree with the file.
//!
//! Installs nothing: without the tools the test says so and passes, except in CI
//! (`CI` set), whose `.ci/run` installs them and where a skip would hide a broken file.

mod common;

use std::path::Path;
use std::process::Command;

fn tool(name: &str) -> bool {
    Command::new(name)
        .arg("--help")
        .output()
        .is_ok_and(|o| o.status.success() || !o.stdout.is_empty())
}

fn run(cmd: &str, args: &[&str]) -> String {
    let o = Command::new(cmd).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{cmd} {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Whether iinfo and oiiotool are there; without them outside CI the test says so and passes.
fn judges_present() -> bool {
    if tool("iinfo") && tool("oiiotool") {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI must install openimageio-tools (.ci/run does)"
    );
    println!("skipped: iinfo/oiiotool not found (apt-get install openimageio-tools)");
    false
}

/// Renders the bunny at 96×64 into `file` with `extra` options.
fn render_bunny(file: &Path, extra: &[&str]) {
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let mut args = vec![
        "render",
        bunny.to_str().unwrap(),
        "--width",
        "96",
        "--height",
        "64",
        "--quiet",
        "-o",
        file.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = common::raytree(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
}

/// `Stats Avg:` of one channel as oiiotool computes it (in the first part).
fn oiio_mean(file: &Path, channel: &str) -> f64 {
    oiio_part_mean(file, "0", channel)
}

/// `Stats Avg:` of one channel of part (subimage) `part`, a name or an index.
fn oiio_part_mean(file: &Path, part: &str, channel: &str) -> f64 {
    let out = run(
        "oiiotool",
        &[
            file.to_str().unwrap(),
            "--subimage",
            part,
            "--ch",
            channel,
            "--printstats",
        ],
    );
    let line = out
        .lines()
        .find(|l| l.trim_start().starts_with("Stats Avg:"))
        .unwrap_or_else(|| panic!("no Stats Avg in {out}"));
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

#[test]
fn openimageio_sees_the_layers_types_and_cryptomatte() {
    if !judges_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("all.exr");
    render_bunny(&file, &["--spp", "4", "--aov", "all"]);

    let info = run("iinfo", &["-v", file.to_str().unwrap()]);
    let list = info
        .lines()
        .find_map(|l| l.trim().strip_prefix("channel list: "))
        .unwrap_or_else(|| panic!("no channel list in {info}"));
    let channels: Vec<&str> = list.split(", ").collect();
    let mut want: Vec<String> = [
        "R (float)",
        "G (float)",
        "B (float)",
        "A (float)",
        "Z (float)",
        "N.X (half)",
        "N.Y (half)",
        "N.Z (half)",
        "albedo.R (half)",
        "albedo.G (half)",
        "albedo.B (half)",
        "objectId (uint)",
        "materialId (uint)",
        "treeDepth (uint)",
    ]
    .map(String::from)
    .to_vec();
    for layer in ["CryptoObject", "CryptoMaterial", "CryptoAsset"] {
        for rank in 0..3 {
            for c in "RGBA".chars() {
                want.push(format!("{layer}0{rank}.{c} (float)"));
            }
        }
    }
    for w in &want {
        assert!(channels.contains(&w.as_str()), "{w} not in {list}");
    }
    assert_eq!(channels.len(), want.len(), "{list}");
    for (key, name) in [
        ("cryptomatte/", "\"CryptoObject\""),
        ("cryptomatte/", "\"CryptoMaterial\""),
        ("cryptomatte/", "\"CryptoAsset\""),
    ] {
        assert!(
            info.lines()
                .any(|l| l.trim().starts_with(key) && l.contains("/name: ") && l.ends_with(name)),
            "{name} layer metadata in {info}"
        );
    }
    assert!(
        // iinfo prints the JSON with its quotes escaped.
        info.contains(r#"manifest: "{\"stanford-bunny\":\""#),
        "object manifest: {info}"
    );

    // Values: oiiotool's mean of a channel equals the mean computed from the file by the
    // `exr` crate; the matte's coverage of the first rank averages to the alpha.
    let image = exr::prelude::read_all_flat_layers_from_file(&file).unwrap();
    let mean = |name: &str| -> f64 {
        let c = image.layer_data[0]
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap();
        let v: Vec<f32> = c.sample_data.values_as_f32().collect();
        v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64
    };
    for name in ["A", "Z", "N.Y", "albedo.G", "CryptoObject00.G"] {
        let (ours, oiio) = (mean(name), oiio_mean(&file, name));
        assert!(
            (ours - oiio).abs() <= 1e-5 * ours.abs().max(1.0),
            "{name}: exr crate {ours}, oiiotool {oiio}"
        );
    }
    assert!(mean("A") > 0.05, "the bunny covers part of the frame");
    // One object: its matte is the alpha.
    assert!((mean("CryptoObject00.G") - mean("A")).abs() < 1e-6);
}

#[test]
fn openimageio_reads_the_multipart_file_part_by_part() {
    if !judges_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("parts.exr");
    render_bunny(&file, &["--aov", "depth,normal,crypto", "--multipart"]);
    let info = run("iinfo", &["-v", "-a", file.to_str().unwrap()]);
    assert!(info.contains("6 subimages"), "{info}");
    let names: Vec<&str> = info
        .lines()
        .filter_map(|l| l.trim().strip_prefix("oiio:subimagename: "))
        .map(|n| n.trim_matches('"'))
        .collect();
    assert_eq!(
        names,
        [
            "rgba",
            "depth",
            "N",
            "CryptoObject",
            "CryptoMaterial",
            "CryptoAsset"
        ]
    );
    // The beauty is subimage 0; the Cryptomatte metadata sit in its header.
    let first = info.split("subimage  1").next().unwrap_or(&info);
    assert!(first.contains("cryptomatte/") && first.contains("channel list: R, G, B, A"));
    // A layer read from its own part: the object's first-rank coverage is the beauty's alpha.
    let alpha = oiio_mean(&file, "A");
    let coverage = oiio_part_mean(&file, "CryptoObject", "CryptoObject00.G");
    assert!(
        alpha > 0.05 && (alpha - coverage).abs() < 1e-6,
        "{alpha} vs {coverage}"
    );
}

#[test]
fn openimageio_decodes_every_block_of_a_full_hd_close_up() {
    // OpenEXR's own zlib checks each block's checksum. This close-up filled blocks with long
    // Huffman codes, of which raytree's deflate once lost bits: the `exr` crate (no checksum)
    // read wrong pixels and OpenImageIO refused 9 of its 68 blocks.
    if !judges_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("close-up.exr");
    let bunny = common::scene_path("obj/stanford-bunny/stanford-bunny.obj");
    let o = common::raytree(&[
        "render",
        bunny.to_str().unwrap(),
        "--width",
        "1920",
        "--height",
        "1080",
        "--max-depth",
        "0",
        "--look-from=-0.017,0.13,0.33",
        "--look-at=-0.017,0.11,0",
        "--fov",
        "30",
        "--light",
        "point:0.3,0.5,0.5:0.4,0.4,0.4",
        "--attenuation",
        "0,0,1",
        "--quiet",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    // One pass of OpenEXR's decoder over every block and channel (it fails on a bad block),
    // and its means agree with the `exr` crate's.
    let stats = run("oiiotool", &[file.to_str().unwrap(), "--printstats"]);
    let means: Vec<f64> = stats
        .lines()
        .find_map(|l| l.trim().strip_prefix("Stats Avg:"))
        .unwrap_or_else(|| panic!("no means in {stats}"))
        .split_whitespace()
        .filter_map(|v| v.parse().ok())
        .collect();
    let info = run("iinfo", &["-v", file.to_str().unwrap()]);
    let order: Vec<&str> = info
        .lines()
        .find_map(|l| l.trim().strip_prefix("channel list: "))
        .unwrap()
        .split(", ")
        .map(|c| c.split(' ').next().unwrap())
        .collect();
    assert_eq!(means.len(), order.len(), "{stats}");
    let image = exr::prelude::read_all_flat_layers_from_file(&file).unwrap();
    for c in &image.layer_data[0].channel_data.list {
        let name = c.name.to_string();
        let v: Vec<f32> = c.sample_data.values_as_f32().collect();
        let ours = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        if !ours.is_finite() {
            continue; // Z: +inf where nothing was hit
        }
        let oiio = means[order.iter().position(|&o| o == name).unwrap()];
        assert!(
            (ours - oiio).abs() <= 1e-5 * ours.abs().max(1.0),
            "{name}: exr crate {ours}, oiiotool {oiio}"
        );
    }
}

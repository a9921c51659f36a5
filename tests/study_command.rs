//! `raytree study`: a quick sweep through the binary writes the whole report, and its numbers
//! behave: the tree's error falls (or holds) as max depth rises, the error against the
//! reference falls as spp rises, and every BVH build quality gives the same image.

mod common;

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use common::{raytree, stderr};

/// The CSV as rows of column → value.
fn read_csv(path: &Path) -> (Vec<String>, Vec<HashMap<String, String>>) {
    let text = fs::read_to_string(path).expect("study.csv is written");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            let fields: Vec<&str> = l.split(',').collect();
            assert_eq!(fields.len(), header.len(), "line {l:?}");
            header
                .iter()
                .cloned()
                .zip(fields.iter().map(|f| f.to_string()))
                .collect()
        })
        .collect();
    (header, rows)
}

fn num(row: &HashMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column} = {:?} is a number", row[column]))
}

const KNOBS: [&str; 10] = [
    "max_depth",
    "spp",
    "cutoff",
    "fresnel",
    "shadows",
    "quality",
    "robust",
    "offset",
    "packets",
    "backend",
];

#[test]
fn quick_study_writes_the_report_and_its_errors_behave() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report");
    let o = raytree(&[
        "study",
        "--quick",
        "--width",
        "40",
        "--height",
        "24",
        "--repeat",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    // The files.
    for f in [
        "study.csv",
        "summary.md",
        "reference.png",
        "default.png",
        "diff-default.png",
    ] {
        assert!(out.join(f).is_file(), "{f} is written");
    }
    for knob in KNOBS {
        let plot = image::open(out.join(format!("plot-{knob}.png")))
            .unwrap_or_else(|e| panic!("plot-{knob}.png: {e}"));
        assert_eq!((plot.width(), plot.height()), (800, 540));
    }
    let reference = image::open(out.join("reference.png")).unwrap();
    assert_eq!((reference.width(), reference.height()), (40, 24));
    // The tree's worst case (depth 0) differs from the converged tree.
    assert!(out.join("diff-max_depth.png").is_file());
    let leftovers: Vec<_> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    // The CSV: header and one row per setting. --quick: 3 references, depth 0-4 and the
    // default 5, spp 1 and 4, 3 cutoffs, Fresnel 2, shadows 2, quality 3, robust 2, offset
    // (error bound, integer ULPs and two ε) 4, packets 2, backend 2.
    let (header, rows) = read_csv(&out.join("study.csv"));
    assert_eq!(
        header[..6],
        ["knob", "value", "default", "spp", "max_depth", "cutoff"]
    );
    for column in [
        "render_s",
        "load_s",
        "build_s",
        "rays_primary",
        "rays_reflection",
        "rays_refraction",
        "rays_shadow",
        "rmse",
        "max_abs",
        "rel_l2",
        "srgb_diff_frac",
        "iso_rmse",
        "changed_px",
        "darker_px",
        "brighter_px",
    ] {
        assert!(header.iter().any(|h| h == column), "column {column}");
    }
    assert_eq!(rows.len(), 3 + 6 + 2 + 3 + 2 + 3 + 3 + 2 + 4 + 2 + 2);
    let family = |knob: &str| -> Vec<&HashMap<String, String>> {
        rows.iter().filter(|r| r["knob"] == knob).collect()
    };
    let full = family("reference")
        .into_iter()
        .find(|r| r["value"] == "full")
        .expect("the reference's row");
    assert_eq!(num(full, "rmse"), 0.0);
    assert_eq!(num(full, "spp"), 16.0);
    for knob in KNOBS {
        let f = family(knob);
        assert!(!f.is_empty(), "rows of {knob}");
        assert_eq!(
            f.iter().filter(|r| r["default"] == "true").count(),
            1,
            "{knob} has one default row"
        );
        for r in &f {
            assert!(num(r, "render_s") > 0.0);
            assert_eq!(num(r, "rays_primary"), 40.0 * 24.0 * num(r, "spp"));
        }
    }

    // Error falls (or holds) as depth rises: exactly against the converged tree at the same
    // camera rays (deeper trees only add terms), within a hair against the 16-spp reference.
    let depth = family("max_depth");
    assert_eq!(depth.len(), 6);
    for w in depth.windows(2) {
        assert!(num(w[1], "max_depth") > num(w[0], "max_depth"));
        assert!(
            num(w[1], "iso_rmse") <= num(w[0], "iso_rmse") * (1.0 + 1e-6) + 1e-9,
            "tree error rose from depth {} to {}",
            w[0]["max_depth"],
            w[1]["max_depth"]
        );
        assert!(num(w[1], "rmse") <= num(w[0], "rmse") * 1.01 + 1e-9);
        assert!(num(w[1], "iso_max_abs") <= num(w[0], "iso_max_abs") + 1e-6);
    }
    assert!(num(depth[5], "iso_rmse") < num(depth[0], "iso_rmse") / 10.0);
    assert!(num(depth[1], "rays_reflection") > 0.0 && num(depth[0], "rays_reflection") == 0.0);

    // Error against the reference falls as spp rises.
    let spp = family("spp");
    assert_eq!(spp.len(), 2);
    assert!(num(spp[1], "rmse") < num(spp[0], "rmse"));
    assert!(num(spp[1], "srgb_diff_frac") <= num(spp[0], "srgb_diff_frac"));

    // Cutoff: a larger cutoff traces fewer rays and can only add error against the tree.
    let cutoff = family("cutoff");
    for w in cutoff.windows(2) {
        assert!(num(w[1], "cutoff") > num(w[0], "cutoff"));
        assert!(num(w[1], "rays_total") <= num(w[0], "rays_total"));
        assert!(num(w[1], "iso_rmse") + 1e-9 >= num(w[0], "iso_rmse"));
    }

    // Build quality changes time only: the same image.
    for r in family("quality") {
        assert_eq!(num(r, "changed_px"), 0.0, "quality {}", r["value"]);
    }

    // The summary: the sentence on the defaults and a table per knob.
    let md = fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## What the defaults cost and buy"));
    assert!(md.contains("The defaults (max depth 5, 1 spp, cutoff 0.001"));
    assert!(md.contains("## Design"));
    for knob in KNOBS {
        let heading = format!("(`{knob}`)\n");
        let at = md
            .find(&heading)
            .unwrap_or_else(|| panic!("a section for {knob}"));
        let section = &md[at..];
        assert!(section.contains("\n| value | render s |"), "{knob} table");
        assert!(
            section.contains(&format!("](plot-{knob}.png)")),
            "{knob} plot"
        );
    }
    assert!(md.contains("(default) |"));
}

#[test]
fn an_unwritable_report_directory_fails_before_rendering_with_exit_4() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    fs::write(&file, "not a directory").unwrap();
    let out = file.join("report");
    let o = raytree(&["study", "--quick", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("a-file"), "{e}");
    assert!(!e.contains("reference:"), "failed before rendering: {e}");
}

#[test]
fn a_default_beyond_the_reference_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let o = raytree(&[
        "study",
        "--quick",
        "--spp",
        "64",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--reference-spp"));
    assert!(!out.exists(), "nothing is written");
}

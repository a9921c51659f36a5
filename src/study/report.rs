//! The report of `raytree study`: one [`Row`] per rendered setting, the families of rows (one
//! per knob), the CSV, the Markdown summary and the plot of each family.

use std::fmt::Write as _;

use super::plot::{format_number, Plot, Point};
use super::{pareto_front, ImageErrors, PixelChanges};
use crate::render::RayCounts;

/// The `knob` of the reference renders' rows.
pub const REFERENCE_KNOB: &str = "reference";

/// One rendered setting and what it measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The knob its family varies (`max_depth`, `spp`, ...; `reference` for the references).
    pub knob: String,
    /// The knob's value.
    pub value: String,
    /// Every setting equals the default one.
    pub is_default: bool,
    pub spp: u32,
    pub max_depth: u32,
    pub cutoff: f32,
    pub fresnel: bool,
    /// `opaque` or `transmit`.
    pub shadows: String,
    /// BVH quality: `low`, `medium`, `high`.
    pub quality: String,
    pub robust: bool,
    /// The ray offset: `error-bound`, `ulps`, or the naive fixed ε.
    pub offset: String,
    pub packets: bool,
    /// `embree` or `obvhs`.
    pub backend: String,
    /// Render (tracing and shading) wall time: median, fastest and slowest of the runs.
    pub render_s: f64,
    pub render_s_min: f64,
    pub render_s_max: f64,
    /// Runs timed.
    pub runs: usize,
    /// Renders per timed run (short renders are repeated back to back and averaged).
    pub batch: usize,
    /// Scene load time (once per study).
    pub load_s: f64,
    /// BVH build time of this setting's build options (median of the builds).
    pub build_s: f64,
    pub rays: RayCounts,
    /// Errors against the reference render.
    pub vs_reference: ImageErrors,
    /// The name of the family's own reference: `tree`, `sampling`, `default` or `reference`.
    pub iso_reference: String,
    /// Errors against the family's own reference.
    pub vs_iso: ImageErrors,
    /// Pixel changes against the default render.
    pub vs_default: PixelChanges,
}

/// Which number of a row a family's plot and Pareto front use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// RMSE against the reference.
    ReferenceRmse,
    /// RMSE against the family's own reference.
    IsoRmse,
    /// Pixels darker or brighter than the default render by more than 1/255.
    Artefacts,
}

/// What a family's difference image compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiffBasis {
    /// The worst row against the reference.
    Reference,
    /// The worst row against the family's own reference.
    Iso,
}

/// A knob and how its rows are read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Family {
    /// The `knob` column of its rows; also names `plot-<knob>.png` and `diff-<knob>.png`.
    pub knob: &'static str,
    /// Heading in the summary and the plot's title.
    pub title: &'static str,
    /// The y axis of the plot and what the Pareto front minimises (with time).
    pub metric: Metric,
    pub diff: DiffBasis,
    /// The family's own reference (the `iso_reference` of its rows).
    pub iso: &'static str,
}

/// The knobs, in the order of the report.
pub const FAMILIES: &[Family] = &[
    Family {
        knob: "max_depth",
        title: "Max depth",
        metric: Metric::IsoRmse,
        diff: DiffBasis::Iso,
        iso: "tree",
    },
    Family {
        knob: "spp",
        title: "Samples per pixel",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Reference,
        iso: "sampling",
    },
    Family {
        knob: "cutoff",
        title: "Contribution cutoff",
        metric: Metric::IsoRmse,
        diff: DiffBasis::Iso,
        iso: "tree",
    },
    Family {
        knob: "fresnel",
        title: "Fresnel (Schlick) or constant kr, kt",
        metric: Metric::IsoRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "shadows",
        title: "Shadows through transmitting surfaces",
        metric: Metric::IsoRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "environment_lights",
        title: "Environment lights: directions drawn from the map per hit",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Reference,
        iso: "sampling",
    },
    Family {
        knob: "emitter_samples",
        title: "Emitter lights: points drawn on emitting surfaces per hit",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Reference,
        iso: "sampling",
    },
    Family {
        knob: "shading",
        title: "Shading of glTF materials: the glTF BRDF or the seed's Phong mapping",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "quality",
        title: "BVH build quality",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "robust",
        title: "Embree robust mode",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "offset",
        title: "Ray offset: error bound, 256 ULPs or naive fixed epsilon",
        metric: Metric::Artefacts,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "packets",
        title: "Camera-ray packets",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
    Family {
        knob: "backend",
        title: "BVH backend",
        metric: Metric::ReferenceRmse,
        diff: DiffBasis::Iso,
        iso: "default",
    },
];

impl Family {
    /// The family called `knob`.
    pub fn get(knob: &str) -> Option<&'static Family> {
        FAMILIES.iter().find(|f| f.knob == knob)
    }

    /// The y-axis label of its plot.
    pub fn metric_label(&self) -> String {
        match self.metric {
            Metric::ReferenceRmse => "RMSE vs reference".into(),
            Metric::IsoRmse if self.iso == "default" => "RMSE vs default render".into(),
            Metric::IsoRmse => format!("RMSE vs {} reference", self.iso),
            Metric::Artefacts => "acne + leak pixels".into(),
        }
    }
}

impl Row {
    /// The value of `metric` for this row.
    pub fn metric(&self, metric: Metric) -> f64 {
        match metric {
            Metric::ReferenceRmse => self.vs_reference.rmse,
            Metric::IsoRmse => self.vs_iso.rmse,
            Metric::Artefacts => (self.vs_default.darker + self.vs_default.brighter) as f64,
        }
    }
}

/// The CSV columns, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "knob",
    "value",
    "default",
    "spp",
    "max_depth",
    "cutoff",
    "fresnel",
    "shadows",
    "quality",
    "robust",
    "offset",
    "packets",
    "backend",
    "render_s",
    "render_s_min",
    "render_s_max",
    "runs",
    "batch",
    "load_s",
    "build_s",
    "rays_primary",
    "rays_reflection",
    "rays_refraction",
    "rays_shadow",
    "rays_total",
    "mrays_per_s",
    "rmse",
    "max_abs",
    "rel_l2",
    "srgb_diff_frac",
    "iso_reference",
    "iso_rmse",
    "iso_max_abs",
    "iso_rel_l2",
    "iso_srgb_diff_frac",
    "changed_px",
    "darker_px",
    "brighter_px",
];

/// The CSV: a header of [`CSV_COLUMNS`] and one line per row.
pub fn csv(rows: &[Row]) -> String {
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    let e = |v: f64| format!("{v:.6e}");
    for r in rows {
        let fields = [
            r.knob.clone(),
            r.value.clone(),
            r.is_default.to_string(),
            r.spp.to_string(),
            r.max_depth.to_string(),
            r.cutoff.to_string(),
            r.fresnel.to_string(),
            r.shadows.clone(),
            r.quality.clone(),
            r.robust.to_string(),
            r.offset.clone(),
            r.packets.to_string(),
            r.backend.clone(),
            format!("{:.6}", r.render_s),
            format!("{:.6}", r.render_s_min),
            format!("{:.6}", r.render_s_max),
            r.runs.to_string(),
            r.batch.to_string(),
            format!("{:.6}", r.load_s),
            format!("{:.6}", r.build_s),
            r.rays.primary.to_string(),
            r.rays.reflection.to_string(),
            r.rays.refraction.to_string(),
            r.rays.shadow.to_string(),
            r.rays.total().to_string(),
            format!("{:.3}", r.rays.total() as f64 / r.render_s.max(1e-9) / 1e6),
            e(r.vs_reference.rmse),
            e(r.vs_reference.max_abs),
            e(r.vs_reference.rel_l2),
            format!("{:.6}", r.vs_reference.srgb_diff_frac),
            r.iso_reference.clone(),
            e(r.vs_iso.rmse),
            e(r.vs_iso.max_abs),
            e(r.vs_iso.rel_l2),
            format!("{:.6}", r.vs_iso.srgb_diff_frac),
            r.vs_default.changed.to_string(),
            r.vs_default.darker.to_string(),
            r.vs_default.brighter.to_string(),
        ];
        let quoted: Vec<String> = fields.iter().map(|f| csv_field(f)).collect();
        out.push_str(&quoted.join(","));
        out.push('\n');
    }
    out
}

fn csv_field(f: &str) -> String {
    if f.contains([',', '"', '\n']) {
        format!("\"{}\"", f.replace('"', "\"\""))
    } else {
        f.to_string()
    }
}

/// The plot of `family` over its rows.
pub fn family_plot(family: &Family, rows: &[&Row]) -> Plot {
    Plot {
        title: family.title.to_string(),
        x_label: "render time (s, median)".into(),
        y_label: family.metric_label(),
        points: rows
            .iter()
            .map(|r| Point {
                x: r.render_s,
                y: r.metric(family.metric),
                label: r.value.clone(),
                is_default: r.is_default,
            })
            .collect(),
    }
}

/// Facts about the study that the summary states.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyInfo {
    /// Scene file or the built-in scene's name.
    pub scene: String,
    pub triangles: usize,
    pub width: u32,
    pub height: u32,
    /// Render threads.
    pub threads: usize,
    /// Timed runs per setting.
    pub repeat: usize,
    /// e.g. `embree 3.13.5`.
    pub backend: String,
    /// The default settings, in words.
    pub defaults: String,
    /// The reference's settings, in words.
    pub reference: String,
    pub reference_spp: u32,
    pub reference_depth: u32,
    /// The command line that made the study.
    pub command: String,
    /// Files written besides the CSV and the summary (names in the directory).
    pub images: Vec<String>,
    /// Notes that the command adds (e.g. a knob that was skipped).
    pub notes: Vec<String>,
}

fn sci(v: f64) -> String {
    format_number(v)
}

fn pct(v: f64) -> String {
    let p = v * 100.0;
    if p == 0.0 {
        "0 %".into()
    } else if p < 0.01 {
        "<0.01 %".into()
    } else if p < 10.0 {
        format!("{p:.2} %")
    } else {
        format!("{p:.1} %")
    }
}

fn rays_k(n: u64) -> String {
    if n >= 10_000_000 {
        format!("{:.1}M", n as f64 / 1e6)
    } else if n >= 10_000 {
        format!("{:.0}k", n as f64 / 1e3)
    } else {
        n.to_string()
    }
}

/// The rows of `knob`, in their order.
pub fn family_rows<'a>(rows: &'a [Row], knob: &str) -> Vec<&'a Row> {
    rows.iter().filter(|r| r.knob == knob).collect()
}

/// The row of the reference named `name` (`full`, `tree`, `sampling`).
fn reference_row<'a>(rows: &'a [Row], name: &str) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.knob == REFERENCE_KNOB && r.value == name)
}

/// The sentence on what the default settings cost and buy.
pub fn defaults_sentence(info: &StudyInfo, rows: &[Row]) -> String {
    let Some(d) = rows
        .iter()
        .find(|r| r.is_default && r.knob != REFERENCE_KNOB)
    else {
        return "No default setting was rendered.".into();
    };
    let mut s = String::new();
    let r = reference_row(rows, "full");
    let _ = write!(
        s,
        "The defaults ({}) cost {} s of render time at {}×{}",
        info.defaults,
        sci(d.render_s),
        info.width,
        info.height
    );
    if let Some(r) = r {
        let _ = write!(
            s,
            ", 1/{:.0} of the reference's {} s with 1/{:.0} of its rays,",
            r.render_s / d.render_s.max(1e-12),
            sci(r.render_s),
            r.rays.total() as f64 / d.rays.total().max(1) as f64
        );
    }
    let _ = write!(
        s,
        " and buy an image within RMSE {} of the reference ({} of its pixels off by more than 1/255 in the 8-bit preview, max |Δ| {})",
        sci(d.vs_reference.rmse),
        pct(d.vs_reference.srgb_diff_frac),
        sci(d.vs_reference.max_abs)
    );
    let tree = family_rows(rows, "max_depth")
        .into_iter()
        .find(|r| r.is_default)
        .map(|r| r.vs_iso);
    let sampling = family_rows(rows, "spp")
        .into_iter()
        .find(|r| r.is_default)
        .map(|r| r.vs_iso);
    if let (Some(t), Some(sm)) = (tree, sampling) {
        let _ = write!(
            s,
            ": the tree's truncation by depth and cutoff accounts for RMSE {} ({} of pixels visibly off), the sampling of {} spp for RMSE {} ({})",
            sci(t.rmse),
            pct(t.srgb_diff_frac),
            d.spp,
            sci(sm.rmse),
            pct(sm.srgb_diff_frac)
        );
        let better = family_rows(rows, "spp")
            .into_iter()
            .filter(|r| r.spp > d.spp)
            .min_by_key(|r| r.spp);
        if let Some(b) = better {
            let _ = write!(
                s,
                "; {} spp would cut the error to RMSE {} for {} s ({:.1}× the time)",
                b.spp,
                sci(b.vs_reference.rmse),
                sci(b.render_s),
                b.render_s / d.render_s.max(1e-12)
            );
        }
    }
    s.push('.');
    s
}

/// A note on what the rows of `family` show, from their numbers.
fn family_note(family: &Family, rows: &[&Row]) -> String {
    let default = rows.iter().find(|r| r.is_default);
    match family.knob {
        "max_depth" | "cutoff" => {
            let mut n = String::from(
                "Errors against the `tree` reference (same camera rays, max depth and cutoff at their most accurate) isolate the tree's truncation from aliasing; every level and every traced branch only adds non-negative terms, so this error can only fall as depth rises or the cutoff falls.",
            );
            let monotone = |key: fn(&Row) -> f64| {
                let mut v: Vec<&&Row> = rows.iter().collect();
                v.sort_by(|a, b| key(a).total_cmp(&key(b)));
                v.windows(2)
                    .all(|w| w[1].vs_iso.rmse <= w[0].vs_iso.rmse * (1.0 + 1e-9) + 1e-12)
            };
            let ok = if family.knob == "max_depth" {
                monotone(|r| f64::from(r.max_depth))
            } else {
                monotone(|r| -f64::from(r.cutoff))
            };
            let _ = write!(
                n,
                " Measured: {}.",
                if ok {
                    "it does (monotone)"
                } else {
                    "NOT monotone — see the table"
                }
            );
            if family.knob == "max_depth" {
                if let (Some(d), Some(deep)) = (default, rows.iter().max_by_key(|r| r.max_depth)) {
                    if deep.max_depth > d.max_depth && deep.rays == d.rays {
                        let _ = write!(
                            n,
                            " Max depth {} traces exactly the rays of the default {}: every branch ends by depth {} here (on a surface that neither reflects nor transmits, leaving the scene, or under the cutoff), so deeper trees change nothing.",
                            deep.max_depth, d.max_depth, d.max_depth
                        );
                    } else if deep.max_depth > d.max_depth {
                        let more = deep.rays.total() as f64 / d.rays.total().max(1) as f64 - 1.0;
                        let _ = write!(
                            n,
                            " Max depth {} traces {} more rays than the default {} (render time {:.2}×) for a tree error of RMSE {} instead of {}.",
                            deep.max_depth,
                            pct(more),
                            d.max_depth,
                            deep.render_s / d.render_s.max(1e-12),
                            sci(deep.vs_iso.rmse),
                            sci(d.vs_iso.rmse)
                        );
                    }
                }
                if let Some(r) = rows
                    .iter()
                    .filter(|r| r.vs_iso.srgb_diff_frac < 0.001)
                    .min_by_key(|r| r.max_depth)
                {
                    let _ = write!(
                        n,
                        " From depth {} on, fewer than 0.1 % of the pixels differ visibly from the converged tree.",
                        r.max_depth
                    );
                }
            } else if let (Some(d), Some(zero)) =
                (default, rows.iter().find(|r| r.cutoff == 0.0))
            {
                let saved = 1.0 - d.rays.total() as f64 / zero.rays.total().max(1) as f64;
                let _ = write!(
                    n,
                    " The default cutoff {} traces {} fewer rays than cutoff 0 (render time {:.2}×)",
                    d.cutoff,
                    pct(saved),
                    d.render_s / zero.render_s.max(1e-12),
                );
                if zero.vs_default.changed == 0 {
                    n.push_str(" and not one pixel differs.");
                } else {
                    let _ = write!(
                        n,
                        " for a tree error of RMSE {} instead of {} ({} pixels differ, {} visibly).",
                        sci(d.vs_iso.rmse),
                        sci(zero.vs_iso.rmse),
                        zero.vs_default.changed,
                        zero.vs_default.darker + zero.vs_default.brighter
                    );
                }
            }
            n
        }
        "spp" => {
            let mut n = String::from(
                "Errors against the reference mix in the aliasing of few samples per pixel (expected: it is most of the error at 1 spp). The `sampling` reference is the default tree at the reference's spp, so the iso columns are sampling error alone.",
            );
            let pts: Vec<&&Row> = rows.iter().filter(|r| r.vs_reference.rmse > 0.0).collect();
            if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
                if b.spp > a.spp {
                    let k = -(b.vs_reference.rmse / a.vs_reference.rmse).ln()
                        / (f64::from(b.spp) / f64::from(a.spp)).ln();
                    let _ = write!(
                        n,
                        " From {} to {} spp the RMSE falls as spp^-{:.2} (stratified sampling of edges converges near spp^-0.75; noise alone would be spp^-0.5), while time grows {:.1}×.",
                        a.spp,
                        b.spp,
                        k,
                        b.render_s / a.render_s.max(1e-12)
                    );
                }
            }
            n
        }
        "fresnel" | "shadows" => {
            let mut n = String::from(
                "A model choice, not an accuracy knob: the reference uses the default model, so the iso columns (against the default render) measure how much the choice changes the image.",
            );
            if let Some(other) = rows.iter().find(|r| !r.is_default) {
                let _ = write!(
                    n,
                    " `{}` changes {} of the pixels visibly (RMSE {}) at {:.2}× the default's time.",
                    other.value,
                    pct(other.vs_iso.srgb_diff_frac),
                    sci(other.vs_iso.rmse),
                    other.render_s / default.map_or(other.render_s, |d| d.render_s).max(1e-12)
                );
                if family.knob == "shadows" && other.vs_default.changed == 0 {
                    n.push_str(" The scene has no transmitting surface the shadow rays could cross, so nothing changes.");
                }
            }
            n
        }
        "quality" => {
            let same = rows.iter().all(|r| r.vs_default.changed == 0);
            let mut n = if same {
                String::from(
                    "Time only: every build quality gives the identical image (verified: 0 pixels differ from the default render).",
                )
            } else {
                let worst = rows.iter().map(|r| r.vs_default.changed).max().unwrap_or(0);
                format!(
                    "Not time only here: up to {worst} pixels differ between build qualities (hits on coincident or edge-shared triangles resolved in a different order)."
                )
            };
            n.push_str(" Build time is the BVH's; render time differences are what the tree quality buys.");
            n
        }
        "robust" => {
            let mut n = String::new();
            let base_robust = default.is_some_and(|d| d.robust);
            if let Some(other) = rows.iter().find(|r| r.robust != base_robust) {
                let c = other.vs_default;
                let visible = c.darker + c.brighter;
                let _ = write!(
                    n,
                    "Robust `{}` changes {} pixels, {} of them visibly ({} darker, {} brighter), max |Δ| {}, at {:.2}× the time. Embree's robust mode makes the ray–triangle test watertight and computes distances and barycentrics differently, so hit points move by a few ULPs: that is every invisible change.",
                    other.value,
                    c.changed,
                    visible,
                    c.darker,
                    c.brighter,
                    sci(other.vs_iso.max_abs),
                    other.render_s / default.map_or(other.render_s, |d| d.render_s).max(1e-12)
                );
                if visible > 0 {
                    n.push_str(" The visible ones are rays that meet an edge or vertex shared by two triangles, which the fast test can let slip through both (a crack), so they see what lies behind.");
                } else {
                    n.push_str(" No ray slips through a crack between triangles in the fast test here: on this scene and view robust mode buys nothing visible.");
                }
            } else {
                n.push_str("Not measured (this backend has no robust mode).");
            }
            n
        }
        "offset" => {
            let mut n = String::from(
                "Spawned rays (shadow, reflection, refraction) leave their surface along the geometric normal by the default error-bound offset (a bound on the hit point's rounding error and on Embree's plane test: a few ULPs of the coordinates), by Wächter & Binder's 256 integer ULPs of each coordinate (`ulps`: safe, but ~100× larger, which far from the origin moves contact shadows), or by a naive fixed ε in world units. Darker pixels are self-shadowing acne (an offset below the rounding error of the hit point: the ray re-hits its own surface), brighter ones light leaking past nearby occluders (an offset too large: the ray starts beyond them). Hit points are interpolated from the triangle's vertices, not computed as o + t·d, so they lie within a few ULPs of the surface and a tiny ε mostly suffices at this scale; ε = 0 shows the acne every renderer without an offset has.",
            );
            for r in rows.iter().filter(|r| !r.is_default) {
                let name = if r.value == "ulps" { "256 ULPs" } else { "ε =" };
                let value = if r.value == "ulps" { "" } else { r.value.as_str() };
                let _ = write!(
                    n,
                    " {name}{}{value}: {} darker, {} brighter;",
                    if value.is_empty() { "" } else { " " },
                    r.vs_default.darker,
                    r.vs_default.brighter
                );
            }
            if n.ends_with(';') {
                n.pop();
                n.push('.');
            }
            n
        }
        "packets" => String::from(
            "Time only: camera rays in 8-wide Embree packets or one by one give the same hits (the image is compared against the default render).",
        ),
        "backend" => String::from(
            "Embree against the pure-Rust obvhs CWBVH (instances flattened, no packets): build and render time; the iso columns show whether the images agree.",
        ),
        _ => String::new(),
    }
}

/// The Markdown summary: setup, the design of the references, the sentence on the defaults,
/// then a table, a note and the plot per knob.
pub fn summary(info: &StudyInfo, rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# raytree study: {}\n", info.scene);
    let _ = writeln!(
        s,
        "{} triangles, {}×{} pixels, {} render threads, {}; every time is the median of {} timed run(s) after a first run that makes the image (render: tracing and shading; the scene's load and each BVH build are timed apart). A run of a setting that renders in under 50 ms renders it several times back to back and counts the mean (the CSV's `batch`); the passes over the settings are interleaved, so a change of the machine's load falls on all of them alike.\n",
        info.triangles, info.width, info.height, info.threads, info.backend, info.repeat
    );
    let _ = writeln!(s, "Command: `{}`\n", info.command);
    let _ = writeln!(s, "## What the defaults cost and buy\n");
    let _ = writeln!(s, "{}\n", defaults_sentence(info, rows));
    let _ = writeln!(s, "## Design\n");
    let _ = writeln!(
        s,
        "Each knob is swept alone from the defaults ({}). Every row is compared with up to three images:\n",
        info.defaults
    );
    let _ = writeln!(
        s,
        "- **reference** ({}): the most accurate render. The `RMSE`, `max abs`, `rel L2` and `sRGB >1/255` columns are against it. Rows at few samples per pixel carry its aliasing in every error; that is expected and is most of their error.",
        info.reference
    );
    let _ = writeln!(
        s,
        "- **own reference** (`iso` columns), per family: `tree` = max depth {}, cutoff 0 at the defaults' spp — the same camera rays (sample positions depend only on pixel and sample index), so depth and cutoff errors are free of aliasing; `sampling` = the default tree at {} spp, so spp errors are sampling error alone; `default` = the default render, for model choices (Fresnel, shadows) and time knobs, where the iso columns say how much the knob changes the image.",
        info.reference_depth, info.reference_spp
    );
    let _ = writeln!(
        s,
        "- **default render**: `changed px` counts pixels whose colour differs at all; `darker`/`brighter` those that differ by more than 1/255 in the preview, split by luminance.\n"
    );
    let _ = writeln!(
        s,
        "Errors are in linear RGB over all pixels and channels; rel L2 = ‖image − ref‖₂/‖ref‖₂. The Pareto front (time against the plotted error) is marked ✓ in the tables and red in the plots. References are timed once.\n"
    );
    if let Some(d) = rows
        .iter()
        .find(|r| r.is_default && r.knob != REFERENCE_KNOB)
    {
        if d.runs > 1 && d.render_s > 0.0 {
            let _ = writeln!(
                s,
                "Timing noise: the default setting's {} runs took {} to {} s, ±{:.1} % around their median; time differences within that are noise, and the Pareto front can pick them up. The CSV has every row's fastest and slowest run.\n",
                d.runs,
                sci(d.render_s_min),
                sci(d.render_s_max),
                50.0 * (d.render_s_max - d.render_s_min) / d.render_s
            );
        }
    }
    for note in &info.notes {
        let _ = writeln!(s, "Note: {note}\n");
    }
    let refs: Vec<&Row> = rows.iter().filter(|r| r.knob == REFERENCE_KNOB).collect();
    if !refs.is_empty() {
        let _ = writeln!(s, "## References\n");
        let _ = writeln!(
            s,
            "| reference | spp | max depth | cutoff | render s | rays | RMSE vs reference | sRGB >1/255 |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|");
        for r in refs {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.value,
                r.spp,
                r.max_depth,
                r.cutoff,
                sci(r.render_s),
                rays_k(r.rays.total()),
                sci(r.vs_reference.rmse),
                pct(r.vs_reference.srgb_diff_frac)
            );
        }
        s.push('\n');
    }
    for family in FAMILIES {
        let fr = family_rows(rows, family.knob);
        if fr.is_empty() {
            continue;
        }
        let default_time = fr
            .iter()
            .find(|r| r.is_default)
            .map(|r| r.render_s)
            .unwrap_or(fr[0].render_s);
        let points: Vec<(f64, f64)> = fr
            .iter()
            .map(|r| (r.render_s, r.metric(family.metric)))
            .collect();
        let front = pareto_front(&points);
        let _ = writeln!(s, "## {} (`{}`)\n", family.title, family.knob);
        let _ = writeln!(
            s,
            "| value | render s | × default | build s | rays: primary / reflection / refraction / shadow | RMSE | max abs | rel L2 | sRGB >1/255 | RMSE vs {} | sRGB >1/255 vs {} | changed px (darker / brighter) | Pareto |",
            family.iso, family.iso
        );
        let _ = writeln!(
            s,
            "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|:---:|"
        );
        for (r, on) in fr.iter().zip(&front) {
            let _ = writeln!(
                s,
                "| {}{} | {} | {:.2} | {} | {} / {} / {} / {} | {} | {} | {} | {} | {} | {} | {} ({} / {}) | {} |",
                r.value,
                if r.is_default { " (default)" } else { "" },
                sci(r.render_s),
                r.render_s / default_time.max(1e-12),
                sci(r.build_s),
                rays_k(r.rays.primary),
                rays_k(r.rays.reflection),
                rays_k(r.rays.refraction),
                rays_k(r.rays.shadow),
                sci(r.vs_reference.rmse),
                sci(r.vs_reference.max_abs),
                sci(r.vs_reference.rel_l2),
                pct(r.vs_reference.srgb_diff_frac),
                sci(r.vs_iso.rmse),
                pct(r.vs_iso.srgb_diff_frac),
                r.vs_default.changed,
                r.vs_default.darker,
                r.vs_default.brighter,
                if *on { "✓" } else { "" }
            );
        }
        let _ = writeln!(s, "\n{}\n", family_note(family, &fr));
        let plot = format!("plot-{}.png", family.knob);
        if info.images.contains(&plot) {
            let _ = writeln!(
                s,
                "![{}: {} against time]({plot})",
                family.title,
                family.metric_label()
            );
        }
        let diff = format!("diff-{}.png", family.knob);
        if info.images.contains(&diff) {
            let _ = writeln!(
                s,
                " Worst case: [{diff}]({diff}) (|Δ| of the row with the largest plotted error against {})",
                match family.diff {
                    DiffBasis::Reference => "the reference",
                    DiffBasis::Iso => family.iso,
                }
            );
        } else if family.diff == DiffBasis::Iso {
            let _ = writeln!(
                s,
                " No difference image: no row differs from {}.",
                family.iso
            );
        }
        s.push('\n');
    }
    let _ = writeln!(s, "## Files\n");
    let _ = writeln!(
        s,
        "`study.csv` (every row and measure), this summary, `reference.png` (the reference's sRGB preview), `default.png` (the default render), `diff-default.png` (defaults against the reference), a `plot-<knob>.png` per knob and the `diff-<knob>.png` worst-case difference images (black = equal, dark red → white up to the largest |Δ|, square-root scale)."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(knob: &str, value: &str, t: f64, e: f64) -> Row {
        Row {
            knob: knob.into(),
            value: value.into(),
            is_default: value == "5",
            spp: 1,
            max_depth: value.parse().unwrap_or(5),
            cutoff: 1e-3,
            fresnel: false,
            shadows: "opaque".into(),
            quality: "medium".into(),
            robust: false,
            offset: "error-bound".into(),
            packets: true,
            backend: "embree".into(),
            render_s: t,
            render_s_min: t,
            render_s_max: t,
            runs: 3,
            batch: 1,
            load_s: 0.01,
            build_s: 0.02,
            rays: RayCounts {
                primary: 100,
                reflection: 10,
                refraction: 5,
                shadow: 200,
            },
            vs_reference: ImageErrors {
                rmse: e,
                max_abs: e * 10.0,
                rel_l2: e,
                srgb_diff_frac: 0.5,
            },
            iso_reference: "tree".into(),
            vs_iso: ImageErrors {
                rmse: e / 2.0,
                ..Default::default()
            },
            vs_default: PixelChanges::default(),
        }
    }

    #[test]
    fn csv_has_a_line_per_row() {
        let rows = [
            row("max_depth", "0", 0.1, 0.3),
            row("max_depth", "5", 0.2, 0.1),
        ];
        let text = csv(&rows);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), CSV_COLUMNS.len());
        assert_eq!(lines[2].split(',').count(), CSV_COLUMNS.len());
        assert!(lines[2].starts_with("max_depth,5,true,"));
        assert_eq!(csv_field("a,b"), "\"a,b\"");
    }

    #[test]
    fn summary_has_a_table_per_family() {
        let rows = [
            row("max_depth", "0", 0.1, 0.3),
            row("max_depth", "5", 0.2, 0.1),
            row("spp", "5", 0.2, 0.1),
        ];
        let info = StudyInfo {
            scene: "s".into(),
            triangles: 2,
            width: 4,
            height: 3,
            threads: 2,
            repeat: 3,
            backend: "embree".into(),
            defaults: "max depth 5".into(),
            reference: "max depth 16".into(),
            reference_spp: 256,
            reference_depth: 16,
            command: "raytree study".into(),
            images: vec!["plot-max_depth.png".into()],
            notes: vec![],
        };
        let md = summary(&info, &rows);
        assert!(md.contains("## Max depth (`max_depth`)"));
        assert!(md.contains("## Samples per pixel (`spp`)"));
        assert!(md.contains("![Max depth"));
        assert!(!md.contains("## Contribution cutoff"));
        assert!(md.contains("| 5 (default) |"));
    }
}

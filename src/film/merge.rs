//! Joining the parts of one render (tiles or crops, each an EXR whose data window is its part
//! of the frame) into the full frame: what a render farm's last job runs.
//!
//! The parts must carry the same [`JOB_ATTRIBUTE`] (the renderer writes a digest of the scene,
//! the options and the frame), the same display window, parts and channels, and their data
//! windows must cover the frame exactly once. Every channel's samples are copied as they are
//! (f16, f32 and u32 alike) and the file is written through the renderer's own writer, so the
//! pixels are bit for bit those of a single-process render. Header attributes come from the
//! first part, except: the ray counts and times below are summed over the parts, Cryptomatte
//! manifests are the union of the parts' (a single render lists the names present in the
//! frame, which are those present in some part), [`PART_ATTRIBUTES`] are dropped and
//! `raytreeParts` gives the number of parts.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use ::exr::meta::attribute::{ChannelDescription, SampleType, Text};
use ::exr::prelude::{AttributeValue, Compression, FlatSamples, LayerAttributes};

use super::channels::{Channel, Data, Kind};
use super::exr::{utf8_text, write_parts, PartChannels, Source};
use super::{ExrCompression, FilmError, Window, MAX_PIXELS};

/// The header attribute naming the render a part belongs to.
pub const JOB_ATTRIBUTE: &str = "raytreeJob";

/// The header attribute naming what traced the rays (BVH library, version, Embree's kernel
/// family), which the job id includes: a merge names it when parts differ by it.
pub const KERNELS_ATTRIBUTE: &str = "raytreeKernels";

/// Attributes that describe one part (which tile or crop it is, the job it is a part of); a
/// merge drops them, as the full frame is no part.
pub const PART_ATTRIBUTES: [&str; 3] = ["raytreeTile", "raytreeCrop", JOB_ATTRIBUTE];

/// Text attributes holding whole numbers that a merge sums: the ray counts.
const SUMMED_COUNTS: [&str; 4] = [
    "raytreePrimaryRays",
    "raytreeReflectionRays",
    "raytreeRefractionRays",
    "raytreeShadowRays",
];

/// Text attributes holding seconds that a merge sums (the farm's total work).
const SUMMED_SECONDS: [&str; 2] = ["raytreeLoadSeconds", "raytreeBuildSeconds"];

/// Why parts could not be merged. Every variant names the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A part cannot be read as OpenEXR.
    #[error("{path}: cannot read OpenEXR: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: ::exr::error::Error,
    },
    /// A part is not a raytree render part (no job attribute, deep or tiled data, …).
    #[error("{path}: not a part of a raytree render: {problem}")]
    NotAPart { path: PathBuf, problem: String },
    /// A part belongs to a different render than the first.
    #[error("{path}: belongs to another render than {first}: {difference}")]
    Foreign {
        path: PathBuf,
        first: PathBuf,
        difference: String,
    },
    /// Two parts hold some of the same pixels.
    #[error("{path}: its pixels {window} overlap those of {other} ({other_window})")]
    Overlap {
        path: PathBuf,
        window: Window,
        other: PathBuf,
        other_window: Window,
    },
    /// Some pixels are in no part.
    #[error("no part holds pixel {x},{y} of the {width}×{height} frame (a tile missing?); the parts hold: {held}")]
    Gap {
        x: u32,
        y: u32,
        width: u32,
        height: u32,
        held: String,
    },
    /// The frame's channels cannot be held in memory.
    #[error("cannot allocate the {width}×{height} frame's {channels} channels")]
    OutOfMemory {
        width: u32,
        height: u32,
        channels: usize,
    },
    /// Writing the merged file failed.
    #[error(transparent)]
    Write(#[from] FilmError),
}

/// What a merge did.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeSummary {
    /// Parts merged.
    pub parts: usize,
    /// The frame's size.
    pub width: u32,
    pub height: u32,
    /// Channels of the file (over all its parts).
    pub channels: usize,
}

/// A file part's name and channels (name, sample type), sorted by name.
type PartLayout = (Option<String>, Vec<(String, SampleType)>);

/// What a part's header says, checked.
struct PartHeader {
    path: PathBuf,
    window: Window,
    job: String,
    /// [`KERNELS_ATTRIBUTE`], if the part has it.
    kernels: Option<String>,
    display: (u32, u32),
    compression: ExrCompression,
    /// Per file part: its name and channels (name, sample type), sorted by name.
    layout: Vec<PartLayout>,
}

/// Merges `parts` into `output` (written atomically); see the [module documentation](self).
pub fn merge_exr(parts: &[PathBuf], output: &Path) -> Result<MergeSummary, MergeError> {
    let headers: Vec<PartHeader> = parts
        .iter()
        .map(|p| read_header(p))
        .collect::<Result<_, _>>()?;
    let Some(first) = headers.first() else {
        return Err(MergeError::NotAPart {
            path: output.to_path_buf(),
            problem: "no parts given".into(),
        });
    };
    for h in &headers[1..] {
        check_same_render(first, h)?;
    }
    let (width, height) = first.display;
    check_coverage(&headers)?;
    for h in &headers {
        check_plausible(h)?;
    }

    // The full frame's samples, part by part of the file, channel by channel.
    let n = width as usize * height as usize;
    let mut frames: Vec<Vec<FlatSamples>> = Vec::new();
    for (_, channels) in &first.layout {
        let mut part = Vec::new();
        for &(_, t) in channels {
            part.push(zeros(t, n).ok_or_else(|| MergeError::OutOfMemory {
                width,
                height,
                channels: first.layout.iter().map(|(_, c)| c.len()).sum(),
            })?);
        }
        frames.push(part);
    }
    let mut attributes: Option<LayerAttributes> = None;
    let mut sums = Sums::default();
    for h in &headers {
        let image = ::exr::prelude::read_all_flat_layers_from_file(&h.path).map_err(|source| {
            MergeError::Read {
                path: h.path.clone(),
                source,
            }
        })?;
        for (layer, frame) in image.layer_data.iter().zip(&mut frames) {
            for (channel, full) in layer.channel_data.list.iter().zip(frame.iter_mut()) {
                copy_window(&channel.sample_data, h.window, full, width as usize);
            }
        }
        let Some(own) = image.layer_data.first().map(|l| &l.attributes) else {
            continue;
        };
        sums.add(own, &h.path)?;
        if attributes.is_none() {
            attributes = Some(own.clone());
        }
    }
    let mut attributes = attributes.unwrap_or_default();
    sums.apply(&mut attributes, headers.len());

    let parts_out: Vec<PartChannels<'_>> = first
        .layout
        .iter()
        .zip(&frames)
        .map(|((name, channels), samples)| {
            let list = channels
                .iter()
                .zip(samples)
                .map(|((channel, _), s)| Channel {
                    name: channel.clone(),
                    kind: Kind::of(s),
                    data: Data::Flat(s),
                })
                .collect();
            (name.clone(), list)
        })
        .collect();
    let source = Source {
        pixels: &[],
        display: (width, height),
        window: Window::full(width, height),
    };
    write_parts(output, &source, &parts_out, first.compression, attributes)?;
    Ok(MergeSummary {
        parts: headers.len(),
        width,
        height,
        channels: first.layout.iter().map(|(_, c)| c.len()).sum(),
    })
}

/// A header text as UTF-8 (the `exr` crate's `Display` reads bytes as Latin-1).
fn text(t: &Text) -> String {
    String::from_utf8_lossy(t.bytes()).into_owned()
}

/// Reads and checks the header of the part at `path`.
fn read_header(path: &Path) -> Result<PartHeader, MergeError> {
    let not_a_part = |problem: String| MergeError::NotAPart {
        path: path.to_path_buf(),
        problem,
    };
    let meta =
        ::exr::meta::MetaData::read_from_file(path, false).map_err(|source| MergeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    let Some(h) = meta.headers.first() else {
        return Err(not_a_part("the file has no parts".into()));
    };
    let job = match h.own_attributes.other.get(&utf8_text(JOB_ATTRIBUTE)) {
        Some(AttributeValue::Text(t)) => text(t),
        _ => {
            return Err(not_a_part(format!(
            "it has no {JOB_ATTRIBUTE} attribute (render it with raytree render --tile or --crop)"
        )))
        }
    };
    let kernels = match h.own_attributes.other.get(&utf8_text(KERNELS_ATTRIBUTE)) {
        Some(AttributeValue::Text(t)) => Some(text(t)),
        _ => None,
    };
    let d = h.shared_attributes.display_window;
    let (dw, dh) = (d.size.0, d.size.1);
    if d.position.0 != 0 || d.position.1 != 0 || dw == 0 || dh == 0 {
        return Err(not_a_part(format!(
            "its display window starts at {},{} (raytree's start at 0,0)",
            d.position.0, d.position.1
        )));
    }
    let (Ok(dw), Ok(dh)) = (u32::try_from(dw), u32::try_from(dh)) else {
        return Err(not_a_part("its display window is too large".into()));
    };
    if u64::from(dw) * u64::from(dh) > MAX_PIXELS {
        return Err(not_a_part(format!(
            "its {dw}×{dh} frame exceeds the limit of {MAX_PIXELS} pixels"
        )));
    }
    let p = h.own_attributes.layer_position;
    let size = h.layer_size;
    let window = (|| {
        let x0 = u32::try_from(p.0).ok()?;
        let y0 = u32::try_from(p.1).ok()?;
        Some(Window {
            x0,
            y0,
            x1: x0.checked_add(u32::try_from(size.0).ok()?)?,
            y1: y0.checked_add(u32::try_from(size.1).ok()?)?,
        })
    })()
    .filter(|w| w.check_inside(dw, dh).is_ok())
    .ok_or_else(|| {
        not_a_part(format!(
            "its data window (at {},{}, {}×{}) is not inside its {dw}×{dh} display window",
            p.0, p.1, size.0, size.1
        ))
    })?;
    let compression = match h.compression {
        Compression::ZIP16 => ExrCompression::Zip,
        Compression::PIZ => ExrCompression::Piz,
        Compression::Uncompressed => ExrCompression::None,
        other => {
            return Err(not_a_part(format!(
                "its compression {other:?} is not one raytree writes"
            )))
        }
    };
    let mut layout = Vec::new();
    for header in meta.headers.iter() {
        if header.deep || !matches!(header.blocks, ::exr::meta::BlockDescription::ScanLines) {
            return Err(not_a_part("it holds deep or tiled data".into()));
        }
        if header.own_attributes.layer_position != p || header.layer_size != size {
            return Err(not_a_part("its parts have different data windows".into()));
        }
        let channels = header
            .channels
            .list
            .iter()
            .map(|c: &ChannelDescription| (text(&c.name), c.sample_type))
            .collect();
        layout.push((
            header.own_attributes.layer_name.as_ref().map(text),
            channels,
        ));
    }
    Ok(PartHeader {
        path: path.to_path_buf(),
        window,
        job,
        kernels,
        display: (dw, dh),
        compression,
        layout,
    })
}

/// Most channels a part may have (raytree writes at most 50).
const MAX_CHANNELS: usize = 256;

/// Most bytes of samples a merge holds for the frame (every AOV of a frame at the film's
/// pixel limit is ~40 GB; this refuses absurd headers before anything is allocated).
const MAX_FRAME_BYTES: u64 = 16 << 30;

/// Whether part `h`'s header can describe its file: the samples it claims fit
/// [`MAX_FRAME_BYTES`] and, for ZIP and uncompressed parts, the file is large enough to hold
/// them (deflate cannot compress more than 1032:1, PIZ's run-length Huffman not beyond a few
/// hundred to one; 4096 is taken), so a forged header is refused before its pixels are
/// allocated.
fn check_plausible(h: &PartHeader) -> Result<(), MergeError> {
    let not_a_part = |problem: String| MergeError::NotAPart {
        path: h.path.clone(),
        problem,
    };
    let channels: Vec<&(String, SampleType)> = h.layout.iter().flat_map(|(_, c)| c).collect();
    if channels.len() > MAX_CHANNELS {
        return Err(not_a_part(format!(
            "it has {} channels (at most {MAX_CHANNELS})",
            channels.len()
        )));
    }
    let per_pixel: u64 = channels
        .iter()
        .map(|(_, t)| match t {
            SampleType::F16 => 2,
            SampleType::F32 | SampleType::U32 => 4,
        })
        .sum();
    let (w, hh) = h.display;
    let frame = per_pixel.saturating_mul(u64::from(w) * u64::from(hh));
    if frame > MAX_FRAME_BYTES {
        return Err(not_a_part(format!(
            "its {w}×{hh} frame of {} channels is {frame} bytes of samples (at most {MAX_FRAME_BYTES})",
            channels.len()
        )));
    }
    let claimed = per_pixel.saturating_mul(h.window.pixel_count());
    let file = std::fs::metadata(&h.path).map_or(0, |m| m.len());
    let ratio = match h.compression {
        ExrCompression::Zip => 1032,
        ExrCompression::None => 1,
        // PIZ's Huffman stage codes a run of up to 255 equal values in a few dozen bits.
        ExrCompression::Piz => 4096,
    };
    if claimed / ratio > file {
        return Err(not_a_part(format!(
            "its header claims {claimed} bytes of samples, which its {file} bytes cannot hold (truncated or forged)"
        )));
    }
    Ok(())
}

/// Whether part `h` belongs to the same render as `first`.
fn check_same_render(first: &PartHeader, h: &PartHeader) -> Result<(), MergeError> {
    let differ = |difference: String| MergeError::Foreign {
        path: h.path.clone(),
        first: first.path.clone(),
        difference,
    };
    if h.display != first.display {
        return Err(differ(format!(
            "its frame is {}×{}, not {}×{}",
            h.display.0, h.display.1, first.display.0, first.display.1
        )));
    }
    if let (Some(a), Some(b)) = (&h.kernels, &first.kernels) {
        if a != b {
            return Err(differ(format!(
                "it was traced by {a}, not {b}, which round differently (pin one kernel family on every node, e.g. RAYTREE_EMBREE_CONFIG=isa=avx2)"
            )));
        }
    }
    if h.job != first.job {
        return Err(differ(format!(
            "its {JOB_ATTRIBUTE} is {}, not {} (another scene, frame or options)",
            h.job, first.job
        )));
    }
    if h.compression != first.compression || h.layout != first.layout {
        return Err(differ(
            "its channels or compression differ (same job: a file edited since?)".into(),
        ));
    }
    Ok(())
}

/// Whether the parts' windows cover the frame exactly once.
fn check_coverage(headers: &[PartHeader]) -> Result<(), MergeError> {
    let overlaps =
        |a: &Window, b: &Window| a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
    // Sorted by position, overlaps are found among neighbours in y quickly enough for
    // thousands of parts.
    let mut order: Vec<usize> = (0..headers.len()).collect();
    order.sort_by_key(|&i| (headers[i].window.y0, headers[i].window.x0));
    for (k, &i) in order.iter().enumerate() {
        let a = &headers[i];
        for &j in &order[k + 1..] {
            let b = &headers[j];
            if b.window.y0 >= a.window.y1 {
                break;
            }
            if overlaps(&a.window, &b.window) {
                let (first, second) = if i < j { (a, b) } else { (b, a) };
                return Err(MergeError::Overlap {
                    path: second.path.clone(),
                    window: second.window,
                    other: first.path.clone(),
                    other_window: first.window,
                });
            }
        }
    }
    let (width, height) = headers[0].display;
    let held: u64 = headers.iter().map(|h| h.window.pixel_count()).sum();
    if held == u64::from(width) * u64::from(height) {
        return Ok(());
    }
    // Disjoint and too few pixels: find one no part holds, row band by row band.
    let mut rows: Vec<u32> = headers
        .iter()
        .flat_map(|h| [h.window.y0, h.window.y1])
        .chain([0, height])
        .collect();
    rows.sort_unstable();
    rows.dedup();
    for &y in &rows[..rows.len() - 1] {
        let mut spans: Vec<(u32, u32)> = headers
            .iter()
            .filter(|h| h.window.y0 <= y && y < h.window.y1)
            .map(|h| (h.window.x0, h.window.x1))
            .collect();
        spans.sort_unstable();
        let mut x = 0;
        for (x0, x1) in spans {
            if x0 > x {
                break;
            }
            x = x.max(x1);
        }
        if x < width {
            let held = headers
                .iter()
                .map(|h| format!("{} {}", h.path.display(), h.window))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(MergeError::Gap {
                x,
                y,
                width,
                height,
                held,
            });
        }
    }
    Ok(())
}

/// `n` zero samples of type `t`; `None` if they cannot be allocated.
fn zeros(t: SampleType, n: usize) -> Option<FlatSamples> {
    fn filled<T: Copy>(value: T, n: usize) -> Option<Vec<T>> {
        let mut v = Vec::new();
        v.try_reserve_exact(n).ok()?;
        v.resize(n, value);
        Some(v)
    }
    Some(match t {
        SampleType::F16 => FlatSamples::F16(filled(::exr::prelude::f16::ZERO, n)?),
        SampleType::F32 => FlatSamples::F32(filled(0.0, n)?),
        SampleType::U32 => FlatSamples::U32(filled(0, n)?),
    })
}

/// Copies a part's samples (its window's rows, row-major) into the frame's.
fn copy_window(part: &FlatSamples, window: Window, full: &mut FlatSamples, width: usize) {
    fn rows<T: Copy>(part: &[T], window: Window, full: &mut [T], width: usize) {
        let w = window.width() as usize;
        for (k, row) in part.chunks_exact(w).enumerate() {
            let start = (window.y0 as usize + k) * width + window.x0 as usize;
            full[start..start + w].copy_from_slice(row);
        }
    }
    match (part, full) {
        (FlatSamples::F16(p), FlatSamples::F16(f)) => rows(p, window, f, width),
        (FlatSamples::F32(p), FlatSamples::F32(f)) => rows(p, window, f, width),
        (FlatSamples::U32(p), FlatSamples::U32(f)) => rows(p, window, f, width),
        // The layouts were checked equal; the reader gives the header's types.
        _ => {}
    }
}

/// The attributes a merge sums or joins over the parts.
#[derive(Default)]
struct Sums {
    counts: HashMap<&'static str, u64>,
    seconds: HashMap<&'static str, f64>,
    render_seconds: Option<f64>,
    /// Cryptomatte manifests by attribute name: name → id.
    manifests: HashMap<String, BTreeMap<String, String>>,
}

impl Sums {
    fn add(&mut self, own: &LayerAttributes, path: &Path) -> Result<(), MergeError> {
        let get = |name: &str| match own.other.get(&utf8_text(name)) {
            Some(AttributeValue::Text(t)) => Some(text(t)),
            _ => None,
        };
        for name in SUMMED_COUNTS {
            if let Some(v) = get(name).and_then(|t| t.parse::<u64>().ok()) {
                let sum = self.counts.entry(name).or_default();
                *sum = sum.saturating_add(v);
            }
        }
        for name in SUMMED_SECONDS {
            if let Some(v) = get(name).and_then(|t| t.parse::<f64>().ok()) {
                *self.seconds.entry(name).or_default() += v;
            }
        }
        if let Some(AttributeValue::F32(s)) = own.other.get(&utf8_text("renderTimeSeconds")) {
            *self.render_seconds.get_or_insert(0.0) += f64::from(*s);
        }
        for (name, value) in &own.other {
            let name = text(name);
            if !(name.starts_with("cryptomatte/") && name.ends_with("/manifest")) {
                continue;
            }
            let AttributeValue::Text(t) = value else {
                continue;
            };
            let entries: BTreeMap<String, String> =
                serde_json::from_str(&text(t)).map_err(|e| MergeError::NotAPart {
                    path: path.to_path_buf(),
                    problem: format!("its {name} is not a JSON object of names: {e}"),
                })?;
            let joined = self.manifests.entry(name.clone()).or_default();
            for (k, v) in entries {
                if let Some(old) = joined.get(&k) {
                    if *old != v {
                        return Err(MergeError::NotAPart {
                            path: path.to_path_buf(),
                            problem: format!(
                                "its {name} gives {k:?} the id {v}, another part {old}"
                            ),
                        });
                    }
                }
                joined.insert(k, v);
            }
        }
        Ok(())
    }

    fn apply(self, attributes: &mut LayerAttributes, parts: usize) {
        let other = &mut attributes.other;
        let set = |other: &mut HashMap<Text, AttributeValue>, name: &str, value: String| {
            other.insert(utf8_text(name), AttributeValue::Text(utf8_text(&value)));
        };
        for (name, v) in self.counts {
            set(other, name, v.to_string());
        }
        for (name, v) in self.seconds {
            set(other, name, format!("{v:.6}"));
        }
        if let Some(s) = self.render_seconds {
            other.insert(
                utf8_text("renderTimeSeconds"),
                AttributeValue::F32(s as f32),
            );
        }
        for (name, entries) in self.manifests {
            // A map of strings always serialises; sorted, as the renderer writes it.
            let json = serde_json::to_string(&entries).unwrap_or_default();
            set(other, &name, json);
        }
        for name in PART_ATTRIBUTES {
            other.remove(&utf8_text(name));
        }
        set(other, "raytreeParts", parts.to_string());
    }
}

//! OpenEXR output of the film for compositing; [`write_exr`] documents the file.

use std::collections::HashMap;
use std::path::Path;

use ::exr::image::write::layers::WritableLayers;
use ::exr::meta::attribute::{Chromaticities, Text};
use ::exr::meta::header::standard_names;
use ::exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Blocks, Compression, Encoding, FlatSamples, Image,
    ImageAttributes, Layer, LayerAttributes, LineOrder, Vec2, WritableImage,
};
use glam::{Mat4, Vec3};

use super::channels::{Channel, Data, Field, Kind};
use super::exr_zip::Part;
use super::{atomic::write_atomic, Film, FilmError, PixelSample, Window};

/// The `software` attribute written into every file.
pub const SOFTWARE: &str = concat!("raytree ", env!("CARGO_PKG_VERSION"));

/// Custom attribute names this module writes itself; [`ExrMetadata::extra`] must not reuse
/// them.
const OWN_ATTRIBUTES: [&str; 3] = ["cameraPosition", "fov", "renderTimeSeconds"];

/// Lossless compression of the pixel data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExrCompression {
    /// zlib over blocks of 16 scan lines (OpenEXR `ZIP_COMPRESSION`): small files, read
    /// everywhere; the usual choice for renders.
    #[default]
    Zip,
    /// Wavelet + Huffman (OpenEXR `PIZ_COMPRESSION`): often smaller for noisy images.
    Piz,
    /// Uncompressed.
    None,
}

impl ExrCompression {
    fn to_exr(self) -> Compression {
        match self {
            ExrCompression::Zip => Compression::ZIP16,
            ExrCompression::Piz => Compression::PIZ,
            ExrCompression::None => Compression::Uncompressed,
        }
    }
}

/// Which AOV layers the file carries besides the beauty (`R G B A`), which it always does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Aovs {
    /// `Z`: camera-space depth (f32).
    pub depth: bool,
    /// `N.X N.Y N.Z`: world-space shading normal.
    pub normal: bool,
    /// `albedo.R albedo.G albedo.B`: diffuse reflectance.
    pub albedo: bool,
    /// `objectId`, `materialId` (u32).
    pub ids: bool,
    /// `treeDepth` (u32): the deepest ray-tree level.
    pub tree: bool,
    /// Cryptomatte `CryptoObject`, `CryptoMaterial`, `CryptoAsset` (3 ranks each, f32).
    pub crypto: bool,
}

impl Aovs {
    /// Every layer.
    pub const ALL: Aovs = Aovs {
        depth: true,
        normal: true,
        albedo: true,
        ids: true,
        tree: true,
        crypto: true,
    };
    /// The beauty alone.
    pub const NONE: Aovs = Aovs {
        depth: false,
        normal: false,
        albedo: false,
        ids: false,
        tree: false,
        crypto: false,
    };

    /// The layers a comma-separated `list` names: `beauty` (always there), `depth`, `normal`,
    /// `albedo`, `ids`, `tree`, `crypto` (or `cryptomatte`), `all`, `none`. An unknown name is an error naming it and the
    /// choices.
    pub fn parse(list: &str) -> Result<Aovs, String> {
        let mut a = Aovs::NONE;
        for name in list.split(',').map(str::trim) {
            match name {
                "beauty" | "none" => {}
                "depth" | "z" | "Z" => a.depth = true,
                "normal" | "N" => a.normal = true,
                "albedo" => a.albedo = true,
                "ids" => a.ids = true,
                "tree" => a.tree = true,
                "crypto" | "cryptomatte" => a.crypto = true,
                "all" => a = Aovs::ALL,
                other => {
                    return Err(format!(
                        "unknown AOV '{other}' (choose from beauty, depth, normal, albedo, ids, \
                         tree, crypto, all, none)"
                    ))
                }
            }
        }
        Ok(a)
    }
}

impl Aovs {
    /// What a render writes unless told otherwise: what a compositor or denoiser takes
    /// without asking — the beauty, `Z`, `N` and `albedo` (the last two f16 unless
    /// [`ExrOptions::float_aovs`]). The u32 `objectId`/`materialId` are superseded for
    /// compositing by Cryptomatte (anti-aliased, read by every package); they, `treeDepth`
    /// (raytree's own diagnostic) and Cryptomatte (36 f32 channels, 4× the write time) are
    /// opt-in.
    pub const DEFAULT: Aovs = Aovs {
        depth: true,
        normal: true,
        albedo: true,
        ids: false,
        tree: false,
        crypto: false,
    };
}

impl Default for Aovs {
    fn default() -> Self {
        Aovs::DEFAULT
    }
}

/// How to encode the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExrOptions {
    /// Store colour, alpha, normals and albedo as f16 (half the size). `Z` stays f32 and
    /// `objectId`, `materialId` and `treeDepth` stay u32 regardless. Values above 65504 become
    /// infinity in f16.
    pub half: bool,
    /// Store normals and albedo as f32 rather than the default f16 (ignored with `half`).
    pub float_aovs: bool,
    /// Compression of the pixel data; ZIP by default.
    pub compression: ExrCompression,
    /// The AOV layers written besides the beauty; [`Aovs::DEFAULT`] by default.
    pub aovs: Aovs,
    /// One part per layer (beauty first) instead of one part with every channel: readers
    /// such as Nuke then load only the parts a script uses.
    pub multipart: bool,
}

/// Header attributes describing how the image was made. Everything is optional; `software`
/// is always written.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExrMetadata {
    /// Eye position in world space, written as `cameraPosition` (v3f).
    pub camera_position: Option<Vec3>,
    /// World-to-camera transform in the renderer's convention (right-handed, camera looking
    /// down −Z, as [`crate::scene::Camera`]; i.e. `camera.world_from_camera.inverse()` with
    /// scale removed). Written as `worldToCamera` (m44f) after conversion to OpenEXR's
    /// convention, whose camera space is left-handed with +Z the viewing direction — so the
    /// camera-space z of a visible point equals its `Z` channel value. Imath's row-vector
    /// layout (translation in elements 12..15) is glam's column-major order, so the 16
    /// floats are `to_cols_array()` of the converted matrix.
    pub world_to_camera: Option<Mat4>,
    /// Vertical field of view in degrees, written as `fov` (f32); `None` for orthographic
    /// cameras.
    pub fov_degrees: Option<f32>,
    /// Wall-clock render time in seconds, written as `renderTimeSeconds` (f32).
    pub render_time_seconds: Option<f32>,
    /// The names of the ids, for Cryptomatte (`None`: `object N`, `material N`, one asset).
    pub crypto_names: Option<super::cryptomatte::CryptoNames>,
    /// Further attributes written as text (`string` type), e.g. settings and ray counts. Names
    /// must be 1–255 bytes without NUL, unique, and not a standard OpenEXR name or one of the
    /// above. Values are stored as UTF-8 bytes.
    pub extra: Vec<(String, String)>,
}

impl ExrMetadata {
    /// Checks that [`ExrMetadata::extra`] can be written; [`write_exr`] does this too, but a
    /// CLI can call it before rendering to fail early.
    pub fn validate(&self) -> Result<(), FilmError> {
        let mut seen = std::collections::HashSet::new();
        for (name, _) in &self.extra {
            let invalid = |problem: &str| FilmError::InvalidMetadata {
                name: name.clone(),
                problem: problem.to_string(),
            };
            if name.is_empty() {
                return Err(invalid("attribute names must not be empty"));
            }
            if name.len() > 255 {
                return Err(invalid("attribute names must be at most 255 bytes long"));
            }
            if name.contains('\0') {
                return Err(invalid("attribute names must not contain NUL"));
            }
            if standard_names::ALL.contains(&name.as_bytes())
                || OWN_ATTRIBUTES.contains(&name.as_str())
            {
                return Err(invalid("name is reserved for a standard attribute"));
            }
            if !seen.insert(name.as_str()) {
                return Err(invalid("attribute given twice"));
            }
        }
        Ok(())
    }
}

/// Converts a world-to-camera matrix from the renderer's camera convention (looking down −Z)
/// to OpenEXR's (looking down +Z, left-handed) and lays it out as the 16 floats of an Imath
/// `M44f`.
fn exr_world_to_camera(world_to_camera: Mat4) -> [f32; 16] {
    (Mat4::from_scale(Vec3::new(1.0, 1.0, -1.0)) * world_to_camera).to_cols_array()
}

/// Text attribute value from UTF-8. `exr::Text::from(&str)` would panic on characters above
/// U+00FF and store the rest as Latin-1, while OpenEXR tools read strings as UTF-8 bytes.
/// `value`'s UTF-8 bytes as an attribute text.
pub(super) fn utf8_text(value: &str) -> Text {
    Text::from_slice_unchecked(value.as_bytes())
}

fn layer_attributes(meta: &ExrMetadata) -> LayerAttributes {
    let mut attributes = LayerAttributes {
        software_name: Some(utf8_text(SOFTWARE)),
        world_to_camera: meta.world_to_camera.map(exr_world_to_camera),
        ..LayerAttributes::default()
    };
    let mut other: HashMap<Text, AttributeValue> = HashMap::new();
    if let Some(p) = meta.camera_position {
        other.insert(
            utf8_text("cameraPosition"),
            AttributeValue::FloatVec3((p.x, p.y, p.z)),
        );
    }
    if let Some(fov) = meta.fov_degrees {
        other.insert(utf8_text("fov"), AttributeValue::F32(fov));
    }
    if let Some(seconds) = meta.render_time_seconds {
        other.insert(utf8_text("renderTimeSeconds"), AttributeValue::F32(seconds));
    }
    for (name, value) in &meta.extra {
        other.insert(utf8_text(name), AttributeValue::Text(utf8_text(value)));
    }
    attributes.other = other;
    attributes
}

/// The film's channels as the file carries them (before sorting by name), with the sample
/// types [`write_exr`] documents.
fn film_channels<'a>(options: &ExrOptions) -> Vec<Channel<'a>> {
    let aovs = &options.aovs;
    let colour = if options.half { Kind::F16 } else { Kind::F32 };
    let aov = if options.half || !options.float_aovs {
        Kind::F16
    } else {
        Kind::F32
    };
    let mut list = vec![
        ("R", colour, Field::Red),
        ("G", colour, Field::Green),
        ("B", colour, Field::Blue),
        ("A", colour, Field::Alpha),
    ];
    if aovs.depth {
        list.push(("Z", Kind::F32, Field::Depth));
    }
    if aovs.normal {
        list.extend([
            ("N.X", aov, Field::NormalX),
            ("N.Y", aov, Field::NormalY),
            ("N.Z", aov, Field::NormalZ),
        ]);
    }
    if aovs.albedo {
        list.extend([
            ("albedo.R", aov, Field::AlbedoR),
            ("albedo.G", aov, Field::AlbedoG),
            ("albedo.B", aov, Field::AlbedoB),
        ]);
    }
    if aovs.ids {
        list.extend([
            ("objectId", Kind::U32, Field::ObjectId),
            ("materialId", Kind::U32, Field::MaterialId),
        ]);
    }
    if aovs.tree {
        list.push(("treeDepth", Kind::U32, Field::TreeDepth));
    }
    list.into_iter()
        .map(|(name, kind, field)| Channel {
            name: name.to_string(),
            kind,
            data: Data::Pixel(field),
        })
        .collect()
}

/// Writes `film` as an OpenEXR file at `path`, atomically (see
/// [`write_atomic`](super::write_atomic)): a scan-line file (one part, or one per layer with
/// [`ExrOptions::multipart`]) with the channels
///
/// | channel             | contents                                    | type                  |
/// |---------------------|---------------------------------------------|-----------------------|
/// | `R`, `G`, `B`       | scene-linear colour (Rec.709 primaries)     | f32, or f16 with [`ExrOptions::half`] |
/// | `A`                 | coverage: fraction of samples that hit      | f32, or f16 with `half` |
/// | `Z`                 | camera-space depth, `+inf` for misses       | always f32            |
/// | `N.X`, `N.Y`, `N.Z` | world-space shading normal, 0 for misses    | f16, or f32 with [`ExrOptions::float_aovs`] |
/// | `albedo.R`, `albedo.G`, `albedo.B` | diffuse reflectance, mean over all samples (misses 0) | f16, or f32 with `float_aovs` |
/// | `objectId`          | object id of the nearest hit, 0 = no hit    | always u32            |
/// | `materialId`        | material id of the nearest hit, 0 = no hit  | always u32            |
/// | `treeDepth`         | deepest ray-tree level over the samples     | always u32            |
/// | `CryptoObject00.R` … | Cryptomatte ranks (`cryptomatte`)          | always f32            |
///
/// The beauty (`R G B A`) is always written; the other layers only as [`ExrOptions::aovs`]
/// asks. With ZIP compression the blocks are made from the film and compressed in parallel by
/// the own encoder (`exr_zip`, `deflate`); PIZ and uncompressed files are written by the `exr`
/// crate alone.
///
/// See the [film](super) for the exact meaning of each buffer. The channels are stored in
/// OpenEXR's (byte-wise) name order: `A B G N.X N.Y N.Z R Z albedo.B albedo.G albedo.R
/// materialId objectId treeDepth`. A single part has no `name` attribute, so readers see the
/// channel names exactly as above; with `multipart` each part is named after its layer and the
/// channels keep their full names.
///
/// `Z` stays f32 even with `half`: f16 has only 11 significant bits, so depths of a few hundred
/// units would be quantized to whole units or worse, which breaks depth-based compositing
/// (defocus, fog, depth merges). The u32 channels hold integers and are never converted.
///
/// Header attributes: `software` ([`SOFTWARE`], "raytree" and the version), `chromaticities`
/// (Rec.709 / D65, which is what the colour is), and from [`ExrMetadata`] `cameraPosition`
/// (v3f), `worldToCamera` (m44f), `fov` (f32, degrees), `renderTimeSeconds` (f32) and
/// free-form text attributes.
pub fn write_exr(
    film: &Film,
    path: &Path,
    options: &ExrOptions,
    meta: &ExrMetadata,
) -> Result<(), FilmError> {
    meta.validate()?;
    let pixels = film.pixels();
    let aovs = &options.aovs;
    let mut channels = film_channels(options);
    let mut attributes = layer_attributes(meta);
    let crypto = if aovs.crypto {
        let names = meta.crypto_names.clone().unwrap_or_default();
        super::cryptomatte::film_layers(film, &names)
    } else {
        Vec::new()
    };
    for layer in &crypto {
        let key = super::cryptomatte::layer_key(layer.name);
        for (field, value) in [
            ("name", layer.name),
            ("hash", "MurmurHash3_32"),
            ("conversion", "uint32_to_float32"),
            ("manifest", &layer.manifest),
        ] {
            attributes.other.insert(
                utf8_text(&format!("cryptomatte/{key}/{field}")),
                AttributeValue::Text(utf8_text(value)),
            );
        }
        // Ids are always f32 (half would round them to other ids).
        for (slot, name) in layer.channels.iter().enumerate() {
            channels.push(Channel {
                name: name.clone(),
                kind: Kind::F32,
                data: Data::Ranks(layer, slot),
            });
        }
    }
    // OpenEXR requires channels sorted by name, byte-wise (A B G N.X N.Y N.Z R Z albedo.B
    // albedo.G albedo.R materialId objectId treeDepth).
    channels.sort_by(|a, b| a.name.as_bytes().cmp(b.name.as_bytes()));
    let parts = if options.multipart {
        parts_by_layer(channels)
    } else {
        vec![(None, channels)]
    };
    let source = Source {
        pixels,
        display: film.display_size(),
        window: film.data_window(),
    };
    write_parts(path, &source, &parts, options.compression, attributes)
}

/// Where a file's samples come from and where they lie in the frame.
pub(super) struct Source<'a> {
    /// The film's pixels, for channels of [`Data::Pixel`] (empty when every channel brings
    /// its own samples).
    pub pixels: &'a [PixelSample],
    /// The full frame (the display window).
    pub display: (u32, u32),
    /// The pixels the file holds (the data window).
    pub window: Window,
}

/// One part of a file: its name (multi-part files) and channels, sorted by name.
pub(super) type PartChannels<'a> = (Option<String>, Vec<Channel<'a>>);

/// Writes `parts` (channels sorted by name) of `source` to `path` atomically, `attributes` in
/// the first part's header.
pub(super) fn write_parts(
    path: &Path,
    source: &Source<'_>,
    parts: &[PartChannels<'_>],
    compression: ExrCompression,
    attributes: LayerAttributes,
) -> Result<(), FilmError> {
    let pixels = source.pixels;
    let zip = compression == ExrCompression::Zip;
    let window = source.window;
    let size = Vec2(window.width() as usize, window.height() as usize);
    let encoding = Encoding {
        compression: compression.to_exr(),
        blocks: Blocks::ScanLines,
        // Top to bottom, matching the film and what every reader expects.
        line_order: LineOrder::Increasing,
    };
    // Frame coordinates fit i32: MAX_DIMENSION is 65536.
    let position = Vec2(window.x0 as i32, window.y0 as i32);
    let mut first = Some(attributes);
    let layers: Vec<Layer<AnyChannels<FlatSamples>>> = parts
        .iter()
        .map(|(name, channels)| {
            // With ZIP the blocks are made here from the film, so the `exr` crate only needs
            // each channel's type for the header; its own encoders need the samples.
            let samples: Vec<AnyChannel<FlatSamples>> = channels
                .iter()
                .map(|c| {
                    let samples = if zip {
                        c.empty_samples()
                    } else {
                        c.flat_samples(pixels)
                    };
                    AnyChannel::new(utf8_text(&c.name), samples)
                })
                .collect();
            // The first part carries the attributes (Cryptomatte's included, as readers look
            // for them there); the others only their names.
            let mut attributes = first.take().unwrap_or_default();
            attributes.layer_name = name.as_deref().map(utf8_text);
            attributes.layer_position = position;
            Layer::new(
                size,
                attributes,
                encoding,
                AnyChannels::sort(samples.into()),
            )
        })
        .collect();
    let display = Vec2(source.display.0 as usize, source.display.1 as usize);
    let image = Image::from_layers(
        ImageAttributes {
            chromaticities: Some(Chromaticities {
                red: Vec2(0.64, 0.33),
                green: Vec2(0.30, 0.60),
                blue: Vec2(0.15, 0.06),
                white: Vec2(0.3127, 0.3290),
            }),
            ..ImageAttributes::with_size(display)
        },
        layers,
    );

    let exr_error = |source| FilmError::Exr {
        path: path.to_path_buf(),
        source,
    };
    write_atomic(path, |writer| {
        if !zip {
            return image.write().to_buffered(writer).map_err(exr_error);
        }
        // ZIP: the `exr` crate writes the file, its blocks compressed here in parallel.
        let headers = image.layer_data.infer_headers(&image.attributes);
        for (header, (_, channels)) in headers.iter().zip(parts) {
            let in_header: Vec<&[u8]> = header
                .channels
                .list
                .iter()
                .map(|c| c.name.bytes())
                .collect();
            let ours: Vec<&[u8]> = channels.iter().map(|c| c.name.as_bytes()).collect();
            if in_header != ours {
                return Err(exr_error(::exr::error::Error::Invalid(
                    "channel order of the header differs from the blocks' (a bug in raytree)"
                        .into(),
                )));
            }
        }
        ::exr::block::write(writer, headers, true, |_, chunks| {
            for (index, (_, channels)) in parts.iter().enumerate() {
                let part = Part {
                    pixels,
                    channels,
                    width: size.0,
                    height: size.1,
                    y0: window.y0 as usize,
                };
                super::exr_zip::write_blocks(chunks, &part, index)?;
            }
            Ok(())
        })
        .map_err(exr_error)
    })
}

/// The layer a channel belongs to, as `--multipart` names its part: `rgba` for the beauty,
/// `depth` for `Z`, `ids` for the object and material ids, the prefix before the dot
/// otherwise (`N`, `albedo`, and a Cryptomatte layer's ranks together: `CryptoObject`).
fn layer_of(channel: &str) -> &str {
    match channel {
        "R" | "G" | "B" | "A" => "rgba",
        "Z" => "depth",
        "objectId" | "materialId" => "ids",
        _ => {
            let prefix = channel.split_once('.').map_or(channel, |(layer, _)| layer);
            if prefix.starts_with("Crypto") {
                prefix.trim_end_matches(|c: char| c.is_ascii_digit())
            } else {
                prefix
            }
        }
    }
}

/// The parts of a `--multipart` file in file order: the beauty, the AOVs as `--aov` lists
/// them, the Cryptomatte layers.
const PART_ORDER: [&str; 9] = [
    "rgba",
    "depth",
    "N",
    "albedo",
    "ids",
    "treeDepth",
    "CryptoObject",
    "CryptoMaterial",
    "CryptoAsset",
];

/// `channels` (sorted by name) grouped into one part per layer in [`PART_ORDER`]; each part's
/// channels stay sorted.
fn parts_by_layer(channels: Vec<Channel<'_>>) -> Vec<(Option<String>, Vec<Channel<'_>>)> {
    let mut parts: Vec<(String, Vec<Channel<'_>>)> = vec![("rgba".into(), Vec::new())];
    for c in channels {
        let layer = layer_of(&c.name).to_string();
        match parts.iter_mut().find(|(name, _)| *name == layer) {
            Some((_, list)) => list.push(c),
            None => parts.push((layer, vec![c])),
        }
    }
    let rank = |name: &str| PART_ORDER.iter().position(|&p| p == name);
    parts.sort_by_key(|(name, _)| rank(name).unwrap_or(PART_ORDER.len()));
    parts
        .into_iter()
        .map(|(name, list)| (Some(name), list))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::exr::prelude::f16;

    /// Every channel reads its own field of every pixel, in the types documented: colour f32
    /// (f16 with `half`), normals and albedo f16 unless `float_aovs`, Z f32, ids u32.
    #[test]
    fn film_channels_are_the_films_values() {
        let (w, h) = (70, 64);
        let mut film = Film::new(w, h).unwrap();
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as f32;
                film.set_pixel(
                    x,
                    y,
                    &super::super::PixelSample {
                        color: [i, i + 0.25, i + 0.5],
                        alpha: i + 0.75,
                        depth: -i,
                        normal: [i * 2.0, i * 3.0, i * 4.0],
                        albedo: [i * 5.0, i * 6.0, i * 7.0],
                        object_id: x,
                        material_id: y,
                        tree_depth: x ^ y,
                    },
                );
            }
        }
        let part = |c: Vec<[f32; 3]>, k: usize| -> Vec<f32> { c.iter().map(|v| v[k]).collect() };
        let expected: HashMap<&str, Vec<f32>> = [
            ("R", part(film.color(), 0)),
            ("G", part(film.color(), 1)),
            ("B", part(film.color(), 2)),
            ("A", film.alpha()),
            ("Z", film.depth()),
            ("N.X", part(film.normal(), 0)),
            ("N.Y", part(film.normal(), 1)),
            ("N.Z", part(film.normal(), 2)),
            ("albedo.R", part(film.albedo(), 0)),
            ("albedo.G", part(film.albedo(), 1)),
            ("albedo.B", part(film.albedo(), 2)),
        ]
        .into_iter()
        .collect();
        let ints: HashMap<&str, Vec<u32>> = [
            ("objectId", film.object_id()),
            ("materialId", film.material_id()),
            ("treeDepth", film.tree_depth()),
        ]
        .into_iter()
        .collect();
        for (half, float_aovs) in [(false, false), (false, true), (true, false)] {
            let options = ExrOptions {
                half,
                float_aovs,
                aovs: Aovs::ALL,
                ..ExrOptions::default()
            };
            let channels = film_channels(&options);
            assert_eq!(channels.len(), 14);
            for c in &channels {
                let name = c.name.as_str();
                let want_kind = match name {
                    "Z" => Kind::F32,
                    "objectId" | "materialId" | "treeDepth" => Kind::U32,
                    "R" | "G" | "B" | "A" if !half => Kind::F32,
                    _ if half || !float_aovs => Kind::F16,
                    _ => Kind::F32,
                };
                assert_eq!(
                    c.kind, want_kind,
                    "{name} half {half} float_aovs {float_aovs}"
                );
                match c.flat_samples(film.pixels()) {
                    FlatSamples::F32(v) => assert_eq!(v, expected[name], "{name}"),
                    FlatSamples::F16(v) => {
                        let want: Vec<f16> =
                            expected[name].iter().map(|&x| f16::from_f32(x)).collect();
                        assert_eq!(v, want, "{name}");
                    }
                    FlatSamples::U32(v) => assert_eq!(v, ints[name], "{name}"),
                }
            }
        }
    }

    #[test]
    fn world_to_camera_becomes_plus_z_forward() {
        // Camera at (1, 2, 3) looking down world −Z; a point 5 units in front of it.
        let world_from_camera = Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0));
        let m = exr_world_to_camera(world_from_camera.inverse());
        let p = [1.0f32, 2.0, -2.0, 1.0];
        // Imath convention: row vector times matrix, m[4 * row + column].
        let q: Vec<f32> = (0..4)
            .map(|c| (0..4).map(|r| p[r] * m[4 * r + c]).sum())
            .collect();
        assert_eq!(q, [0.0, 0.0, 5.0, 1.0]);
    }

    #[test]
    fn validate_rejects_bad_extra_names() {
        let with = |name: &str| ExrMetadata {
            extra: vec![(name.to_string(), "v".to_string())],
            ..ExrMetadata::default()
        };
        for bad in ["", "channels", "software", "fov", "a\0b", &"x".repeat(256)] {
            assert!(
                matches!(with(bad).validate(), Err(FilmError::InvalidMetadata { .. })),
                "{bad:?} accepted"
            );
        }
        let twice = ExrMetadata {
            extra: vec![("k".into(), "1".into()), ("k".into(), "2".into())],
            ..ExrMetadata::default()
        };
        assert!(twice.validate().is_err());
        with("raytree/samplesPerPixel").validate().unwrap();
        ExrMetadata::default().validate().unwrap();
    }
}

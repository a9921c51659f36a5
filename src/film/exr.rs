//! OpenEXR output of the film for compositing; [`write_exr`] documents the file.

use std::collections::HashMap;
use std::path::Path;

use ::exr::image::write::layers::WritableLayers;
use ::exr::meta::attribute::{Chromaticities, Text};
use ::exr::meta::header::standard_names;
use ::exr::prelude::{
    f16, AnyChannel, AnyChannels, AttributeValue, Blocks, Compression, Encoding, FlatSamples,
    Image, ImageAttributes, Layer, LayerAttributes, LineOrder, Vec2, WritableImage,
};
use glam::{Mat4, Vec3};

use super::{atomic::write_atomic, Film, FilmError, PixelSample};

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

    /// Whether the float channel `name` (of [`FLOAT_CHANNELS`]) is written.
    fn wants_float(&self, index: usize) -> bool {
        match index {
            0..=3 => true,
            4..=6 => self.normal,
            _ => self.albedo,
        }
    }

    /// Whether the integer channel `index` (of [`UINT_CHANNELS`]) is written.
    fn wants_uint(&self, index: usize) -> bool {
        match index {
            0 | 1 => self.ids,
            _ => self.tree,
        }
    }
}

impl Aovs {
    /// What a render writes unless told otherwise: every layer but Cryptomatte (which adds
    /// 36 f32 channels: opt in with `crypto` or `all`).
    pub const DEFAULT: Aovs = Aovs {
        crypto: false,
        ..Aovs::ALL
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
    /// Compression of the pixel data; ZIP by default.
    pub compression: ExrCompression,
    /// The AOV layers written besides the beauty; [`Aovs::DEFAULT`] by default.
    pub aovs: Aovs,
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
fn utf8_text(value: &str) -> Text {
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

/// The float channels but `Z`, in the order [`gather`] fills them.
const FLOAT_CHANNELS: [&str; 10] = [
    "R", "G", "B", "A", "N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B",
];

/// The integer channels, in the order [`gather`] fills them.
const UINT_CHANNELS: [&str; 3] = ["objectId", "materialId", "treeDepth"];

/// Pixels gathered at a time: a block (229 KB) stays in cache while each channel's values are
/// copied out of it, so the film is read from memory once however many channels it has.
const GATHER_PIXELS: usize = 4096;

/// Every pixel's values as one buffer per channel: the [`FLOAT_CHANNELS`] converted by `to`,
/// the depth, and the [`UINT_CHANNELS`].
#[allow(clippy::type_complexity)]
fn gather<F>(
    pixels: &[PixelSample],
    aovs: &Aovs,
    to: impl Fn(f32) -> F + Copy,
) -> ([Vec<F>; 10], Vec<f32>, [Vec<u32>; 3]) {
    let n = pixels.len();
    // Channels not written stay empty (and are never allocated).
    let cap = |on: bool| if on { n } else { 0 };
    let mut floats: [Vec<F>; 10] =
        std::array::from_fn(|i| Vec::with_capacity(cap(aovs.wants_float(i))));
    let mut depth = Vec::with_capacity(cap(aovs.depth));
    let mut ints: [Vec<u32>; 3] =
        std::array::from_fn(|i| Vec::with_capacity(cap(aovs.wants_uint(i))));
    for block in pixels.chunks(GATHER_PIXELS) {
        let [r, g, b, a, nx, ny, nz, albedo_r, albedo_g, albedo_b] = &mut floats;
        r.extend(block.iter().map(|p| to(p.color[0])));
        g.extend(block.iter().map(|p| to(p.color[1])));
        b.extend(block.iter().map(|p| to(p.color[2])));
        a.extend(block.iter().map(|p| to(p.alpha)));
        if aovs.normal {
            nx.extend(block.iter().map(|p| to(p.normal[0])));
            ny.extend(block.iter().map(|p| to(p.normal[1])));
            nz.extend(block.iter().map(|p| to(p.normal[2])));
        }
        if aovs.albedo {
            albedo_r.extend(block.iter().map(|p| to(p.albedo[0])));
            albedo_g.extend(block.iter().map(|p| to(p.albedo[1])));
            albedo_b.extend(block.iter().map(|p| to(p.albedo[2])));
        }
        if aovs.depth {
            depth.extend(block.iter().map(|p| p.depth));
        }
        let [object, material, tree] = &mut ints;
        if aovs.ids {
            object.extend(block.iter().map(|p| p.object_id));
            material.extend(block.iter().map(|p| p.material_id));
        }
        if aovs.tree {
            tree.extend(block.iter().map(|p| p.tree_depth));
        }
    }
    (floats, depth, ints)
}

/// Writes `film` as an OpenEXR file at `path`, atomically (see
/// [`write_atomic`](super::write_atomic)): one single-part scan-line file with the channels
///
/// | channel             | contents                                    | type                  |
/// |---------------------|---------------------------------------------|-----------------------|
/// | `R`, `G`, `B`       | scene-linear colour (Rec.709 primaries)     | f32, or f16 with [`ExrOptions::half`] |
/// | `A`                 | coverage: fraction of samples that hit      | f32, or f16 with `half` |
/// | `Z`                 | camera-space depth, `+inf` for misses       | always f32            |
/// | `N.X`, `N.Y`, `N.Z` | world-space shading normal, 0 for misses    | f32, or f16 with `half` |
/// | `albedo.R`, `albedo.G`, `albedo.B` | diffuse reflectance, mean over all samples (misses 0) | f32, or f16 with `half` |
/// | `objectId`          | object id of the nearest hit, 0 = no hit    | always u32            |
/// | `materialId`        | material id of the nearest hit, 0 = no hit  | always u32            |
/// | `treeDepth`         | deepest ray-tree level over the samples     | always u32            |
///
/// The beauty (`R G B A`) is always written; the other layers only as [`ExrOptions::aovs`]
/// asks. With ZIP compression the blocks are compressed in parallel by libdeflate
/// (`exr_zip`); PIZ and uncompressed files are written by the `exr` crate alone.
///
/// See the [film](super) for the exact meaning of each buffer. The channels are stored in
/// OpenEXR's (byte-wise) name order: `A B G N.X N.Y N.Z R Z albedo.B albedo.G albedo.R
/// materialId objectId treeDepth`. The part has no `name` attribute, so readers see the channel
/// names exactly as above (multi-part readers would otherwise prefix them with the part name).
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
    // Z stays f32 (see above); the other floats in the precision asked for.
    let aovs = &options.aovs;
    let (floats, depth, ints) = if options.half {
        let (floats, depth, ints) = gather(pixels, aovs, f16::from_f32);
        (floats.map(FlatSamples::F16), depth, ints)
    } else {
        let (floats, depth, ints) = gather(pixels, aovs, |v| v);
        (floats.map(FlatSamples::F32), depth, ints)
    };
    let channel = |name: &str, samples: FlatSamples| AnyChannel::new(utf8_text(name), samples);
    let mut channels: Vec<_> = FLOAT_CHANNELS
        .iter()
        .zip(floats)
        .enumerate()
        .filter(|(i, _)| aovs.wants_float(*i))
        .map(|(_, (&name, samples))| channel(name, samples))
        .collect();
    if aovs.depth {
        channels.push(channel("Z", FlatSamples::F32(depth)));
    }
    for (i, (&name, values)) in UINT_CHANNELS.iter().zip(ints).enumerate() {
        if aovs.wants_uint(i) {
            channels.push(channel(name, FlatSamples::U32(values)));
        }
    }

    let mut attributes = layer_attributes(meta);
    if aovs.crypto {
        let names = meta.crypto_names.clone().unwrap_or_default();
        for layer in super::cryptomatte::layers(&film.coverage(), &names) {
            let key = super::cryptomatte::layer_key(layer.name);
            for (field, value) in [
                ("name", layer.name.to_string()),
                ("hash", "MurmurHash3_32".to_string()),
                ("conversion", "uint32_to_float32".to_string()),
                ("manifest", layer.manifest),
            ] {
                attributes.other.insert(
                    utf8_text(&format!("cryptomatte/{key}/{field}")),
                    AttributeValue::Text(utf8_text(&value)),
                );
            }
            // Ids are always f32 (half would round them to other ids).
            for (name, values) in layer.channels {
                channels.push(channel(&name, FlatSamples::F32(values)));
            }
        }
    }
    let size = Vec2(film.width() as usize, film.height() as usize);
    let encoding = Encoding {
        compression: options.compression.to_exr(),
        blocks: Blocks::ScanLines,
        // Top to bottom, matching the film and what every reader expects.
        line_order: LineOrder::Increasing,
    };
    // OpenEXR requires channels sorted by name; `sort` does that, byte-wise (A B G N.X N.Y N.Z
    // R Z albedo.B albedo.G albedo.R materialId objectId treeDepth).
    let layer = Layer::new(
        size,
        attributes,
        encoding,
        AnyChannels::sort(channels.into()),
    );
    let mut image = Image::from_layer(layer);
    image.attributes = ImageAttributes {
        chromaticities: Some(Chromaticities {
            red: Vec2(0.64, 0.33),
            green: Vec2(0.30, 0.60),
            blue: Vec2(0.15, 0.06),
            white: Vec2(0.3127, 0.3290),
        }),
        ..image.attributes
    };

    let exr_error = |source| FilmError::Exr {
        path: path.to_path_buf(),
        source,
    };
    write_atomic(path, |writer| {
        if options.compression != ExrCompression::Zip {
            return image.write().to_buffered(writer).map_err(exr_error);
        }
        // ZIP: the `exr` crate writes the file, its blocks compressed here in parallel.
        let headers = image.layer_data.infer_headers(&image.attributes);
        let (width, height) = (film.width() as usize, film.height() as usize);
        let channels = &image.layer_data.channel_data;
        ::exr::block::write(writer, headers.clone(), true, |_, chunks| {
            super::exr_zip::write_blocks(chunks, &headers, channels, width, height)
        })
        .map_err(exr_error)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gathered_channels_are_the_films_values_across_blocks() {
        // More pixels than one gather block, each value distinct.
        let (w, h) = (70, 64);
        let mut film = Film::new(w, h).unwrap();
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as f32;
                film.set_pixel(
                    x,
                    y,
                    &PixelSample {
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
        assert!(film.pixel_count() > GATHER_PIXELS);
        let (floats, depth, ints) = gather(film.pixels(), &Aovs::ALL, |v| v);
        let part = |c: Vec<[f32; 3]>, k: usize| -> Vec<f32> { c.iter().map(|v| v[k]).collect() };
        let expected = [
            part(film.color(), 0),
            part(film.color(), 1),
            part(film.color(), 2),
            film.alpha(),
            part(film.normal(), 0),
            part(film.normal(), 1),
            part(film.normal(), 2),
            part(film.albedo(), 0),
            part(film.albedo(), 1),
            part(film.albedo(), 2),
        ];
        for (name, (got, want)) in FLOAT_CHANNELS.iter().zip(floats.iter().zip(&expected)) {
            assert_eq!(got, want, "{name}");
        }
        assert_eq!(depth, film.depth());
        assert_eq!(
            ints,
            [film.object_id(), film.material_id(), film.tree_depth()]
        );
        let (halves, half_depth, _) = gather(film.pixels(), &Aovs::ALL, f16::from_f32);
        assert_eq!(halves[0][100], f16::from_f32(100.0));
        assert_eq!(half_depth, film.depth(), "Z stays f32");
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

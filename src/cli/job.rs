//! The identity of a render, written into every tile or crop as `raytreeJob`, so that
//! `raytree merge` joins only parts of the same render.

use std::hash::Hasher;
use std::path::{Path, PathBuf};

use super::args::RenderArgs;
use super::CliError;

/// FNV-1a, 64 bits: stable across Rust versions and machines (std's hasher is neither
/// promised to be), and fast enough for a scene file read once.
struct Fnv(u64);

impl Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

/// A digest of the files the render reads: the scene, the environment map and every file the
/// scene names (`sources`: a glTF's buffers and images, an OBJ's material libraries and
/// maps). Their bytes and names count, not their folders, so nodes that mount the share
/// elsewhere agree: the scene and the map by file name (an OBJ's file name is its Cryptomatte
/// asset), the scene's sources by their path below the scene's folder. A source that is not
/// a regular file or cannot be read (the loader warned and rendered without it) counts as
/// missing: `mtllib /dev/zero` or a FIFO must not be read forever.
pub(super) fn files_digest(a: &RenderArgs, sources: &[PathBuf]) -> Result<u64, CliError> {
    let mut h = Fnv::new();
    let scene = &a.frame.scene;
    let mut buffer = vec![0u8; 1 << 20];
    for path in scene.scene.iter().chain(&scene.environment.environment) {
        if let Some(name) = path.file_name() {
            h.write(name.as_encoded_bytes());
        }
        digest_file(&mut h, path, &mut buffer)
            .map_err(|e| CliError::Usage(format!("{}: cannot read: {e}", path.display())))?;
    }
    let folder = scene.scene.as_deref().and_then(Path::parent);
    for path in sources {
        let below = folder.and_then(|f| path.strip_prefix(f).ok());
        if let Some(name) = below.or_else(|| path.file_name().map(Path::new)) {
            h.write(name.as_os_str().as_encoded_bytes());
        }
        let regular = std::fs::metadata(path).is_ok_and(|m| m.is_file());
        if !regular || digest_file(&mut h, path, &mut buffer).is_err() {
            h.write(b"\0missing");
        }
    }
    Ok(h.finish())
}

/// Adds the bytes of the file at `path` and its length to `h`, read in pieces of `buffer`'s
/// size, a word at a time.
fn digest_file(h: &mut Fnv, path: &Path, buffer: &mut [u8]) -> std::io::Result<()> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut length = 0u64;
    loop {
        let n = file.read(buffer)?;
        if n == 0 {
            break;
        }
        length += n as u64;
        let (words, rest) = buffer[..n].split_at(n & !7);
        for w in words.chunks_exact(8) {
            h.write_u64(u64::from_le_bytes([
                w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7],
            ]));
        }
        h.write(rest);
    }
    h.write_u64(length);
    Ok(())
}

/// [`files_digest`] for a crop or tile (`window`), which carries a job id; `None` for a full
/// frame, which does not read its files a second time.
pub(super) fn part_digest<W>(
    a: &RenderArgs,
    sources: &[PathBuf],
    window: &Option<W>,
) -> Result<Option<u64>, CliError> {
    match window {
        Some(_) => files_digest(a, sources).map(Some),
        None => Ok(None),
    }
}

/// Embree configuration keys that cannot change a pixel (thread counts, logging, affinity)
/// or whose effect the kernels string already carries (`isa`, `max_isa`).
const CONFIG_KEYS_WITHOUT_EFFECT: [&str; 7] = [
    "threads",
    "user_threads",
    "start_threads",
    "set_affinity",
    "verbose",
    "isa",
    "max_isa",
];

/// The job id of the image `a` renders with the clips `clips` posed at `time` seconds (if
/// posed) and the camera turned `orbit` degrees (a turntable's frame) on `engine` (the BVH
/// library, its version and, for Embree, the kernel family: they round differently, so the
/// parts of a farm of mixed CPUs are refused unless an `isa=` pins one family): the raytree
/// version, `files` ([`files_digest`]) and every option that can change a pixel or the file's
/// layout. Threads, output names, `--quiet`, `--json`, how the clip or time was named
/// (`--animation 0` or its name, `--frame` and `--fps` or `--time`) and which tile or crop
/// the process renders are left out: they do not change a pixel.
pub(super) fn job_id(
    a: &RenderArgs,
    pose: (Option<&[usize]>, Option<f32>),
    orbit: Option<f32>,
    files: u64,
    engine: &str,
) -> String {
    let (clips, time) = pose;
    let mut canonical = a.clone();
    canonical.frame.threads = 0;
    canonical.frame.scene.scene = None;
    canonical.frame.scene.environment.environment = None;
    // Posed without --time is posed at 0.
    canonical.frame.scene.time = clips.map(|_| time.unwrap_or(0.0));
    canonical.frame.scene.animation = None;
    canonical.frame.scene.embree.embree_config = canonical
        .frame
        .scene
        .embree
        .embree_config
        .as_deref()
        .and_then(|text| {
            let mut kept: Vec<&str> = text
                .split(',')
                .map(str::trim)
                .filter(|kv| {
                    let key = kv.split('=').next().unwrap_or("").trim();
                    !kv.is_empty() && !CONFIG_KEYS_WITHOUT_EFFECT.contains(&key)
                })
                .collect();
            kept.sort_unstable();
            (!kept.is_empty()).then(|| kept.join(","))
        });
    canonical.fps = 1.0;
    canonical.output = Default::default();
    canonical.preview = None;
    canonical.frames = None;
    canonical.frame_number = None;
    canonical.crop = None;
    canonical.tile = None;
    canonical.quiet = false;
    canonical.json = false;
    let mut h = Fnv::new();
    h.write(crate::film::SOFTWARE.as_bytes());
    h.write_u64(files);
    h.write(format!("{canonical:?} {clips:?} {orbit:?} {engine}").as_bytes());
    format!("{:016x}", h.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_matches_the_reference_values() {
        // FNV-1a 64 test vectors (Fowler, Noll, Vo).
        let digest = |s: &[u8]| {
            let mut h = Fnv::new();
            h.write(s);
            h.finish()
        };
        assert_eq!(digest(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(digest(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(digest(b"foobar"), 0x8594_4171_f739_67e8);
    }
}

//! The identity of a render, written into every tile or crop as `raytreeJob`, so that
//! `raytree merge` joins only parts of the same render.

use std::hash::Hasher;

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

/// A digest of the files the render reads by name: the scene and the environment map (their
/// bytes, not their paths, so nodes that mount the share elsewhere agree). A glTF's buffers
/// and textures are not read: edit them and re-render every part.
pub(super) fn files_digest(a: &RenderArgs) -> Result<u64, CliError> {
    let mut h = Fnv::new();
    let scene = &a.frame.scene;
    for path in scene.scene.iter().chain(&scene.environment.environment) {
        let bytes = std::fs::read(path)
            .map_err(|e| CliError::Usage(format!("{}: cannot read: {e}", path.display())))?;
        h.write_u64(bytes.len() as u64);
        h.write(&bytes);
    }
    Ok(h.finish())
}

/// The job id of the image `a` renders at `time` (seconds of the animation, if posed) with
/// the camera turned `orbit` degrees (a turntable's frame) on `engine` (the BVH library, its
/// version and, for Embree, the kernel family: they round differently, so the parts of a farm
/// of mixed CPUs are refused unless an `isa=` pins one family): the
/// raytree version, `files` ([`files_digest`]) and every option that can change a pixel or
/// the file's layout. Threads, output names, `--quiet`, `--json` and which tile or crop the
/// process renders are left out: they do not change a pixel.
pub(super) fn job_id(
    a: &RenderArgs,
    time: Option<f32>,
    orbit: Option<f32>,
    files: u64,
    engine: &str,
) -> String {
    let mut canonical = a.clone();
    canonical.frame.threads = 0;
    canonical.frame.scene.scene = None;
    canonical.frame.scene.environment.environment = None;
    canonical.frame.scene.time = time;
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
    h.write(format!("{canonical:?} {orbit:?} {engine}").as_bytes());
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

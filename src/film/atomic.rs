//! Writing output files so that the target path only ever holds a complete file.
//!
//! The data goes to a hidden temporary file in the target's directory (same file system, so the
//! final rename is atomic), is flushed and fsynced, and only then renamed over the target. On
//! any error the temporary file is removed. If the process is killed mid-write, the target is
//! untouched (old content or absent) and at worst a hidden `.<name>.tmp-<pid>-<n>` file remains.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::FilmError;

/// Distinguishes temporary files of concurrent writes within this process; the pid
/// distinguishes processes.
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

/// The directory that will hold `path` and the file name; `""` as parent means the current
/// directory.
fn split(path: &Path) -> Result<(PathBuf, OsString), FilmError> {
    let name = path
        .file_name()
        .ok_or_else(|| FilmError::invalid_path(path, "does not name a file"))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((dir, name.to_os_string()))
}

/// Creates a new, hidden file `.<name>.<kind>-<pid>-<n>` in `dir`, never reusing an existing
/// file (`create_new`), so a stale leftover or someone else's file is never clobbered.
fn create_sibling(dir: &Path, name: &OsString, kind: &str) -> io::Result<(PathBuf, File)> {
    let mut last_error = None;
    // Collisions need a stale file from an earlier process with the same pid; a few retries
    // with fresh sequence numbers get past them.
    for _ in 0..16 {
        let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
        let mut file_name = OsString::from(".");
        file_name.push(name);
        file_name.push(format!(".{kind}-{}-{n}", std::process::id()));
        let path = dir.join(file_name);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => return Ok((path, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_error = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_error.unwrap_or_else(|| io::Error::other("no free temporary file name")))
}

/// Removes the temporary file when dropped, unless it has been renamed into place — so every
/// early return and even a panic in the encoder clean up.
struct TempGuard {
    path: Option<PathBuf>,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if let Some(path) = self.path.take() {
            // Nothing useful can be done if this fails; the original error is what matters.
            let _ = fs::remove_file(path);
        }
    }
}

/// Fails fast if `path` cannot receive an output file: checks that its parent directory
/// exists and is a directory, that the path itself is not a directory, and that a file can be
/// created next to it (creates and removes a hidden probe file). Call it before rendering; the
/// error names the path.
///
/// An existing file at `path` is fine — it will be replaced.
pub fn check_writable(path: &Path) -> Result<(), FilmError> {
    let (dir, name) = split(path)?;
    match fs::metadata(&dir) {
        Ok(meta) if meta.is_dir() => {}
        Ok(_) => {
            return Err(FilmError::invalid_path(
                path,
                format!("parent {} is not a directory", dir.display()),
            ))
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(FilmError::invalid_path(
                path,
                format!("directory {} does not exist", dir.display()),
            ))
        }
        Err(e) => {
            return Err(FilmError::io(
                path,
                format!("cannot access directory {}", dir.display()),
                e,
            ))
        }
    }
    if fs::metadata(path).is_ok_and(|meta| meta.is_dir()) {
        return Err(FilmError::invalid_path(
            path,
            "is a directory, not an output file",
        ));
    }
    let (probe, file) = create_sibling(&dir, &name, "probe").map_err(|e| {
        FilmError::io(
            path,
            format!("cannot create files in directory {}", dir.display()),
            e,
        )
    })?;
    drop(file);
    fs::remove_file(&probe).map_err(|e| {
        FilmError::io(
            path,
            format!("cannot remove probe file {}", probe.display()),
            e,
        )
    })
}

/// Writes a file atomically: `write` fills a buffered temporary file next to `path`, which is
/// then flushed, fsynced and renamed to `path`, replacing any existing file. On any error
/// (including one returned by `write`) the temporary file is removed and `path` is untouched.
///
/// The closure should report its own errors naming `path`. A symlink at `path` is replaced by
/// the new file rather than written through; the new file gets default permissions.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<(), FilmError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), FilmError>,
{
    let (dir, name) = split(path)?;
    // Checked up front: otherwise the whole image would be encoded before rename fails.
    if fs::metadata(path).is_ok_and(|meta| meta.is_dir()) {
        return Err(FilmError::invalid_path(
            path,
            "is a directory, not an output file",
        ));
    }
    let (temp, file) = create_sibling(&dir, &name, "tmp").map_err(|e| {
        FilmError::io(
            path,
            format!("cannot create temporary file in {}", dir.display()),
            e,
        )
    })?;
    let mut guard = TempGuard {
        path: Some(temp.clone()),
    };
    let temp_action = |what: &str| format!("cannot {what} temporary file {}", temp.display());

    let mut writer = BufWriter::new(file);
    write(&mut writer)?;
    writer
        .flush()
        .map_err(|e| FilmError::io(path, temp_action("write"), e))?;
    let file = writer
        .into_inner()
        .map_err(|e| FilmError::io(path, temp_action("write"), e.into_error()))?;
    // Without the fsync a crash shortly after the rename could leave an empty or partial file
    // under the final name on some file systems.
    file.sync_all()
        .map_err(|e| FilmError::io(path, temp_action("sync"), e))?;
    drop(file);

    fs::rename(&temp, path).map_err(|e| {
        FilmError::io(
            path,
            format!("cannot rename {} into place", temp.display()),
            e,
        )
    })?;
    guard.path = None;

    // Make the rename itself durable. Best effort: the file is already complete under its
    // final name, and some file systems refuse to sync directories.
    #[cfg(unix)]
    if let Ok(dir) = File::open(&dir) {
        let _ = dir.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn writes_and_replaces_without_leftovers() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        write_atomic(&target, |w| {
            w.write_all(b"first")
                .map_err(|e| FilmError::io(&target, "x", e))
        })
        .unwrap();
        write_atomic(&target, |w| {
            w.write_all(b"second")
                .map_err(|e| FilmError::io(&target, "x", e))
        })
        .unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"second");
        assert_eq!(entries(dir.path()), ["out.bin"]);
    }

    #[test]
    fn failed_write_keeps_old_file_and_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        fs::write(&target, b"old").unwrap();
        let err = write_atomic(&target, |w| {
            // Half-written data must not reach the target.
            let _ = w.write_all(b"partial");
            Err(FilmError::invalid_path(
                &target,
                "simulated encoder failure",
            ))
        })
        .unwrap_err();
        assert!(err.to_string().contains("simulated"), "{err}");
        assert_eq!(fs::read(&target).unwrap(), b"old");
        assert_eq!(entries(dir.path()), ["out.bin"]);
    }

    #[test]
    fn panicking_writer_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        let result = std::panic::catch_unwind(|| {
            let _ = write_atomic(&target, |_| panic!("encoder bug"));
        });
        assert!(result.is_err());
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn check_writable_accepts_good_paths_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("image.exr");
        check_writable(&target).unwrap();
        fs::write(&target, b"existing").unwrap();
        check_writable(&target).unwrap();
        assert_eq!(entries(dir.path()), ["image.exr"]);
    }

    #[test]
    fn check_writable_rejects_bad_paths() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("file");
        fs::write(&file, b"").unwrap();
        for bad in [
            dir.path().to_path_buf(),
            dir.path().join("missing").join("out.exr"),
            file.join("out.exr"),
            PathBuf::from("/"),
        ] {
            let err = check_writable(&bad).unwrap_err().to_string();
            assert!(
                err.contains(&*bad.to_string_lossy()),
                "{err} should name {}",
                bad.display()
            );
        }
    }
}

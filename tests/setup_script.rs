//! `setup.sh` installs only what is missing: run with `apt-get` and `sudo` replaced by shims
//! that record what they were asked for, every package it asks for must really be missing.
//! (A glob that matched nothing once made it reinstall Embree on every run.)

use std::path::Path;
use std::process::Command;

/// Whether `/usr/bin/python3` can import `module`.
fn python_has(module: &str) -> bool {
    Command::new("/usr/bin/python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Whether an Embree library is where setup.sh (and build.rs) look for one.
fn embree_present() -> bool {
    let pkg = |name: &str| {
        Command::new("pkg-config")
            .args(["--exists", name])
            .status()
            .is_ok_and(|s| s.success())
    };
    if pkg("embree4") || pkg("embree3") {
        return true;
    }
    let dirs = std::fs::read_dir("/usr/lib")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .chain(["/usr/lib".into(), "/usr/local/lib".into()]);
    dirs.into_iter().any(|d: std::path::PathBuf| {
        ["libembree3.so", "libembree4.so"]
            .iter()
            .any(|l| d.join(l).exists())
    })
}

#[test]
fn setup_asks_only_for_what_is_missing() {
    let shims = tempfile::tempdir().unwrap();
    let log = shims.path().join("asked");
    for tool in ["apt-get", "sudo"] {
        let path = shims.path().join(tool);
        std::fs::write(
            &path,
            format!("#!/bin/sh\necho \"$@\" >> '{}'\nexit 0\n", log.display()),
        )
        .unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
    }
    let path = format!(
        "{}:{}",
        shims.path().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let setup = Path::new(env!("CARGO_MANIFEST_DIR")).join("setup.sh");
    let out = Command::new("bash")
        .arg(&setup)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let asked = std::fs::read_to_string(&log).unwrap_or_default();
    for package in asked
        .split_whitespace()
        .filter(|w| !w.starts_with('-') && *w != "install" && *w != "update")
    {
        let missing = match package {
            "libembree-dev" => !embree_present(),
            "pkg-config" => Command::new("pkg-config")
                .arg("--version")
                .output()
                .is_err(),
            "gcc" => Command::new("cc").arg("--version").output().is_err(),
            "python3-numpy" => !python_has("numpy"),
            "python3-pil" => !python_has("PIL"),
            other => panic!("setup.sh asked for an unexpected package {other}"),
        };
        assert!(
            missing,
            "setup.sh asked to install {package}, which is there"
        );
    }
}

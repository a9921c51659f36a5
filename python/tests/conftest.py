"""Shared fixtures: the repository's scenes and the command-line binary the package is
compared with (``RAYTREE_BIN``, else ``target/release/raytree``, else ``target/debug/raytree``,
else ``raytree`` on PATH)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def raytree_binary():
    candidates = [os.environ.get("RAYTREE_BIN")]
    candidates += [str(ROOT / "target" / p / "raytree") for p in ("release", "debug")]
    candidates.append(shutil.which("raytree"))
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs ``raytree ARGS`` and returns the completed process (checked)."""
    binary = raytree_binary()
    if binary is None:
        pytest.skip("no raytree binary (build it with `cargo build`, or set RAYTREE_BIN)")

    def run(*args):
        return subprocess.run([binary, *map(str, args)], check=True, capture_output=True, text=True)

    return run


@pytest.fixture(scope="session")
def oiiotool():
    tool = shutil.which("oiiotool")
    if tool is None:
        pytest.skip("oiiotool (Debian openimageio-tools, `./setup.sh --judges`) is not installed")
    return tool


def same_pixels(oiiotool, a, b):
    """Whether two EXR files hold the same channels with the same values, bit for bit
    (``oiiotool --diff`` with no tolerance)."""
    out = subprocess.run(
        [oiiotool, str(a), str(b), "--fail", "0", "--failpercent", "0", "--warn", "0", "--diff"],
        capture_output=True,
        text=True,
    )
    return out.returncode == 0 and "PASS" in out.stdout, out.stdout + out.stderr

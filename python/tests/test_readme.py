"""The README's usage examples run: its Python blocks, and every `raytree …` command line of its
shell blocks and tables, at small sizes (width and height cut down, few samples and frames), in a
scratch directory where `scenes/` is the repository's and `scene.glb`/`scene.gltf` (the
placeholders of the farm examples) are the Box model and the (animated) CesiumMilkTruck. Synopsis lines (`[SCENE]`, `PART.exr...`)
and `--help` are not examples; the set-up and test commands and the benchmark reproductions
(docs/) are not run here."""

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SCENES, raytree_binary

README = (ROOT / "README.md").read_text()
ENVIRONMENT = SCENES / "environments" / "studio_small_03_1k" / "studio_small_03_1k.hdr"

#: Options whose value is cut down for the test, and to what.
SMALL = {"--width": "64", "--height": "40", "--spp": "2", "--turntable": "2", "--frames": "0..1"}


def fenced(language):
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def command_lines():
    lines = []
    for block in fenced("sh"):
        lines += [l for l in block.splitlines() if l.strip().startswith("raytree ")]
    lines += re.findall(r"`(raytree [^`]+)`", README)
    out = []
    for line in lines:
        line = line.split("  #")[0].strip()
        tokens = shlex.split(line)
        if len(tokens) < 3 or tokens[1] not in ("render", "explain", "info", "merge", "study", "bench"):
            continue  # prose naming a command
        if any(t.startswith("[") or t.endswith("...") or t.isupper() or t == "--help" for t in tokens):
            continue  # a synopsis, not an example
        if line not in out:
            out.append(line)
    return out


def smaller(tokens):
    """The command at a small size: SMALL's options cut down (where the command gives them,
    and width and height added to renders that do not; a crop keeps the frame it is cut
    from)."""
    tokens = list(tokens)
    keep = {"--width", "--height"} if "--crop" in tokens else set()
    for i, t in enumerate(tokens[:-1]):
        if t in SMALL and t not in keep:
            tokens[i + 1] = SMALL[t]
    if tokens[1] == "render":
        for flag in ("--width", "--height"):
            if flag not in tokens:
                tokens += [flag, SMALL[flag]]
    return tokens


def expanded(tokens):
    """A tile example renders every tile of its job (the README shows one; the merge after it
    needs them all)."""
    if "--tile" not in tokens:
        return [tokens]
    i = tokens.index("--tile")
    index, count = tokens[i + 1].split("/")
    out = []
    for k in range(int(count)):
        t = list(tokens)
        t[i + 1] = f"{k}/{count}"
        if "-o" in t:
            o = t.index("-o") + 1
            t[o] = t[o].replace(index, str(k))
        out.append(t)
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    (d / "scenes").symlink_to(SCENES)
    (d / "docs" / "gallery").mkdir(parents=True)
    shutil.copy(SCENES / "gltf" / "Box" / "glTF-Binary" / "Box.glb", d / "scene.glb")
    # `--frames` examples need an animation.
    truck = SCENES / "gltf" / "CesiumMilkTruck" / "glTF"
    shutil.copy(truck / "CesiumMilkTruck.gltf", d / "scene.gltf")
    for f in truck.iterdir():
        if f.suffix != ".gltf":
            shutil.copy(f, d / f.name)
    return d


def test_the_readme_has_examples():
    assert len(command_lines()) >= 20 and fenced("python")


@pytest.mark.parametrize("line", command_lines())
def test_a_readme_command_line_runs(workdir, line):
    binary = raytree_binary()
    if binary is None:
        pytest.skip("no raytree binary (build it with `cargo build`, or set RAYTREE_BIN)")
    env = dict(os.environ, E=str(ENVIRONMENT))
    for tokens in expanded(smaller(shlex.split(line))):
        # Through a shell: `$E` and the globs of `merge part*.exr` are the shell's.
        words = [binary] + [t if ("*" in t or t.startswith("$")) else shlex.quote(t) for t in tokens[1:]]
        out = subprocess.run(" ".join(words), shell=True, cwd=workdir, env=env, capture_output=True, text=True)
        assert out.returncode == 0, f"{' '.join(tokens)}\n{out.stderr}"


@pytest.mark.parametrize("block", fenced("python"))
def test_a_readme_python_block_runs(workdir, block):
    out = subprocess.run([sys.executable, "-c", block], cwd=workdir, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr

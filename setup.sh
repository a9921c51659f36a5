#!/usr/bin/env bash
# Installs what raytree needs to build and test on Debian/Ubuntu: Embree (libembree-dev),
# pkg-config, a C compiler (for the header layout check), numpy and Pillow for the system
# Python (the independent material check), and python3-venv (the Python package's venv). Does nothing when all of it is already there.
# `./setup.sh --judges` also installs OpenImageIO's tools (openimageio-tools), which the
# suite uses to read the EXRs as compositing tools do (CI does this; without them that test
# skips).
set -euo pipefail

need=()
have_embree() {
  pkg-config --exists embree4 2>/dev/null && return 0
  pkg-config --exists embree3 2>/dev/null && return 0
  # Debian's libembree-dev ships no .pc file: look for the library itself. (One `ls` of all the
  # patterns failed whenever one of them matched nothing, so this used to reinstall each time.)
  local lib
  for lib in /usr/lib/*/libembree[34].so /usr/lib/libembree[34].so /usr/local/lib/libembree[34].so; do
    [ -e "$lib" ] && return 0
  done
  return 1
}
have_embree || need+=(libembree-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
command -v cc >/dev/null 2>&1 || need+=(gcc)
# The tests' independent material check (tests/independent/material_aovs.py) runs on the
# system Python with numpy and Pillow; without them that test skips.
if command -v apt-get >/dev/null 2>&1; then
  /usr/bin/python3 -c 'import numpy' >/dev/null 2>&1 || need+=(python3-numpy)
  /usr/bin/python3 -c 'import PIL' >/dev/null 2>&1 || need+=(python3-pil)
  # The Python package installs into a venv (PEP 668): Debian splits venv/ensurepip out.
  /usr/bin/python3 -c 'import ensurepip, venv' >/dev/null 2>&1 || need+=(python3-venv)
fi

if [ "${1:-}" = "--judges" ]; then
  command -v oiiotool >/dev/null 2>&1 && command -v iinfo >/dev/null 2>&1 || need+=(openimageio-tools)
fi

if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "setup.sh: please install ${need[*]} (Embree 3 or 4 with headers, pkg-config, a C compiler) with your package manager" >&2
  exit 1
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "setup.sh: installing ${need[*]}" >&2
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}"

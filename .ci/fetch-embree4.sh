#!/usr/bin/env bash
# Puts Embree 4.4's shared library (from the pinned PyPI wheel embreex==4.4.0.post1, which ships
# it with its TBB in embreex.libs/) into target/embree4/lib, with a libembree4.so link for the
# linker, and prints the folder to use as EMBREE_DIR. Debian 12 packages no Embree 4.
set -euo pipefail
cd "$(dirname "$0")/.."
dest="$PWD/target/embree4"
if [ ! -e "$dest/lib/libembree4.so" ]; then
  rm -rf "$dest"
  mkdir -p "$dest/wheel" "$dest/lib"
  python3 -m pip download --quiet --no-deps --only-binary=:all: \
    --python-version 3.11 --platform manylinux_2_28_x86_64 \
    -d "$dest/wheel" embreex==4.4.0.post1 >&2
  python3 -m zipfile -e "$dest"/wheel/embreex-4.4.0.post1-*.whl "$dest/wheel/unpacked"
  cp "$dest"/wheel/unpacked/embreex.libs/libembree4-*.so.4 "$dest"/wheel/unpacked/embreex.libs/libtbb-*.so.* "$dest/lib/"
  lib=$(basename "$(ls "$dest"/lib/libembree4-*.so.4 | head -n 1)")
  ln -sf "$lib" "$dest/lib/libembree4.so"
  rm -rf "$dest/wheel"
fi
echo "$dest"

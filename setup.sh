#!/usr/bin/env bash
# Installs what raytree needs to build on Debian/Ubuntu: Embree (libembree-dev), pkg-config and
# a C compiler (for the header layout check). Does nothing when all of it is already there.
set -euo pipefail

need=()
have_embree() {
  pkg-config --exists embree4 2>/dev/null || pkg-config --exists embree3 2>/dev/null ||
    ls /usr/lib/*/libembree[34].so /usr/lib/libembree[34].so /usr/local/lib/libembree[34].so >/dev/null 2>&1
}
have_embree || need+=(libembree-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
command -v cc >/dev/null 2>&1 || need+=(gcc)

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

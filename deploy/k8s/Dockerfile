# syntax=docker/dockerfile:1
#
# raytree on Debian 12 (bookworm), for the Kubernetes recipes beside this file.
#
# Build from the repository root (the build context must be the repo, not this folder):
#
#   docker build -f deploy/k8s/Dockerfile -t raytree:latest .
#
# BuildKit (the default builder since Docker 23) also reads deploy/k8s/Dockerfile.dockerignore,
# which keeps target/ (gigabytes) and .git/ out of the build context.
#
# The binary links the system Embree dynamically: Debian 12 ships Embree 3.13.5 as libembree-dev
# (headers, libembree3.so link; no pkg-config file, build.rs finds it in /usr/lib/<triplet>) and
# the runtime package libembree3-3 (libembree3.so.3, pulls in libtbb12). libdeflater's C code
# is compiled and linked statically by its -sys crate, so the runtime needs nothing else.

# ---- build stage --------------------------------------------------------------------------
FROM rust:1-bookworm AS build
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libembree-dev pkg-config \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
# Only what `cargo build --bin raytree` reads: the manifest and lock file, build.rs, the
# sources, the bench targets Cargo.toml declares (Cargo refuses a manifest whose [[bench]]
# files are missing) and the built-in scene that src/scene/builtin.rs include_bytes!.
COPY Cargo.toml Cargo.lock build.rs ./
COPY src ./src
COPY benches ./benches
COPY scenes/whitted ./scenes/whitted
# The cache mounts keep the registry and target/ between builds; the binary is copied out of
# the cached target/ in the same step, since a cache mount is not part of the image.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin raytree \
 && install -m 0755 target/release/raytree /usr/local/bin/raytree

# ---- runtime stage ------------------------------------------------------------------------
FROM debian:bookworm-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libembree3-3 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /usr/local/bin/raytree /usr/local/bin/raytree
# A fixed non-root user; the Kubernetes manifests run as this uid and give the shared volume
# to its group (fsGroup 10001). `tar` (Essential in Debian) stays in the image: `kubectl cp`
# needs it in the helper pod that uses this image.
RUN groupadd --gid 10001 raytree \
 && useradd --uid 10001 --gid 10001 --no-create-home --home-dir /data --shell /usr/sbin/nologin raytree \
 && raytree --help >/dev/null
USER 10001:10001
WORKDIR /data
CMD ["raytree", "--help"]

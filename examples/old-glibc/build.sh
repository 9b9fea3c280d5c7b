#!/bin/bash
# A fleet binary for older compute nodes: linked against glibc 2.28, so it
# starts on RHEL, Rocky and Alma 8 (2.28), Debian 10 (2.28), Ubuntu 20.04
# (2.31) and anything newer, where a plain `cargo build --release` binary
# asks for the build machine's glibc (2.36 on Debian 12). One command, from
# anywhere in the repository:
#
#   bash examples/old-glibc/build.sh
#
# It prints the binary's path when it is done:
#
#   target/old-glibc/x86_64-unknown-linux-gnu/release/fleet
#
# That one file is all a node needs (the arena, the robot agents and the
# monitor are its subcommands): copy it to the cluster's shared file system
# and name it in examples/slurm/sweep.sbatch (FLEET=...), or build the
# Kubernetes image from it (examples/k8s/Containerfile).
#
# How: `cargo zigbuild` (cargo-zigbuild 0.25.0 from crates.io) links with
# Zig (the ziglang 0.15.2 package from PyPI), which carries the stubs of
# every glibc release and compiles the C the dependencies build (zstd and
# lz4 for the recordings) against the one asked for. Both tools are pinned
# and installed on first use into a cache folder of their own, not on PATH:
# ${XDG_CACHE_HOME:-~/.cache}/fleet-old-glibc (FLEET_OLD_GLIBC_TOOLS sets
# another), a venv for ziglang and a `cargo install --locked --root` for
# cargo-zigbuild. The build has its own target folder, target/old-glibc
# (CARGO_TARGET_DIR), so it never touches the main build's target/release;
# it builds the fleet package alone, from Cargo.lock (--locked).
# examples/old-glibc/check.sh builds it this way and tests it.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
GLIBC=2.28
CARGO_ZIGBUILD_VERSION=0.25.0
ZIGLANG_VERSION=0.15.2
TOOLS=${FLEET_OLD_GLIBC_TOOLS:-${XDG_CACHE_HOME:-$HOME/.cache}/fleet-old-glibc}
VENV=$TOOLS/ziglang-$ZIGLANG_VERSION
ZIGBUILD=$TOOLS/cargo-zigbuild-$CARGO_ZIGBUILD_VERSION/bin/cargo-zigbuild

# Zig, from PyPI, in a venv of its own.
if ! "$VENV/bin/python" -m ziglang version 2>/dev/null | grep -qx "$ZIGLANG_VERSION"; then
    echo "build.sh: installing ziglang $ZIGLANG_VERSION into $VENV" >&2
    rm -rf "$VENV"
    python3 -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "ziglang==$ZIGLANG_VERSION"
fi
# cargo-zigbuild, from crates.io, with its own Cargo.lock.
if ! "$ZIGBUILD" --version 2>/dev/null | grep -q " $CARGO_ZIGBUILD_VERSION\$"; then
    echo "build.sh: installing cargo-zigbuild $CARGO_ZIGBUILD_VERSION into $(dirname "$(dirname "$ZIGBUILD")")" >&2
    cargo install --quiet --locked --root "$(dirname "$(dirname "$ZIGBUILD")")" cargo-zigbuild --version "$CARGO_ZIGBUILD_VERSION"
fi

# cargo-zigbuild runs `python -m ziglang` with this Python.
export CARGO_ZIGBUILD_PYTHON_PATH=$VENV/bin/python
export CARGO_TARGET_DIR=$REPO/target/old-glibc
cd "$REPO"
"$ZIGBUILD" zigbuild --release --locked -p fleet --target "x86_64-unknown-linux-gnu.$GLIBC"
echo "$CARGO_TARGET_DIR/x86_64-unknown-linux-gnu/release/fleet"

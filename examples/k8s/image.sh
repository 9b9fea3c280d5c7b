#!/bin/bash
# The Kubernetes example's image, from the binary for older systems:
#
#   bash examples/k8s/image.sh [TAG] [BUILD OPTIONS...]
#
# builds target/old-glibc/x86_64-unknown-linux-gnu/release/fleet
# (examples/old-glibc/build.sh), then the image examples/k8s/Containerfile
# describes from it, tagged TAG [default: fleet:0.1.0], with podman, or
# docker where there is no podman (ENGINE=... names another command, with
# its own options: ENGINE="podman --storage-driver vfs"). BUILD OPTIONS go
# to the engine's build, e.g. --build-arg BASE=rockylinux:8 or --isolation
# chroot. It prints the tag when done; push it to a registry the cluster
# pulls from and name it in examples/k8s/sweep-job.yaml.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
TAG=${1:-fleet:0.1.0}
shift || true
if [ -z "${ENGINE:-}" ]; then
    if command -v podman >/dev/null; then
        ENGINE=podman
    elif command -v docker >/dev/null; then
        ENGINE=docker
    else
        echo "image.sh: neither podman nor docker is on PATH (apt-get install podman, or set ENGINE)" >&2
        exit 2
    fi
fi
BIN=$(bash "$REPO/examples/old-glibc/build.sh" | tail -n 1)
# The context: the binary alone (not the build's other files).
CONTEXT=$(mktemp -d /tmp/fleet-image.XXXXXX)
trap 'rm -rf "$CONTEXT"' EXIT
cp "$BIN" "$CONTEXT/fleet"
# shellcheck disable=SC2086 # ENGINE is a command with its options
$ENGINE build -f "$REPO/examples/k8s/Containerfile" -t "$TAG" "$@" "$CONTEXT" >&2
echo "$TAG"

#!/bin/bash
# The Kubernetes example's image, built and tested for real with podman
# (Debian's, installed where missing; vfs storage in a folder of its own,
# chroot isolation, so no daemon and no overlay file system are needed):
#
#   1. examples/k8s/image.sh builds the old-glibc binary and the image, on
#      a base with an older glibc than the build machine's: Debian 11
#      (glibc 2.31, as Ubuntu 20.04), made by debootstrap from Debian's
#      packages (cached beside the build tools) and imported, since no
#      image registry can be reached here; the build's RUN step runs the
#      binary in the image;
#   2. the image holds the binary (byte for byte) as its entry point, and
#      the name sweep-job.yaml runs is the one image.sh tags by default;
#   3. in the image's file system (podman image mount, chroot in a mount
#      namespace of its own with /proc, /dev, a fresh /dev/shm and /tmp):
#      `fleet sim` gives the run the build machine's gives, a 3-robot
#      `fleet run` recorded there gives it too, and `fleet replay` finds
#      every step equal; the main build's binary does not even start there
#      (it needs glibc 2.35), which shows the base is older.
#
# `podman run` itself cannot run on this repository's machines: crun
# refuses their cgroup layout ("cgroups in hybrid mode not supported, drop
# all controllers from cgroupv2"), hence the chroot. Run as root (CI does:
# bash .ci/run):
#   bash examples/k8s/check.sh
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
TOOLS=${FLEET_OLD_GLIBC_TOOLS:-${XDG_CACHE_HOME:-$HOME/.cache}/fleet-old-glibc}
ROOTFS=$TOOLS/debian-11-minbase
WORK=$(mktemp -d /tmp/fleet-k8s.XXXXXX)
STORE=$WORK/storage
PODMAN=(podman --root "$STORE/root" --runroot "$STORE/run" --storage-driver vfs)
TAG=localhost/fleet-check:$$
MOUNTED=""
cleanup() {
    [ -z "$MOUNTED" ] || "${PODMAN[@]}" image unmount "$TAG" >/dev/null 2>&1 || true
    "${PODMAN[@]}" rmi -a -f >/dev/null 2>&1 || true
    rm -rf "$WORK"
}
trap cleanup EXIT
fail() { echo "check.sh: FAILED: $*" >&2; exit 1; }
field() { python3 -c 'import json, sys; print(json.load(open(sys.argv[2]))[sys.argv[1]])' "$1" "$2"; }

# Packages, and the base's file system.
missing=""
for p in podman debootstrap; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi
if [ ! -x "$ROOTFS/usr/bin/env" ]; then
    echo "check.sh: debootstrap of Debian 11 (minbase) into $ROOTFS" >&2
    rm -rf "$ROOTFS.part"
    mkdir -p "$TOOLS"
    debootstrap --variant=minbase bullseye "$ROOTFS.part" http://deb.debian.org/debian >"$WORK/debootstrap.log" 2>&1 ||
        fail "debootstrap: $(tail -n 5 "$WORK/debootstrap.log")"
    mv "$ROOTFS.part" "$ROOTFS"
fi
base_glibc=$(basename "$(ls "$ROOTFS"/lib/x86_64-linux-gnu/libc-*.so)" .so | sed 's/^libc-//')
tar -C "$ROOTFS" -c . | "${PODMAN[@]}" import --quiet - localhost/debian-11-minbase >/dev/null

# 1. The documented command, with that base.
ENGINE="${PODMAN[*]}" bash "$REPO/examples/k8s/image.sh" "$TAG" --build-arg BASE=localhost/debian-11-minbase \
    --isolation chroot >"$WORK/image.out" 2>"$WORK/image.err" || fail "image.sh: $(tail -n 20 "$WORK/image.err")"
[ "$(tail -n 1 "$WORK/image.out")" = "$TAG" ] || fail "image.sh printed $(cat "$WORK/image.out"), not $TAG"
grep -q "^fleet " "$WORK/image.err" || fail "the build's RUN step printed no version: $(tail -n 20 "$WORK/image.err")"
BIN=$REPO/target/old-glibc/x86_64-unknown-linux-gnu/release/fleet

# 2. What the image holds, and what the Job names.
entry=$("${PODMAN[@]}" image inspect --format '{{json .Config.Entrypoint}}' "$TAG")
[ "$entry" = '["/usr/local/bin/fleet"]' ] || fail "the image's entry point is $entry"
MOUNTED=$("${PODMAN[@]}" image mount "$TAG")
cmp "$BIN" "$MOUNTED/usr/local/bin/fleet" || fail "the image's /usr/local/bin/fleet is not $BIN"
default_tag=$(sed -n 's/^TAG=\${1:-\(.*\)}$/\1/p' "$REPO/examples/k8s/image.sh")
grep -q "^ *image: $default_tag\$" "$REPO/examples/k8s/sweep-job.yaml" ||
    fail "sweep-job.yaml does not name image.sh's default tag $default_tag"
grep -q '"/usr/local/bin/fleet", "sweep"' "$REPO/examples/k8s/sweep-job.yaml" ||
    fail "sweep-job.yaml does not run /usr/local/bin/fleet sweep"

# 3. The binary at work in the image's file system.
cp "$REPO/target/release/fleet" "$WORK/fleet-main" 2>/dev/null || true
main_note=""
in_image() {
    unshare --mount --propagation private sh -c '
        R=$1; shift
        mount --bind /proc "$R/proc" && mount --rbind /dev "$R/dev" &&
        mount -t tmpfs tmpfs "$R/dev/shm" && mount -t tmpfs tmpfs "$R/tmp" &&
        exec chroot "$R" "$@"' in-image "$MOUNTED" "$@"
}
RUN=(--robots 3 --work 3 --seed 4 --max-steps 400)
"$BIN" sim "${RUN[@]}" --json >"$WORK/host.json"
in_image /usr/local/bin/fleet sim "${RUN[@]}" --json >"$WORK/sim.json" || fail "fleet sim in the image"
in_image sh -c 'fleet run "$@" --fleet-id k8scheck --record /tmp/run.mcap --json && fleet replay /tmp/run.mcap >&2' \
    sh "${RUN[@]}" >"$WORK/run.json" 2>"$WORK/run.err" || fail "fleet run in the image: $(cat "$WORK/run.json" "$WORK/run.err")"
digest=$(field digest "$WORK/host.json")
steps=$(field steps "$WORK/host.json")
for f in sim run; do
    [ "$(field digest "$WORK/$f.json")" = "$digest" ] && [ "$(field steps "$WORK/$f.json")" = "$steps" ] ||
        fail "fleet $f in the image differs from the build machine's: $(cat "$WORK/$f.json") vs $(cat "$WORK/host.json")"
done
grep -q "all $steps steps match" "$WORK/run.err" || fail "fleet replay in the image: $(cat "$WORK/run.err")"
if [ -x "$WORK/fleet-main" ]; then
    # On the base's file system, from a /tmp of its own that goes with the namespace.
    if unshare --mount --propagation private sh -c 'mount -t tmpfs tmpfs "$1/tmp" && cp "$2" "$1/tmp/fleet" &&
        exec chroot "$1" /tmp/fleet --version' sh "$ROOTFS" "$WORK/fleet-main" >/dev/null 2>"$WORK/main.err"; then
        fail "the main build's binary runs on the base's glibc $base_glibc: the base is not older"
    fi
    grep -q "GLIBC_2\.3[2-9]' not found" "$WORK/main.err" || fail "the main build's binary failed otherwise: $(cat "$WORK/main.err")"
    main_note="; the main build's binary does not start there ($(grep -o "GLIBC_2\.3[2-9]" "$WORK/main.err" | sort -uV | tail -n 1) not found)"
fi
echo "check.sh: image $TAG on Debian 11 (glibc $base_glibc): fleet sim and a 3-robot fleet run of $steps steps, digest $digest, as on the build machine; fleet replay: all $steps steps match$main_note"

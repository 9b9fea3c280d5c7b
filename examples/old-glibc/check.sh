#!/bin/bash
# The old-glibc binary, tested: built by its documented command
# (examples/old-glibc/build.sh), then
#
#   1. no symbol it imports asks for a glibc newer than 2.28 (objdump -T;
#      the symbols that do are named);
#   2. `fleet sim` of 3 robots runs, and gives the same run (digest, steps)
#      as the main build's (target/release/fleet, when there is one);
#   3. `fleet run` of 3 robots, a real fleet of processes of that binary
#      (arena, agents, monitor), recorded with zstd, gives the same run as
#      `fleet sim`, and `fleet replay` reads the recording back and finds
#      every step equal; an lz4 recording of `fleet sim` replays too (the C
#      of both compressors is what Zig compiled);
#   4. the fleet leaves no process and no file.
#
# Run from anywhere in the repository (CI does: bash .ci/run):
#   bash examples/old-glibc/check.sh
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
MAX=2.28
BIN=$(bash "$REPO/examples/old-glibc/build.sh" | tail -n 1)
[ -x "$BIN" ] || { echo "check.sh: build.sh made no binary at $BIN" >&2; exit 1; }
WORK=$(mktemp -d /tmp/fleet-old-glibc.XXXXXX)
ID=oldglibc$$
trap 'rm -rf "$WORK"' EXIT
fail() { echo "check.sh: FAILED: $*" >&2; exit 1; }

# 1. The glibc versions its imported symbols ask for.
objdump -T "$BIN" >"$WORK/symbols"
highest=$(grep -o 'GLIBC_[0-9][0-9.]*' "$WORK/symbols" | sed 's/^GLIBC_//' | sort -u -V | tail -n 1)
[ -n "$highest" ] || fail "objdump -T $BIN lists no GLIBC_ symbol version"
if [ "$(printf '%s\n%s\n' "$highest" "$MAX" | sort -V | tail -n 1)" != "$MAX" ]; then
    fail "$BIN needs glibc $highest (above $MAX), for: $(grep -F "(GLIBC_$highest)" "$WORK/symbols" | awk '{print $NF}' | sort -u | tr '\n' ' ')"
fi
echo "check.sh: $BIN needs glibc $highest at most (limit $MAX)"

# A top-level field of the JSON object in file $2.
field() { python3 -c 'import json, sys; print(json.load(open(sys.argv[2]))[sys.argv[1]])' "$1" "$2"; }

# 2. fleet sim, against the main build's.
RUN=(--robots 3 --work 3 --seed 4 --max-steps 400)
"$BIN" sim "${RUN[@]}" --json >"$WORK/sim.json"
digest=$(field digest "$WORK/sim.json")
steps=$(field steps "$WORK/sim.json")
[ -n "$digest" ] && [ -n "$steps" ] || fail "fleet sim printed no digest or steps: $(cat "$WORK/sim.json")"
if [ -x "$REPO/target/release/fleet" ]; then
    "$REPO/target/release/fleet" sim "${RUN[@]}" --json >"$WORK/main.json"
    [ "$(field digest "$WORK/main.json")" = "$digest" ] && [ "$(field steps "$WORK/main.json")" = "$steps" ] ||
        fail "fleet sim differs from the main build's: $(cat "$WORK/sim.json") vs $(cat "$WORK/main.json")"
    echo "check.sh: fleet sim: $steps steps, digest $digest, as the main build's"
else
    echo "check.sh: fleet sim: $steps steps, digest $digest (no target/release/fleet to compare with)"
fi
"$BIN" sim "${RUN[@]}" --record "$WORK/sim-lz4.mcap" --compression lz4 >/dev/null
"$BIN" replay "$WORK/sim-lz4.mcap" >"$WORK/replay-lz4.txt" || fail "fleet replay of the lz4 recording: $(cat "$WORK/replay-lz4.txt")"

# 3. fleet run: 3 robot agents, the arena and the monitor, all of this binary.
"$BIN" run "${RUN[@]}" --fleet-id "$ID" --record "$WORK/run.mcap" --json >"$WORK/run.json" ||
    fail "fleet run failed: $(cat "$WORK/run.json")"
[ "$(field digest "$WORK/run.json")" = "$digest" ] && [ "$(field steps "$WORK/run.json")" = "$steps" ] ||
    fail "fleet run differs from fleet sim: $(cat "$WORK/run.json") vs $(cat "$WORK/sim.json")"
"$BIN" replay "$WORK/run.mcap" >"$WORK/replay.txt" || fail "fleet replay of the run: $(cat "$WORK/replay.txt")"
grep -q "all $steps steps match" "$WORK/replay.txt" || fail "fleet replay of the run: $(cat "$WORK/replay.txt")"
echo "check.sh: fleet run of 3 robots: $steps steps, digest $digest, as fleet sim; $(cat "$WORK/replay.txt")"

# 4. Nothing left: no process of the fleet, no segment, socket or claim.
left=$(grep -l -a -e "--fleet-id" /proc/[0-9]*/cmdline 2>/dev/null | while read -r f; do
    tr '\0' ' ' 2>/dev/null <"$f" | grep -q -e "--fleet-id $ID " && echo "${f%/cmdline}"
done || true)
[ -z "$left" ] || fail "fleet $ID left processes: $left"
files=$({ find /dev/shm /tmp/iceoryx2 -name "*fleet.$ID.*" -o -name "$ID.lock"; find /tmp -maxdepth 1 -name "fleet.$ID.*"; } 2>/dev/null || true)
[ -z "$files" ] || fail "fleet $ID left files: $files"
echo "check.sh: the old-glibc binary passed"

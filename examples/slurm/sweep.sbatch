#!/bin/bash
# The paper's whole study as a Slurm array job: 16 tasks, each running its
# own share of the grid, all appending to one folder on a shared file
# system, each to its own records file (runs-K-of-16.jsonl, written under
# a lock). Submit from the folder the results go under:
#
#   J=$(sbatch --parsable examples/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$J --wrap "fleet report results/paper"
#
# The second job merges the shards once every task has ended well. A task
# that failed or was cut short resumes where it stopped: scontrol requeue
# ${J}_7 (or sbatch --array=7 examples/slurm/sweep.sbatch: task 7 keeps
# its share, shard 8 of 16, which the folder's shards.json records). The
# array must be A-B without a step or gaps when it starts a folder.
#
# It reads, all settable at submission (sbatch --export=ALL,FLEET=...):
#   FLEET  the fleet binary [default: fleet on PATH, else target/release/fleet
#          under the folder sbatch was called from]; every task runs the same
#          build (a shared path). A plain release build needs the build
#          machine's glibc; for compute nodes with an older one (RHEL/Rocky 8:
#          2.28, Ubuntu 20.04: 2.31), bash examples/old-glibc/build.sh builds
#          one against glibc 2.28 and prints its path,
#          target/old-glibc/x86_64-unknown-linux-gnu/release/fleet: submit
#          with FLEET set to it (a copy on the shared file system)
#   OUT    the sweep folder [default: results/paper]
#   SLURM_CPUS_PER_TASK  runs at a time [default: 1, when --cpus-per-task
#          is not given]
# Options on the sbatch command line override the #SBATCH lines below,
# e.g. sbatch --array=0-3 --cpus-per-task=8 examples/slurm/sweep.sbatch.
#SBATCH --job-name=fleet-paper
#SBATCH --array=0-15
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
#SBATCH --output=fleet-paper-%A_%a.log
set -euo pipefail

if [ -z "${FLEET:-}" ]; then
    if command -v fleet >/dev/null; then
        FLEET=fleet
    elif [ -x "${SLURM_SUBMIT_DIR:-.}/target/release/fleet" ]; then
        FLEET=${SLURM_SUBMIT_DIR:-.}/target/release/fleet
    else
        echo "sweep.sbatch: no fleet binary: put fleet on PATH, or submit with sbatch --export=ALL,FLEET=/path/to/fleet" >&2
        exit 2
    fi
fi
OUT=${OUT:-results/paper}

"$FLEET" sweep --preset paper --out "$OUT" --shard auto --jobs "${SLURM_CPUS_PER_TASK:-1}"

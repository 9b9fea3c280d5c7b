#!/bin/bash
# The paper's whole study as a Slurm array job: 16 tasks, each running its
# own share of the grid (fleet reads the share from SLURM_ARRAY_TASK_ID,
# SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT), all appending to one
# folder on a shared file system, each to its own records file.
#
#   sbatch examples/slurm/sweep.sbatch          # submit
#   fleet report results/paper                  # afterwards: merge and report
#
# The array must have no step (--array=A-B): task IDs map onto shards 1..N.
#SBATCH --job-name=fleet-paper
#SBATCH --array=0-15
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
#SBATCH --output=fleet-paper-%a.log
set -euo pipefail

# Every task runs the same build of fleet (a shared path, or a container).
FLEET=${FLEET:-fleet}
OUT=${OUT:-results/paper}

# An interrupted task resumes where it stopped when resubmitted
# (sbatch --array=7 examples/slurm/sweep.sbatch).
"$FLEET" sweep --preset paper --out "$OUT" --shard auto --jobs "$SLURM_CPUS_PER_TASK"

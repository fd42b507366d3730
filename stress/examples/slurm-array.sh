#!/bin/bash
# Runs a gradbed sweep as a Slurm job array: task K of N runs shard K/N on its own node,
# then one dependent job merges the shards and checks the sweep's thresholds.
#
#   sbatch --array=1-16 stress/examples/slurm-array.sh                 # the shards
#   sbatch --dependency=afterok:<array job id> --export=ALL,MERGE=1 \
#          stress/examples/slurm-array.sh                              # merge + report
#
# Each task resumes its own shard file, so a preempted or requeued task (sbatch
# --requeue) continues where it stopped instead of starting over. The job logs go to the
# submit dir: Slurm opens --output before the script runs, so a folder the script made
# would come too late (a missing one fails the task's launch); `sbatch --output=DIR/...`
# for an existing DIR puts them elsewhere.
#SBATCH --job-name=gradbed-stress
#SBATCH --cpus-per-task=8
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.out
set -euo pipefail

SWEEP=${SWEEP:-stress/default.toml}
RESULTS=${RESULTS:-results}
GRADBED=${GRADBED:-./target/release/gradbed}
mkdir -p "$RESULTS"

if [[ "${MERGE:-0}" == 1 ]]; then
    # Merge every shard (sorted by run index), then report and gate on the thresholds:
    # on a complete file `--resume` runs nothing and only reports. Exit 1 = breached.
    rm -f "$RESULTS/merged.jsonl"
    "$GRADBED" merge "$RESULTS"/shard-*.jsonl --out "$RESULTS/merged.jsonl"
    exec "$GRADBED" stress "$SWEEP" --out "$RESULTS/merged.jsonl" --resume
fi

N=${SLURM_ARRAY_TASK_COUNT:?run as a job array: sbatch --array=1-N}
K=${SLURM_ARRAY_TASK_ID}            # Slurm numbers array tasks from 1 here (--array=1-N)
# A shard's report covers that shard only, so shards do not gate on thresholds.
exec "$GRADBED" stress "$SWEEP" --out "$RESULTS/shard-$K-of-$N.jsonl" \
    --shard "$K/$N" --jobs "${SLURM_CPUS_PER_TASK:-1}" --resume --no-plots

#!/usr/bin/env bash
# One sweep over a Slurm job array: each task runs its shard into its own
# directory (hfsweep reads SLURM_ARRAY_TASK_ID/MIN/COUNT), resuming whatever
# an earlier, preempted or timed-out attempt of the task wrote.
#
#   sbatch --array=0-15 sweeps/slurm/array.sh sweeps/dense.toml
#   # when all tasks are done:
#   hfsweep merge results/dense/shard-* --out results/dense/merged
#
#SBATCH --job-name=hfsweep
#SBATCH --cpus-per-task=16
#SBATCH --mem=32G
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=hfsweep-%A_%a.log
set -euo pipefail

sweep="${1:?usage: sbatch --array=0-N sweeps/slurm/array.sh SWEEP.toml [hfsweep run options…]}"
shift
name="$(basename "$sweep" .toml)"
out="results/${name}/shard-${SLURM_ARRAY_TASK_ID}"

# SIGTERM (a time limit, a preemption) makes hfsweep finish and write the
# batch in flight; the requeued task resumes from there.
exec hfsweep run "$sweep" --out "$out" --resume "$@"

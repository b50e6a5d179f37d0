#!/usr/bin/env bash
# One sweep over a Slurm job array: each task runs its shard into its own
# directory (hfsweep reads SLURM_ARRAY_TASK_ID/MIN/MAX/STEP/COUNT), resuming whatever
# an earlier, preempted or timed-out attempt of the task wrote.
#
#   sbatch --array=0-15 sweeps/slurm/array.sh sweeps/dense.toml
#   # when all tasks are done:
#   hfsweep merge results/dense/shard-* --out results/dense/merged
#
# Size a task to your nodes and sweep: the #SBATCH lines below are defaults,
# and options on the sbatch line override them. `hfsweep plan SWEEP` gives
# the memory of a batch per backend and an estimate of the run's time; a
# task needs a batch's memory and some 200 MB besides, and its time is the
# estimate over the number of tasks. For example, on 4-core nodes:
#
#   sbatch --array=0-15 --cpus-per-task=4 --mem=4G --time=00:30:00 \
#       sweeps/slurm/array.sh sweeps/dense.toml --backend cpu
#
# A request larger than any node is refused by sbatch ("Requested node
# configuration is not available"): lower --cpus-per-task and --mem.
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

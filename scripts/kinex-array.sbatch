#!/bin/bash
# kinex batch as a Slurm job array: array task K of N runs shard K/N of the inputs, all tasks writing
# into one OUT (README, "Batch runs"). Merge the shards' summaries afterwards with `kinex batch --merge OUT`.
#
#   sbatch --array=1-N --cpus-per-task=C [--time=...] scripts/kinex-array.sbatch IN OUT [kinex batch options...]
#
# IN is the folder of assemblies (--each IN). The array's ids must be 1..N; to run some shards again alone,
# say how many shards the run has: sbatch --array=3 --export=ALL,KINEX_SHARDS=N ... KINEX names the kinex
# binary (default: kinex on PATH). Exit 4 from kinex (some assemblies failed: their rows say why, the
# others are written) ends the task with 0, so that Slurm counts the shard as done and a job that waits
# for it with --dependency=afterok runs; the merge exits 4 for those rows. Any other failure (bad usage,
# bad input, could not run, killed) fails the task.
#SBATCH --job-name=kinex
#SBATCH --output=kinex-%A_%a.log
set -uo pipefail

if [ $# -lt 2 ]; then
  echo "kinex-array: usage: sbatch --array=1-N scripts/kinex-array.sbatch IN OUT [kinex batch options...]" >&2
  exit 2
fi
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "kinex-array: not an array task (submit with sbatch --array=1-N)" >&2
  exit 2
fi
in=$1 out=$2
shift 2
k=$SLURM_ARRAY_TASK_ID
n=${KINEX_SHARDS:-${SLURM_ARRAY_TASK_COUNT:-}}
if ! [[ "$k" =~ ^[0-9]+$ && "$n" =~ ^[0-9]+$ ]] || [ "$k" -lt 1 ] || [ "$k" -gt "$n" ]; then
  echo "kinex-array: array task $k of $n shards: the array ids must run from 1 to the number of shards (or set KINEX_SHARDS)" >&2
  exit 2
fi

"${KINEX:-kinex}" batch --each "$in" --out "$out" --shard "$k/$n" --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
rc=$?
[ "$rc" -eq 4 ] && exit 0
exit "$rc"

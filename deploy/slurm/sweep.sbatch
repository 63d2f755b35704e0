#!/bin/bash
# The sltune sweep (docs/tradeoffs.md) as a Slurm array job: task i runs slice
# i/N of the built-in plan with a private sltuned of its own and writes its
# results to $SWEEP_DIR/slice-i (a directory every node sees). Slices hold
# whole sessions (session g belongs to slice g % N). Then one merge:
#
#   jid=$(sbatch --parsable deploy/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$jid --wrap \
#     'sltune sweep merge $SWEEP_DIR/slice-* -o $SWEEP_DIR/merged.json &&
#      sltune sweep report $SWEEP_DIR/merged.json --doc docs/tradeoffs.md --figures docs/tradeoffs'
#
# N = the array's size: change --array and nothing else (SLURM_ARRAY_TASK_COUNT
# carries it). A task that is requeued or rerun resumes: points with a result
# file are skipped. Not run here: no Slurm cluster was available.
#SBATCH --job-name=sltune-sweep
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=sltune-sweep-%A_%a.log
set -euo pipefail
SLTUNE=${SLTUNE:-sltune}                 # build/bin/sltune, with build/bin/sltuned beside it
SWEEP_DIR=${SWEEP_DIR:-$PWD/sweep-out}
# The private daemon's socket path must be short (unix sockets: 107 bytes).
export TMPDIR=${SLURM_TMPDIR:-/tmp}
exec "$SLTUNE" sweep run \
  --slice "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
  --parallel "${SLURM_CPUS_PER_TASK:-2}" \
  --out "${SWEEP_DIR}/slice-${SLURM_ARRAY_TASK_ID}"

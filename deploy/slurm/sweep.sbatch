#!/bin/bash
# The sltune sweep (docs/tradeoffs.md) as a Slurm array job: task i runs slice
# i/N of the plan with a private sltuned of its own and writes its results to
# $SWEEP_DIR/slice-i (a directory every node sees). Slices hold whole sessions
# (session g belongs to slice g % N). From a checkout with a build (or with
# SLTUNE=sltune when the package is installed), submit the array, then one
# merge that runs when every task has succeeded:
#
#   export SLTUNE=$PWD/build/bin/sltune SWEEP_DIR=$PWD/sweep-out
#   jid=$(sbatch --parsable deploy/slurm/sweep.sbatch)
#   sbatch --parsable --dependency=afterok:$jid --kill-on-invalid-dep=yes --job-name=sltune-sweep-merge --output=sltune-sweep-merge-%j.log --wrap "$SLTUNE sweep merge $SWEEP_DIR/slice-* -o $SWEEP_DIR/merged.json && $SLTUNE sweep report $SWEEP_DIR/merged.json --doc docs/tradeoffs.md --figures docs/tradeoffs"
#
# Arguments after the script's name go to `sltune sweep run`: e.g.
# `sbatch deploy/slurm/sweep.sbatch --plan deploy/sweep-plans/real.json`.
# N = the array's size: change --array (here or on sbatch's command line) and
# nothing else (SLURM_ARRAY_TASK_COUNT carries it). The sessions in flight per
# task = --cpus-per-task.
#
# Requeue and resume: a task that is requeued (scontrol requeue, a node that
# failed) or resubmitted starts again and skips the points that have a result
# file; a session that was cut off is trained again from its start (same seed,
# same result). Its log is appended to, one "sltune-sweep: task" line per start.
#
# TMPDIR: the private daemon keeps its state under the job's TMPDIR (a site's
# per-job scratch is fine, however deep: the socket then goes to /tmp alone).
#
# Run on a single-node Slurm 22.05 (Debian 12's slurmctld, slurmd, munge) by
# tests/python/test_slurm.py, as above: array of 2, a requeue of task 0
# mid-run, the merge job; the merged results equal the unsliced run's. Without
# a cluster, `python3 tests/python/slurm_cluster.py -- bash -c 'COMMANDS'` runs
# the commands above on a private single-node Slurm (docs/deployment.md).
#SBATCH --job-name=sltune-sweep
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=sltune-sweep-%A_%a.log
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch (its #SBATCH --array), see the header}"
SLTUNE=${SLTUNE:-sltune}  # build/bin/sltune, with build/bin/sltuned beside it
SWEEP_DIR=${SWEEP_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/sweep-out}
export SLTUNE_SCHEDULER_VERSION="$(sbatch --version 2>/dev/null | sed -n "s/^slurm[^ ]* //p")"  # for the report
echo "sltune-sweep: task ${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT} of job ${SLURM_ARRAY_JOB_ID}" \
  "on $(hostname), start $((${SLURM_RESTART_COUNT:-0} + 1)), $(date -u +%FT%TZ)"
exec "$SLTUNE" sweep run \
  --slice "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
  --parallel "${SLURM_CPUS_PER_TASK:-2}" \
  --out "${SWEEP_DIR}/slice-${SLURM_ARRAY_TASK_ID}" \
  "$@"

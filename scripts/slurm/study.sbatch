#!/usr/bin/env bash
# A multi-node hrsg study under Slurm (issue 24 item 5; docs/studies.md,
# "Over MPI and Slurm"): one MPI rank per node, each running as many cells
# at once as the cores Slurm gives it (--cpus-per-task); rank 0 hands the
# cells out and writes every file. Requeued or resubmitted after a node
# failure or the time limit, the job resumes: the cells already committed in
# OUT/cells/ are read back, only the others run, and the summaries are the
# bytes an uninterrupted run writes.
#
# Assumes: OUT on a filesystem every node shares (rank 0 writes it; compare
# and fdi-eval --keep-runs runs write their run folders from the rank that
# ran them); hrsg installed (cmake --install) or built on that filesystem,
# with its data directory (data/, the models) beside it on every node;
# Open MPI built with Slurm support (Debian's openmpi-bin is: srun starts
# the ranks through PMIx), or mpirun inside the allocation.
#
#   sbatch scripts/slurm/study.sbatch                  # the study below
#   STUDY="soak --days 3650 --policy simplex:pinn" sbatch scripts/slurm/study.sbatch
#
#SBATCH --job-name=hrsg-study
#SBATCH --nodes=64
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=32
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=hrsg-study-%j.log
set -euo pipefail

HRSG=${HRSG:-hrsg}                          # the binary (on PATH or a path on the shared filesystem)
OUT=${OUT:-$SLURM_SUBMIT_DIR/out/study}     # on the shared filesystem
STUDY=${STUDY:-"campaign --scripts 100000 --script-s 2592"}

# Threads per rank: the cores Slurm gave the task; one cell per thread.
export OMP_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

# A first start, or a requeue / resubmission of a study that already began:
# its manifest says so, and --resume completes it.
resume=()
if [ -f "$OUT/cells.manifest" ]; then resume=(--resume); fi

# shellcheck disable=SC2086  # STUDY is a command line of words
srun --mpi=pmix --cpu-bind=none "$HRSG" $STUDY --threads "$OMP_NUM_THREADS" --out "$OUT" "${resume[@]}"

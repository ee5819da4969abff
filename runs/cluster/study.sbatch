#!/usr/bin/env bash
# A convergence study as a Slurm job array, one job a case (docs/cluster.md):
#
#   sbatch --array=0-2 --ntasks=16 --time=08:00:00 runs/cluster/study.sbatch \
#       --dim 3 --levels 3 --sweep mesh --runs hinge-3d-share80 --out /scratch/$USER/conv
#
# submitted from the checkout; the arguments are benchmarks/convergence.py's. Job
# N of the array runs the study's N-th case (`convergence.py --list` gives them in
# order) and writes the tables of the whole study as far as it has finished. The
# stop and the requeue are run.sbatch's: a stopped case goes on from its runs'
# last completed sub-steps when the job starts again.
#SBATCH --job-name=joint-study
#SBATCH --ntasks=2
#SBATCH --time=08:00:00
#SBATCH --signal=B:TERM@300
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=joint-study-%A_%a.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"

ranks=${SLURM_NTASKS:-2}
mapfile -t cases < <(env/run python3 benchmarks/convergence.py "$@" --list)
case=${cases[${SLURM_ARRAY_TASK_ID:-0}]:?no such case in the study}

. runs/cluster/supervise.sh
supervise env/run mpirun -n "$ranks" python3 benchmarks/convergence.py "$@" --cases "$case"

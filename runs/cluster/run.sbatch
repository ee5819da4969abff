#!/usr/bin/env bash
# One run as a Slurm job, resumed where it stopped (docs/cluster.md):
#
#   sbatch --ntasks=16 --time=04:00:00 runs/cluster/run.sbatch hinge-3d-share80 \
#       --out /scratch/$USER/joint
#
# submitted from the checkout. The arguments are runs.simulate's (a run from runs/
# or a configuration's path, --out, --mesh); --resume is added, so that the same
# line starts the run or goes on from its last completed sub-step.
#
# The stop: 300 s before the time limit Slurm sends SIGTERM to this script alone
# (B:), which passes it to env/run; env/run passes it to the ranks as SIGUSR1,
# which mpirun does not kill them for, and they stop together at their next stop
# point (an active-set pass, a sub-step), the sub-step in progress dropped, every
# file whole, exit 143. The job is then requeued and the run goes on. 300 s
# covers the longest piece between two stop points (a 3D remesh, the writes of a
# fine 3D sub-step); a run stopped by anything harder loses at most its sub-step
# in progress (the writes are atomic), and the same line resumes it.
#
# A node without root access for env/setup's Debian root: JOINT_ENV=host with an
# installed dolfinx 0.9 (docs/cluster.md), or a container image of env/packages.txt.
#SBATCH --job-name=joint
#SBATCH --ntasks=2
#SBATCH --time=02:00:00
#SBATCH --signal=B:TERM@300
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=joint-%j.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"

. runs/cluster/supervise.sh
supervise env/run mpirun -n "${SLURM_NTASKS:-2}" python3 -m runs.simulate "$@" --resume

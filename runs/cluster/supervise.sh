# Sourced by the Slurm scripts of runs/cluster/: `supervise CMD...` runs CMD (an
# `env/run mpirun ...`) so that the job's stop signal reaches it, and requeues the
# job when CMD stopped as asked.
#
# CMD runs in the background, so that bash runs the traps as the signal comes, not
# once CMD has ended; SIGTERM and SIGINT are passed to it (env/run passes them on
# to the ranks, which stop at their next stop point, exit 128 + the signal). A
# run stopped by SIGTERM before its time limit is requeued: its next start resumes
# it from the last completed sub-step.
supervise() {
  local run status=0
  "$@" &
  run=$!
  trap 'kill -TERM "$run"' TERM
  trap 'kill -INT "$run"' INT
  wait "$run" || status=$?
  while kill -0 "$run" 2>/dev/null; do  # a trap ended the wait: CMD is stopping
    status=0
    wait "$run" || status=$?
  done
  trap - TERM INT
  if [ "$status" -eq 143 ] && [ -n "${SLURM_JOB_ID:-}" ]; then
    scontrol requeue "$SLURM_JOB_ID"
  fi
  return "$status"
}

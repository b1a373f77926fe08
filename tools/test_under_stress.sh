#!/usr/bin/env bash
# `make test` RUNS times in a row (default 5) on a clean clone of HEAD while one busy-loop
# process per CPU loads every core at normal priority, as `airgait stress` does.  Prints
# each run's result and time (run 1 includes setting up the clone's venv and building),
# then a summary; exits non-zero if any run failed.  Each run's output is kept in the
# clone (test-under-stress-<n>.log).
#
#   bash tools/test_under_stress.sh [RUNS] [CLONE_DIR]
#
# CLONE_DIR must not exist, or be a clone this script made earlier (it is replaced).
set -u
runs=${1:-5}
clone=${2:-}
repo=$(cd "$(dirname "$0")/.." && pwd)
ncpu=$(nproc)
marker=.test-under-stress-clone

if [ -z "$clone" ]; then
  clone=$(mktemp -d /tmp/airgait-stress-suite.XXXXXX) && rmdir "$clone" || exit 2
elif [ -e "$clone" ] && [ ! -e "$clone/$marker" ]; then
  echo "test-under-stress: $clone exists and is not a clone made by this script" >&2
  exit 2
fi
rm -rf "$clone"
git clone -q "$repo" "$clone" || exit 2
touch "$clone/$marker"
echo "test-under-stress: $runs runs of make test on a clean clone of $(git -C "$repo" \
rev-parse --short HEAD) in $clone, $ncpu load processes"

# The load is stopped however the script ends (normally, Ctrl-C, SIGTERM, SIGHUP).
load=()
run=
cleanup() {
  # The current make and what it started (its process group), then the load.
  [ -n "$run" ] && kill -TERM -- "-$run" 2>/dev/null
  [ ${#load[@]} -gt 0 ] && kill -9 "${load[@]}" 2>/dev/null
  wait 2>/dev/null
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM HUP
for _ in $(seq "$ncpu"); do
  # chrt -o 0: normal scheduling even when this script was started SCHED_FIFO.
  chrt -o 0 python3 -c 'while True: pass' &
  load+=($!)
done

failed=0
for n in $(seq "$runs"); do
  start=$(date +%s)
  # In the background and waited for: bash runs a trap only between commands, so a
  # SIGTERM reaches the script at once rather than after the run.  setsid puts the run in
  # a process group of its own, which cleanup stops as a whole.
  setsid make -C "$clone" --no-print-directory test > "$clone/test-under-stress-$n.log" 2>&1 &
  run=$!
  if wait "$run"; then
    run=
    result=passed
  else
    run=
    result=FAILED
    failed=$((failed + 1))
  fi
  took=$(( $(date +%s) - start ))
  load_avg=$(cut -d' ' -f1 /proc/loadavg)
  summary=$(grep -E '^[0-9]+ (passed|failed)|^FAILED ' "$clone/test-under-stress-$n.log" \
    | tr '\n' ';')
  echo "run $n: $result in ${took} s, load average $load_avg: $summary"
done
echo "test-under-stress: $((runs - failed)) of $runs runs passed"
[ "$failed" -eq 0 ]

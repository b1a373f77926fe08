#!/usr/bin/env bash
# `make test` RUNS times in a row (default 5) on a clean clone of HEAD while one busy-loop
# process per CPU loads every core at normal priority, as `airgait stress` does.  Prints
# each run's result and time, then a summary; exits non-zero if any run failed.  Each
# run's output is kept in the clone (test-under-stress-<n>.log).
#
#   bash tools/test_under_stress.sh [RUNS] [CLONE_DIR]
set -u
runs=${1:-5}
clone=${2:-$(mktemp -d /tmp/airgait-stress-suite.XXXXXX)}
repo=$(cd "$(dirname "$0")/.." && pwd)
ncpu=$(nproc)

rm -rf "$clone"
git clone -q "$repo" "$clone" || exit 2
echo "test-under-stress: $runs runs of make test on a clean clone of $(git -C "$repo" \
rev-parse --short HEAD) in $clone, $ncpu load processes"

load=()
for _ in $(seq "$ncpu"); do
  # chrt -o 0: normal scheduling even when this script was started SCHED_FIFO.
  chrt -o 0 python3 -c 'while True: pass' &
  load+=($!)
done
trap 'kill -9 "${load[@]}" 2>/dev/null; wait 2>/dev/null' EXIT

failed=0
for n in $(seq "$runs"); do
  start=$(date +%s)
  if make -C "$clone" --no-print-directory test > "$clone/test-under-stress-$n.log" 2>&1; then
    result=passed
  else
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

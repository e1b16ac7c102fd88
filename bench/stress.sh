#!/usr/bin/env bash
# The ROS tests (every test that starts node or subscriber processes) RUNS times in a row,
# in TEST_JOBS workers, while two busy loops keep both cores loaded. Any failure stops it.
# Usage: bench/stress.sh [RUNS] (make stress): the proof that they do not flake under load.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
jobs=${TEST_JOBS:-$(nproc)}
busy=()
for _ in 1 2; do python3 -c 'while True: pass' & busy+=($!); done
trap 'kill "${busy[@]}" 2>/dev/null' EXIT
for run in $(seq "$runs"); do
    start=$SECONDS
    .venv/bin/python -m pytest -m 'ros or slow' -n "$jobs" -q -p no:cacheprovider
    echo "stress run $run of $runs passed in $((SECONDS - start)) s, two busy loops beside it"
done

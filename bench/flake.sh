#!/usr/bin/env bash
# The whole suite, as CI runs it, RUNS times: each run clones this repository's HEAD into a
# fresh directory and runs `make test` there (a new .venv each time, as on a new machine).
# The last LOADED runs have two busy loops beside them (both cores kept busy, as make
# stress does). Every run is reported with its duration; a failing run's log is kept.
# Usage: bench/flake.sh [RUNS [LOADED]] (make flake; defaults 8 and 4).
set -uo pipefail
cd "$(dirname "$0")/.."
runs=${1:-8}
loaded=${2:-4}
repo=$(pwd)
logs=$(mktemp -d /tmp/mpi08_flake.XXXXXX)
busy=()
stop_busy() { [ ${#busy[@]} -gt 0 ] && kill "${busy[@]}" 2>/dev/null; busy=(); }
trap stop_busy EXIT
failed=0
echo "flake: $runs runs of make test on fresh clones of $(git rev-parse --short HEAD)" \
     "(the last $loaded beside two busy loops); logs in $logs"
for run in $(seq "$runs"); do
    if [ "$run" -gt $((runs - loaded)) ] && [ ${#busy[@]} -eq 0 ]; then
        for _ in 1 2; do python3 -c 'while True: pass' & busy+=($!); done
    fi
    load=$([ ${#busy[@]} -gt 0 ] && echo ", two busy loops beside it" || echo "")
    dir=$(mktemp -d /tmp/mpi08_flake_run.XXXXXX)
    git clone -q "$repo" "$dir/repo"
    start=$SECONDS
    if make -C "$dir/repo" test > "$logs/run$run.log" 2>&1; then
        result=passed
    else
        result=FAILED
        failed=$((failed + 1))
    fi
    summary=$(grep -E '^[0-9]+ (passed|failed)|^=+ .*(passed|failed)' "$logs/run$run.log" | tail -1)
    echo "run $run of $runs $result in $((SECONDS - start)) s$load: $summary"
    [ "$result" = passed ] && rm -rf "$dir" && rm -f "$logs/run$run.log"
done
stop_busy
echo "flake: $((runs - failed)) of $runs runs passed"
[ "$failed" -eq 0 ]

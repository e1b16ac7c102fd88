#!/bin/sh
# Score two stand-in trackers live on a take (make demo-evaluate runs it on the demo take):
# the visual_hull node's cloud against the silhouettes, and the noisy IMU echo of
# noisy_imu_tracker.py against the IMUs, with align:=offset.
#
#   docs/examples/score_demo.sh BIN TAKE_DIR OUT     # writes OUT.json and OUT.png
#
# BIN holds mpi08 and python (a venv's bin). Each process waits for what it needs: the
# tracker for the evaluator's subscriptions, visual_hull for the evaluator's cloud
# subscription, playback for the tracker's 5 and visual_hull's 2-per-view subscriptions.
set -eu
BIN=$1 TAKE=$(realpath "$2") OUT=$3
HERE=$(dirname "$0")
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
SENSORS=$("$BIN/python" -c "import sys; from mpi08_ros import open_take
print(' '.join(open_take(sys.argv[1]).sensors.names))" "$TAKE")
VIEWS=$("$BIN/python" -c "import sys; from mpi08_ros import open_take
print(len(open_take(sys.argv[1]).views))" "$TAKE")
FRAMES=$("$BIN/python" -c "import sys; from mpi08_ros import open_take
print(open_take(sys.argv[1]).num_frames)" "$TAKE")
TOPICS=$(for s in $SENSORS; do printf 'tracker/%s,' "$s"; done)

"$BIN/mpi08" evaluate --ros-args -p take_dir:="$TAKE" -p align:=offset \
    -p pose_topics:="[${TOPICS%,}]" -p cloud_topic:=mpi08/visual_hull \
    -p report:="$OUT.json" -p plot:="$OUT.png" &
EVALUATE=$!
"$BIN/mpi08" visual_hull --ros-args -p wait_for_subscribers:=1 &
HULL=$!
"$BIN/python" "$HERE/noisy_imu_tracker.py" "$TAKE" --frames "$FRAMES" > /dev/null &
TRACKER=$!
"$BIN/mpi08" playback --ros-args -p take_dir:="$TAKE" \
    -p wait_for_subscribers:=$((5 + 2 * VIEWS))
wait "$TRACKER"
kill -INT "$HULL"; wait "$HULL" || true
kill -INT "$EVALUATE"; wait "$EVALUATE"
echo "evaluation: $OUT.json, $OUT.png"

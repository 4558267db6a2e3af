#!/usr/bin/env bash
# The full sensing suite: scanner_driver (simulation), segmentation, model_matching, pose_kalman,
# obstacle_avoidance. Options: see launch_scripts/lib.sh or --help.
source "$(dirname "$0")/lib.sh"
fts_parse_args "$@"
NODES=(scanner_driver segmentation model_matching pose_kalman obstacle_avoidance)
fts_ensure_built "${NODES[@]}"
trap fts_stop_all EXIT
fts_start_scanner
for n in "${NODES[@]:1}"; do fts_start "$n"; done
fts_supervise

#!/usr/bin/env bash
# Perception only: scanner_driver, segmentation, model_matching, pose_kalman.
source "$(dirname "$0")/lib.sh"
fts_parse_args "$@"
NODES=(scanner_driver segmentation model_matching pose_kalman)
fts_ensure_built "${NODES[@]}"
trap fts_stop_all EXIT
fts_start_scanner
for n in "${NODES[@]:1}"; do fts_start "$n"; done
fts_supervise

#!/usr/bin/env bash
# Perception only: scanner_driver, segmentation, model_matching, pose_kalman.
source "$(dirname "$0")/lib.sh"
fts_parse_args "$@"
NODES=(scanner_driver segmentation model_matching pose_kalman)
fts_ensure_built "${NODES[@]}"
trap fts_stop_all EXIT
# shellcheck disable=SC2046
fts_start scanner_driver $(fts_scenario_args)
for n in "${NODES[@]:1}"; do fts_start "$n"; done
fts_supervise

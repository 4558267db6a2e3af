#!/usr/bin/env bash
# Obstacle avoidance only: scanner_driver feeding obstacle_avoidance.
source "$(dirname "$0")/lib.sh"
fts_parse_args "$@"
NODES=(scanner_driver obstacle_avoidance)
fts_ensure_built "${NODES[@]}"
trap fts_stop_all EXIT
fts_start_scanner
fts_start obstacle_avoidance
fts_supervise

#!/usr/bin/env bash
# Any one node alone: launch_scripts/node.sh NODE [options] (see launch_scripts/lib.sh).
# Example: launch_scripts/node.sh pose_kalman --params my.yaml --domain 7
source "$(dirname "$0")/lib.sh"
NODE="${1:-}"
case "$NODE" in
  scanner_driver|segmentation|model_matching|pose_kalman|obstacle_avoidance) shift ;;
  -h|--help) echo "usage: $0 NODE [options]; NODE is one of scanner_driver segmentation model_matching pose_kalman obstacle_avoidance"; fts_usage; exit 0 ;;
  "") echo "usage: $0 NODE [options]; NODE is one of scanner_driver segmentation model_matching pose_kalman obstacle_avoidance" >&2; fts_usage >&2; exit 2 ;;
  *) fts_die "unknown node '$NODE' (scanner_driver segmentation model_matching pose_kalman obstacle_avoidance)" ;;
esac
fts_parse_args "$@"
fts_ensure_built "$NODE"
trap fts_stop_all EXIT
if [ "$NODE" = scanner_driver ]; then
  fts_start_scanner
else
  fts_start "$NODE"
fi
fts_supervise
